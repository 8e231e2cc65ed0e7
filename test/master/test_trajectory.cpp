// The paper's experiment (master/trajectory.hpp) over the sim bus in virtual
// time: home-all, then HOME..P10; per point the true tool point against FK of
// the emulator's own axis angles, believed against nominal, and the axes'
// arrival.

#include <catch2/catch.hpp>

#include <cmath>

#include "cia402/homing_geometry.hpp"
#include "kinematics/forward.hpp"
#include "kinematics/jacobian.hpp"
#include "kinematics/trajectory.hpp"
#include "master/trajectory.hpp"
#include "master_rig.hpp"

using namespace test_master;

namespace {

master::TrajectoryReport run(Rig& rig, master::TrajectoryOptions options) {
  auto r = rig.run<master::TrajectoryReport>(
      [&](auto done) {
        master::run_trajectory(*rig.master, kinematics::paper_robot(), options, done);
      },
      300s);
  REQUIRE(r);
  return *r;
}

void bring_up_and_home(Rig& rig) {
  REQUIRE(!rig.bring_up().failure);
  const auto h = rig.home_all({{1, 2, 3, 4, 5}});
  INFO(h.failure.text());
  REQUIRE(h.complete());
}

// What the emulator's physics says about the axes now (never seen by the master).
kinematics::JointVector emulator_joints(Rig& rig) {
  kinematics::JointVector q;
  for (std::uint8_t n = 1; n <= 5; ++n)
    q[n - 1] = rig.robot->drive(n).truth().output_position_rad;
  return q;
}

void check_points(Rig& rig, const master::TrajectoryReport& r, std::size_t expected_points) {
  REQUIRE(r.points.size() == expected_points);
  REQUIRE(r.truth_available);
  const auto geometry = kinematics::paper_robot().geometry;
  for (const auto& p : r.points) {
    INFO(p.name);
    const auto table = kinematics::find_trajectory_point(p.name);
    REQUIRE(table);
    // Nominal: FK of the table's joints (Tables I/II).
    CHECK((p.nominal - kinematics::fk_equation3(geometry, table->joints)).norm() < 1e-9);
    // Believed within the positioning tolerance the report states.
    CHECK(p.positioning.norm() <= p.tolerance);
    REQUIRE(p.truth);
    REQUIRE(p.error);
    kinematics::JointVector q_true;
    for (std::size_t i = 0; i < p.axes.size(); ++i) {
      INFO("axis " << p.axes[i].axis << " target " << p.axes[i].target_counts << " read "
                   << p.axes[i].position_counts << " arrival "
                   << (p.move.axes[i].arrival ? p.move.axes[i].arrival->count() : -1) << " ns");
      REQUIRE(p.axes[i].true_rad);
      q_true[static_cast<Eigen::Index>(i)] = *p.axes[i].true_rad;
      // 0x4000:4 is believed - true against a perfect homing's frame, whose
      // zero is the home index pulse's count: within one count of the axis zero.
      REQUIRE(p.axes[i].homing_error_counts);
      const double cpd = rig.setup.settings.axes[i].counts_per_output_degree();
      const double believed_minus_true =
          (kinematics::degrees(p.axes[i].believed_rad) - kinematics::degrees(*p.axes[i].true_rad)) * cpd;
      CHECK(std::abs(believed_minus_true - *p.axes[i].homing_error_counts) <= 1.0 + 1e-6);
    }
    CHECK((*p.truth - kinematics::fk_equation3(geometry, q_true)).norm() < 1e-9);
    CHECK((*p.error - (*p.truth - p.nominal)).norm() < 1e-12);
    CHECK(p.move.complete());
    // Arrival as the master sees it: in pp bit 10 rises on all five drives in
    // the same control cycle and each drive's four TPDOs carry the statusword,
    // so 20 frames queue at 1 Mbit/s (measured 2.1-2.3 ms from first to last);
    // in csp TPDO2 comes on SYNC and TPDO4 on every second one.
    CHECK(p.move.arrival_spread <= (r.mode == master::MotionMode::ProfilePosition ? 3ms : 4ms));
  }
  // The last point's truth is where the emulated axes stand now: 0x4000:1 is
  // the emulator's true output angle from the configured axis zero (the
  // kinematic joint zero: HOME is every joint at 0).
  const auto& last = r.points.back();
  for (const auto& a : last.axes)
    CHECK(*a.true_rad == rig.robot->drive(a.node).truth().output_position_rad);
  CHECK((*last.truth - kinematics::fk_equation3(geometry, emulator_joints(rig))).norm() < 1e-9);
}

}  // namespace

TEST_CASE("trajectory in profile position: HOME..P10, true tool points from the drives' truth",
          "[trajectory][402]") {
  Rig rig;
  bring_up_and_home(rig);
  const auto r = run(rig, {});
  INFO(r.failure.text());
  REQUIRE(r.complete());
  check_points(rig, r, 11);
  // Switch + index homing (the configuration's methods 3/5): the error is the
  // homing error's (an encoder count or two) plus the positioning.
  CHECK(r.worst_error_mm() <= 0.004 + r.worst_positioning_mm());
  CHECK(r.worst_error_mm() <= 0.004 + r.worst_tolerance_mm());  // the bound + the reported tolerance
}

TEST_CASE("trajectory after switch-only homing (19 / 21): the switch's spread, not the edge's offset",
          "[trajectory][402][homing]") {
  // The master homes every axis with its method's switch-only form and writes
  // 0x607C = the nominal release edge (cia402::home_offset_for): 7998 counts
  // for 19 (positive switch, released moving -), -7999 for 21.
  RigOptions o;
  o.tweak_master = [](cia402::RobotSettings& s) {
    for (auto& a : s.axes)
      a.homing.method = *cia402::switch_only_method(a.homing.method);
  };
  Rig rig(o);
  REQUIRE(!rig.bring_up().failure);
  const auto h = rig.home_all({{1, 2, 3, 4, 5}});
  INFO(h.failure.text());
  REQUIRE(h.complete());
  for (const auto& a : h.axes) {
    INFO("axis " << a.axis);
    CHECK(a.method == (a.node == 2 || a.node == 3 ? 21 : 19));
    CHECK(a.home_offset_counts == (a.method == 19 ? 7998 : -7999));
  }
  const auto r = run(rig, {});
  INFO(r.failure.text());
  REQUIRE(r.complete());
  // Includes: 0x4000:4 (against the perfect homing's frame, which holds the
  // master's 0x607C) agrees with believed - true against the axis zero within
  // a count: the truth's reference and the master's offset are one edge.
  check_points(rig, r, 11);

  // What the switch allows: each axis homes within its repeatability band
  // (200 um at the 50 mm lever = 4 mrad) of the nominal edge, plus the latch's
  // count; at each point the tool moves by at most sum_i |J_i| e_i for joint
  // errors e_i (1 % for the Jacobian's change over 4 mrad), plus the
  // positioning tolerance the run reports.
  const auto robot = kinematics::paper_robot();
  const double mm = r.millimetres_per_unit();
  double worst_bound_mm = 0.0;
  for (const auto& p : r.points) {
    INFO(p.name);
    const auto table = kinematics::find_trajectory_point(p.name);
    REQUIRE(table);
    const kinematics::PositionJacobian j = kinematics::position_jacobian(robot.geometry, table->joints);
    double bound = 0.0;
    for (std::size_t i = 0; i < p.axes.size(); ++i) {
      const auto& drive = rig.setup.drives[i].axis;
      const double counts_per_rad = drive.counts_per_output_rad();
      const double e_max =
          drive.travel_to_rad(drive.home.sw.characteristics.repeatability_m) + 1.0 / counts_per_rad;
      REQUIRE(p.axes[i].homing_error_counts);
      CHECK(std::abs(*p.axes[i].homing_error_counts) <= e_max * counts_per_rad);
      bound += j.col(static_cast<Eigen::Index>(i)).norm() * e_max;
    }
    bound = 1.01 * bound + p.tolerance;
    worst_bound_mm = std::max(worst_bound_mm, bound * mm);
    CHECK(p.error->norm() <= bound);
  }
  // The run shows a spread of tens to hundreds of um, far inside the 23-31 mm
  // that 0x607C = 0 left (the switch edges lie 1.8 deg from HOME).
  CHECK(r.worst_error_mm() <= worst_bound_mm);
  CHECK(worst_bound_mm < 10.0);
  UNSCOPED_INFO("worst error " << r.worst_error_mm() << " mm, bound " << worst_bound_mm << " mm");
  CHECK(r.worst_error_mm() > 0.0);
}

TEST_CASE("trajectory in cyclic synchronous position on SYNC", "[trajectory][402]") {
  Rig rig;
  bring_up_and_home(rig);
  master::TrajectoryOptions options;
  options.mode = master::MotionMode::CyclicSynchronousPosition;
  options.points = master::parse_point_list("HOME,P1-P3");
  const auto r = run(rig, options);
  INFO(r.failure.text());
  REQUIRE(r.complete());
  check_points(rig, r, 4);
}

TEST_CASE("trajectory without homing fails and names --home", "[trajectory]") {
  Rig rig;
  REQUIRE(!rig.bring_up().failure);
  const auto r = run(rig, {});
  CHECK(r.failure.kind == master::FailureKind::BadArgument);
  CHECK_THAT(r.failure.message, Catch::Contains("not homed"));
  CHECK_THAT(r.failure.hint, Catch::Contains("--home"));
  CHECK(r.points.empty());
}

TEST_CASE("trajectory on drives without 0x4000: truth unavailable, still runs", "[trajectory]") {
  RigOptions o;
  o.tweak_drives = [](emulator::RobotSetup& s) {
    for (auto& d : s.drives)
      d.device.truth_objects = false;  // ds402-drive-emulator --no-truth
  };
  Rig rig(o);
  bring_up_and_home(rig);
  master::TrajectoryOptions options;
  options.points = {"HOME", "P1", "P2"};
  const auto r = run(rig, options);
  INFO(r.failure.text());
  REQUIRE(r.complete());
  CHECK_FALSE(r.truth_available);
  CHECK_THAT(r.truth_note, Catch::Contains("truth unavailable") && Catch::Contains("0x06020000"));
  REQUIRE(r.points.size() == 3);
  for (const auto& p : r.points) {
    CHECK_FALSE(p.truth);
    CHECK_FALSE(p.error);
    CHECK(p.positioning.norm() <= p.tolerance);
  }
  CHECK(r.worst_error_mm() == 0);
}

TEST_CASE("point lists: names, ranges, errors", "[trajectory]") {
  CHECK(master::parse_point_list("HOME,P1-P3,p10") ==
        std::vector<std::string>{"HOME", "P1", "P2", "P3", "P10"});
  CHECK(master::parse_point_list("home-P2") == std::vector<std::string>{"HOME", "P1", "P2"});
  CHECK_THROWS_WITH(master::parse_point_list("P11"), Catch::Contains("\"P11\""));
  CHECK_THROWS_WITH(master::parse_point_list("P5-P2"), Catch::Contains("backwards"));
  CHECK_THROWS_WITH(master::parse_point_list("HOME,,P1"), Catch::Contains("empty"));
}
