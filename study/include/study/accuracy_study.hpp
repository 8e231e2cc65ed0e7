#pragma once
// The accuracy study (issue 7): the paper's central result measured through
// the real stack. Each cycle builds the emulated robot (five EmulatedDrives)
// and the Master on one SimExecutor and sim: bus, homes all axes by one
// strategy (home-all, the paper's F8), and compares what each drive then
// believes (its 0x6064) with where its axis truly is (EmulatedDrive::axis()),
// then carries the joint errors through the kinematics to the tool point at
// HOME and P1..P10 of the paper's trajectory.
//
// Strategies (per axis; the configured method 3 or 5 fixes the switch side):
//   SwitchOnly    CiA 402 methods 19 / 21: home = the switch edge (the paper's
//                 "switch alone", section IV);
//   SwitchIndex   methods 3 / 5: home = the first index after the edge;
//   AndWired      the home input wired as switch AND index (the paper's
//                 Fig. 6 circuit, HomeInputWiring::SwitchAndIndex) and the
//                 switch-only method 19 / 21 on it;
//   TouchProbe    Master::home_all_by_touch_probe: the master finds the edge
//                 and latches the index with touch probe 1.
//
// Calibration. A robot homed on its switch alone is commissioned so that the
// nominal switch edge reads its true angle: the study writes 0x607C = the
// nominal edge the method homes on (operate edge minus the hysteresis toward
// the inactive side, docs/HOMING.md "How the drive moves") in counts. Switch + index and the
// touch probe home on the index at 0 degrees (HOME), 0x607C = 0. The AND gate
// first opens at the first index pulse inside the switch (3.6 degrees from
// HOME for the paper's placement); the switch-only method then homes where
// the gated input closes again moving Df, at that pulse's far end, and latches
// the count the encoder enters there: one count beyond the pulse's own, above
// it moving + (0x607C = that index + 1), below it moving - (0x607C = that
// index - 1). Errors are then what the paper measured: the switch's
// repeatability and the latch, not an offset.
//
// Sign. joint error = believed - true (radians at the output; counts at the
// motor, 16000 per motor revolution). Homed on the index, an axis believes
// floor(x) - home while it truly stands at x - home: the error is the
// encoder's quantisation, in (-1, 0] counts, the same whichever way it last
// crossed the index (mean -1/2, mean |e| 1/2: the index edges lie on count
// boundaries, see emulator/axis.hpp). The tool error at a point q (the joints
// the controller commands, i.e. believes) is FK(q - error) - FK(q): where the
// tool is minus where the controller thinks it is.
//
// Seeds. Cycle c of switch type t uses the same seed for every strategy (the
// same switch draws and start positions: a paired comparison); results do not
// depend on the number of threads, nor on which cycles one run homes
// (StudyOptions::range: a shard of the study, study/shard.hpp).

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "canopen/time.hpp"
#include "emulator/axis_config.hpp"
#include "emulator/physics_config.hpp"
#include "kinematics/robot.hpp"

namespace study {

inline constexpr int kAxes = 5;
/// HOME, P1 .. P10 (kinematics::paper_trajectory()).
inline constexpr int kPoints = 11;

/// The threads a run uses unless told: std::thread::hardware_concurrency(), at least 1.
unsigned default_threads();

/// A half-open range [begin, end) of cycle (or homing) numbers.
struct IndexRange {
  int begin = 0;
  int end = 0;
  int size() const { return end > begin ? end - begin : 0; }
  bool operator==(const IndexRange&) const = default;
};

enum class Strategy : std::uint8_t { SwitchOnly, SwitchIndex, AndWired, TouchProbe };
inline constexpr std::array<Strategy, 4> kAllStrategies = {Strategy::SwitchOnly, Strategy::SwitchIndex,
                                                           Strategy::AndWired, Strategy::TouchProbe};
inline constexpr std::array<emulator::SwitchType, 3> kAllSwitchTypes = {
    emulator::SwitchType::MicroSwitch, emulator::SwitchType::InductiveProximity, emulator::SwitchType::Optical};

/// "switch_only", "switch_index", "and_wired", "touch_probe".
std::string_view to_string(Strategy strategy);
/// The inverse of to_string; nullopt for anything else.
std::optional<Strategy> parse_strategy(std::string_view text);
std::optional<emulator::SwitchType> parse_switch_type(std::string_view text);

struct StudyOptions {
  int cycles = 1000;
  std::uint64_t seed = 1;
  std::vector<emulator::SwitchType> switch_types{kAllSwitchTypes.begin(), kAllSwitchTypes.end()};
  std::vector<Strategy> strategies{kAllStrategies.begin(), kAllStrategies.end()};
  /// Each axis starts this far (uniform, output degrees) before its switch's
  /// operate edge, on the inactive side: more than one index period, so the
  /// encoder's power-on origin is random relative to the index.
  double start_min_deg = 1.0;
  double start_max_deg = 6.0;
  /// EmulatedDriveOptions::min_wake_interval (drives run every control cycle
  /// at its own physics time either way; this sets how often they wake).
  canopen::Duration min_wake_interval = std::chrono::milliseconds(10);
  /// The cycles this run homes in every (switch type, strategy) block, inside
  /// [0, cycles); empty: all of them. A shard's part (study/shard.hpp).
  std::optional<IndexRange> range;
  /// Worker threads (at most one per cycle is started).
  unsigned threads = default_threads();

  /// [0, cycles) or `range`.
  IndexRange cycle_range() const { return range ? *range : IndexRange{0, cycles}; }

  /// The cross-check over the bus (issue 14, point 5): for this many cycles of
  /// each (switch type, strategy) block, spread over the block (every
  /// (cycles / K)-th, trajectory_sampled()), the homed robot also runs the
  /// paper's trajectory HOME..P10 over the sim: bus (master::run_trajectory,
  /// profile position) and the tool error it measures from the drives' truth
  /// is compared with the study's formula. 0: off (the default: it adds the
  /// trajectory's virtual time, about twice the homing's, to each sampled cycle).
  int trajectory_sample = 0;
};

/// Whether cycle `cycle` (0-based) of `cycles` is one of the `samples` of the
/// cross-check: cycle = k * (cycles / samples) for k = 0 .. samples - 1 (every
/// cycle when samples >= cycles).
bool trajectory_sampled(int cycle, int cycles, int samples);

/// The cross-check of one cycle: the trajectory over the bus after its homing.
/// Per point k (HOME, P1 .. P10): measured = FK(true) - FK(nominal) from the
/// drives' truth 0x4000:1 at arrival (master/trajectory.hpp); formula = the
/// cycle's tool_error_mm[k], FK(q_k - e) - FK(q_k) with the joint errors e
/// taken after homing. They differ by the positioning (believed - nominal:
/// target rounding, the 0x6067 window) and by the quantisation's change
/// between where the axis stood after homing and where it stands at the point
/// (under a count): both within the positioning tolerance the run reports.
struct TrajectoryCheck {
  bool complete = false;
  std::string failure;  ///< why the trajectory did not run or complete
  std::array<std::array<double, 3>, kPoints> measured_mm{};
  std::array<double, kPoints> disagreement_mm{};  ///< |measured - formula|
  std::array<double, kPoints> tolerance_mm{};     ///< the run's positioning tolerance at the point
  double max_disagreement_mm = 0.0;
  double max_tolerance_mm = 0.0;
  bool within_tolerance = false;  ///< every point's disagreement within its tolerance
};

/// One homing of one axis in one cycle.
struct AxisOutcome {
  bool complete = false;
  std::string failure;          ///< empty when complete
  double error_counts = 0.0;    ///< believed - true, motor counts (the true angle real-valued)
  /// believed - the count an ideal encoder shows at the true angle (its floor): whole counts.
  std::int64_t error_encoder_counts = 0;
  double error_rad = 0.0;       ///< believed - true, output rad
  bool index_warning = false;   ///< AxisHomeReport::index_distance->too_close
  std::optional<std::int64_t> index_distance;  ///< 0x2000:1, counts
  /// Df of the axis's homing method (+1 / -1): the direction of the final
  /// approach, i.e. of the index crossing (of the gated input's last edge for
  /// the AND gate; the master's probe homing takes the configured method's).
  int final_direction = 0;
};

struct CycleResult {
  emulator::SwitchType switch_type = emulator::SwitchType::MicroSwitch;
  Strategy strategy = Strategy::SwitchOnly;
  int cycle = 0;
  std::uint64_t seed = 0;
  bool complete = false;  ///< every axis homed
  std::array<AxisOutcome, kAxes> axes{};
  /// Tool error FK(true) - FK(believed) per trajectory point, mm (x, y, z).
  std::array<std::array<double, 3>, kPoints> tool_error_mm{};
  std::array<double, kPoints> tool_error_norm_mm{};
  double simulated_s = 0.0;  ///< virtual time of bring-up and home-all (and of the trajectory, when checked)
  std::optional<TrajectoryCheck> trajectory;  ///< the cross-check, for the sampled cycles
};

/// Mean, 99th percentile and maximum of absolute values.
struct Spread {
  double mean = 0.0;
  double p99 = 0.0;
  double max = 0.0;
  std::size_t n = 0;
};
Spread spread_of(std::vector<double> absolute_values);

/// Signed statistics of joint errors (believed - true, counts).
struct SignedStats {
  std::size_t n = 0;
  double mean = 0.0;
  double mean_abs = 0.0;  ///< mean of |e|
  double min = 0.0;
  double max = 0.0;
};
SignedStats signed_stats_of(const std::vector<double>& values);

/// Index of Summary::per_direction for a final direction (-1 -> 0, +1 -> 1).
inline constexpr std::size_t direction_slot(int direction) { return direction > 0 ? 1 : 0; }

struct Summary {
  emulator::SwitchType switch_type = emulator::SwitchType::MicroSwitch;
  Strategy strategy = Strategy::SwitchOnly;
  int cycles = 0;
  int failed_cycles = 0;
  Spread joint_error_counts;      ///< |error| over every axis of every cycle
  Spread joint_error_urad;        ///< the same in microradians
  Spread joint_error_um;          ///< the same as travel at the switch lever (what the paper's 20-200 um are)
  std::array<Spread, kAxes> per_axis_counts{};
  /// Joint error in counts, signed, per axis and per direction of the final
  /// approach (AxisOutcome::final_direction; [0] moving -, [1] moving +).
  std::array<SignedStats, kAxes> per_axis_signed{};
  std::array<SignedStats, 2> per_direction{};
  double joint_error_sigma_counts = 0.0;  ///< standard deviation (signed), all axes
  Spread tool_error_mm;           ///< |tool error| over every point of every cycle
  std::array<Spread, kPoints> per_point_mm{};
  int neighbour_pulse = 0;        ///< axes homed a whole index period (or more) off
  int index_warnings = 0;         ///< axes whose index-distance warning fired
  /// The cross-check (TrajectoryCheck) over this block's sampled cycles.
  int trajectory_samples = 0;     ///< cycles sampled
  int trajectory_failed = 0;      ///< of them, trajectories that did not complete
  int trajectory_outside = 0;     ///< of them, with a point outside its tolerance
  double trajectory_max_disagreement_mm = 0.0;
  double trajectory_max_tolerance_mm = 0.0;
};

/// What one run measured about itself (not about the robot): differs from run
/// to run, so it is kept apart from the results (timing.json, never merged).
struct RunTiming {
  double simulated_s = 0.0;  ///< virtual time of every homing this run did
  double cpu_s = 0.0;        ///< CPU time of the whole process while it ran (every thread)
  double wall_s = 0.0;       ///< steady-clock time it took
  unsigned threads = 0;      ///< worker threads it started
};

struct StudyResult {
  StudyOptions options;
  std::vector<CycleResult> cycles;  ///< type, then strategy, then cycle
  std::vector<Summary> summaries;   ///< type, then strategy
  double simulated_s = 0.0;         ///< the sum over `cycles`, in their order
  RunTiming timing;
  bool touch_probe_available = true;
};

/// The setup of one strategy: the physics and the master's settings of `robot`
/// with every home switch of `type` and the method, wiring and 0x607C the
/// strategy needs (see the header comment). Throws std::invalid_argument for an
/// axis without a half-range (positive / negative) home switch.
emulator::RobotSetup strategy_setup(const emulator::RobotSetup& robot, emulator::SwitchType type,
                                    Strategy strategy);

/// Runs one cycle (fresh robot and master, `seed`). `robot` is a strategy_setup().
/// With `check_trajectory`, after the homing also the cross-check (TrajectoryCheck).
CycleResult run_cycle(const emulator::RobotSetup& robot, const kinematics::Robot& arm, Strategy strategy,
                      std::uint64_t seed, const StudyOptions& options, bool check_trajectory = false);

/// The seed of cycle `cycle` for switch type `type` (the same for every strategy).
std::uint64_t cycle_seed(std::uint64_t seed, emulator::SwitchType type, int cycle);

/// The cycles options.cycle_range() of every switch type and strategy, on
/// options.threads threads. `progress` (may be empty) is called from the
/// worker threads, serialised, after each finished (type, strategy) block.
/// Throws std::invalid_argument for options out of range (naming the option).
StudyResult run_study(const emulator::RobotSetup& robot, const kinematics::Robot& arm, StudyOptions options,
                      const std::function<void(const Summary&)>& progress = {});

/// The summary of one (type, strategy) block from its rows in `cycles`.
Summary summarize(const std::vector<CycleResult>& cycles, const emulator::RobotSetup& robot,
                  emulator::SwitchType type, Strategy strategy);

/// Fills result.summaries and result.simulated_s from result.cycles (rows in
/// block order): what a run and a merge of shards (study/shard.hpp) both do,
/// so that the report is a function of the rows alone.
void summarize_all(StudyResult& result, const emulator::RobotSetup& robot);

}  // namespace study
