#include "cia402/robot_config_reader.hpp"

#include <algorithm>
#include <set>

#include <fmt/format.h>

#include "cia402/axis_physics.hpp"
#include "config/config_table.hpp"

namespace cia402 {

using config::ConfigTable;
using config::parse_config_file;

const AxisSettings* RobotSettings::axis_by_name(std::string_view name) const {
  auto it = std::find_if(axes.begin(), axes.end(), [&](const AxisSettings& a) { return a.name == name; });
  return it == axes.end() ? nullptr : &*it;
}

const AxisSettings* RobotSettings::axis_by_node(std::uint8_t node) const {
  auto it = std::find_if(axes.begin(), axes.end(), [&](const AxisSettings& a) { return a.node == node; });
  return it == axes.end() ? nullptr : &*it;
}

namespace {

constexpr std::array<std::string_view, 5> kDefaultNames = {"x", "y", "z", "a", "b"};

HomingSettings read_homing(ConfigTable& t, HomingSettings h) {
  const auto method = t.integer("method", h.method, -128, 127);
  if (method == 0) {
    // CiA 402 0x6098 = 0: no homing method assigned; the drive could not home.
    t.fail("method", fmt::format("0 is no homing method (CiA 402: none assigned); allowed: {}, "
                                 "or a manufacturer-specific -1..-128",
                                 homing_method_ranges()));
  }
  if (method > 0 && !is_standard_homing_method(static_cast<int>(method))) {
    t.fail("method", fmt::format("{} is a reserved homing method; allowed: {}, or a "
                                 "manufacturer-specific -1..-128",
                                 method, homing_method_ranges()));
  }
  h.method = static_cast<std::int8_t>(method);
  h.switch_search_speed = static_cast<std::uint32_t>(t.integer("speed_switch", h.switch_search_speed, 1, 0xFFFF'FFFF));
  h.zero_search_speed = static_cast<std::uint32_t>(t.integer("speed_zero", h.zero_search_speed, 1, 0xFFFF'FFFF));
  h.acceleration = static_cast<std::uint32_t>(t.integer("acceleration", h.acceleration, 1, 0xFFFF'FFFF));
  if (t.contains("home_offset"))
    h.home_offset = static_cast<std::int32_t>(t.integer("home_offset", 0, INT32_MIN, INT32_MAX));
  h.index_margin_fraction = t.number("index_margin", h.index_margin_fraction, 0.0, 0.5);
  if (t.contains("timeout_s")) h.timeout_s = t.number("timeout_s", 0.0, 0.001, 86400.0);
  t.finish();
  return h;
}

AxisSettings read_axis(ConfigTable& t, std::size_t position) {
  AxisSettings a;
  a.node = static_cast<std::uint8_t>(t.required_integer("node", 1, 127));
  a.name = t.string("name", position < kDefaultNames.size() ? std::string(kDefaultNames[position])
                                                            : fmt::format("axis{}", a.node));
  if (a.name.empty()) t.fail("name", "must not be empty");
  a.encoder_lines = static_cast<std::uint32_t>(t.integer("encoder_lines", a.encoder_lines, 1, 1'000'000));
  a.gear_ratio = t.number("gear_ratio", a.gear_ratio, 0.001, 100'000.0);
  a.travel_min_deg = t.number("travel_min_deg", a.travel_min_deg, -3600.0, 3600.0);
  a.travel_max_deg = t.number("travel_max_deg", a.travel_max_deg, -3600.0, 3600.0);
  if (a.travel_min_deg >= a.travel_max_deg) {
    t.fail("travel_max_deg", fmt::format("must be greater than travel_min_deg ({})", a.travel_min_deg));
  }
  // 0x1018 identity; vendor-ID 0 means "unassigned" in CiA 301 and would not be checked.
  constexpr std::int64_t kU32Max = 0xFFFF'FFFF;
  if (t.contains("vendor_id")) a.vendor_id = static_cast<std::uint32_t>(t.integer("vendor_id", 0, 1, kU32Max));
  if (t.contains("product_code")) {
    a.product_code = static_cast<std::uint32_t>(t.integer("product_code", 0, 1, kU32Max));
  }
  // 0 is what a device without the entry reports: not a value to expect.
  if (t.contains("revision_number")) {
    a.revision_number = static_cast<std::uint32_t>(t.integer("revision_number", 0, 1, kU32Max));
  }
  if (t.contains("serial_number")) {
    a.serial_number = static_cast<std::uint32_t>(t.integer("serial_number", 0, 1, kU32Max));
  }
  if (auto homing = t.table("homing")) a.homing = read_homing(*homing, a.homing);
  // After [axis.homing]: the home switch's default geometry is the method's.
  a.physics = read_axis_physics(t, a);
  t.finish();
  return a;
}

}  // namespace

RobotSettings parse_robot_settings(const toml::table& document, const std::string& source) {
  RobotSettings robot;
  robot.source = source;
  ConfigTable top(document, source, "");
  top.ignore("kinematics");
  top.ignore("study");
  if (auto bus = top.table("bus")) {
    robot.bus_uri = bus->string("uri", "");
    bus->finish();
  }
  auto axes = top.tables("axis");
  if (axes.empty()) top.fail("axis", "at least one [[axis]] table is required");
  std::set<std::uint8_t> nodes;
  std::set<std::string> names;
  for (std::size_t i = 0; i < axes.size(); ++i) {
    AxisSettings a = read_axis(axes[i], i);
    if (!nodes.insert(a.node).second) axes[i].fail("node", fmt::format("node-ID {} is used by two axes", a.node));
    if (!names.insert(a.name).second) axes[i].fail("name", fmt::format("axis name \"{}\" is used twice", a.name));
    robot.axes.push_back(std::move(a));
  }
  if (auto homing = top.table("homing")) {
    if (const auto* groups = homing->raw().get("groups")) {
      homing->ignore("groups");
      const auto* outer = groups->as_array();
      if (outer == nullptr) homing->fail("groups", "must be an array of arrays of axis names, e.g. [[\"a\", \"b\"], [\"x\", \"y\", \"z\"]]");
      std::set<std::string> grouped;
      for (const auto& g : *outer) {
        const auto* inner = g.as_array();
        if (inner == nullptr || inner->empty()) homing->fail("groups", "each group must be a non-empty array of axis names");
        std::vector<std::string> group;
        for (const auto& n : *inner) {
          const auto* s = n.as_string();
          if (s == nullptr || robot.axis_by_name(s->get()) == nullptr) {
            homing->fail("groups", fmt::format("{} is not the name of an axis", n.is_string() ? s->get() : "a non-string"));
          }
          if (!grouped.insert(s->get()).second) homing->fail("groups", fmt::format("axis \"{}\" is in two groups", s->get()));
          group.push_back(s->get());
        }
        robot.home_groups.push_back(std::move(group));
      }
      if (grouped.size() != robot.axes.size()) {
        homing->fail("groups", "every axis must be in exactly one group");
      }
    }
    homing->finish();
  }
  top.finish();
  return robot;
}

RobotSettings load_robot_settings(const std::string& path) {
  return parse_robot_settings(parse_config_file(path), path);
}

RobotSettings default_robot_settings() {
  RobotSettings robot;
  robot.source = "(built-in defaults)";
  for (std::size_t i = 0; i < kDefaultNames.size(); ++i) {
    AxisSettings a;
    a.name = std::string(kDefaultNames[i]);
    a.node = static_cast<std::uint8_t>(i + 1);
    a.physics = default_axis_physics(a);
    robot.axes.push_back(a);
  }
  return robot;
}

}  // namespace cia402
