#pragma once
// The CiA 402 power drive system state machine's words (IEC 61800-7-201
// §6.2 "Device control"): controlword 0x6040 commands, statusword 0x6041 bits and
// the state each statusword pattern means. Shared by the drive emulator (which
// produces statuswords) and the master (which decodes them).

#include <cstdint>
#include <optional>
#include <string_view>

namespace cia402 {

/// Controlword 0x6040 bits.
enum class Controlword : std::uint16_t {
  SwitchOn = 1u << 0,
  EnableVoltage = 1u << 1,
  QuickStop = 1u << 2,         ///< 0 = quick stop requested (active low)
  EnableOperation = 1u << 3,
  HomingOperationStart = 1u << 4,  ///< homing mode: rising edge starts homing
  NewSetPoint = 1u << 4,       ///< profile position mode
  ChangeSetImmediately = 1u << 5,
  AbsRel = 1u << 6,            ///< profile position: 1 = relative target
  FaultReset = 1u << 7,        ///< rising edge resets a fault
  Halt = 1u << 8,
  ChangeOnSetPoint = 1u << 9,
};

/// Statusword 0x6041 bits.
enum class Statusword : std::uint16_t {
  ReadyToSwitchOn = 1u << 0,
  SwitchedOn = 1u << 1,
  OperationEnabled = 1u << 2,
  Fault = 1u << 3,
  VoltageEnabled = 1u << 4,
  QuickStop = 1u << 5,         ///< 0 = quick stop active (active low)
  SwitchOnDisabled = 1u << 6,
  Warning = 1u << 7,
  ManufacturerSpecific8 = 1u << 8,
  Remote = 1u << 9,            ///< controlword is processed (remote control over CAN)
  TargetReached = 1u << 10,
  InternalLimitActive = 1u << 11,
  HomingAttained = 1u << 12,   ///< homing mode
  SetPointAcknowledge = 1u << 12,  ///< profile position mode
  HomingError = 1u << 13,      ///< homing mode
  FollowingError = 1u << 13,   ///< profile position / cyclic synchronous position
  /// Bit 15, manufacturer-specific (bits 8, 14, 15 are): the project drive's
  /// "position referenced": set once a homing has referenced the position,
  /// in every mode and state, until the next homing start, an interrupted or
  /// failed homing, NMT reset node / power-on, or a fault that loses the
  /// position (encoder fault). Other drives may use bit 15 otherwise.
  PositionReferenced = 1u << 15,
};

constexpr std::uint16_t bit(Controlword b) { return static_cast<std::uint16_t>(b); }
constexpr std::uint16_t bit(Statusword b) { return static_cast<std::uint16_t>(b); }
constexpr bool has(std::uint16_t word, Controlword b) { return (word & bit(b)) != 0; }
constexpr bool has(std::uint16_t word, Statusword b) { return (word & bit(b)) != 0; }

/// The states of the power drive system (IEC 61800-7-201 figure "State machine").
enum class DriveState : std::uint8_t {
  NotReadyToSwitchOn,
  SwitchOnDisabled,
  ReadyToSwitchOn,
  SwitchedOn,
  OperationEnabled,
  QuickStopActive,
  FaultReactionActive,
  Fault,
};

std::string_view to_string(DriveState s);

/// The statusword bits 0-3, 5, 6 that identify `s` (bit 4 voltage enabled and
/// the rest are the caller's).
std::uint16_t state_bits(DriveState s);

/// The state a statusword shows, by the masks of IEC 61800-7-201 table
/// "State coding" (0x4F for the states without bit 5, 0x6F for the others).
/// nullopt for a pattern that is no state.
std::optional<DriveState> decode_state(std::uint16_t statusword);

/// Device control commands, as the controlword encodes them (bits 0-3 and 7).
enum class DriveCommand : std::uint8_t {
  Shutdown,           ///< 0xxx x110 -> transitions 2, 6, 8
  SwitchOn,           ///< 0xxx 0111 -> transition 3
  SwitchOnAndEnable,  ///< 0xxx 1111 in Ready to switch on -> transitions 3 + 4
  EnableOperation,    ///< 0xxx 1111 -> transitions 4, 16
  DisableVoltage,     ///< 0xxx xx0x -> transitions 7, 9, 10, 12
  QuickStop,          ///< 0xxx x01x -> transitions 7, 10, 11
  DisableOperation,   ///< 0xxx 0111 in Operation enabled -> transition 5
  FaultReset,         ///< 0 -> 1 edge of bit 7 -> transition 15
};

std::string_view to_string(DriveCommand c);

/// The controlword value a master writes for `c` (other bits 0). For
/// FaultReset this is the word with bit 7 set; the edge needs a 0 before it.
std::uint16_t controlword_for(DriveCommand c);

/// Whether controlword `cw` carries command `c` by the bits IEC 61800-7-201
/// table "Device control commands" gives it (bits 7, 3, 2, 1, 0; the x bits
/// ignored), as a drive decodes it. SwitchOn / DisableOperation and
/// EnableOperation / SwitchOnAndEnable share a code (the state tells them
/// apart); for FaultReset this is bit 7 set, the caller detects the edge.
bool is_command(std::uint16_t cw, DriveCommand c);

/// Controlword values of a master in Operation enabled: 0x000F enable
/// operation, with bit 4 (homing operation start in mode 6, new set-point in
/// mode 1) 0x001F.
inline constexpr std::uint16_t kControlwordEnableOperation = 0x000F;
inline constexpr std::uint16_t kControlwordHomingStart = kControlwordEnableOperation | bit(Controlword::HomingOperationStart);

/// `word` with bit 8 halt: the axis stops by 0x605D's option and stays in
/// Operation enabled (0x010F; 0x011F keeps a homing's bit 4 high, so the halt
/// is not also the falling edge that interrupts it).
constexpr std::uint16_t with_halt(std::uint16_t word) {
  return static_cast<std::uint16_t>(word | bit(Controlword::Halt));
}

}  // namespace cia402
