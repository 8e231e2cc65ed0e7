#pragma once
// The error codes a CiA 402 servo drive writes to 0x603F (error code) and
// sends in its EMCY frames (CiA 402 part 2, IEC 61800-7-201, annex "error
// codes"), with their names. The drive emulator raises some of them, the
// master names every one it receives (master/drive_errors.hpp). The
// manufacturer-specific homing errors 0xFF01..0xFF09 are in
// cia402/homing_errors.hpp.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace cia402 {

/// 0x603F / EMCY error codes of a servo drive.
enum class DeviceErrorCode : std::uint16_t {
  NoError = 0x0000,
  ContinuousOverCurrent = 0x2310,
  ShortCircuitOrEarthLeakage = 0x2320,
  MainsOverVoltage = 0x3110,
  MainsUnderVoltage = 0x3120,
  DcLinkOverVoltage = 0x3210,
  DcLinkUnderVoltage = 0x3220,
  ExcessTemperatureDevice = 0x4210,
  ExcessTemperatureDrive = 0x4310,
  SupplyVoltageLow = 0x5112,
  DataStorageFailure = 0x5530,
  SoftwareReset = 0x6010,
  ParameterError = 0x6320,
  MotorBlocked = 0x7121,
  SensorError = 0x7300,
  IncrementalSensor1Fault = 0x7305,  ///< raised by the emulator: the encoder's index check failed
  CommunicationError = 0x7500,
  CanOverrun = 0x8110,
  LifeGuardOrHeartbeatError = 0x8130,
  VelocitySpeedControllerError = 0x8400,
  FollowingError = 0x8611,  ///< raised by the emulator: |0x60F4| > 0x6065 for longer than 0x6066
  ReferenceLimit = 0x8612,  ///< raised by the emulator: a limit switch reached (limit reaction "fault")
  HomingError = 0x8613,
  DeviceSpecific = 0xFF00,
};

constexpr std::uint16_t code(DeviceErrorCode e) { return static_cast<std::uint16_t>(e); }

struct NamedDeviceError {
  DeviceErrorCode code;
  std::string_view name;
};

/// Every code above with its name, in code order.
inline constexpr std::array<NamedDeviceError, 24> kDeviceErrors = {{
    {DeviceErrorCode::NoError, "no error"},
    {DeviceErrorCode::ContinuousOverCurrent, "continuous over-current"},
    {DeviceErrorCode::ShortCircuitOrEarthLeakage, "short circuit or earth leakage"},
    {DeviceErrorCode::MainsOverVoltage, "mains over-voltage"},
    {DeviceErrorCode::MainsUnderVoltage, "mains under-voltage"},
    {DeviceErrorCode::DcLinkOverVoltage, "DC link over-voltage"},
    {DeviceErrorCode::DcLinkUnderVoltage, "DC link under-voltage"},
    {DeviceErrorCode::ExcessTemperatureDevice, "excess temperature device"},
    {DeviceErrorCode::ExcessTemperatureDrive, "excess temperature drive"},
    {DeviceErrorCode::SupplyVoltageLow, "supply voltage low"},
    {DeviceErrorCode::DataStorageFailure, "EEPROM / data storage failure"},
    {DeviceErrorCode::SoftwareReset, "software reset (watchdog)"},
    {DeviceErrorCode::ParameterError, "parameter error"},
    {DeviceErrorCode::MotorBlocked, "motor blocked"},
    {DeviceErrorCode::SensorError, "sensor error"},
    {DeviceErrorCode::IncrementalSensor1Fault, "incremental sensor 1 fault (encoder)"},
    {DeviceErrorCode::CommunicationError, "communication error"},
    {DeviceErrorCode::CanOverrun, "CAN overrun (objects lost)"},
    {DeviceErrorCode::LifeGuardOrHeartbeatError, "life guard error or heartbeat error"},
    {DeviceErrorCode::VelocitySpeedControllerError, "velocity speed controller error"},
    {DeviceErrorCode::FollowingError, "following error (|0x60F4| above 0x6065 for longer than 0x6066)"},
    {DeviceErrorCode::ReferenceLimit, "reference limit (a limit switch was reached)"},
    {DeviceErrorCode::HomingError, "homing error"},
    {DeviceErrorCode::DeviceSpecific, "device specific"},
}};

/// The name of a code of the table, if it is one.
constexpr std::optional<std::string_view> device_error_name(std::uint16_t value) {
  for (const auto& e : kDeviceErrors) {
    if (code(e.code) == value) return e.name;
  }
  return std::nullopt;
}

}  // namespace cia402
