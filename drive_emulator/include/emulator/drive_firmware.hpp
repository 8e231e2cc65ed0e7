#pragma once
// The drive's firmware core for one axis: the control cycle that advances the
// axis, feeds the hardware latches to the touch probes and the homing engine,
// applies their commands, and keeps the position actual value (encoder count +
// offset, rebased by homing). The CiA 402 device (object dictionary, state
// machine, modes, PDOs) sits on top of it.
//
// Timing: the firmware reacts once per control cycle (`cycle`, called every
// `cycle_period` by the executor, virtual or real time). Latches are exact;
// reactions come at the next cycle, so a stop after an edge overshoots by
// speed x reaction delay + the braking distance v² / (2a), as the paper's
// "stopping with inertia" describes. Commands given between cycles (a
// controlword) take effect at their own time: each entry point advances the
// axis to `now` first.

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "canopen/time.hpp"
#include "emulator/axis.hpp"
#include "emulator/homing_engine.hpp"
#include "emulator/touch_probe.hpp"

namespace spdlog {
class logger;
}

namespace emulator {

struct FirmwareConfig {
  /// Control cycle of the firmware (the homing engine's reaction granularity).
  canopen::Duration cycle_period = std::chrono::milliseconds(1);
  HomingConfig homing{};
  TouchProbeConfig touch_probes{};
};

class DriveFirmware {
 public:
  /// `axis` must outlive the firmware. Throws std::invalid_argument if the
  /// cycle period is not > 0.
  DriveFirmware(Axis& axis, FirmwareConfig config = {},
                std::shared_ptr<spdlog::logger> logger = nullptr);

  /// One control cycle at `now` (>= the last call's time).
  void cycle(canopen::TimePoint now);
  canopen::Duration cycle_period() const { return config_.cycle_period; }
  /// Edges processed by the last call that advanced the axis.
  std::span<const EdgeEvent> last_events() const { return events_; }
  /// Edges the axis produced since the last cycle, not yet seen by homing.
  bool has_pending_events() const { return !pending_events_.empty(); }
  /// The cycles up to `last` were skipped because they had nothing to do
  /// (the axis at rest, the homing engine idle): the firmware stands as if
  /// they had run, its velocity window (0x606C) ending at `last`.
  void skip_cycles(canopen::TimePoint last);

  // ---- feedback (0x6064, 0x606C, 0x60FD) -------------------------------
  /// Position actual value: encoder count + offset (the device wraps it to I32).
  std::int64_t position_actual() const;
  std::int64_t position_offset() const { return offset_; }
  /// Velocity actual value (counts/s): encoder counts over the last cycle.
  double velocity_actual() const { return velocity_actual_; }
  SensorView inputs() const { return axis_.sensors(); }
  double following_error() const { return axis_.following_error(); }

  // ---- homing mode -------------------------------------------------------
  /// Controlword bit 4 rising edge (the device checked mode, state, halt).
  void start_homing(const HomingParameters& parameters, canopen::TimePoint now);
  /// Controlword bit 4 falling edge.
  void interrupt_homing(canopen::TimePoint now);
  /// Controlword bit 8 (halt) set during homing.
  void halt_homing(canopen::TimePoint now);
  HomingEngine& homing() { return homing_; }
  const HomingEngine& homing() const { return homing_; }
  /// Homing procedures started (start_homing calls) since power-on: tells an
  /// observer that a new procedure began even when the last one still ran.
  std::uint32_t homing_starts() const { return homing_starts_; }

  // ---- other modes: positions in 0x6064 units ------------------------------
  bool move_velocity(double velocity, double acceleration, double deceleration,
                     canopen::TimePoint now);
  bool move_to(double position, double max_speed, double acceleration, double deceleration,
               canopen::TimePoint now);
  bool stop(double deceleration, canopen::TimePoint now);

  TouchProbes& touch_probes() { return probes_; }
  const TouchProbes& touch_probes() const { return probes_; }
  Axis& axis() { return axis_; }

 private:
  void sync(canopen::TimePoint now);
  void apply(const HomingOutput& output);
  MotionFeedback feedback() const;

  Axis& axis_;
  FirmwareConfig config_;
  std::shared_ptr<spdlog::logger> logger_;
  HomingEngine homing_;
  TouchProbes probes_;
  std::vector<EdgeEvent> events_;
  std::vector<EdgeEvent> pending_events_;  // advanced between cycles, not yet seen by homing
  std::int64_t offset_ = 0;
  std::uint32_t homing_starts_ = 0;
  std::int64_t last_count_ = 0;
  canopen::TimePoint last_cycle_{};
  double velocity_actual_ = 0.0;
};

}  // namespace emulator
