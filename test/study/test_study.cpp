// The accuracy study on a small N: the direction and size of the result, so
// that a regression in the physics, the homing or the master fails the build.

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "emulator/physics_config.hpp"
#include "kinematics/forward.hpp"
#include "kinematics/robot.hpp"
#include "kinematics/trajectory.hpp"
#include "study/accuracy_study.hpp"
#include "study/hazard_sweep.hpp"
#include "study/study_report.hpp"

namespace {

using emulator::SwitchType;
using study::Strategy;

const emulator::RobotSetup& paper_robot_setup() {
  static const emulator::RobotSetup setup = emulator::load_robot_setup(DS402_EXAMPLE_ROBOT_TOML);
  return setup;
}

study::StudyResult small_study(std::vector<SwitchType> types, std::vector<Strategy> strategies, int cycles,
                               std::uint64_t seed) {
  study::StudyOptions options;
  options.cycles = cycles;
  options.seed = seed;
  options.switch_types = std::move(types);
  options.strategies = std::move(strategies);
  options.threads = 1;
  return study::run_study(paper_robot_setup(), kinematics::paper_robot(), options);
}

// The largest tool error over HOME..P10 that joint errors in (-1, 0] counts
// can give (|FK(q - e) - FK(q)| is convex in e: its maximum over the box is at
// a corner). The 4 um is not this: see the test below.
double worst_one_count_tool_error_mm(const emulator::RobotSetup& setup, const kinematics::Robot& arm) {
  const double mm = kinematics::millimetres_per(arm.unit);
  double worst = 0.0;
  for (const kinematics::TrajectoryPoint& point : kinematics::paper_trajectory()) {
    const Eigen::Vector3d p0 = kinematics::fk_dh(arm.dh, point.joints).block<3, 1>(0, 3);
    for (unsigned corner = 0; corner < (1U << study::kAxes); ++corner) {
      kinematics::JointVector e = kinematics::JointVector::Zero();
      for (int i = 0; i < study::kAxes; ++i) {
        if ((corner >> static_cast<unsigned>(i) & 1U) != 0)
          e[i] = -1.0 / setup.drives[static_cast<std::size_t>(i)].axis.counts_per_output_rad();
      }
      const Eigen::Vector3d p = kinematics::fk_dh(arm.dh, point.joints - e).block<3, 1>(0, 3);
      worst = std::max(worst, (p - p0).norm() * mm);
    }
  }
  return worst;
}

// Issue 14, point 4: homed on the index (drive method 3 / 5, the AND-gated
// input with 19 / 21, or the master's touch probe), an axis believes floor(x)
// while it truly stands at x (counts from HOME): believed - true is the
// encoder's quantisation, in (-1, 0], whichever way the final approach crossed
// the index (nodes 1, 4, 5 home moving -, nodes 2, 3 moving +). A one-count
// latch bias by direction (the model's old index latch moving -, or the AND
// gate's home taken at the pulse's own count) puts one direction's errors in
// (-2, -1] and fails every check here.
void check_no_direction_bias(Strategy strategy, std::uint64_t seed) {
  constexpr int kCycles = 20;  // per switch type: 300 joint errors per strategy, 180 moving -, 120 moving +
  INFO("strategy " << study::to_string(strategy) << ", seed " << seed);
  const auto result = small_study({SwitchType::MicroSwitch, SwitchType::InductiveProximity, SwitchType::Optical},
                                  {strategy}, kCycles, seed);
  std::array<std::vector<double>, 2> by_direction;
  double tool_max = 0.0;
  for (const study::CycleResult& c : result.cycles) {
    INFO(emulator::to_string(c.switch_type) << " cycle " << c.cycle);
    REQUIRE(c.complete);
    for (std::size_t i = 0; i < c.axes.size(); ++i) {
      const study::AxisOutcome& a = c.axes[i];
      INFO("j" << i + 1 << " (final direction " << a.final_direction << "): " << a.error_counts << " counts");
      // The integer part is exact: the drive latched the index's own count.
      CHECK(a.error_encoder_counts == 0);
      CHECK(a.error_counts <= 0.0);
      CHECK(a.error_counts > -1.0);
      REQUIRE(std::abs(a.final_direction) == 1);
      by_direction[study::direction_slot(a.final_direction)].push_back(a.error_counts);
    }
    for (const double e : c.tool_error_norm_mm)
      tool_max = std::max(tool_max, e);
  }
  // The summary's per-direction statistics are those of the cycles.
  for (const study::Summary& s : result.summaries) {
    INFO(emulator::to_string(s.switch_type));
    CHECK(s.per_direction[0].n == 3U * kCycles);
    CHECK(s.per_direction[1].n == 2U * kCycles);
    CHECK(s.per_direction[0].max <= 0.0);
    CHECK(s.per_direction[1].min > -1.0);
  }
  const study::SignedStats negative = study::signed_stats_of(by_direction[0]);
  const study::SignedStats positive = study::signed_stats_of(by_direction[1]);
  INFO("moving -: n " << negative.n << ", mean " << negative.mean << "; moving +: n " << positive.n << ", mean "
                      << positive.mean);
  // Both directions: the same mean within 0.1 count (the two sample means
  // scatter by 0.29 / sqrt(n) each: 0.034 for the difference; a bias is 1).
  CHECK(std::abs(negative.mean - positive.mean) < 0.1);
  CHECK(negative.mean_abs == -negative.mean);  // one sign: every error <= 0
  // Not pinned here: the mean |e| in [1/3, 1/2]. The model's
  // expectation is 1/2 exactly (uniform in (-1, 0]), so a sample mean is as
  // often above the bound as below it; the 1000-cycle study reports it.
  // Nor the 4 um of tool error: with every joint error of one sign
  // the worst case is all five at -1 count (4.7 um at HOME), which 1000
  // cycles come close to. Pinned: what (-1, 0] on every joint allows.
  CHECK(tool_max <= worst_one_count_tool_error_mm(paper_robot_setup(), kinematics::paper_robot()));
}

}  // namespace

TEST_CASE("study: switch + index homing has no direction bias - every joint error above -1 and at most 0 counts",
          "[study][homing]") {
  check_no_direction_bias(Strategy::SwitchIndex, 11);
}

TEST_CASE("study: the AND-wired home input has no direction bias - every joint error above -1 and at most 0 counts",
          "[study][homing]") {
  check_no_direction_bias(Strategy::AndWired, 12);
}

TEST_CASE("study: touch-probe homing has no direction bias - every joint error above -1 and at most 0 counts",
          "[study][homing]") {
  check_no_direction_bias(Strategy::TouchProbe, 16);
}

TEST_CASE("study: switch-only homing spreads as the configured switch model says", "[study][homing]") {
  const std::uint64_t seed = 13;
  INFO("seed " << seed);
  const auto result =
      small_study({SwitchType::MicroSwitch, SwitchType::Optical}, {Strategy::SwitchOnly, Strategy::SwitchIndex}, 12, seed);
  const auto& setup = paper_robot_setup();
  const double lever = setup.drives.front().axis.lever_radius_m;
  for (const study::Summary& s : result.summaries) {
    INFO(emulator::to_string(s.switch_type) << " / " << study::to_string(s.strategy));
    REQUIRE(s.failed_cycles == 0);
  }
  const auto summary = [&](SwitchType t, Strategy st) {
    for (const study::Summary& s : result.summaries) {
      if (s.switch_type == t && s.strategy == st)
        return s;
    }
    FAIL("no summary");
    return study::Summary{};
  };
  for (const SwitchType type : {SwitchType::MicroSwitch, SwitchType::Optical}) {
    const study::Summary s = summary(type, Strategy::SwitchOnly);
    const auto c = emulator::default_characteristics(type);
    INFO(emulator::to_string(type) << ": repeatability " << c.repeatability_m * 1e6 << " um, max "
                                   << s.joint_error_um.max << " um, sigma "
                                   << s.joint_error_sigma_counts << " counts");
    // Every actuation lies within +-repeatability (plus a count of latch).
    const double one_count_um = 1e6 * lever / setup.drives.front().axis.counts_per_output_rad();
    CHECK(s.joint_error_um.max <= c.repeatability_m * 1e6 + one_count_um);
    // sigma = repeatability / 3 (the truncated normal of SwitchModel): 60 samples, within -35 % / +35 %.
    const double sigma_um = s.joint_error_sigma_counts * one_count_um;
    CHECK(sigma_um > 0.65 * c.repeatability_m * 1e6 / 3.0);
    CHECK(sigma_um < 1.35 * c.repeatability_m * 1e6 / 3.0);
    // The index removes it: what is left is under a count.
    CHECK(summary(type, Strategy::SwitchIndex).joint_error_counts.max < 1.0);
    CHECK(summary(type, Strategy::SwitchIndex).tool_error_mm.mean < 0.1 * s.tool_error_mm.mean);
  }
  // Direction: the micro switch is worse than the optical switch.
  CHECK(summary(SwitchType::MicroSwitch, Strategy::SwitchOnly).tool_error_mm.mean >
        3.0 * summary(SwitchType::Optical, Strategy::SwitchOnly).tool_error_mm.mean);
}

// Issue 14, point 5: the study's formula against the trajectory performed
// over the bus. Sampled cycles: K = 2 of 4, cycles 0 and 2.
TEST_CASE("study: the cross-check over the bus agrees with the formula within the positioning tolerance",
          "[study][trajectory]") {
  CHECK(study::trajectory_sampled(0, 4, 2));
  CHECK_FALSE(study::trajectory_sampled(1, 4, 2));
  CHECK(study::trajectory_sampled(2, 4, 2));
  CHECK_FALSE(study::trajectory_sampled(3, 4, 2));
  CHECK(study::trajectory_sampled(3, 4, 9));  // K >= cycles: every cycle
  CHECK_FALSE(study::trajectory_sampled(0, 4, 0));

  const std::uint64_t seed = 16;
  INFO("seed " << seed);
  study::StudyOptions options;
  options.cycles = 4;
  options.seed = seed;
  options.switch_types = {SwitchType::MicroSwitch};
  options.strategies = {Strategy::SwitchOnly, Strategy::SwitchIndex};
  options.threads = 1;
  options.trajectory_sample = 2;
  const auto result = study::run_study(paper_robot_setup(), kinematics::paper_robot(), options);
  int checked = 0;
  for (const study::CycleResult& c : result.cycles) {
    INFO(study::to_string(c.strategy) << " cycle " << c.cycle);
    REQUIRE(c.complete);
    CHECK(c.trajectory.has_value() == (c.cycle % 2 == 0));
    if (!c.trajectory)
      continue;
    INFO(c.trajectory->failure);
    REQUIRE(c.trajectory->complete);
    ++checked;
    for (std::size_t k = 0; k < static_cast<std::size_t>(study::kPoints); ++k) {
      INFO("point " << k << ": measured |e| "
                    << Eigen::Vector3d(c.trajectory->measured_mm[k][0], c.trajectory->measured_mm[k][1],
                                       c.trajectory->measured_mm[k][2])
                           .norm()
                    << " mm, formula " << c.tool_error_norm_mm[k] << " mm");
      CHECK(c.trajectory->disagreement_mm[k] <= c.trajectory->tolerance_mm[k]);
      // The tolerance is a few um (10 counts of 0x6067 and half a count of
      // rounding through the Jacobian), far below the switch-only error.
      CHECK(c.trajectory->tolerance_mm[k] < 0.1);
    }
    CHECK(c.trajectory->within_tolerance);
  }
  CHECK(checked == 4);
  for (const study::Summary& s : result.summaries) {
    CHECK(s.trajectory_samples == 2);
    CHECK(s.trajectory_failed == 0);
    CHECK(s.trajectory_outside == 0);
    CHECK(s.trajectory_max_disagreement_mm <= s.trajectory_max_tolerance_mm);
  }
  const std::string text = study::summary_text(result, study::paper_table_check(kinematics::paper_robot()));
  CHECK_THAT(text, Catch::Contains("Cross-check over the bus (--trajectory-sample 2"));
}

TEST_CASE("study: the same seed gives the same cycle, whatever the strategy order or threads", "[study]") {
  const std::uint64_t seed = 14;
  INFO("seed " << seed);
  study::StudyOptions options;
  options.cycles = 2;
  options.seed = seed;
  options.switch_types = {SwitchType::InductiveProximity};
  options.strategies = {Strategy::SwitchOnly};
  options.threads = 1;
  const auto one = study::run_study(paper_robot_setup(), kinematics::paper_robot(), options);
  options.threads = 2;
  const auto two = study::run_study(paper_robot_setup(), kinematics::paper_robot(), options);
  REQUIRE(one.cycles.size() == two.cycles.size());
  for (std::size_t i = 0; i < one.cycles.size(); ++i) {
    for (std::size_t a = 0; a < one.cycles[i].axes.size(); ++a)
      CHECK(one.cycles[i].axes[a].error_counts == two.cycles[i].axes[a].error_counts);
  }
  CHECK(one.cycles[0].axes[0].error_counts != one.cycles[1].axes[0].error_counts);
}

TEST_CASE("study: the hazard sweep finds the neighbouring pulse next to the index, and the master warns there",
          "[study][homing]") {
  study::HazardOptions options;
  options.seed = 15;
  INFO("seed " << options.seed);
  options.homings = 10;
  options.threads = 1;
  // Micro switch: +-200 um = +-1018 counts of repeatability at the 50 mm lever, sigma 339.
  options.distances_counts = {150.0, 8000.0, 15850.0};
  const study::HazardResult r = study::run_hazard_sweep(paper_robot_setup(), options);
  REQUIRE(r.points.size() == 3);
  for (const study::HazardPoint& p : r.points) {
    INFO("d = " << p.edge_to_index_counts << " counts: slips " << p.neighbour_pulse << ", warnings " << p.warnings);
    CHECK(p.failed == 0);
  }
  CHECK(r.points[0].neighbour_pulse > 0);
  CHECK(r.points[2].neighbour_pulse > 0);
  CHECK(r.points[1].neighbour_pulse == 0);
  // Next to an index every homing is inside the warning margin; mid-period none is.
  CHECK(r.points[0].warnings == r.points[0].homings);
  CHECK(r.points[2].warnings == r.points[2].homings);
  CHECK(r.points[1].warnings == 0);
  CHECK(r.points[0].warned_neighbour == r.points[0].neighbour_pulse);
  CHECK(r.points[2].warned_neighbour == r.points[2].neighbour_pulse);
}

TEST_CASE("study: the paper's Table III read as radians reproduces Tables VI and VII", "[study][ik]") {
  const study::PaperTableCheck check = study::paper_table_check(kinematics::paper_robot());
  // Table III has 4 decimals: 0.00005 rad at up to ~33 in of reach is ~0.002 in.
  CHECK(check.max_difference_in < 0.002);
  CHECK(check.max_difference_if_degrees_in > 10.0 * check.max_difference_in);
  CHECK(check.recomputed_in[5][0] == Approx(-0.0710).margin(0.0005));  // P5 x, the paper's largest
}
