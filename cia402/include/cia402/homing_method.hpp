#pragma once
// The CiA 402 homing methods (0x6098; CiA 402 part 2 = IEC 61800-7-201, homing mode) as
// one table of data. Every part of the project that needs to know what a
// method number means derives it from here: the drive emulator's homing
// engine (emulator/homing_method.hpp), the configuration's validation and its
// "allowed: ..." messages, the master's plan (index methods, time-out, the
// touch-probe equivalent of a method) and the PLCopen procedure -> method
// mapping. docs/HOMING.md draws each method as this project implements it.
//
// Words used below (docs/HOMING.md, "Terms"):
//   reference signal   what the method homes on: the home switch, a limit switch, or none
//   edge E             the transition of the reference signal that defines home
//   D0                 direction of the first search while the reference signal is inactive
//   Df                 direction in which E is finally crossed (and the index searched)
//   entering / leaving the final crossing of E goes into the active region / out of it

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace cia402 {

enum class HomingFamily : std::uint8_t {
  LimitSwitch,      ///< 1, 2, 17, 18: the limit switch is the reference
  HalfRangeSwitch,  ///< 3-6, 19-22: a home switch active on one side of its edge
  CamSwitch,        ///< 7-14, 23-30: a home switch active between two edges; limit reversal
  IndexOnly,        ///< 33, 34: the next index pulse
  CurrentPosition,  ///< 35, 37: no motion, the current position is home
};

/// The reference signal of a method (0x60FD bits 0-2), or none (33, 34, 35, 37).
enum class HomingSignal : std::uint8_t { None, NegativeLimit, PositiveLimit, HomeSwitch };

std::string_view to_string(HomingSignal signal);

/// Where a home switch is active, as the method families assume it:
/// positive (active at and above its one edge; 3, 4, 19, 20), negative (at and
/// below; 5, 6, 21, 22), or a cam active between a lower edge L and an upper
/// edge U (7-14, 23-30).
enum class HomeSwitchGeometry : std::uint8_t { Positive, Negative, Cam };

/// "positive", "negative", "cam" (the configuration's and the CLI's words).
std::string_view to_string(HomeSwitchGeometry geometry);
std::optional<HomeSwitchGeometry> parse_home_switch_geometry(std::string_view text);
inline constexpr std::array<HomeSwitchGeometry, 3> kHomeSwitchGeometries = {
    HomeSwitchGeometry::Positive, HomeSwitchGeometry::Negative, HomeSwitchGeometry::Cam};

/// The transition of the reference signal on the final crossing of edge E.
enum class FinalTransition : std::uint8_t {
  Leaving,   ///< active -> inactive (the signal falls)
  Entering,  ///< inactive -> active (the signal rises)
};

/// One row of the method table.
struct HomingMethodInfo {
  std::int8_t number = 0;
  HomingFamily family = HomingFamily::CurrentPosition;
  HomingSignal signal = HomingSignal::None;
  /// The home switch the method assumes (meaningful when signal is HomeSwitch).
  HomeSwitchGeometry geometry = HomeSwitchGeometry::Cam;
  /// D0 (+1 / -1; 0 for 35, 37).
  int initial_direction = 0;
  /// Df (+1 / -1; 0 for 35, 37).
  int final_direction = 0;
  FinalTransition transition = FinalTransition::Leaving;
  /// Home is the first index pulse after E crossed in Df (1-14), or the next
  /// index at all (33, 34).
  bool uses_index = false;

  bool homes_on_home_switch() const { return signal == HomingSignal::HomeSwitch; }
  /// Cam methods search the other way when they reach the limit switch in D0.
  bool may_reverse_at_limit() const { return family == HomingFamily::CamSwitch; }
  /// Whether edge E is the switch becoming active when approached in D0 from
  /// outside (the near edge seen moving D0; false: the far edge, where the
  /// signal falls). Home switch methods only.
  bool edge_rises_in_search_direction() const;
};

/// Every method this project implements, in number order: 1-14, 17-30, 33, 34, 35, 37.
std::span<const HomingMethodInfo> homing_methods();
/// The same, as numbers (the drive's 0x60E3 list).
std::span<const std::int8_t> implemented_homing_methods();

/// The row of `method`, or nothing for 0, the reserved numbers (15, 16, 31,
/// 32, 36) and the manufacturer-specific ones (< 0).
std::optional<HomingMethodInfo> homing_method_info(std::int8_t method);

/// 15, 16, 31, 32, 36 (and nothing else).
bool is_reserved_homing_method(std::int8_t method);

/// A method CiA 402 defines (the table's numbers), or 0 = no method.
bool is_standard_homing_method(int method);

/// The table's numbers as ranges, "1-14, 17-30, 33-35, 37", for "allowed: ..."
/// messages.
std::string homing_method_ranges();

/// The home switch geometry the method assumes, nothing for the methods that
/// do not home on the home switch (limit switch, index only, 35, 37).
std::optional<HomeSwitchGeometry> geometry_of_method(int method);

/// The method that homes on the same edge E as `method` but without the index
/// step: 17-30 for 1-14 (CiA 402 numbers them 16 apart), the method itself
/// for 17-30; nothing for the others (33-37 have no switch).
std::optional<std::int8_t> switch_only_method(std::int8_t method);

}  // namespace cia402
