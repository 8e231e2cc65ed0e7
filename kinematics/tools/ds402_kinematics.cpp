// ds402-kinematics: forward and inverse kinematics, Jacobian, the paper's
// trajectory and homing-error propagation for the paper's 5-DOF robot.
//
// The robot comes from the [kinematics] section of the robot configuration
// (--config, else DS402_CONFIG, else the installed share/ds402/robot.toml:
// config/data_files.hpp). Lengths are shown in inches, or millimetres
// with --mm; angles are radians, or degrees with --deg.
//
// Exit codes: 0 success; 1 the computation failed (unreachable target, no
// convergence); 2 bad input (arguments or configuration).

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli/cli11.hpp"
#include "cli/conventions.hpp"
#include "config/config_error.hpp"
#include "config/data_files.hpp"
#include "kinematics/closed_form_ik.hpp"
#include "kinematics/config.hpp"
#include "kinematics/error_propagation.hpp"
#include "kinematics/forward.hpp"
#include "kinematics/iterative_ik.hpp"
#include "kinematics/jacobian.hpp"
#include "kinematics/trajectory.hpp"

namespace {

using namespace kinematics;
using Json = nlohmann::ordered_json;

constexpr int kExitFailed = 1;
constexpr int kExitUsage = ds402::cli::kExitUsage;

/// Bad input: the message says what was wrong and what to do.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The computation could not give an answer (unreachable, not converged).
struct Failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Options {
  std::string config;
  ds402::cli::Common common{"ds402-kinematics"};
  bool mm = false;
  bool deg = false;
};

// Units at the edge: the model works in the configured unit and radians.
struct Units {
  double length_scale = 1.0;  // display = model * scale
  std::string_view length_name = "in";
  bool deg = false;

  [[nodiscard]] double length_out(double model) const { return model * length_scale; }
  [[nodiscard]] double length_in(double display) const { return display / length_scale; }
  [[nodiscard]] double angle_out(double rad) const { return deg ? degrees(rad) : rad; }
  [[nodiscard]] double angle_in(double value) const { return deg ? radians(value) : value; }
  [[nodiscard]] std::string_view angle_name() const { return deg ? "deg" : "rad"; }
  [[nodiscard]] std::string_view length_word() const {
    return length_name == "mm" ? "millimetres" : "inches";
  }
};

// Fixed-point text without "-0.0000".
std::string fixed(double value, int decimals) {
  std::string text = fmt::format("{:.{}f}", value, decimals);
  if (text.front() == '-' && text.find_first_not_of("-0.") == std::string::npos) {
    text.erase(0, 1);
  }
  return text;
}

/// A --json document: schema and version (docs/JSON.md), ok, then `body`'s
/// keys; for a failure (`code` not 0) also "error" and "exit_code".
void print_document(const Options& options, std::string_view name, const Json& body,
                    int code = 0, const std::string& error = {}) {
  Json doc = ds402::cli::document(options.common, name);
  doc["ok"] = code == 0;
  for (const auto& [key, value] : body.items())
    doc[key] = value;
  if (code != 0) {
    doc["error"] = error;
    doc["exit_code"] = code;
  }
  fmt::print("{}\n", doc.dump(2));
}

double parse_number(const std::string& text, const std::string& what) {
  double value = 0.0;
  const char* begin = text.data();
  const char* end = begin + text.size();
  if (!text.empty() && *begin == '+') {
    ++begin;
  }
  const auto [ptr, ec] = std::from_chars(begin, end, value);
  if (ec != std::errc{} || ptr != end || !std::isfinite(value)) {
    throw UsageError(fmt::format("{}: '{}' is not a finite number", what, text));
  }
  return value;
}

std::vector<double> parse_numbers(const std::vector<std::string>& texts, std::size_t count,
                                  const std::string& what) {
  if (texts.size() != count) {
    throw UsageError(fmt::format("{}: {} values given, {} needed", what, texts.size(), count));
  }
  std::vector<double> values;
  for (std::size_t i = 0; i < texts.size(); ++i) {
    values.push_back(parse_number(texts[i], fmt::format("{} value {}", what, i + 1)));
  }
  return values;
}

std::vector<std::string> split_list(const std::string& text) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    parts.push_back(text.substr(start, comma - start));
    if (comma == std::string::npos) {
      return parts;
    }
    start = comma + 1;
  }
}

JointVector joints_from(const std::vector<std::string>& texts, const Units& units,
                        const std::string& what) {
  const std::vector<double> values = parse_numbers(texts, kJointCount, what + " (q1..q5)");
  JointVector q;
  for (int i = 0; i < kJointCount; ++i) {
    q[i] = units.angle_in(values[static_cast<std::size_t>(i)]);
  }
  return q;
}

Json joints_json(const JointVector& q) {
  Json rad = Json::array();
  Json deg = Json::array();
  for (int i = 0; i < kJointCount; ++i) {
    rad.push_back(q[i]);
    deg.push_back(degrees(q[i]));
  }
  return Json{{"rad", rad}, {"deg", deg}};
}

Json position_json(const Position& p, const Units& units) {
  return Json{{"x", units.length_out(p.x())},
              {"y", units.length_out(p.y())},
              {"z", units.length_out(p.z())}};
}

std::string joints_text(const JointVector& q, const Units& units) {
  std::string text;
  for (int i = 0; i < kJointCount; ++i) {
    text += fmt::format("{}q{} = {}", i == 0 ? "" : "  ", i + 1,
                        fixed(units.angle_out(q[i]), units.deg ? 4 : 6));
  }
  return text + fmt::format(" {}", units.angle_name());
}

std::string position_text(const Position& p, const Units& units, int decimals = 6) {
  return fmt::format("x = {}  y = {}  z = {} {}", fixed(units.length_out(p.x()), decimals),
                     fixed(units.length_out(p.y()), decimals),
                     fixed(units.length_out(p.z()), decimals), units.length_name);
}

// ---------------------------------------------------------------- commands

int run_fk(const Robot& robot, const Units& units, const Options& options,
           const std::vector<std::string>& args) {
  const JointVector q = joints_from(args, units, "fk");
  const Position p = fk_equation3(robot.geometry, q);
  const Transform pose = fk_dh(robot.dh, q);
  const SingularityMeasure measure = singularity_measure(position_jacobian(robot.geometry, q));
  if (options.common.json) {
    Json pose_json = Json::array();
    for (int r = 0; r < 4; ++r) {
      Json row = Json::array();
      for (int c = 0; c < 4; ++c) {
        row.push_back(c == 3 && r < 3 ? units.length_out(pose(r, c)) : pose(r, c));
      }
      pose_json.push_back(row);
    }
    const Json out{{"joints", joints_json(q)},
                   {"unit", units.length_name},
                   {"position", position_json(p, units)},
                   {"pitch_rad", tool_pitch(q)},
                   {"pose", pose_json},
                   {"manipulability", measure.manipulability}};
    print_document(options, "fk", out);
    return 0;
  }
  fmt::print("joints    {}\n", joints_text(q, units));
  fmt::print("position  {}\n", position_text(p, units));
  fmt::print("pitch     {} {}\n", fixed(units.angle_out(tool_pitch(q)), 6), units.angle_name());
  fmt::print("pose (DH chain, translation in {}):\n", units.length_name);
  for (int r = 0; r < 4; ++r) {
    fmt::print("  [{:>10} {:>10} {:>10} {:>12}]\n", fixed(pose(r, 0), 6), fixed(pose(r, 1), 6),
               fixed(pose(r, 2), 6), fixed(r < 3 ? units.length_out(pose(r, 3)) : pose(r, 3), 6));
  }
  fmt::print("manipulability {} (sqrt det J J^T of the position Jacobian, {}^3){}\n",
             fixed(measure.manipulability, 6), to_string(robot.unit),
             measure.is_singular() ? "  SINGULAR: see the jacobian command" : "");
  return 0;
}

struct IkArgs {
  std::vector<std::string> target;
  std::optional<std::string> pitch;
  std::string method = "closed";
  bool all = false;
  std::optional<std::string> seed;
};

int run_ik(const Robot& robot, const Units& units, const Options& options, const IkArgs& args) {
  const std::vector<double> xyz = parse_numbers(args.target, 3, "ik target (X Y Z)");
  IkTarget target;
  target.position =
      Position{units.length_in(xyz[0]), units.length_in(xyz[1]), units.length_in(xyz[2])};
  if (args.pitch) {
    target.pitch = units.angle_in(parse_number(*args.pitch, "--pitch"));
  }
  JointVector seed = JointVector::Zero();
  if (args.seed) {
    seed = joints_from(split_list(*args.seed), units, "--seed");
  }
  if (args.all && args.method != "closed") {
    throw UsageError(fmt::format(
        "--all lists the closed-form branches; it needs --method closed, not {}", args.method));
  }

  IkResult result;
  ClosedFormSolutions branches;
  if (args.method == "closed") {
    branches = ClosedFormIk(robot).solve_all(target, seed);
    result = ClosedFormIk(robot).solve(target, seed);
  } else if (args.method == "pinv") {
    result = PseudoInverseIk(robot).solve(target, seed);
  } else if (args.method == "dls") {
    result = DampedLeastSquaresIk(robot).solve(target, seed);
  } else {
    throw UsageError(fmt::format("--method {}: allowed closed, pinv, dls", args.method));
  }

  const ReachCheck reach = check_reach(robot.geometry, target);
  std::string failure;
  if (!result.ok()) {
    failure = fmt::format("ik ({}): {}: {}", args.method, to_string(result.status),
                          describe(result.status));
    if (result.status == IkStatus::Unreachable) {
      failure += fmt::format(" (the {} is {} {} from joint 2's axis; reachable {} to {} {})",
                             target.pitch ? "wrist point" : "target",
                             fixed(units.length_out(reach.distance), 4), units.length_name,
                             fixed(units.length_out(reach.min_distance), 4),
                             fixed(units.length_out(reach.max_distance), 4), units.length_name);
    }
  }

  if (options.common.json) {
    Json out{{"method", args.method},
             {"status", to_string(result.status)},
             {"unit", units.length_name},
             {"target", position_json(target.position, units)}};
    if (target.pitch) {
      out["target"]["pitch_rad"] = *target.pitch;
    }
    out["joints"] = joints_json(result.joints);
    out["iterations"] = result.iterations;
    out["position_error"] = units.length_out(result.position_error);
    out["pitch_error_rad"] = result.pitch_error;
    if (args.all) {
      Json list = Json::array();
      for (const IkBranch& b : branches.branches()) {
        list.push_back(Json{{"shoulder", to_string(b.shoulder)},
                            {"elbow", to_string(b.elbow)},
                            {"within_limits", b.within_limits},
                            {"joints", joints_json(b.joints)},
                            {"position_error", units.length_out(b.position_error)},
                            {"pitch_error_rad", b.pitch_error}});
      }
      out["branches"] = list;
    }
    if (!failure.empty()) {
      out["message"] = failure;
    }
    const int code = result.ok() ? 0 : kExitFailed;
    print_document(options, "ik", out, code, failure);
    return code;
  }

  if (args.all) {
    fmt::print("{} closed-form branch(es) for {}{}:\n", branches.count,
               position_text(target.position, units, 4),
               target.pitch ? fmt::format("  pitch {} {}", fixed(units.angle_out(*target.pitch), 4),
                                          units.angle_name())
                            : std::string{});
    for (const IkBranch& b : branches.branches()) {
      fmt::print("  {:<5} elbow {:<4}  {}  error {:.1e} {}{}\n", to_string(b.shoulder),
                 to_string(b.elbow), joints_text(b.joints, units),
                 units.length_out(b.position_error), units.length_name,
                 b.within_limits ? "" : "  (outside joint limits)");
    }
  }
  if (!failure.empty()) {
    throw Failure(failure);
  }
  if (!args.all) {
    fmt::print("joints    {}\n", joints_text(result.joints, units));
    fmt::print("reaches   {}\n", position_text(fk_equation3(robot.geometry, result.joints), units));
    fmt::print("error     {:.2e} {}{}   ({} iterations, method {})\n",
               units.length_out(result.position_error), units.length_name,
               target.pitch ? fmt::format(", pitch {:.2e} rad", result.pitch_error) : std::string{},
               result.iterations, args.method);
  }
  return 0;
}

int run_jacobian(const Robot& robot, const Units& units, const Options& options,
                 const std::vector<std::string>& args) {
  const JointVector q = joints_from(args, units, "jacobian");
  PositionPitchJacobian j = position_pitch_jacobian(robot.geometry, q);
  j.topRows<3>() *= units.length_scale;
  const SingularityMeasure measure = singularity_measure(position_jacobian(robot.geometry, q));
  if (options.common.json) {
    Json rows = Json::array();
    for (int r = 0; r < 4; ++r) {
      Json row = Json::array();
      for (int c = 0; c < kJointCount; ++c) {
        row.push_back(j(r, c));
      }
      rows.push_back(row);
    }
    const Json out{
        {"joints", joints_json(q)},
        {"unit", fmt::format("{}/rad (rows x, y, z), rad/rad (row pitch)", units.length_name)},
        {"jacobian", rows},
        {"manipulability", measure.manipulability},
        {"min_singular_value", measure.min_singular_value},
        {"condition_number",
         std::isfinite(measure.condition_number) ? Json(measure.condition_number) : Json("inf")},
        {"singular", measure.is_singular()}};
    print_document(options, "jacobian", out);
    return 0;
  }
  fmt::print("joints  {}\n", joints_text(q, units));
  fmt::print("d(x, y, z, pitch) / d(q1..q5), {}/rad and rad/rad:\n", units.length_name);
  constexpr std::array<std::string_view, 4> kRows = {"x", "y", "z", "pitch"};
  for (int r = 0; r < 4; ++r) {
    std::string line = fmt::format("  {:>5} [", kRows[static_cast<std::size_t>(r)]);
    for (int c = 0; c < kJointCount; ++c) {
      line += fmt::format(" {:>11}", fixed(j(r, c), 6));
    }
    fmt::print("{} ]\n", line);
  }
  fmt::print("manipulability {}  smallest singular value {}  condition {}{}\n",
             fixed(measure.manipulability, 6), fixed(measure.min_singular_value, 6),
             std::isfinite(measure.condition_number)
                 ? fmt::format("{:.4g}", measure.condition_number)
                 : std::string("inf"),
             measure.is_singular() ? "  SINGULAR" : "");
  return 0;
}

int run_trajectory(const Robot& robot, const Units& units, const Options& options) {
  const auto points = paper_trajectory();
  if (options.common.json) {
    Json list = Json::array();
    for (const TrajectoryPoint& point : points) {
      list.push_back(
          Json{{"point", point.name},
               {"joints", joints_json(point.joints)},
               {"position", position_json(fk_equation3(robot.geometry, point.joints), units)}});
    }
    print_document(options, "trajectory", Json{{"unit", units.length_name}, {"points", list}});
    return 0;
  }
  fmt::print(
      "The paper's trajectory (Tables I and II): joint angles in degrees, tool point in {}\n",
      units.length_word());
  fmt::print("{:<6} {:>7} {:>7} {:>7} {:>7} {:>7}  {:>9} {:>9} {:>9}\n", "point", "q1", "q2", "q3",
             "q4", "q5", "x", "y", "z");
  for (const TrajectoryPoint& point : points) {
    const Position p = fk_equation3(robot.geometry, point.joints);
    std::string line = fmt::format("{:<6}", point.name);
    for (int i = 0; i < kJointCount; ++i) {
      line += fmt::format(" {:>7}", fixed(degrees(point.joints[i]), 2));
    }
    fmt::print("{}  {:>9} {:>9} {:>9}\n", line, fixed(units.length_out(p.x()), 4),
               fixed(units.length_out(p.y()), 4), fixed(units.length_out(p.z()), 4));
  }
  return 0;
}

struct PropagateArgs {
  std::string errors;
  std::optional<std::string> point;
  std::optional<std::string> joints;
};

int run_propagate(const Robot& robot, const Units& units, const Options& options,
                  const PropagateArgs& args) {
  const JointVector offsets = joints_from(split_list(args.errors), units, "--errors");
  if (args.point && args.joints) {
    throw UsageError("give --point or --joints, not both");
  }
  std::vector<TrajectoryPoint> points;
  if (args.point) {
    const auto point = find_trajectory_point(*args.point);
    if (!point) {
      throw UsageError(
          fmt::format("--point {}: no such point; allowed HOME, P1 ... P10", *args.point));
    }
    points.push_back(*point);
  } else if (args.joints) {
    points.push_back(TrajectoryPoint{
        .name = "joints", .joints = joints_from(split_list(*args.joints), units, "--joints")});
  } else {
    const auto all = paper_trajectory();
    points.assign(all.begin(), all.end());
  }

  if (options.common.json) {
    Json list = Json::array();
    for (const TrajectoryPoint& point : points) {
      const CartesianError e = cartesian_error(robot.geometry, point.joints, offsets);
      list.push_back(Json{{"point", point.name},
                          {"joints", joints_json(point.joints)},
                          {"exact", position_json(e.exact, units)},
                          {"first_order", position_json(e.first_order, units)},
                          {"exact_norm", units.length_out(e.exact.norm())},
                          {"pitch_rad", e.pitch}});
    }
    print_document(options, "propagate",
                   Json{{"unit", units.length_name},
                        {"joint_offsets", joints_json(offsets)},
                        {"points", list}});
    return 0;
  }
  fmt::print("Cartesian error (true - believed) in {} of the joint offsets\n  {}\n",
             units.length_word(), joints_text(offsets, units));
  fmt::print("{:<7} {:>10} {:>10} {:>10}   {:>10} {:>10} {:>10}   {:>10}\n", "point", "dx exact",
             "dy exact", "dz exact", "dx 1st", "dy 1st", "dz 1st", "|d| exact");
  for (const TrajectoryPoint& point : points) {
    const CartesianError e = cartesian_error(robot.geometry, point.joints, offsets);
    fmt::print(
        "{:<7} {:>10} {:>10} {:>10}   {:>10} {:>10} {:>10}   {:>10}\n", point.name,
        fixed(units.length_out(e.exact.x()), 6), fixed(units.length_out(e.exact.y()), 6),
        fixed(units.length_out(e.exact.z()), 6), fixed(units.length_out(e.first_order.x()), 6),
        fixed(units.length_out(e.first_order.y()), 6),
        fixed(units.length_out(e.first_order.z()), 6), fixed(units.length_out(e.exact.norm()), 6));
  }
  return 0;
}

// The one rule of every program (config/data_files.hpp): --config, else
// DS402_CONFIG, else the installed share/ds402/robot.toml. No silent built-in
// robot: a missing file is an error that says where it looked.
Robot load_robot(const std::string& given) {
  std::string path;
  try {
    path = config::robot_config_path(given);
  } catch (const config::ConfigError& e) {
    throw UsageError(e.what());
  }
  RobotConfig config = load_robot_config(path);
  if (!config.ok()) {
    std::string message =
        fmt::format("the robot configuration has {} error(s):", config.errors.size());
    for (const ConfigError& error : config.errors) {
      message += "\n  " + std::string(error.what());
    }
    throw UsageError(message);
  }
  return *config.robot;
}

int run(int argc, char** argv) {
  CLI::App app{
      "Forward / inverse kinematics, Jacobian, trajectory and error propagation of the paper's "
      "5-DOF robot",
      "ds402-kinematics"};
  app.require_subcommand(1);
  Options options;
  ds402::cli::add_conventions(app, options.common);

  app.add_option("--config", options.config,
                 "robot configuration (TOML, [kinematics] section; default: DS402_CONFIG, else "
                 "share/ds402/robot.toml beside the installed program)");
  ds402::cli::add_json_flag(app, options.common, "print one JSON document on stdout");
  app.add_flag("--mm", options.mm, "lengths in millimetres (default inches)");
  app.add_flag("--deg", options.deg, "angles in degrees (default radians)");

  std::vector<std::string> fk_args;
  auto* fk = app.add_subcommand("fk", "tool point and pose of joint angles Q1..Q5");
  fk->add_option("joints", fk_args, "Q1 Q2 Q3 Q4 Q5")->required()->allow_extra_args();

  IkArgs ik_args;
  auto* ik = app.add_subcommand("ik", "joint angles that reach X Y Z (and a tool pitch)");
  ik->add_option("target", ik_args.target, "X Y Z")->required();
  ik->add_option("--pitch", ik_args.pitch, "tool pitch q2+q3+q4 (angle below the horizontal)");
  ik->add_option("--method", ik_args.method,
                 "closed (default), pinv (the paper's equation (4)) or dls");
  ik->add_flag("--all", ik_args.all, "list every closed-form branch");
  ik->add_option("--seed", ik_args.seed, "start / reference joints Q1,..,Q5 (default HOME, all 0)");

  std::vector<std::string> jacobian_args;
  auto* jacobian = app.add_subcommand("jacobian", "Jacobian and manipulability at Q1..Q5");
  jacobian->add_option("joints", jacobian_args, "Q1 Q2 Q3 Q4 Q5")->required();

  auto* trajectory =
      app.add_subcommand("trajectory", "HOME and P1-P10 of the paper's Tables I and II");

  PropagateArgs propagate_args;
  auto* propagate =
      app.add_subcommand("propagate", "Cartesian error of joint offsets, exact and first order");
  propagate
      ->add_option("--errors", propagate_args.errors, "joint offsets E1,..,E5 (true - believed)")
      ->required();
  propagate->add_option("--point", propagate_args.point, "HOME or P1..P10 (default: every point)");
  propagate->add_option("--joints", propagate_args.joints,
                        "joint angles Q1,..,Q5 instead of a point");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return ds402::cli::exit_of_parse_error(app, e, options.common, argc, argv);
  }
  // With --json a failure is a JSON document on stdout too.
  const auto fail = [&](const std::string& message, int code) {
    fmt::print(stderr, "ds402-kinematics: {}\n", message);
    if (options.common.json)
      fmt::print("{}\n", ds402::cli::failure_document(options.common, message, code).dump(2));
    return code;
  };

  try {
    const Robot robot = load_robot(options.config);
    Units units;
    units.deg = options.deg;
    const double display_mm = options.mm ? 1.0 : kMillimetresPerInch;
    units.length_scale = millimetres_per(robot.unit) / display_mm;
    units.length_name = options.mm ? "mm" : "in";

    if (fk->parsed()) {
      return run_fk(robot, units, options, fk_args);
    }
    if (ik->parsed()) {
      return run_ik(robot, units, options, ik_args);
    }
    if (jacobian->parsed()) {
      return run_jacobian(robot, units, options, jacobian_args);
    }
    if (trajectory->parsed()) {
      return run_trajectory(robot, units, options);
    }
    if (propagate->parsed()) {
      return run_propagate(robot, units, options, propagate_args);
    }
  } catch (const UsageError& e) {
    return fail(e.what(), kExitUsage);
  } catch (const Failure& e) {
    return fail(e.what(), kExitFailed);
  }
  return kExitUsage;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ds402-kinematics: internal error: %s\n", e.what());
    return kExitFailed;
  }
}
