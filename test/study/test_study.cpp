// The accuracy study on a small N: the direction and size of the result, so
// that a regression in the physics, the homing or the master fails the build.

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

#include "emulator/physics_config.hpp"
#include "kinematics/forward.hpp"
#include "kinematics/robot.hpp"
#include "kinematics/trajectory.hpp"
#include "study/accuracy_study.hpp"
#include "study/hazard_sweep.hpp"
#include "study/shard.hpp"
#include "study/study_report.hpp"
#include "study/study_rows.hpp"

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

namespace {

/// A scratch folder, removed at the end of the test.
struct ScratchDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("ds402-test-study-" + std::to_string(::getpid()) + "-" + std::to_string(counter()++));
  ScratchDir() { std::filesystem::create_directories(path); }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  static int& counter() {
    static int n = 0;
    return n;
  }
};

study::EnvironmentLookup environment(std::map<std::string, std::string> values) {
  return [values](const char* name) -> std::optional<std::string> {
    const auto it = values.find(name);
    if (it == values.end())
      return std::nullopt;
    return it->second;
  };
}

void check_same_rows(const study::CycleResult& a, const study::CycleResult& b) {
  INFO(emulator::to_string(a.switch_type) << " / " << study::to_string(a.strategy) << " cycle " << a.cycle);
  CHECK(a.switch_type == b.switch_type);
  CHECK(a.strategy == b.strategy);
  CHECK(a.cycle == b.cycle);
  CHECK(a.seed == b.seed);
  CHECK(a.complete == b.complete);
  CHECK(a.simulated_s == b.simulated_s);
  for (std::size_t i = 0; i < a.axes.size(); ++i) {
    CHECK(a.axes[i].error_rad == b.axes[i].error_rad);
    CHECK(a.axes[i].error_counts == b.axes[i].error_counts);
    CHECK(a.axes[i].error_encoder_counts == b.axes[i].error_encoder_counts);
    CHECK(a.axes[i].index_distance == b.axes[i].index_distance);
    CHECK(a.axes[i].index_warning == b.axes[i].index_warning);
    CHECK(a.axes[i].final_direction == b.axes[i].final_direction);
  }
  for (std::size_t k = 0; k < a.tool_error_mm.size(); ++k) {
    CHECK(a.tool_error_mm[k] == b.tool_error_mm[k]);
    CHECK(a.tool_error_norm_mm[k] == b.tool_error_norm_mm[k]);
  }
}

}  // namespace

TEST_CASE("study: --threads defaults to the cores (at least one)", "[study]") {
  const unsigned cores = std::thread::hardware_concurrency();
  INFO("hardware_concurrency " << cores);
  CHECK(study::StudyOptions{}.threads == (cores > 0 ? cores : 1U));
  CHECK(study::HazardOptions{}.threads == study::StudyOptions{}.threads);
}

TEST_CASE("study: --shard I/N slices every cycle into exactly one of N contiguous ranges", "[study][shard]") {
  for (const int total : {0, 1, 4, 7, 1000}) {
    for (const int n : {1, 2, 3, 8, 13}) {
      INFO(total << " cycles in " << n << " shards");
      int next = 0;
      for (int i = 0; i < n; ++i) {
        const study::IndexRange r = study::shard_range(study::Shard{i, n}, total);
        CHECK(r.begin == next);
        CHECK(r.size() >= total / n);
        CHECK(r.size() <= total / n + 1);
        next = r.end;
      }
      CHECK(next == total);
    }
  }
  CHECK(study::shard_range(study::Shard{2, 3}, 4) == study::IndexRange{2, 4});
}

TEST_CASE("study: --shard takes I/N, or env/N from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID", "[study][shard]") {
  const auto none = environment({});
  const study::Shard s = study::parse_shard("2/5", none);
  CHECK(s.index == 2);
  CHECK(s.count == 5);
  CHECK(study::parse_shard("env/4", environment({{"JOB_COMPLETION_INDEX", "3"}})).index == 3);
  // A Slurm array numbered from 1: the index counts from SLURM_ARRAY_TASK_MIN.
  CHECK(study::parse_shard("env/4", environment({{"SLURM_ARRAY_TASK_ID", "4"}, {"SLURM_ARRAY_TASK_MIN", "1"}})).index ==
        3);
  CHECK(study::parse_shard("env/4", environment({{"SLURM_ARRAY_TASK_ID", "0"}})).index == 0);
  // Kubernetes first when both are set (a Slurm variable leaking into a pod's environment).
  CHECK(study::parse_shard("env/4", environment({{"JOB_COMPLETION_INDEX", "1"}, {"SLURM_ARRAY_TASK_ID", "2"}})).index ==
        1);
  const auto message = [&](std::string_view text, const study::EnvironmentLookup& env) {
    try {
      study::parse_shard(text, env);
    } catch (const study::ShardError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  using Catch::Matchers::Contains;
  CHECK_THAT(message("4/4", none), Contains("I = 4 is not in 0..3"));
  CHECK_THAT(message("-1/4", none), Contains("I = -1 is not in 0..3"));
  CHECK_THAT(message("1/0", none), Contains("N is not a whole number of 1 or more"));
  CHECK_THAT(message("3", none), Contains("no '/'"));
  CHECK_THAT(message("x/3", none), Contains("neither a whole number nor 'env'"));
  CHECK_THAT(message("env/3", none), Contains("neither JOB_COMPLETION_INDEX"));
  CHECK_THAT(message("env/3", environment({{"SLURM_ARRAY_TASK_ID", "5"}})), Contains("--array=0-2"));
  CHECK_THAT(message("env/3", environment({{"JOB_COMPLETION_INDEX", "one"}})), Contains("'one' is not a whole number"));
}

TEST_CASE("study: cycles.csv and hazard_homings.csv read back the very doubles written", "[study][shard]") {
  const ScratchDir dir;
  study::CycleResult c;
  c.switch_type = SwitchType::Optical;
  c.strategy = Strategy::TouchProbe;
  c.cycle = 17;
  c.seed = std::numeric_limits<std::uint64_t>::max();
  c.complete = true;
  c.simulated_s = 7.123456789012345;
  const std::array<double, 6> awkward = {1.0 / 3.0, -0.0, 5e-324, -1.7976931348623157e308, 0.1, -2.5e-7};
  for (std::size_t i = 0; i < c.axes.size(); ++i) {
    c.axes[i].error_rad = awkward[i] * 1e-3;
    c.axes[i].error_counts = awkward[i + 1];
    c.axes[i].error_encoder_counts = -static_cast<std::int64_t>(i);
    c.axes[i].final_direction = i % 2 == 0 ? -1 : 1;
    c.axes[i].index_warning = i == 3;
    if (i != 2)
      c.axes[i].index_distance = 8000 - static_cast<std::int64_t>(i);
  }
  for (std::size_t k = 0; k < c.tool_error_mm.size(); ++k) {
    c.tool_error_mm[k] = {awkward[k % 6], std::sqrt(static_cast<double>(k) + 2.0), -1.0 / (static_cast<double>(k) + 7.0)};
    c.tool_error_norm_mm[k] = std::exp(-static_cast<double>(k));
  }
  study::write_cycles_csv(dir.path / "cycles.csv", {c});
  const auto back = study::read_cycles_csv(dir.path / "cycles.csv");
  REQUIRE(back.size() == 1);
  check_same_rows(c, back[0]);
  CHECK(std::signbit(back[0].axes[0].error_counts));  // -0 stays -0

  study::HazardHoming h;
  h.number = 41;
  h.point = 1;
  h.seed = 123456789;
  h.complete = true;
  h.home_counts = -16000.000000000002;
  h.neighbour_pulse = true;
  h.simulated_s = 3.0000000000000004;
  study::write_hazard_homings_csv(dir.path / "hazard_homings.csv", {h});
  const auto hb = study::read_hazard_homings_csv(dir.path / "hazard_homings.csv");
  REQUIRE(hb.size() == 1);
  CHECK(hb[0].home_counts == h.home_counts);
  CHECK(hb[0].simulated_s == h.simulated_s);
  CHECK(hb[0].neighbour_pulse);
  CHECK_FALSE(hb[0].warned);

  // A damaged row: file, line and column named.
  {
    std::ofstream(dir.path / "hazard_homings.csv", std::ios::app) << "42,1,7,1,zero,0,0,1.5\n";
  }
  try {
    study::read_hazard_homings_csv(dir.path / "hazard_homings.csv");
    FAIL("a damaged row was read");
  } catch (const study::RowsError& e) {
    CHECK_THAT(e.what(), Catch::Matchers::Contains("hazard_homings.csv:3: column home_counts: 'zero' is not a number"));
  }
}

TEST_CASE("study: a shard's cycles and homings are the whole run's, and its rows give the whole run's report",
          "[study][shard]") {
  const std::uint64_t seed = 21;
  INFO("seed " << seed);
  study::StudyOptions options;
  options.cycles = 3;
  options.seed = seed;
  options.switch_types = {SwitchType::InductiveProximity};
  options.strategies = {Strategy::SwitchOnly, Strategy::SwitchIndex};
  options.threads = 2;
  const auto whole = study::run_study(paper_robot_setup(), kinematics::paper_robot(), options);
  options.range = study::IndexRange{1, 3};
  const auto part = study::run_study(paper_robot_setup(), kinematics::paper_robot(), options);
  REQUIRE(whole.cycles.size() == 6);
  REQUIRE(part.cycles.size() == 4);
  for (std::size_t b = 0; b < 2; ++b) {
    for (std::size_t c = 0; c < 2; ++c)
      check_same_rows(whole.cycles[b * 3 + 1 + c], part.cycles[b * 2 + c]);
  }

  // The report of rows read back from cycles.csv is the run's, to the byte.
  const ScratchDir dir;
  study::write_cycles_csv(dir.path / "cycles.csv", whole.cycles);
  study::StudyResult from_rows;
  from_rows.options = whole.options;
  from_rows.cycles = study::read_cycles_csv(dir.path / "cycles.csv");
  study::summarize_all(from_rows, paper_robot_setup());
  const study::PaperTableCheck paper = study::paper_table_check(kinematics::paper_robot());
  CHECK(study::summary_text(from_rows, paper) == study::summary_text(whole, paper));
  CHECK(from_rows.simulated_s == whole.simulated_s);

  study::HazardOptions hazard;
  hazard.seed = seed;
  hazard.homings = 2;
  hazard.threads = 2;
  hazard.distances_counts = {150.0, 8000.0};
  const auto sweep = study::run_hazard_sweep(paper_robot_setup(), hazard);
  hazard.range = study::IndexRange{1, 3};
  const auto slice = study::run_hazard_sweep(paper_robot_setup(), hazard);
  REQUIRE(sweep.homings.size() == 4);
  REQUIRE(slice.homings.size() == 2);
  for (std::size_t k = 0; k < 2; ++k) {
    const study::HazardHoming& a = sweep.homings[k + 1];
    const study::HazardHoming& b = slice.homings[k];
    CHECK(a.number == b.number);
    CHECK(a.point == b.point);
    CHECK(a.seed == b.seed);
    CHECK(a.home_counts == b.home_counts);
    CHECK(a.simulated_s == b.simulated_s);
  }
  CHECK(sweep.points[0].homings == 2);
  CHECK(slice.points[0].homings == 1);  // homing 1 is point 0's second, 2 point 1's first
  CHECK(slice.points[1].homings == 1);
}
