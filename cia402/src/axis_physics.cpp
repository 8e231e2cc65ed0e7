#include "cia402/axis_physics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include <fmt/format.h>

#include "cia402/robot_config.hpp"
#include "config/config_table.hpp"

namespace cia402 {

namespace {

using config::ConfigTable;

constexpr double kRadPerDeg = std::numbers::pi / 180.0;
constexpr double kMetresPerMicrometre = 1e-6;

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
// values for the technology (SwitchSettings::of_type).
SwitchSettings read_switch(ConfigTable& t) {
  const std::string type = t.choice("type", std::string(to_string(SwitchType::MicroSwitch)),
                                    {to_string(SwitchType::MicroSwitch), to_string(SwitchType::InductiveProximity),
                                     to_string(SwitchType::Optical)});
  SwitchSettings s = SwitchSettings::of_type(switch_type_of(type));
  // 10 mm of differential travel is far beyond any real switch: a typo guard.
  s.hysteresis_um = t.number("hysteresis_um", s.hysteresis_um, 0.0, 10'000.0);
  s.repeatability_um = t.number("repeatability_um", s.repeatability_um, 0.0, 10'000.0);
  s.normally_closed = t.boolean("normally_closed", s.normally_closed);
  s.input_inverted = t.boolean("input_inverted", s.input_inverted);
  return s;
}

void read_encoder(ConfigTable& axis_table, const AxisSettings& s, AxisPhysics& p) {
  auto t = axis_table.table("encoder_model");
  if (!t) return;
  const double cpr = static_cast<double>(s.counts_per_motor_revolution());
  p.encoder.index = t->boolean("index", p.encoder.index);
  const double angle = t->number("index_angle_deg", 0.0, 0.0, 360.0);
  if (angle >= 360.0) t->fail("index_angle_deg", "360 is one turn too far; allowed: 0 to below 360 (motor degrees)");
  p.encoder.index_angle_deg = angle;
  const double width = t->number("index_width_counts", p.encoder.index_width_counts, 0.0, cpr);
  if (width <= 0.0 || width >= cpr) {
    t->fail("index_width_counts",
            fmt::format("{} is out of range; allowed: more than 0, less than {} (one motor revolution)", width, cpr));
  }
  p.encoder.index_width_counts = width;
  t->finish();
}

void read_mechanics(ConfigTable& axis_table, const AxisSettings& s, AxisPhysics& p) {
  auto t = axis_table.table("mechanics");
  if (!t) return;
  p.mechanics.initial_position_deg = t->number("initial_position_deg", 0.0, s.travel_min_deg, s.travel_max_deg);
  p.mechanics.lever_radius_mm = t->number("lever_radius_mm", p.mechanics.lever_radius_mm, 0.1, 10'000.0);
  t->finish();
}

LimitSwitchSettings read_limit(std::optional<ConfigTable>& limits, std::string_view side, double fallback_deg,
                               const AxisSettings& s) {
  LimitSwitchSettings l;
  l.position_deg = fallback_deg;
  if (!limits) return l;
  auto t = limits->table(side);
  if (!t) return l;
  l.present = t->boolean("present", true);
  l.position_deg = t->number("position_deg", fallback_deg, s.travel_min_deg, s.travel_max_deg);
  l.sw = read_switch(*t);
  t->finish();
  return l;
}

void read_limits(ConfigTable& axis_table, const AxisSettings& s, AxisPhysics& p) {
  auto limits = axis_table.table("limits");
  const double inset = std::min(kLimitInsetDeg, (s.travel_max_deg - s.travel_min_deg) / 8.0);
  p.negative_limit = read_limit(limits, "negative", s.travel_min_deg + inset, s);
  p.positive_limit = read_limit(limits, "positive", s.travel_max_deg - inset, s);
  if (limits) {
    if (p.negative_limit.present && p.positive_limit.present &&
        p.negative_limit.position_deg >= p.positive_limit.position_deg) {
      auto positive = limits->table("positive");
      (positive ? *positive : *limits)
          .fail(positive ? "position_deg" : "positive",
                fmt::format("the positive limit switch must lie above the negative one ({} deg)",
                            p.negative_limit.position_deg));
    }
    limits->finish();
  }
}

void read_home_switch(ConfigTable& axis_table, const AxisSettings& s, AxisPhysics& p) {
  // Without the table the defaults still depend on the rest of the axis, so
  // read an empty one.
  static const toml::table kEmpty;
  auto t = axis_table.table("home_switch");
  ConfigTable table = t ? *t : ConfigTable(kEmpty, axis_table.file(), axis_table.path() + ".home_switch");
  HomeSwitchSettings& h = p.home_switch;
  const HomeSwitchGeometry fallback_geometry =
      geometry_of_method(s.homing.method).value_or(HomeSwitchGeometry::Positive);

  h.present = table.boolean("present", true);
  h.sw = read_switch(table);
  const std::string geometry =
      table.choice("geometry", std::string(to_string(fallback_geometry)),
                   {to_string(HomeSwitchGeometry::Positive), to_string(HomeSwitchGeometry::Negative),
                    to_string(HomeSwitchGeometry::Cam)});
  // choice() admitted only the three names.
  h.geometry = parse_home_switch_geometry(geometry).value_or(fallback_geometry);

  // Default edges: the switch *releases* mid-way between two index pulses
  // (docs/HOMING.md "Where the index lies": the optimum d = P/2 for the paper's motion, which
  // homes on the release), i.e. the operating edge sits half an index
  // spacing plus the hysteresis away from an index pulse.
  const double spacing_deg = 360.0 / s.gear_ratio;
  const double index_deg = std::fmod(p.encoder.index_angle_deg / s.gear_ratio, spacing_deg);
  const double away = spacing_deg / 2.0 + p.degrees_of_travel(h.sw.hysteresis_um);

  const double lo = p.negative_limit.present ? p.negative_limit.position_deg : s.travel_min_deg;
  const double hi = p.positive_limit.present ? p.positive_limit.position_deg : s.travel_max_deg;
  const auto inside = [&](std::string_view key, double value) {
    if (value <= lo || value >= hi) {
      table.fail(key, fmt::format("{} deg is out of range; allowed: between the limit switches / travel ends, "
                                  "more than {} and less than {} deg",
                                  value, lo, hi));
    }
    return value;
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
    h.lower_deg = inside("lower_deg", table.number("lower_deg", index_deg - away, s.travel_min_deg, s.travel_max_deg));
    h.upper_deg = inside("upper_deg", table.number("upper_deg", index_deg + away, s.travel_min_deg, s.travel_max_deg));
    if (h.lower_deg >= h.upper_deg) {
      table.fail("upper_deg",
                 fmt::format("the cam's upper edge U must lie above its lower edge L ({} deg)", h.lower_deg));
    }
  } else {
    refuse("lower_deg", "cam");
    refuse("upper_deg", "cam");
    table.ignore("lower_deg");
    table.ignore("upper_deg");
    const double fallback = h.geometry == HomeSwitchGeometry::Positive ? index_deg + away : index_deg - away;
    h.edge_deg = inside("edge_deg", table.number("edge_deg", fallback, s.travel_min_deg, s.travel_max_deg));
  }

  const std::string wiring =
      table.choice("wiring", std::string(to_string(HomeInputWiring::SwitchOnly)),
                   {to_string(HomeInputWiring::SwitchOnly), to_string(HomeInputWiring::SwitchAndIndex)});
  h.wiring = wiring == to_string(HomeInputWiring::SwitchAndIndex) ? HomeInputWiring::SwitchAndIndex
                                                                  : HomeInputWiring::SwitchOnly;
  if (h.wiring == HomeInputWiring::SwitchAndIndex && !p.encoder.index) {
    table.fail("wiring", "\"switch_and_index\" needs the encoder's index pulse; [axis.encoder_model] index is false");
  }
  table.finish();
}

}  // namespace

std::string_view to_string(SwitchType type) {
  switch (type) {
    case SwitchType::MicroSwitch:
      return "micro_switch";
    case SwitchType::InductiveProximity:
      return "inductive_proximity";
    case SwitchType::Optical:
      return "optical";
  }
  return "unknown";
}

SwitchSettings SwitchSettings::of_type(SwitchType type) {
  // Paper, section II: errors from 20 µm (optical) to 200 µm (micro switch),
  // the micro switch with the highest hysteresis, proximity switches between.
  SwitchSettings s;
  s.type = type;
  switch (type) {
    case SwitchType::MicroSwitch:
      s.hysteresis_um = 400.0;
      s.repeatability_um = 200.0;
      break;
    case SwitchType::InductiveProximity:
      s.hysteresis_um = 150.0;
      s.repeatability_um = 80.0;
      break;
    case SwitchType::Optical:
      s.hysteresis_um = 30.0;
      s.repeatability_um = 20.0;
      break;
  }
  return s;
}

std::string_view to_string(HomeInputWiring wiring) {
  switch (wiring) {
    case HomeInputWiring::SwitchOnly:
      return "switch";
    case HomeInputWiring::SwitchAndIndex:
      return "switch_and_index";
  }
  return "unknown";
}

double AxisPhysics::degrees_of_travel(double micrometres) const {
  // The same arithmetic as the emulator's travel_to_rad (metres / lever radius).
  return micrometres * kMetresPerMicrometre / (mechanics.lever_radius_mm / 1000.0) / kRadPerDeg;
}

namespace {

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
        !is_standard_homing_method(static_cast<int>(value->get()))) {
      t.fail(key, fmt::format("{} is not a CiA 402 homing method; allowed: {}",
                              value != nullptr ? std::to_string(value->get()) : std::string("a non-integer"),
                              homing_method_ranges()));
    }
    const auto method = static_cast<std::int8_t>(value->get());
    if (std::find(methods.begin(), methods.end(), method) != methods.end()) {
      t.fail(key, fmt::format("homing method {} is listed twice", value->get()));
    }
    methods.push_back(method);
  }
  return methods;
}

void read_firmware(ConfigTable& axis_table, const AxisSettings& s, AxisPhysics& p) {
  auto t = axis_table.table("firmware");
  if (!t) return;
  constexpr std::int64_t kU32Max = 0xFFFF'FFFF;
  constexpr std::int64_t kI32Max = 0x7FFF'FFFF;
  FirmwareSettings& f = p.firmware;
  const auto integer = [&](std::string_view key, std::int64_t min, std::int64_t max) -> std::optional<std::int64_t> {
    if (!t->contains(key)) return std::nullopt;
    return t->integer(key, 0, min, max);
  };
  const auto u32 = [&](std::string_view key, std::int64_t min) -> std::optional<std::uint32_t> {
    if (const auto v = integer(key, min, kU32Max)) return static_cast<std::uint32_t>(*v);
    return std::nullopt;
  };
  const auto number = [&](std::string_view key, double min, double max) -> std::optional<double> {
    if (!t->contains(key)) return std::nullopt;
    return t->number(key, 0.0, min, max);
  };
  const auto choice = [&](std::string_view key,
                          const std::vector<std::string_view>& allowed) -> std::optional<std::string> {
    if (!t->contains(key)) return std::nullopt;
    return t->choice(key, std::string(allowed.front()), allowed);
  };
  f.cycle_period_us = integer("cycle_period_us", 50, 100'000);
  f.attained_reporting = choice("attained_reporting", {"at_standstill", "at_latch"});
  f.home_offset_convention = choice("home_offset_convention", {"home_reads_offset", "home_reads_negated_offset"});
  f.index_search_distance_counts = integer("index_search_distance_counts", 0, kI32Max);
  f.switch_search_travel_counts = integer("switch_search_travel_counts", 1, kI32Max);
  // At most half the index spacing: a margin beyond it would skip the pulse it is meant to wait for.
  f.index_margin_counts = integer("index_margin_counts", 0, s.counts_per_motor_revolution() / 2);
  f.error_deceleration = number("error_deceleration", 0.0, static_cast<double>(kU32Max));
  if (t->contains("supported_homing_methods")) f.supported_homing_methods = read_methods(*t, "supported_homing_methods");
  f.following_error_window_counts = u32("following_error_window_counts", 1);
  if (const auto v = integer("following_error_time_out_ms", 0, 0xFFFF)) {
    f.following_error_time_out_ms = static_cast<std::uint32_t>(*v);
  }
  f.position_window_counts = u32("position_window_counts", 0);
  f.max_profile_velocity = u32("max_profile_velocity", 1);
  f.profile_velocity = u32("profile_velocity", 1);
  f.profile_acceleration = u32("profile_acceleration", 1);
  f.profile_deceleration = u32("profile_deceleration", 1);
  f.quick_stop_deceleration = u32("quick_stop_deceleration", 1);
  f.coast_deceleration = number("coast_deceleration", 1.0, 1e12);
  f.limit_switch_reaction = choice("limit_switch_reaction", {"stop_and_block", "fault"});
  f.csp_trigger = choice("csp_trigger", {"sync", "control_cycle"});
  f.tpdo3 = choice("tpdo3", {"digital_inputs", "touch_probe_1"});
  t->finish();
}

}  // namespace

AxisPhysics read_axis_physics(ConfigTable& axis_table, const AxisSettings& settings) {
  AxisPhysics p;
  // Order matters: the home switch's defaults depend on the index angle, the
  // lever radius and the limit positions.
  read_encoder(axis_table, settings, p);
  read_mechanics(axis_table, settings, p);
  read_limits(axis_table, settings, p);
  read_home_switch(axis_table, settings, p);
  read_firmware(axis_table, settings, p);
  return p;
}

AxisPhysics default_axis_physics(const AxisSettings& settings) {
  static const toml::table kEmpty;
  ConfigTable table(kEmpty, "(built-in defaults)", fmt::format("axis(node {})", settings.node));
  return read_axis_physics(table, settings);
}

}  // namespace cia402
