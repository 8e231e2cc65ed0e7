#pragma once
// The physical axis: motor, ideal servo loop, 1:N reducer, encoder, switches,
// end stops. Pure logic on a timeline handed in by the caller.
//
// Model. The drive's trajectory generator (MotionProfile, commanded in counts)
// produces the *demand*; an ideal servo makes the motor follow it exactly, so
// the true motor angle is the demand clamped to the mechanical end stops. At an
// end stop the axis stands still (velocity 0) while the demand runs on: the
// following error builds and is reported when it passes the window. The truth
// is integrated in closed form on the motor side, in units of encoder counts
// (1 count = 2π / 16000 rad of motor angle by default, a double, origin at
// output angle 0); the truth accessors report it in SI on the output shaft.
//
// Sensors. Encoder count = floor(true motor angle in counts) − its value at
// power-on: count c is the quadrature state [c, c + 1). Index pulse: active on
// motor angles [a_k, a_k + w) with a_k = index angle + k · 2π and w the index
// width; with the defaults (index angle 0, w = 1 count) it is exactly one
// quadrature state, its edges on count boundaries, as the gated index of the
// paper's HEDS-9140 encoder. Switches: SwitchModel (hysteresis, per-actuation
// error). The home input is the home switch, or the home switch AND the index
// (HomeInputWiring::SwitchAndIndex). The count latched at an edge is the one
// of the state entered (count_entered): the gated index latches its own count
// in both directions.
//
// Events are exact: `advance_to` finds every signal edge between the previous
// and the new time as a root of the quadratic motion, so edge times and the
// counts latched there do not depend on the step size.
//
// Firmware sees sensors, never truth (docs/ARCHITECTURE.md "Firmware sees sensors, never truth"): `sensors()`,
// `demand()`, edge events and the command functions are the firmware side;
// everything named truth* is for tests and the accuracy study only.

#include <cmath>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <vector>

#include "canopen/time.hpp"
#include "cia402/homing_geometry.hpp"
#include "emulator/axis_config.hpp"
#include "emulator/motion_profile.hpp"
#include "emulator/sensor_events.hpp"
#include "emulator/switch_model.hpp"

namespace spdlog {
class logger;
}

namespace emulator {

/// The trajectory generator's state, in the encoder's frame (counts since
/// power-on, real-valued) — firmware-side knowledge, not truth.
struct Demand {
  double position = 0.0;
  double velocity = 0.0;      ///< counts/s
  double acceleration = 0.0;  ///< counts/s²
  bool at_rest = true;        ///< plan finished and velocity 0
};

/// The true state (tests and the accuracy study only).
struct AxisTruth {
  double output_position_rad = 0.0;
  double output_velocity_rad_s = 0.0;
  double output_acceleration_rad_s2 = 0.0;
  double motor_position_rad = 0.0;
  /// True motor angle in counts in the encoder's frame (real-valued; its floor
  /// is the encoder count).
  double counts = 0.0;
  bool at_hard_stop = false;
  bool home_switch_actuated = false;
  bool negative_limit_actuated = false;
  bool positive_limit_actuated = false;
};

enum class TruthSignal : std::uint8_t { IndexPulse, HomeSwitch, NegativeLimit, PositiveLimit };

/// Where a physical signal really changed state (logged when
/// AxisConfig::record_truth_edges is set).
struct TruthEdge {
  canopen::TimePoint time{};
  TruthSignal signal = TruthSignal::HomeSwitch;
  bool active = false;  ///< actuated (switches) / pulse high (index)
  int direction = 0;
  double counts = 0.0;  ///< exact position, encoder frame
  double output_rad = 0.0;
};

/// The count a quadrature decoder shows just after the shaft passed `x`
/// (model counts: the encoder count before the power-on origin is taken off)
/// moving `direction`: the count of the quadrature state it entered. Count c
/// is the state [c, c + 1): moving + the state entered at x is floor(x),
/// moving - it is ceil(x) - 1. The two differ only for an edge exactly on a
/// count boundary (floor(x) there is the state just left), which is where a
/// gated index pulse's edges lie. (The profile's one definition,
/// cia402/homing_geometry.hpp, which the master's nominal home also uses.)
using cia402::count_entered;

/// The index pulses, truly (truth side): pulse k is active on
/// [first + k * period, first + k * period + width), model counts.
struct IndexGeometry {
  bool present = false;
  double first = 0.0;
  double period = 0.0;
  double width = 0.0;
};

class Axis {
 public:
  /// Throws std::invalid_argument with the text of `validate(config)` when
  /// the configuration is unusable. `start` is the time of power-on.
  explicit Axis(AxisConfig config, canopen::TimePoint start = canopen::TimePoint{},
                std::shared_ptr<spdlog::logger> logger = nullptr);

  // ---- firmware side ----------------------------------------------------

  /// Advance the model to `t` and append the edges that happened in
  /// (now(), t], in time order. A `t` not after now() does nothing.
  void advance_to(canopen::TimePoint t, std::vector<EdgeEvent>& events);
  std::vector<EdgeEvent> advance_to(canopen::TimePoint t);

  canopen::TimePoint now() const { return now_; }
  SensorView sensors() const;
  Demand demand() const;
  /// Demand minus actual position (counts); nonzero only against an end stop.
  double following_error() const;

  /// Commands to the trajectory generator, effective at now() (advance first).
  /// Units: counts, counts/s, counts/s²; positions in the encoder's frame.
  /// Each returns false and changes nothing when a rate or speed is not
  /// finite and > 0.
  bool command_velocity(double velocity, double acceleration, double deceleration);
  bool command_position(double target, double max_speed, double acceleration,
                        double deceleration);
  bool command_stop(double deceleration);
  /// Set the demand to the actual position, at rest (a fault reaction after
  /// a following error; an abrupt stop if the axis moves).
  void align_demand_to_actual();

  const AxisConfig& config() const { return config_; }

  /// The encoder interface's index check (hardware, as a drive's encoder
  /// interface does it): every index pulse must come at the same count, modulo
  /// the counts per revolution, as the first one since power-on (or since
  /// acknowledge_encoder_error()), within the index width + 1 count (moving
  /// the other way the pulse begins at its other end: for the one-count gated
  /// index the same count, for a wider one up to its width further). A pulse elsewhere
  /// latches the error: how many counts it was off (in -P/2..P/2). A jump of a
  /// multiple of P, or one below the tolerance, cannot be seen this way.
  std::optional<std::int64_t> encoder_error() const { return encoder_error_; }
  /// Clears the error (the firmware has reported it); the next index pulse is
  /// the new reference.
  void acknowledge_encoder_error();

  // ---- fault injection (tests) -------------------------------------------

  /// An encoder count jump (noise on the A/B lines, a burst of lost counts):
  /// from now on the count, and every count latched at an edge, reads `counts`
  /// more than the shaft's angle gives. The true motion is not disturbed (the
  /// model's ideal servo follows the demand); the index check finds the jump
  /// at the next index pulse.
  void inject_count_jump(std::int64_t counts);

  // ---- truth side (tests, accuracy study) --------------------------------

  AxisTruth truth() const;
  const std::vector<TruthEdge>& truth_edges() const { return truth_edges_; }
  void clear_truth_edges() { truth_edges_.clear(); }
  /// The edge of `signal` at `time` among the last kRecentTruthEdges edges
  /// (kept whether or not record_truth_edges is set), if there is one.
  static constexpr std::size_t kRecentTruthEdges = 64;
  std::optional<TruthEdge> truth_edge_at(canopen::TimePoint time, TruthSignal signal) const;
  /// Model counts (the unit of SwitchModel's edges and IndexGeometry) minus
  /// this = the encoder's frame (AxisTruth::counts, TruthEdge::counts).
  double truth_origin() const { return origin_floor_; }
  IndexGeometry truth_index() const;
  /// The counts injected by inject_count_jump so far (the count reads this
  /// much more than the shaft's angle gives).
  std::int64_t truth_count_jump() const { return count_jump_; }
  /// Output angle -> position in the encoder's frame (real-valued counts), and back.
  double truth_counts_of(double output_rad) const;
  double truth_output_rad_of(double counts) const;
  /// The switch models (nominal edges, current state), absent if not fitted.
  const SwitchModel* truth_home_switch() const;
  const SwitchModel* truth_negative_limit() const;
  const SwitchModel* truth_positive_limit() const;

 private:
  struct Candidate;

  double seconds_of(canopen::TimePoint t) const;
  canopen::TimePoint time_of(double seconds) const;
  std::int64_t count_of(double x) const;
  std::int64_t latched_count(double x, int direction) const;
  bool index_active_at(double x) const;
  bool home_input_level() const;
  void scan_piece(const MotionSegment& segment, double t_begin, double t_end, int direction,
                  std::vector<EdgeEvent>& events);
  std::optional<Candidate> next_index_crossing(double x, int direction) const;
  void emit(std::vector<EdgeEvent>& events, double t, Signal signal, bool level, int direction,
            double x, double velocity);
  void log_truth(double t, TruthSignal signal, bool active, int direction, double x);
  void check_index(std::int64_t count);
  double actual_at(double demand_position) const;

  AxisConfig config_;
  std::shared_ptr<spdlog::logger> logger_;
  canopen::TimePoint epoch_;
  canopen::TimePoint now_;
  double t_ = 0.0;  // seconds since epoch_, = now_

  double counts_per_output_rad_;
  double cpr_;            // counts per motor revolution
  double origin_floor_;   // floor of the power-on position (abs counts)
  double index_base_;     // a_0, abs counts
  double index_width_;
  double stop_min_;       // end stops, abs counts
  double stop_max_;
  double fe_window_;

  MotionProfile profile_;  // absolute frame
  std::optional<SwitchModel> home_;
  std::optional<SwitchModel> negative_limit_;
  std::optional<SwitchModel> positive_limit_;
  bool index_on_ = false;
  std::int64_t index_window_ = 0;  // k of the window we are in while index_on_
  bool home_input_ = false;
  int following_error_side_ = 0;  // 0 inside the window, +1 / -1 beyond
  std::int64_t count_jump_ = 0;                   // injected (inject_count_jump)
  std::optional<std::int64_t> index_reference_;   // count mod P of the reference index pulse
  std::optional<std::int64_t> encoder_error_;     // latched by check_index

  std::vector<TruthEdge> truth_edges_;
  std::deque<TruthEdge> recent_truth_edges_;  // the last kRecentTruthEdges, always
  // sensors() is read several times per control cycle between two changes of
  // the axis; every call that changes the motion or the signals drops it.
  mutable std::optional<SensorView> sensors_;
};

}  // namespace emulator
