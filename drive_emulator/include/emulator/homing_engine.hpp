#pragma once
// The drive's CiA 402 homing procedure (homing mode 6), as a passive state
// machine: it is given the sensors, the trajectory generator's state and the
// edge events of each control cycle, and answers with the motion command to
// apply and, once home is found, the new position offset.
//
// It follows docs/HOMING.md with every DEFAULT
// choice: the slow final approach (section 3.1), edges latched by hardware
// (the EdgeEvent counts), reactions one control cycle late (the caller's
// cycle), no return move to the home point, the home point reading 0x607C
// (section 6), and the error causes of section 5.4. It never reads a clock.
//
// The CiA 402 device owns the start conditions of section 3.2 step 1 (mode 6,
// Operation Enabled, halt = 0, a rising edge of controlword bit 4) and calls
// `start`; a falling edge of bit 4 is `interrupt`, halt = 1 is `halt`; leaving
// Operation Enabled (quick stop, disable, fault) is `abort`.

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <variant>
#include <vector>

#include "canopen/time.hpp"
#include "cia402/homing_errors.hpp"
#include "emulator/homing_method.hpp"
#include "emulator/sensor_events.hpp"

namespace spdlog {
class logger;
}

namespace emulator {

/// Homing errors, written to 0x603F (error code) and sent as EMCY: the
/// manufacturer-specific codes 0xFF01..0xFF09 of cia402/homing_errors.hpp (one
/// per cause, docs/HOMING.md "Homing status bits"); cia402::to_string names them.
using HomingError = cia402::HomingError;

/// Where the procedure stands; `status_bits` maps it onto 0x6041 bits 13, 12, 10.
enum class HomingState : std::uint8_t {
  Idle,         ///< no procedure since power-on                    0,0,1
  InProgress,   ///< running (also braking after an interrupt)      0,0,0
  Interrupted,  ///< bit 4 fell / halt / abort, at standstill       0,0,1
  Attained,     ///< home found and rebased, still braking          0,1,0
  Completed,    ///< homing completed, at standstill                0,1,1
  ErrorMoving,  ///< homing error, still braking                    1,0,0
  Error,        ///< homing error, at standstill                    1,0,1
};

std::string_view to_string(HomingState state);

/// Homing objects, in drive units (counts, counts/s, counts/s²).
struct HomingParameters {
  std::int8_t method = 0;           ///< 0x6098
  double switch_search_speed = 0;   ///< 0x6099:1, Vsw
  double zero_search_speed = 0;     ///< 0x6099:2, Vz
  double acceleration = 0;          ///< 0x609A, A (acceleration and deceleration)
  std::int32_t home_offset = 0;     ///< 0x607C
};

/// When bit 12 rises relative to bit 10 on success.
enum class AttainedReporting : std::uint8_t {
  /// Reference DEFAULT (section 3.2 step 5): bit 12 at the latch, bit 10 at standstill.
  AtLatch,
  /// Bits 12 and 10 together, once the axis has stopped.
  AtStandstill,
};

/// Sign convention of 0x607C (docs/HOMING.md "The rebase: what the home reads").
enum class HomeOffsetConvention : std::uint8_t {
  HomeReadsOffset,         ///< DEFAULT: x_new = x_old - p_h + 0x607C
  HomeReadsNegatedOffset,  ///< VARIANT: the home point reads -0x607C
};

struct HomingConfig {
  /// P, counts between index pulses (one motor revolution).
  std::int64_t index_period = 16000;
  /// Index search distance after E (and for 33/34 after the start); 0 = 2 * P.
  std::int64_t index_search_distance = 0;
  /// Travel allowed for one switch search leg (counts).
  std::int64_t switch_search_travel = 4'000'000;
  /// m of section 8: warn when the edge-to-index distance d < m or d > P - m.
  std::int64_t index_margin = 1600;
  /// Deceleration of the stop after a homing error (the quick-stop ramp
  /// 0x6085); 0 = the homing acceleration 0x609A.
  double error_deceleration = 0;
  AttainedReporting attained_reporting = AttainedReporting::AtLatch;
  HomeOffsetConvention offset_convention = HomeOffsetConvention::HomeReadsOffset;
  /// Methods offered (0x60E3); empty = every implemented method.
  std::vector<std::int8_t> supported_methods{};
};

struct VelocityCommand {
  double velocity = 0;      ///< counts/s, signed
  double acceleration = 0;  ///< counts/s², for speeding up and slowing down
};
struct StopCommand {
  double deceleration = 0;
};
using MotionCommand = std::variant<VelocityCommand, StopCommand>;

/// The trajectory generator as the firmware knows it (encoder frame).
struct MotionFeedback {
  std::int64_t position = 0;  ///< encoder count
  double velocity = 0;        ///< demand velocity, counts/s
  bool at_rest = true;
};

/// What a call asks of the firmware, to be applied at once.
struct HomingOutput {
  std::optional<MotionCommand> command;
  /// New position offset: position actual value = encoder count + offset.
  std::optional<std::int64_t> position_offset;
};

/// What the last successful homing measured (counts in the encoder frame).
struct HomeMeasurement {
  std::int8_t method = 0;
  std::int64_t home_count = 0;  ///< p_h, the latched home, encoder count
  std::int64_t position_offset = 0;
  int final_direction = 0;  ///< Df
  std::optional<std::int64_t> edge_count;  ///< the latched crossing of E
  std::optional<canopen::TimePoint> edge_time;
  /// Section 8: d = (index - E) * Df, 0 < d <= P, and d - P/2 (AX2000 IDN 298).
  std::optional<std::int64_t> edge_to_index_distance;
  std::optional<double> edge_to_index_from_optimum;
  /// d < m or d > P - m: successive homings may land one index period apart.
  bool index_too_close = false;
};

class HomingEngine {
 public:
  explicit HomingEngine(HomingConfig config = {}, std::shared_ptr<spdlog::logger> logger = nullptr);

  /// Whether 0x6098 may hold `method` (0 may: it means "no homing").
  bool accepts_method(std::int8_t method) const;
  bool is_supported(std::int8_t method) const;
  std::vector<std::int8_t> supported_methods() const;

  /// Start a procedure (bit 4 rising edge, start conditions already checked
  /// by the device). Clears bits 10, 12, 13 in this very step; 35/37 complete
  /// at once; method 0 or an unsupported one ends in Error without motion.
  HomingOutput start(const HomingParameters& parameters, const SensorView& sensors,
                     const MotionFeedback& motion, canopen::TimePoint now);

  /// One control cycle: `events` are the edges since the last call, in order.
  HomingOutput update(canopen::TimePoint now, std::span<const EdgeEvent> events,
                      const SensorView& sensors, const MotionFeedback& motion);

  /// Bit 4 fell: stop with A, then Interrupted. No effect once finished.
  HomingOutput interrupt(const MotionFeedback& motion);
  /// Halt (bit 8 = 1): as interrupt (DEFAULT: the procedure is aborted).
  HomingOutput halt(const MotionFeedback& motion);
  /// The state machine left Operation Enabled or the mode changed: the
  /// procedure ends at once without a command (the device stops the axis).
  void abort();
  /// The position is no longer referenced (encoder fault, NMT reset).
  void invalidate_home();

  HomingState state() const { return state_; }
  HomingError error() const { return error_; }
  bool running() const;
  /// Homed since the last start: survives leaving the mode (section 5.3).
  bool homed() const { return homed_; }
  /// Bits 10, 12, 13 of 0x6041 for the current state (homing mode only).
  std::uint16_t statusword_bits() const;
  /// Bit 7 candidate: the last homing's index lay too close to the edge.
  bool index_warning() const { return measurement_ && measurement_->index_too_close; }
  const std::optional<HomeMeasurement>& measurement() const { return measurement_; }
  const HomingConfig& config() const { return config_; }

 private:
  enum class Phase : std::uint8_t;
  void handle(const EdgeEvent& event);
  void on_found(int direction, double speed);
  void enter(Phase phase);
  void stop_then(Phase next);
  void edge_latched(const EdgeEvent& event);
  void finish(std::int64_t home_count);
  void fail(HomingError error);
  void command_velocity(int direction, double speed);
  void command_stop(double deceleration);
  bool is_final_speed(const EdgeEvent& event) const;
  bool limit_allowed(Signal limit) const;
  std::int64_t index_search_distance() const;

  HomingConfig config_;
  std::shared_ptr<spdlog::logger> logger_;
  HomingParameters parameters_{};
  std::optional<HomingMethodInfo> method_;
  HomingState state_ = HomingState::Idle;
  HomingError error_ = HomingError::None;
  Phase phase_;
  Phase after_stop_;
  bool homed_ = false;
  std::optional<HomeMeasurement> measurement_;
  std::optional<MotionCommand> pending_;
  std::optional<std::int64_t> pending_offset_;
  std::int64_t leg_start_ = 0;   // position where the current search leg began
  std::int64_t position_ = 0;    // latest feedback position
  std::optional<EdgeEvent> edge_;  // latched E
  SensorView sensors_{};
};

}  // namespace emulator
