#pragma once
// The emulator's part of the robot configuration file: the physics of each
// [[axis]] (cia402::kPhysicsTables), turned into an AxisConfig (the physical
// model, SI) and a DeviceConfig (the drive's firmware and CiA 402 parameters).
//
//   [axis.encoder_model]    index pulse: present, motor angle, width
//   [axis.mechanics]        power-on position, switch lever radius
//   [axis.home_switch]      technology, geometry and edges, imperfections, wiring
//   [axis.limits.negative]  limit switches: position, technology, imperfections
//   [axis.limits.positive]
//   [axis.firmware]         control cycle, homing engine choices, 0x6065.. defaults
//
// The first five are read by the shared reader (cia402/axis_physics.hpp, in
// the file's units, into cia402::AxisSettings::physics), because the master
// needs the nominal switch edges too; [axis.firmware] is read here.
//
// Every key is optional; an absent key (or table) takes the paper's default
// (docs/ARCHITECTURE.md, "The physical model"). Angles are output-shaft degrees (`_deg`),
// switch imperfections micrometres at the actuator (`_um`), drive quantities
// in drive units (counts, counts/s, counts/s²). examples/robot.toml documents
// every key with its unit, range and source in the paper.
//
// Shared keys come from the [[axis]] table itself (cia402::AxisSettings): the
// encoder's lines and the gear ratio, the travel between the hard stops, and
// [axis.homing], whose values are also the drive's stored defaults of 0x6098,
// 0x6099, 0x609A and 0x607C (the drive was commissioned with them: 0x607C is
// cia402::home_offset_for the configured method; a master writes them anyway).
//
// Errors: config::ConfigError naming the file, line, dotted key and the
// allowed range; unknown keys in a physics table are errors too (each table's
// finish() is called), so a typo never falls back to a default silently.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "config/config_table.hpp"
#include "cia402/robot_config_reader.hpp"
#include "emulator/axis_config.hpp"
#include "emulator/device_config.hpp"

namespace emulator {

/// One emulated drive: what master and drive agree on, the physics, the device.
struct DriveSetup {
  cia402::AxisSettings settings;
  AxisConfig axis;
  DeviceConfig device;
};

/// The whole file: the shared settings and one DriveSetup per [[axis]], in order.
struct RobotSetup {
  cia402::RobotSettings settings;
  std::vector<DriveSetup> drives;

  /// The drive of `node`, or nullptr.
  const DriveSetup* drive_for(std::uint8_t node) const;
};

/// The physical model of one axis from `settings.physics` ([axis.encoder_model],
/// [axis.mechanics], [axis.home_switch], [axis.limits], read by the shared
/// reader cia402::read_axis_physics) and `settings`'s encoder, gear ratio and
/// travel, in SI. The result passes `validate()`, else config::ConfigError at
/// `axis_table`'s "mechanics"; the hard stops are the travel ends.
AxisConfig load_axis_physics(config::ConfigTable& axis_table, const cia402::AxisSettings& settings);

/// The device's configuration: node-ID, identity (serial number = node-ID),
/// the homing engine's index period (from the encoder), the drive's stored
/// homing parameters from `settings.homing`, and [axis.firmware]
/// (`settings.physics.firmware`, read and checked with the other physics
/// tables) over the parameter defaults. Also sets
/// `physics.following_error_window_counts` to 0x6065's value, so the axis
/// model's blocked detection (used by homing) and the device's following
/// error supervision use one window.
DeviceConfig load_device_config(const cia402::AxisSettings& settings, AxisConfig& physics);

/// Both of the above.
DriveSetup load_drive_setup(config::ConfigTable& axis_table, const cia402::AxisSettings& settings);

/// The drive a node gets when the file does not list it: what an [[axis]]
/// with only `node = N` gives (name "axisN").
DriveSetup default_drive_setup(std::uint8_t node);

/// Reads a whole robot configuration file (cia402::load_robot_settings plus
/// the physics of every axis). Throws config::ConfigError.
RobotSetup load_robot_setup(const std::string& path);
RobotSetup parse_robot_setup(const toml::table& document, const std::string& source);

/// The home switch geometry a method assumes: the profile's table
/// (cia402::geometry_of_method), used here for the home switch's default.
using cia402::geometry_of_method;

}  // namespace emulator
