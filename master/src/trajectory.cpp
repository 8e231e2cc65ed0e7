// The trajectory run (master/trajectory.hpp): one point after the other,
// move, read, compare. Only Master's public operations.

#include "master/trajectory.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <memory>
#include <stdexcept>

#include "canopen/sdo_abort.hpp"
#include "cia402/objects.hpp"
#include "kinematics/closed_form_ik.hpp"
#include "kinematics/forward.hpp"
#include "kinematics/jacobian.hpp"
#include "kinematics/trajectory.hpp"

namespace master {

namespace od402 = cia402::od;

std::string_view to_string(MotionMode mode) {
  return mode == MotionMode::ProfilePosition ? "pp" : "csp";
}

namespace {

// The IK must give the table's joints back this closely (rad).
constexpr double kIkAgreement = 1e-9;

std::optional<int> point_number(std::string_view name) {
  std::string upper;
  for (const char ch : name)
    upper.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(ch))));
  if (upper == "HOME")
    return 0;
  if (upper.size() < 2 || upper[0] != 'P')
    return std::nullopt;
  int n = 0;
  for (std::size_t i = 1; i < upper.size(); ++i) {
    if (!std::isdigit(static_cast<unsigned char>(upper[i])))
      return std::nullopt;
    n = n * 10 + (upper[i] - '0');
    if (n > 99)
      return std::nullopt;
  }
  if (n < 1 || n >= static_cast<int>(kinematics::paper_trajectory().size()))
    return std::nullopt;
  return n;
}

std::string trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front())))
    s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back())))
    s.remove_suffix(1);
  return std::string(s);
}

std::string sdo_text(const canopen::SdoResult& r) {
  return fmt::format("node {}: reading 0x{:04X}:{:02X}: {}", r.node, r.index, r.sub_index,
                     r.error.message());
}

Failure sdo_read_failure(const canopen::SdoResult& r) {
  if (r.timed_out()) {
    return Failure{FailureKind::MissingNode, r.node, sdo_text(r),
                   fmt::format("check that drive {} is powered and on the bus", r.node)};
  }
  return Failure{FailureKind::SdoFailed, r.node, sdo_text(r),
                 "check the object against the drive's object dictionary"};
}

class TrajectoryRun : public std::enable_shared_from_this<TrajectoryRun> {
 public:
  TrajectoryRun(Master& master, const kinematics::Robot& robot, TrajectoryOptions options,
                std::function<void(const TrajectoryReport&)> done)
      : m_(master), robot_(robot), options_(std::move(options)), done_(std::move(done)) {
    report_.mode = options_.mode;
    report_.unit = robot_.unit;
    report_.truth_available = options_.read_truth;
    if (!options_.read_truth)
      report_.truth_note = "truth not read (--no-truth)";
  }

  void start() {
    started_ = m_.executor().now();
    if (const Failure f = plan(); f)
      return fail(f);
    if (const Failure f = check_homed(); f)
      return fail(f);
    read_windows(0);
  }

 private:
  struct PlannedPoint {
    std::string name;
    kinematics::JointVector joints;
  };

  const cia402::AxisSettings& axis(std::size_t i) const { return m_.robot().axes[i]; }

  Failure plan() {
    if (m_.robot().axes.size() < static_cast<std::size_t>(kinematics::kJointCount)) {
      return Failure{FailureKind::BadArgument, 0,
                     fmt::format("{} has {} axes; the trajectory needs {} (q1..q5 in [[axis]] order)",
                                 m_.robot().source, m_.robot().axes.size(), kinematics::kJointCount),
                     "configure one [[axis]] per joint"};
    }
    std::vector<std::string> names = options_.points;
    if (names.empty()) {
      for (const auto& p : kinematics::paper_trajectory())
        names.emplace_back(p.name);
    }
    const kinematics::ClosedFormIk ik(robot_);
    for (const auto& name : names) {
      const auto point = kinematics::find_trajectory_point(name);
      if (!point) {
        return Failure{FailureKind::BadArgument, 0,
                       fmt::format("{}: no such point of the paper's trajectory", name),
                       "use HOME and P1..P10"};
      }
      const kinematics::IkTarget target{kinematics::fk_equation3(robot_.geometry, point->joints),
                                        kinematics::tool_pitch(point->joints)};
      // Seeded with the table's joints: they supply what the tool point cannot
      // fix (q5 always; q1 at P10, whose tool point lies on the base axis).
      const kinematics::IkResult r = ik.solve(target, point->joints);
      const double off = (r.joints - point->joints).cwiseAbs().maxCoeff();
      if (!r.ok() || off > kIkAgreement) {
        return Failure{FailureKind::BadArgument, 0,
                       fmt::format("{}: IK of the point ({}) gives joints {:.3e} rad from the "
                                   "table's",
                                   point->name, kinematics::to_string(r.status), off),
                       "check the [kinematics] section of the configuration against the paper's "
                       "robot"};
      }
      planned_.push_back({std::string(point->name), r.joints});
    }
    return Failure{};
  }

  Failure check_homed() const {
    std::vector<std::string> not_homed;
    for (std::size_t i = 0; i < static_cast<std::size_t>(kinematics::kJointCount); ++i) {
      const DriveImage* d = m_.image().drive(axis(i).node);
      if (d == nullptr || !d->has_statusword() || !d->has_mode() || !d->has_position()) {
        return Failure{FailureKind::MissingNode, axis(i).node,
                       fmt::format("node {} ({}): no TPDO received", axis(i).node, axis(i).name),
                       "bring the drives up first (`ds402-master home-all` does)"};
      }
      if (!statusword_homed(d->statusword, d->mode_display))
        not_homed.push_back(fmt::format("{} (node {}, statusword 0x{:04X})", axis(i).name,
                                        axis(i).node, d->statusword));
    }
    if (not_homed.empty())
      return Failure{};
    return Failure{FailureKind::BadArgument, 0,
                   fmt::format("not homed: {}; the trajectory needs every axis referenced "
                               "(statusword bit 15)",
                               fmt::join(not_homed, ", ")),
                   "home first: add --home (`ds402-master trajectory --home`) or run "
                   "`ds402-master home-all`"};
  }

  // 0x6067 position window of each axis, for the tolerance.
  void read_windows(std::size_t i) {
    if (i == static_cast<std::size_t>(kinematics::kJointCount))
      return next_point();
    auto self = shared_from_this();
    m_.sdo_read(axis(i).node, od402::k6067_position_window, 0,
                [self, i](const canopen::SdoResult& r) {
                  std::error_code ec;
                  const auto w = r.value<std::uint32_t>(ec);
                  if (ec)
                    return self->fail(sdo_read_failure(r));
                  self->windows_.push_back(w);
                  self->read_windows(i + 1);
                });
  }

  void next_point() {
    if (index_ == planned_.size())
      return finish();
    const PlannedPoint& p = planned_[index_];
    TrajectoryPointReport point;
    point.name = p.name;
    std::vector<AxisMoveTarget> targets;
    for (std::size_t i = 0; i < static_cast<std::size_t>(kinematics::kJointCount); ++i) {
      const auto& a = axis(i);
      TrajectoryAxis t;
      t.node = a.node;
      t.axis = a.name;
      t.nominal_rad = p.joints[static_cast<Eigen::Index>(i)];
      t.target_counts = static_cast<std::int32_t>(
          std::lround(kinematics::degrees(t.nominal_rad) * a.counts_per_output_degree()));
      point.axes.push_back(t);
      targets.push_back(AxisMoveTarget{a.node, t.target_counts});
    }
    current_ = std::move(point);
    auto self = shared_from_this();
    const auto moved = [self](const MoveReport& r) { self->moved(r); };
    if (options_.mode == MotionMode::ProfilePosition) {
      m_.move(MoveRequest{targets, std::nullopt}, moved);
    } else {
      m_.move_cyclic(CyclicMoveRequest{targets, options_.cycle, std::nullopt}, moved);
    }
  }

  void moved(const MoveReport& r) {
    current_.move = r;
    if (r.failure) {
      Failure f = r.failure;
      f.message = fmt::format("moving to {}: {}", current_.name, f.message);
      return fail(f);
    }
    read_position(0);
  }

  // 0x6064 by SDO once the axes stand: the TPDO image's value may be a frame
  // behind on a loaded bus, and this read is made next to the truth's.
  void read_position(std::size_t i) {
    if (i == current_.axes.size())
      return read_truth(0);
    auto self = shared_from_this();
    m_.sdo_read(current_.axes[i].node, od402::k6064_position_actual_value, 0,
                [self, i](const canopen::SdoResult& r) {
                  std::error_code ec;
                  const auto position = r.value<std::int32_t>(ec);
                  if (ec)
                    return self->fail(sdo_read_failure(r));
                  auto& t = self->current_.axes[i];
                  t.position_counts = position;
                  t.believed_rad = kinematics::radians(self->axis(i).degrees_of(position));
                  self->read_position(i + 1);
                });
  }

  // 0x4000:1, :7, :4 of each axis in turn (only while the truth is available).
  void read_truth(std::size_t i) {
    if (!report_.truth_available || i == current_.axes.size())
      return point_done();
    auto self = shared_from_this();
    const std::uint8_t node = current_.axes[i].node;
    m_.sdo_read(node, od402::k4000_truth, od402::k4000_sub1_true_output_angle,
                [self, i, node](const canopen::SdoResult& r) {
                  std::error_code ec;
                  const double angle = r.value<double>(ec);
                  if (ec) {
                    if (r.remote && (r.abort_code() == canopen::SdoAbort::ObjectDoesNotExist ||
                                     r.abort_code() == canopen::SdoAbort::SubIndexDoesNotExist)) {
                      self->report_.truth_available = false;
                      self->report_.truth_note = fmt::format(
                          "truth unavailable: node {} has no 0x4000 (SDO abort 0x{:08X}); a real "
                          "drive cannot tell where it truly is, so the homing error is unknown",
                          node, static_cast<std::uint32_t>(r.abort_code()));
                      return self->point_done();
                    }
                    return self->fail(sdo_read_failure(r));
                  }
                  self->current_.axes[i].true_rad = angle;
                  self->read_validity(i);
                });
  }

  void read_validity(std::size_t i) {
    auto self = shared_from_this();
    const std::uint8_t node = current_.axes[i].node;
    m_.sdo_read(node, od402::k4000_truth, od402::k4000_sub7_truth_valid,
                [self, i, node](const canopen::SdoResult& r) {
                  std::error_code ec;
                  const auto valid = r.value<std::uint8_t>(ec);
                  if (ec)
                    return self->fail(sdo_read_failure(r));
                  if ((valid & 0x01U) == 0)
                    return self->read_truth(i + 1);
                  self->m_.sdo_read(node, od402::k4000_truth, od402::k4000_sub4_homing_error,
                                    [self, i](const canopen::SdoResult& e) {
                                      std::error_code ec2;
                                      const double error = e.value<double>(ec2);
                                      if (ec2)
                                        return self->fail(sdo_read_failure(e));
                                      self->current_.axes[i].homing_error_counts = error;
                                      self->read_truth(i + 1);
                                    });
                });
  }

  void point_done() {
    TrajectoryPointReport& p = current_;
    kinematics::JointVector nominal, believed, truth;
    bool have_truth = report_.truth_available;
    for (std::size_t i = 0; i < p.axes.size(); ++i) {
      const auto k = static_cast<Eigen::Index>(i);
      nominal[k] = p.axes[i].nominal_rad;
      believed[k] = p.axes[i].believed_rad;
      if (p.axes[i].true_rad)
        truth[k] = *p.axes[i].true_rad;
      else
        have_truth = false;
    }
    p.nominal = kinematics::fk_equation3(robot_.geometry, nominal);
    p.believed = kinematics::fk_equation3(robot_.geometry, believed);
    p.positioning = p.believed - p.nominal;
    if (have_truth) {
      p.truth = kinematics::fk_equation3(robot_.geometry, truth);
      p.error = *p.truth - p.nominal;
    } else {
      for (auto& a : p.axes) {
        a.true_rad.reset();
        a.homing_error_counts.reset();
      }
    }
    // |dx| <= sum_i |J_i| |dq_i|, |dq_i| <= (0x6067 + 1/2 count) in rad.
    const kinematics::PositionJacobian j = kinematics::position_jacobian(robot_.geometry, nominal);
    p.tolerance = 0;
    for (std::size_t i = 0; i < p.axes.size(); ++i) {
      const double counts = static_cast<double>(windows_[i]) + 0.5;
      const double rad = kinematics::radians(counts / axis(i).counts_per_output_degree());
      p.tolerance += j.col(static_cast<Eigen::Index>(i)).norm() * rad;
    }
    report_.points.push_back(std::move(p));
    ++index_;
    next_point();
  }

  void fail(Failure f) {
    report_.failure = std::move(f);
    finish();
  }

  void finish() {
    if (finished_)
      return;
    finished_ = true;
    if (!report_.truth_available) {
      for (auto& p : report_.points) {
        p.truth.reset();
        p.error.reset();
        for (auto& a : p.axes) {
          a.true_rad.reset();
          a.homing_error_counts.reset();
        }
      }
    }
    report_.duration = m_.executor().now() - started_;
    done_(report_);
  }

  Master& m_;
  kinematics::Robot robot_;
  TrajectoryOptions options_;
  std::function<void(const TrajectoryReport&)> done_;
  TrajectoryReport report_;
  std::vector<PlannedPoint> planned_;
  std::vector<std::uint32_t> windows_;
  std::size_t index_ = 0;
  TrajectoryPointReport current_;
  canopen::TimePoint started_{};
  bool finished_ = false;
};

}  // namespace

std::vector<std::string> parse_point_list(std::string_view text) {
  std::vector<std::string> out;
  const auto& trajectory = kinematics::paper_trajectory();
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string part = trim(text.substr(start, comma - start));
    start = comma + 1;
    if (part.empty())
      throw std::invalid_argument(fmt::format(
          "--points \"{}\": an empty entry; write names and ranges like HOME,P1-P5,P10", text));
    const std::size_t dash = part.find('-');
    const std::string first = trim(std::string_view(part).substr(0, dash));
    const auto a = point_number(first);
    if (!a)
      throw std::invalid_argument(fmt::format(
          "--points: \"{}\" is not a point of the paper's trajectory; use HOME and P1..P10",
          first));
    int b = *a;
    if (dash != std::string::npos) {
      const std::string last = trim(std::string_view(part).substr(dash + 1));
      const auto n = point_number(last);
      if (!n)
        throw std::invalid_argument(fmt::format(
            "--points: \"{}\" is not a point of the paper's trajectory; use HOME and P1..P10",
            last));
      if (*n < *a)
        throw std::invalid_argument(
            fmt::format("--points: the range \"{}\" runs backwards; write it as {}-{}", part, last,
                        first));
      b = *n;
    }
    for (int k = *a; k <= b; ++k)
      out.emplace_back(trajectory[static_cast<std::size_t>(k)].name);
    if (comma == text.size())
      break;
  }
  return out;
}

double TrajectoryReport::worst_error_mm() const {
  double worst = 0;
  for (const auto& p : points) {
    if (p.error)
      worst = std::max(worst, p.error->norm() * millimetres_per_unit());
  }
  return worst;
}

std::string TrajectoryReport::worst_error_point() const {
  double worst = -1;
  std::string name;
  for (const auto& p : points) {
    if (p.error && p.error->norm() > worst) {
      worst = p.error->norm();
      name = p.name;
    }
  }
  return name;
}

double TrajectoryReport::worst_positioning_mm() const {
  double worst = 0;
  for (const auto& p : points)
    worst = std::max(worst, p.positioning.norm() * millimetres_per_unit());
  return worst;
}

double TrajectoryReport::worst_tolerance_mm() const {
  double worst = 0;
  for (const auto& p : points)
    worst = std::max(worst, p.tolerance * millimetres_per_unit());
  return worst;
}

void run_trajectory(Master& master, const kinematics::Robot& robot, TrajectoryOptions options,
                    std::function<void(const TrajectoryReport&)> done) {
  auto run = std::make_shared<TrajectoryRun>(master, robot, std::move(options), std::move(done));
  master.executor().post([run] { run->start(); });
}

}  // namespace master
