#include "cia402/drive_state.hpp"

namespace cia402 {

std::string_view to_string(DriveState s) {
  switch (s) {
    case DriveState::NotReadyToSwitchOn: return "Not ready to switch on";
    case DriveState::SwitchOnDisabled: return "Switch on disabled";
    case DriveState::ReadyToSwitchOn: return "Ready to switch on";
    case DriveState::SwitchedOn: return "Switched on";
    case DriveState::OperationEnabled: return "Operation enabled";
    case DriveState::QuickStopActive: return "Quick stop active";
    case DriveState::FaultReactionActive: return "Fault reaction active";
    case DriveState::Fault: return "Fault";
  }
  return "?";
}

std::string_view to_string(DriveCommand c) {
  switch (c) {
    case DriveCommand::Shutdown: return "Shutdown";
    case DriveCommand::SwitchOn: return "Switch on";
    case DriveCommand::SwitchOnAndEnable: return "Switch on + Enable operation";
    case DriveCommand::EnableOperation: return "Enable operation";
    case DriveCommand::DisableVoltage: return "Disable voltage";
    case DriveCommand::QuickStop: return "Quick stop";
    case DriveCommand::DisableOperation: return "Disable operation";
    case DriveCommand::FaultReset: return "Fault reset";
  }
  return "?";
}

std::uint16_t state_bits(DriveState s) {
  switch (s) {
    case DriveState::NotReadyToSwitchOn: return 0x0000;
    case DriveState::SwitchOnDisabled: return 0x0040;
    case DriveState::ReadyToSwitchOn: return 0x0021;
    case DriveState::SwitchedOn: return 0x0023;
    case DriveState::OperationEnabled: return 0x0027;
    case DriveState::QuickStopActive: return 0x0007;
    case DriveState::FaultReactionActive: return 0x000F;
    case DriveState::Fault: return 0x0008;
  }
  return 0;
}

std::optional<DriveState> decode_state(std::uint16_t sw) {
  switch (sw & 0x4F) {
    case 0x00: return DriveState::NotReadyToSwitchOn;
    case 0x40: return DriveState::SwitchOnDisabled;
    case 0x0F: return DriveState::FaultReactionActive;
    case 0x08: return DriveState::Fault;
    default: break;
  }
  switch (sw & 0x6F) {
    case 0x21: return DriveState::ReadyToSwitchOn;
    case 0x23: return DriveState::SwitchedOn;
    case 0x27: return DriveState::OperationEnabled;
    case 0x07: return DriveState::QuickStopActive;
    default: return std::nullopt;
  }
}

std::uint16_t controlword_for(DriveCommand c) {
  switch (c) {
    case DriveCommand::Shutdown: return 0x0006;
    case DriveCommand::SwitchOn: return 0x0007;
    case DriveCommand::SwitchOnAndEnable: return 0x000F;
    case DriveCommand::EnableOperation: return 0x000F;
    case DriveCommand::DisableVoltage: return 0x0000;
    case DriveCommand::QuickStop: return 0x0002;
    case DriveCommand::DisableOperation: return 0x0007;
    case DriveCommand::FaultReset: return 0x0080;
  }
  return 0;
}

bool is_command(std::uint16_t cw, DriveCommand c) {
  switch (c) {
    case DriveCommand::Shutdown: return (cw & 0x87) == 0x06;
    case DriveCommand::SwitchOn:
    case DriveCommand::DisableOperation: return (cw & 0x8F) == 0x07;
    case DriveCommand::SwitchOnAndEnable:
    case DriveCommand::EnableOperation: return (cw & 0x8F) == 0x0F;
    case DriveCommand::DisableVoltage: return (cw & 0x82) == 0x00;
    case DriveCommand::QuickStop: return (cw & 0x86) == 0x02;
    case DriveCommand::FaultReset: return (cw & 0x80) != 0;
  }
  return false;
}

}  // namespace cia402
