#pragma once
// PLCopen motion-control words for homing: the axis states, the function
// block outputs, the Part 5 direction and switch-mode enumerations, the error
// IDs, and the table that maps a homing procedure onto a CiA 402 homing method.
//
// Sources (the PLCopen documents themselves are members-only; the names and
// semantics below follow their public descriptions):
//   PLCopen TC2, "Function Blocks for motion control: Part 5 - Homing
//     Procedures", v2.0 (2011): the procedures HomeAbsSwitch, HomeLimitSwitch,
//     HomeRefPulse, HomeDirect, HomeAbsolute built from step blocks
//     (plcopen.org/pages/tc2_motion_control/part_5_homing).
//   Beckhoff Tc3_MC2_AdvancedHoming, which implements Part 5: MC_StepAbsoluteSwitch
//     (inputs Execute, Direction, SwitchMode, Velocity, Acceleration,
//     Deceleration, SetPosition, TimeLimit, DistanceLimit, Positive/
//     NegativeLimitSwitch), MC_StepLimitSwitch, MC_StepReferencePulse,
//     MC_HomeDirect, MC_FinishHoming, MC_AbortHoming; MC_Home_Direction
//     (mcPositiveDirection 1, mcNegativeDirection 3, mcSwitchPositive 5,
//     mcSwitchNegative 7) and MC_Switch_Mode (mcOn 1 .. mcFallingEdgeInverse 12)
//     with the values kept here (infosys.beckhoff.com, tcplclib_tc3_mc2_advancedhoming).
//   PLCopen Part 1 MC_Home (Execute, Position; Done, Busy, Active,
//     CommandAborted, Error, ErrorID), as in Beckhoff MC3 and CODESYS SML.
//   docs/HOMING.md: the CiA 402 methods as this project implements them, and
//     which PLCopen procedure each one is.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "cia402/homing_method.hpp"

namespace master::plcopen {

/// The PLCopen axis state diagram, as far as homing needs it.
///   Disabled --MC_Power(Enable)--> Standstill --homing block--> Homing
///   Homing --done--> Standstill;  any error --> ErrorStop --MC_Reset--> Standstill
///   MC_Stop --> Stopping --(Execute low, at rest)--> Standstill
enum class AxisState : std::uint8_t { Disabled, Standstill, Homing, Stopping, ErrorStop };
std::string_view to_string(AxisState state);

/// PLCopen error IDs of this library (ErrorID output). 0 = no error.
enum class ErrorId : std::uint16_t {
  None = 0,
  AxisDisabled = 0x0101,         ///< the axis is not powered (MC_Power.Enable = false)
  AxisInErrorStop = 0x0102,      ///< the axis is in ErrorStop: MC_Reset first
  AxisBusy = 0x0103,             ///< MC_Stop holds the axis (Stopping)
  NotInHomingSequence = 0x0104,  ///< a step after the first, or FinishHoming, without a step before
  InvalidParameter = 0x0201,     ///< a parameter out of range (velocity 0, bad enum value)
  ImpossibleSwitchMode = 0x0202, ///< the edge cannot be crossed that way on this switch geometry
  LimitSwitchHit = 0x0301,       ///< a limit switch the procedure may not use became active
  SwitchNotFound = 0x0302,       ///< searched both ways between the limits (or the travel) in vain
  ReferencePulseNotFound = 0x0303, ///< no index pulse within one revolution past the edge
  TimeLimitExceeded = 0x0304,    ///< TimeLimit passed
  DistanceLimitExceeded = 0x0305, ///< DistanceLimit travelled
  SwitchNarrowerThanStop = 0x0306, ///< the axis stopped beyond a cam switch (lower Velocity)
  DriveHomingError = 0x0401,     ///< the drive reported a homing error (statusword bit 13)
  DriveFault = 0x0402,           ///< the drive is in Fault (0x603F in the message)
  DriveStateTimeout = 0x0403,    ///< the drive did not reach a CiA 402 state in time
  CommunicationError = 0x0501,   ///< SDO abort or time-out, bus error
  NodeLost = 0x0502,             ///< heartbeat / TPDOs stopped, or the node rebooted
  NotReferenced = 0x0601,        ///< HomeAbsolute: the drive holds no reference
};
/// "0x0301 LimitSwitchHit: a limit switch ..." style text for an error ID.
std::string_view to_string(ErrorId id);
std::string_view describe(ErrorId id);

/// The outputs every execute-type PLCopen block has.
///
/// Execute's rising edge starts the block. Busy until one of Done,
/// CommandAborted, Error is set; that one stays set while Execute is held
/// high, and for exactly one update() if Execute was already low (PLCopen
/// Part 1, "Output behaviour"). Active = the block controls the axis.
struct BlockOutputs {
  bool done = false;
  bool busy = false;
  bool active = false;
  bool command_aborted = false;
  bool error = false;
  ErrorId error_id = ErrorId::None;
  std::string error_text;  ///< what went wrong, with values, and what to do
};

/// MC_Home_Direction: the initial direction of the search.
enum class Direction : std::uint8_t {
  Positive = 1,        ///< always start positive
  Negative = 3,        ///< always start negative
  SwitchPositive = 5,  ///< switch OFF: start positive; ON: start negative
  SwitchNegative = 7,  ///< switch OFF: start negative; ON: start positive
};
std::string_view to_string(Direction d);
std::optional<Direction> parse_direction(std::string_view text);

/// MC_Switch_Mode: which crossing of the reference signal ends the search.
/// The "search direction" is the one the axis moves in while the signal is OFF
/// (+ for Positive and SwitchPositive, - for the others).
enum class SwitchMode : std::uint8_t {
  On = 1,                  ///< the signal seen ON (first entry, at search speed, no creep)
  Off = 2,                 ///< the signal seen OFF (first exit, at search speed)
  EdgeOn = 3,              ///< mcRisingEdge: OFF -> ON moving in the search direction
  EdgeOff = 4,             ///< mcFallingEdge: ON -> OFF moving in the search direction
  EdgeSwitchPositive = 5,  ///< rising moving +, falling moving - (the edge whose ON side is +)
  EdgeSwitchNegative = 6,  ///< falling moving +, rising moving - (the edge whose ON side is -)
  EdgeOnInverse = 11,      ///< mcRisingEdgeInverse: OFF -> ON moving against the search direction
  EdgeOffInverse = 12,     ///< mcFallingEdgeInverse: ON -> OFF moving against the search direction
};
std::string_view to_string(SwitchMode m);
std::optional<SwitchMode> parse_switch_mode(std::string_view text);

/// Where the home switch is active is the profile's HomeSwitchGeometry
/// (cia402/homing_method.hpp); PLCopen does not need it, the mapping to a
/// drive method does. Not told (nullopt): always master-driven. The
/// reference signal a search step watches is cia402::HomingSignal (HomeSwitch
/// or a limit switch; None for the reference pulse alone).

/// The final crossing a switch search homes on: the edge crossed moving
/// `final_direction` (+1/-1) into the signal (`entering`) or out of it.
struct Crossing {
  int search_direction = +1;  ///< the direction while the signal is OFF
  int final_direction = +1;
  bool entering = true;       ///< OFF -> ON (rising) or ON -> OFF (falling)
  bool fast = false;          ///< On / Off: the first crossing at search speed is the home
};
/// (Direction, SwitchMode) as the final crossing (the definitions above).
Crossing crossing_of(Direction direction, SwitchMode mode);

/// How a procedure ran.
enum class Execution : std::uint8_t {
  DriveMethod,   ///< the drive's own CiA 402 homing method (0x6098), reported in `method`
  MasterDriven,  ///< profile velocity + touch probe, sequenced by the master's step blocks
  NoMotion,      ///< HomeAbsolute: nothing to move or set
};
std::string_view to_string(Execution e);

/// What the caller wants: the drive's method when one matches exactly, or
/// always one of the two (a forced drive method without a match is an error).
enum class ExecutionPreference : std::uint8_t { Auto, DriveMethod, MasterDriven };

/// The CiA 402 method that does exactly what a switch search does, or nullopt.
///
/// A method matches when it homes on the same edge crossed the same way
/// (docs/HOMING.md, "Terms": edge E), starts the same way (its initial
/// direction with the switch inactive equals the search direction; its first
/// motion with the switch active is always toward the edge), and needs none
/// of what only the master can do (On/Off at search speed, limit reversal
/// the method lacks). `index`: a reference pulse step follows (methods 1-14).
///
/// | procedure (final crossing)                                | geometry  | CiA 402 |
/// |-----------------------------------------------------------|-----------|---------|
/// | HomeAbsSwitch, search +, edge crossed moving -, leaving   | positive  | 19 (3)  |
/// | HomeAbsSwitch, search +, edge crossed moving +, entering  | positive  | 20 (4)  |
/// | HomeAbsSwitch, search -, edge crossed moving +, leaving   | negative  | 21 (5)  |
/// | HomeAbsSwitch, search -, edge crossed moving -, entering  | negative  | 22 (6)  |
/// | HomeAbsSwitch, search +, moving -, leaving (edge L)       | cam       | 23 (7)  |
/// | HomeAbsSwitch, search +, moving +, entering (L)           | cam       | 24 (8)  |
/// | HomeAbsSwitch, search +, moving -, entering (U)           | cam       | 25 (9)  |
/// | HomeAbsSwitch, search +, moving +, leaving (U)            | cam       | 26 (10) |
/// | HomeAbsSwitch, search -, moving +, leaving (U)            | cam       | 27 (11) |
/// | HomeAbsSwitch, search -, moving -, entering (U)           | cam       | 28 (12) |
/// | HomeAbsSwitch, search -, moving +, entering (L)           | cam       | 29 (13) |
/// | HomeAbsSwitch, search -, moving -, leaving (L)            | cam       | 30 (14) |
/// | HomeLimitSwitch, negative limit, leaving moving +         | -         | 17 (1)  |
/// | HomeLimitSwitch, positive limit, leaving moving -         | -         | 18 (2)  |
/// | HomeRefPulse alone, Direction negative / positive         | -         | 33 / 34 |
/// | HomeDirect                                                | -         | 37 (35) |
/// (n) = with a reference pulse step after the switch step.
///
/// Read off the method table (cia402::homing_methods()): the row with the
/// signal, the geometry (home switch methods), D0 = search direction, Df and
/// the transition of the crossing, and an index exactly when `index`.
std::optional<std::int8_t> cia402_method_for(cia402::HomingSignal signal, const Crossing& crossing,
                                             std::optional<cia402::HomeSwitchGeometry> geometry, bool index);

/// Whether a home switch of `geometry` can be crossed that way at all (some
/// CiA 402 method of the geometry homes on that final crossing): a positive
/// switch is left moving - and entered moving +, a negative one the reverse,
/// a cam both ways at L and U.
bool crossing_possible(cia402::HomeSwitchGeometry geometry, const Crossing& crossing);

}  // namespace master::plcopen
