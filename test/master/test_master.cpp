// The master against the emulated robot (examples/robot.toml: five drives,
// nodes 1-5), SimExecutor + SimBus, virtual time.

#include <algorithm>
#include <catch2/catch.hpp>

#include "cia402/drive_state.hpp"
#include "cia402/objects.hpp"
#include "master_rig.hpp"

using namespace std::chrono_literals;
using master::FailureKind;
using test_master::Rig;
using test_master::RigOptions;

namespace {

/// The index in the captured log of the first line containing `text` (npos if none).
std::size_t log_index(test_support::CapturingSink& sink, std::string_view text) {
  const auto lines = sink.lines();
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].text.find(text) != std::string::npos)
      return i;
  }
  return std::string::npos;
}

}  // namespace

TEST_CASE(
    "bring-up: reset communication, boot-ups, identity, PDO map, heartbeat, start, first TPDOs",
    "[master][e2e]") {
  Rig rig;
  const auto report = rig.bring_up();
  INFO(report.failure.text());
  REQUIRE_FALSE(report.failure);
  REQUIRE(report.nodes.size() == 5);
  for (const auto& n : report.nodes) {
    INFO("node " << int{n.node});
    CHECK(n.booted);
    CHECK(n.device_type == cia402::od::kDeviceTypeServoDrive);
    CHECK(n.identity.serial_number == n.node);  // the emulator's serial number is its node-ID
    CHECK(n.remapped_tpdos.empty());            // the drives' default map is the master's
    // The drive runs the configured heartbeat and is operational.
    CHECK(rig.robot->drive(n.node).dictionary().get<std::uint16_t>(0x1017, 0) == 100);
    CHECK(rig.robot->drive(n.node).dictionary().get<std::int8_t>(0x6098, 0) ==
          rig.setup.settings.axis_by_node(n.node)->homing.method);
    const auto* d = rig.master->image().drive(n.node);
    REQUIRE(d != nullptr);
    CHECK(d->has_position());
    CHECK(d->position_actual == rig.drive_position(n.node));
  }
  // Before homing the incremental encoder counts from its power-on point (x
  // is parked at -30 deg, reading 0); the image shows it without an SDO read.
  REQUIRE(rig.master->position_deg(1));
  CHECK(*rig.master->position_deg(1) == Approx(0.0));
  CHECK(rig.recording->sdo_reads(1, 0x6064) == 0);
  // A second bring-up works on a running network as well.
  CHECK_FALSE(rig.bring_up({2}).failure);
}

TEST_CASE("bring-up: a drive with another PDO map is mapped again by SDO", "[master][e2e][pdo]") {
  RigOptions options;
  // Node 3 was commissioned with the touch probe in TPDO3 (0x60B9, 0x60BA, 0x60D5).
  options.tweak_drives = [](emulator::RobotSetup& s) {
    s.drives[2].device.pdo.tpdo3 = emulator::Tpdo3Content::TouchProbe1;
  };
  Rig rig(options);
  auto& od = rig.robot->drive(3).dictionary();
  CHECK(od.get<std::uint32_t>(0x1A02, 2) != 0x60FD0020);
  const auto report = rig.bring_up();
  INFO(report.failure.text());
  REQUIRE_FALSE(report.failure);
  CHECK(report.nodes[2].remapped_tpdos == std::vector<std::uint8_t>{3});
  CHECK(report.nodes[1].remapped_tpdos.empty());
  CHECK(od.get<std::uint32_t>(0x1802, 1) == 0x383);
  CHECK(od.get<std::uint8_t>(0x1A02, 0) == 2);
  CHECK(od.get<std::uint32_t>(0x1A02, 2) == 0x60FD0020);
  // TPDO3 now carries the digital inputs into the image.
  rig.executor.run_for(200ms);
  CHECK(rig.master->image().drive(3)->received[2] > 0);
  CHECK(rig.master->image().drive(3)->digital_inputs == od.get<std::uint32_t>(0x60FD, 0));
}

TEST_CASE("bring-up: a missing node is named in the time-out", "[master][e2e]") {
  RigOptions options;
  options.emulated = {1, 2, 3, 4};  // node 5 (b) is configured but not on the bus
  Rig rig(options);
  const auto report = rig.bring_up();
  REQUIRE(report.failure.kind == FailureKind::MissingNode);
  CHECK(report.failure.node == 5);
  CHECK_THAT(report.failure.message, Catch::Contains("no boot-up from node 5 (b)"));
  CHECK_THAT(report.failure.hint, Catch::Contains("ds402-master scan"));
  CHECK(report.duration == rig.master->options().boot_up_timeout);
  CHECK(report.nodes[0].booted);
  CHECK_FALSE(report.nodes[4].booted);
}

TEST_CASE("state machine: to Operation enabled and back, a fault reset and read out",
          "[master][e2e][402]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up().failure);
  auto& device = rig.robot->drive(2).device();
  const auto to = [&](cia402::DriveState s) {
    auto r = rig.run<master::Failure>([&](auto done) { rig.master->drive_to(2, s, done); });
    REQUIRE(r);
    UNSCOPED_INFO(r->text());
    return *r;
  };
  CHECK_FALSE(to(cia402::DriveState::OperationEnabled));
  CHECK(device.state() == cia402::DriveState::OperationEnabled);
  CHECK_FALSE(to(cia402::DriveState::SwitchedOn));
  CHECK(device.state() == cia402::DriveState::SwitchedOn);
  CHECK_FALSE(to(cia402::DriveState::SwitchOnDisabled));
  CHECK(device.state() == cia402::DriveState::SwitchOnDisabled);

  rig.robot->drive(2).raise_fault(0x7305, canopen::ErrorRegister::Generic);
  rig.executor.run_for(50ms);
  CHECK(device.state() == cia402::DriveState::Fault);
  CHECK_FALSE(to(cia402::DriveState::OperationEnabled));
  CHECK(device.state() == cia402::DriveState::OperationEnabled);
  CHECK(rig.sink->contains("0x603F = 0x7305 incremental sensor 1 fault (encoder)"));
  CHECK(rig.sink->contains("EMCY 0x7305"));
}

TEST_CASE("home one axis with the drive's method: Home complete, from the TPDOs",
          "[master][e2e][homing]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up().failure);
  const std::size_t before = rig.recording->sent.size();
  master::HomeRequest request;
  request.node = 1;
  const auto r = rig.home(request);
  INFO(r.failure.text());
  REQUIRE(r.complete);
  CHECK(r.summary() == "Home complete");
  CHECK(r.method == 3);
  CHECK(r.duration > 1s);  // 32 deg at 18 deg/s, and the slow return
  CHECK(r.duration < r.timeout);
  CHECK(r.home_offset_counts == 0);
  CHECK(r.position_counts == rig.drive_position(1));
  // It stops beyond the home point by the braking distance at Vz (well under one index period).
  CHECK(std::abs(r.position_deg) < 3.6);
  REQUIRE(r.index_distance);
  // robot.toml puts the switch release mid-way between two index pulses.
  CHECK(r.index_distance->fraction_of_period == Approx(0.5).margin(0.1));
  CHECK_FALSE(r.index_distance->too_close);
  // The drive is homed, and the truth agrees: the home is the index at 0 deg.
  const auto* d = rig.master->image().drive(1);
  CHECK(master::statusword_homed(d->statusword, d->mode_display));
  CHECK(rig.robot->drive(1).device().state() == cia402::DriveState::OperationEnabled);
  // Watched through the TPDOs: never an SDO read of the statusword.
  CHECK(rig.recording->sdo_reads(1, 0x6041, before) == 0);
  CHECK(rig.sink->contains("node 1 (x): Home complete (method 3"));
}

TEST_CASE("home-all (F8): every axis, in the configured groups, one report each",
          "[master][e2e][homing]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up().failure);
  const auto r = rig.home_all({{4, 5}, {1, 2, 3}});
  INFO(r.failure.text());
  REQUIRE(r.complete());
  REQUIRE(r.axes.size() == 5);
  std::vector<std::uint8_t> order;
  for (const auto& a : r.axes) {
    INFO(a.axis);
    order.push_back(a.node);
    CHECK(a.complete);
    CHECK(a.summary() == "Home complete");
    CHECK(a.position_counts == rig.drive_position(a.node));
    CHECK(std::abs(a.position_deg) < 3.6);
    REQUIRE(a.index_distance);
    const auto* d = rig.master->image().drive(a.node);
    CHECK(master::statusword_homed(d->statusword, d->mode_display));
  }
  CHECK(order == std::vector<std::uint8_t>{4, 5, 1, 2, 3});
  // The second group started only after the first had completed.
  const auto a_done = log_index(*rig.sink, "node 4 (a): Home complete");
  const auto b_done = log_index(*rig.sink, "node 5 (b): Home complete");
  const auto x_start = log_index(*rig.sink, "node 1 (x): homing with method");
  REQUIRE(x_start != std::string::npos);
  CHECK(a_done < x_start);
  CHECK(b_done < x_start);
  CHECK(rig.sink->contains("home-all: Home complete, 5 axes"));
}

TEST_CASE("homing error: no home switch, the axis runs into a limit, the others are halted",
          "[master][e2e][homing]") {
  RigOptions options;
  options.tweak_drives = [](emulator::RobotSetup& s) {
    // x: no home switch, parked 5 deg below its positive limit: method 3 runs into it at once.
    auto& x = s.drives[0].axis;
    x.home.present = false;
    x.initial_position_rad = emulator::degrees_to_rad(165.0);
  };
  Rig rig(options);
  REQUIRE_FALSE(rig.bring_up().failure);
  const auto r = rig.home_all({{1, 2, 3, 4, 5}});
  REQUIRE_FALSE(r.complete());
  CHECK(r.failure.kind == FailureKind::HomingError);
  CHECK(r.failure.node == 1);
  CHECK_THAT(r.failure.message,
             Catch::Contains("0xFF04 homing error: a limit switch the method does not use"));
  const auto& x = r.axes[0];
  CHECK_FALSE(x.complete);
  CHECK_THAT(x.fault_text, Catch::Contains("EMCY 0xFF04"));
  for (std::size_t i = 1; i < r.axes.size(); ++i) {
    INFO(r.axes[i].axis);
    CHECK_FALSE(r.axes[i].complete);
    CHECK(r.axes[i].failure.kind == FailureKind::Halted);
    CHECK_THAT(r.axes[i].failure.message, Catch::Contains("halted because node 1 (x) failed"));
    // Halt (bit 8) stopped the drive, then bit 4 fell (HomingRun::fail): the
    // procedure is interrupted at standstill, not homed; an axis the failure
    // reached before its homing started was never started.
    const auto* d = rig.master->image().drive(r.axes[i].node);
    CHECK_FALSE(master::statusword_homed(d->statusword, d->mode_display));
    const auto state = rig.robot->drive(r.axes[i].node).device().firmware().homing().state();
    INFO("homing state " << emulator::to_string(state));
    CHECK((state == emulator::HomingState::Interrupted || state == emulator::HomingState::Idle));
  }
}

TEST_CASE("homing time-out: interrupted, reported with what to do", "[master][e2e][homing]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  master::HomeRequest request;
  request.node = 1;
  request.timeout = 500ms;  // x needs about 2 s to reach its switch
  const auto r = rig.home(request);
  REQUIRE(r.failure.kind == FailureKind::HomingTimeout);
  CHECK(r.duration == 500ms);
  CHECK_THAT(r.failure.message, Catch::Contains("did not finish within 0.500 s"));
  CHECK_THAT(r.failure.hint, Catch::Contains("--timeout"));
  // Bit 4 fell: the drive stops and reports 0,0,1 (interrupted), not homed.
  rig.executor.run_for(1s);
  const std::uint16_t sw = rig.robot->drive(1).device().statusword();
  CHECK((sw & 0x3400) == 0x0400);
}

TEST_CASE("fault during homing: reported with 0x603F and the EMCY in words",
          "[master][e2e][homing]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  rig.executor.schedule_after(800ms, [&] {
    rig.robot->drive(1).raise_fault(0x7305, canopen::ErrorRegister::Generic);
  });
  master::HomeRequest request;
  request.node = 1;
  const auto r = rig.home(request);
  REQUIRE(r.failure.kind == FailureKind::DriveFault);
  CHECK_THAT(r.failure.message, Catch::Contains("fault during homing"));
  CHECK_THAT(r.failure.message,
             Catch::Contains("0x603F = 0x7305 incremental sensor 1 fault (encoder)"));
  CHECK_THAT(r.fault_text, Catch::Contains("EMCY 0x7305"));
  // The next homing resets the fault first and completes.
  const auto again = rig.home(request);
  INFO(again.failure.text());
  CHECK(again.complete);
}

TEST_CASE("node reset during homing: seen by its boot-up", "[master][e2e][homing]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up({1, 2}).failure);
  auto tool = rig.bus.attach("tool");  // another master resets node 2
  rig.executor.schedule_after(800ms, [&] {
    (void)tool->send(canopen::Frame::make(0x000, {0x81, 0x02}));
  });
  master::HomeRequest request;
  request.node = 2;
  const auto r = rig.home(request);
  REQUIRE(r.failure.kind == FailureKind::NodeReset);
  CHECK(r.failure.node == 2);
  CHECK_THAT(r.failure.message, Catch::Contains("boot-up during homing"));
  CHECK_THAT(r.failure.message, Catch::Contains("no longer referenced"));
  CHECK(r.duration > 800ms);
  CHECK(r.duration < 900ms);
}

TEST_CASE("node lost during homing: no TPDO for 3 event timers", "[master][e2e][homing]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  auto tool = rig.bus.attach("tool");
  rig.executor.schedule_after(800ms, [&] {
    (void)tool->send(canopen::Frame::make(0x000, {0x02, 0x01}));  // NMT stop: no PDOs, no SDO
  });
  master::HomeRequest request;
  request.node = 1;
  const auto r = rig.home(request);
  REQUIRE(r.failure.kind == FailureKind::NodeLost);
  CHECK(r.duration <= 800ms + 300ms + 10ms);
  CHECK_THAT(r.failure.message, Catch::Contains("node 1 (x): lost during homing"));
  CHECK_FALSE(r.failure.hint.empty());
  // The drive went on homing on its own (NMT stopped silences PDOs, not the
  // application) and refuses 0x6098 while it does (0x08000022): the master
  // does not interrupt a procedure it lost contact with (docs/FAULTS.md).
  rig.executor.run_until([&] { return !rig.robot->drive(1).device().firmware().homing().running(); },
                         rig.executor.now() + 60s);
  const auto up = rig.bring_up({1});  // reset communication, start again
  INFO(up.failure.text());
  REQUIRE_FALSE(up.failure);
  const auto again = rig.home(request);
  INFO(again.failure.text());
  CHECK(again.complete);
}

TEST_CASE(
    "every TPDO of a node lost for 0.6 s while its heartbeat says Operational: a warning, not a "
    "lost node, and the homing completes",
    "[master][e2e][homing][faults]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  bool dropping = false;
  // TPDO1..4 of node 1 (COB-IDs 0x181, 0x281, 0x381, 0x481), lost at the master only.
  rig.recording->drop_received = [&](const canopen::Frame& f) {
    const std::uint32_t function = f.id >> 7;
    return dropping && (f.id & 0x7F) == 1 && (function == 3 || function == 5 || function == 7 || function == 9);
  };
  rig.executor.schedule_after(800ms, [&] { dropping = true; });
  rig.executor.schedule_after(1400ms, [&] { dropping = false; });
  master::HomeRequest request;
  request.node = 1;
  const auto r = rig.home(request);
  INFO(r.failure.text());
  CHECK(r.complete);
  // The image judges a node silent when every monitored TPDO is overdue; it names the last one.
  CHECK(rig.sink->contains("node 1 (x): no TPDO2 for 0.300 s, but its heartbeat comes: not lost"));
  CHECK(rig.sink->contains("node 1 (x): TPDOs back"));
  CHECK_FALSE(rig.sink->contains("node lost"));
}

TEST_CASE("bring-up: the 0x1018 identity of the configuration is checked, a mismatch named",
          "[master][e2e]") {
  cia402::RobotSettings settings = test_master::paper_setup().settings;
  REQUIRE(settings.axes[0].product_code == 0x402U);  // examples/robot.toml: the emulated drive's
  {
    RigOptions options;
    options.emulated = {1};
    options.master.expected_identity = master::expected_identities(settings);
    REQUIRE(options.master.expected_identity.at(1).product_code == 0x402U);
    CHECK(options.master.expected_identity.at(1).vendor_id == 0U);  // not configured: not checked
    Rig rig(options);
    const auto report = rig.bring_up({1});
    INFO(report.failure.text());
    CHECK_FALSE(report.failure);
  }
  settings.axes[0].product_code = 0x1234;
  RigOptions options;
  options.emulated = {1};
  options.master.expected_identity = master::expected_identities(settings);
  Rig rig(options);
  const auto report = rig.bring_up({1});
  REQUIRE(report.failure.kind == FailureKind::WrongDevice);
  CHECK(report.failure.node == 1);
  CHECK_THAT(report.failure.message,
             Catch::Contains("node 1 (x): product code (0x1018:02) is 0x00000402, the "
                             "configuration expects 0x00001234"));
  CHECK_THAT(report.failure.hint, Catch::Contains("product_code"));
}

TEST_CASE("bring-up: the serial number of the configuration is checked too (another drive on the node-ID)",
          "[master][e2e]") {
  cia402::RobotSettings settings = test_master::paper_setup().settings;
  REQUIRE(settings.axes[0].serial_number == 1U);  // examples/robot.toml
  settings.axes[0].serial_number = 77;
  RigOptions options;
  options.emulated = {1};
  options.master.expected_identity = master::expected_identities(settings);
  CHECK(options.master.expected_identity.at(1).serial_number == 77U);
  Rig rig(options);
  const auto report = rig.bring_up({1});
  REQUIRE(report.failure.kind == FailureKind::WrongDevice);
  CHECK_THAT(report.failure.message,
             Catch::Contains("node 1 (x): serial number (0x1018:04) is 0x00000001, the configuration expects "
                             "0x0000004D"));
  CHECK_THAT(report.failure.hint, Catch::Contains("serial_number"));
}

TEST_CASE("statusword bit 15 position referenced: homed in every mode, lost with a reset",
          "[master][e2e][homing][402]") {
  RigOptions options;
  options.emulated = {1};
  Rig rig(options);
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  auto& device = rig.robot->drive(1).device();
  CHECK((device.statusword() & 0x8000) == 0);  // not homed since power-on
  master::HomeRequest request;
  request.node = 1;
  REQUIRE(rig.home(request).complete);
  CHECK((device.statusword() & 0x8000) != 0);
  // Profile velocity: bits 12/13 mean something else, bit 15 still says homed.
  auto done = rig.run<master::Failure>([&](auto d) {
    rig.master->sdo_write(1, 0x6060, 0, {0x03}, [d](const canopen::SdoResult& r) {
      d(r ? master::Failure{} : master::Failure{FailureKind::SdoFailed, 1, "0x6060", ""});
    });
  });
  REQUIRE(done);
  REQUIRE_FALSE(*done);
  rig.executor.run_for(300ms);
  auto status = rig.run<std::vector<master::NodeStatus>>(
      [&](auto d) { rig.master->status(d); });
  REQUIRE(status);
  CHECK((*status)[0].mode_display == 3);
  CHECK((*status)[0].homed);
  const auto* image = rig.master->image().drive(1);
  CHECK(master::statusword_homed(image->statusword, image->mode_display));
  // NMT reset node: the position is no longer referenced.
  rig.master->nmt(canopen::NmtCommand::ResetNode, 1);
  rig.executor.run_for(500ms);
  CHECK((device.statusword() & 0x8000) == 0);
  status = rig.run<std::vector<master::NodeStatus>>([&](auto d) { rig.master->status(d); });
  REQUIRE(status);
  CHECK((*status)[0].answered);
  CHECK_FALSE((*status)[0].homed);
}

TEST_CASE("the switch-to-index distance is reported for methods that home on an index only",
          "[master][homing]") {
  Rig rig;
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  master::HomeRequest request;
  request.node = 1;
  // Method 19 (x's switch alone): the drive's 0x2000 edge-to-index measurement
  // says nothing about this home, the master does not read or judge it.
  request.method = 19;
  const std::size_t before = rig.recording->sent.size();
  const auto switch_only = rig.home(request);
  INFO(switch_only.failure.text());
  REQUIRE(switch_only.complete);
  CHECK_FALSE(switch_only.index_distance);
  CHECK(rig.recording->sdo_reads(1, 0x2000, before) == 0);
  // Method 3 (the same switch, then the index): measured and judged.
  request.method = 3;
  const std::size_t again = rig.recording->sent.size();
  const auto with_index = rig.home(request);
  INFO(with_index.failure.text());
  REQUIRE(with_index.complete);
  REQUIRE(with_index.index_distance);
  CHECK(rig.recording->sdo_reads(1, 0x2000, again) > 0);
}
