// Coordinated move in cyclic synchronous position (master/motion.hpp,
// IEC 61800-7-201 §6.6): the master is the SYNC producer (CiA 301 §7.2.5)
// and the trajectory generator; the drives only follow 0x607A, taken on each
// SYNC from a synchronous RPDO (CiA 301 §7.2.2.2, transmission type 1).

#include <algorithm>
#include <cmath>

#include "canopen/od_communication.hpp"
#include "cia402/objects.hpp"
#include "motion_runs.hpp"

namespace master {

using cia402::DriveState;
namespace od402 = cia402::od;
namespace co = canopen::od;

namespace {

constexpr std::uint16_t kEnableOperation = 0x000F;
constexpr std::uint16_t kHalt = 0x010F;
constexpr std::int8_t kCyclicSynchronousPosition = 8;
// The drive's RPDO2 (default map: 0x6040, 0x607A; COB-ID 0x300 + n) and its
// transmission types: 1 = synchronous, every SYNC; 255 = event driven (default).
constexpr std::uint16_t k1401_rpdo2_communication = 0x1401;
constexpr std::uint8_t kSynchronousEverySync = 1;
constexpr std::uint8_t kSynchronousEverySecondSync = 2;
// The drive's TPDO2 (0x6041, 0x6064) and TPDO4 (0x6041, 0x606C).
constexpr std::uint16_t k1801_tpdo2_communication = 0x1801;
constexpr std::uint16_t k1803_tpdo4_communication = 0x1803;
constexpr std::uint8_t kEventDriven = 255;
constexpr std::uint32_t kRpdo2Base = 0x300;
// 0x1005 with bit 30 "this device generates SYNC" and the default COB-ID 0x080.
constexpr std::uint32_t kSyncProducerCobId = 0x4000'0080;

}  // namespace

void Master::move_cyclic(const CyclicMoveRequest& request, Done<MoveReport> done) {
  auto run = std::make_shared<CyclicMoveRun>(*this, request, std::move(done));
  cyclic_moves_.push_back(run);
  post([run] { run->start(); });
}

Master::CyclicMoveRun::CyclicMoveRun(Master& master, CyclicMoveRequest request,
                                     Done<MoveReport> done)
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
  window_.assign(axes_.size(), 0);
}

void Master::CyclicMoveRun::detach() {
  detached_ = true;
  stop_sync();
}

void Master::CyclicMoveRun::start() {
  started_ = m_.executor_.now();
  if (axes_.empty()) {
    return fail(Failure{FailureKind::BadArgument, 0, "a move without axes",
                        "name at least one axis and its target"});
  }
  if (request_.cycle < std::chrono::milliseconds(1)) {
    return fail(Failure{FailureKind::BadArgument, 0,
                        fmt::format("cycle {} is shorter than 1 ms", seconds_text(request_.cycle)),
                        "use a SYNC cycle of 1 ms or more (2 ms is the default)"});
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
  duration_s_ = quintic_duration(distances, velocities, accelerations);
  report_.planned = std::chrono::duration_cast<canopen::Duration>(
      std::chrono::duration<double>(duration_s_));
  timeout_ = request_.timeout.value_or(2 * report_.planned + std::chrono::seconds(2));
  m_.logger_->info("move of {} axes in cyclic synchronous position, SYNC every {}, planned {}",
                   axes_.size(), seconds_text(request_.cycle), seconds_text(report_.planned));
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

// 0x6067 read (the arrival window); RPDO2 synchronous; 0x607A = where the
// axis stands (mode 8 takes it at once); 0x6060 = 8; Operation enabled.
std::vector<Step> Master::CyclicMoveRun::preparation(std::size_t i) {
  auto self = shared_from_this();
  const std::uint8_t node = axes_[i].request.node;
  return {
      [self, node, i](FailureDone next) {
        self->m_.read_value<std::uint32_t>(node, od402::k6067_position_window, 0,
                                           [self, i, next](const Failure& f, std::uint32_t w) {
                                             self->window_[i] = w;
                                             next(f);
                                           });
      },
      [self, node](FailureDone next) {
        self->m_.write_value<std::uint8_t>(node, k1401_rpdo2_communication,
                                           co::kPdoTransmissionType, kSynchronousEverySync,
                                           std::move(next));
      },
      // Position and velocity on SYNC instead of on every change: five moving
      // axes would send 10,000 TPDOs/s, more than 1 Mbit/s carries beside
      // the cycle's SYNC and RPDOs (the lowest-priority node starved and was
      // "lost"). TPDO4 (velocity) on every second SYNC.
      [self, node](FailureDone next) {
        self->m_.write_value<std::uint8_t>(node, k1801_tpdo2_communication,
                                           co::kPdoTransmissionType, kSynchronousEverySync,
                                           std::move(next));
      },
      [self, node](FailureDone next) {
        self->m_.write_value<std::uint8_t>(node, k1803_tpdo4_communication,
                                           co::kPdoTransmissionType, kSynchronousEverySecondSync,
                                           std::move(next));
      },
      [self, node, start = axes_[i].report.start](FailureDone next) {
        self->m_.write_value<std::int32_t>(node, od402::k607a_target_position, 0, start,
                                           std::move(next));
      },
      [self, node](FailureDone next) {
        self->m_.write_value<std::int8_t>(node, od402::k6060_modes_of_operation, 0,
                                          kCyclicSynchronousPosition, std::move(next));
      },
      [self, node, i](FailureDone next) {
        self->m_.watch(
            node,
            [](const DriveImage& d) {
              return d.has_mode() && d.mode_display == kCyclicSynchronousPosition;
            },
            self->m_.options_.state_timeout, true, [self, i, next](WatchEnd end) {
              if (self->detached_ || !self->judge(i, end, "0x6061 = 8 (cyclic synchronous position)", false))
                return;
              next(Failure{});
            });
      },
      [self, node](FailureDone next) {
        self->m_.drive_to(node, DriveState::OperationEnabled, std::move(next));
      },
  };
}

void Master::CyclicMoveRun::axis_ready(const Failure& failure) {
  if (ended_)
    return;
  if (failure)
    return fail(failure);
  if (--open_ == 0) {
    open_ = axes_.size();  // now: the axes still to arrive and be restored
    start_sync();
  }
}

void Master::CyclicMoveRun::start_sync() {
  const auto period_us = static_cast<std::uint32_t>(
      std::chrono::duration_cast<std::chrono::microseconds>(request_.cycle).count());
  sync_ = std::make_unique<canopen::SyncProducer>(kSyncProducerCobId, period_us, 0, m_.logger_);
  std::weak_ptr<CyclicMoveRun> weak = shared_from_this();
  sync_->on_sync([weak](const canopen::SyncEvent&) {
    if (auto self = weak.lock(); self && !self->detached_)
      self->on_sync();
  });
  m_.driver_.add(*sync_);
  sync_->set_active(true, m_.executor_.now());
  m_.driver_.poke();
  m_.logger_->info("cyclic move: axes in mode 8, SYNC producer on (COB-ID 0x080, every {})",
                   seconds_text(request_.cycle));
}

// SYNC k actuates what was sent after SYNC k - 1; after SYNC k the targets
// for the time of SYNC k + 1 go out. The last SYNC actuates the final target.
void Master::CyclicMoveRun::on_sync() {
  if (ended_)
    return;
  ++cycles_;
  const auto now = m_.executor_.now();
  if (cycles_ == 1)
    first_sync_ = now;
  if (last_cycle_ != 0) {
    if (cycles_ != last_cycle_)
      return;  // SYNC goes on (TPDO2 and TPDO4 are sent on it) until every axis stands
    // The final target is actuated: wait for each axis to stand on it.
    m_.logger_->info("cyclic move: final targets actuated at SYNC {}", cycles_);
    auto self = shared_from_this();
    m_.post([self] {
      for (std::size_t i = 0; i < self->axes_.size(); ++i)
        self->check_arrival(i);
    });
    return;
  }
  const double cycle_s = std::chrono::duration<double>(request_.cycle).count();
  const double t = static_cast<double>(cycles_) * cycle_s;  // time of SYNC k + 1 after SYNC 1
  const double s = duration_s_ > 0 ? quintic_blend(t / duration_s_) : 1.0;
  for (const auto& a : axes_) {
    const double target =
        a.report.start + s * (static_cast<double>(a.report.target) - a.report.start);
    const auto value = static_cast<std::int32_t>(std::lround(target));
    canopen::Frame f;
    f.id = kRpdo2Base + a.request.node;
    f.len = 6;
    f.data[0] = static_cast<std::uint8_t>(kEnableOperation & 0xFF);
    f.data[1] = static_cast<std::uint8_t>(kEnableOperation >> 8);
    const auto u = static_cast<std::uint32_t>(value);
    for (int b = 0; b < 4; ++b)
      f.data[static_cast<std::size_t>(2 + b)] = static_cast<std::uint8_t>(u >> (8 * b));
    m_.driver_.sink().send(f);
  }
  if (t >= duration_s_)
    last_cycle_ = cycles_ + 1;
  if (now - started_ > timeout_) {
    fail(Failure{FailureKind::StateTimeout, 0,
                 fmt::format("cyclic move did not end within its time-out ({})",
                             seconds_text(timeout_)),
                 "check the SYNC cycle and the axes' limits"});
  }
}

void Master::CyclicMoveRun::check_arrival(std::size_t i) {
  auto self = shared_from_this();
  const std::int64_t target = axes_[i].report.target;
  const std::int64_t window = window_[i];
  m_.watch(
      axes_[i].request.node,
      // Within 0x6067 of the final target and standing (0x606C = 0 in TPDO4).
      [target, window](const DriveImage& d) {
        return !enabled(d) || (std::abs(std::int64_t{d.position_actual} - target) <= window &&
                               d.received[3] > 0 && d.velocity_actual == 0);
      },
      remaining(), true, [self, i](WatchEnd end) {
        if (self->detached_ || !self->judge(i, end, "the final target within 0x6067"))
          return;
        auto& a = self->axes_[i];
        a.arrived = true;
        a.report.started = canopen::Duration{0};
        a.report.arrival = self->m_.executor_.now() - self->first_sync_;
        a.report.position = self->m_.image_->drive(a.request.node)->position_actual;
        if (--self->open_ > 0)
          return;
        self->stop_sync();
        self->open_ = self->axes_.size();
        for (std::size_t k = 0; k < self->axes_.size(); ++k)
          self->restore(k);
      });
}

// RPDO2 back to event driven (the default PDO set), so that later SDO- and
// PDO-driven modes behave as before the run. The drive stays in mode 8.
void Master::CyclicMoveRun::restore(std::size_t i) {
  auto self = shared_from_this();
  const std::uint8_t node = axes_[i].request.node;
  auto steps = std::make_shared<std::vector<Step>>();
  for (const std::uint16_t pdo : {k1401_rpdo2_communication, k1801_tpdo2_communication,
                                  k1803_tpdo4_communication}) {
    steps->push_back([self, node, pdo](FailureDone next) {
      self->m_.write_value<std::uint8_t>(node, pdo, co::kPdoTransmissionType, kEventDriven,
                                         std::move(next));
    });
  }
  run_steps(steps, 0, [self](const Failure& f) {
    if (self->detached_ || self->ended_)
      return;
    if (f)
      return self->fail(f);
    if (--self->open_ == 0)
      self->finish();
  });
}

bool Master::CyclicMoveRun::judge(std::size_t i, WatchEnd end, std::string_view waiting_for,
                                  bool require_enabled) {
  if (ended_)
    return false;
  const std::uint8_t node = axes_[i].request.node;
  if (auto failure = move_watch_failure(
          end, node, m_.axis_label(node), waiting_for, timeout_, *m_.image_->drive(node),
          require_enabled, "check the drive's following error window (0x6065) and the SYNC cycle")) {
    fail(std::move(*failure));
    return false;
  }
  return true;
}

canopen::Duration Master::CyclicMoveRun::remaining() const {
  return time_left(timeout_, started_, m_.executor_.now());
}

void Master::CyclicMoveRun::stop_sync() {
  if (!sync_)
    return;
  sync_->set_active(false, m_.executor_.now());
  m_.driver_.remove(*sync_);
  sync_.reset();
}

void Master::CyclicMoveRun::fail(Failure failure) {
  if (ended_)
    return;
  report_.failure = m_.bus_judged(std::move(failure), started_);
  m_.logger_->error("cyclic move failed: {}", report_.failure.text());
  auto self = shared_from_this();
  m_.post([self] { self->stop_sync(); });  // not from inside the producer's own callback
  if (cycles_ > 0) {
    for (const auto& a : axes_) {
      m_.write_controlword(a.request.node, kHalt, [](const Failure&) {});
      for (const std::uint16_t pdo : {k1401_rpdo2_communication, k1801_tpdo2_communication,
                                      k1803_tpdo4_communication}) {
        m_.write_value<std::uint8_t>(a.request.node, pdo, co::kPdoTransmissionType, kEventDriven,
                                     [](const Failure&) {});
      }
    }
  }
  finish();
}

void Master::CyclicMoveRun::finish() {
  if (ended_)
    return;
  ended_ = true;
  report_.duration = m_.executor_.now() - started_;
  for (const auto& a : axes_)
    report_.axes.push_back(a.report);
  report_.start_spread = spread(report_.axes, &AxisMoveReport::started);
  report_.arrival_spread = spread(report_.axes, &AxisMoveReport::arrival);
  auto self = shared_from_this();
  auto& runs = m_.cyclic_moves_;
  runs.erase(std::remove(runs.begin(), runs.end(), self), runs.end());
  done_(report_);
}

}  // namespace master
