// Touch-probe homing driven by the master (Master::home_by_touch_probe)
// against the emulated drive on the sim bus: for every home switch geometry
// the emulator models (positive, negative, cam window), the home equals the
// one of the drive's own switch + index method within one count.

#include <catch2/catch.hpp>
#include <cstdlib>

#include "cia402/homing_geometry.hpp"
#include "master/homing_plan.hpp"
#include "master_rig.hpp"

namespace {

using namespace test_master;
using emulator::degrees_to_rad;
using master::FailureKind;

struct Geometry {
  const char* name;
  emulator::HomeSwitchGeometry geometry;
  double edge_deg = 0;   // positive / negative
  double lower_deg = 0;  // cam
  double upper_deg = 0;
  double start_deg = 0;
};

RigOptions single_axis(const Geometry& g, std::uint64_t seed) {
  RigOptions options;
  options.emulated = {1};
  options.tweak_drives = [g, seed](emulator::RobotSetup& s) {
    auto& a = s.drives[0].axis;
    a.home.geometry = g.geometry;
    a.home.edge_rad = degrees_to_rad(g.edge_deg);
    a.home.lower_rad = degrees_to_rad(g.lower_deg);
    a.home.upper_rad = degrees_to_rad(g.upper_deg);
    a.initial_position_rad = degrees_to_rad(g.start_deg);
    a.seed = seed;
  };
  return options;
}

master::AxisHomeReport probe_home(Rig& rig, const master::ProbeHomeRequest& request) {
  auto r = rig.run<master::AxisHomeReport>(
      [&](auto done) { rig.master->home_by_touch_probe(request, done); });
  REQUIRE(r);
  return *r;
}

master::ProbeHomeRequest request_for(std::uint8_t node, std::int8_t method) {
  const auto g = master::probe_geometry_for_method(method);
  REQUIRE(g);
  master::ProbeHomeRequest r;
  r.node = node;
  r.direction = g->direction;
  r.switch_rising_edge = g->switch_rising_edge;
  r.final_direction = g->final_direction;
  return r;
}

/// The drive's position offset (0x6064 = encoder count + offset) after homing
/// `node` with the drive's `method`, on a fresh rig.
std::int64_t drive_method_offset(const RigOptions& options, std::int8_t method) {
  Rig rig(options);
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  master::HomeRequest request;
  request.node = 1;
  request.method = method;
  const auto r = rig.home(request);
  INFO(r.summary());
  REQUIRE(r.complete);
  CHECK(r.procedure == "CiA 402 method " + std::to_string(method));
  return rig.robot->drive(1).device().firmware().position_offset();
}

}  // namespace

TEST_CASE("touch-probe homing: the same home as the drive's switch + index method",
          "[master][e2e][homing][probe]") {
  const std::uint64_t seed = GENERATE(1u, 7u);
  INFO("seed " << seed);
  // Edges between index pulses (every 3.6 deg), far from them (docs/HOMING.md "Where the index lies").
  const Geometry positive{"positive", emulator::HomeSwitchGeometry::Positive, 2.258, 0, 0, -30.0};
  const Geometry negative{"negative", emulator::HomeSwitchGeometry::Negative, -2.258, 0, 0, 20.0};
  const Geometry cam_below{"cam, start below", emulator::HomeSwitchGeometry::Cam, 0, 10.0, 20.0,
                           0.0};
  const Geometry cam_above{"cam, start above", emulator::HomeSwitchGeometry::Cam, 0, 10.0, 20.0,
                           30.0};
  const Geometry cam_inside{"cam, start inside", emulator::HomeSwitchGeometry::Cam, 0, 10.0, 20.0,
                            15.0};
  struct Case {
    Geometry geometry;
    std::int8_t method;
  };
  const auto c = GENERATE_COPY(
      Case{positive, 3}, Case{positive, 4}, Case{negative, 5}, Case{negative, 6},
      Case{cam_below, 7}, Case{cam_below, 8}, Case{cam_below, 9}, Case{cam_below, 10},
      Case{cam_above, 11}, Case{cam_above, 12}, Case{cam_above, 13}, Case{cam_above, 14},
      Case{cam_inside, 8}, Case{cam_inside, 9}, Case{cam_inside, 12}, Case{cam_inside, 14});
  INFO("geometry " << c.geometry.name << ", method " << int{c.method});
  const RigOptions options = single_axis(c.geometry, seed);
  const std::int64_t expected = drive_method_offset(options, c.method);

  Rig rig(options);
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  const auto r = probe_home(rig, request_for(1, c.method));
  INFO(r.summary());
  REQUIRE(r.complete);
  CHECK(r.procedure == "touch probe");
  CHECK(r.method == 37);
  const auto& drive = rig.robot->drive(1).device().firmware();
  CHECK(std::llabs(drive.position_offset() - expected) <= 1);
  CHECK(drive.homing().homed());
  // The report is what the drive holds; 0x607C and 0x6098 are the configuration's again.
  auto& od = rig.robot->drive(1).dictionary();
  CHECK(r.position_counts == od.get<std::int32_t>(0x6064, 0));
  const auto& axis = rig.setup.settings.axes[0];
  CHECK(od.get<std::int32_t>(0x607C, 0) == cia402::home_offset_for(axis, axis.homing.method));
  CHECK(od.get<std::int8_t>(0x6098, 0) == rig.setup.settings.axes[0].homing.method);
  CHECK(od.get<std::uint16_t>(0x60B8, 0) == 0);
  REQUIRE(r.index_distance);
  CHECK(r.index_distance->distance > 0);
  CHECK(r.index_distance->distance <= 16000);
  CHECK_FALSE(r.index_distance->too_close);
}

TEST_CASE("touch-probe homing: an index that passes before the probe is armed is still the home",
          "[master][e2e][homing][probe]") {
  // A switch without hysteresis or scatter whose edge lies 10 counts below an
  // index pulse, crossed at 40000 counts/s (0.25 ms): the index passes while
  // the master still sees the edge in TPDO3, reads the latch and arms the probe.
  Geometry g{"positive", emulator::HomeSwitchGeometry::Positive, 0, 0, 0, -10.0};
  const double counts_per_deg = 16000.0 * 100.0 / 360.0;
  g.edge_deg = 3.6 - 10.0 / counts_per_deg;
  RigOptions options = single_axis(g, 1);
  const auto base = options.tweak_drives;
  options.tweak_drives = [base](emulator::RobotSetup& s) {
    base(s);
    s.drives[0].axis.home.sw.characteristics = emulator::SwitchCharacteristics{0.0, 0.0};
  };
  const std::int64_t expected = drive_method_offset(options, 4);

  Rig rig(options);
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  auto request = request_for(1, 4);
  request.creep_velocity = 40000.0;
  const auto r = probe_home(rig, request);
  INFO(r.summary());
  REQUIRE(r.complete);
  CHECK(rig.sink->contains("passed before the probe was armed"));
  CHECK(std::llabs(rig.robot->drive(1).device().firmware().position_offset() - expected) <= 1);
  REQUIRE(r.index_distance);
  CHECK(r.index_distance->distance <= 11);
  CHECK(r.index_distance->too_close);
}

TEST_CASE("touch-probe homing: the home reads the requested home offset",
          "[master][e2e][homing][probe]") {
  const Geometry g{"positive", emulator::HomeSwitchGeometry::Positive, 2.258, 0, 0, -30.0};
  const RigOptions options = single_axis(g, 3);
  const std::int64_t at_zero = drive_method_offset(options, 3);
  Rig rig(options);
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  auto request = request_for(1, 3);
  request.home_offset = 12345;
  const auto r = probe_home(rig, request);
  INFO(r.summary());
  REQUIRE(r.complete);
  CHECK(r.home_offset_counts == 12345);
  CHECK(std::llabs(rig.robot->drive(1).device().firmware().position_offset() - (at_zero + 12345)) <=
        1);
}

TEST_CASE("touch-probe homing: a limit switch before the home switch stops the axis",
          "[master][e2e][homing][probe]") {
  // Parked at 160 deg on a positive switch (active above 2.258 deg) and asked for
  // its far edge, which a half-range switch does not have: moving + for it runs
  // into the positive limit at 170 deg.
  const Geometry g{"positive", emulator::HomeSwitchGeometry::Positive, 2.258, 0, 0, 160.0};
  Rig rig(single_axis(g, 1));
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  master::ProbeHomeRequest request;
  request.node = 1;
  request.direction = +1;
  request.switch_rising_edge = false;  // the far edge of a positive switch: never reached
  request.final_direction = +1;
  const auto r = probe_home(rig, request);
  REQUIRE_FALSE(r.complete);
  CHECK(r.failure.kind == FailureKind::HomingError);
  CHECK_THAT(r.failure.message, Catch::Contains("positive limit switch became active"));
  CHECK_THAT(r.failure.hint, Catch::Contains("--direction"));
  rig.executor.run_for(2s);
  const auto& device = rig.robot->drive(1).device();
  CHECK((device.controlword() & 0x0100) != 0);  // halted
  CHECK(rig.robot->drive(1).device().firmware().homing().homed() == false);
}

TEST_CASE("touch-probe homing: requests that cannot be carried out", "[master][e2e][probe]") {
  Rig rig(single_axis({"positive", emulator::HomeSwitchGeometry::Positive, 2.258, 0, 0, -30.0}, 1));
  REQUIRE_FALSE(rig.bring_up({1}).failure);
  master::ProbeHomeRequest request;
  request.node = 1;
  request.direction = 0;
  auto r = probe_home(rig, request);
  CHECK(r.failure.kind == FailureKind::BadArgument);
  CHECK_THAT(r.failure.message, Catch::Contains("search direction of +1 or -1, not 0"));
  request.direction = 1;
  request.creep_velocity = 0.0;
  r = probe_home(rig, request);
  CHECK(r.failure.kind == FailureKind::BadArgument);
  CHECK_THAT(r.failure.message, Catch::Contains("creep velocity 0"));
  request.node = 9;
  r = probe_home(rig, request);
  CHECK(r.failure.kind == FailureKind::BadArgument);
  CHECK_THAT(r.failure.message, Catch::Contains("node 9 is not an axis"));
  CHECK_FALSE(master::probe_geometry_for_method(1));
  CHECK_FALSE(master::probe_geometry_for_method(19));
  CHECK_FALSE(master::probe_geometry_for_method(35));
}

TEST_CASE("touch-probe home-all: every axis of the paper's robot where the drives' methods home",
          "[master][e2e][homing][probe]") {
  std::map<std::uint8_t, std::int64_t> expected;
  {
    Rig rig;
    REQUIRE_FALSE(rig.bring_up().failure);
    const auto r = rig.home_all({{1, 2, 3, 4, 5}});
    REQUIRE(r.complete());
    for (std::uint8_t n = 1; n <= 5; ++n)
      expected[n] = rig.robot->drive(n).device().firmware().position_offset();
  }
  Rig rig;
  REQUIRE_FALSE(rig.bring_up().failure);
  auto r = rig.run<master::HomeAllReport>(
      [&](auto done) { rig.master->home_all_by_touch_probe({{1, 2, 3, 4, 5}}, done); }, 600s);
  REQUIRE(r);
  INFO(r->failure.text());
  REQUIRE(r->complete());
  REQUIRE(r->axes.size() == 5);
  for (const auto& a : r->axes) {
    INFO(a.axis);
    CHECK(a.complete);
    CHECK(a.procedure == "touch probe");
    CHECK(std::llabs(rig.robot->drive(a.node).device().firmware().position_offset() -
                     expected[a.node]) <= 1);
  }
}
