#include "emulator/drive_firmware.hpp"

#include <stdexcept>
#include <type_traits>
#include <variant>

#include <spdlog/logger.h>

namespace emulator {

DriveFirmware::DriveFirmware(Axis& axis, FirmwareConfig config,
                             std::shared_ptr<spdlog::logger> logger)
    : axis_(axis),
      config_(std::move(config)),
      logger_(std::move(logger)),
      homing_(config_.homing, logger_),
      probes_(config_.touch_probes) {
  if (config_.cycle_period <= canopen::Duration::zero()) {
    throw std::invalid_argument("firmware control cycle period must be > 0 (e.g. 1 ms)");
  }
  last_count_ = axis_.sensors().encoder_count;
  last_cycle_ = axis_.now();
}

// Advance the axis; the probes latch at once (hardware), the homing engine
// sees the edges at the next control cycle (firmware).
void DriveFirmware::sync(canopen::TimePoint now) {
  const std::size_t first = pending_events_.size();
  axis_.advance_to(now, pending_events_);
  for (std::size_t i = first; i < pending_events_.size(); ++i) {
    probes_.on_event(pending_events_[i], offset_);
  }
}

MotionFeedback DriveFirmware::feedback() const {
  const Demand d = axis_.demand();
  return MotionFeedback{axis_.sensors().encoder_count, d.velocity, d.at_rest};
}

void DriveFirmware::cycle(canopen::TimePoint now) {
  sync(now);
  events_.swap(pending_events_);
  pending_events_.clear();
  apply(homing_.update(now, events_, axis_.sensors(), feedback()));

  const std::int64_t count = axis_.sensors().encoder_count;
  const double dt = std::chrono::duration<double>(now - last_cycle_).count();
  velocity_actual_ = dt > 0.0 ? static_cast<double>(count - last_count_) / dt : 0.0;
  last_count_ = count;
  last_cycle_ = now;
}

void DriveFirmware::skip_cycles(canopen::TimePoint last) {
  if (last <= last_cycle_) return;
  sync(last);
  last_count_ = axis_.sensors().encoder_count;
  last_cycle_ = last;
}

void DriveFirmware::apply(const HomingOutput& output) {
  if (output.position_offset) {
    offset_ = *output.position_offset;
  }
  if (!output.command) {
    return;
  }
  std::visit(
      [&](const auto& c) {
        using C = std::decay_t<decltype(c)>;
        if constexpr (std::is_same_v<C, VelocityCommand>) {
          axis_.command_velocity(c.velocity, c.acceleration, c.acceleration);
        } else {
          axis_.command_stop(c.deceleration);
        }
      },
      *output.command);
}

std::int64_t DriveFirmware::position_actual() const {
  return axis_.sensors().encoder_count + offset_;
}

void DriveFirmware::start_homing(const HomingParameters& parameters, canopen::TimePoint now) {
  sync(now);
  pending_events_.clear();  // edges before the start belong to no procedure
  ++homing_starts_;
  apply(homing_.start(parameters, axis_.sensors(), feedback(), now));
}

void DriveFirmware::interrupt_homing(canopen::TimePoint now) {
  sync(now);
  apply(homing_.interrupt(feedback()));
}

void DriveFirmware::halt_homing(canopen::TimePoint now) {
  sync(now);
  apply(homing_.halt(feedback()));
}

bool DriveFirmware::move_velocity(double velocity, double acceleration, double deceleration,
                                  canopen::TimePoint now) {
  sync(now);
  return axis_.command_velocity(velocity, acceleration, deceleration);
}

bool DriveFirmware::move_to(double position, double max_speed, double acceleration,
                            double deceleration, canopen::TimePoint now) {
  sync(now);
  return axis_.command_position(position - static_cast<double>(offset_), max_speed, acceleration,
                                deceleration);
}

bool DriveFirmware::stop(double deceleration, canopen::TimePoint now) {
  sync(now);
  return axis_.command_stop(deceleration);
}

}  // namespace emulator
