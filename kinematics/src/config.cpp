#include "kinematics/config.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include "config/config_table.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace kinematics {

namespace {

constexpr double kMaxLength = 1e5;  // any robot's links, in inches or millimetres
constexpr double kMaxAngleDeg = 360.0;

// Collects errors with their places in the file; one object per parse.
class SectionParser {
 public:
  explicit SectionParser(std::string file) : file_(std::move(file)) {}

  void error(const toml::source_region& where, std::string key, std::string message) {
    errors_.emplace_back(file_, where.begin.line, std::move(key), std::move(message), where.begin.column);
  }

  // Unknown keys are typos more often than not: name them with the allowed ones.
  template <std::size_t N>
  void reject_unknown(const toml::table& table, const std::string& path,
                      const std::array<std::string_view, N>& allowed) {
    for (const auto& [key, node] : table) {
      const std::string_view name = key.str();
      if (std::find(allowed.begin(), allowed.end(), name) == allowed.end()) {
        error(key.source(), path + "." + std::string(name),
              fmt::format("unknown key; allowed keys here: {}", fmt::join(allowed, ", ")));
      }
    }
  }

  // A number in [lo, hi]; nullopt (and an error if required) when missing or bad.
  std::optional<double> number(const toml::table& table, const toml::source_region& table_place,
                               const std::string& path, std::string_view key, double lo, double hi,
                               bool required) {
    const std::string full = path + "." + std::string(key);
    const toml::node* node = table.get(key);
    if (node == nullptr) {
      if (required) {
        error(table_place, full, fmt::format("missing; give a number in [{}, {}]", lo, hi));
      }
      return std::nullopt;
    }
    double value = 0.0;
    if (const auto* f = node->as_floating_point()) {
      value = f->get();
    } else if (const auto* i = node->as_integer()) {
      value = static_cast<double>(i->get());
    } else {
      error(node->source(), full,
            fmt::format("must be a number in [{}, {}], not a {}", lo, hi, type_name(*node)));
      return std::nullopt;
    }
    if (!std::isfinite(value) || value < lo || value > hi) {
      error(node->source(), full,
            fmt::format("{} is out of range; allowed [{}, {}]", value, lo, hi));
      return std::nullopt;
    }
    return value;
  }

  std::optional<std::int64_t> integer(const toml::table& table, const std::string& path,
                                      std::string_view key, std::int64_t lo, std::int64_t hi) {
    const std::string full = path + "." + std::string(key);
    const toml::node* node = table.get(key);
    if (node == nullptr) {
      return std::nullopt;
    }
    const auto* i = node->as_integer();
    if (i == nullptr) {
      error(node->source(), full,
            fmt::format("must be an integer in [{}, {}], not a {}", lo, hi, type_name(*node)));
      return std::nullopt;
    }
    if (i->get() < lo || i->get() > hi) {
      error(node->source(), full,
            fmt::format("{} is out of range; allowed [{}, {}]", i->get(), lo, hi));
      return std::nullopt;
    }
    return i->get();
  }

  std::optional<std::string> string(const toml::table& table, const std::string& path,
                                    std::string_view key) {
    const toml::node* node = table.get(key);
    if (node == nullptr) {
      return std::nullopt;
    }
    if (const auto* s = node->as_string()) {
      return s->get();
    }
    error(node->source(), path + "." + std::string(key),
          fmt::format("must be a string, not a {}", type_name(*node)));
    return std::nullopt;
  }

  std::optional<bool> boolean(const toml::table& table, const std::string& path,
                              std::string_view key) {
    const toml::node* node = table.get(key);
    if (node == nullptr) {
      return std::nullopt;
    }
    if (const auto* b = node->as_boolean()) {
      return b->get();
    }
    error(node->source(), path + "." + std::string(key),
          fmt::format("must be true or false, not a {}", type_name(*node)));
    return std::nullopt;
  }

  static std::string_view type_name(const toml::node& node) {
    switch (node.type()) {
      case toml::node_type::string:
        return "string";
      case toml::node_type::integer:
        return "integer";
      case toml::node_type::floating_point:
        return "floating-point number";
      case toml::node_type::boolean:
        return "boolean";
      case toml::node_type::table:
        return "table";
      case toml::node_type::array:
        return "array";
      default:
        return "date/time";
    }
  }

  std::vector<ConfigError> take_errors() { return std::move(errors_); }
  [[nodiscard]] std::size_t error_count() const { return errors_.size(); }

 private:
  std::string file_;
  std::vector<ConfigError> errors_;
};

constexpr std::array<std::string_view, 4> kSectionKeys = {"name", "unit", "joint", "ik"};
constexpr std::array<std::string_view, 8> kJointKeys = {
    "name", "a", "alpha_deg", "d", "theta_offset_deg", "min_deg", "max_deg", "comment"};
constexpr std::array<std::string_view, 6> kIkKeys = {
    "alpha", "tolerance", "max_iterations", "damping", "max_step_rad", "restart_facing_target"};

void parse_joints(SectionParser& parser, const toml::table& section,
                  const toml::source_region& section_place, Robot& robot,
                  std::array<const toml::table*, kJointCount>& tables) {
  const toml::node* node = section.get("joint");
  const std::string path = "kinematics.joint";
  if (node == nullptr) {
    parser.error(section_place, path,
                 fmt::format("missing; give {} [[kinematics.joint]] tables (DH rows, base to tool)",
                             kJointCount));
    return;
  }
  const toml::array* joints = node->as_array();
  if (joints == nullptr || !joints->is_array_of_tables()) {
    parser.error(node->source(), path,
                 "must be an array of tables: write each joint as [[kinematics.joint]]");
    return;
  }
  if (joints->size() != static_cast<std::size_t>(kJointCount)) {
    parser.error(
        node->source(), path,
        fmt::format(
            "{} joints given; this arm has exactly {} (base yaw, shoulder, elbow, wrist pitch, "
            "wrist roll)",
            joints->size(), kJointCount));
    return;
  }
  for (std::size_t i = 0; i < joints->size(); ++i) {
    const toml::table& joint = *joints->get(i)->as_table();
    const std::string joint_path = fmt::format("{}[{}]", path, i + 1);
    tables[i] = &joint;
    parser.reject_unknown(joint, joint_path, kJointKeys);
    parser.string(joint, joint_path, "name");
    parser.string(joint, joint_path, "comment");
    DhParameters& row = robot.dh[i];
    const auto a =
        parser.number(joint, joint.source(), joint_path, "a", -kMaxLength, kMaxLength, true);
    const auto alpha = parser.number(joint, joint.source(), joint_path, "alpha_deg", -kMaxAngleDeg,
                                     kMaxAngleDeg, true);
    const auto d =
        parser.number(joint, joint.source(), joint_path, "d", -kMaxLength, kMaxLength, true);
    const auto offset = parser.number(joint, joint.source(), joint_path, "theta_offset_deg",
                                      -kMaxAngleDeg, kMaxAngleDeg, false);
    row.a = a.value_or(0.0);
    row.alpha = radians(alpha.value_or(0.0));
    row.d = d.value_or(0.0);
    row.theta_offset = radians(offset.value_or(0.0));

    const auto lower = parser.number(joint, joint.source(), joint_path, "min_deg", -kMaxAngleDeg,
                                     kMaxAngleDeg, false);
    const auto upper = parser.number(joint, joint.source(), joint_path, "max_deg", -kMaxAngleDeg,
                                     kMaxAngleDeg, false);
    JointLimits& limit = robot.limits[i];
    limit.lower = radians(lower.value_or(-180.0));
    limit.upper = radians(upper.value_or(180.0));
    if (limit.lower >= limit.upper) {
      const toml::node* at =
          joint.get("min_deg") != nullptr ? joint.get("min_deg") : joint.get("max_deg");
      parser.error(at != nullptr ? at->source() : joint.source(), joint_path + ".min_deg",
                   fmt::format("min_deg {} must be below max_deg {}", degrees(limit.lower),
                               degrees(limit.upper)));
    }
  }
}

void check_structure(SectionParser& parser,
                     const std::array<const toml::table*, kJointCount>& tables, Robot& robot) {
  const GeometryFromDh found = geometry_from_dh(robot.dh);
  if (found.geometry) {
    robot.geometry = *found.geometry;
    return;
  }
  const DhMismatch& m = *found.mismatch;
  const bool angle = m.parameter == "alpha" || m.parameter == "theta_offset";
  const std::string key = angle ? m.parameter + "_deg" : m.parameter;
  const auto index = static_cast<std::size_t>(m.joint - 1);
  const toml::table* joint = tables[index];
  const toml::node* node = joint != nullptr ? joint->get(key) : nullptr;
  parser.error(
      node != nullptr ? node->source()
                      : (joint != nullptr ? joint->source() : toml::source_region{}),
      fmt::format("kinematics.joint[{}].{}", m.joint, key),
      fmt::format(
          "{} does not fit this arm; allowed: {} (equation (3) and the closed-form IK need the "
          "paper's joint structure, see examples/robot.toml)",
          angle ? degrees(m.value) : m.value, m.expected));
}

void parse_ik(SectionParser& parser, const toml::table& section, Robot& robot) {
  const toml::node* node = section.get("ik");
  if (node == nullptr) {
    return;
  }
  const toml::table* ik = node->as_table();
  const std::string path = "kinematics.ik";
  if (ik == nullptr) {
    parser.error(node->source(), path, "must be a table: write [kinematics.ik]");
    return;
  }
  parser.reject_unknown(*ik, path, kIkKeys);
  IkSettings& s = robot.ik;
  if (const auto alpha = parser.number(*ik, ik->source(), path, "alpha", 0.0, 1.0, false)) {
    if (*alpha <= 0.0) {
      parser.error(ik->get("alpha")->source(), path + ".alpha",
                   "0 is out of range; allowed (0, 1]");
    }
    s.alpha = *alpha;
  }
  if (const auto tolerance =
          parser.number(*ik, ik->source(), path, "tolerance", 0.0, 1e-3, false)) {
    if (*tolerance <= 0.0) {
      parser.error(ik->get("tolerance")->source(), path + ".tolerance",
                   "0 is out of range; allowed (0, 0.001]");
    }
    s.tolerance = *tolerance;
  }
  if (const auto iterations = parser.integer(*ik, path, "max_iterations", 1, 100000)) {
    s.max_iterations = static_cast<int>(*iterations);
  }
  if (const auto damping = parser.number(*ik, ik->source(), path, "damping", 0.0, 100.0, false)) {
    s.damping = *damping;
  }
  if (const auto max_step =
          parser.number(*ik, ik->source(), path, "max_step_rad", 0.0, 10.0, false)) {
    s.max_step = *max_step;
  }
  if (const auto restart = parser.boolean(*ik, path, "restart_facing_target")) {
    s.restart_facing_target = *restart;
  }
}

// The [kinematics] section of a parsed document, every error collected.
RobotConfig parse_document(const toml::table& document, const std::string& source_name) {
  SectionParser parser{source_name};
  RobotConfig config;

  // Other top-level tables (axes, bus, ...) belong to other programs.
  const toml::node* node = document.get("kinematics");
  if (node == nullptr || node->as_table() == nullptr) {
    parser.error(node != nullptr ? node->source() : toml::source_region{}, "kinematics",
                 node != nullptr ? "must be a table: write [kinematics]"
                                 : "missing; add a [kinematics] section (see examples/robot.toml)");
    config.errors = parser.take_errors();
    return config;
  }
  const toml::table& section = *node->as_table();
  parser.reject_unknown(section, "kinematics", kSectionKeys);

  Robot robot = paper_robot();
  if (const auto name = parser.string(section, "kinematics", "name")) {
    robot.name = *name;
  }
  if (const auto unit = parser.string(section, "kinematics", "unit")) {
    if (*unit == "in") {
      robot.unit = LengthUnit::Inch;
    } else if (*unit == "mm") {
      robot.unit = LengthUnit::Millimetre;
    } else {
      parser.error(section.get("unit")->source(), "kinematics.unit",
                   fmt::format("\"{}\" is not a unit; allowed \"in\" or \"mm\"", *unit));
    }
  } else if (section.get("unit") == nullptr) {
    parser.error(section.source(), "kinematics.unit",
                 "missing; give \"in\" or \"mm\" (the unit of a and d)");
  }

  std::array<const toml::table*, kJointCount> joint_tables{};
  const std::size_t errors_before_joints = parser.error_count();
  parse_joints(parser, section, section.source(), robot, joint_tables);
  if (parser.error_count() == errors_before_joints) {
    check_structure(parser, joint_tables, robot);
  }
  parse_ik(parser, section, robot);

  config.errors = parser.take_errors();
  if (config.errors.empty()) {
    config.robot = std::move(robot);
  }
  return config;
}

}  // namespace

RobotConfig parse_robot_config(std::string_view toml_text, std::string_view source_name) {
  const std::string source(source_name);
  toml::table document;
  try {
    document = config::parse_config_string(toml_text, source);
  } catch (const ConfigError& e) {
    RobotConfig failed;
    failed.errors.push_back(e);
    return failed;
  }
  return parse_document(document, source);
}

RobotConfig load_robot_config(const std::filesystem::path& file) {
  try {
    return parse_document(config::parse_config_file(file.string()), file.string());
  } catch (const ConfigError& e) {
    RobotConfig failed;
    failed.errors.push_back(e);
    return failed;
  }
}

}  // namespace kinematics
