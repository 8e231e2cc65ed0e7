// ds402-master accuracy: the homing error of each axis (0x4000:4, from the
// emulator's truth) and the tool error it causes along the paper's trajectory;
// without truth, the pose deviation of the joints read from a reference point.

#include <fmt/format.h>

#include <memory>

#include "cia402/objects.hpp"
#include "cli/cli11.hpp"
#include "commands.hpp"
#include "kinematics/error_propagation.hpp"
#include "kinematics/forward.hpp"
#include "kinematics/trajectory.hpp"
#include "readings.hpp"

namespace ds402_master {

namespace {

/// 0x4000:4 (homing error, counts, believed - true) of each axis, when its
/// 0x4000:7 bit 0 says it is meaningful; nullopt for all when a drive has no
/// 0x4000 (SDO abort 0x06020000: a real drive, or the emulator's --no-truth).
struct TruthRead {
  bool available = true;
  std::string note;
  std::vector<std::optional<double>> homing_error_counts;
  master::Failure failure;
};

TruthRead read_homing_errors(Session& s, const std::vector<Reading>& readings) {
  TruthRead out;
  namespace od402 = cia402::od;
  struct Copy {
    bool ok = false;
    bool missing = false;
    std::vector<std::uint8_t> data;
    std::string error;
  };
  const auto read = [&](std::uint8_t node, std::uint8_t sub) {
    return s.run<Copy>([&](auto done) {
      s.master->sdo_read(node, od402::k4000_truth, sub, [done](const canopen::SdoResult& r) {
        Copy copy{static_cast<bool>(r), false, {r.data.begin(), r.data.end()}, ""};
        copy.missing = r.remote && (r.abort_code() == canopen::SdoAbort::ObjectDoesNotExist ||
                                    r.abort_code() == canopen::SdoAbort::SubIndexDoesNotExist);
        if (!r)
          copy.error = fmt::format("node {}: reading 0x4000:{:02X}: {}", r.node, r.sub_index,
                                   r.error.message());
        done(copy);
      });
    });
  };
  for (const auto& r : readings) {
    const auto valid = read(r.axis->node, od402::k4000_sub7_truth_valid);
    if (!valid) {
      out.failure = {master::FailureKind::BusError, 0, "interrupted", ""};
      return out;
    }
    if (valid->missing) {
      out.available = false;
      out.note = fmt::format("node {} has no 0x4000 (SDO abort 0x06020000): truth unavailable",
                             r.axis->node);
      out.homing_error_counts.clear();
      return out;
    }
    if (!valid->ok || valid->data.size() != 1) {
      out.failure = {master::FailureKind::SdoFailed, r.axis->node, valid->error,
                     "check the drive's 0x4000 object"};
      return out;
    }
    if ((valid->data[0] & 0x01U) == 0) {
      out.homing_error_counts.emplace_back();
      continue;
    }
    const auto e = read(r.axis->node, od402::k4000_sub4_homing_error);
    if (!e || !e->ok || e->data.size() != 8) {
      out.failure = {master::FailureKind::SdoFailed, r.axis->node,
                     e ? e->error : std::string("interrupted"), "check the drive's 0x4000 object"};
      return out;
    }
    out.homing_error_counts.emplace_back(canopen::decode<double>(e->data.data()));
  }
  return out;
}

int cmd_accuracy(const Context& c, const std::string& reference) {
  const kinematics::Robot robot = load_kinematics(c);
  const auto ref = kinematics::find_trajectory_point(reference);
  if (!ref) {
    print_error(fmt::format("--reference {}: no such point; use HOME or P1..P10", reference));
    return kExitBadArguments;
  }
  if (c.robot.axes.size() < static_cast<std::size_t>(kinematics::kJointCount)) {
    print_error(fmt::format("{} has {} axes; the kinematics needs {} (q1..q5 in [[axis]] order)",
                            c.robot.source, c.robot.axes.size(), kinematics::kJointCount));
    return kExitBadArguments;
  }
  Session s(c);
  master::Failure failure;
  const auto readings = read_positions(s, c, failure);
  if (g_interrupted.load())
    return interrupted(c);
  if (failure)
    return report_failure(c, failure, false);
  const TruthRead truth = read_homing_errors(s, readings);
  if (g_interrupted.load())
    return interrupted(c);
  if (truth.failure)
    return report_failure(c, truth.failure, false);
  // The axes in [[axis]] order are q1..q5; each reads 0 at its home point (HOME of Table I).
  kinematics::JointVector measured;
  for (int i = 0; i < kinematics::kJointCount; ++i) {
    const auto& r = readings[static_cast<std::size_t>(i)];
    measured[i] = kinematics::radians(r.axis->degrees_of(r.image->position_actual));
  }
  bool have_error = truth.available;
  kinematics::JointVector homing_error = kinematics::JointVector::Zero();  // rad, believed - true
  for (int i = 0; i < kinematics::kJointCount && have_error; ++i) {
    const auto& e = truth.homing_error_counts[static_cast<std::size_t>(i)];
    if (!e)
      have_error = false;
    else
      homing_error[i] = kinematics::radians(
          *e / readings[static_cast<std::size_t>(i)].axis->counts_per_output_degree());
  }
  // With truth: the robot commanded to q stands at q - e, so the tool is off
  // by FK(q - e) - FK(q) (propagation). Without: the deviation of the joints
  // read from the reference pose, carried along the trajectory.
  const kinematics::JointVector offsets = have_error ? kinematics::JointVector(-homing_error)
                                                     : kinematics::JointVector(measured - ref->joints);
  const double mm = kinematics::millimetres_per(robot.unit);
  const auto unit = kinematics::to_string(robot.unit);
  const kinematics::Position tool = kinematics::fk_equation3(robot.geometry, measured);
  const std::string quantity =
      have_error ? "tool error caused by the homing error (from truth): FK(q - e) - FK(q)"
                 : fmt::format("pose deviation from the reference {} (not a homing error: {})",
                               ref->name,
                               truth.available ? "the drives are not homed, truth has no homing "
                                                 "error"
                                               : "truth unavailable");
  json points = json::array();
  if (!c.json) {
    if (have_error) {
      std::string line = "homing error per axis (0x4000:4, believed - true):";
      for (int i = 0; i < kinematics::kJointCount; ++i) {
        const auto& r = readings[static_cast<std::size_t>(i)];
        const double counts = *truth.homing_error_counts[static_cast<std::size_t>(i)];
        line += fmt::format("\n  {:6} node {:3}  {:+9.3f} counts  {:+10.5f} mdeg", r.axis->name,
                            r.axis->node, counts,
                            1000.0 * counts / r.axis->counts_per_output_degree());
      }
      put(line);
    } else {
      std::string q;
      for (int i = 0; i < kinematics::kJointCount; ++i) {
        q += fmt::format("{}q{} {:.5f} deg (offset {:+.5f})", i == 0 ? "" : ", ", i + 1,
                         kinematics::degrees(measured[i]), kinematics::degrees(offsets[i]));
      }
      put(fmt::format("joints read: {} (reference {})", q, ref->name));
      if (!truth.available)
        put(truth.note + "; the homing error cannot be known from the bus");
    }
    put(fmt::format("tool point by FK of the joints read: x {:.4f} y {:.4f} z {:.4f} {}", tool.x(),
                    tool.y(), tool.z(), unit));
    put(quantity + ", along the paper's trajectory:");
    put(fmt::format("{:5} {:>10} {:>10} {:>10}   {:>9} {:>9} {:>9} {:>9}   {:>9}", "point", "x",
                    "y", "z", "dx mm", "dy mm", "dz mm", "|d| mm", "|d| in"));
  }
  double worst = 0;
  for (const auto& p : kinematics::paper_trajectory()) {
    const auto nominal = kinematics::fk_equation3(robot.geometry, p.joints);
    const auto e = kinematics::cartesian_error(robot.geometry, p.joints, offsets);
    const kinematics::Position d = e.exact * mm;
    worst = std::max(worst, d.norm());
    points.push_back(json{{"point", p.name},
                          {"nominal", {nominal.x(), nominal.y(), nominal.z()}},
                          {"error_mm", {d.x(), d.y(), d.z()}},
                          {"error_norm_mm", d.norm()},
                          {"error_norm_in", d.norm() / kinematics::kMillimetresPerInch}});
    if (!c.json) {
      put(fmt::format(
          "{:5} {:>10.4f} {:>10.4f} {:>10.4f}   {:>9.4f} {:>9.4f} {:>9.4f} {:>9.4f}   {:>9.5f}",
          p.name, nominal.x(), nominal.y(), nominal.z(), d.x(), d.y(), d.z(), d.norm(),
          d.norm() / kinematics::kMillimetresPerInch));
    }
  }
  if (c.json) {
    json joints = json::array();
    for (int i = 0; i < kinematics::kJointCount; ++i) {
      const auto& r = readings[static_cast<std::size_t>(i)];
      json j{{"axis", r.axis->name},
             {"measured_deg", kinematics::degrees(measured[i])},
             {"offset_deg", kinematics::degrees(offsets[i])}};
      if (have_error) {
        const double counts = *truth.homing_error_counts[static_cast<std::size_t>(i)];
        j["homing_error_counts"] = counts;
        j["homing_error_mdeg"] = 1000.0 * counts / r.axis->counts_per_output_degree();
      }
      joints.push_back(j);
    }
    put_document(c, json{{"ok", true},
             {"truth_available", truth.available},
             {"quantity", have_error ? "homing error propagation" : "pose deviation"},
             {"reference", have_error ? json(nullptr) : json(ref->name)},
             {"unit", unit},
             {"joints", joints},
             {"tool", {tool.x(), tool.y(), tool.z()}},
             {"trajectory", points},
             {"worst_error_mm", worst}});
  } else {
    put(fmt::format("worst {} along the trajectory: {:.4f} mm",
                    have_error ? "tool error from the homing error" : "pose deviation", worst));
  }
  return kExitOk;
}

}  // namespace

void add_accuracy(CLI::App& app, std::vector<Command>& out) {
  auto* accuracy = app.add_subcommand(
      "accuracy", "positions -> FK -> the tool error along the paper's trajectory");
  auto reference = std::make_shared<std::string>("HOME");
  accuracy->add_option("--reference", *reference,
                       "the pose the robot is meant to be in (HOME, P1..P10)");
  out.push_back({accuracy, [reference](const Context& c) { return cmd_accuracy(c, *reference); }});
}

}  // namespace ds402_master
