#pragma once
// Configuration of the CiA 402 device (Cia402Device): identity, the defaults
// of its parameter objects (in drive units: counts, counts/s, counts/s², ms),
// the reactions the profile leaves to the manufacturer, and the default PDO
// set. Every field has a usable default; the defaults reproduce the project's
// choices (docs/HOMING.md describes the homing ones).

#include <cstdint>
#include <limits>
#include <string>

#include "canopen/od_communication.hpp"
#include "cia402/device_errors.hpp"
#include "cia402/objects.hpp"
#include "emulator/drive_firmware.hpp"
#include "emulator/drive_state_machine.hpp"

namespace emulator {

/// 0x605E fault reaction option code (IEC 61800-7-201): how the drive stops
/// in Fault reaction active before the power stage is switched off.
enum class FaultReactionOption : std::int16_t {
  DisableDrive = 0,   ///< coast at once
  SlowDownRamp = 1,   ///< stop on 0x6084 (homing mode: 0x609A)
  QuickStopRamp = 2,  ///< stop on 0x6085
  CurrentLimit = 3,   ///< modelled as the quick stop ramp
  VoltageLimit = 4,   ///< modelled as the quick stop ramp
};

/// 0x605B shutdown option code (transition 8) and 0x605C disable operation
/// option code (transition 5).
enum class DisableOption : std::int16_t {
  DisableDrive = 0,  ///< coast
  SlowDown = 1,      ///< stop on the slow-down ramp, then disable
};

/// 0x605D halt option code (controlword bit 8 in pp, pv, csp; homing always
/// stops with 0x609A).
enum class HaltOption : std::int16_t {
  SlowDownRamp = 1,
  QuickStopRamp = 2,
  CurrentLimit = 3,  ///< modelled as the quick stop ramp
  VoltageLimit = 4,  ///< modelled as the quick stop ramp
};

/// 0x6007 abort connection option code (CiA 402 §6.2.1; IEC 61800-7-201
/// "abort connection option code"): the drive's reaction when the connection
/// to its master ends: the master's heartbeat is lost (0x1016 consumer time
/// out), life guarding fails (0x100C x 0x100D), or the bus goes away (the
/// drive's own CAN link: bus-off, the ipc: hub gone). Negative values are
/// manufacturer-specific; this drive has none.
enum class AbortConnectionOption : std::int16_t {
  NoAction = 0,        ///< the drive goes on as commanded
  Fault = 1,           ///< fault signal: transition 13, 0x603F = 0x8130 (or 0x7500 for the bus), 0x605E reaction
  DisableVoltage = 2,  ///< the disable voltage command: transitions 7, 9, 10, 12 (the motor coasts)
  QuickStop = 3,       ///< the quick stop command: transitions 7, 10, 11 (0x605A reaction)
};

/// What a limit switch (0x60FD bit 0/1) does outside homing mode, when the
/// axis moves toward it. In homing mode the homing engine owns the limits
/// (docs/HOMING.md, "Homing status bits").
enum class LimitSwitchReaction : std::uint8_t {
  /// DEFAULT: stop on the quick stop ramp 0x6085, statusword bit 11 (internal
  /// limit active), no motion further toward the active limit (set-points and
  /// velocities toward it are held at the current position); motion away is
  /// executed normally. No state change, no EMCY.
  StopAndBlock,
  /// Fault (transition 13) with EMCY 0x8612 "reference limit" and 0x603F = 0x8612.
  Fault,
};

/// When cyclic synchronous position mode (8) takes 0x607A as the demand.
enum class CspTrigger : std::uint8_t {
  /// DEFAULT: on each SYNC (the node calls Cia402Device::on_sync after the
  /// RPDOs of that SYNC were applied); the demand is interpolated linearly
  /// over the measured SYNC period.
  Sync,
  /// On each control cycle (no SYNC needed; interpolation over one cycle).
  ControlCycle,
};

/// What TPDO3 carries (the rest of the default PDO set is fixed, see
/// cia402_device.hpp).
enum class Tpdo3Content : std::uint8_t {
  /// DEFAULT: statusword 0x6041 + digital inputs 0x60FD (32 + 16 bits): a
  /// master sees the home and limit switches.
  DigitalInputs,
  /// touch probe status 0x60B9 + touch probe 1 positive value 0x60BA + touch
  /// probe 1 positive edge counter 0x60D5 (16 + 32 + 16 bits): for homing by
  /// the master with a touch probe (docs/HOMING.md, "Touch probe homing").
  TouchProbe1,
};

/// EMCY / 0x603F codes the device raises besides the homing errors: the
/// profile's table (cia402/device_errors.hpp).
using cia402::DeviceErrorCode;

/// The default PDO communication parameters written into 0x1400.. / 0x1800...
struct PdoDefaults {
  bool write_default_mapping = true;  ///< false: leave 0x1600.. / 0x1A00.. as they are
  Tpdo3Content tpdo3 = Tpdo3Content::DigitalInputs;
  std::uint8_t transmission_type = 0xFF;  ///< 255: event driven (sent on change)
  std::uint16_t event_timer_ms = 100;     ///< TPDOs: sent at least this often
  std::uint16_t inhibit_time_100us = 10;  ///< TPDOs: at most one per 1 ms
};

struct DeviceConfig {
  // ---- identity (0x1000, 0x1008-0x100A, 0x1018) ------------------------
  /// Node-ID, used only when the device adds the CiA 301 objects itself (an
  /// OD without 0x1000).
  std::uint8_t node_id = 1;
  canopen::od::Identity identity{.vendor_id = 0x0000'0000,
                                 .product_code = 0x0000'0402,
                                 .revision_number = 0x0001'0000,
                                 .serial_number = 1};
  std::string device_name = "ds402 emulated servo drive";
  std::string hardware_version = "emulated axis";
  std::string software_version = "ds402-drive-emulator 0.1";

  // ---- firmware ----------------------------------------------------------
  /// The control cycle and the homing engine's configuration. The project's
  /// DEFAULT (the project issue): homing bits 12 and 10 rise together when
  /// the axis stands still after homing (AttainedReporting::AtStandstill);
  /// AtLatch shows 0,1,0 while braking.
  FirmwareConfig firmware = [] {
    FirmwareConfig c;
    c.homing.attained_reporting = AttainedReporting::AtStandstill;
    return c;
  }();

  // ---- parameter defaults (drive units) ------------------------------------
  std::int8_t initial_mode = 0;                            ///< 0x6060 at power-on (0: no mode)
  std::uint32_t following_error_window = 16000;            ///< 0x6065, counts (0xFFFFFFFF: off)
  std::uint16_t following_error_time_out_ms = 10;          ///< 0x6066
  std::uint32_t position_window = 10;                      ///< 0x6067, counts
  std::uint16_t position_window_time_ms = 0;               ///< 0x6068
  std::uint16_t velocity_window = 100;                     ///< 0x606D, counts/s
  std::uint16_t velocity_threshold = 100;                  ///< 0x606F, counts/s
  std::uint32_t max_profile_velocity = 2'000'000;          ///< 0x607F, counts/s
  std::uint32_t profile_velocity = 40'000;                 ///< 0x6081
  std::uint32_t profile_acceleration = 100'000;            ///< 0x6083
  std::uint32_t profile_deceleration = 100'000;            ///< 0x6084
  std::uint32_t quick_stop_deceleration = 400'000;         ///< 0x6085
  std::int32_t software_limit_min = std::numeric_limits<std::int32_t>::min();  ///< 0x607D:1
  std::int32_t software_limit_max = std::numeric_limits<std::int32_t>::max();  ///< 0x607D:2
  std::int8_t homing_method = 0;                           ///< 0x6098
  std::uint32_t homing_switch_speed = 40'000;              ///< 0x6099:1 Vsw
  std::uint32_t homing_zero_speed = 4'000;                 ///< 0x6099:2 Vz
  std::uint32_t homing_acceleration = 100'000;             ///< 0x609A
  std::int32_t home_offset = 0;                            ///< 0x607C

  // ---- option codes (0x6007, 0x605A-0x605E) ----------------------------------
  QuickStopOption quick_stop_option = QuickStopOption::QuickStopRamp;
  DisableOption shutdown_option = DisableOption::DisableDrive;
  DisableOption disable_operation_option = DisableOption::SlowDown;
  HaltOption halt_option = HaltOption::SlowDownRamp;
  FaultReactionOption fault_reaction_option = FaultReactionOption::QuickStopRamp;
  AbortConnectionOption abort_connection_option = AbortConnectionOption::QuickStop;  ///< 0x6007

  // ---- manufacturer choices ---------------------------------------------------
  LimitSwitchReaction limit_switch_reaction = LimitSwitchReaction::StopAndBlock;
  CspTrigger csp_trigger = CspTrigger::Sync;
  /// How fast a disabled (coasting) motor comes to rest; the axis model has
  /// no free-wheeling, so a power-off is a stop on this ramp, counts/s².
  double coast_deceleration = 200'000.0;
  /// Acceleration of the csp interpolator's corners, counts/s² (large: the
  /// demand is the SYNC-to-SYNC line of the master's set-points).
  double csp_corner_acceleration = 1.0e9;

  PdoDefaults pdo{};

  // ---- simulation only ----------------------------------------------------------
  /// Serve 0x4000 "Simulation only: axis truth" (cia402/objects.hpp): the
  /// physical state behind the sensors, read-only and TPDO-mappable. false:
  /// the object is absent (an SDO read aborts 0x06020000, the EDS has no such
  /// object), as on a real drive (`ds402-drive-emulator --no-truth`).
  bool truth_objects = true;

  // ---- simulation cost ------------------------------------------------------------
  /// Skip the control cycles that cannot change anything: once a cycle finds
  /// the drive standing still and settled with nothing pending (no motion, no
  /// homing, no timer, no deferred command, no EMCY waiting), the device stops
  /// asking for cycles until an input comes (a frame for the node, an object
  /// dictionary hook, a SYNC, an application call), and then resumes on the
  /// same cycle grid as if every cycle had run (Cia402Device "Event-driven
  /// cycles"). Every observable effect keeps its exact time; false runs every
  /// cycle (the reference the equivalence test compares against).
  bool event_driven = true;
};

/// The CiA 301 objects of this device (used when the OD has none yet):
/// device type 0x00020192, the identity and names above, 4 + 4 PDOs.
canopen::od::CommunicationConfig communication_config(const DeviceConfig& config);

}  // namespace emulator
