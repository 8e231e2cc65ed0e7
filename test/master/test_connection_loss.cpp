// The connection between master and drives (issue 20, items 4-6), on the sim:
// bus in virtual time: a killed master stops the drives (its heartbeat, the
// drives' 0x1016 consumer and their 0x6007 reaction), life guarding and a
// lost bus do the same, a bus that goes away is named as such, and two
// devices answering as one node-ID are detected. docs/FAULTS.md lists each.

#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <memory>
#include <string>

#include "canopen/heartbeat_producer.hpp"
#include "canopen/life_guarding.hpp"
#include "canopen/service_driver.hpp"
#include "cia402/device_errors.hpp"
#include "cia402/drive_state.hpp"
#include "cia402/objects.hpp"
#include "master_rig.hpp"

using namespace std::chrono_literals;
using cia402::DriveState;
using emulator::AbortConnectionOption;
using master::FailureKind;
using test_master::Rig;
using test_master::RigOptions;

namespace {

constexpr std::array<int, 5> kAllNodes{1, 2, 3, 4, 5};

RigOptions with_abort_option(AbortConnectionOption option) {
  RigOptions o;
  o.tweak_drives = [option](emulator::RobotSetup& setup) {
    for (auto& d : setup.drives)
      d.device.abort_connection_option = option;
  };
  return o;
}

double demand_velocity(Rig& rig, std::uint8_t node) {
  return rig.robot->drive(node).axis().demand().velocity;
}

/// Runs until every drive homes and moves (bounded), as in the middle of home-all.
void run_until_all_homing(Rig& rig) {
  const bool moving = rig.executor.run_until(
      [&] {
        for (const int n : kAllNodes) {
          const auto& device = rig.robot->drive(static_cast<std::uint8_t>(n)).device();
          if (!device.firmware().homing().running() ||
              std::abs(demand_velocity(rig, static_cast<std::uint8_t>(n))) < 1000.0)
            return false;
        }
        return true;
      },
      rig.executor.now() + 20s);
  REQUIRE(moving);
}

}  // namespace

TEST_CASE("bring-up makes every drive consume the master's heartbeat (0x1016:1), release ends it",
          "[master][heartbeat]") {
  Rig rig;
  // The highest node-ID no axis uses: 127, COB-ID 0x77F.
  REQUIRE(rig.master->heartbeat_node_id() == 127);
  const auto up = rig.bring_up();
  INFO(up.failure.text());
  REQUIRE_FALSE(up.failure);
  for (const int n : kAllNodes) {
    INFO("node " << n);
    auto& od = rig.robot->drive(static_cast<std::uint8_t>(n)).dictionary();
    // CiA 301 §7.5.2.20: node-ID in bits 23..16, 500 ms (5 periods) in 15..0.
    CHECK(od.get<std::uint32_t>(0x1016, 1) == (127U << 16 | 500U));
    CHECK(od.get<std::int16_t>(cia402::od::k6007_abort_connection_option_code, 0) == 3);
  }
  rig.executor.run_for(1s);
  std::size_t heartbeats = 0;
  for (const auto& f : rig.recording->sent)
    if (f.id == 0x77F && f.len == 1 && f.data[0] == 0x05)  // operational
      ++heartbeats;
  CHECK(heartbeats >= 10);

  bool released = false;
  rig.master->release([&](const master::Failure& f) {
    CHECK_FALSE(f);
    released = true;
  });
  rig.executor.run_for(100ms);
  REQUIRE(released);
  for (const int n : kAllNodes)
    CHECK(
        rig.robot->drive(static_cast<std::uint8_t>(n)).dictionary().get<std::uint32_t>(0x1016, 1) ==
        0);
  // No heartbeat after release, and the drives go on as they were.
  const std::size_t sent = rig.recording->sent.size();
  rig.executor.run_for(1s);
  for (std::size_t i = sent; i < rig.recording->sent.size(); ++i)
    CHECK(rig.recording->sent[i].id != 0x77F);
  for (const int n : kAllNodes)
    CHECK(rig.robot->drive(static_cast<std::uint8_t>(n)).node().nmt_state() ==
          canopen::NmtState::Operational);
}

TEST_CASE(
    "a master killed during homing: every drive stops within the consumer time plus its stop ramp, "
    "per 0x6007",
    "[master][heartbeat][faults][homing]") {
  struct Case {
    AbortConnectionOption option;
    const char* name;
  };
  for (const Case c : {Case{AbortConnectionOption::NoAction, "0 no action"},
                       Case{AbortConnectionOption::Fault, "1 fault"},
                       Case{AbortConnectionOption::DisableVoltage, "2 disable voltage"},
                       Case{AbortConnectionOption::QuickStop, "3 quick stop"}}) {
    DYNAMIC_SECTION("0x6007 = " << c.name) {
      Rig rig(with_abort_option(c.option));
      REQUIRE_FALSE(rig.bring_up().failure);
      rig.master->home_all({{1, 2, 3, 4, 5}}, std::nullopt, [](const master::HomeAllReport&) {});
      run_until_all_homing(rig);

      // SIGKILL: the master's process is gone, nothing more leaves it.
      const auto killed = rig.executor.now();
      const auto consumer = std::chrono::milliseconds(rig.master->options().drive_heartbeat_consumer_ms);
      const auto period = std::chrono::milliseconds(rig.master->options().master_heartbeat_ms);
      REQUIRE(consumer == 500ms);
      rig.master.reset();
      rig.recording->set_cut(true);

      // The last heartbeat left at most one period (100 ms) before: no drive
      // may react before last heartbeat + 500 ms, i.e. not before killed + 400 ms.
      rig.executor.run_until(killed + consumer - period - 1ms);
      for (const int n : kAllNodes) {
        INFO("node " << n);
        CHECK(rig.robot->drive(static_cast<std::uint8_t>(n)).device().state() ==
              DriveState::OperationEnabled);
      }
      // Consumer time (500 ms) plus the stop ramp from the speed each drive
      // has now: 0x6085 quick stop deceleration for 1 and 3 (0x605E / 0x605A
      // quick stop ramp), the coast deceleration for 2 (the motor without
      // power); 2 ms of control cycles more.
      double ramp_s = 0.0;
      for (const int n : kAllNodes) {
        const auto& device = rig.robot->drive(static_cast<std::uint8_t>(n)).device();
        const double v = std::abs(demand_velocity(rig, static_cast<std::uint8_t>(n)));
        const double decel = c.option == AbortConnectionOption::DisableVoltage
                                 ? device.config().coast_deceleration
                                 : static_cast<double>(device.config().quick_stop_deceleration);
        ramp_s = std::max(ramp_s, v / decel);
      }
      INFO("longest stop ramp " << ramp_s << " s");
      const auto bound =
          killed + consumer +
          std::chrono::duration_cast<canopen::Duration>(std::chrono::duration<double>(ramp_s)) +
          2ms;
      rig.executor.run_until(bound);
      for (const int n : kAllNodes) {
        INFO("node " << n);
        auto& drive = rig.robot->drive(static_cast<std::uint8_t>(n));
        const auto& device = drive.device();
        const auto statusword =
            drive.dictionary().get<std::uint16_t>(cia402::od::k6041_statusword, 0);
        const auto velocity =
            drive.dictionary().get<std::int32_t>(cia402::od::k606c_velocity_actual_value, 0);
        INFO("statusword 0x" << std::hex << statusword);
        switch (c.option) {
          case AbortConnectionOption::NoAction:
            // The drive goes on homing as it was told.
            CHECK(device.state() == DriveState::OperationEnabled);
            CHECK(device.firmware().homing().running());
            break;
          case AbortConnectionOption::Fault:
            CHECK(device.state() == DriveState::Fault);
            CHECK(device.error_code() ==
                  cia402::code(cia402::DeviceErrorCode::LifeGuardOrHeartbeatError));
            CHECK(velocity == 0);
            CHECK(drive.axis().demand().at_rest);
            break;
          case AbortConnectionOption::DisableVoltage:
          case AbortConnectionOption::QuickStop:
            // Quick stop (0x605A = 2: quick stop ramp, then Switch on disabled),
            // or disable voltage (transition 9, the motor coasts).
            CHECK(device.state() == DriveState::SwitchOnDisabled);
            CHECK(velocity == 0);
            CHECK(drive.axis().demand().at_rest);
            CHECK_FALSE(device.firmware().homing().running());
            break;
        }
      }
    }
  }
}

TEST_CASE("life guarding lost and the bus lost: the drive's 0x6007 reaction",
          "[master][guarding][faults]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up().failure);
  for (const std::uint8_t n : {std::uint8_t{2}, std::uint8_t{3}}) {
    auto r = rig.run<master::Failure>(
        [&](auto done) { rig.master->drive_to(n, DriveState::OperationEnabled, done); });
    REQUIRE(r);
    REQUIRE_FALSE(*r);
  }

  SECTION("life guarding (0x100C x 0x100D) fails: quick stop") {
    // Node 2 guarded instead of heartbeat: 0x1017 = 0 (CiA 301 §7.2.8.3.2),
    // guard time 100 ms, life time factor 3; one guarding RTR, then none.
    auto& od = rig.robot->drive(2).dictionary();
    REQUIRE(od.set(0x1016, 1, std::uint32_t{0}) == canopen::SdoAbort::None);
    REQUIRE(od.set(0x1017, 0, std::uint16_t{0}) == canopen::SdoAbort::None);
    REQUIRE(od.set(canopen::od::k100C_guard_time, 0, std::uint16_t{100}) ==
            canopen::SdoAbort::None);
    REQUIRE(od.set(canopen::od::k100D_life_time_factor, 0, std::uint8_t{3}) ==
            canopen::SdoAbort::None);
    auto guard = rig.bus.attach("guard");
    REQUIRE_FALSE(guard->send(canopen::make_guarding_request(2)));
    const auto rtr = rig.executor.now();
    rig.executor.run_until(rtr + 290ms);
    CHECK(rig.robot->drive(2).device().state() == DriveState::OperationEnabled);
    rig.executor.run_until(rtr + 320ms);
    CHECK(rig.robot->drive(2).device().state() == DriveState::SwitchOnDisabled);
    CHECK(rig.robot->drive(3).device().state() == DriveState::OperationEnabled);
  }

  SECTION("the drive's bus goes away: quick stop, then fault with 0x7500 for 0x6007 = 1") {
    REQUIRE(rig.robot->drive(3).dictionary().set(cia402::od::k6007_abort_connection_option_code, 0,
                                                 std::int16_t{1}) == canopen::SdoAbort::None);
    rig.drive_buses.at(2)->set_cut(true);
    rig.drive_buses.at(3)->set_cut(true);
    rig.executor.run_for(5ms);  // the executor reports the link change; the reaction is at rest
    CHECK(rig.robot->drive(2).device().state() == DriveState::SwitchOnDisabled);
    CHECK(rig.robot->drive(3).device().state() == DriveState::Fault);
    CHECK(rig.robot->drive(3).device().error_code() ==
          cia402::code(cia402::DeviceErrorCode::CommunicationError));
    CHECK(rig.robot->drive(1).device().state() != DriveState::Fault);
  }
}

TEST_CASE(
    "the master's bus goes away during homing for good: after 10 s a BusError \"the bus went "
    "away\", not a lost drive",
    "[master][faults][homing]") {
  Rig rig(with_abort_option(AbortConnectionOption::NoAction));
  REQUIRE_FALSE(rig.bring_up().failure);
  std::optional<master::HomeAllReport> report;
  rig.master->home_all({{1, 2, 3, 4, 5}}, std::nullopt,
                       [&](const master::HomeAllReport& r) { report = r; });
  run_until_all_homing(rig);
  rig.recording->set_cut(true);  // the hub hung up on the master, and does not come back
  const auto cut_at = rig.executor.now();
  REQUIRE(rig.executor.run_until([&] { return report.has_value(); }, rig.executor.now() + 20s));
  // The master waits MasterOptions::bus_away_limit (10 s) for the bus, then ends the operation.
  CHECK(rig.executor.now() - cut_at >= 10s);
  CHECK(rig.executor.now() - cut_at <= 10s + 2 * master::Master::kLinkPoll);
  const master::Failure& f = report->failure;
  INFO(f.text());
  CHECK(f.kind == FailureKind::BusError);
  CHECK_THAT(f.message, Catch::StartsWith("the bus went away"));
  CHECK_THAT(f.message, Catch::Contains("disconnected"));
  CHECK_THAT(f.hint, Catch::Contains("the drives were not lost"));
}

TEST_CASE("two devices answering as node-ID 1: bring-up fails naming it, scan lists it",
          "[master][faults][duplicate]") {
  Rig rig;
  // A second drive set to node-ID 1 on the same bus.
  auto setup = *rig.setup.drive_for(1);
  emulator::EmulatedDrive twin(setup, rig.executor, rig.bus.attach("twin"),
                               test_support::null_logger());
  twin.power_on();
  rig.executor.run_for(10ms);

  SECTION("scan: the second answer to one SDO request") {
    auto found = rig.run<std::vector<master::ScanEntry>>([&](auto done) {
      rig.master->scan({1, 2, 3}, 100ms, done);
    });
    REQUIRE(found);
    REQUIRE(found->size() == 3);
    for (const auto& e : *found) {
      INFO("node " << int{e.node} << ": " << e.duplicate);
      if (e.node == 1)
        CHECK_THAT(e.duplicate, Catch::Contains("two answers to one request"));
      else
        CHECK(e.duplicate.empty());
    }
  }

  SECTION("bring-up: two boot-ups after one NMT reset communication") {
    const auto up = rig.bring_up();
    const master::Failure& f = up.failure;
    INFO(f.text());
    CHECK(f.kind == FailureKind::DuplicateNode);
    CHECK(f.node == 1);
    CHECK_THAT(f.message, Catch::Contains("two devices answer as node-ID 1"));
    CHECK_THAT(f.message, Catch::Contains("two boot-ups"));
    CHECK_THAT(f.message, Catch::Contains("ms apart after one NMT reset"));
    CHECK_THAT(f.hint, Catch::Contains("its own node-ID"));
  }
}

TEST_CASE(
    "one device per node-ID: no duplicate is reported, by bring-up or scan, on a lossy bus either",
    "[master][faults][duplicate]") {
  RigOptions o;
  o.bus.drop_probability = 0.05;  // lost requests and answers, retried: never a second answer
  o.bus.seed = 3;
  Rig rig(o);
  const auto up = rig.bring_up();
  INFO(up.failure.text());
  CHECK(up.failure.kind != FailureKind::DuplicateNode);
  auto found = rig.run<std::vector<master::ScanEntry>>([&](auto done) {
    rig.master->scan({1, 2, 3, 4, 5}, 100ms, done);
  });
  REQUIRE(found);
  for (const auto& e : *found) {
    INFO("node " << int{e.node});
    CHECK(e.duplicate.empty());
  }
}

TEST_CASE(
    "the master's bus away for 1 s during homing, then back: homing goes on (0x6007 = 0) or fails "
    "naming the outage",
    "[master][faults][homing][reconnect]") {
  for (const auto option : {AbortConnectionOption::NoAction, AbortConnectionOption::QuickStop}) {
    DYNAMIC_SECTION("0x6007 = " << static_cast<int>(option)) {
      Rig rig(with_abort_option(option));
      REQUIRE_FALSE(rig.bring_up().failure);
      std::optional<master::HomeAllReport> report;
      rig.master->home_all({{1, 2, 3, 4, 5}}, std::nullopt,
                           [&](const master::HomeAllReport& r) { report = r; });
      run_until_all_homing(rig);
      rig.recording->set_cut(true);  // the hub restarts: the master's endpoint is away for 1 s
      rig.executor.run_for(1s);
      CHECK_FALSE(report);  // nothing is judged while the bus is away
      // The drives lost the master's heartbeat: CiA 301 0x1029 put them in Pre-operational.
      CHECK(rig.robot->drive(1).node().nmt_state() == canopen::NmtState::PreOperational);
      rig.recording->set_cut(false);
      REQUIRE(rig.executor.run_until([&] { return report.has_value(); }, rig.executor.now() + 60s));
      INFO(report->failure.text());
      CHECK(rig.sink->contains("the bus is back after"));
      // After the bus came back the master started the nodes again (NMT start).
      CHECK(rig.robot->drive(1).node().nmt_state() == canopen::NmtState::Operational);
      if (option == AbortConnectionOption::NoAction) {
        CHECK(report->complete());
        for (const auto& a : report->axes)
          CHECK(a.complete);
      } else {
        CHECK(report->failure.kind == FailureKind::BusError);
        CHECK_THAT(report->failure.message, Catch::StartsWith("the bus went away for 1."));
        CHECK_THAT(report->failure.message, Catch::Contains("came back"));
        CHECK_THAT(report->failure.message, Catch::Contains("Switch on disabled"));
      }
    }
  }
}

TEST_CASE(
    "a second producer of node 3's heartbeat: two devices on node-ID 3, the homing of node 3 fails "
    "naming it",
    "[master][faults][duplicate][heartbeat]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up().failure);
  // Another device sends node 3's heartbeat too (0x703 every 100 ms, operational).
  auto impostor_bus = rig.bus.attach("impostor");
  canopen::ServiceDriver impostor_driver(rig.executor, *impostor_bus, nullptr);
  canopen::HeartbeatProducer impostor(3, 100, nullptr);
  impostor_driver.add(impostor);
  impostor.set_state(canopen::NmtState::Operational, rig.executor.now());
  impostor_driver.poke();
  rig.executor.run_for(1500ms);  // more than one window of 10 periods
  CHECK(rig.sink->contains("two devices answer as node-ID 3 (heartbeats of two producers"));
  CHECK_FALSE(rig.sink->contains("two devices answer as node-ID 1"));

  master::HomeRequest request;
  request.node = 3;
  const auto r = rig.home(request);
  INFO(r.failure.text());
  CHECK(r.failure.kind == FailureKind::DuplicateNode);
  CHECK(r.failure.node == 3);
  CHECK_THAT(r.failure.message, Catch::Contains("heartbeats of two producers"));
  // Node 1 is still homed as usual.
  request.node = 1;
  CHECK(rig.home(request).complete);
}
