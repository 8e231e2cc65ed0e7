// MC_Home and the Part 5 procedures: the drive's CiA 402 method when one
// matches exactly, else the step blocks one after the other.

#include <fmt/format.h>

#include <cstdlib>

#include "cia402/homing_geometry.hpp"
#include "cia402/objects.hpp"
#include "master/plcopen/homing.hpp"

namespace master::plcopen {

using cia402::HomeSwitchGeometry;
using cia402::HomingSignal;

namespace od402 = cia402::od;

namespace {

std::string label(const Axis& a) { return a.settings().name; }

ErrorId check_standstill(const Axis& axis, std::string_view block, std::string& why) {
  switch (axis.state()) {
    case AxisState::Standstill: return ErrorId::None;
    case AxisState::Disabled:
      why = fmt::format("{}: {}: the axis is Disabled: enable MC_Power first", label(axis), block);
      return ErrorId::AxisDisabled;
    case AxisState::ErrorStop:
      why = fmt::format("{}: {}: the axis is in ErrorStop: run MC_Reset first", label(axis), block);
      return ErrorId::AxisInErrorStop;
    case AxisState::Stopping:
      why = fmt::format("{}: {}: MC_Stop holds the axis: release its Execute first", label(axis), block);
      return ErrorId::AxisBusy;
    case AxisState::Homing:
      why = fmt::format("{}: {}: a homing sequence runs on the axis: finish or abort it first", label(axis), block);
      return ErrorId::AxisBusy;
  }
  return ErrorId::None;
}

ErrorId check_geometry(const Crossing& c, std::optional<cia402::HomeSwitchGeometry> g, std::string& why) {
  if (!g || crossing_possible(*g, c))
    return ErrorId::None;
  why = fmt::format("a {} home switch is never {} moving {}: choose the other SwitchMode (or its inverse)",
                    to_string(*g), c.entering ? "entered" : "left", c.final_direction > 0 ? "+" : "-");
  return ErrorId::ImpossibleSwitchMode;
}

void copy_search(StepSwitch& step, const SearchInputs& in) { step.in = in; }

std::unique_ptr<StepRefPulse> pulse_after(Axis& axis, const SearchInputs& in) {
  auto p = std::make_unique<StepRefPulse>(axis);
  p->direction = in.direction;  // a preceding switch step gives the direction
  p->velocity = in.creep_velocity;
  p->acceleration = in.acceleration;
  p->set_position = in.set_position;
  return p;
}

/// The drive path's parameters: the same velocities, limits and SetPosition.
void drive_path(const SearchInputs& in, McHome& home) {
  home.position = in.set_position;
  home.velocity = in.velocity;
  home.creep_velocity = in.creep_velocity;
  home.acceleration = in.acceleration;
  home.time_limit = in.time_limit;
  home.distance_limit = in.distance_limit;
}

/// A switch step (+ the reference pulse) + FinishHoming, Part 5's order.
template <class SwitchStep>
std::vector<std::unique_ptr<Block>> switch_steps(Axis& axis, const SearchInputs& in, bool reference_pulse) {
  std::vector<std::unique_ptr<Block>> s;
  auto step = std::make_unique<SwitchStep>(axis);
  copy_search(*step, in);
  s.push_back(std::move(step));
  if (reference_pulse)
    s.push_back(pulse_after(axis, in));
  s.push_back(std::make_unique<FinishHoming>(axis));
  return s;
}

}  // namespace

// ---- MC_Home --------------------------------------------------------------------

ErrorId McHome::on_start(std::string& why) {
  if (const auto e = check_standstill(axis_, name(), why); e != ErrorId::None)
    return e;
  const DriveImage* d = axis_.image();
  start_position_ = d != nullptr ? d->position_actual : 0;
  take_axis();
  axis_.set_state(AxisState::Homing);
  axis_.pending_reference.reset();
  report_ = AxisHomeReport{};
  homing_ = false;
  seq_.clear();
  const auto& h = axis_.settings().homing;
  if (velocity != 0)
    seq_.add([this] { return axis_.write_u32(od402::k6099_homing_speeds, 1, velocity); });
  if (creep_velocity != 0)
    seq_.add([this] { return axis_.write_u32(od402::k6099_homing_speeds, 2, creep_velocity); });
  if (acceleration != 0)
    seq_.add([this] { return axis_.write_u32(od402::k609a_homing_acceleration, 0, acceleration); });
  if (position)
    seq_.add([this] { return axis_.write_i32(od402::k607c_home_offset, 0, *position); });
  seq_.add([this] {
    HomeRequest r;
    r.node = axis_.node();
    r.method = method;
    // Position written above; else the blocks' default SetPosition, the
    // configured method's 0x607C, whatever method runs (the master-driven
    // steps default to the same value, so both paths home alike).
    r.keep_home_offset = position.has_value();
    if (!position)
      r.home_offset = cia402::home_offset_for(axis_.settings(), axis_.settings().homing.method);
    if (time_limit > canopen::Duration{0})
      r.timeout = time_limit;
    homing_ = true;
    home_ = axis_.home(r);
    return home_;
  });
  // The drive keeps its commissioned parameters: restore what was changed.
  seq_.add([this] {
    homing_ = false;
    report_ = home_->home;
    return position ? axis_.write_i32(od402::k607c_home_offset, 0,
                                      cia402::home_offset_for(axis_.settings(), axis_.settings().homing.method))
                    : AsyncHandle{};
  });
  if (velocity != 0)
    seq_.add([this, v = h.switch_search_speed] { return axis_.write_u32(od402::k6099_homing_speeds, 1, v); });
  if (creep_velocity != 0)
    seq_.add([this, v = h.zero_search_speed] { return axis_.write_u32(od402::k6099_homing_speeds, 2, v); });
  if (acceleration != 0)
    seq_.add([this, v = h.acceleration] { return axis_.write_u32(od402::k609a_homing_acceleration, 0, v); });
  return ErrorId::None;
}

void McHome::on_cycle() {
  const DriveImage* d = axis_.image();
  if (homing_ && distance_limit > 0 && d != nullptr &&
      std::llabs(std::int64_t{d->position_actual} - start_position_) > distance_limit) {
    axis_.master().halt(axis_.node(), "DistanceLimit exceeded");
    return finish_error(ErrorId::DistanceLimitExceeded,
                        fmt::format("{}: {}: travelled more than DistanceLimit {} counts (from {} to {})",
                                    label(axis_), name(), distance_limit, start_position_, d->position_actual));
  }
  const auto s = seq_.poll();
  if (s == Sequence::Status::Failed) {
    if (home_ && home_->finished)
      report_ = home_->home;
    return finish_error(error_id_of(seq_.failure()), seq_.failure().text());
  }
  if (s != Sequence::Status::Done)
    return;
  axis_.referenced = true;
  axis_.set_state(AxisState::Standstill);
  finish_done();
}

void McHome::on_abort() {
  if (homing_)
    axis_.master().halt(axis_.node(), "aborted by another PLCopen block");
}

// ---- Procedure ------------------------------------------------------------------

ErrorId Procedure::on_start(std::string& why) {
  if (const auto e = check_standstill(axis_, name(), why); e != ErrorId::None)
    return e;
  if (const auto e = check(why); e != ErrorId::None) {
    why = fmt::format("{}: {}: {}", label(axis_), name(), why);
    return e;
  }
  const auto m = match();
  if (preference == ExecutionPreference::DriveMethod && !m) {
    why = fmt::format("{}: {}: no CiA 402 homing method does exactly this (see the table in "
                      "master/include/master/plcopen/types.hpp); allow the master-driven path",
                      label(axis_), name());
    return ErrorId::InvalidParameter;
  }
  report_ = AxisHomeReport{};
  steps_.clear();
  home_.reset();
  current_ = 0;
  method_.reset();
  if (m && preference != ExecutionPreference::MasterDriven) {
    execution_ = Execution::DriveMethod;
    method_ = m;
    home_ = std::make_unique<McHome>(axis_);
    home_->set_nested(true);
    home_->method = m;
    setup_drive_path(*home_);
  } else {
    execution_ = Execution::MasterDriven;
    steps_ = steps();
    for (auto& s : steps_)
      s->set_nested(true);
  }
  axis_.logger()->info("{}: {}: {}{}", label(axis_), name(), to_string(execution_),
                       method_ ? fmt::format(" (CiA 402 method {})", *method_) : std::string{});
  take_axis();
  return ErrorId::None;
}

void Procedure::on_cycle() {
  Block* b = home_ ? static_cast<Block*>(home_.get()) : (current_ < steps_.size() ? steps_[current_].get() : nullptr);
  if (b == nullptr) {
    axis_.set_state(AxisState::Standstill);
    return finish_done();
  }
  b->execute = true;
  b->update();
  if (b->error()) {
    if (home_)
      report_ = home_->report();
    const std::string text = b->outputs().error_text;
    return finish_error(b->error_id(), text);
  }
  if (!b->done())
    return;
  if (home_) {
    report_ = home_->report();
    return finish_done();
  }
  if (const auto* finish = dynamic_cast<const FinishHoming*>(b))
    report_ = finish->report();
  ++current_;
  if (current_ >= steps_.size())
    finish_done();
}

void Procedure::on_abort() {
  if (home_)
    home_->abort();
  if (current_ < steps_.size())
    steps_[current_]->abort();
  axis_.stop_motion();
}

// ---- HomeAbsSwitch / HomeLimitSwitch / HomeRefPulse ------------------------------

std::optional<std::int8_t> HomeAbsSwitch::match() const {
  return cia402_method_for(HomingSignal::HomeSwitch, crossing_of(in.direction, in.switch_mode), geometry, reference_pulse_);
}

ErrorId HomeAbsSwitch::check(std::string& why) const {
  return check_geometry(crossing_of(in.direction, in.switch_mode), geometry, why);
}

std::vector<std::unique_ptr<Block>> HomeAbsSwitch::steps() {
  return switch_steps<StepAbsSwitch>(axis_, in, reference_pulse_);
}

void HomeAbsSwitch::setup_drive_path(McHome& home) const { drive_path(in, home); }

std::optional<std::int8_t> HomeLimitSwitch::match() const {
  const Crossing c = crossing_of(in.direction, in.switch_mode);
  return cia402_method_for(c.search_direction > 0 ? HomingSignal::PositiveLimit : HomingSignal::NegativeLimit, c,
                           std::nullopt, reference_pulse_);
}

ErrorId HomeLimitSwitch::check(std::string& why) const {
  const Crossing c = crossing_of(in.direction, in.switch_mode);
  // A limit switch is active from its edge to the end of travel: a
  // negative limit is a "negative" switch, a positive one a "positive" switch.
  return check_geometry(c, c.search_direction > 0 ? HomeSwitchGeometry::Positive : HomeSwitchGeometry::Negative, why);
}

std::vector<std::unique_ptr<Block>> HomeLimitSwitch::steps() {
  return switch_steps<StepLimitSwitch>(axis_, in, reference_pulse_);
}

void HomeLimitSwitch::setup_drive_path(McHome& home) const { drive_path(in, home); }

std::optional<std::int8_t> HomeRefPulse::match() const {
  const Crossing c = crossing_of(in.direction, in.switch_mode);
  switch (reference) {
    case Reference::None: {
      const int dir = (in.direction == Direction::Positive || in.direction == Direction::SwitchPositive) ? +1 : -1;
      return cia402_method_for(HomingSignal::None, Crossing{dir, dir, true, false}, std::nullopt, true);
    }
    case Reference::HomeSwitch: return cia402_method_for(HomingSignal::HomeSwitch, c, geometry, true);
    case Reference::LimitSwitch:
      return cia402_method_for(c.search_direction > 0 ? HomingSignal::PositiveLimit : HomingSignal::NegativeLimit, c,
                               std::nullopt, true);
  }
  return std::nullopt;
}

ErrorId HomeRefPulse::check(std::string& why) const {
  const Crossing c = crossing_of(in.direction, in.switch_mode);
  switch (reference) {
    case Reference::None: return ErrorId::None;
    case Reference::HomeSwitch: return check_geometry(c, geometry, why);
    case Reference::LimitSwitch:
      return check_geometry(c, c.search_direction > 0 ? HomeSwitchGeometry::Positive : HomeSwitchGeometry::Negative, why);
  }
  return ErrorId::None;
}

std::vector<std::unique_ptr<Block>> HomeRefPulse::steps() {
  if (reference == Reference::HomeSwitch)
    return switch_steps<StepAbsSwitch>(axis_, in, true);
  if (reference == Reference::LimitSwitch)
    return switch_steps<StepLimitSwitch>(axis_, in, true);
  std::vector<std::unique_ptr<Block>> s;
  auto pulse = pulse_after(axis_, in);
  pulse->time_limit = in.time_limit;
  s.push_back(std::move(pulse));
  s.push_back(std::make_unique<FinishHoming>(axis_));
  return s;
}

void HomeRefPulse::setup_drive_path(McHome& home) const { drive_path(in, home); }

// ---- HomeDirect / HomeAbsolute -----------------------------------------------------

std::vector<std::unique_ptr<Block>> HomeDirect::steps() {
  std::vector<std::unique_ptr<Block>> s;
  auto direct = std::make_unique<StepDirect>(axis_);
  direct->set_position = position;
  s.push_back(std::move(direct));
  s.push_back(std::make_unique<FinishHoming>(axis_));
  return s;
}

void HomeDirect::setup_drive_path(McHome& home) const { home.position = position; }

ErrorId HomeAbsolute::on_start(std::string& why) {
  if (const auto e = check_standstill(axis_, name(), why); e != ErrorId::None)
    return e;
  const DriveImage* d = axis_.image();
  if (axis_.referenced || (d != nullptr && statusword_homed(d->statusword, d->mode_display)))
    return ErrorId::None;
  why = fmt::format("{}: HomeAbsolute: the drive holds no reference (statusword 0x{:04X}, mode {}); this drive's "
                    "encoder is incremental: home it with a procedure that moves",
                    label(axis_), d != nullptr ? d->statusword : 0, d != nullptr ? d->mode_display : 0);
  return ErrorId::NotReferenced;
}

void HomeAbsolute::on_cycle() {
  axis_.referenced = true;
  finish_done();
}

}  // namespace master::plcopen
