// Coordinated profile-position move (master/motion.hpp): the axes prepared in
// parallel, one burst of set-point edges for all, each judged from its TPDOs
// (IEC 61800-7-201 §6.3: bit 12 set-point acknowledge, bit 10 target reached).

#include <algorithm>
#include <cmath>
#include <limits>

#include "cia402/objects.hpp"
#include "motion_runs.hpp"

namespace master {

using cia402::DriveState;
using cia402::Statusword;
namespace od402 = cia402::od;

namespace {

constexpr std::uint16_t kEnableOperation = 0x000F;
// 0x0F + bit 4 new set-point + bit 5 change set immediately; bit 6 = 0: absolute.
constexpr std::uint16_t kNewSetPoint = 0x003F;
constexpr std::uint16_t kHalt = 0x010F;  // bit 8
constexpr std::int8_t kProfilePosition = 1;
constexpr std::uint32_t kRpdo1Base = 0x200;  // the drive's RPDO1 COB-ID: 0x200 + node-ID

}  // namespace

bool enabled(const DriveImage& d) {
  const auto s = cia402::decode_state(d.statusword);
  return s && *s == DriveState::OperationEnabled;
}


SynchronizedProfile synchronized_profile(const std::vector<double>& distances,
                                         const std::vector<double>& max_velocity,
                                         const std::vector<double>& max_acceleration) {
  // Normalised: the move is s from 0 to 1 (of each axis's distance); the
  // slowest axis bounds v and a.
  double v = std::numeric_limits<double>::infinity();
  double a = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < distances.size(); ++i) {
    const double d = std::abs(distances[i]);
    if (d < 1.0)
      continue;
    v = std::min(v, max_velocity[i] / d);
    a = std::min(a, max_acceleration[i] / d);
  }
  SynchronizedProfile p;
  if (!std::isfinite(v) || !std::isfinite(a)) {  // nothing moves
    p.velocity.assign(distances.size(), 1.0);
    p.acceleration.assign(distances.size(), 1.0);
    return p;
  }
  // Triangle when the ramps alone cover the distance (v^2 / a >= 1).
  p.duration_s = v * v >= a ? 2.0 / std::sqrt(a) : 1.0 / v + v / a;
  for (const double dist : distances) {
    const double d = std::max(std::abs(dist), 1.0);
    p.velocity.push_back(std::max(1.0, v * d));
    p.acceleration.push_back(std::max(1.0, a * d));
  }
  return p;
}

double quintic_blend(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
}

double quintic_duration(const std::vector<double>& distances,
                        const std::vector<double>& max_velocity,
                        const std::vector<double>& max_acceleration) {
  // s'(1/2) = 15/8 is the peak velocity; |s''| peaks at u = (3 -+ sqrt 3) / 6
  // with 10 / sqrt(3).
  constexpr double kPeakVelocity = 1.875;
  const double peak_acceleration = 10.0 / std::sqrt(3.0);
  double t = 0.0;
  for (std::size_t i = 0; i < distances.size(); ++i) {
    const double d = std::abs(distances[i]);
    t = std::max(t, kPeakVelocity * d / max_velocity[i]);
    t = std::max(t, std::sqrt(peak_acceleration * d / max_acceleration[i]));
  }
  return t;
}

void Master::move(const MoveRequest& request, Done<MoveReport> done) {
  auto run = std::make_shared<MoveRun>(*this, request, std::move(done));
  moves_.push_back(run);
  post([run] { run->start(); });
}

Master::MoveRun::MoveRun(Master& master, MoveRequest request, Done<MoveReport> done)
    : m_(master), request_(std::move(request)), done_(std::move(done)) {
  for (const auto& a : request_.axes) {
    MoveAxis axis;
    axis.request = a;
    axis.report.node = a.node;
    axis.report.target = a.target;
    if (const auto* settings = m_.axis(a.node)) {
      axis.report.axis = settings->name;
      if (axis.request.max_velocity <= 0)
        axis.request.max_velocity = settings->homing.switch_search_speed;
      if (axis.request.max_acceleration <= 0)
        axis.request.max_acceleration = settings->homing.acceleration;
    }
    axes_.push_back(axis);
  }
}

void Master::MoveRun::start() {
  started_ = m_.executor_.now();
  if (axes_.empty()) {
    return fail(Failure{FailureKind::BadArgument, 0, "a move without axes",
                        "name at least one axis and its target"});
  }
  std::vector<double> distances, velocities, accelerations;
  for (auto& a : axes_) {
    const DriveImage* d = m_.image_->drive(a.request.node);
    if (m_.axis(a.request.node) == nullptr || d == nullptr) {
      return fail(Failure{FailureKind::BadArgument, a.request.node,
                          fmt::format("node {} is not an axis of {}", a.request.node,
                                      m_.robot_.source),
                          "move configured axes only (`ds402-master status` lists them)"});
    }
    if (!d->has_position() || !d->has_mode()) {
      return fail(Failure{FailureKind::MissingNode, a.request.node,
                          fmt::format("{}: no position TPDO received", m_.axis_label(a.request.node)),
                          "bring the network up first (`ds402-master home-all` does)"});
    }
    if (a.request.max_velocity <= 0 || a.request.max_acceleration <= 0) {
      return fail(Failure{FailureKind::BadArgument, a.request.node,
                          fmt::format("{}: velocity {} and acceleration {} must be > 0",
                                      m_.axis_label(a.request.node), a.request.max_velocity,
                                      a.request.max_acceleration),
                          "give positive limits (counts/s, counts/s²)"});
    }
    a.report.start = d->position_actual;
    distances.push_back(static_cast<double>(a.request.target) - d->position_actual);
    velocities.push_back(a.request.max_velocity);
    accelerations.push_back(a.request.max_acceleration);
  }
  const SynchronizedProfile profile = synchronized_profile(distances, velocities, accelerations);
  report_.planned = std::chrono::duration_cast<canopen::Duration>(
      std::chrono::duration<double>(profile.duration_s));
  timeout_ = request_.timeout.value_or(2 * report_.planned + std::chrono::seconds(2));
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    axes_[i].report.velocity = std::round(profile.velocity[i]);
    axes_[i].report.acceleration = std::round(profile.acceleration[i]);
  }
  m_.logger_->info("move of {} axes in profile position, planned {}", axes_.size(),
                   seconds_text(report_.planned));
  open_ = axes_.size();
  auto self = shared_from_this();
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    auto steps = std::make_shared<std::vector<Step>>(preparation(i));
    run_steps(steps, 0, [self](const Failure& f) {
      if (!self->detached_)
        self->axis_ready(f);
    });
  }
}

// 0x6060 = 1 (0x6061 = 1 in TPDO1), the set-point and its profile, Operation enabled (0x0F).
std::vector<Step> Master::MoveRun::preparation(std::size_t i) {
  auto self = shared_from_this();
  const std::uint8_t node = axes_[i].request.node;
  const auto& r = axes_[i].report;
  const auto write_u32 = [self, node](std::uint16_t index, double value) -> Step {
    return [self, node, index, value](FailureDone next) {
      self->m_.write_value<std::uint32_t>(node, index, 0, static_cast<std::uint32_t>(value),
                                          std::move(next));
    };
  };
  return {
      [self, node](FailureDone next) {
        self->m_.write_value<std::int8_t>(node, od402::k6060_modes_of_operation, 0,
                                          kProfilePosition, std::move(next));
      },
      [self, node, i](FailureDone next) {
        self->m_.watch(
            node, [](const DriveImage& d) { return d.has_mode() && d.mode_display == kProfilePosition; },
            self->m_.options_.state_timeout, true, [self, i, next](WatchEnd end) {
              if (self->detached_ || !self->judge(i, end, "0x6061 = 1 (profile position)", false))
                return;
              next(Failure{});
            });
      },
      [self, node, target = r.target](FailureDone next) {
        self->m_.write_value<std::int32_t>(node, od402::k607a_target_position, 0, target,
                                           std::move(next));
      },
      write_u32(od402::k6081_profile_velocity, r.velocity),
      write_u32(od402::k6083_profile_acceleration, r.acceleration),
      write_u32(od402::k6084_profile_deceleration, r.acceleration),
      [self, node](FailureDone next) {
        self->m_.drive_to(node, DriveState::OperationEnabled, std::move(next));
      },
  };
}

void Master::MoveRun::axis_ready(const Failure& failure) {
  if (ended_)
    return;
  if (failure)
    return fail(failure);
  if (--open_ == 0)
    start_all();
}

// The set-point edges go out in one burst of RPDO1 frames (the drives'
// default RPDO1: 0x6040 controlword, 0x6060 modes of operation; COB-ID 0x200
// + n, event driven), which outrank every TPDO and SDO on the bus: a drive
// acts on the edge of an RPDO at its next control cycle, so the axes start
// in the same cycle. (SDO requests, 0x600 + n, come last in arbitration and
// were measured up to 1.9 ms apart behind the TPDOs the first edges cause.)
void Master::MoveRun::start_all() {
  edge_at_ = m_.executor_.now();
  open_ = axes_.size();
  for (auto& a : axes_) {
    if (a.report.start == a.report.target) {
      // Already there: no set-point (its target reached bit would not change).
      a.arrived = true;
      a.report.position = a.report.start;
      --open_;
      continue;
    }
    canopen::Frame f;
    f.id = kRpdo1Base + a.request.node;
    f.len = 3;
    f.data[0] = static_cast<std::uint8_t>(kNewSetPoint & 0xFF);
    f.data[1] = static_cast<std::uint8_t>(kNewSetPoint >> 8);
    f.data[2] = static_cast<std::uint8_t>(kProfilePosition);
    m_.driver_.sink().send(f);
    m_.node_state(a.request.node).controlword = kNewSetPoint;
  }
  m_.driver_.poke();
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    if (!axes_[i].arrived)
      acknowledged(i);
  }
  if (open_ == 0)
    finish();
}

// Bit 12 set-point acknowledge, then bit 4 low again (the handshake of §6.3.2).
void Master::MoveRun::acknowledged(std::size_t i) {
  auto self = shared_from_this();
  const std::uint8_t node = axes_[i].request.node;
  m_.watch(
      node,
      [](const DriveImage& d) {
        return !enabled(d) || cia402::has(d.statusword, Statusword::SetPointAcknowledge);
      },
      remaining(), true, [self, i, node](WatchEnd end) {
        if (self->detached_ || !self->judge(i, end, "set-point acknowledge (bit 12)"))
          return;
        self->axes_[i].report.started = self->m_.executor_.now() - self->edge_at_;
        self->m_.write_controlword(node, kEnableOperation, [self, i](const Failure& f) {
          if (self->detached_ || self->ended_)
            return;
          if (f)
            return self->fail(f);
          self->arrived(i);
        });
      });
}

// Every TPDO after the acknowledge shows the new set-point's state, so bit 12
// = 0 with bit 10 = 1 is this set-point reached, never the previous one.
void Master::MoveRun::arrived(std::size_t i) {
  auto self = shared_from_this();
  m_.watch(
      axes_[i].request.node,
      [](const DriveImage& d) {
        return !enabled(d) || (!cia402::has(d.statusword, Statusword::SetPointAcknowledge) &&
                               cia402::has(d.statusword, Statusword::TargetReached));
      },
      remaining(), true, [self, i](WatchEnd end) {
        if (self->detached_ || !self->judge(i, end, "target reached (bit 10)"))
          return;
        auto& a = self->axes_[i];
        a.arrived = true;
        a.report.arrival = self->m_.executor_.now() - self->edge_at_;
        a.report.position = self->m_.image_->drive(a.request.node)->position_actual;
        if (--self->open_ == 0)
          self->finish();
      });
}

bool Master::MoveRun::judge(std::size_t i, WatchEnd end, std::string_view waiting_for,
                            bool require_enabled) {
  if (ended_)
    return false;
  const std::uint8_t node = axes_[i].request.node;
  if (auto failure = move_watch_failure(
          end, node, m_.axis_label(node), waiting_for, timeout_, *m_.image_->drive(node),
          require_enabled,
          "check the drive's profile parameters and its following error window (0x6065)")) {
    fail(std::move(*failure));
    return false;
  }
  return true;
}

canopen::Duration Master::MoveRun::remaining() const {
  return time_left(timeout_, started_, m_.executor_.now());
}

// The axes still moving are halted (bit 8) so that none runs on alone.
void Master::MoveRun::fail(Failure failure) {
  if (ended_)
    return;
  report_.failure = m_.bus_judged(std::move(failure), started_);
  m_.logger_->error("move failed: {}", report_.failure.text());
  if (edge_at_ != canopen::TimePoint{}) {
    for (const auto& a : axes_) {
      if (!a.arrived)
        m_.write_controlword(a.request.node, kHalt, [](const Failure&) {});
    }
  }
  finish();
}

void Master::MoveRun::finish() {
  if (ended_)
    return;
  ended_ = true;
  report_.duration = m_.executor_.now() - started_;
  for (const auto& a : axes_)
    report_.axes.push_back(a.report);
  report_.start_spread = spread(report_.axes, &AxisMoveReport::started);
  report_.arrival_spread = spread(report_.axes, &AxisMoveReport::arrival);
  auto self = shared_from_this();
  auto& runs = m_.moves_;
  runs.erase(std::remove(runs.begin(), runs.end(), self), runs.end());
  done_(report_);
}

}  // namespace master
