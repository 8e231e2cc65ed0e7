// PLCopen homing function blocks against the emulated robot (virtual time):
// each procedure, master-driven, lands on the same home as the CiA 402 method
// it corresponds to; Execute edges, aborts and errors as PLCopen defines them.

#include <catch2/catch.hpp>
#include <cmath>
#include <functional>
#include <memory>
#include <numbers>

#include "cia402/homing_geometry.hpp"
#include "master/plcopen/admin.hpp"
#include "master/plcopen/homing.hpp"
#include "master_rig.hpp"

using namespace std::chrono_literals;
namespace plc = master::plcopen;
using plc::Direction;
using plc::ErrorId;
using plc::Execution;
using plc::ExecutionPreference;
using Signal = cia402::HomingSignal;
using SwitchGeometry = cia402::HomeSwitchGeometry;
using plc::SwitchMode;
using test_master::Rig;
using test_master::RigOptions;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// Switches without repeatability error, so that two homings on the same
/// edge can agree to a count (the hysteresis stays: direction matters).
void exact_switches(emulator::RobotSetup& setup) {
  for (auto& d : setup.drives) {
    d.axis.home.sw.characteristics.repeatability_m = 0.0;
    d.axis.negative_limit.sw.characteristics.repeatability_m = 0.0;
    d.axis.positive_limit.sw.characteristics.repeatability_m = 0.0;
  }
}

/// The rig with `node` brought up and the PLCopen axis powered.
struct PlcRig {
  explicit PlcRig(std::uint8_t node, std::function<void(emulator::RobotSetup&)> tweak = {})
      : rig(options(node, std::move(tweak))), axis(*rig.master, node, rig.logger), power(axis) {
    const auto up = rig.bring_up({node});
    REQUIRE_FALSE(up.failure);
    power.enable = true;
    REQUIRE(cycle_until([&] { return power.status(); }, 5s));
    REQUIRE(axis.state() == plc::AxisState::Standstill);
  }
  static RigOptions options(std::uint8_t node, std::function<void(emulator::RobotSetup&)> tweak) {
    RigOptions o;
    o.emulated = {node};
    o.tweak_drives = [tweak](emulator::RobotSetup& s) {
      exact_switches(s);
      if (tweak)
        tweak(s);
    };
    // The master is told the robot the drives are (same file).
    o.tweak_master = [](cia402::RobotSettings&) {};
    return o;
  }

  /// PLC task: every 2 ms of virtual time, `each` is called (the blocks' update()).
  bool cycle_until(const std::function<bool()>& done, canopen::Duration limit,
                   const std::function<void()>& each = {}) {
    const auto end = rig.executor.now() + limit;
    while (rig.executor.now() < end) {
      rig.executor.run_for(2ms);
      power.update();
      if (each)
        each();
      if (done())
        return true;
    }
    return false;
  }

  /// Runs `block` from a rising edge of Execute to Done / Error / CommandAborted.
  void run(plc::Block& block, canopen::Duration limit = 120s) {
    block.execute = true;
    const bool ended = cycle_until([&] { return block.done() || block.error() || block.command_aborted(); }, limit,
                                   [&] { block.update(); });
    INFO(block.name() << " error " << plc::to_string(block.error_id()) << ": " << block.outputs().error_text);
    REQUIRE(ended);
  }

  /// Where the home (the point 0x6064 reads 0) truly is, in encoder counts.
  double true_zero() {
    rig.executor.run_for(50ms);
    const auto& drive = rig.robot->drive(axis.node());
    return std::floor(drive.truth().counts) - rig.drive_position(axis.node());
  }

  Rig rig;
  plc::Axis axis;
  plc::McPower power;
};

/// The home the drive's own method gives.
double cia402_zero(std::uint8_t node, std::int8_t method, const std::function<void(emulator::RobotSetup&)>& tweak) {
  PlcRig r(node, tweak);
  // With the PLCopen blocks' default SetPosition: the configured method's 0x607C.
  master::HomeRequest request;
  request.node = node;
  request.method = method;
  const auto& axis = r.rig.setup.settings.axes[node - 1];
  request.home_offset = cia402::home_offset_for(axis, axis.homing.method);
  const auto report = r.rig.home(request);
  INFO(report.summary());
  REQUIRE(report.complete);
  return r.true_zero();
}

/// The cam switch of the tests: [1 deg, 5 deg] on axis x (node 1), parked at -30 deg.
void cam_switch(emulator::RobotSetup& s) {
  auto& home = s.drives[0].axis.home;
  home.geometry = cia402::HomeSwitchGeometry::Cam;
  home.lower_rad = 1.0 * kDeg;
  home.upper_rad = 5.0 * kDeg;
}

struct Case {
  std::uint8_t node;
  const char* geometry_name;
  std::optional<SwitchGeometry> geometry;
  std::function<void(emulator::RobotSetup&)> tweak;
  Direction direction;
  SwitchMode mode;
  std::int8_t method;  ///< without index; the index variant is method - 16
};

}  // namespace

TEST_CASE("PLCopen table: procedures map onto the CiA 402 methods (docs/HOMING.md)", "[plcopen][homing]") {
  using plc::cia402_method_for;
  using plc::crossing_of;
  const auto m = [](Direction d, SwitchMode s, std::optional<SwitchGeometry> g, bool index = false) {
    return cia402_method_for(Signal::HomeSwitch, crossing_of(d, s), g, index);
  };
  CHECK(m(Direction::Positive, SwitchMode::EdgeOffInverse, SwitchGeometry::Positive) == 19);
  CHECK(m(Direction::Positive, SwitchMode::EdgeOn, SwitchGeometry::Positive) == 20);
  CHECK(m(Direction::Positive, SwitchMode::EdgeOffInverse, SwitchGeometry::Positive, true) == 3);
  CHECK(m(Direction::Positive, SwitchMode::EdgeSwitchPositive, SwitchGeometry::Positive, true) == 4);
  CHECK(m(Direction::Negative, SwitchMode::EdgeOffInverse, SwitchGeometry::Negative) == 21);
  CHECK(m(Direction::Negative, SwitchMode::EdgeOn, SwitchGeometry::Negative, true) == 6);
  CHECK(m(Direction::Positive, SwitchMode::EdgeOffInverse, SwitchGeometry::Cam) == 23);
  CHECK(m(Direction::Positive, SwitchMode::EdgeOn, SwitchGeometry::Cam) == 24);
  CHECK(m(Direction::Positive, SwitchMode::EdgeOnInverse, SwitchGeometry::Cam) == 25);
  CHECK(m(Direction::Positive, SwitchMode::EdgeOff, SwitchGeometry::Cam, true) == 10);
  CHECK(m(Direction::Negative, SwitchMode::EdgeOffInverse, SwitchGeometry::Cam) == 27);
  CHECK(m(Direction::Negative, SwitchMode::EdgeOn, SwitchGeometry::Cam) == 28);
  CHECK(m(Direction::Negative, SwitchMode::EdgeOnInverse, SwitchGeometry::Cam) == 29);
  CHECK(m(Direction::SwitchNegative, SwitchMode::EdgeOff, SwitchGeometry::Cam, true) == 14);
  // No exact method: a search away from a half-range switch (needs limit
  // reversal), On/Off at search speed, an unknown geometry.
  CHECK_FALSE(m(Direction::Negative, SwitchMode::EdgeOffInverse, SwitchGeometry::Positive));
  CHECK_FALSE(m(Direction::Positive, SwitchMode::On, SwitchGeometry::Positive));
  CHECK_FALSE(m(Direction::Positive, SwitchMode::EdgeOn, std::nullopt));
  const auto limit = [](Signal s, Direction d, SwitchMode mode, bool index) {
    return cia402_method_for(s, crossing_of(d, mode), std::nullopt, index);
  };
  CHECK(limit(Signal::NegativeLimit, Direction::Negative, SwitchMode::EdgeOffInverse, false) == 17);
  CHECK(limit(Signal::PositiveLimit, Direction::Positive, SwitchMode::EdgeOffInverse, true) == 2);
  CHECK_FALSE(limit(Signal::NegativeLimit, Direction::Negative, SwitchMode::EdgeOn, false));
}

TEST_CASE("PLCopen HomeAbsSwitch master-driven gives the CiA 402 method's home on every switch geometry",
          "[plcopen][homing][e2e]") {
  const std::vector<Case> cases{
      {1, "positive", SwitchGeometry::Positive, {}, Direction::Positive, SwitchMode::EdgeOffInverse, 19},
      {1, "positive", SwitchGeometry::Positive, {}, Direction::Positive, SwitchMode::EdgeOn, 20},
      {2, "negative", SwitchGeometry::Negative, {}, Direction::Negative, SwitchMode::EdgeOffInverse, 21},
      {2, "negative", SwitchGeometry::Negative, {}, Direction::Negative, SwitchMode::EdgeOn, 22},
      {1, "cam", SwitchGeometry::Cam, cam_switch, Direction::Positive, SwitchMode::EdgeOn, 24},
      {1, "cam", SwitchGeometry::Cam, cam_switch, Direction::Positive, SwitchMode::EdgeOff, 26},
      {1, "cam", SwitchGeometry::Cam, cam_switch, Direction::Negative, SwitchMode::EdgeOnInverse, 29},
  };
  for (const auto& c : cases) {
    for (const bool index : {false, true}) {
      const auto method = static_cast<std::int8_t>(index ? c.method - 16 : c.method);
      DYNAMIC_SECTION(c.geometry_name << " switch, " << plc::to_string(c.direction) << ", "
                                      << plc::to_string(c.mode) << ": method " << int{method}) {
        const double expected = cia402_zero(c.node, method, c.tweak);
        PlcRig r(c.node, c.tweak);
        std::unique_ptr<plc::Procedure> p;
        if (index) {
          auto rp = std::make_unique<plc::HomeRefPulse>(r.axis);
          rp->reference = plc::HomeRefPulse::Reference::HomeSwitch;
          rp->in.direction = c.direction;
          rp->in.switch_mode = c.mode;
          rp->geometry = c.geometry;
          p = std::move(rp);
        } else {
          auto as = std::make_unique<plc::HomeAbsSwitch>(r.axis);
          as->in.direction = c.direction;
          as->in.switch_mode = c.mode;
          as->geometry = c.geometry;
          p = std::move(as);
        }
        p->preference = ExecutionPreference::MasterDriven;
        r.run(*p);
        REQUIRE(p->done());
        CHECK(p->execution() == Execution::MasterDriven);
        CHECK(r.axis.state() == plc::AxisState::Standstill);
        CHECK(std::abs(r.true_zero() - expected) <= 1.0);
      }
    }
  }
}

TEST_CASE("PLCopen procedures choose the drive's method when one matches, and report it", "[plcopen][homing][e2e]") {
  PlcRig r(1);
  plc::HomeAbsSwitch p(r.axis);
  p.in.direction = Direction::Positive;
  p.in.switch_mode = SwitchMode::EdgeOffInverse;
  p.geometry = SwitchGeometry::Positive;
  r.run(p);
  REQUIRE(p.done());
  CHECK(p.execution() == Execution::DriveMethod);
  CHECK(p.method() == std::optional<std::int8_t>{19});
  CHECK(p.report().complete);
  CHECK(p.report().method == 19);

  // The same procedure with the geometry unknown: master-driven.
  plc::HomeAbsSwitch q(r.axis);
  q.in = p.in;
  r.run(q);
  REQUIRE(q.done());
  CHECK(q.execution() == Execution::MasterDriven);
  CHECK_FALSE(q.method());
}

TEST_CASE("PLCopen HomeLimitSwitch, HomeRefPulse and HomeDirect give the CiA 402 method's home",
          "[plcopen][homing][e2e]") {
  SECTION("HomeLimitSwitch = method 17") {
    const double expected = cia402_zero(1, 17, {});
    PlcRig r(1);
    plc::HomeLimitSwitch p(r.axis);
    p.preference = ExecutionPreference::MasterDriven;
    r.run(p);
    REQUIRE(p.done());
    CHECK(std::abs(r.true_zero() - expected) <= 1.0);
  }
  SECTION("HomeRefPulse after the limit switch = method 1") {
    const double expected = cia402_zero(1, 1, {});
    PlcRig r(1);
    plc::HomeRefPulse p(r.axis);
    p.reference = plc::HomeRefPulse::Reference::LimitSwitch;
    p.in = plc::limit_defaults();
    p.preference = ExecutionPreference::MasterDriven;
    r.run(p);
    REQUIRE(p.done());
    CHECK(std::abs(r.true_zero() - expected) <= 1.0);
  }
  SECTION("HomeRefPulse alone = method 34") {
    const double expected = cia402_zero(1, 34, {});
    PlcRig r(1);
    plc::HomeRefPulse p(r.axis);
    p.in.direction = Direction::Positive;
    p.preference = ExecutionPreference::MasterDriven;
    r.run(p);
    REQUIRE(p.done());
    INFO("CiA 402 method 34 home at encoder count " << expected);
    CHECK(std::abs(r.true_zero() - expected) <= 1.0);
  }
  SECTION("HomeDirect = method 37, the present position reads Position") {
    PlcRig r(1);
    plc::HomeDirect p(r.axis);
    p.position = 1234;
    r.run(p);
    REQUIRE(p.done());
    CHECK(p.execution() == Execution::DriveMethod);
    CHECK(p.method() == std::optional<std::int8_t>{37});
    r.rig.executor.run_for(50ms);
    CHECK(r.rig.drive_position(1) == 1234);
  }
}

TEST_CASE("PLCopen Execute: a rising edge starts, Done is held while Execute is high, one cycle after",
          "[plcopen][homing][e2e]") {
  PlcRig r(1);
  plc::HomeDirect p(r.axis);
  p.position = 0;
  p.update();
  CHECK_FALSE(p.busy());  // no edge, no start
  r.run(p);
  REQUIRE(p.done());
  // Held high: Done stays, nothing restarts.
  for (int i = 0; i < 5; ++i)
    p.update();
  CHECK(p.done());
  CHECK_FALSE(p.busy());
  p.execute = false;
  p.update();
  CHECK_FALSE(p.done());
  // Execute dropped while Busy: Done is shown for exactly one update.
  p.execute = true;
  p.update();
  REQUIRE(p.busy());
  p.execute = false;
  REQUIRE(r.cycle_until([&] { return p.done(); }, 10s, [&] { p.update(); }));
  p.update();
  CHECK_FALSE(p.done());
}

TEST_CASE("PLCopen MC_Stop aborts a running homing: CommandAborted, Stopping, then Standstill",
          "[plcopen][homing][e2e]") {
  PlcRig r(1);
  plc::HomeAbsSwitch p(r.axis);
  p.in.direction = Direction::Positive;
  p.in.switch_mode = SwitchMode::EdgeOffInverse;
  p.execute = true;
  REQUIRE(r.cycle_until([&] { return r.rig.master->image().drive(1)->velocity_actual != 0; }, 5s, [&] { p.update(); }));
  REQUIRE(p.busy());
  CHECK(r.axis.state() == plc::AxisState::Homing);
  plc::McStop stop(r.axis);
  stop.execute = true;
  stop.update();
  CHECK(p.command_aborted());
  CHECK_FALSE(p.busy());
  CHECK(r.axis.state() == plc::AxisState::Stopping);
  REQUIRE(r.cycle_until([&] { return stop.done(); }, 5s, [&] {
    stop.update();
    p.update();
  }));
  CHECK(r.axis.state() == plc::AxisState::Stopping);  // Execute still high
  // A homing block is refused while MC_Stop holds the axis.
  plc::HomeDirect d(r.axis);
  d.execute = true;
  d.update();
  CHECK(d.error());
  CHECK(d.error_id() == ErrorId::AxisBusy);
  stop.execute = false;
  stop.update();
  CHECK(r.axis.state() == plc::AxisState::Standstill);
}

TEST_CASE("PLCopen errors: TimeLimit and a missing switch give Error, ErrorID and ErrorStop, and MC_Reset recovers",
          "[plcopen][homing][e2e]") {
  SECTION("TimeLimit") {
    PlcRig r(1);
    plc::HomeAbsSwitch p(r.axis);
    p.in.direction = Direction::Positive;
    p.in.switch_mode = SwitchMode::EdgeOffInverse;
    p.in.time_limit = 300ms;
    r.run(p);
    CHECK(p.error());
    CHECK(p.error_id() == ErrorId::TimeLimitExceeded);
    CHECK(r.axis.state() == plc::AxisState::ErrorStop);
    plc::McReset reset(r.axis);
    r.run(reset);
    CHECK(reset.done());
    CHECK(r.axis.state() == plc::AxisState::Standstill);
  }
  SECTION("no home switch: the master-driven search reverses at the positive limit, fails at the negative") {
    PlcRig r(1, [](emulator::RobotSetup& s) { s.drives[0].axis.home.present = false; });
    plc::HomeAbsSwitch p(r.axis);
    p.in.direction = Direction::Positive;
    p.in.switch_mode = SwitchMode::EdgeOffInverse;
    r.run(p, 200s);
    CHECK(p.error());
    CHECK(p.error_id() == ErrorId::SwitchNotFound);
    CHECK(r.axis.state() == plc::AxisState::ErrorStop);
  }
  SECTION("no home switch: the drive's method 19 reports a homing error at the limit") {
    PlcRig r(1, [](emulator::RobotSetup& s) { s.drives[0].axis.home.present = false; });
    plc::HomeAbsSwitch p(r.axis);
    p.in.direction = Direction::Positive;
    p.in.switch_mode = SwitchMode::EdgeOffInverse;
    p.geometry = SwitchGeometry::Positive;
    r.run(p, 200s);
    CHECK(p.error());
    CHECK(p.execution() == Execution::DriveMethod);
    CHECK(p.error_id() == ErrorId::DriveHomingError);
    CHECK(r.axis.state() == plc::AxisState::ErrorStop);
  }
  SECTION("a crossing the geometry does not have is refused without motion") {
    PlcRig r(1);
    plc::HomeAbsSwitch p(r.axis);
    p.in.direction = Direction::Positive;
    p.in.switch_mode = SwitchMode::EdgeOff;  // leaving a positive switch moving +: never
    p.geometry = SwitchGeometry::Positive;
    p.execute = true;
    p.update();
    CHECK(p.error());
    CHECK(p.error_id() == ErrorId::ImpossibleSwitchMode);
    CHECK(r.axis.state() == plc::AxisState::Standstill);
  }
}

TEST_CASE("PLCopen SwitchMode decides the edge: entering and leaving a switch home one hysteresis apart",
          "[plcopen][homing][e2e]") {
  const auto zero = [](SwitchMode mode) {
    PlcRig r(1);
    plc::HomeAbsSwitch p(r.axis);
    p.in.direction = Direction::Positive;
    p.in.switch_mode = mode;
    r.run(p);
    REQUIRE(p.done());
    return r.true_zero();
  };
  const double leaving = zero(SwitchMode::EdgeOffInverse);  // method 19's edge
  const double entering = zero(SwitchMode::EdgeOn);         // method 20's edge
  // The micro switch's 400 um hysteresis at the 50 mm lever: 0.458 deg = 2037 counts.
  CHECK(entering - leaving == Approx(2037.0).margin(20.0));
}
