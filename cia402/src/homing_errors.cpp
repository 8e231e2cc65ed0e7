#include "cia402/homing_errors.hpp"

namespace cia402 {

std::string_view to_string(HomingError error) {
  switch (error) {
    case HomingError::None:
      return "no error";
    case HomingError::NoHomingMethod:
      return "started with homing method 0 (0x6098 = 0, no method)";
    case HomingError::MethodNotSupported:
      return "the homing method is not supported by the drive (see 0x60E3)";
    case HomingError::InvalidParameters:
      return "invalid homing parameters (0x6099:1, 0x6099:2 or 0x609A is 0)";
    case HomingError::LimitSwitchNotUsedByMethod:
      return "a limit switch the method does not use became active";
    case HomingError::BothLimitSwitchesActive:
      return "both limit switches are active";
    case HomingError::SwitchNotFoundAfterReversal:
      return "the home switch was not found after the search reversed at a limit";
    case HomingError::SwitchNotFoundWithinTravel:
      return "the home switch was not found within the search travel";
    case HomingError::IndexNotFound:
      return "no index pulse within the search distance after the switch edge";
    case HomingError::FollowingError:
      return "following error, the axis is blocked (end stop?)";
  }
  return "unknown homing error";
}

std::optional<HomingError> homing_error_of_code(std::uint16_t code) {
  for (const HomingError e : kHomingErrors) {
    if (static_cast<std::uint16_t>(e) == code)
      return e;
  }
  return std::nullopt;
}

}  // namespace cia402
