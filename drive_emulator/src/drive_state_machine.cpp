#include "emulator/drive_state_machine.hpp"

namespace emulator {

using cia402::Controlword;
using cia402::DriveState;

namespace {

// The device control commands as the profile decodes them (cia402::is_command).
using cia402::DriveCommand;
bool is_shutdown(std::uint16_t cw) { return cia402::is_command(cw, DriveCommand::Shutdown); }
bool is_switch_on(std::uint16_t cw) { return cia402::is_command(cw, DriveCommand::SwitchOn); }
bool is_enable_operation(std::uint16_t cw) { return cia402::is_command(cw, DriveCommand::EnableOperation); }
bool is_disable_voltage(std::uint16_t cw) { return cia402::is_command(cw, DriveCommand::DisableVoltage); }
bool is_quick_stop(std::uint16_t cw) { return cia402::is_command(cw, DriveCommand::QuickStop); }

bool stays_in_quick_stop(QuickStopOption o) {
  return static_cast<std::int16_t>(o) >= static_cast<std::int16_t>(QuickStopOption::SlowDownRampStay);
}

PowerAction quick_stop_action(QuickStopOption o) {
  switch (o) {
    case QuickStopOption::DisableDrive: return PowerAction::DisablePower;
    case QuickStopOption::SlowDownRamp:
    case QuickStopOption::SlowDownRampStay: return PowerAction::StopSlowDown;
    default: return PowerAction::StopQuick;  // current/voltage limit modelled as the quick stop ramp
  }
}

}  // namespace

DriveStateMachine::DriveStateMachine() = default;

Transition DriveStateMachine::go(int number, DriveState to, PowerAction action) {
  Transition t{number, state_, to, action};
  state_ = to;
  return t;
}

Transition DriveStateMachine::power_up() {
  state_ = DriveState::NotReadyToSwitchOn;  // transition 0
  return go(1, DriveState::SwitchOnDisabled, PowerAction::None);
}

Transition DriveStateMachine::on_controlword(std::uint16_t cw) {
  const bool reset_edge = cia402::has(cw, Controlword::FaultReset) &&
                          !cia402::has(last_controlword_, Controlword::FaultReset);
  last_controlword_ = cw;

  switch (state_) {
    case DriveState::SwitchOnDisabled:
      if (is_shutdown(cw)) return go(2, DriveState::ReadyToSwitchOn, PowerAction::None);
      break;
    case DriveState::ReadyToSwitchOn:
      if (is_switch_on(cw)) return go(3, DriveState::SwitchedOn, PowerAction::EnablePower);
      if (is_enable_operation(cw)) {
        // "Switch on + enable operation": transition 3 then, automatically, 4.
        go(3, DriveState::SwitchedOn, PowerAction::EnablePower);
        Transition t = go(4, DriveState::OperationEnabled, PowerAction::EnableOperation);
        t.from = DriveState::ReadyToSwitchOn;
        return t;
      }
      if (is_disable_voltage(cw) || is_quick_stop(cw)) {
        return go(7, DriveState::SwitchOnDisabled, PowerAction::None);
      }
      break;
    case DriveState::SwitchedOn:
      if (is_enable_operation(cw)) return go(4, DriveState::OperationEnabled, PowerAction::EnableOperation);
      if (is_shutdown(cw)) return go(6, DriveState::ReadyToSwitchOn, PowerAction::DisablePower);
      if (is_disable_voltage(cw) || is_quick_stop(cw)) {
        return go(10, DriveState::SwitchOnDisabled, PowerAction::DisablePower);
      }
      break;
    case DriveState::OperationEnabled:
      if (is_switch_on(cw)) return go(5, DriveState::SwitchedOn, PowerAction::DisableOperation);
      if (is_shutdown(cw)) return go(8, DriveState::ReadyToSwitchOn, PowerAction::DisablePower);
      if (is_disable_voltage(cw)) return go(9, DriveState::SwitchOnDisabled, PowerAction::DisablePower);
      if (is_quick_stop(cw)) {
        if (quick_stop_option_ == QuickStopOption::DisableDrive) {
          // Option 0: coast, and the quick stop ends at once (transitions 11 + 12).
          go(11, DriveState::QuickStopActive, PowerAction::DisablePower);
          Transition t = go(12, DriveState::SwitchOnDisabled, PowerAction::DisablePower);
          t.from = DriveState::OperationEnabled;
          return t;
        }
        return go(11, DriveState::QuickStopActive, quick_stop_action(quick_stop_option_));
      }
      break;
    case DriveState::QuickStopActive:
      if (is_disable_voltage(cw)) return go(12, DriveState::SwitchOnDisabled, PowerAction::DisablePower);
      if (is_enable_operation(cw) && stays_in_quick_stop(quick_stop_option_)) {
        return go(16, DriveState::OperationEnabled, PowerAction::EnableOperation);
      }
      break;
    case DriveState::Fault:
      if (reset_edge) return go(15, DriveState::SwitchOnDisabled, PowerAction::None);
      break;
    case DriveState::NotReadyToSwitchOn:
    case DriveState::FaultReactionActive:
      break;
  }
  return Transition{-1, state_, state_, PowerAction::None};
}

Transition DriveStateMachine::on_fault(bool stop_first) {
  if (state_ == DriveState::Fault || state_ == DriveState::FaultReactionActive) {
    return Transition{-1, state_, state_, PowerAction::None};
  }
  const bool moving = state_ == DriveState::OperationEnabled || state_ == DriveState::QuickStopActive;
  if (stop_first && moving) {
    return go(13, DriveState::FaultReactionActive, PowerAction::StopQuick);
  }
  // Nothing to stop: the reaction is complete at once (13 then 14).
  const DriveState from = state_;
  go(13, DriveState::FaultReactionActive, PowerAction::DisablePower);
  Transition t = go(14, DriveState::Fault, PowerAction::DisablePower);
  t.from = from;
  return t;
}

Transition DriveStateMachine::on_axis_stopped() {
  if (state_ == DriveState::FaultReactionActive) {
    return go(14, DriveState::Fault, PowerAction::DisablePower);
  }
  if (state_ == DriveState::QuickStopActive && !stays_in_quick_stop(quick_stop_option_)) {
    return go(12, DriveState::SwitchOnDisabled, PowerAction::DisablePower);
  }
  return Transition{-1, state_, state_, PowerAction::None};
}

std::uint16_t DriveStateMachine::statusword_bits() const {
  std::uint16_t bits = cia402::state_bits(state_);
  // Voltage enabled (bit 4): the emulated DC link is always up once initialised.
  if (state_ != DriveState::NotReadyToSwitchOn) bits |= cia402::bit(cia402::Statusword::VoltageEnabled);
  // Quick stop (bit 5, active low) reads 1 in Switch on disabled too, as most drives report it.
  if (state_ == DriveState::SwitchOnDisabled) bits |= cia402::bit(cia402::Statusword::QuickStop);
  return bits;
}

}  // namespace emulator
