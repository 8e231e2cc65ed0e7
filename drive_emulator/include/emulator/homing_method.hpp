#pragma once
// The CiA 402 homing method table (0x6098), as data: which signal each method
// homes on, where it searches first, and which edge crossing defines home.
// Reference: ../shared/reference/cia402-homing.md, sections 1 and 2.

#include <cstdint>
#include <optional>
#include <span>

#include "emulator/axis_config.hpp"

namespace emulator {

enum class HomingFamily : std::uint8_t {
  LimitSwitch,      ///< 1, 2, 17, 18
  HalfRangeSwitch,  ///< 3-6, 19-22
  CamSwitch,        ///< 7-14, 23-30
  IndexOnly,        ///< 33, 34
  CurrentPosition,  ///< 35, 37
};

/// The reference signal of a method.
enum class HomingSignal : std::uint8_t { None, NegativeLimit, PositiveLimit, HomeSwitch };

/// The transition of the reference signal on the final crossing of edge E.
enum class FinalTransition : std::uint8_t {
  Leaving,   ///< active -> inactive (region R = signal active)
  Entering,  ///< inactive -> active (region R = signal inactive)
};

/// One row of the method table.
struct HomingMethodInfo {
  std::int8_t number = 0;
  HomingFamily family = HomingFamily::CurrentPosition;
  HomingSignal signal = HomingSignal::None;
  /// Geometry of the home switch the method assumes (home switch methods).
  HomeSwitchGeometry geometry = HomeSwitchGeometry::Cam;
  /// D0: direction of the first search when the reference signal is inactive.
  int initial_direction = 0;
  /// Df: direction of the final crossing of E (and of the index search).
  int final_direction = 0;
  FinalTransition transition = FinalTransition::Leaving;
  bool uses_index = false;
};

/// The row for `method`, or nothing for 0, the reserved numbers (15, 16, 31,
/// 32, 36) and the manufacturer-specific ones (< 0).
std::optional<HomingMethodInfo> homing_method_info(std::int8_t method);

/// 15, 16, 31, 32, 36 (and nothing else).
bool is_reserved_homing_method(std::int8_t method);

/// Every method this engine implements: 1-14, 17-30, 33, 34, 35, 37.
std::span<const std::int8_t> implemented_homing_methods();

}  // namespace emulator
