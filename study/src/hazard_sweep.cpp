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

emulator::DriveSetup& drive_of(emulator::RobotSetup& robot, std::uint8_t node) {
  for (emulator::DriveSetup& d : robot.drives) {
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

HazardResult run_hazard_sweep(const emulator::RobotSetup& robot, const HazardOptions& options) {
  HazardResult result;
  result.options = options;
  if ((options.steps < 1 && options.distances_counts.empty()) || options.homings < 1)
    throw std::invalid_argument(fmt::format("hazard sweep: steps {} and homings {} must be >= 1", options.steps,
                                            options.homings));
  // The switch + index strategy on this one axis, with its home offset 0: the
  // home point then reads 0 and its true place is the truth minus 0x6064.
  emulator::RobotSetup base = strategy_setup(robot, options.switch_type, Strategy::SwitchIndex);
  const emulator::DriveSetup& axis_setup = drive_of(base, options.node);
  const emulator::AxisConfig& axis = axis_setup.axis;
  const double period = axis.index_period_counts();
  const double cpr = axis.counts_per_output_rad();
  const double hysteresis_rad = axis.travel_to_rad(axis.home.sw.characteristics.hysteresis_m);
  const int df = final_direction(axis.home.geometry);
  const double margin_fraction = axis_setup.settings.homing.index_margin_fraction;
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
    hp.margin_counts = margin_fraction * period;
  }

  std::atomic<std::size_t> next{0};
  const std::size_t total = points * static_cast<std::size_t>(options.homings);
  std::mutex mutex;
  std::exception_ptr error;
  double simulated = 0.0;
  const double cpu0 = detail::cpu_seconds();
  const auto wall0 = std::chrono::steady_clock::now();
  const auto worker = [&] {
    try {
      for (std::size_t item = next++; item < total; item = next++) {
        const std::size_t p = item / static_cast<std::size_t>(options.homings);
        const std::uint64_t seed = cycle_seed(options.seed, options.switch_type, static_cast<int>(item));
        // The nominal release point E lies d before the index at 0 (the home),
        // seen along the final approach: E = 0 - Df d. Edge = E widened back by
        // the hysteresis, toward the active side.
        const double d = result.points[p].edge_to_index_counts;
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
        const bool ok = report && report->complete;
        const double home_counts = ok ? detail::true_home_rad(world.robot.drive(options.node), 0) * cpr : 0.0;
        const std::lock_guard lock(mutex);
        HazardPoint& hp = result.points[p];
        simulated += world.seconds();
        ++hp.homings;
        if (!ok) {
          ++hp.failed;
          continue;
        }
        const bool neighbour = std::abs(home_counts) >= 0.5 * period;
        const bool warned = report->index_distance && report->index_distance->too_close;
        hp.neighbour_pulse += neighbour ? 1 : 0;
        hp.warnings += warned ? 1 : 0;
        hp.warned_neighbour += neighbour && warned ? 1 : 0;
      }
    } catch (...) {
      const std::lock_guard lock(mutex);
      if (!error)
        error = std::current_exception();
      next = total;
    }
  };
  detail::run_on_threads(options.threads, worker, error);
  result.simulated_s = simulated;
  result.cpu_s = detail::cpu_seconds() - cpu0;
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return result;
}

}  // namespace study
