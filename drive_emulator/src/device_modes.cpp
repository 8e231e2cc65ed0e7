// Modes of operation of the CiA 402 device (IEC 61800-7-201 §6.3-6.6):
// homing (6), profile position (1), profile velocity (3), cyclic synchronous
// position (8) and velocity (9); the mode-specific controlword bits and
// statusword bits 10, 12, 13.

#include <algorithm>
#include <cmath>

#include <spdlog/logger.h>

#include "device_entries.hpp"
#include "emulator/cia402_device.hpp"

namespace emulator {

using cia402::Controlword;
using cia402::OperationMode;
using cia402::Statusword;
using cia402::has;

namespace {

// Statusword bit 12 in pv: "speed" (1 = speed 0, |v| <= 0x606F); in csp and
// csv: "drive follows the command value" (IEC 61800-7-201 §6.4, §6.6, §6.7).
constexpr std::uint16_t kPvSpeedZero = 1U << 12;
constexpr std::uint16_t kCspFollowsCommand = 1U << 12;

int sign(double v) { return v > 0.0 ? 1 : (v < 0.0 ? -1 : 0); }

double u32(const canopen::Entry* e) { return static_cast<double>(e->get<std::uint32_t>()); }

bool rose(std::uint16_t previous, std::uint16_t now, Controlword b) { return has(now, b) && !has(previous, b); }
bool fell(std::uint16_t previous, std::uint16_t now, Controlword b) { return !has(now, b) && has(previous, b); }

}  // namespace

// ---- mode selection ---------------------------------------------------------------

bool Cia402Device::mode_supported(std::int8_t mode) const {
  switch (static_cast<OperationMode>(mode)) {
    case OperationMode::NoMode:
    case OperationMode::ProfilePosition:
    case OperationMode::ProfileVelocity:
    case OperationMode::Homing:
    case OperationMode::CyclicSynchronousPosition:
    case OperationMode::CyclicSynchronousVelocity:
      return true;
    default:
      return false;
  }
}

canopen::SdoAbort Cia402Device::request_mode(std::int8_t value, canopen::TimePoint now) {
  if (!mode_supported(value)) {
    logger_->info("0x6060 = {} refused: supported modes are 0, 1 (pp), 3 (pv), 6 (homing), 8 (csp), 9 (csv)", value);
    return canopen::SdoAbort::InvalidValue;
  }
  const auto mode = static_cast<OperationMode>(value);
  if (pending_mode_) {
    pending_mode_ = mode;  // still braking out of homing: the latest request wins
  } else if (mode != mode_ && mode_ == OperationMode::Homing && firmware_.homing().running()) {
    // Reference 5.4 DEFAULT: STOP with the homing acceleration, then switch.
    logger_->info("0x6060 = {} during homing: stopping the procedure first", value);
    firmware_.interrupt_homing(now);
    pending_mode_ = mode;
  } else {
    switch_mode(mode, now);
  }
  flush_deferred(now);  // an RPDO's controlword acts in the new mode
  publish();
  return canopen::SdoAbort::None;
}

void Cia402Device::switch_mode(OperationMode mode, canopen::TimePoint now) {
  pending_mode_.reset();
  if (mode == mode_) return;
  const OperationMode old = mode_;
  // The old mode's motion ends on its ramp; the new mode starts from rest.
  if (state_machine_.operation_enabled() && old != OperationMode::Homing && !axis_.demand().at_rest) {
    firmware_.stop(slow_down_deceleration(), now);
  }
  current_.reset();
  buffered_.reset();
  set_point_acknowledge_ = false;
  target_clamped_ = false;
  commanded_velocity_ = 0.0;
  last_sync_.reset();
  sync_period_.reset();
  sync_lost_ = false;
  mode_ = mode;
  logger_->debug("mode of operation {} -> {}", static_cast<int>(old), static_cast<int>(mode));
  enter_mode(now);
}

void Cia402Device::enter_mode(canopen::TimePoint now) {
  if (!state_machine_.operation_enabled()) return;
  previous_target_ = firmware_.position_actual();
  if (mode_ == OperationMode::ProfileVelocity) apply_profile_velocity(now);
}

void Cia402Device::mode_controlword(std::uint16_t previous, std::uint16_t cw, canopen::TimePoint now) {
  switch (mode_) {
    case OperationMode::Homing:
      homing_controlword(previous, cw, now);
      break;
    case OperationMode::ProfilePosition:
      profile_position_controlword(previous, cw, now);
      break;
    case OperationMode::ProfileVelocity:
      if (has(previous, Controlword::Halt) != has(cw, Controlword::Halt)) apply_profile_velocity(now);
      break;
    case OperationMode::CyclicSynchronousPosition:
    case OperationMode::CyclicSynchronousVelocity:
      // Released, the next demand (SYNC or cycle) takes over again.
      if (rose(previous, cw, Controlword::Halt)) firmware_.stop(halt_deceleration(), now);
      break;
    default:
      break;
  }
}

std::uint16_t Cia402Device::mode_bits() const {
  const Demand demand = axis_.demand();
  const auto bit = [](Statusword b) { return cia402::bit(b); };
  std::uint16_t bits = 0;
  switch (mode_) {
    case OperationMode::Homing:
      return firmware_.homing().statusword_bits();
    case OperationMode::ProfilePosition:
      if (halted() ? demand.at_rest : set_point_reached()) bits |= bit(Statusword::TargetReached);
      if (set_point_acknowledge_) bits |= bit(Statusword::SetPointAcknowledge);
      if (following_error_) bits |= bit(Statusword::FollowingError);
      return bits;
    case OperationMode::ProfileVelocity: {
      const double window = static_cast<double>(e_->velocity_window->get<std::uint16_t>());
      const double threshold = static_cast<double>(e_->velocity_threshold->get<std::uint16_t>());
      const bool reached = halted() ? demand.at_rest : std::abs(demand.velocity - commanded_velocity_) <= window;
      if (reached) bits |= bit(Statusword::TargetReached);
      if (std::abs(demand.velocity) <= threshold) bits |= kPvSpeedZero;
      return bits;
    }
    case OperationMode::CyclicSynchronousPosition:
      if (state_machine_.operation_enabled() && !halted()) bits |= kCspFollowsCommand;
      if (following_error_) bits |= bit(Statusword::FollowingError);
      return bits;
    case OperationMode::CyclicSynchronousVelocity:
      if (state_machine_.operation_enabled() && !halted() && !sync_lost_) bits |= kCspFollowsCommand;
      return bits;
    default:
      return 0;
  }
}

// ---- homing (6) -----------------------------------------------------------------------

void Cia402Device::homing_controlword(std::uint16_t previous, std::uint16_t cw, canopen::TimePoint now) {
  const HomingEngine& homing = firmware_.homing();
  if (homing.running()) {
    if (rose(previous, cw, Controlword::Halt)) {
      firmware_.halt_homing(now);
    } else if (fell(previous, cw, Controlword::HomingOperationStart)) {
      firmware_.interrupt_homing(now);
    }
    return;
  }
  // Reference 3.2 step 1: a rising edge of bit 4 with halt = 0 (an edge while
  // halt = 1 is ignored).
  if (rose(previous, cw, Controlword::HomingOperationStart) && !has(cw, Controlword::Halt)) start_homing(now);
}

void Cia402Device::start_homing(canopen::TimePoint now) {
  if (homing_emcy_) {
    queue_emcy(false, canopen::EmcyError{canopen::EmcyCode{*homing_emcy_}}, now);
    if (error_code_ == *homing_emcy_) error_code_ = 0;
    homing_emcy_.reset();
  }
  HomingParameters p;
  p.method = e_->homing_method->get<std::int8_t>();
  p.switch_search_speed = u32(e_->homing_switch_speed);
  p.zero_search_speed = u32(e_->homing_zero_speed);
  p.acceleration = u32(e_->homing_acceleration);
  p.home_offset = e_->home_offset->get<std::int32_t>();
  logger_->info("homing method {} started (Vsw {}, Vz {}, A {}, home offset {})", p.method,
                p.switch_search_speed, p.zero_search_speed, p.acceleration, p.home_offset);
  homing_error_reported_ = false;
  firmware_.start_homing(p, now);
  check_homing_result(now);
}

void Cia402Device::check_homing_result(canopen::TimePoint now) {
  const HomingEngine& homing = firmware_.homing();
  if (homing_error_reported_) return;
  if (homing.state() != HomingState::ErrorMoving && homing.state() != HomingState::Error) return;
  homing_error_reported_ = true;
  const auto code = static_cast<std::uint16_t>(homing.error());
  error_code_ = code;
  homing_emcy_ = code;
  canopen::EmcyError error{canopen::EmcyCode{code}, canopen::ErrorRegister::Manufacturer};
  error.manufacturer[0] = static_cast<std::uint8_t>(e_->homing_method->get<std::int8_t>());
  logger_->warn("homing error 0x{:04X}: {}", code, to_string(homing.error()));
  queue_emcy(true, error, now);
}

// ---- profile position (1) ----------------------------------------------------------------

void Cia402Device::profile_position_controlword(std::uint16_t previous, std::uint16_t cw,
                                                canopen::TimePoint now) {
  const bool halt = has(cw, Controlword::Halt);
  if (rose(previous, cw, Controlword::Halt)) firmware_.stop(halt_deceleration(), now);
  if (fell(previous, cw, Controlword::Halt) && current_ && !set_point_reached()) start_set_point(*current_, now);

  if (rose(previous, cw, Controlword::NewSetPoint)) {
    const SetPoint sp{set_point_target(e_->target_position->get<std::int32_t>(), has(cw, Controlword::AbsRel))};
    if (!current_ || has(cw, Controlword::ChangeSetImmediately) || set_point_reached()) {
      current_ = sp;
      buffered_.reset();
      previous_target_ = sp.target;
      set_point_acknowledge_ = true;
      if (!halt) start_set_point(sp, now);
    } else if (!buffered_) {
      buffered_ = sp;  // executed when the current one is reached
      previous_target_ = sp.target;
      set_point_acknowledge_ = true;
    } else {
      logger_->info("new set-point {} ignored: one set-point is already buffered", sp.target);
    }
  }
  if (!has(cw, Controlword::NewSetPoint) && !buffered_) set_point_acknowledge_ = false;
}

std::int64_t Cia402Device::set_point_target(std::int32_t value, bool relative) {
  const std::int64_t target = relative ? previous_target_ + value : std::int64_t{value};
  const std::int64_t clamped = clamp_to_software_limits(target);
  target_clamped_ = clamped != target;
  return clamped;
}

void Cia402Device::start_set_point(const SetPoint& sp, canopen::TimePoint now) {
  const int direction = sign(static_cast<double>(sp.target - firmware_.position_actual()));
  if (blocked_toward(direction)) {
    logger_->info("set-point {} not executed: a limit blocks motion that way", sp.target);
    return;
  }
  const double speed = std::min(u32(e_->profile_velocity), u32(e_->max_profile_velocity));
  if (!firmware_.move_to(static_cast<double>(sp.target), speed, u32(e_->profile_acceleration),
                         u32(e_->profile_deceleration), now)) {
    logger_->warn("set-point {} not executed: 0x6081 ({}), 0x607F, 0x6083 ({}) and 0x6084 ({}) must be > 0",
                  sp.target, speed, u32(e_->profile_acceleration), u32(e_->profile_deceleration));
  }
}

bool Cia402Device::set_point_reached() const {
  if (!axis_.demand().at_rest) return false;
  if (!current_) return true;
  const auto window = static_cast<std::int64_t>(e_->position_window->get<std::uint32_t>());
  return std::abs(current_->target - firmware_.position_actual()) <= window;
}

void Cia402Device::profile_position_cycle(canopen::TimePoint now) {
  if (buffered_ && !halted() && set_point_reached()) {
    current_ = buffered_;
    buffered_.reset();
    start_set_point(*current_, now);
  }
  if (!has(controlword_, Controlword::NewSetPoint) && !buffered_) set_point_acknowledge_ = false;
}

// ---- profile velocity (3) -----------------------------------------------------------------

void Cia402Device::apply_profile_velocity(canopen::TimePoint now) {
  if (!state_machine_.operation_enabled() || mode_ != OperationMode::ProfileVelocity) return;
  if (halted()) {
    commanded_velocity_ = 0.0;
    firmware_.stop(halt_deceleration(), now);
    return;
  }
  const double limit = u32(e_->max_profile_velocity);
  double v = std::clamp(static_cast<double>(e_->target_velocity->get<std::int32_t>()), -limit, limit);
  if (blocked_toward(sign(v))) v = 0.0;
  commanded_velocity_ = v;
  if (!firmware_.move_velocity(v, u32(e_->profile_acceleration), u32(e_->profile_deceleration), now)) {
    logger_->warn("target velocity {} not executed: 0x6083 and 0x6084 must be > 0", v);
  }
}

// ---- cyclic synchronous position (8) ----------------------------------------------------------

void Cia402Device::cyclic_position_demand(canopen::TimePoint now, canopen::Duration period) {
  if (!state_machine_.operation_enabled() || mode_ != OperationMode::CyclicSynchronousPosition || halted()) {
    return;
  }
  const auto requested = std::int64_t{e_->target_position->get<std::int32_t>()};
  const std::int64_t target = clamp_to_software_limits(requested);
  target_clamped_ = target != requested;
  const double demand = axis_.demand().position + static_cast<double>(firmware_.position_offset());
  const double distance = static_cast<double>(target) - demand;
  if (blocked_toward(sign(distance))) return;
  if (std::abs(distance) < 1e-6 && axis_.demand().at_rest) return;
  // The line from the demand to the target, covered in one period.
  const double seconds = std::chrono::duration<double>(period).count();
  const double speed = std::min(std::max(std::abs(distance) / seconds, 1.0), u32(e_->max_profile_velocity));
  const double a = config_.csp_corner_acceleration;
  if (!firmware_.move_to(static_cast<double>(target), speed, a, a, now)) {
    logger_->warn("csp demand {} not executed: 0x607F must be > 0", target);
  }
}

// ---- cyclic synchronous velocity (9) ----------------------------------------------------------

void Cia402Device::cyclic_velocity_demand(canopen::TimePoint now) {
  if (!state_machine_.operation_enabled() || mode_ != OperationMode::CyclicSynchronousVelocity || halted()) {
    return;
  }
  sync_lost_ = false;
  const double limit = u32(e_->max_profile_velocity);
  double v = std::clamp(static_cast<double>(e_->target_velocity->get<std::int32_t>()), -limit, limit);
  if (blocked_toward(sign(v))) v = 0.0;
  if (v == 0.0 && axis_.demand().at_rest) return;
  commanded_velocity_ = v;
  const double a = config_.csp_corner_acceleration;
  if (!firmware_.move_velocity(v, a, a, now)) {
    logger_->warn("csv demand {} not executed: the corner acceleration must be > 0", v);
  }
}

void Cia402Device::supervise_sync(canopen::TimePoint now) {
  // CspTrigger::ControlCycle takes the demand every cycle: no SYNC to miss.
  if (mode_ != OperationMode::CyclicSynchronousVelocity || config_.csp_trigger != CspTrigger::Sync) return;
  if (!state_machine_.operation_enabled() || sync_lost_ || !last_sync_ || !sync_period_) return;
  if (axis_.demand().at_rest || now - *last_sync_ <= 3 * *sync_period_) return;
  sync_lost_ = true;
  commanded_velocity_ = 0.0;
  logger_->warn("csv: no SYNC for {:.1f} ms (the last ones came every {:.1f} ms): quick stop",
                std::chrono::duration<double, std::milli>(now - *last_sync_).count(),
                std::chrono::duration<double, std::milli>(*sync_period_).count());
  firmware_.stop(quick_stop_deceleration(), now);
}

// ---- ramps and limits ---------------------------------------------------------------------------

double Cia402Device::quick_stop_deceleration() const {
  const double d = u32(e_->quick_stop_deceleration);
  return d > 0.0 ? d : config_.coast_deceleration;
}

double Cia402Device::slow_down_deceleration() const {
  const double d = mode_ == OperationMode::Homing ? u32(e_->homing_acceleration) : u32(e_->profile_deceleration);
  return d > 0.0 ? d : quick_stop_deceleration();
}

double Cia402Device::halt_deceleration() const {
  const auto option = static_cast<HaltOption>(e_->halt_option->get<std::int16_t>());
  return option == HaltOption::SlowDownRamp ? slow_down_deceleration() : quick_stop_deceleration();
}

bool Cia402Device::software_limits_enabled() const {
  // Reference 5.4 DEFAULT: not enforced until the axis is homed.
  return firmware_.homing().homed() &&
         e_->software_limit_min->get<std::int32_t>() < e_->software_limit_max->get<std::int32_t>();
}

std::int64_t Cia402Device::clamp_to_software_limits(std::int64_t position) {
  if (!software_limits_enabled()) return position;
  return std::clamp<std::int64_t>(position, e_->software_limit_min->get<std::int32_t>(),
                                  e_->software_limit_max->get<std::int32_t>());
}

}  // namespace emulator
