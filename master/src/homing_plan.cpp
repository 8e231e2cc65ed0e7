#include "master/homing_plan.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <set>
#include <stdexcept>

#include "cia402/homing_method.hpp"
#include "master/failure.hpp"

namespace master {

std::string_view to_string(FailureKind kind) {
  switch (kind) {
    case FailureKind::None:
      return "none";
    case FailureKind::BusError:
      return "bus error";
    case FailureKind::MissingNode:
      return "missing node";
    case FailureKind::WrongDevice:
      return "wrong device";
    case FailureKind::SdoFailed:
      return "SDO failed";
    case FailureKind::StateTimeout:
      return "state time-out";
    case FailureKind::DriveFault:
      return "drive fault";
    case FailureKind::HomingError:
      return "homing error";
    case FailureKind::HomingTimeout:
      return "homing time-out";
    case FailureKind::HomingInterrupted:
      return "homing interrupted";
    case FailureKind::NodeReset:
      return "node reset";
    case FailureKind::NodeLost:
      return "node lost";
    case FailureKind::Halted:
      return "halted";
    case FailureKind::BadArgument:
      return "bad argument";
    case FailureKind::DuplicateNode:
      return "duplicate node-ID";
  }
  return "unknown";
}

std::string Failure::text() const {
  if (hint.empty())
    return message;
  return fmt::format("{}; {}", message, hint);
}

// All three read the profile's method table (cia402/homing_method.hpp).

bool homing_method_may_reverse(std::int8_t method) {
  const auto m = cia402::homing_method_info(method);
  return m && m->may_reverse_at_limit();
}

std::optional<ProbeGeometry> probe_geometry_for_method(std::int8_t method) {
  // The switch + index methods: seen moving D0 the edge E is either where the
  // switch becomes active or where it stops being active; home is the first
  // index after E crossed in Df.
  const auto m = cia402::homing_method_info(method);
  if (!m || !m->homes_on_home_switch() || !m->uses_index)
    return std::nullopt;
  return ProbeGeometry{m->initial_direction, m->edge_rises_in_search_direction(), m->final_direction};
}

bool homing_method_uses_index(std::int8_t method) {
  const auto m = cia402::homing_method_info(method);
  return m && m->uses_index;
}

canopen::Duration homing_timeout(const cia402::AxisSettings& axis, std::int8_t method) {
  if (axis.homing.timeout_s) {
    return std::chrono::duration_cast<canopen::Duration>(
        std::chrono::duration<double>(*axis.homing.timeout_s));
  }
  const auto& h = axis.homing;
  const double travel =
      (axis.travel_max_deg - axis.travel_min_deg) * axis.counts_per_output_degree();
  const double period = axis.counts_per_motor_revolution();
  const double vsw = std::max<double>(h.switch_search_speed, 1.0);
  const double vz = std::max<double>(h.zero_search_speed, 1.0);
  const double a = std::max<double>(h.acceleration, 1.0);
  const double legs = homing_method_may_reverse(method) ? 2.0 : 1.0;
  const double seconds = legs * travel / vsw + 2.0 * period / vz + 6.0 * vsw / a;
  const auto variable = std::chrono::duration<double>(seconds * kHomingTimeoutFactor);
  return std::chrono::duration_cast<canopen::Duration>(variable) + kHomingTimeoutFixed;
}

IndexDistanceVerdict judge_index_distance(std::int64_t distance, std::int64_t index_period,
                                          double margin_fraction) {
  IndexDistanceVerdict v;
  v.distance = distance;
  v.index_period = index_period;
  v.margin =
      static_cast<std::int64_t>(std::llround(margin_fraction * static_cast<double>(index_period)));
  v.fraction_of_period =
      index_period > 0 ? static_cast<double>(distance) / static_cast<double>(index_period) : 0.0;
  v.too_close = index_period > 0 && (distance < v.margin || distance > index_period - v.margin);
  if (v.too_close) {
    const bool near_start = distance < v.margin;
    v.warning = fmt::format(
        "the index pulse lies {} counts {} the home switch edge ({:.1f} % of the index period {}, "
        "margin {} % = {} "
        "counts): a switch repeatability error can move the home by one index period ({} counts); "
        "move the home "
        "switch (or the encoder's index angle) by about half an index period",
        near_start ? distance : index_period - distance,
        near_start ? "after" : "before the next index after", 100.0 * v.fraction_of_period,
        index_period, 100.0 * margin_fraction, v.margin, index_period);
  }
  return v;
}

const cia402::AxisSettings* find_axis(const cia402::RobotSettings& robot,
                                      const std::string& name_or_node) {
  if (const auto* a = robot.axis_by_name(name_or_node))
    return a;
  unsigned node = 0;
  const char* first = name_or_node.data();
  const char* last = first + name_or_node.size();
  const auto [ptr, ec] = std::from_chars(first, last, node);
  if (ec != std::errc{} || ptr != last || node == 0 || node > 127)
    return nullptr;
  return robot.axis_by_node(static_cast<std::uint8_t>(node));
}

namespace {

std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::string current;
  for (const char c : text) {
    if (c == separator) {
      parts.push_back(current);
      current.clear();
    } else if (c != ' ') {
      current.push_back(c);
    }
  }
  parts.push_back(current);
  return parts;
}

std::string axis_names(const cia402::RobotSettings& robot) {
  std::string names;
  for (const auto& a : robot.axes) {
    if (!names.empty())
      names += ", ";
    names += fmt::format("{} (node {})", a.name, a.node);
  }
  return names;
}

}  // namespace

std::vector<std::vector<std::uint8_t>> home_groups(const cia402::RobotSettings& robot,
                                                   const std::optional<std::string>& order) {
  std::vector<std::vector<std::uint8_t>> groups;
  std::set<std::uint8_t> seen;
  const auto add = [&](const std::string& name, std::vector<std::uint8_t>& group) {
    const auto* axis = find_axis(robot, name);
    if (axis == nullptr) {
      throw std::invalid_argument(
          fmt::format("--order: \"{}\" is not an axis of {}; the axes are {}", name, robot.source,
                      axis_names(robot)));
    }
    if (!seen.insert(axis->node).second) {
      throw std::invalid_argument(
          fmt::format("--order: axis {} (node {}) is named twice", axis->name, axis->node));
    }
    group.push_back(axis->node);
  };
  if (order) {
    for (const auto& g : split(*order, ',')) {
      std::vector<std::uint8_t> group;
      for (const auto& name : split(g, '+')) {
        if (name.empty()) {
          throw std::invalid_argument(
              fmt::format("--order \"{}\": an empty axis name; write the order as \"a+b,x+y+z\" "
                          "(groups separated by commas, axes homed together joined by +)",
                          *order));
        }
        add(name, group);
      }
      groups.push_back(std::move(group));
    }
    return groups;
  }
  if (!robot.home_groups.empty()) {
    for (const auto& g : robot.home_groups) {
      std::vector<std::uint8_t> group;
      for (const auto& name : g)
        add(name, group);
      groups.push_back(std::move(group));
    }
    return groups;
  }
  std::vector<std::uint8_t> all;
  for (const auto& a : robot.axes)
    all.push_back(a.node);
  groups.push_back(std::move(all));
  return groups;
}

}  // namespace master
