#include "study/accuracy_study.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <random>
#include <stdexcept>
#include <thread>

#include "cia402/objects.hpp"
#include "emulator/axis.hpp"
#include "emulator/homing_method.hpp"
#include "kinematics/forward.hpp"
#include "kinematics/trajectory.hpp"
#include "master/homing_plan.hpp"
#include "master/trajectory.hpp"
#include "study_world.hpp"

namespace study {

namespace {

constexpr std::int8_t kSwitchOnlyMethodStep = 16;  // methods n and n + 16 differ only in the index step
const std::vector<std::uint8_t> kNoNodes{};        // bring_up({}): every configured axis

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E37'79B9'7F4A'7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58'476D'1CE4'E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D0'49BB'1331'11EBULL;
  return x ^ (x >> 31);
}

/// The switch + index method an axis is configured with (3 or 5; 19 / 21 count as 3 / 5).
std::int8_t index_method_of(const emulator::DriveSetup& drive) {
  const std::int8_t m = drive.settings.homing.method;
  const std::int8_t base = m >= 19 && m <= 22 ? static_cast<std::int8_t>(m - kSwitchOnlyMethodStep) : m;
  if (base != 3 && base != 5) {
    throw std::invalid_argument(fmt::format(
        "axis {} (node {}) homes with method {}: the study needs a half-range home switch method "
        "(3 or 5, or 19 / 21); set [axis.homing] method = 3 (positive switch) or 5 (negative)",
        drive.settings.name, drive.settings.node, m));
  }
  return base;
}

double nominal_release_rad(const emulator::AxisConfig& axis) {
  const double hysteresis = axis.travel_to_rad(axis.home.sw.characteristics.hysteresis_m);
  return axis.home.geometry == emulator::HomeSwitchGeometry::Positive ? axis.home.edge_rad - hysteresis
                                                                      : axis.home.edge_rad + hysteresis;
}

std::vector<std::vector<std::uint8_t>> groups_of(const emulator::RobotSetup& robot) {
  return master::home_groups(robot.settings, std::nullopt);
}

}  // namespace

unsigned default_threads() { return std::max(1U, std::thread::hardware_concurrency()); }

std::string_view to_string(Strategy strategy) {
  switch (strategy) {
    case Strategy::SwitchOnly:
      return "switch_only";
    case Strategy::SwitchIndex:
      return "switch_index";
    case Strategy::AndWired:
      return "and_wired";
    case Strategy::TouchProbe:
      return "touch_probe";
  }
  return "?";
}

std::optional<Strategy> parse_strategy(std::string_view text) {
  for (const Strategy s : kAllStrategies) {
    if (to_string(s) == text)
      return s;
  }
  return std::nullopt;
}

std::optional<emulator::SwitchType> parse_switch_type(std::string_view text) {
  for (const emulator::SwitchType t : kAllSwitchTypes) {
    if (emulator::to_string(t) == text)
      return t;
  }
  return std::nullopt;
}

Spread spread_of(std::vector<double> values) {
  Spread s;
  s.n = values.size();
  if (values.empty())
    return s;
  for (double& v : values)
    v = std::abs(v);
  std::sort(values.begin(), values.end());
  double sum = 0.0;
  for (const double v : values)
    sum += v;
  s.mean = sum / static_cast<double>(values.size());
  // Nearest-rank percentile.
  const auto rank = static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(values.size())));
  s.p99 = values[std::clamp<std::size_t>(rank, 1, values.size()) - 1];
  s.max = values.back();
  return s;
}

SignedStats signed_stats_of(const std::vector<double>& values) {
  SignedStats s;
  s.n = values.size();
  if (values.empty())
    return s;
  double sum = 0.0;
  double sum_abs = 0.0;
  s.min = values.front();
  s.max = values.front();
  for (const double v : values) {
    sum += v;
    sum_abs += std::abs(v);
    s.min = std::min(s.min, v);
    s.max = std::max(s.max, v);
  }
  s.mean = sum / static_cast<double>(values.size());
  s.mean_abs = sum_abs / static_cast<double>(values.size());
  return s;
}

std::uint64_t cycle_seed(std::uint64_t seed, emulator::SwitchType type, int cycle) {
  return splitmix64(splitmix64(seed ^ (static_cast<std::uint64_t>(type) << 56)) + static_cast<std::uint64_t>(cycle));
}

emulator::RobotSetup strategy_setup(const emulator::RobotSetup& robot, emulator::SwitchType type,
                                    Strategy strategy) {
  emulator::RobotSetup out = robot;
  for (emulator::DriveSetup& drive : out.drives) {
    const std::int8_t index_method = index_method_of(drive);
    emulator::AxisConfig& axis = drive.axis;
    const emulator::SwitchConfig wired = axis.home.sw;
    axis.home.sw = emulator::SwitchConfig::of_type(type);
    axis.home.sw.normally_closed = wired.normally_closed;
    axis.home.sw.input_inverted = wired.input_inverted;
    axis.home_input = strategy == Strategy::AndWired ? emulator::HomeInputWiring::SwitchAndIndex
                                                     : emulator::HomeInputWiring::SwitchOnly;
    const bool index_step = strategy == Strategy::SwitchIndex || strategy == Strategy::TouchProbe;
    const auto method = static_cast<std::int8_t>(index_step ? index_method : index_method + kSwitchOnlyMethodStep);
    // The home point reads its true angle: the nominal switch edge; the index
    // at 0 (HOME) for switch + index; for the AND gate the count the encoder
    // enters where the gated input closes moving Df: at the far end of the
    // first index pulse inside the switch (one period from HOME), which the
    // axis leaves into the count above it moving +, below it moving -.
    std::int32_t offset = 0;
    if (strategy == Strategy::SwitchOnly) {
      offset = static_cast<std::int32_t>(std::llround(nominal_release_rad(axis) * axis.counts_per_output_rad()));
    } else if (strategy == Strategy::AndWired) {
      const double period = axis.index_period_counts();
      const double edge = axis.home.edge_rad * axis.counts_per_output_rad() / period;
      const bool positive = axis.home.geometry == emulator::HomeSwitchGeometry::Positive;
      const double index = (positive ? std::ceil(edge) : std::floor(edge)) * period;
      const int df = emulator::homing_method_info(method)->final_direction;
      const double far_end = df > 0 ? index + axis.encoder.index_width_counts : index;
      offset = static_cast<std::int32_t>(std::llround(emulator::count_entered(far_end, df)));
    }
    drive.settings.homing.method = method;
    drive.settings.homing.home_offset = offset;
    for (cia402::AxisSettings& a : out.settings.axes) {
      if (a.node == drive.settings.node) {
        a.homing.method = method;
        a.homing.home_offset = offset;
      }
    }
  }
  return out;
}

namespace detail {

double believed_minus_true_rad(emulator::EmulatedDrive& drive) {
  const emulator::AxisConfig& axis = drive.setup().axis;
  const auto believed_counts = drive.dictionary().get<std::int32_t>(cia402::od::k6064_position_actual_value, 0);
  const double believed = static_cast<double>(believed_counts) / axis.counts_per_output_rad();
  return believed - drive.truth().output_position_rad;
}

std::int64_t believed_minus_true_count(emulator::EmulatedDrive& drive) {
  const emulator::AxisConfig& axis = drive.setup().axis;
  const auto believed_counts = drive.dictionary().get<std::int32_t>(cia402::od::k6064_position_actual_value, 0);
  const double true_counts = drive.truth().output_position_rad * axis.counts_per_output_rad();
  return static_cast<std::int64_t>(believed_counts) - static_cast<std::int64_t>(std::floor(true_counts));
}

double true_home_rad(emulator::EmulatedDrive& drive, std::int32_t home_offset) {
  const emulator::AxisConfig& axis = drive.setup().axis;
  const auto believed_counts = drive.dictionary().get<std::int32_t>(cia402::od::k6064_position_actual_value, 0);
  return drive.truth().output_position_rad -
         static_cast<double>(believed_counts - home_offset) / axis.counts_per_output_rad();
}

}  // namespace detail

bool trajectory_sampled(int cycle, int cycles, int samples) {
  if (samples <= 0 || cycles <= 0 || cycle < 0 || cycle >= cycles)
    return false;
  if (samples >= cycles)
    return true;
  const int stride = cycles / samples;
  return cycle % stride == 0 && cycle / stride < samples;
}

namespace {

// The trajectory over the bus after the cycle's homing, against the formula
// (TrajectoryCheck): one master::run_trajectory on the cycle's own executor.
TrajectoryCheck check_trajectory_over_bus(detail::World& world, const kinematics::Robot& arm,
                                          const CycleResult& cycle) {
  TrajectoryCheck check;
  const auto report = world.run<master::TrajectoryReport>(
      [&](auto done) { master::run_trajectory(world.master, arm, master::TrajectoryOptions{}, done); },
      std::chrono::seconds(600));
  if (!report) {
    check.failure = "the trajectory gave no report in 600 s of virtual time";
    return check;
  }
  if (report->failure) {
    check.failure = report->failure.text();
    return check;
  }
  if (!report->truth_available || report->points.size() != static_cast<std::size_t>(kPoints)) {
    check.failure = report->truth_available ? "the trajectory did not visit HOME..P10" : report->truth_note;
    return check;
  }
  const double mm = report->millimetres_per_unit();
  check.complete = true;
  check.within_tolerance = true;
  for (std::size_t k = 0; k < static_cast<std::size_t>(kPoints); ++k) {
    const master::TrajectoryPointReport& p = report->points[k];
    const Eigen::Vector3d measured = *p.error * mm;
    const Eigen::Vector3d formula(cycle.tool_error_mm[k][0], cycle.tool_error_mm[k][1], cycle.tool_error_mm[k][2]);
    check.measured_mm[k] = {measured.x(), measured.y(), measured.z()};
    check.disagreement_mm[k] = (measured - formula).norm();
    check.tolerance_mm[k] = p.tolerance * mm;
    check.max_disagreement_mm = std::max(check.max_disagreement_mm, check.disagreement_mm[k]);
    check.max_tolerance_mm = std::max(check.max_tolerance_mm, check.tolerance_mm[k]);
    if (check.disagreement_mm[k] > check.tolerance_mm[k])
      check.within_tolerance = false;
  }
  return check;
}

}  // namespace

CycleResult run_cycle(const emulator::RobotSetup& robot, const kinematics::Robot& arm, Strategy strategy,
                      std::uint64_t seed, const StudyOptions& options, bool check_trajectory) {
  CycleResult result;
  result.strategy = strategy;
  result.seed = seed;
  if (!robot.drives.empty())
    result.switch_type = robot.drives.front().axis.home.sw.type;

  // The start: each axis a random distance before its switch, on the inactive side.
  emulator::RobotSetup setup = robot;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> start(options.start_min_deg, options.start_max_deg);
  std::vector<std::uint8_t> nodes;
  for (emulator::DriveSetup& drive : setup.drives) {
    const double away = emulator::degrees_to_rad(start(rng));
    emulator::AxisConfig& axis = drive.axis;
    axis.initial_position_rad =
        axis.home.geometry == emulator::HomeSwitchGeometry::Positive ? axis.home.edge_rad - away : axis.home.edge_rad + away;
    nodes.push_back(drive.settings.node);
  }

  detail::World world(setup, nodes, seed, options.min_wake_interval);
  if (const std::string failure = world.bring_up(kNoNodes); !failure.empty()) {
    for (AxisOutcome& a : result.axes)
      a.failure = failure;
    result.simulated_s = world.seconds();
    return result;
  }
  const auto groups = groups_of(setup);
  const auto report = world.run<master::HomeAllReport>(
      [&](auto done) {
        if (strategy == Strategy::TouchProbe) {
          world.master.home_all_by_touch_probe(groups, done);
        } else {
          world.master.home_all(groups, std::nullopt, done);
        }
      },
      std::chrono::seconds(600));
  result.simulated_s = world.seconds();

  result.complete = report.has_value();
  kinematics::JointVector error = kinematics::JointVector::Zero();
  for (std::size_t i = 0; i < setup.drives.size() && i < static_cast<std::size_t>(kAxes); ++i) {
    const std::uint8_t node = setup.drives[i].settings.node;
    AxisOutcome& out = result.axes[i];
    const master::AxisHomeReport* axis_report = nullptr;
    if (report) {
      for (const master::AxisHomeReport& r : report->axes) {
        if (r.node == node)
          axis_report = &r;
      }
    }
    if (axis_report == nullptr || !axis_report->complete) {
      out.failure = axis_report != nullptr ? axis_report->summary() : "no report from home-all";
      result.complete = false;
      continue;
    }
    out.complete = true;
    if (const auto method = emulator::homing_method_info(setup.drives[i].settings.homing.method))
      out.final_direction = method->final_direction;
    emulator::EmulatedDrive& drive = world.robot.drive(node);
    out.error_rad = detail::believed_minus_true_rad(drive);
    out.error_counts = out.error_rad * drive.setup().axis.counts_per_output_rad();
    out.error_encoder_counts = detail::believed_minus_true_count(drive);
    if (axis_report->index_distance) {
      out.index_warning = axis_report->index_distance->too_close;
      out.index_distance = axis_report->index_distance->distance;
    }
    error[static_cast<Eigen::Index>(i)] = out.error_rad;
  }

  // The controller commands (believes) q; the arm truly stands at q - error.
  const double mm = kinematics::millimetres_per(arm.unit);
  const auto trajectory = kinematics::paper_trajectory();
  for (std::size_t k = 0; k < trajectory.size() && k < static_cast<std::size_t>(kPoints); ++k) {
    const kinematics::JointVector& q = trajectory[k].joints;
    const kinematics::Transform believed = kinematics::fk_dh(arm.dh, q);
    const kinematics::Transform truly = kinematics::fk_dh(arm.dh, q - error);
    const Eigen::Vector3d d = (truly.block<3, 1>(0, 3) - believed.block<3, 1>(0, 3)) * mm;
    result.tool_error_mm[k] = {d.x(), d.y(), d.z()};
    result.tool_error_norm_mm[k] = d.norm();
  }
  if (check_trajectory) {
    if (result.complete) {
      result.trajectory = check_trajectory_over_bus(world, arm, result);
    } else {
      result.trajectory = TrajectoryCheck{};
      result.trajectory->failure = "not homed";
    }
    result.simulated_s = world.seconds();
  }
  return result;
}

Summary summarize(const std::vector<CycleResult>& cycles, const emulator::RobotSetup& robot,
                  emulator::SwitchType type, Strategy strategy) {
  Summary s;
  s.switch_type = type;
  s.strategy = strategy;
  std::vector<double> counts;
  std::vector<double> urad;
  std::vector<double> um;
  std::array<std::vector<double>, kAxes> per_axis;
  std::array<std::vector<double>, 2> per_direction;
  std::vector<double> tool;
  std::array<std::vector<double>, kPoints> per_point;
  double sum = 0.0;
  double sum2 = 0.0;
  for (const CycleResult& c : cycles) {
    if (c.switch_type != type || c.strategy != strategy)
      continue;
    ++s.cycles;
    if (!c.complete) {
      ++s.failed_cycles;
      continue;
    }
    for (std::size_t i = 0; i < static_cast<std::size_t>(kAxes) && i < robot.drives.size(); ++i) {
      const AxisOutcome& a = c.axes[i];
      const emulator::AxisConfig& axis = robot.drives[i].axis;
      counts.push_back(a.error_counts);
      urad.push_back(a.error_rad * 1e6);
      um.push_back(a.error_rad * axis.lever_radius_m * 1e6);
      per_axis[i].push_back(a.error_counts);
      if (a.final_direction != 0)
        per_direction[direction_slot(a.final_direction)].push_back(a.error_counts);
      sum += a.error_counts;
      sum2 += a.error_counts * a.error_counts;
      if (std::abs(a.error_counts) >= 0.5 * axis.index_period_counts())
        ++s.neighbour_pulse;
      // The drive measures the edge-to-index distance only when it homes on
      // switch + index; for 19 / 21 (and the AND gate) the verdict means nothing.
      if (a.index_warning && (strategy == Strategy::SwitchIndex || strategy == Strategy::TouchProbe))
        ++s.index_warnings;
    }
    for (std::size_t k = 0; k < static_cast<std::size_t>(kPoints); ++k) {
      tool.push_back(c.tool_error_norm_mm[k]);
      per_point[k].push_back(c.tool_error_norm_mm[k]);
    }
    if (c.trajectory) {
      ++s.trajectory_samples;
      if (!c.trajectory->complete) {
        ++s.trajectory_failed;
      } else {
        if (!c.trajectory->within_tolerance)
          ++s.trajectory_outside;
        s.trajectory_max_disagreement_mm = std::max(s.trajectory_max_disagreement_mm, c.trajectory->max_disagreement_mm);
        s.trajectory_max_tolerance_mm = std::max(s.trajectory_max_tolerance_mm, c.trajectory->max_tolerance_mm);
      }
    }
  }
  s.joint_error_counts = spread_of(counts);
  s.joint_error_urad = spread_of(urad);
  s.joint_error_um = spread_of(um);
  for (std::size_t i = 0; i < per_axis.size(); ++i) {
    s.per_axis_counts[i] = spread_of(per_axis[i]);
    s.per_axis_signed[i] = signed_stats_of(per_axis[i]);
  }
  for (std::size_t d = 0; d < per_direction.size(); ++d)
    s.per_direction[d] = signed_stats_of(per_direction[d]);
  if (!counts.empty()) {
    const double n = static_cast<double>(counts.size());
    s.joint_error_sigma_counts = std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
  }
  s.tool_error_mm = spread_of(tool);
  for (std::size_t k = 0; k < per_point.size(); ++k)
    s.per_point_mm[k] = spread_of(per_point[k]);
  return s;
}

void summarize_all(StudyResult& result, const emulator::RobotSetup& robot) {
  result.summaries.clear();
  for (const emulator::SwitchType type : result.options.switch_types) {
    for (const Strategy strategy : result.options.strategies)
      result.summaries.push_back(summarize(result.cycles, strategy_setup(robot, type, strategy), type, strategy));
  }
  result.simulated_s = 0.0;
  for (const CycleResult& c : result.cycles)
    result.simulated_s += c.simulated_s;
}

StudyResult run_study(const emulator::RobotSetup& robot, const kinematics::Robot& arm, StudyOptions options,
                      const std::function<void(const Summary&)>& progress) {
  StudyResult result;
  result.options = options;
  if (options.cycles < 0)
    throw std::invalid_argument(fmt::format("cycles = {}: give 0 or more", options.cycles));
  if (options.trajectory_sample < 0)
    throw std::invalid_argument(
        fmt::format("trajectory sample = {}: give 0 (off) or the number of cycles to check", options.trajectory_sample));
  if (!(options.start_min_deg > 0.0) || options.start_max_deg < options.start_min_deg) {
    throw std::invalid_argument(fmt::format(
        "start distance {}..{} deg: give 0 < min <= max (degrees before the switch edge)", options.start_min_deg,
        options.start_max_deg));
  }
  const IndexRange range = options.cycle_range();
  if (range.begin < 0 || range.end < range.begin || range.end > options.cycles) {
    throw std::invalid_argument(fmt::format("cycle range {}..{}: give 0 <= begin <= end <= cycles ({})", range.begin,
                                            range.end, options.cycles));
  }

  struct Block {
    emulator::SwitchType type;
    Strategy strategy;
    emulator::RobotSetup setup;
  };
  std::vector<Block> blocks;
  for (const emulator::SwitchType type : options.switch_types) {
    for (const Strategy strategy : options.strategies)
      blocks.push_back(Block{type, strategy, strategy_setup(robot, type, strategy)});
  }
  const auto cycles = static_cast<std::size_t>(range.size());
  result.cycles.resize(blocks.size() * cycles);

  // Work items are single cycles, taken in order by every thread: the blocks
  // finish one after the other, and the result does not depend on the threads.
  std::atomic<std::size_t> next{0};
  std::vector<std::atomic<std::size_t>> left(blocks.size());
  for (auto& l : left)
    l = cycles;
  std::mutex report_mutex;
  std::exception_ptr error;
  const double cpu0 = detail::cpu_seconds();
  const auto wall0 = std::chrono::steady_clock::now();
  const auto worker = [&] {
    try {
      for (std::size_t item = next++; item < result.cycles.size(); item = next++) {
        const std::size_t b = item / cycles;
        const int cycle = range.begin + static_cast<int>(item % cycles);
        CycleResult c = run_cycle(blocks[b].setup, arm, blocks[b].strategy,
                                  cycle_seed(options.seed, blocks[b].type, cycle), options,
                                  trajectory_sampled(cycle, options.cycles, options.trajectory_sample));
        c.switch_type = blocks[b].type;
        c.cycle = cycle;
        result.cycles[item] = std::move(c);
        if (--left[b] == 0 && progress) {
          // Only this block's rows: the others may still be filling in.
          const auto first = result.cycles.begin() + static_cast<std::ptrdiff_t>(b * cycles);
          const std::vector<CycleResult> rows(first, first + static_cast<std::ptrdiff_t>(cycles));
          const Summary s = summarize(rows, blocks[b].setup, blocks[b].type, blocks[b].strategy);
          const std::lock_guard lock(report_mutex);
          progress(s);
        }
      }
    } catch (...) {
      const std::lock_guard lock(report_mutex);
      if (!error)
        error = std::current_exception();
      next = result.cycles.size();
    }
  };
  result.timing.threads = detail::run_on_threads(options.threads, result.cycles.size(), worker, error);
  result.timing.cpu_s = detail::cpu_seconds() - cpu0;
  result.timing.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  summarize_all(result, robot);
  result.timing.simulated_s = result.simulated_s;
  return result;
}

}  // namespace study
