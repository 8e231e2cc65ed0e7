// The CiA 402 device: control cycle, state machine application, supervision
// (following error, limits), faults and EMCY, and the publication of the
// process values into the object dictionary. Mode logic: device_modes.cpp;
// object definitions and hooks: device_objects.cpp.

#include "emulator/cia402_device.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <spdlog/logger.h>

#include "canopen/od_communication.hpp"
#include "device_entries.hpp"
#include "device_truth.hpp"

namespace emulator {

using cia402::DriveState;
using cia402::OperationMode;
using cia402::Statusword;
namespace co = canopen::od;

namespace {

/// The I32 an object shows for a position kept in 64 bits (CiA 402
/// positions wrap modulo 2^32).
std::int32_t wrap32(std::int64_t v) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(static_cast<std::uint64_t>(v) & 0xFFFF'FFFFU));
}

std::int32_t round32(double v) {
  return wrap32(static_cast<std::int64_t>(std::llround(std::clamp(v, -9.0e18, 9.0e18))));
}

// A late call must not replay an unbounded backlog of cycles; past this the
// device skips ahead (and says so).
constexpr int kMaxCatchUpCycles = 100'000;

// publish() runs every control cycle and most process values stay as they
// were: reading the entry is cheaper than encoding a write that would find the
// same bytes (a local write without hooks that changes nothing does nothing).
template <canopen::ScalarValue T>
void publish_value(canopen::ObjectDictionary& od, canopen::Entry& entry, T value) {
  if (entry.get<T>() != value) (void)od.set(entry, value);
}

}  // namespace

Cia402Device::Cia402Device(canopen::ObjectDictionary& od, Axis& axis, DeviceConfig config,
                           canopen::EmcyProducer* emcy, TimeSource time_source,
                           std::shared_ptr<spdlog::logger> logger)
    : od_(od),
      config_(std::move(config)),
      emcy_(emcy),
      time_source_(std::move(time_source)),
      logger_(logger ? std::move(logger) : std::make_shared<spdlog::logger>("emulator.cia402")),
      axis_(axis),
      firmware_(axis, config_.firmware, logger_) {
  if (!time_source_) {
    throw std::invalid_argument(
        "Cia402Device: time_source is empty; pass the executor's clock, e.g. [&] { return executor.now(); }");
  }
  if (!od_.contains(co::k1000_device_type)) {
    co::add_communication_objects(od_, communication_config(config_));
  }
  add_objects();
  attach_hooks();
  write_identity_and_pdos();

  state_machine_.set_quick_stop_option(config_.quick_stop_option);
  state_machine_.power_up();  // transitions 0 and 1: Switch on disabled
  if (mode_supported(config_.initial_mode)) {
    mode_ = static_cast<OperationMode>(config_.initial_mode);
  } else {
    logger_->warn("initial mode of operation {} is not supported (0, 1, 3, 6, 8); starting with 0",
                  config_.initial_mode);
    (void)od_.set(cia402::od::k6060_modes_of_operation, 0, std::int8_t{0});
  }
  next_cycle_ = axis_.now() + firmware_.cycle_period();
  publish();
}

Cia402Device::~Cia402Device() = default;

// ---- Service ----------------------------------------------------------------

void Cia402Device::on_time(canopen::TimePoint now, canopen::FrameSink& out) {
  int cycles = 0;
  while (!asleep_ && next_cycle_ <= now) {
    control_cycle(next_cycle_);
    next_cycle_ += firmware_.cycle_period();
    if (++cycles >= kMaxCatchUpCycles && next_cycle_ <= now) {
      logger_->warn("control cycle {} cycles behind at {} ns: skipping ahead", kMaxCatchUpCycles,
                    now.time_since_epoch().count());
      next_cycle_ = now + firmware_.cycle_period();
    }
  }
  flush_emcy(now, out);
  // Only right after a cycle: an input since the last one may have changed
  // what the next cycle does.
  if (cycles > 0 && config_.event_driven && settled()) asleep_ = true;
}

std::optional<canopen::TimePoint> Cia402Device::next_deadline() const {
  if (asleep_) return emcy_queued_at_;
  if (emcy_queued_at_) return std::min(next_cycle_, *emcy_queued_at_);
  return next_cycle_;
}

void Cia402Device::before_frame(canopen::TimePoint now, canopen::FrameSink& out) {
  if (asleep_) {
    fast_forward(now, true);
    return;
  }
  on_time(now, out);
  // The frame may write an object the next cycle reads (0x6065, 0x607D, ...)
  // without a hook: that cycle must run, whatever the one just run found.
  asleep_ = false;
}

void Cia402Device::wake(canopen::TimePoint now) {
  if (asleep_) fast_forward(now, false);
}

void Cia402Device::fast_forward(canopen::TimePoint now, bool through_now) {
  asleep_ = false;
  const canopen::TimePoint last_skipped = through_now ? now : now - canopen::Duration(1);
  if (next_cycle_ > last_skipped) return;
  const canopen::Duration period = firmware_.cycle_period();
  const canopen::TimePoint last = next_cycle_ + ((last_skipped - next_cycle_) / period) * period;
  firmware_.skip_cycles(last);
  next_cycle_ = last + period;
}

bool Cia402Device::settled() const {
  if (!emcy_queue_.empty() || deferred_previous_ || pending_mode_ || awaiting_stop_) return false;
  if (following_error_since_ || buffered_ || axis_.encoder_error()) return false;
  if (firmware_.homing().running() || firmware_.has_pending_events()) return false;
  if (firmware_.velocity_actual() != 0.0 || !axis_.demand().at_rest) return false;
  // csp taking 0x607A every cycle interpolates on the cycle's own time.
  return !(state_machine_.operation_enabled() &&
           (mode_ == OperationMode::CyclicSynchronousPosition || mode_ == OperationMode::CyclicSynchronousVelocity) &&
           config_.csp_trigger == CspTrigger::ControlCycle);
}

void Cia402Device::on_sync(canopen::TimePoint now) {
  wake(now);
  flush_deferred(now);
  if (config_.csp_trigger == CspTrigger::Sync) {
    canopen::Duration period = firmware_.cycle_period();
    if (last_sync_ && now > *last_sync_ && now - *last_sync_ <= std::chrono::seconds(1)) {
      period = now - *last_sync_;
      sync_period_ = period;
    }
    cyclic_position_demand(now, period);
    cyclic_velocity_demand(now);
  }
  last_sync_ = now;
  publish();
}

void Cia402Device::raise_fault(std::uint16_t error_code, canopen::ErrorRegister register_bits,
                               canopen::TimePoint now) {
  wake(now);
  enter_fault(error_code, register_bits, now);
}

void Cia402Device::invalidate_home() {
  wake(time_source_());
  firmware_.homing().invalidate_home();
  publish();
}

void Cia402Device::reset_application(canopen::TimePoint now) {
  wake(now);
  // Power off first, as the disable voltage command would (transitions 9, 10,
  // 12 coast); in Fault the power stage is off already.
  apply_transition(state_machine_.on_controlword(0), now);
  leave_operation(now);
  pending_mode_.reset();
  awaiting_stop_ = false;
  controlword_ = 0;
  error_code_ = 0;
  fault_emcy_.reset();
  homing_emcy_.reset();
  state_machine_ = DriveStateMachine{};
  state_machine_.set_quick_stop_option(config_.quick_stop_option);
  state_machine_.power_up();
  const auto mode = od_.get<std::int8_t>(cia402::od::k6060_modes_of_operation, 0);
  mode_ = mode_supported(mode) ? static_cast<OperationMode>(mode) : OperationMode::NoMode;
  logger_->info("reset node: Switch on disabled, position no longer referenced");
  invalidate_home();
}

// ---- connection loss (0x6007) ------------------------------------------------------

void Cia402Device::abort_connection(ConnectionLoss cause, canopen::TimePoint now) {
  wake(now);  // an event-driven drive may be asleep (at rest, settled)
  const char* what = "the bus went away";
  if (cause == ConnectionLoss::Heartbeat) what = "the master's heartbeat was lost (0x1016)";
  if (cause == ConnectionLoss::LifeGuarding) what = "life guarding failed (0x100C x 0x100D)";
  const auto option = e_->abort_connection_option->get<std::int16_t>();
  switch (static_cast<AbortConnectionOption>(option)) {
    case AbortConnectionOption::NoAction:
      logger_->warn("{}: 0x6007 = 0, no action; the drive goes on in {}", what,
                    cia402::to_string(state_machine_.state()));
      return;
    case AbortConnectionOption::Fault: {
      logger_->warn("{}: 0x6007 = 1, fault", what);
      const auto code = cause == ConnectionLoss::Bus ? DeviceErrorCode::CommunicationError
                                                     : DeviceErrorCode::LifeGuardOrHeartbeatError;
      enter_fault(static_cast<std::uint16_t>(code), canopen::ErrorRegister::Communication, now);
      return;
    }
    case AbortConnectionOption::DisableVoltage:
      logger_->warn("{}: 0x6007 = 2, disable voltage", what);
      apply_controlword(cia402::controlword_for(cia402::DriveCommand::DisableVoltage), canopen::Via::Local, now);
      return;
    case AbortConnectionOption::QuickStop:
      logger_->warn("{}: 0x6007 = 3, quick stop", what);
      apply_controlword(cia402::controlword_for(cia402::DriveCommand::QuickStop), canopen::Via::Local, now);
      return;
  }
  logger_->warn("{}: 0x6007 = {} is not an option this drive has; quick stop", what, option);
  apply_controlword(cia402::controlword_for(cia402::DriveCommand::QuickStop), canopen::Via::Local, now);
}

// ---- control cycle ------------------------------------------------------------

void Cia402Device::control_cycle(canopen::TimePoint cycle_time) {
  // A hook may have advanced the axis past a cycle that is due (a frame
  // handled before the timer at the same executor step): never go back.
  const canopen::TimePoint t = std::max(cycle_time, axis_.now());
  flush_deferred(t);
  firmware_.cycle(t);
  check_homing_result(t);
  if (pending_mode_ && !firmware_.homing().running()) switch_mode(*pending_mode_, t);
  if (awaiting_stop_ && axis_.demand().at_rest) {
    awaiting_stop_ = false;
    apply_transition(state_machine_.on_axis_stopped(), t);
  }
  supervise(t);
  if (state_machine_.operation_enabled()) {
    if (mode_ == OperationMode::ProfilePosition) profile_position_cycle(t);
    if (config_.csp_trigger == CspTrigger::ControlCycle) {
      if (mode_ == OperationMode::CyclicSynchronousPosition) cyclic_position_demand(t, firmware_.cycle_period());
      if (mode_ == OperationMode::CyclicSynchronousVelocity) cyclic_velocity_demand(t);
    }
    supervise_sync(t);
  }
  publish();
}

// ---- state machine --------------------------------------------------------------

void Cia402Device::apply_controlword(std::uint16_t controlword, canopen::Via via, canopen::TimePoint now) {
  if (via != canopen::Via::Pdo) flush_deferred(now);
  const std::uint16_t previous = controlword_;
  controlword_ = controlword;
  const Transition t = state_machine_.on_controlword(controlword);
  if (t.number >= 0) {
    logger_->debug("controlword 0x{:04X}: transition {} {} -> {}", controlword, t.number,
                   cia402::to_string(t.from), cia402::to_string(t.to));
    apply_transition(t, now);
  }
  if (via == canopen::Via::Pdo) {
    if (!deferred_previous_) deferred_previous_ = previous;
  } else if (state_machine_.operation_enabled() && !pending_mode_) {
    mode_controlword(previous, controlword, now);
  }
  publish();
}

void Cia402Device::flush_deferred(canopen::TimePoint now) {
  if (!deferred_previous_) return;
  const std::uint16_t previous = *deferred_previous_;
  deferred_previous_.reset();
  if (state_machine_.operation_enabled() && !pending_mode_) {
    mode_controlword(previous, controlword_, now);
    publish();
  }
}

void Cia402Device::apply_transition(const Transition& t, canopen::TimePoint now) {
  switch (t.action) {
    case PowerAction::None:
    case PowerAction::EnablePower:
      break;
    case PowerAction::EnableOperation:
      enter_mode(now);
      break;
    case PowerAction::DisablePower:
    case PowerAction::DisableOperation: {
      leave_operation(now);
      // 0x605B applies to transition 8 (shutdown), 0x605C to 5 (disable
      // operation); every other power-off coasts.
      std::int16_t option = 0;
      if (t.number == 8) option = e_->shutdown_option->get<std::int16_t>();
      if (t.number == 5) option = e_->disable_operation_option->get<std::int16_t>();
      const bool slow_down = option == static_cast<std::int16_t>(DisableOption::SlowDown);
      firmware_.stop(slow_down ? slow_down_deceleration() : config_.coast_deceleration, now);
      awaiting_stop_ = false;
      break;
    }
    case PowerAction::StopSlowDown:
      leave_operation(now);
      firmware_.stop(slow_down_deceleration(), now);
      awaiting_stop_ = true;
      break;
    case PowerAction::StopQuick:
      leave_operation(now);
      firmware_.stop(quick_stop_deceleration(), now);
      awaiting_stop_ = true;
      break;
  }
  if (t.number == 15) {
    // Fault reset: the fault is acknowledged.
    logger_->info("fault reset: error code 0x{:04X} cleared", error_code_);
    if (fault_emcy_) queue_emcy(false, canopen::EmcyError{canopen::EmcyCode{*fault_emcy_}}, now);
    fault_emcy_.reset();
    error_code_ = 0;
  }
}

void Cia402Device::leave_operation(canopen::TimePoint now) {
  HomingEngine& homing = firmware_.homing();
  if (homing.running()) {
    logger_->info("homing aborted: the drive left Operation enabled");
    homing.abort();
  }
  current_.reset();
  buffered_.reset();
  set_point_acknowledge_ = false;
  commanded_velocity_ = 0.0;
  following_error_since_.reset();
  following_error_ = false;
  deferred_previous_.reset();
  if (pending_mode_) switch_mode(*pending_mode_, now);
}

void Cia402Device::enter_fault(std::uint16_t error_code, canopen::ErrorRegister bits, canopen::TimePoint now) {
  const DriveState s = state_machine_.state();
  if (s == DriveState::Fault || s == DriveState::FaultReactionActive) {
    logger_->debug("fault 0x{:04X} while already in {}: not recorded again", error_code, cia402::to_string(s));
    return;
  }
  const auto option = static_cast<FaultReactionOption>(e_->fault_reaction_option->get<std::int16_t>());
  const Transition t = state_machine_.on_fault(option != FaultReactionOption::DisableDrive);
  logger_->warn("fault 0x{:04X} in {}: transition 13 to {}", error_code, cia402::to_string(s),
                cia402::to_string(t.to));
  error_code_ = error_code;
  leave_operation(now);
  if (t.to == DriveState::FaultReactionActive) {
    firmware_.stop(option == FaultReactionOption::SlowDownRamp ? slow_down_deceleration()
                                                               : quick_stop_deceleration(),
                   now);
    awaiting_stop_ = true;
  } else {
    firmware_.stop(config_.coast_deceleration, now);
    awaiting_stop_ = false;
  }
  if (fault_emcy_ != error_code) {
    fault_emcy_ = error_code;
    queue_emcy(true, canopen::EmcyError{canopen::EmcyCode{error_code}, bits}, now);
  }
  publish();
}

// ---- supervision ------------------------------------------------------------------

void Cia402Device::supervise(canopen::TimePoint t) {
  // The encoder's index check found a count jump: the count no longer matches
  // the shaft, so the position is not referenced any more; in every state.
  if (const std::optional<std::int64_t> off = axis_.encoder_error()) {
    logger_->warn("encoder fault: an index pulse came {} counts off its position", *off);
    axis_.acknowledge_encoder_error();
    invalidate_home();
    enter_fault(static_cast<std::uint16_t>(DeviceErrorCode::IncrementalSensor1Fault), canopen::ErrorRegister::Generic,
                t);
    return;
  }
  const SensorView inputs = firmware_.inputs();
  const std::int64_t position = firmware_.position_actual();
  const bool limits = software_limits_enabled();
  const std::int64_t min = e_->software_limit_min->get<std::int32_t>();
  const std::int64_t max = e_->software_limit_max->get<std::int32_t>();
  software_limit_active_ = limits && (position >= max || position <= min);

  // A block ends when what caused it is gone.
  if (blocked_direction_ > 0 && !inputs.positive_limit && !(limits && position >= max)) blocked_direction_ = 0;
  if (blocked_direction_ < 0 && !inputs.negative_limit && !(limits && position <= min)) blocked_direction_ = 0;

  if (!state_machine_.operation_enabled() || mode_ == OperationMode::Homing || mode_ == OperationMode::NoMode) {
    following_error_since_.reset();
    following_error_ = false;
    return;
  }

  // Following error (0x6065 window, 0x6066 time out).
  const std::uint32_t window = e_->following_error_window->get<std::uint32_t>();
  const double error = firmware_.following_error();
  if (window != 0xFFFF'FFFFU && std::abs(error) > static_cast<double>(window)) {
    following_error_ = true;
    if (!following_error_since_) following_error_since_ = t;
    const auto time_out = std::chrono::milliseconds(e_->following_error_time_out->get<std::uint16_t>());
    if (t - *following_error_since_ >= time_out) {
      logger_->warn("following error {:.0f} counts beyond the window {} (0x6065) for {} ms", error, window,
                    time_out.count());
      axis_.align_demand_to_actual();
      enter_fault(static_cast<std::uint16_t>(DeviceErrorCode::FollowingError), canopen::ErrorRegister::DeviceProfile,
                  t);
      return;
    }
  } else {
    following_error_ = false;
    following_error_since_.reset();
  }

  // Limit switches and software limits, toward which the axis moves.
  const double v = axis_.demand().velocity;
  const int direction = v > 0.0 ? 1 : (v < 0.0 ? -1 : 0);
  if (direction == 0 || blocked_toward(direction)) return;
  const bool on_limit_switch = direction > 0 ? inputs.positive_limit : inputs.negative_limit;
  const bool on_software_limit = limits && mode_ != OperationMode::ProfilePosition &&
                                 (direction > 0 ? position >= max : position <= min);
  if (on_limit_switch && config_.limit_switch_reaction == LimitSwitchReaction::Fault) {
    logger_->warn("{} limit switch reached at position {}", direction > 0 ? "positive" : "negative", position);
    enter_fault(static_cast<std::uint16_t>(DeviceErrorCode::ReferenceLimit), canopen::ErrorRegister::DeviceProfile,
                t);
    return;
  }
  if (on_limit_switch || on_software_limit) {
    logger_->info("{} {} reached at position {}: stop, no motion further that way",
                  direction > 0 ? "positive" : "negative", on_limit_switch ? "limit switch" : "software limit",
                  position);
    firmware_.stop(quick_stop_deceleration(), t);
    blocked_direction_ = direction;
    commanded_velocity_ = 0.0;
  }
}

// ---- EMCY and the error objects ------------------------------------------------------

void Cia402Device::queue_emcy(bool raise, canopen::EmcyError error, canopen::TimePoint now) {
  if (emcy_ == nullptr) {
    record_error_locally(raise, error);
    return;
  }
  emcy_queue_.push_back({raise, error});
  if (!emcy_queued_at_) emcy_queued_at_ = now;
}

void Cia402Device::flush_emcy(canopen::TimePoint now, canopen::FrameSink& out) {
  if (emcy_ == nullptr || emcy_queue_.empty()) return;
  for (const EmcyAction& a : emcy_queue_) {
    if (a.raise) {
      (void)emcy_->raise(a.error, now, out);
    } else {
      (void)emcy_->clear(a.error.code, now, out);
    }
  }
  emcy_queue_.clear();
  emcy_queued_at_.reset();
  mirror_error_objects();
}

// 0x1001 and 0x1003 show what the producer keeps (the same values, whoever
// else mirrors them).
void Cia402Device::mirror_error_objects() {
  if (canopen::Entry* reg = od_.find(co::k1001_error_register, 0)) (void)od_.set(*reg, emcy_->error_register());
  if (!od_.contains(co::k1003_pre_defined_error_field)) return;
  std::uint8_t count = 0;
  for (std::uint8_t s = 1; s <= emcy_->history_count(); ++s) {
    canopen::Entry* field = od_.find(co::k1003_pre_defined_error_field, s);
    if (field == nullptr) break;
    (void)od_.set(*field, emcy_->history_entry(s).value_or(0));
    count = s;
  }
  (void)od_.set(co::k1003_pre_defined_error_field, 0, count);
}

void Cia402Device::record_error_locally(bool raise, const canopen::EmcyError& error) {
  const auto same = [&](const canopen::EmcyError& e) { return e.code == error.code; };
  if (raise) {
    if (std::any_of(local_errors_.begin(), local_errors_.end(), same)) return;
    local_errors_.push_back(error);
    if (od_.contains(co::k1003_pre_defined_error_field)) {
      co::push_error_history(od_, std::uint32_t{error.history_info} << 16 | static_cast<std::uint16_t>(error.code));
    }
  } else {
    std::erase_if(local_errors_, same);
  }
  std::uint8_t bits = local_errors_.empty() ? 0 : canopen::to_byte(canopen::ErrorRegister::Generic);
  for (const auto& e : local_errors_) bits = static_cast<std::uint8_t>(bits | canopen::to_byte(e.register_bits));
  if (canopen::Entry* reg = od_.find(co::k1001_error_register, 0)) (void)od_.set(*reg, bits);
}

// ---- publication ----------------------------------------------------------------------

bool Cia402Device::halted() const {
  return cia402::has(controlword_, cia402::Controlword::Halt);
}

std::uint16_t Cia402Device::compute_statusword() const {
  std::uint16_t sw = state_machine_.statusword_bits();
  sw |= cia402::bit(Statusword::Remote);
  if (firmware_.homing().index_warning()) sw |= cia402::bit(Statusword::Warning);
  // Bit 15 (manufacturer-specific): the homed flag, visible outside mode 6 too.
  if (firmware_.homing().homed()) sw |= cia402::bit(Statusword::PositionReferenced);
  const SensorView inputs = firmware_.inputs();
  if (inputs.negative_limit || inputs.positive_limit || software_limit_active_ || target_clamped_) {
    sw |= cia402::bit(Statusword::InternalLimitActive);
  }
  if (state_machine_.state() != DriveState::NotReadyToSwitchOn) sw |= mode_bits();
  return sw;
}

void Cia402Device::publish() {
  auto& d = od_;
  Entries& e = *e_;
  statusword_ = compute_statusword();
  publish_value(d, *e.statusword, statusword_);
  publish_value(d, *e.mode_display, static_cast<std::int8_t>(mode_));
  publish_value(d, *e.error_code, error_code_);

  const std::int64_t offset = firmware_.position_offset();
  publish_value(d, *e.position_actual, wrap32(firmware_.position_actual()));
  publish_value(d, *e.position_internal, wrap32(axis_.sensors().encoder_count));
  publish_value(d, *e.position_demand, round32(axis_.demand().position + static_cast<double>(offset)));
  publish_value(d, *e.velocity_actual, round32(firmware_.velocity_actual()));
  publish_value(d, *e.following_error_actual, round32(firmware_.following_error()));
  publish_value(d, *e.digital_inputs, firmware_.inputs().digital_inputs());

  const TouchProbes& probes = firmware_.touch_probes();
  publish_value(d, *e.probe_status, probes.status());
  for (unsigned probe = 1; probe <= 2; ++probe) {
    const unsigned i = 2 * (probe - 1);
    publish_value(d, *e.probe_value[i], wrap32(probes.rising_position(probe)));
    publish_value(d, *e.probe_value[i + 1], wrap32(probes.falling_position(probe)));
    publish_value(d, *e.probe_time_stamp[i], probes.rising_time_ns(probe));
    publish_value(d, *e.probe_time_stamp[i + 1], probes.falling_time_ns(probe));
    publish_value(d, *e.probe_counter[i], probes.rising_count(probe));
    publish_value(d, *e.probe_counter[i + 1], probes.falling_count(probe));
  }

  // 0x2000: the last switch + index homing's edge-to-index distance.
  const HomingEngine& homing = firmware_.homing();
  const auto& m = homing.measurement();
  const bool valid = homing.homed() && m.has_value();
  publish_value(d, *e.home_switch_distance[7], static_cast<std::uint8_t>(valid ? 1 : 0));
  if (valid) {
    publish_value(d, *e.home_switch_distance[0], wrap32(m->edge_to_index_distance.value_or(0)));
    publish_value(d, *e.home_switch_distance[1], round32(m->edge_to_index_from_optimum.value_or(0.0)));
    publish_value(d, *e.home_switch_distance[2], static_cast<std::uint8_t>(m->index_too_close ? 1 : 0));
    publish_value(d, *e.home_switch_distance[3], wrap32(m->home_count));
    publish_value(d, *e.home_switch_distance[4], wrap32(m->edge_count.value_or(m->home_count)));
  }
  publish_truth(true);
}

}  // namespace emulator
