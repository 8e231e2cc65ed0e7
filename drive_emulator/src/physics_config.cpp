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
constexpr std::int64_t kU32Max = 0xFFFF'FFFF;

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

std::vector<std::int8_t> read_methods(ConfigTable& t, std::string_view key) {
  std::vector<std::int8_t> methods;
  const toml::node* node = t.raw().get(key);
  t.ignore(key);
  if (node == nullptr) return methods;
  const auto* array = node->as_array();
  if (array == nullptr || array->empty()) {
    t.fail(key, "must be a non-empty array of homing methods, e.g. [3, 5, 19, 21, 35, 37]");
  }
  for (const auto& element : *array) {
    const auto* value = element.as_integer();
    if (value == nullptr || value->get() < 1 || value->get() > 127 ||
        !cia402::is_standard_homing_method(static_cast<int>(value->get()))) {
      t.fail(key, fmt::format("{} is not a CiA 402 homing method; allowed: {}",
                              value != nullptr ? std::to_string(value->get()) : std::string("a non-integer"),
                              cia402::homing_method_ranges()));
    }
    const auto method = static_cast<std::int8_t>(value->get());
    if (std::find(methods.begin(), methods.end(), method) != methods.end()) {
      t.fail(key, fmt::format("homing method {} is listed twice", value->get()));
    }
    methods.push_back(method);
  }
  return methods;
}

template <typename T>
T unsigned_parameter(ConfigTable& t, std::string_view key, T fallback, std::int64_t min, std::int64_t max) {
  return static_cast<T>(t.integer(key, static_cast<std::int64_t>(fallback), min, max));
}

void read_firmware(ConfigTable& t, DeviceConfig& d) {
  HomingConfig& h = d.firmware.homing;
  const std::int64_t cycle_us = t.integer("cycle_period_us", 1000, 50, 100'000);
  d.firmware.cycle_period = std::chrono::microseconds(cycle_us);

  const std::string attained = t.choice("attained_reporting", "at_standstill", {"at_standstill", "at_latch"});
  h.attained_reporting = attained == "at_latch" ? AttainedReporting::AtLatch : AttainedReporting::AtStandstill;
  const std::string convention = t.choice("home_offset_convention", "home_reads_offset",
                                          {"home_reads_offset", "home_reads_negated_offset"});
  h.offset_convention = convention == "home_reads_negated_offset" ? HomeOffsetConvention::HomeReadsNegatedOffset
                                                                  : HomeOffsetConvention::HomeReadsOffset;
  h.index_search_distance = t.integer("index_search_distance_counts", 0, 0, 0x7FFF'FFFF);
  h.switch_search_travel = t.integer("switch_search_travel_counts", h.switch_search_travel, 1, 0x7FFF'FFFF);
  h.index_margin = t.integer("index_margin_counts", h.index_margin, 0, h.index_period / 2);
  h.error_deceleration = t.number("error_deceleration", 0.0, 0.0, static_cast<double>(kU32Max));
  h.supported_methods = read_methods(t, "supported_homing_methods");

  d.following_error_window = unsigned_parameter(t, "following_error_window_counts", d.following_error_window, 1, kU32Max);
  d.following_error_time_out_ms =
      unsigned_parameter(t, "following_error_time_out_ms", d.following_error_time_out_ms, 0, 0xFFFF);
  d.position_window = unsigned_parameter(t, "position_window_counts", d.position_window, 0, kU32Max);
  d.max_profile_velocity = unsigned_parameter(t, "max_profile_velocity", d.max_profile_velocity, 1, kU32Max);
  d.profile_velocity = unsigned_parameter(t, "profile_velocity", d.profile_velocity, 1, kU32Max);
  d.profile_acceleration = unsigned_parameter(t, "profile_acceleration", d.profile_acceleration, 1, kU32Max);
  d.profile_deceleration = unsigned_parameter(t, "profile_deceleration", d.profile_deceleration, 1, kU32Max);
  d.quick_stop_deceleration =
      unsigned_parameter(t, "quick_stop_deceleration", d.quick_stop_deceleration, 1, kU32Max);
  d.coast_deceleration = t.number("coast_deceleration", d.coast_deceleration, 1.0, 1e12);

  const std::string limit = t.choice("limit_switch_reaction", "stop_and_block", {"stop_and_block", "fault"});
  d.limit_switch_reaction = limit == "fault" ? LimitSwitchReaction::Fault : LimitSwitchReaction::StopAndBlock;
  const std::string csp = t.choice("csp_trigger", "sync", {"sync", "control_cycle"});
  d.csp_trigger = csp == "control_cycle" ? CspTrigger::ControlCycle : CspTrigger::Sync;
  const std::string tpdo3 = t.choice("tpdo3", "digital_inputs", {"digital_inputs", "touch_probe_1"});
  d.pdo.tpdo3 = tpdo3 == "touch_probe_1" ? Tpdo3Content::TouchProbe1 : Tpdo3Content::DigitalInputs;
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

DeviceConfig load_device_config(ConfigTable& axis_table, const cia402::AxisSettings& settings, AxisConfig& physics) {
  DeviceConfig d;
  d.node_id = settings.node;
  d.identity.serial_number = settings.node;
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
  if (auto t = axis_table.table("firmware")) {
    read_firmware(*t, d);
    t->finish();
  }
  physics.following_error_window_counts = static_cast<double>(d.following_error_window);
  return d;
}

DriveSetup load_drive_setup(ConfigTable& axis_table, const cia402::AxisSettings& settings) {
  DriveSetup setup{settings, load_axis_physics(axis_table, settings), {}};
  setup.device = load_device_config(axis_table, settings, setup.axis);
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
