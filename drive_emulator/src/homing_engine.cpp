#include "emulator/homing_engine.hpp"

#include <algorithm>
#include <cmath>

#include <spdlog/logger.h>

#include "cia402/drive_state.hpp"

namespace emulator {

// Phases of a procedure. Every motion ends on an *edge* (a hardware latch),
// never on a level: that is what makes the gated (switch AND index) home
// input work and keeps every latched position exact.
enum class HomingEngine::Phase : std::uint8_t {
  Idle,
  Search,          // MOVE(D0, Vsw) until the reference signal becomes active
  SearchReversed,  // cam methods after limit(D0): MOVE(-D0, Vsw)
  Stopping,        // STOP, then after_stop_
  ApproachLeave,   // R = active: MOVE(Df, Vz) until the signal goes inactive = E
  ReEnter,         // guard: MOVE(-Df, Vz) until the signal is active again
  ExitRegion,      // R = inactive: MOVE(-Df, Vz) until the signal goes inactive
  FinalEnter,      // MOVE(Df, Vz) until the signal becomes active = E
  IndexSearch,     // MOVE(Df, Vz) until the first index leading edge after E
  Finishing,       // home found: STOP (no return move)
  Interrupting,    // bit 4 fell or halt: STOP
  ErrorStopping,   // homing error: STOP
};

namespace {

Signal signal_of(HomingSignal s) {
  switch (s) {
    case HomingSignal::NegativeLimit:
      return Signal::NegativeLimit;
    case HomingSignal::PositiveLimit:
      return Signal::PositiveLimit;
    case HomingSignal::HomeSwitch:
    case HomingSignal::None:
      break;
  }
  return Signal::HomeInput;
}

Signal limit_in(int direction) {
  return direction > 0 ? Signal::PositiveLimit : Signal::NegativeLimit;
}

bool positive_finite(double v) { return std::isfinite(v) && v > 0.0; }

}  // namespace

std::string_view to_string(HomingState state) {
  switch (state) {
    case HomingState::Idle:
      return "idle";
    case HomingState::InProgress:
      return "in progress";
    case HomingState::Interrupted:
      return "interrupted";
    case HomingState::Attained:
      return "attained";
    case HomingState::Completed:
      return "completed";
    case HomingState::ErrorMoving:
      return "error, velocity not 0";
    case HomingState::Error:
      return "error, velocity 0";
  }
  return "unknown";
}

HomingEngine::HomingEngine(HomingConfig config, std::shared_ptr<spdlog::logger> logger)
    : config_(std::move(config)),
      logger_(std::move(logger)),
      phase_(Phase::Idle),
      after_stop_(Phase::Idle) {}

bool HomingEngine::is_supported(std::int8_t method) const {
  if (!homing_method_info(method)) {
    return false;
  }
  if (config_.supported_methods.empty()) {
    return true;
  }
  return std::find(config_.supported_methods.begin(), config_.supported_methods.end(), method) !=
         config_.supported_methods.end();
}

bool HomingEngine::accepts_method(std::int8_t method) const {
  return method == 0 || is_supported(method);
}

std::vector<std::int8_t> HomingEngine::supported_methods() const {
  std::vector<std::int8_t> out;
  for (const std::int8_t m : implemented_homing_methods()) {
    if (is_supported(m)) {
      out.push_back(m);
    }
  }
  return out;
}

bool HomingEngine::running() const {
  return state_ == HomingState::InProgress || state_ == HomingState::Attained ||
         state_ == HomingState::ErrorMoving;
}

std::uint16_t HomingEngine::statusword_bits() const {
  // 0x6041 bits 10, 12, 13 in homing mode (cia402::Statusword).
  constexpr auto kReached = cia402::bit(cia402::Statusword::TargetReached);
  constexpr auto kAttained = cia402::bit(cia402::Statusword::HomingAttained);
  constexpr auto kError = cia402::bit(cia402::Statusword::HomingError);
  switch (state_) {
    case HomingState::Idle:
    case HomingState::Interrupted:
      return kReached;
    case HomingState::InProgress:
      return 0;
    case HomingState::Attained:
      return kAttained;
    case HomingState::Completed:
      return kAttained | kReached;
    case HomingState::ErrorMoving:
      return kError;
    case HomingState::Error:
      return kError | kReached;
  }
  return 0;
}

std::int64_t HomingEngine::index_search_distance() const {
  return config_.index_search_distance > 0 ? config_.index_search_distance
                                           : 2 * config_.index_period;
}

HomingOutput HomingEngine::start(const HomingParameters& parameters, const SensorView& sensors,
                                 const MotionFeedback& motion, canopen::TimePoint /*now*/) {
  parameters_ = parameters;
  sensors_ = sensors;
  position_ = motion.position;
  pending_.reset();
  pending_offset_.reset();
  edge_.reset();
  measurement_.reset();
  homed_ = false;
  error_ = HomingError::None;
  method_.reset();
  phase_ = Phase::Idle;

  // Errors found before any motion end in 1,0,1 at once (section 5.4).
  const auto refuse = [&](HomingError e) {
    error_ = e;
    state_ = HomingState::Error;
    if (logger_) {
      logger_->warn("homing method {} refused: {}", parameters.method, to_string(e));
    }
    return HomingOutput{};
  };
  if (parameters.method == 0) {
    return refuse(HomingError::NoHomingMethod);
  }
  if (!is_supported(parameters.method)) {
    return refuse(HomingError::MethodNotSupported);
  }
  method_ = homing_method_info(parameters.method);
  const HomingMethodInfo& m = *method_;
  state_ = HomingState::InProgress;
  if (logger_) {
    logger_->debug("homing method {} started at count {}", m.number, motion.position);
  }

  if (m.family == HomingFamily::CurrentPosition) {
    finish(motion.position);
    return HomingOutput{pending_, pending_offset_};
  }
  if (!positive_finite(parameters.switch_search_speed) ||
      !positive_finite(parameters.zero_search_speed) || !positive_finite(parameters.acceleration)) {
    return refuse(HomingError::InvalidParameters);
  }
  if (sensors.negative_limit && sensors.positive_limit) {
    return refuse(HomingError::BothLimitSwitchesActive);
  }
  const bool limit_active_at_start = sensors.negative_limit || sensors.positive_limit;
  if (limit_active_at_start && m.family != HomingFamily::CamSwitch &&
      !(m.family == HomingFamily::LimitSwitch && sensors.level(signal_of(m.signal)))) {
    return refuse(HomingError::LimitSwitchNotUsedByMethod);
  }

  if (m.family == HomingFamily::IndexOnly) {
    leg_start_ = motion.position;
    enter(Phase::IndexSearch);
  } else if (sensors.level(signal_of(m.signal))) {
    on_found(0, 0.0);
  } else if (m.family == HomingFamily::CamSwitch && sensors.level(limit_in(m.initial_direction))) {
    // A limit active at start counts as "limit reached" (section 3.3).
    enter(Phase::SearchReversed);
  } else {
    enter(Phase::Search);
  }
  return HomingOutput{pending_, pending_offset_};
}

HomingOutput HomingEngine::update(canopen::TimePoint /*now*/, std::span<const EdgeEvent> events,
                                  const SensorView& sensors, const MotionFeedback& motion) {
  pending_.reset();
  pending_offset_.reset();
  position_ = motion.position;
  if (!running()) {
    sensors_ = sensors;
    return {};
  }
  for (const EdgeEvent& event : events) {
    if (event.signal == Signal::NegativeLimit) {
      sensors_.negative_limit = event.level;
    } else if (event.signal == Signal::PositiveLimit) {
      sensors_.positive_limit = event.level;
    }
    handle(event);
  }
  sensors_ = sensors;

  if (motion.at_rest) {
    switch (phase_) {
      case Phase::Stopping:
        enter(after_stop_);
        break;
      case Phase::Finishing:
        state_ = HomingState::Completed;
        phase_ = Phase::Idle;
        break;
      case Phase::Interrupting:
        state_ = HomingState::Interrupted;
        phase_ = Phase::Idle;
        break;
      case Phase::ErrorStopping:
        state_ = HomingState::Error;
        phase_ = Phase::Idle;
        break;
      default:
        break;
    }
  }

  const std::int64_t travelled = position_ - leg_start_;
  if ((phase_ == Phase::Search || phase_ == Phase::SearchReversed) &&
      (travelled > config_.switch_search_travel || -travelled > config_.switch_search_travel)) {
    fail(HomingError::SwitchNotFoundWithinTravel);
  } else if (phase_ == Phase::IndexSearch && method_ &&
             travelled * method_->final_direction > index_search_distance()) {
    fail(HomingError::IndexNotFound);
  }
  return HomingOutput{pending_, pending_offset_};
}

void HomingEngine::handle(const EdgeEvent& event) {
  if (phase_ == Phase::Idle || phase_ == Phase::Finishing || phase_ == Phase::Interrupting ||
      phase_ == Phase::ErrorStopping || !method_) {
    return;
  }
  const HomingMethodInfo& m = *method_;
  const int df = m.final_direction;
  const Signal reference = signal_of(m.signal);

  if (event.signal == Signal::FollowingError) {
    if (event.level) {
      fail(HomingError::FollowingError);
    }
    return;
  }
  if ((event.signal == Signal::NegativeLimit || event.signal == Signal::PositiveLimit) &&
      event.level) {
    if (sensors_.negative_limit && sensors_.positive_limit) {
      fail(HomingError::BothLimitSwitchesActive);
      return;
    }
    if (m.family == HomingFamily::CamSwitch && phase_ == Phase::Search &&
        event.signal == limit_in(m.initial_direction)) {
      stop_then(Phase::SearchReversed);  // reversal: search again in -D0 at Vsw
      return;
    }
    if (m.family == HomingFamily::CamSwitch && phase_ == Phase::SearchReversed &&
        event.signal == limit_in(-m.initial_direction)) {
      fail(HomingError::SwitchNotFoundAfterReversal);
      return;
    }
    if (!limit_allowed(event.signal)) {
      fail(HomingError::LimitSwitchNotUsedByMethod);
      return;
    }
  }

  switch (phase_) {
    case Phase::Search:
    case Phase::SearchReversed:
      if (event.signal == reference && event.level) {
        on_found(event.direction, std::abs(event.velocity));
      }
      break;
    case Phase::ApproachLeave:
      if (event.signal == reference && !event.level) {
        if (event.direction == df && is_final_speed(event)) {
          edge_latched(event);
        } else {
          stop_then(Phase::ReEnter);  // left too fast: not E (section 3.2 step 3 guard)
        }
      }
      break;
    case Phase::ReEnter:
      if (event.signal == reference && event.level) {
        stop_then(Phase::ApproachLeave);
      }
      break;
    case Phase::ExitRegion:
      if (event.signal == reference && !event.level) {
        stop_then(Phase::FinalEnter);
      }
      break;
    case Phase::FinalEnter:
      if (event.signal == reference && event.level) {
        if (event.direction == df && is_final_speed(event)) {
          edge_latched(event);
        } else {
          stop_then(Phase::ExitRegion);
        }
      }
      break;
    case Phase::IndexSearch:
      // The index leading edge in the direction of motion, strictly after E
      // (events come in time order, so earlier ones were handled before E).
      if (event.signal == Signal::IndexPulse && event.level && event.direction == df) {
        finish(event.count);
      }
      break;
    default:
      break;
  }
}

bool HomingEngine::limit_allowed(Signal limit) const {
  return method_ && method_->family == HomingFamily::LimitSwitch &&
         limit == signal_of(method_->signal);
}

bool HomingEngine::is_final_speed(const EdgeEvent& event) const {
  // "At Vz": not faster than Vz (crossing while still accelerating toward Vz
  // is as repeatable as at Vz; the guard is against crossings at Vsw).
  const double vz = parameters_.zero_search_speed;
  return std::abs(event.velocity) <= vz * (1.0 + 1e-9) + 1e-9;
}

// The reference signal has been seen active, the axis moving in `direction`
// (0 = at rest). From now on every motion is at Vz (section 3.1 speed rule).
void HomingEngine::on_found(int direction, double /*speed*/) {
  const HomingMethodInfo& m = *method_;
  const int df = m.final_direction;
  if (logger_) {
    logger_->debug("homing method {}: reference signal found at count {} moving {}", m.number,
                   position_, direction);
  }
  if (m.transition == FinalTransition::Leaving) {
    // R = active: leave through E moving Df at Vz. Moving Df already: slow to
    // Vz inside; moving -Df: stop first.
    if (direction == 0 || direction == df) {
      enter(Phase::ApproachLeave);
    } else {
      stop_then(Phase::ApproachLeave);
    }
  } else {
    // R = inactive: get out through E moving -Df, stop, come back in at Vz.
    if (direction == 0 || direction == -df) {
      enter(Phase::ExitRegion);
    } else {
      stop_then(Phase::ExitRegion);
    }
  }
}

void HomingEngine::enter(Phase phase) {
  const HomingMethodInfo& m = *method_;
  const int df = m.final_direction;
  const double vz = parameters_.zero_search_speed;
  phase_ = phase;
  switch (phase) {
    case Phase::Search:
    case Phase::SearchReversed: {
      const int dir = phase == Phase::Search ? m.initial_direction : -m.initial_direction;
      if (sensors_.level(signal_of(m.signal))) {
        on_found(0, 0.0);  // e.g. braked onto the switch while reversing
        return;
      }
      leg_start_ = position_;
      command_velocity(dir, parameters_.switch_search_speed);
      break;
    }
    case Phase::ApproachLeave:
    case Phase::FinalEnter:
      command_velocity(df, vz);
      break;
    case Phase::ReEnter:
    case Phase::ExitRegion:
      command_velocity(-df, vz);
      break;
    case Phase::IndexSearch:
      command_velocity(df, vz);  // 33/34; after E the axis already moves so
      break;
    default:
      break;
  }
}

void HomingEngine::stop_then(Phase next) {
  phase_ = Phase::Stopping;
  after_stop_ = next;
  command_stop(parameters_.acceleration);
}

void HomingEngine::edge_latched(const EdgeEvent& event) {
  edge_ = event;
  if (logger_) {
    logger_->debug("homing method {}: edge E latched at count {}", method_->number, event.count);
  }
  if (method_->uses_index) {
    phase_ = Phase::IndexSearch;  // keep moving Df at Vz
    leg_start_ = event.count;
  } else {
    finish(event.count);
  }
}

void HomingEngine::finish(std::int64_t home_count) {
  const HomingMethodInfo& m = *method_;
  const std::int64_t offset =
      (config_.offset_convention == HomeOffsetConvention::HomeReadsOffset
           ? static_cast<std::int64_t>(parameters_.home_offset)
           : -static_cast<std::int64_t>(parameters_.home_offset)) -
      home_count;
  HomeMeasurement result;
  result.method = m.number;
  result.home_count = home_count;
  result.position_offset = offset;
  result.final_direction = m.final_direction;
  if (edge_) {
    result.edge_count = edge_->count;
    result.edge_time = edge_->time;
    if (m.uses_index) {
      const std::int64_t d = (home_count - edge_->count) * m.final_direction;
      const std::int64_t p = config_.index_period;
      result.edge_to_index_distance = d;
      result.edge_to_index_from_optimum = static_cast<double>(d) - static_cast<double>(p) / 2.0;
      result.index_too_close = d < config_.index_margin || d > p - config_.index_margin;
    }
  }
  measurement_ = result;
  pending_offset_ = offset;
  homed_ = true;
  if (logger_) {
    logger_->info("homing method {} attained: home at count {}, position offset {}{}", m.number,
                  home_count, offset,
                  result.index_too_close ? " (index pulse too close to the switch edge)" : "");
  }
  if (m.family == HomingFamily::CurrentPosition) {
    state_ = HomingState::Completed;  // 0,1,1 in the same step (section 5.3)
    phase_ = Phase::Idle;
    return;
  }
  state_ = config_.attained_reporting == AttainedReporting::AtLatch ? HomingState::Attained
                                                                    : HomingState::InProgress;
  phase_ = Phase::Finishing;
  command_stop(parameters_.acceleration);
}

void HomingEngine::fail(HomingError error) {
  error_ = error;
  homed_ = false;
  state_ = HomingState::ErrorMoving;
  phase_ = Phase::ErrorStopping;
  if (logger_) {
    logger_->warn("homing method {} failed at count {}: {}", method_ ? method_->number : 0,
                  position_, to_string(error));
  }
  command_stop(config_.error_deceleration > 0.0 ? config_.error_deceleration
                                                : parameters_.acceleration);
}

HomingOutput HomingEngine::interrupt(const MotionFeedback& motion) {
  pending_.reset();
  pending_offset_.reset();
  if (state_ != HomingState::InProgress || phase_ == Phase::Finishing) {
    return {};  // finished (or not running): a falling edge has no effect
  }
  homed_ = false;
  if (motion.at_rest && phase_ != Phase::Stopping) {
    state_ = HomingState::Interrupted;
    phase_ = Phase::Idle;
    command_stop(parameters_.acceleration);
  } else {
    phase_ = Phase::Interrupting;  // 0,0,0 while braking, then 0,0,1
    command_stop(parameters_.acceleration);
  }
  return HomingOutput{pending_, pending_offset_};
}

HomingOutput HomingEngine::halt(const MotionFeedback& motion) { return interrupt(motion); }

void HomingEngine::abort() {
  pending_.reset();
  switch (state_) {
    case HomingState::InProgress:
      if (phase_ == Phase::Finishing) {
        state_ = HomingState::Completed;  // home was found: keep it
      } else {
        state_ = HomingState::Interrupted;
        homed_ = false;
      }
      break;
    case HomingState::Attained:
      state_ = HomingState::Completed;
      break;
    case HomingState::ErrorMoving:
      state_ = HomingState::Error;
      break;
    default:
      break;
  }
  phase_ = Phase::Idle;
}

void HomingEngine::invalidate_home() {
  homed_ = false;
  measurement_.reset();
  if (state_ == HomingState::Completed || state_ == HomingState::Attained) {
    state_ = HomingState::Idle;
  }
}

void HomingEngine::command_velocity(int direction, double speed) {
  pending_ = VelocityCommand{static_cast<double>(direction) * speed, parameters_.acceleration};
}

void HomingEngine::command_stop(double deceleration) { pending_ = StopCommand{deceleration}; }

}  // namespace emulator
