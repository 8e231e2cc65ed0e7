#pragma once
// The robot configuration file (TOML), the part that drive and master agree on:
// which axes exist, their node-IDs and names, the encoder and gearbox that turn
// counts into output degrees, and the homing parameters the master writes to
// 0x6098 / 0x6099 / 0x609A / 0x607C. The emulator reads its physical model (the
// [axis.*] sub-tables listed in kPhysicsTables) from the same [[axis]] tables;
// the kinematics library reads [kinematics]. examples/robot.toml is the paper's
// robot and documents every key. This header is free of toml++ (the master's
// public headers include it).

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cia402/axis_physics.hpp"
#include "cia402/homing_method.hpp"
#include "config/config_error.hpp"

namespace cia402 {

/// The homing parameters of one axis, in drive units (counts at the motor
/// encoder, counts/s, counts/s²), as the master writes them.
struct HomingSettings {
  std::int8_t method = 3;                     ///< 0x6098
  std::uint32_t switch_search_speed = 80'000; ///< 0x6099:1, counts/s (5 motor rev/s)
  std::uint32_t zero_search_speed = 4'000;    ///< 0x6099:2, counts/s (0.25 motor rev/s)
  std::uint32_t acceleration = 400'000;       ///< 0x609A, counts/s²
  /// 0x607C, counts: what the home point reads, when [axis.homing] says so.
  /// Absent: the master writes the nominal home of the method it runs
  /// (cia402::home_offset_for, cia402/homing_geometry.hpp), so that 0x6064
  /// reads the angle from the axis zero after homing.
  std::optional<std::int32_t> home_offset;
  /// Warn when the switch-edge-to-index distance is closer than this fraction
  /// of the index period to either neighbouring index pulse (docs/HOMING.md,
  /// "Where the index lies").
  double index_margin_fraction = 0.1;
  /// Overrides the time-out the master derives from travel and speeds, s.
  std::optional<double> timeout_s;
};

struct AxisSettings {
  std::string name;       ///< GetAbsolutePosition's argument: x, y, z, a, b
  std::uint8_t node = 1;  ///< CANopen node-ID 1..127
  std::uint32_t encoder_lines = 4000;  ///< A/B lines per motor revolution (x4 quadrature)
  double gear_ratio = 100.0;           ///< motor revolutions per output revolution
  /// The axis's travel at the output, degrees (between the hard stops).
  double travel_min_deg = -175.0;
  double travel_max_deg = 175.0;
  HomingSettings homing;
  /// 0x1018:1 vendor-ID and 0x1018:2 product code the drive must report in
  /// bring-up (CiA 301 §7.5.2.24); unset: not checked.
  std::optional<std::uint32_t> vendor_id;
  std::optional<std::uint32_t> product_code;
  /// 0x1018:3 revision number and 0x1018:4 serial number, likewise checked in
  /// bring-up when set. With all four parts the axis has an LSS address
  /// (CiA 305): `ds402-master lss` gives the device found with it this
  /// axis's node-ID. The emulated drive reports what is set here (serial
  /// number: else its node-ID).
  std::optional<std::uint32_t> revision_number;
  std::optional<std::uint32_t> serial_number;
  /// The axis's switches, index and mechanics as configured (cia402/axis_physics.hpp):
  /// the emulator models them, the master takes the nominal switch edges from
  /// them (cia402/homing_geometry.hpp).
  AxisPhysics physics;

  std::uint32_t counts_per_motor_revolution() const { return 4U * encoder_lines; }
  double counts_per_output_degree() const { return counts_per_motor_revolution() * gear_ratio / 360.0; }
  /// Output degrees of a position in counts, relative to the home point's reading 0x607C.
  double degrees_of(std::int64_t counts) const { return static_cast<double>(counts) / counts_per_output_degree(); }
};

struct RobotSettings {
  std::string source;      ///< the file it came from (for messages)
  std::string bus_uri;     ///< [bus] uri; empty: the programs' default
  std::vector<AxisSettings> axes;
  /// [homing] groups: home-all homes each group in turn, the axes of a group together.
  /// Empty: one group of all axes (the paper's F8).
  std::vector<std::vector<std::string>> home_groups;

  const AxisSettings* axis_by_name(std::string_view name) const;
  const AxisSettings* axis_by_node(std::uint8_t node) const;
};

/// The sub-tables of an [[axis]] that describe the emulated drive. This reader
/// reads them all into AxisSettings::physics (cia402/axis_physics.hpp); only
/// the emulator acts on [axis.firmware].
inline constexpr std::array<std::string_view, 5> kPhysicsTables = {"encoder_model", "home_switch", "limits",
                                                                   "mechanics", "firmware"};

/// Reads a robot configuration file. Throws config::ConfigError naming file,
/// line, key, and the allowed range; refuses unknown keys, duplicate node-IDs
/// and names. (A reader that holds the parsed document already:
/// cia402/robot_config_reader.hpp.)
RobotSettings load_robot_settings(const std::string& path);

/// The five axes of the paper's robot with every default (what examples/robot.toml holds).
RobotSettings default_robot_settings();

}  // namespace cia402
