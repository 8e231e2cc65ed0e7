#pragma once
// The arithmetic of homing that needs no bus: the time-out a homing may take,
// the verdict on the switch-edge-to-index distance, and the order of home-all.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "canopen/time.hpp"
#include "cia402/robot_config.hpp"

namespace master {

/// The time-out of one homing of `axis` with `method`:
///
///   legs x travel / Vsw  +  2 P / Vz  +  ramps x Vsw / A  +  kHomingTimeoutFixed,  then x
///   kHomingTimeoutFactor
///
/// travel = the axis's whole travel in counts (travel_max_deg - travel_min_deg
/// at the output), P = one index period (counts per motor revolution), Vsw, Vz, A
/// = 0x6099:1, 0x6099:2, 0x609A. legs = 2 for the methods that may run to a limit
/// and reverse (7-14, 23-30: cam switch with limit reversal) and 1 otherwise;
/// ramps = 6 (each leg and each reversal accelerates and brakes). The fixed
/// part covers the master's own steps (SDO, PDO latency). A homing time-out in
/// the configuration (homing.timeout_s) replaces all of this.
canopen::Duration homing_timeout(const cia402::AxisSettings& axis, std::int8_t method);

inline constexpr double kHomingTimeoutFactor = 1.25;
inline constexpr canopen::Duration kHomingTimeoutFixed = std::chrono::seconds(2);

/// The touch-probe homing (Master::home_by_touch_probe) that homes where CiA
/// 402 method `method` does, for the switch + index methods 3-14: the search
/// direction, the edge and Df of the method's row (cia402/homing_method.hpp).
/// Cam methods 7-14 search only in D0: the master does not reverse at a limit.
/// nullopt for every other method.
struct ProbeGeometry {
  int direction = +1;
  bool switch_rising_edge = true;
  int final_direction = +1;
};
std::optional<ProbeGeometry> probe_geometry_for_method(std::int8_t method);

/// Whether `method` may run to a limit switch and search back (cam switch methods 7-14, 23-30).
bool homing_method_may_reverse(std::int8_t method);
/// Whether `method` homes on an index pulse (1-14, 33, 34).
bool homing_method_uses_index(std::int8_t method);

/// The switch-edge-to-index distance d of a switch + index homing (0x2000:1)
/// judged against the index period P and the margin m = fraction x P
/// (docs/HOMING.md, "Where the index lies"): too close when d < m or d > P - m, where one more or
/// one less switch repeatability error lands the home one index period away.
struct IndexDistanceVerdict {
  std::int64_t distance = 0;      ///< d, counts
  std::int64_t index_period = 0;  ///< P, counts
  std::int64_t margin = 0;        ///< m, counts
  double fraction_of_period = 0;  ///< d / P
  bool too_close = false;
  std::string warning;  ///< empty unless too_close: says how close and what to do
};
IndexDistanceVerdict judge_index_distance(std::int64_t distance, std::int64_t index_period,
                                          double margin_fraction);

/// The groups of home-all, as node-IDs, in order. `order` (the --order option:
/// axis names or node numbers; groups in order separated by ',', the axes of a
/// group, homed together, joined by '+': "a+b,x+y+z"; "x,y,z" homes one axis
/// after the other) wins over the configuration's home_groups; with neither, one
/// group of every axis (the paper's F8). Throws std::invalid_argument naming
/// an unknown or repeated axis.
std::vector<std::vector<std::uint8_t>> home_groups(const cia402::RobotSettings& robot,
                                                   const std::optional<std::string>& order);

/// An axis by name ("x") or node-ID ("3"); nullptr if none.
const cia402::AxisSettings* find_axis(const cia402::RobotSettings& robot,
                                      const std::string& name_or_node);

}  // namespace master
