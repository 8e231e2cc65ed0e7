// The master-driven homing steps: profile velocity (mode 3) moves, switch
// states from the TPDO image (0x60FD in TPDO3, sent on change), exact
// positions from the touch probes. The motion follows the sequences of
// docs/HOMING.md ("Master-driven homing"): find the switch at the search
// velocity, stop, get into the region R before the edge at the creep
// velocity, cross the edge at the creep velocity with the probe armed.

#include <fmt/format.h>

#include <cstdlib>

#include "cia402/homing_geometry.hpp"
#include "cia402/objects.hpp"
#include "cia402/touch_probe_bits.hpp"
#include "master/plcopen/homing.hpp"

namespace master::plcopen {

namespace od402 = cia402::od;
using namespace std::chrono_literals;

namespace {

using cia402::DigitalInput;
using cia402::HomingSignal;
using cia402::TouchProbeFunction;
using cia402::TouchProbeSource;
using cia402::TouchProbeStatus;

// 0x60B8 / 0x60B9 bits of touch probe 1 and 2 (cia402/touch_probe_bits.hpp).
constexpr std::uint16_t kTpEnable = cia402::bit(TouchProbeFunction::Enable);
constexpr std::uint16_t kTpSourceIndex = cia402::bit(TouchProbeFunction::SourceIndex);
constexpr std::uint16_t kTpSourceFrom60D0 = cia402::bit(TouchProbeFunction::SourceFrom60D0);
constexpr std::uint16_t kTpRising = cia402::bit(TouchProbeFunction::RisingEdge);
constexpr std::uint16_t kTpFalling = cia402::bit(TouchProbeFunction::FallingEdge);
constexpr std::uint16_t kTp1RisingStored = cia402::bit(TouchProbeStatus::RisingEdgeStored);
constexpr std::uint16_t kTp1FallingStored = cia402::bit(TouchProbeStatus::FallingEdgeStored);
constexpr std::uint16_t kTp2RisingStored = cia402::touch_probe_bits(2, cia402::bit(TouchProbeStatus::RisingEdgeStored));
// 0x60D0:1 values: the project drive's touch probe inputs 1, 3, 4 are the
// home switch, the negative and the positive limit switch.
constexpr std::int16_t kProbeInputHome = cia402::value(TouchProbeSource::Input1);
constexpr std::int16_t kProbeInputNegativeLimit = cia402::value(TouchProbeSource::Input3);
constexpr std::int16_t kProbeInputPositiveLimit = cia402::value(TouchProbeSource::Input4);
// 0x60FD digital inputs.
constexpr std::uint32_t kNegativeLimit = cia402::bit(DigitalInput::NegativeLimitSwitch);
constexpr std::uint32_t kPositiveLimit = cia402::bit(DigitalInput::PositiveLimitSwitch);
constexpr std::uint32_t kHomeSwitch = cia402::bit(DigitalInput::HomeSwitch);

constexpr std::int8_t kProfileVelocity = 3;
/// How long a standing axis may stay silent on TPDO4 (it sends on change).
constexpr canopen::Duration kRestSilence = 300ms;

std::uint16_t tp2_index_rising() {
  return cia402::touch_probe_bits(2, kTpEnable | kTpSourceIndex | kTpRising);
}

std::string label(const Axis& a) { return a.settings().name; }

/// Why a step may not start in the axis's present state (empty: it may).
ErrorId check_state(const Axis& axis, bool first_step, std::string& why) {
  switch (axis.state()) {
    case AxisState::Disabled:
      why = fmt::format("{}: the axis is Disabled: enable MC_Power first", label(axis));
      return ErrorId::AxisDisabled;
    case AxisState::ErrorStop:
      why = fmt::format("{}: the axis is in ErrorStop: run MC_Reset first", label(axis));
      return ErrorId::AxisInErrorStop;
    case AxisState::Stopping:
      why = fmt::format("{}: MC_Stop holds the axis (Stopping): release its Execute first", label(axis));
      return ErrorId::AxisBusy;
    case AxisState::Standstill:
    case AxisState::Homing:
      break;
  }
  (void)first_step;
  return ErrorId::None;
}

/// The common preparation of a master-driven move: mode 3, ramps, drive enabled.
void prepare_profile_velocity(Axis& axis, Sequence& seq, std::uint32_t acceleration) {
  seq.add([&axis] { return axis.write_i8(od402::k6060_modes_of_operation, 0, kProfileVelocity); });
  seq.add([&axis] { return axis.write_i32(od402::k60ff_target_velocity, 0, 0); });
  seq.add([&axis, acceleration] { return axis.write_u32(od402::k6083_profile_acceleration, 0, acceleration); });
  seq.add([&axis, acceleration] { return axis.write_u32(od402::k6084_profile_deceleration, 0, acceleration); });
  seq.add([&axis] { return axis.drive_to(cia402::DriveState::OperationEnabled); });
}

bool standing(const Axis& axis, const DriveImage& d, canopen::TimePoint stop_sent) {
  if (d.velocity_actual != 0)
    return false;
  const auto& last = d.last_received[3];
  return (last && *last > stop_sent) || axis.now() - stop_sent > kRestSilence;
}

// What the configuration has the drive hold: the home offset of its configured method.
std::int32_t config_offset(const Axis& a) {
  return cia402::home_offset_for(a.settings(), a.settings().homing.method);
}

}  // namespace

// ---- StepSwitch ---------------------------------------------------------------

ErrorId StepSwitch::on_start(std::string& why) {
  if (const auto e = check_state(axis_, true, why); e != ErrorId::None)
    return e;
  const auto& h = axis_.settings().homing;
  vsw_ = in.velocity != 0 ? in.velocity : h.switch_search_speed;
  vz_ = in.creep_velocity != 0 ? in.creep_velocity : h.zero_search_speed;
  acc_ = in.acceleration != 0 ? in.acceleration : h.acceleration;
  if (vsw_ == 0 || vz_ == 0 || acc_ == 0) {
    why = fmt::format("{}: {}: velocity, creep velocity and acceleration must be > 0 (got {}, {}, {})",
                      label(axis_), name(), vsw_, vz_, acc_);
    return ErrorId::InvalidParameter;
  }
  crossing_ = crossing_of(in.direction, in.switch_mode);
  if (crossing_.fast)
    vz_ = vsw_;  // On / Off: the first crossing at the search velocity
  signal_ = !limit_switch_ ? HomingSignal::HomeSwitch
                           : (crossing_.search_direction > 0 ? HomingSignal::PositiveLimit : HomingSignal::NegativeLimit);
  const DriveImage* d = axis_.image();
  if (d == nullptr || !d->has_position() || d->received[2] == 0) {
    why = fmt::format("{}: no TPDO2/TPDO3 from the drive yet (position, digital inputs): bring the node up first",
                      label(axis_));
    return ErrorId::NodeLost;
  }
  if (axis_.state() == AxisState::Standstill)
    axis_.pending_reference.reset();
  axis_.armed_edge.reset();
  take_axis();
  axis_.set_state(AxisState::Homing);
  started_ = axis_.now();
  start_position_ = d->position_actual;
  reversed_ = false;
  arming_ = false;
  moving_ = 0;
  seq_.clear();
  prepare_profile_velocity(axis_, seq_, acc_);
  seq_.add([this] { return axis_.write_u16(od402::k60b8_touch_probe_function, 0, 0); });
  if (signal_ != HomingSignal::HomeSwitch) {
    const std::int16_t source = signal_ == HomingSignal::NegativeLimit ? kProbeInputNegativeLimit : kProbeInputPositiveLimit;
    seq_.add([this, source] { return axis_.write_i16(od402::k60d0_touch_probe_source, 1, source); });
  } else {
    seq_.add([this] { return axis_.write_i16(od402::k60d0_touch_probe_source, 1, kProbeInputHome); });
  }
  phase_ = Phase::Prepare;
  axis_.logger()->info("{}: {} ({} direction, {}): final crossing moving {}, {} the {}", label(axis_), name(),
                       to_string(in.direction), to_string(in.switch_mode),
                       crossing_.final_direction > 0 ? "+" : "-", crossing_.entering ? "entering" : "leaving",
                       to_string(signal_));
  return ErrorId::None;
}

bool StepSwitch::signal_on(const DriveImage& d) const {
  switch (signal_) {
    case HomingSignal::HomeSwitch: return (d.digital_inputs & kHomeSwitch) != 0;
    case HomingSignal::NegativeLimit: return (d.digital_inputs & kNegativeLimit) != 0;
    case HomingSignal::PositiveLimit: return (d.digital_inputs & kPositiveLimit) != 0;
    case HomingSignal::None: return false;
  }
  return false;
}

void StepSwitch::move(int direction, std::uint32_t velocity) {
  moving_ = direction;
  (void)axis_.write_i32(od402::k60ff_target_velocity, 0, direction * static_cast<std::int32_t>(velocity));
}

void StepSwitch::stop_then(Phase next) {
  moving_ = 0;
  (void)axis_.write_i32(od402::k60ff_target_velocity, 0, 0);
  stop_sent_ = axis_.now();
  after_stop_ = next;
  phase_ = Phase::Stop;
}

bool StepSwitch::at_rest(const DriveImage& d) const { return standing(axis_, d, stop_sent_); }

// A limit switch in the direction of motion: the search (Locate) reverses
// once (HomeAbsSwitch uses the limits as reversal signals); anywhere else it
// ends the step. The limit that is the step's own signal does not count.
bool StepSwitch::check_limits(const DriveImage& d) {
  const bool nl = (d.digital_inputs & kNegativeLimit) != 0 && signal_ != HomingSignal::NegativeLimit;
  const bool pl = (d.digital_inputs & kPositiveLimit) != 0 && signal_ != HomingSignal::PositiveLimit;
  const bool ahead = (moving_ < 0 && nl) || (moving_ > 0 && pl);
  if (!ahead)
    return true;
  const char* which = moving_ < 0 ? "negative" : "positive";
  if (phase_ == Phase::Locate && signal_ == HomingSignal::HomeSwitch && !reversed_) {
    axis_.logger()->info("{}: {} limit switch reached while searching the home switch: reversing", label(axis_),
                         which);
    reversed_ = true;
    const int back = -moving_;
    stop_then(Phase::Locate);
    moving_ = back;  // remembered for the restart after the stop
    return false;
  }
  finish_error(reversed_ && phase_ == Phase::Locate ? ErrorId::SwitchNotFound : ErrorId::LimitSwitchHit,
               fmt::format("{}: {}: the {} limit switch became active at {} counts while {} the {}{}", label(axis_),
                           name(), which, d.position_actual,
                           phase_ == Phase::Locate ? "searching" : "approaching", to_string(signal_),
                           reversed_ && phase_ == Phase::Locate ? " after reversing at the other limit" : ""));
  return false;
}

void StepSwitch::on_cycle() {
  const DriveImage* d = axis_.image();
  if (d == nullptr || d->lost)
    return finish_error(ErrorId::NodeLost, fmt::format("{}: {}: the drive's TPDOs stopped", label(axis_), name()));
  if (in.time_limit > canopen::Duration{0} && axis_.now() - started_ > in.time_limit) {
    return finish_error(ErrorId::TimeLimitExceeded,
                        fmt::format("{}: {}: not finished within TimeLimit {:.3f} s", label(axis_), name(),
                                    std::chrono::duration<double>(in.time_limit).count()));
  }
  if (in.distance_limit > 0 && std::llabs(std::int64_t{d->position_actual} - start_position_) > in.distance_limit) {
    return finish_error(ErrorId::DistanceLimitExceeded,
                        fmt::format("{}: {}: travelled more than DistanceLimit {} counts (from {} to {})",
                                    label(axis_), name(), in.distance_limit, start_position_, d->position_actual));
  }
  if (phase_ != Phase::Prepare) {
    const auto state = cia402::decode_state(d->statusword);
    if (!state || *state != cia402::DriveState::OperationEnabled) {
      return finish_error(ErrorId::DriveFault,
                          fmt::format("{}: {}: the drive left Operation enabled (statusword 0x{:04X})", label(axis_),
                                      name(), d->statusword));
    }
  }
  const int df = crossing_.final_direction;
  switch (phase_) {
    case Phase::Prepare: {
      const auto s = seq_.poll();
      if (s == Sequence::Status::Failed)
        return finish_error(error_id_of(seq_.failure()), seq_.failure().text());
      if (s == Sequence::Status::Done && d->mode_display == kProfileVelocity)
        phase_ = Phase::Decide;
      return;
    }
    case Phase::Decide:
      if (signal_on(*d)) {
        // On the switch already: the first motion is toward the edge (CiA 402 rule).
        if (crossing_.entering) {
          move(-df, vz_);
          phase_ = Phase::Settle;
        } else {
          phase_ = Phase::ArmFinal;
        }
        return;
      }
      move(crossing_.search_direction, vsw_);
      phase_ = Phase::Locate;
      return;
    case Phase::Locate:
      if (!check_limits(*d))
        return;
      if (signal_on(*d))
        stop_then(Phase::Settle);
      return;
    case Phase::Stop:
      if (!at_rest(*d))
        return;
      if (after_stop_ == Phase::Locate) {  // a reversal at a limit
        move(moving_ != 0 ? moving_ : -crossing_.search_direction, vsw_);
        phase_ = Phase::Locate;
        return;
      }
      if (after_stop_ == Phase::Settle) {  // stopped after finding the switch
        if (!signal_on(*d)) {
          return finish_error(ErrorId::SwitchNarrowerThanStop,
                              fmt::format("{}: {}: the axis stopped beyond the {} at {} counts (the switch is "
                                          "narrower than the braking distance {} counts)",
                                          label(axis_), name(), to_string(signal_), d->position_actual,
                                          (std::int64_t{vsw_} * vsw_) / (2 * std::int64_t{acc_})));
        }
        if (crossing_.entering) {
          move(-df, vz_);
          phase_ = Phase::Settle;
        } else {
          phase_ = Phase::ArmFinal;
        }
        return;
      }
      phase_ = after_stop_;
      return;
    case Phase::Settle:  // moving -Df at creep until the signal is off: now in R
      if (!check_limits(*d))
        return;
      if (!signal_on(*d))
        stop_then(Phase::ArmFinal);
      return;
    case Phase::ArmFinal: {
      if (!arming_) {  // standing in R: arm probe 1 for the edge, then cross it
        seq_.clear();
        const auto tp1 = static_cast<std::uint16_t>(kTpEnable | kTpSourceFrom60D0 |
                                                    (crossing_.entering ? kTpRising : kTpFalling));
        seq_.add([this] { return axis_.write_u16(od402::k60b8_touch_probe_function, 0, 0); });
        seq_.add([this, tp1] { return axis_.write_u16(od402::k60b8_touch_probe_function, 0, tp1); });
        arming_ = true;
        return;
      }
      const auto s = seq_.poll();
      if (s == Sequence::Status::Failed)
        return finish_error(error_id_of(seq_.failure()), seq_.failure().text());
      if (s != Sequence::Status::Done)
        return;
      arming_ = false;
      move(df, vz_);
      phase_ = Phase::Final;
      return;
    }
    case Phase::Final:
      if (!check_limits(*d))
        return;
      if (signal_on(*d) == crossing_.entering) {
        // The edge: arm probe 2 on the index for a StepRefPulse that may follow.
        const std::uint16_t tp =
            static_cast<std::uint16_t>(kTpEnable | kTpSourceFrom60D0 | (crossing_.entering ? kTpRising : kTpFalling) |
                                       tp2_index_rising());
        (void)axis_.write_u16(od402::k60b8_touch_probe_function, 0, tp);
        stop_then(Phase::Read);
      }
      return;
    case Phase::Read: {
      if (after_stop_ == Phase::Read) {
        seq_.clear();
        seq_.add([this] { return axis_.read(od402::k60b9_touch_probe_status, 0); });
        after_stop_ = Phase::Latch;
        return;
      }
      const auto s = seq_.poll();
      if (s == Sequence::Status::Failed)
        return finish_error(error_id_of(seq_.failure()), seq_.failure().text());
      if (s != Sequence::Status::Done)
        return;
      if (after_stop_ == Phase::Latch) {
        const auto status = static_cast<std::uint16_t>(decode_unsigned(*seq_.last()));
        const std::uint16_t want = crossing_.entering ? kTp1RisingStored : kTp1FallingStored;
        if ((status & want) == 0) {
          return finish_error(ErrorId::SwitchNotFound,
                              fmt::format("{}: {}: the {} changed but touch probe 1 latched no edge (0x60B9 = "
                                          "0x{:04X}); check the probe's wiring (0x60D0:1)",
                                          label(axis_), name(), to_string(signal_), status));
        }
        seq_.clear();
        const auto index =
            crossing_.entering ? od402::k60ba_touch_probe_1_positive_edge : od402::k60bb_touch_probe_1_negative_edge;
        seq_.add([this, index] { return axis_.read(index, 0); });
        after_stop_ = Phase::Prepare;  // (marks "value read")
        return;
      }
      recorded_ = static_cast<std::int32_t>(decode_signed(*seq_.last()));
      axis_.pending_reference = PendingReference{recorded_, in.set_position.value_or(config_offset(axis_))};
      axis_.armed_edge = recorded_;
      axis_.armed_direction = df;
      axis_.logger()->info("{}: {}: edge latched at {} counts", label(axis_), name(), recorded_);
      return finish_done();
    }
    case Phase::Latch:
      return;
  }
}

void StepSwitch::on_abort() {
  (void)axis_.write_i32(od402::k60ff_target_velocity, 0, 0);
  axis_.armed_edge.reset();
}

// ---- StepRefPulse -------------------------------------------------------------

ErrorId StepRefPulse::on_start(std::string& why) {
  if (const auto e = check_state(axis_, true, why); e != ErrorId::None)
    return e;
  const auto& h = axis_.settings().homing;
  vz_ = velocity != 0 ? velocity : h.zero_search_speed;
  const std::uint32_t acc = acceleration != 0 ? acceleration : h.acceleration;
  if (vz_ == 0 || acc == 0) {
    why = fmt::format("{}: StepRefPulse: velocity and acceleration must be > 0", label(axis_));
    return ErrorId::InvalidParameter;
  }
  const DriveImage* d = axis_.image();
  if (d == nullptr || !d->has_position()) {
    why = fmt::format("{}: no TPDO2 from the drive yet: bring the node up first", label(axis_));
    return ErrorId::NodeLost;
  }
  dir_ = (direction == Direction::Positive || direction == Direction::SwitchPositive) ? +1 : -1;
  edge_.reset();
  if (axis_.armed_edge && axis_.state() == AxisState::Homing) {
    dir_ = axis_.armed_direction;
    edge_ = axis_.armed_edge;
  }
  if (axis_.state() == AxisState::Standstill)
    axis_.pending_reference.reset();
  take_axis();
  axis_.set_state(AxisState::Homing);
  started_ = axis_.now();
  start_position_ = d->position_actual;
  seq_.clear();
  if (edge_) {
    seq_.add([this] { return axis_.read(od402::k60b9_touch_probe_status, 0); });
    phase_ = Phase::CheckLatched;
  } else {
    prepare_profile_velocity(axis_, seq_, acc);
    seq_.add([this] { return axis_.write_u16(od402::k60b8_touch_probe_function, 0, 0); });
    seq_.add([this] { return axis_.write_u16(od402::k60b8_touch_probe_function, 0, tp2_index_rising()); });
    phase_ = Phase::Prepare;
  }
  return ErrorId::None;
}

void StepRefPulse::on_cycle() {
  const DriveImage* d = axis_.image();
  if (d == nullptr || d->lost)
    return finish_error(ErrorId::NodeLost, fmt::format("{}: StepRefPulse: the drive's TPDOs stopped", label(axis_)));
  const std::int64_t period = axis_.settings().counts_per_motor_revolution();
  const std::int64_t limit = distance_limit > 0 ? distance_limit : 2 * period;
  if (time_limit > canopen::Duration{0} && axis_.now() - started_ > time_limit) {
    return finish_error(ErrorId::TimeLimitExceeded,
                        fmt::format("{}: StepRefPulse: no index pulse within TimeLimit {:.3f} s", label(axis_),
                                    std::chrono::duration<double>(time_limit).count()));
  }
  if (std::llabs(std::int64_t{d->position_actual} - start_position_) > limit) {
    return finish_error(distance_limit > 0 ? ErrorId::DistanceLimitExceeded : ErrorId::ReferencePulseNotFound,
                        fmt::format("{}: StepRefPulse: no index pulse within {} counts (from {} to {})",
                                    label(axis_), limit, start_position_, d->position_actual));
  }
  const bool limit_ahead = (dir_ < 0 && (d->digital_inputs & kNegativeLimit) != 0) ||
                           (dir_ > 0 && (d->digital_inputs & kPositiveLimit) != 0);
  if ((phase_ == Phase::Poll || phase_ == Phase::Move) && limit_ahead) {
    return finish_error(ErrorId::LimitSwitchHit,
                        fmt::format("{}: StepRefPulse: the {} limit switch became active at {} counts", label(axis_),
                                    dir_ < 0 ? "negative" : "positive", d->position_actual));
  }
  switch (phase_) {
    case Phase::Prepare: {
      const auto s = seq_.poll();
      if (s == Sequence::Status::Failed)
        return finish_error(error_id_of(seq_.failure()), seq_.failure().text());
      if (s == Sequence::Status::Done && d->mode_display == kProfileVelocity) {
        seq_.clear();  // Read starts its own
        phase_ = Phase::Move;
      }
      return;
    }
    case Phase::CheckLatched: {
      const auto s = seq_.poll();
      if (s == Sequence::Status::Failed)
        return finish_error(error_id_of(seq_.failure()), seq_.failure().text());
      if (s != Sequence::Status::Done)
        return;
      const auto status = static_cast<std::uint16_t>(decode_unsigned(*seq_.last()));
      phase_ = (status & kTp2RisingStored) != 0 ? Phase::Read : Phase::Move;
      seq_.clear();
      return;
    }
    case Phase::Move:
      (void)axis_.write_i32(od402::k60ff_target_velocity, 0, dir_ * static_cast<std::int32_t>(vz_));
      poll_.reset();
      phase_ = Phase::Poll;
      return;
    case Phase::Poll:
      if (poll_ && poll_->finished) {
        if (poll_->failure)
          return finish_error(error_id_of(poll_->failure), poll_->failure.text());
        if ((decode_unsigned(*poll_) & kTp2RisingStored) != 0) {
          (void)axis_.write_i32(od402::k60ff_target_velocity, 0, 0);
          stop_sent_ = axis_.now();
          phase_ = Phase::Stop;
          return;
        }
        poll_.reset();
      }
      if (!poll_)
        poll_ = axis_.read(od402::k60b9_touch_probe_status, 0);
      return;
    case Phase::Stop:
      if (standing(axis_, *d, stop_sent_))
        phase_ = Phase::Read;
      return;
    case Phase::Read: {
      if (seq_.empty())
        seq_.add([this] { return axis_.read(od402::k60bc_touch_probe_2_positive_edge, 0); });
      const auto s = seq_.poll();
      if (s == Sequence::Status::Failed)
        return finish_error(error_id_of(seq_.failure()), seq_.failure().text());
      if (s != Sequence::Status::Done)
        return;
      recorded_ = static_cast<std::int32_t>(decode_signed(*seq_.last()));
      if (edge_) {
        const std::int64_t beyond = (std::int64_t{recorded_} - *edge_) * dir_;
        if (beyond <= 0 || beyond > period) {
          return finish_error(
              ErrorId::ReferencePulseNotFound,
              fmt::format("{}: StepRefPulse: the index latched at {} counts lies {} counts beyond the edge at {} "
                          "(must be within one index period {}): the index is too close to the switch edge for "
                          "the master to arm the probe in time; move the switch (docs/HOMING.md, \"Where the index lies\") or creep slower",
                          label(axis_), recorded_, beyond, *edge_, period));
        }
      }
      axis_.armed_edge.reset();
      axis_.pending_reference = PendingReference{recorded_, set_position.value_or(config_offset(axis_))};
      axis_.logger()->info("{}: StepRefPulse: index latched at {} counts", label(axis_), recorded_);
      return finish_done();
    }
  }
}

void StepRefPulse::on_abort() { (void)axis_.write_i32(od402::k60ff_target_velocity, 0, 0); }

// ---- StepDirect, FinishHoming, StepAbort ---------------------------------------

ErrorId StepDirect::on_start(std::string& why) {
  if (const auto e = check_state(axis_, true, why); e != ErrorId::None)
    return e;
  take_axis();
  axis_.set_state(AxisState::Homing);
  seq_.clear();
  seq_.add([this] { return axis_.read(od402::k6064_position_actual_value, 0); });
  return ErrorId::None;
}

void StepDirect::on_cycle() {
  const auto s = seq_.poll();
  if (s == Sequence::Status::Failed)
    return finish_error(error_id_of(seq_.failure()), seq_.failure().text());
  if (s != Sequence::Status::Done)
    return;
  const auto here = static_cast<std::int32_t>(decode_signed(*seq_.last()));
  axis_.pending_reference = PendingReference{here, set_position.value_or(config_offset(axis_))};
  finish_done();
}

ErrorId FinishHoming::on_start(std::string& why) {
  if (axis_.state() != AxisState::Homing) {
    why = fmt::format("{}: FinishHoming: the axis is {}, not Homing: run a homing step first", label(axis_),
                      to_string(axis_.state()));
    return ErrorId::NotInHomingSequence;
  }
  take_axis();
  seq_.clear();
  report_ = AxisHomeReport{};
  if (!axis_.pending_reference)
    return ErrorId::None;
  const PendingReference ref = *axis_.pending_reference;
  // At rest: s = 0x6064 now; 0x607C = SetPosition + s - recorded; method 37
  // makes s read 0x607C, so `recorded` reads SetPosition (docs/HOMING.md, method 37).
  seq_.add([this] { return axis_.write_i32(od402::k60ff_target_velocity, 0, 0); });
  seq_.add([this] { return axis_.read(od402::k6064_position_actual_value, 0); });
  seq_.add([this, ref] {
    rest_ = static_cast<std::int32_t>(decode_signed(*seq_.last()));
    const std::int64_t offset = std::int64_t{ref.set_position} + rest_ - ref.recorded;
    return axis_.write_i32(od402::k607c_home_offset, 0, static_cast<std::int32_t>(offset));
  });
  seq_.add([this] {
    HomeRequest r;
    r.node = axis_.node();
    r.method = 37;
    r.keep_home_offset = true;  // the offset just written
    return axis_.home(r);
  });
  seq_.add([this] {
    report_ = seq_.last()->home;
    return axis_.write_i32(od402::k607c_home_offset, 0, config_offset(axis_));
  });
  return ErrorId::None;
}

void FinishHoming::on_cycle() {
  const auto s = seq_.poll();
  if (s == Sequence::Status::Failed)
    return finish_error(error_id_of(seq_.failure()), seq_.failure().text());
  if (s != Sequence::Status::Done)
    return;
  if (axis_.pending_reference)
    axis_.referenced = true;
  axis_.pending_reference.reset();
  axis_.armed_edge.reset();
  axis_.set_state(AxisState::Standstill);
  finish_done();
}

ErrorId StepAbort::on_start(std::string& why) {
  if (axis_.state() != AxisState::Homing) {
    why = fmt::format("{}: StepAbort: the axis is {}, not Homing", label(axis_), to_string(axis_.state()));
    return ErrorId::NotInHomingSequence;
  }
  take_axis();  // aborts the step that runs
  axis_.stop_motion();
  axis_.pending_reference.reset();
  axis_.armed_edge.reset();
  axis_.referenced = false;
  return ErrorId::None;
}

void StepAbort::on_cycle() {
  axis_.set_state(AxisState::Standstill);
  finish_done();
}

}  // namespace master::plcopen
