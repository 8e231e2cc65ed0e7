// MC_Power, MC_Reset, MC_Stop.

#include "master/plcopen/admin.hpp"

#include <fmt/format.h>

#include "cia402/objects.hpp"

namespace master::plcopen {

using namespace std::chrono_literals;

void McPower::update() {
  if (pending_ && pending_->finished) {
    const bool ok = !pending_->failure;
    error_ = !ok;
    error_id_ = ok ? ErrorId::None : error_id_of(pending_->failure);
    status_ = ok && pending_enable_;
    valid_ = ok;
    if (ok && axis_.state() != AxisState::ErrorStop)
      axis_.set_state(pending_enable_ ? AxisState::Standstill : AxisState::Disabled);
    if (!ok)
      axis_.logger()->error("{}: MC_Power: {}", axis_.settings().name, pending_->failure.text());
    pending_.reset();
  }
  if (enable != previous_ && !pending_) {
    previous_ = enable;
    pending_enable_ = enable;
    valid_ = false;
    pending_ = axis_.drive_to(enable ? cia402::DriveState::OperationEnabled : cia402::DriveState::SwitchOnDisabled);
  }
}

ErrorId McReset::on_start(std::string& why) {
  if (axis_.state() != AxisState::ErrorStop) {
    why = fmt::format("{}: MC_Reset: the axis is {}, not ErrorStop (nothing to reset)", axis_.settings().name,
                      to_string(axis_.state()));
    return ErrorId::InvalidParameter;
  }
  pending_ = axis_.drive_to(cia402::DriveState::OperationEnabled);  // resets a Fault on the way
  return ErrorId::None;
}

void McReset::on_cycle() {
  if (!pending_->finished)
    return;
  if (pending_->failure) {
    // The axis stays in ErrorStop; MC_Reset reports why.
    const auto id = error_id_of(pending_->failure);
    set_nested(true);  // no second ErrorStop transition
    finish_error(id, pending_->failure.text());
    set_nested(false);
    return;
  }
  axis_.set_state(AxisState::Standstill);
  finish_done();
}

ErrorId McStop::on_start(std::string& why) {
  if (axis_.state() == AxisState::Disabled) {
    why = fmt::format("{}: MC_Stop: the axis is Disabled", axis_.settings().name);
    return ErrorId::AxisDisabled;
  }
  take_axis();  // aborts the homing block in control: its CommandAborted
  axis_.stop_motion();
  if (axis_.state() != AxisState::ErrorStop)
    axis_.set_state(AxisState::Stopping);
  sent_ = axis_.now();
  holding_ = true;
  return ErrorId::None;
}

void McStop::on_cycle() {
  const DriveImage* d = axis_.image();
  const bool resting = d != nullptr && d->velocity_actual == 0 &&
                       ((d->last_received[3] && *d->last_received[3] > sent_) || axis_.now() - sent_ > 300ms);
  if (resting)
    finish_done();
}

void McStop::on_idle() {
  // PLCopen: the axis stays Stopping while Execute is high; Execute low at rest -> Standstill.
  if (holding_ && !execute && !busy()) {
    holding_ = false;
    if (axis_.state() == AxisState::Stopping)
      axis_.set_state(AxisState::Standstill);
  }
}

}  // namespace master::plcopen
