// The accuracy study on a small N: the direction and size of the result, so
// that a regression in the physics, the homing or the master fails the build.

#include <catch2/catch.hpp>

#include <cmath>

#include "emulator/physics_config.hpp"
#include "kinematics/robot.hpp"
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

}  // namespace

TEST_CASE("study: switch + index homing lands within one count of the index, every axis", "[study][homing]") {
  const std::uint64_t seed = 11;
  INFO("seed " << seed);
  const auto result = small_study({SwitchType::MicroSwitch}, {Strategy::SwitchIndex}, 4, seed);
  for (const study::CycleResult& c : result.cycles) {
    INFO("cycle " << c.cycle);
    REQUIRE(c.complete);
    for (const study::AxisOutcome& a : c.axes) {
      // Whole counts: within one of the count the encoder shows at the true home.
      CHECK(std::abs(a.error_encoder_counts) <= 1);
      CHECK(std::abs(a.error_counts) < 2.0);
      CHECK_FALSE(a.index_warning);
    }
    // Within a count on every joint, the tool moves well under a micrometre... times the arm.
    for (const double e : c.tool_error_norm_mm)
      CHECK(e < 0.01);
  }
}

TEST_CASE("study: the AND-wired home input makes the switch-only method home on the index", "[study][homing]") {
  const std::uint64_t seed = 12;
  INFO("seed " << seed);
  const auto result = small_study({SwitchType::MicroSwitch}, {Strategy::AndWired}, 3, seed);
  for (const study::CycleResult& c : result.cycles) {
    INFO("cycle " << c.cycle);
    REQUIRE(c.complete);
    for (const study::AxisOutcome& a : c.axes)
      CHECK(std::abs(a.error_encoder_counts) <= 1);
  }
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
    // The index removes it.
    CHECK(summary(type, Strategy::SwitchIndex).joint_error_counts.max < 2.0);
    CHECK(summary(type, Strategy::SwitchIndex).tool_error_mm.mean < 0.1 * s.tool_error_mm.mean);
  }
  // Direction: the micro switch is worse than the optical switch.
  CHECK(summary(SwitchType::MicroSwitch, Strategy::SwitchOnly).tool_error_mm.mean >
        3.0 * summary(SwitchType::Optical, Strategy::SwitchOnly).tool_error_mm.mean);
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
