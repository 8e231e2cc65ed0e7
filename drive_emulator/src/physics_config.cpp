#include "emulator/physics_config.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string_view>

#include <fmt/format.h>

namespace emulator {

namespace {

using config::ConfigTable;

constexpr double kRadPerDeg = std::numbers::pi / 180.0;
constexpr double kMetresPerMicrometre = 1e-6;
constexpr std::int64_t kU32Max = 0xFFFF'FFFF;

// Default inward distance of a limit switch from its hard stop (output degrees),
// at most an eighth of the travel so that a short axis keeps room for its home switch.
constexpr double kLimitInsetDeg = 5.0;

SwitchType switch_type_of(std::string_view name) {
  if (name == to_string(SwitchType::InductiveProximity)) return SwitchType::InductiveProximity;
  if (name == to_string(SwitchType::Optical)) return SwitchType::Optical;
  return SwitchType::MicroSwitch;
}

// type, hysteresis_um, repeatability_um, normally_closed, input_inverted: the
// keys every switch table shares. The imperfections default to the paper's
// values for the technology (axis_config.hpp, default_characteristics).
SwitchConfig read_switch(ConfigTable& t) {
  const std::string type = t.choice("type", std::string(to_string(SwitchType::MicroSwitch)),
                                    {to_string(SwitchType::MicroSwitch), to_string(SwitchType::InductiveProximity),
                                     to_string(SwitchType::Optical)});
  SwitchConfig s = SwitchConfig::of_type(switch_type_of(type));
  // 10 mm of differential travel is far beyond any real switch: a typo guard.
  s.characteristics.hysteresis_m =
      t.number("hysteresis_um", s.characteristics.hysteresis_m / kMetresPerMicrometre, 0.0, 10'000.0) *
      kMetresPerMicrometre;
  s.characteristics.repeatability_m =
      t.number("repeatability_um", s.characteristics.repeatability_m / kMetresPerMicrometre, 0.0, 10'000.0) *
      kMetresPerMicrometre;
  s.normally_closed = t.boolean("normally_closed", s.normally_closed);
  s.input_inverted = t.boolean("input_inverted", s.input_inverted);
  return s;
}

void read_encoder(ConfigTable& axis_table, AxisConfig& c) {
  auto t = axis_table.table("encoder_model");
  if (!t) return;
  const double cpr = static_cast<double>(c.encoder.counts_per_revolution());
  c.encoder.index_present = t->boolean("index", c.encoder.index_present);
  const double angle = t->number("index_angle_deg", 0.0, 0.0, 360.0);
  if (angle >= 360.0) t->fail("index_angle_deg", "360 is one turn too far; allowed: 0 to below 360 (motor degrees)");
  c.encoder.index_angle_rad = angle * kRadPerDeg;
  const double width = t->number("index_width_counts", c.encoder.index_width_counts, 0.0, cpr);
  if (width <= 0.0 || width >= cpr) {
    t->fail("index_width_counts",
            fmt::format("{} is out of range; allowed: more than 0, less than {} (one motor revolution)", width, cpr));
  }
  c.encoder.index_width_counts = width;
  t->finish();
}

void read_mechanics(ConfigTable& axis_table, const cia402::AxisSettings& s, AxisConfig& c) {
  auto t = axis_table.table("mechanics");
  if (!t) return;
  c.initial_position_rad = t->number("initial_position_deg", 0.0, s.travel_min_deg, s.travel_max_deg) * kRadPerDeg;
  c.lever_radius_m = t->number("lever_radius_mm", c.lever_radius_m * 1000.0, 0.1, 10'000.0) / 1000.0;
  t->finish();
}

LimitSwitchConfig read_limit(std::optional<ConfigTable>& limits, std::string_view side, double fallback_deg,
                             const cia402::AxisSettings& s) {
  LimitSwitchConfig l;
  l.position_rad = fallback_deg * kRadPerDeg;
  if (!limits) return l;
  auto t = limits->table(side);
  if (!t) return l;
  l.present = t->boolean("present", true);
  l.position_rad = t->number("position_deg", fallback_deg, s.travel_min_deg, s.travel_max_deg) * kRadPerDeg;
  l.sw = read_switch(*t);
  t->finish();
  return l;
}

void read_limits(ConfigTable& axis_table, const cia402::AxisSettings& s, AxisConfig& c) {
  auto limits = axis_table.table("limits");
  const double inset = std::min(kLimitInsetDeg, (s.travel_max_deg - s.travel_min_deg) / 8.0);
  c.negative_limit = read_limit(limits, "negative", s.travel_min_deg + inset, s);
  c.positive_limit = read_limit(limits, "positive", s.travel_max_deg - inset, s);
  if (limits) {
    if (c.negative_limit.present && c.positive_limit.present &&
        c.negative_limit.position_rad >= c.positive_limit.position_rad) {
      auto positive = limits->table("positive");
      (positive ? *positive : *limits)
          .fail(positive ? "position_deg" : "positive",
                fmt::format("the positive limit switch must lie above the negative one ({} deg)",
                            c.negative_limit.position_rad / kRadPerDeg));
    }
    limits->finish();
  }
}

void read_home_switch(ConfigTable& axis_table, const cia402::AxisSettings& s, AxisConfig& c) {
  // Without the table the defaults still depend on the rest of the axis, so
  // read an empty one.
  static const toml::table kEmpty;
  auto t = axis_table.table("home_switch");
  ConfigTable table = t ? *t : ConfigTable(kEmpty, axis_table.file(), axis_table.path() + ".home_switch");
  HomeSwitchConfig& h = c.home;
  const HomeSwitchGeometry fallback_geometry =
      geometry_of_method(s.homing.method).value_or(HomeSwitchGeometry::Positive);

  h.present = table.boolean("present", true);
  h.sw = read_switch(table);
  const std::string geometry =
      table.choice("geometry", std::string(to_string(fallback_geometry)),
                   {to_string(HomeSwitchGeometry::Positive), to_string(HomeSwitchGeometry::Negative),
                    to_string(HomeSwitchGeometry::Cam)});
  // choice() admitted only the three names.
  h.geometry = cia402::parse_home_switch_geometry(geometry).value_or(fallback_geometry);

  // Default edges: the switch *releases* mid-way between two index pulses
  // (docs/HOMING.md "Where the index lies": the optimum d = P/2 for the paper's motion, which
  // homes on the release), i.e. the operating edge sits half an index
  // spacing plus the hysteresis away from an index pulse.
  const double spacing_deg = 360.0 / s.gear_ratio;
  const double index_deg = std::fmod(c.encoder.index_angle_rad / kRadPerDeg / s.gear_ratio, spacing_deg);
  const double hysteresis_deg = c.travel_to_rad(h.sw.characteristics.hysteresis_m) / kRadPerDeg;
  const double away = spacing_deg / 2.0 + hysteresis_deg;

  const double lo = c.negative_limit.present ? c.negative_limit.position_rad / kRadPerDeg : s.travel_min_deg;
  const double hi = c.positive_limit.present ? c.positive_limit.position_rad / kRadPerDeg : s.travel_max_deg;
  const auto inside = [&](std::string_view key, double value) {
    if (value <= lo || value >= hi) {
      table.fail(key, fmt::format("{} deg is out of range; allowed: between the limit switches / travel ends, "
                                  "more than {} and less than {} deg",
                                  value, lo, hi));
    }
    return value * kRadPerDeg;
  };
  const auto refuse = [&](std::string_view key, std::string_view applies_to) {
    if (table.contains(key)) {
      table.fail(key, fmt::format("applies to a {} home switch only; this one's geometry is \"{}\"", applies_to,
                                  geometry));
    }
  };

  if (h.geometry == HomeSwitchGeometry::Cam) {
    refuse("edge_deg", "positive or negative");
    table.ignore("edge_deg");
    h.lower_rad = inside("lower_deg", table.number("lower_deg", index_deg - away, s.travel_min_deg, s.travel_max_deg));
    h.upper_rad = inside("upper_deg", table.number("upper_deg", index_deg + away, s.travel_min_deg, s.travel_max_deg));
    if (h.lower_rad >= h.upper_rad) {
      table.fail("upper_deg", fmt::format("the cam's upper edge U must lie above its lower edge L ({} deg)",
                                          h.lower_rad / kRadPerDeg));
    }
  } else {
    refuse("lower_deg", "cam");
    refuse("upper_deg", "cam");
    table.ignore("lower_deg");
    table.ignore("upper_deg");
    const double fallback = h.geometry == HomeSwitchGeometry::Positive ? index_deg + away : index_deg - away;
    h.edge_rad = inside("edge_deg", table.number("edge_deg", fallback, s.travel_min_deg, s.travel_max_deg));
  }

  const std::string wiring =
      table.choice("wiring", std::string(to_string(HomeInputWiring::SwitchOnly)),
                   {to_string(HomeInputWiring::SwitchOnly), to_string(HomeInputWiring::SwitchAndIndex)});
  c.home_input = wiring == to_string(HomeInputWiring::SwitchAndIndex) ? HomeInputWiring::SwitchAndIndex
                                                                      : HomeInputWiring::SwitchOnly;
  if (c.home_input == HomeInputWiring::SwitchAndIndex && !c.encoder.index_present) {
    table.fail("wiring", "\"switch_and_index\" needs the encoder's index pulse; [axis.encoder_model] index is false");
  }
  table.finish();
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
  AxisConfig c;
  c.encoder.lines_per_revolution = settings.encoder_lines;
  c.gear_ratio = settings.gear_ratio;
  c.hard_stop_negative_rad = settings.travel_min_deg * kRadPerDeg;
  c.hard_stop_positive_rad = settings.travel_max_deg * kRadPerDeg;
  // Order matters: the home switch's defaults depend on the index angle, the
  // lever radius and the limit positions.
  read_encoder(axis_table, c);
  read_mechanics(axis_table, settings, c);
  read_limits(axis_table, settings, c);
  read_home_switch(axis_table, settings, c);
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
  d.home_offset = settings.homing.home_offset;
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
