#include "study/hazard_sweep.hpp"

#include <fmt/format.h>

#include <atomic>
#include <cmath>
#include <mutex>
#include <random>
#include <stdexcept>

#include "study_world.hpp"

namespace study {

namespace {

template <class Robot>  // RobotSetup or const RobotSetup
auto& drive_of(Robot& robot, std::uint8_t node) {
  for (auto& d : robot.drives) {
    if (d.settings.node == node)
      return d;
  }
  throw std::invalid_argument(fmt::format("hazard sweep: node {} is not in the configuration", node));
}

/// Direction of the final approach of a switch + index method: 3 (positive
/// switch, leaves it moving -) and 5 (negative switch, leaves it moving +).
int final_direction(emulator::HomeSwitchGeometry geometry) {
  return geometry == emulator::HomeSwitchGeometry::Positive ? -1 : +1;
}

}  // namespace

int hazard_homings_total(const HazardOptions& options) {
  const std::size_t points =
      options.distances_counts.empty() ? static_cast<std::size_t>(std::max(0, options.steps)) : options.distances_counts.size();
  return static_cast<int>(points) * std::max(0, options.homings);
}

HazardResult hazard_grid(const emulator::RobotSetup& robot, const HazardOptions& options) {
  HazardResult result;
  result.options = options;
  if ((options.steps < 1 && options.distances_counts.empty()) || options.homings < 1)
    throw std::invalid_argument(fmt::format("hazard sweep: steps {} and homings {} must be >= 1", options.steps,
                                            options.homings));
  const emulator::RobotSetup base = strategy_setup(robot, options.switch_type, Strategy::SwitchIndex);
  const emulator::DriveSetup& axis_setup = drive_of(base, options.node);
  const emulator::AxisConfig& axis = axis_setup.axis;
  const double period = axis.index_period_counts();
  const double cpr = axis.counts_per_output_rad();
  result.index_period_counts = period;
  result.index_period_deg = 360.0 / axis.gear_ratio;

  const std::size_t points =
      options.distances_counts.empty() ? static_cast<std::size_t>(options.steps) : options.distances_counts.size();
  result.points.resize(points);
  for (std::size_t p = 0; p < points; ++p) {
    HazardPoint& hp = result.points[p];
    // Mid-steps: never exactly on an index, where the nominal home is undefined.
    hp.edge_to_index_counts = options.distances_counts.empty()
                                  ? period * (static_cast<double>(p) + 0.5) / static_cast<double>(points)
                                  : options.distances_counts[p];
    if (!(hp.edge_to_index_counts > 0.0 && hp.edge_to_index_counts < period)) {
      throw std::invalid_argument(fmt::format("hazard sweep: distance {} counts is not inside (0, {})",
                                              hp.edge_to_index_counts, period));
    }
    hp.fraction_of_period = hp.edge_to_index_counts / period;
    hp.repeatability_counts = axis.travel_to_rad(axis.home.sw.characteristics.repeatability_m) * cpr;
    hp.margin_counts = axis_setup.settings.homing.index_margin_fraction * period;
  }
  const IndexRange range = options.range ? *options.range : IndexRange{0, hazard_homings_total(options)};
  if (range.begin < 0 || range.end < range.begin || range.end > hazard_homings_total(options)) {
    throw std::invalid_argument(fmt::format("hazard sweep: homing range {}..{}: give 0 <= begin <= end <= {}",
                                            range.begin, range.end, hazard_homings_total(options)));
  }
  return result;
}

void count_homings(HazardResult& result) {
  for (HazardPoint& p : result.points) {
    p.homings = 0;
    p.failed = 0;
    p.neighbour_pulse = 0;
    p.warnings = 0;
    p.warned_neighbour = 0;
  }
  result.simulated_s = 0.0;
  for (const HazardHoming& h : result.homings) {
    if (h.point < 0 || static_cast<std::size_t>(h.point) >= result.points.size()) {
      throw std::invalid_argument(fmt::format("hazard homing {}: point {} is not on the sweep's grid of {} points",
                                              h.number, h.point, result.points.size()));
    }
    HazardPoint& hp = result.points[static_cast<std::size_t>(h.point)];
    result.simulated_s += h.simulated_s;
    ++hp.homings;
    if (!h.complete) {
      ++hp.failed;
      continue;
    }
    hp.neighbour_pulse += h.neighbour_pulse ? 1 : 0;
    hp.warnings += h.warned ? 1 : 0;
    hp.warned_neighbour += h.neighbour_pulse && h.warned ? 1 : 0;
  }
}

HazardResult run_hazard_sweep(const emulator::RobotSetup& robot, const HazardOptions& options) {
  HazardResult result = hazard_grid(robot, options);
  // The switch + index strategy on this one axis, with its home offset 0: the
  // home point then reads 0 and its true place is the truth minus 0x6064.
  const emulator::RobotSetup base = strategy_setup(robot, options.switch_type, Strategy::SwitchIndex);
  const emulator::AxisConfig& axis = drive_of(base, options.node).axis;
  const double period = result.index_period_counts;
  const double cpr = axis.counts_per_output_rad();
  const double hysteresis_rad = axis.travel_to_rad(axis.home.sw.characteristics.hysteresis_m);
  const int df = final_direction(axis.home.geometry);
  const IndexRange range = options.range ? *options.range : IndexRange{0, hazard_homings_total(options)};

  result.homings.resize(static_cast<std::size_t>(range.size()));
  std::atomic<std::size_t> next{0};
  std::mutex mutex;
  std::exception_ptr error;
  const double cpu0 = detail::cpu_seconds();
  const auto wall0 = std::chrono::steady_clock::now();
  const auto worker = [&] {
    try {
      for (std::size_t slot = next++; slot < result.homings.size(); slot = next++) {
        const int number = range.begin + static_cast<int>(slot);
        const int p = number / options.homings;
        const std::uint64_t seed = cycle_seed(options.seed, options.switch_type, number);
        // The nominal release point E lies d before the index at 0 (the home),
        // seen along the final approach: E = 0 - Df d. Edge = E widened back by
        // the hysteresis, toward the active side.
        const double d = result.points[static_cast<std::size_t>(p)].edge_to_index_counts;
        const double release_rad = -static_cast<double>(df) * d / cpr;
        emulator::RobotSetup setup = base;
        emulator::DriveSetup& drive = drive_of(setup, options.node);
        drive.axis.home.edge_rad = release_rad - static_cast<double>(df) * hysteresis_rad;
        std::mt19937_64 rng(seed);
        const double away =
            emulator::degrees_to_rad(std::uniform_real_distribution<double>(options.start_min_deg, options.start_max_deg)(rng));
        drive.axis.initial_position_rad = drive.axis.home.edge_rad + static_cast<double>(df) * away;

        detail::World world(setup, {options.node}, seed, options.min_wake_interval);
        const std::string failure = world.bring_up({options.node});
        std::optional<master::AxisHomeReport> report;
        if (failure.empty()) {
          master::HomeRequest request;
          request.node = options.node;
          report = world.run<master::AxisHomeReport>([&](auto done) { world.master.home(request, done); },
                                                     std::chrono::seconds(600));
        }
        HazardHoming h;
        h.number = number;
        h.point = p;
        h.seed = seed;
        h.simulated_s = world.seconds();
        h.complete = report && report->complete;
        if (h.complete) {
          h.home_counts = detail::true_home_rad(world.robot.drive(options.node), 0) * cpr;
          h.neighbour_pulse = std::abs(h.home_counts) >= 0.5 * period;
          h.warned = report->index_distance && report->index_distance->too_close;
        }
        result.homings[slot] = h;
      }
    } catch (...) {
      const std::lock_guard lock(mutex);
      if (!error)
        error = std::current_exception();
      next = result.homings.size();
    }
  };
  result.timing.threads = detail::run_on_threads(options.threads, result.homings.size(), worker, error);
  result.timing.cpu_s = detail::cpu_seconds() - cpu0;
  result.timing.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  count_homings(result);
  result.timing.simulated_s = result.simulated_s;
  return result;
}

}  // namespace study
