#pragma once
// The project drive's homing error codes, one per cause its homing can fail
// for (docs/HOMING.md, "Homing status bits"). CiA 402 does not standardise
// homing errors; these are manufacturer-specific codes (0xFF00-0xFFFF range of 0x603F / EMCY). The
// drive (emulator/homing_engine.hpp) writes them to 0x603F and sends them as
// EMCY; the master (master/drive_errors.hpp) reads them as words. This is the
// one table both use.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace cia402 {

/// 0x603F error code of a homing error.
enum class HomingError : std::uint16_t {
  None = 0x0000,
  NoHomingMethod = 0xFF01,              ///< start with 0x6098 = 0
  MethodNotSupported = 0xFF02,          ///< reserved, manufacturer-specific or not offered
  InvalidParameters = 0xFF03,           ///< 0x6099:1, 0x6099:2 or 0x609A is 0
  LimitSwitchNotUsedByMethod = 0xFF04,  ///< a limit the method does not use became active
  BothLimitSwitchesActive = 0xFF05,
  SwitchNotFoundAfterReversal = 0xFF06,  ///< far limit reached after a cam search reversal
  SwitchNotFoundWithinTravel = 0xFF07,   ///< search travel exhausted
  IndexNotFound = 0xFF08,                ///< no index within the search distance after E
  FollowingError = 0xFF09,               ///< blocked (end stop) during homing
};

/// Every homing error (without None), in code order.
inline constexpr std::array<HomingError, 9> kHomingErrors = {
    HomingError::NoHomingMethod,          HomingError::MethodNotSupported,
    HomingError::InvalidParameters,       HomingError::LimitSwitchNotUsedByMethod,
    HomingError::BothLimitSwitchesActive, HomingError::SwitchNotFoundAfterReversal,
    HomingError::SwitchNotFoundWithinTravel, HomingError::IndexNotFound,
    HomingError::FollowingError,
};

/// What went wrong, in words ("a limit switch the method does not use became
/// active"); "no error" for None.
std::string_view to_string(HomingError error);

/// The homing error of a 0x603F / EMCY code, if it is one (0xFF01..0xFF09).
std::optional<HomingError> homing_error_of_code(std::uint16_t code);

}  // namespace cia402
