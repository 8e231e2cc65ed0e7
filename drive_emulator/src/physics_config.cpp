#include "emulator/physics_config.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string_view>

#include <fmt/format.h>

#include "cia402/homing_geometry.hpp"

namespace emulator {

namespace {

using config::ConfigTable;

constexpr double kRadPerDeg = std::numbers::pi / 180.0;
constexpr double kMetresPerMicrometre = 1e-6;

// The configuration's units (cia402/axis_physics.hpp) in the model's SI.
SwitchConfig switch_config(const cia402::SwitchSettings& s) {
  SwitchConfig c;
  c.type = s.type;
  c.characteristics.hysteresis_m = s.hysteresis_um * kMetresPerMicrometre;
  c.characteristics.repeatability_m = s.repeatability_um * kMetresPerMicrometre;
  c.normally_closed = s.normally_closed;
  c.input_inverted = s.input_inverted;
  return c;
}

LimitSwitchConfig limit_config(const cia402::LimitSwitchSettings& l) {
  return LimitSwitchConfig{l.present, l.position_deg * kRadPerDeg, switch_config(l.sw)};
}

template <typename T, typename U>
void apply(const std::optional<U>& configured, T& parameter) {
  if (configured) parameter = static_cast<T>(*configured);
}

// [axis.firmware] as read and checked by cia402::read_axis_physics.
void apply_firmware(const cia402::FirmwareSettings& f, DeviceConfig& d) {
  HomingConfig& h = d.firmware.homing;
  if (f.cycle_period_us) d.firmware.cycle_period = std::chrono::microseconds(*f.cycle_period_us);
  if (f.attained_reporting) {
    h.attained_reporting = *f.attained_reporting == "at_latch" ? AttainedReporting::AtLatch : AttainedReporting::AtStandstill;
  }
  if (f.home_offset_convention) {
    h.offset_convention = *f.home_offset_convention == "home_reads_negated_offset"
                              ? HomeOffsetConvention::HomeReadsNegatedOffset
                              : HomeOffsetConvention::HomeReadsOffset;
  }
  apply(f.index_search_distance_counts, h.index_search_distance);
  apply(f.switch_search_travel_counts, h.switch_search_travel);
  apply(f.index_margin_counts, h.index_margin);
  apply(f.error_deceleration, h.error_deceleration);
  apply(f.supported_homing_methods, h.supported_methods);
  apply(f.following_error_window_counts, d.following_error_window);
  apply(f.following_error_time_out_ms, d.following_error_time_out_ms);
  apply(f.position_window_counts, d.position_window);
  apply(f.max_profile_velocity, d.max_profile_velocity);
  apply(f.profile_velocity, d.profile_velocity);
  apply(f.profile_acceleration, d.profile_acceleration);
  apply(f.profile_deceleration, d.profile_deceleration);
  apply(f.quick_stop_deceleration, d.quick_stop_deceleration);
  apply(f.coast_deceleration, d.coast_deceleration);
  if (f.limit_switch_reaction) {
    d.limit_switch_reaction =
        *f.limit_switch_reaction == "fault" ? LimitSwitchReaction::Fault : LimitSwitchReaction::StopAndBlock;
  }
  if (f.csp_trigger) d.csp_trigger = *f.csp_trigger == "control_cycle" ? CspTrigger::ControlCycle : CspTrigger::Sync;
  if (f.tpdo3) d.pdo.tpdo3 = *f.tpdo3 == "touch_probe_1" ? Tpdo3Content::TouchProbe1 : Tpdo3Content::DigitalInputs;
}

}  // namespace

const DriveSetup* RobotSetup::drive_for(std::uint8_t node) const {
  auto it = std::find_if(drives.begin(), drives.end(), [&](const DriveSetup& d) { return d.settings.node == node; });
  return it == drives.end() ? nullptr : &*it;
}

AxisConfig load_axis_physics(ConfigTable& axis_table, const cia402::AxisSettings& settings) {
  const cia402::AxisPhysics& p = settings.physics;
  AxisConfig c;
  c.encoder.lines_per_revolution = settings.encoder_lines;
  c.gear_ratio = settings.gear_ratio;
  c.hard_stop_negative_rad = settings.travel_min_deg * kRadPerDeg;
  c.hard_stop_positive_rad = settings.travel_max_deg * kRadPerDeg;
  c.encoder.index_present = p.encoder.index;
  c.encoder.index_angle_rad = p.encoder.index_angle_deg * kRadPerDeg;
  c.encoder.index_width_counts = p.encoder.index_width_counts;
  c.initial_position_rad = p.mechanics.initial_position_deg * kRadPerDeg;
  c.lever_radius_m = p.mechanics.lever_radius_mm / 1000.0;
  c.negative_limit = limit_config(p.negative_limit);
  c.positive_limit = limit_config(p.positive_limit);
  c.home.present = p.home_switch.present;
  c.home.geometry = p.home_switch.geometry;
  c.home.edge_rad = p.home_switch.edge_deg * kRadPerDeg;
  c.home.lower_rad = p.home_switch.lower_deg * kRadPerDeg;
  c.home.upper_rad = p.home_switch.upper_deg * kRadPerDeg;
  c.home.sw = switch_config(p.home_switch.sw);
  c.home_input = p.home_switch.wiring;
  if (const std::string problem = validate(c); !problem.empty()) axis_table.fail("mechanics", problem);
  return c;
}

DeviceConfig load_device_config(const cia402::AxisSettings& settings, AxisConfig& physics) {
  DeviceConfig d;
  d.node_id = settings.node;
  // The identity the configuration expects of this axis's drive (bring-up
  // checks what is set); the serial number is the node-ID unless given.
  d.identity.serial_number = settings.serial_number.value_or(settings.node);
  if (settings.vendor_id) d.identity.vendor_id = *settings.vendor_id;
  if (settings.product_code) d.identity.product_code = *settings.product_code;
  if (settings.revision_number) d.identity.revision_number = *settings.revision_number;
  d.hardware_version = fmt::format("emulated axis {}", settings.name);
  d.firmware.homing.index_period = static_cast<std::int64_t>(physics.encoder.counts_per_revolution());
  d.firmware.homing.index_margin = std::llround(settings.homing.index_margin_fraction *
                                                static_cast<double>(d.firmware.homing.index_period));
  // The drive's stored homing parameters are the commissioned ones.
  d.homing_method = settings.homing.method;
  d.homing_switch_speed = settings.homing.switch_search_speed;
  d.homing_zero_speed = settings.homing.zero_search_speed;
  d.homing_acceleration = settings.homing.acceleration;
  d.home_offset = cia402::home_offset_for(settings, settings.homing.method);
  apply_firmware(settings.physics.firmware, d);
  physics.following_error_window_counts = static_cast<double>(d.following_error_window);
  return d;
}

DriveSetup load_drive_setup(ConfigTable& axis_table, const cia402::AxisSettings& settings) {
  DriveSetup setup{settings, load_axis_physics(axis_table, settings), {}};
  setup.device = load_device_config(settings, setup.axis);
  return setup;
}

DriveSetup default_drive_setup(std::uint8_t node) {
  cia402::AxisSettings settings;
  settings.node = node;
  settings.name = fmt::format("axis{}", node);
  settings.physics = cia402::default_axis_physics(settings);
  static const toml::table kEmpty;
  ConfigTable table(kEmpty, "(built-in defaults)", fmt::format("axis(node {})", node));
  return load_drive_setup(table, settings);
}

RobotSetup parse_robot_setup(const toml::table& document, const std::string& source) {
  RobotSetup robot{cia402::parse_robot_settings(document, source), {}};
  ConfigTable top(document, source, "");
  auto axes = top.tables("axis");
  for (std::size_t i = 0; i < axes.size() && i < robot.settings.axes.size(); ++i) {
    robot.drives.push_back(load_drive_setup(axes[i], robot.settings.axes[i]));
  }
  return robot;
}

RobotSetup load_robot_setup(const std::string& path) {
  return parse_robot_setup(config::parse_config_file(path), path);
}

}  // namespace emulator
