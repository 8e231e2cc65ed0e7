#pragma once
// The switch-to-index hazard (docs/HOMING.md "Where the index lies"). A switch + index homing
// (method 3 / 5) homes on the first index pulse after the switch edge; when
// the edge lies close to an index pulse, the switch's repeatability error can
// put one actuation before the pulse and the next after it, and the home
// moves a whole index period (one motor revolution = 360 / gear ratio output
// degrees, 3.6 degrees for the paper's 1:100 reducer).
//
// The sweep moves the nominal release point of one axis's home switch across
// one index period in equal steps, homes that axis `homings` times at each
// step (fresh seeded switch draws, a random start), and counts how often the
// home lands one period (or more) away from where the nominal edge puts it,
// and how often the master's warning (AxisHomeReport::index_distance, from
// the drive's 0x2000 measurement) fires.
//
// Homings are numbered point * homings + h; each has its own seed (from its
// number), so a run of some of them (HazardOptions::range: a shard, see
// study/shard.hpp) gives the same rows as a run of all. The table is counted
// from the rows (count_homings), in a run and in a merge alike.

#include <cstdint>
#include <optional>
#include <vector>

#include "emulator/axis_config.hpp"
#include "emulator/physics_config.hpp"
#include "study/accuracy_study.hpp"

namespace study {

struct HazardOptions {
  std::uint8_t node = 1;
  emulator::SwitchType switch_type = emulator::SwitchType::MicroSwitch;
  int steps = 32;    ///< points across one index period (the period's end is the start of the next)
  /// Instead of the even grid: these edge-to-index distances d (counts, 0 < d < period).
  std::vector<double> distances_counts;
  int homings = 40;  ///< per point
  std::uint64_t seed = 7;
  double start_min_deg = 1.0;
  double start_max_deg = 6.0;
  canopen::Duration min_wake_interval = std::chrono::milliseconds(10);
  /// The homings this run does, inside [0, points x homings); empty: all.
  std::optional<IndexRange> range;
  unsigned threads = default_threads();
};

/// One homing of the sweep: a row of hazard_homings.csv.
struct HazardHoming {
  int number = 0;  ///< point * homings + h
  int point = 0;
  std::uint64_t seed = 0;
  bool complete = false;
  /// Where the axis homed, true angle minus the nominal home (the index at 0),
  /// counts; 0 when not complete.
  double home_counts = 0.0;
  bool neighbour_pulse = false;  ///< |home_counts| >= half an index period
  bool warned = false;           ///< index_distance->too_close
  double simulated_s = 0.0;
};

struct HazardPoint {
  /// Where the nominal release point lies after the index pulse it homes
  /// on, seen in the final approach direction: counts and fraction of the period.
  double edge_to_index_counts = 0.0;
  double fraction_of_period = 0.0;
  int homings = 0;
  int failed = 0;
  int neighbour_pulse = 0;  ///< homed one index period (or more) off the nominal home
  int warnings = 0;         ///< index_distance->too_close
  int warned_neighbour = 0; ///< neighbour_pulse homings that also warned
  /// The repeatability band of the edge, counts: +-this around the nominal.
  double repeatability_counts = 0.0;
  double margin_counts = 0.0;  ///< the master's warning margin (index_margin_fraction x period)
};

struct HazardResult {
  HazardOptions options;
  double index_period_counts = 0.0;
  double index_period_deg = 0.0;  ///< at the output: 360 / gear ratio
  std::vector<HazardPoint> points;
  std::vector<HazardHoming> homings;  ///< by number
  double simulated_s = 0.0;           ///< the sum over `homings`, in their order
  RunTiming timing;
};

/// The sweep's grid: index period, points (distance, repeatability, margin),
/// no homings yet. Throws std::invalid_argument for options out of range.
HazardResult hazard_grid(const emulator::RobotSetup& robot, const HazardOptions& options);

/// points x homings: how many homings the whole sweep does.
int hazard_homings_total(const HazardOptions& options);

/// Counts result.homings into result.points (homings, failed, neighbour_pulse,
/// warnings, warned_neighbour) and sums simulated_s. Throws
/// std::invalid_argument for a row whose point is not on the grid.
void count_homings(HazardResult& result);

/// hazard_grid, the homings options.range (or all), count_homings.
HazardResult run_hazard_sweep(const emulator::RobotSetup& robot, const HazardOptions& options);

}  // namespace study
