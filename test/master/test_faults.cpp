// Faults against the master and the emulated robot on the sim: bus (virtual
// time): seeded frame loss, corrupted frames and delays on the bus, and drive
// faults during homing (reset, a missing index pulse, a blocked axis, an
// encoder count jump). docs/FAULTS.md lists each fault with the behaviour these
// tests keep true.

#include <algorithm>
#include <catch2/catch.hpp>
#include <optional>
#include <string>

#include "cia402/drive_state.hpp"
#include "emulator/axis_config.hpp"
#include "master_rig.hpp"

using namespace std::chrono_literals;
using master::FailureKind;
using test_master::Rig;
using test_master::RigOptions;

namespace {

/// Bring-up and home-all (F8, the paper's groups a+b, then x+y+z) on a faulty bus.
struct FaultyRun {
  master::BringUpReport bring_up;
  std::optional<master::HomeAllReport> home_all;
  canopen::Duration took{};  ///< virtual time from the start to the last report
  canopen::SimBusStats bus;
  /// The failure, if any: bring-up's or home-all's.
  const master::Failure& failure() const {
    return bring_up.failure || !home_all ? bring_up.failure : home_all->failure;
  }
};

FaultyRun bring_up_and_home_all(const canopen::SimBusOptions& bus) {
  RigOptions options;
  options.bus = bus;
  Rig rig(options);
  FaultyRun run;
  const auto start = rig.executor.now();
  // Rig::run bounds each operation by virtual time: a hang would show as no report.
  auto up = rig.run<master::BringUpReport>(
      [&](auto done) { rig.master->bring_up({}, done); }, 120s);
  REQUIRE(up);
  run.bring_up = *up;
  if (!run.bring_up.failure) {
    run.home_all = rig.run<master::HomeAllReport>(
        [&](auto done) { rig.master->home_all({{4, 5}, {1, 2, 3}}, std::nullopt, done); }, 600s);
    REQUIRE(run.home_all);
    if (run.home_all->complete()) {
      for (const auto& a : run.home_all->axes) {
        INFO(a.axis);
        // The drive agrees: homed in its own statusword, not only in the master's image.
        const auto& device = rig.robot->drive(a.node).device();
        CHECK(master::statusword_homed(device.statusword(),
                                       static_cast<std::int8_t>(device.mode_display())));
      }
    }
  }
  run.took = rig.executor.now() - start;
  run.bus = rig.bus.stats();
  return run;
}

canopen::SimBusOptions lossy(double drop, std::uint64_t seed) {
  canopen::SimBusOptions o;
  o.drop_probability = drop;
  o.seed = seed;
  return o;
}

}  // namespace

TEST_CASE("bus faults: home-all completes at 1 % and 5 % frame loss, for every seed",
          "[master][faults][homing]") {
  for (const double drop : {0.01, 0.05}) {
    for (std::uint64_t seed = 1; seed <= 20; ++seed) {
      INFO("drop " << drop << ", seed " << seed);
      const FaultyRun run = bring_up_and_home_all(lossy(drop, seed));
      INFO(run.failure().text());
      CHECK_FALSE(run.bring_up.failure);
      REQUIRE(run.home_all);
      CHECK(run.home_all->complete());
      CHECK(run.bus.dropped > 0);  // the faults were there
    }
  }
}

TEST_CASE("bus faults: at 20 % frame loss home-all completes or fails with a clear error, never hangs",
          "[master][faults][homing]") {
  int completed = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    INFO("drop 0.2, seed " << seed);
    const FaultyRun run = bring_up_and_home_all(lossy(0.2, seed));
    const master::Failure& f = run.failure();
    INFO(f.text());
    if (!f) {
      ++completed;
      continue;
    }
    // A failure names the node, what was wrong and what to do.
    CHECK(f.node >= 1);
    CHECK(f.node <= 5);
    CHECK_THAT(f.message, Catch::Contains(fmt::format("node {}", f.node)));
    CHECK_FALSE(f.hint.empty());
    const bool expected_kind = f.kind == FailureKind::MissingNode ||
                               f.kind == FailureKind::NodeLost ||
                               f.kind == FailureKind::StateTimeout ||
                               f.kind == FailureKind::HomingTimeout ||
                               f.kind == FailureKind::SdoFailed;
    CHECK(expected_kind);
    CHECK(run.took < 300s);
  }
  INFO(completed << " of 10 completed");
  SUCCEED();
}

TEST_CASE("bus faults: corrupted frames are retransmitted, delayed frames wait: home-all completes",
          "[master][faults][homing]") {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    SECTION("30 % of transmissions corrupted, seed " + std::to_string(seed)) {
      canopen::SimBusOptions o;
      o.corrupt_probability = 0.3;
      o.seed = seed;
      const FaultyRun run = bring_up_and_home_all(o);
      INFO(run.failure().text());
      CHECK_FALSE(run.failure());
      CHECK(run.home_all);
      CHECK(run.bus.corrupted > 0);
      CHECK(run.bus.abandoned == 0);
    }
    SECTION("20 % of frames delayed by up to 5 ms, seed " + std::to_string(seed)) {
      canopen::SimBusOptions o;
      o.delay_probability = 0.2;
      o.delay_max = std::chrono::microseconds(5000);
      o.seed = seed;
      const FaultyRun run = bring_up_and_home_all(o);
      INFO(run.failure().text());
      CHECK_FALSE(run.failure());
      CHECK(run.home_all);
      CHECK(run.bus.delayed > 0);
    }
  }
}

TEST_CASE("bus faults: a lost SDO frame is retried, and without retries the same loss fails",
          "[master][faults][sdo]") {
  // Node 1 (x) alone on the bus, which loses 5 % of frames: 100 reads per
  // setting. With none, some read loses its request or its answer; with 3
  // retries every read completes.
  for (const unsigned retries : {0U, 3U}) {
    INFO("sdo_retries " << retries);
    int failed = 0;
    for (std::uint64_t seed = 1; seed <= 10; ++seed) {
      RigOptions options;
      options.emulated = {1};
      options.bus = lossy(0.05, seed);
      options.master.sdo_retries = retries;
      Rig rig(options);
      rig.executor.run_for(100ms);  // the boot-up
      for (int i = 0; i < 10; ++i) {
        auto r = rig.run<canopen::SdoResult>(
            [&](auto done) { rig.master->sdo_read(1, 0x1000, 0, done); }, 10s);
        REQUIRE(r);
        if (!*r) {
          ++failed;
          CHECK(r->timed_out());
          CHECK(r->attempts == retries + 1);
        }
      }
    }
    if (retries == 0) {
      CHECK(failed > 0);  // the loss is there: a single attempt does not survive it
    } else {
      CHECK(failed == 0);
    }
  }
}

// ---- drive faults during homing --------------------------------------------

TEST_CASE("drive fault: a node reset during homing leaves the axis not homed, and homing again completes",
          "[master][faults][homing]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up({2}).failure);
  master::HomeRequest request;
  request.node = 2;
  REQUIRE(rig.home(request).complete);
  auto tool = rig.bus.attach("tool");  // another master resets node 2 during the second homing
  rig.executor.schedule_after(800ms, [&] {
    (void)tool->send(canopen::Frame::make(0x000, {0x81, 0x02}));
  });
  const auto r = rig.home(request);
  REQUIRE(r.failure.kind == FailureKind::NodeReset);
  CHECK_FALSE(r.complete);
  // The master and the drive agree: not homed (the reset forgot the home).
  auto status = rig.run<std::vector<master::NodeStatus>>(
      [&](auto done) { rig.master->status(done); });
  REQUIRE(status);
  const auto it = std::find_if(status->begin(), status->end(),
                               [](const master::NodeStatus& s) { return s.node == 2; });
  REQUIRE(it != status->end());
  CHECK(it->answered);
  CHECK_FALSE(it->homed);
  CHECK_FALSE(rig.robot->drive(2).device().firmware().homing().homed());
  // Bring the node up again and home it: it completes.
  REQUIRE_FALSE(rig.bring_up({2}).failure);
  const auto again = rig.home(request);
  INFO(again.failure.text());
  CHECK(again.complete);
  CHECK(rig.robot->drive(2).device().firmware().homing().homed());
}

TEST_CASE("drive fault: a missing index pulse ends homing with 0xFF08, its EMCY and a homing error",
          "[master][faults][homing]") {
  RigOptions options;
  options.tweak_drives = [](emulator::RobotSetup& s) {
    s.drives[0].axis.encoder.index_present = false;  // x: the encoder's Z channel is dead
  };
  Rig rig(options);
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  master::HomeRequest request;
  request.node = 1;  // method 3: switch, then the first index pulse
  const auto r = rig.home(request);
  REQUIRE(r.failure.kind == FailureKind::HomingError);
  CHECK(r.failure.node == 1);
  CHECK_THAT(r.failure.message, Catch::Contains("0x603F = 0xFF08"));
  CHECK_THAT(r.fault_text, Catch::Contains("EMCY 0xFF08"));
  CHECK(rig.robot->drive(1).device().error_code() == 0xFF08);
  CHECK_FALSE(rig.robot->drive(1).device().firmware().homing().homed());
  // A method without the index homes the same axis (the switch alone works),
  // started at once: the drive reports the error while still braking (0,0,1
  // comes at standstill) and refuses 0x6098 until then (docs/FAULTS.md), so
  // the master clears bit 4 and waits for standstill before writing 0x6098.
  CHECK(rig.robot->drive(1).device().firmware().homing().running());
  request.method = 19;
  const auto switch_only = rig.home(request);
  INFO(switch_only.failure.text());
  CHECK(switch_only.complete);
}

TEST_CASE("drive fault: an axis blocked by its end stop during homing is a following error 0xFF09",
          "[master][faults][homing]") {
  RigOptions options;
  options.tweak_drives = [](emulator::RobotSetup& s) {
    // x homes in + toward its switch at +2.3 deg; an obstacle (the hard stop) at -20 deg.
    s.drives[0].axis.hard_stop_positive_rad = emulator::degrees_to_rad(-20.0);
  };
  Rig rig(options);
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  master::HomeRequest request;
  request.node = 1;
  const auto r = rig.home(request);
  REQUIRE(r.failure.kind == FailureKind::HomingError);
  CHECK_THAT(r.failure.message, Catch::Contains("0x603F = 0xFF09"));
  CHECK_THAT(r.fault_text, Catch::Contains("EMCY 0xFF09"));
  CHECK(rig.robot->drive(1).truth().at_hard_stop);
  CHECK_FALSE(rig.robot->drive(1).device().firmware().homing().homed());
}

TEST_CASE("drive fault: an encoder count jump during homing is an encoder fault 0x7305, homing again completes",
          "[master][faults][homing]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  // x moves toward its switch at 18 deg/s: an index pulse every 0.2 s.
  rig.executor.schedule_after(800ms, [&] { rig.robot->drive(1).axis().inject_count_jump(500); });
  master::HomeRequest request;
  request.node = 1;
  const auto r = rig.home(request);
  REQUIRE(r.failure.kind == FailureKind::DriveFault);
  CHECK_THAT(r.failure.message, Catch::Contains("fault during homing"));
  CHECK_THAT(r.failure.message,
             Catch::Contains("0x603F = 0x7305 incremental sensor 1 fault (encoder)"));
  CHECK_THAT(r.fault_text, Catch::Contains("EMCY 0x7305"));
  CHECK(r.duration < 800ms + 400ms);  // found at the next index pulse
  CHECK_FALSE(rig.robot->drive(1).device().firmware().homing().homed());
  // The master resets the fault and homes again: the count is referenced anew.
  const auto again = rig.home(request);
  INFO(again.failure.text());
  CHECK(again.complete);
}
