// Touch-probe homing driven by the master (the sequence is in master.hpp's
// header comment; docs/HOMING.md, "Touch probe homing" and method 37). The drive only moves in
// profile velocity and latches; the master decides where home is, and lets
// homing method 37 make that point read the home offset without a motion.

#include <algorithm>
#include <cmath>
#include <limits>

#include "cia402/homing_geometry.hpp"
#include "cia402/objects.hpp"
#include "cia402/touch_probe_bits.hpp"
#include "master_runs.hpp"

namespace master {

using cia402::DigitalInput;
using cia402::DriveState;
using cia402::Statusword;
using cia402::TouchProbeFunction;
using cia402::TouchProbeStatus;
namespace od402 = cia402::od;

namespace {

constexpr std::uint16_t kEnableOperation = cia402::kControlwordEnableOperation;
// Stops the profile velocity motion, the axis stays enabled.
constexpr std::uint16_t kHalt = cia402::with_halt(kEnableOperation);
constexpr std::uint16_t kHomingStart = cia402::kControlwordHomingStart;
constexpr std::int8_t kProfileVelocity = 3;
constexpr std::int8_t kHoming = 6;
constexpr std::int8_t kCurrentPosition = 37;  // docs/HOMING.md: home = the current position

constexpr std::uint16_t probe_on_switch(bool rising) {
  return cia402::bit(TouchProbeFunction::Enable) |
         cia402::bit(TouchProbeFunction::SourceDigitalInput) |
         cia402::bit(rising ? TouchProbeFunction::RisingEdge : TouchProbeFunction::FallingEdge);
}
constexpr std::uint16_t kProbeOnIndex = cia402::bit(TouchProbeFunction::Enable) |
                                        cia402::bit(TouchProbeFunction::SourceIndex) |
                                        cia402::bit(TouchProbeFunction::RisingEdge);

const char* direction_text(int d) { return d > 0 ? "positive" : "negative"; }

}  // namespace

void Master::home_by_touch_probe(const ProbeHomeRequest& request, Done<AxisHomeReport> done) {
  if (homings_.count(request.node) != 0 || probe_homings_.count(request.node) != 0) {
    post([this, request, done] {
      AxisHomeReport r;
      r.node = request.node;
      r.procedure = "touch probe";
      r.failure = Failure{FailureKind::BadArgument, request.node,
                          fmt::format("{}: a homing is already running", axis_label(request.node)),
                          "wait for it to finish"};
      done(r);
    });
    return;
  }
  auto run = std::make_shared<ProbeHomingRun>(*this, request, std::move(done));
  probe_homings_[request.node] = run;
  post([run] { run->start(); });
}

Master::ProbeHomingRun::ProbeHomingRun(Master& master, ProbeHomeRequest request,
                                       Done<AxisHomeReport> done)
    : m_(master), request_(request), done_(std::move(done)), axis_(master.axis(request.node)) {
  report_.node = request_.node;
  report_.procedure = "touch probe";
  report_.method = kCurrentPosition;
  if (axis_ == nullptr)
    return;
  const auto& h = axis_->homing;
  report_.axis = axis_->name;
  search_speed_ = request_.search_velocity.value_or(h.switch_search_speed);
  creep_speed_ = request_.creep_velocity.value_or(h.zero_search_speed);
  acceleration_ = request_.acceleration.value_or(h.acceleration);
  period_ = axis_->counts_per_motor_revolution();
  // The timeout of the drive method that takes the same path (3 or 4 ...), else of method 3.
  std::int8_t equivalent = 3;
  for (std::int8_t m = 3; m <= 14; ++m) {
    const auto g = probe_geometry_for_method(m);
    if (g && g->direction == request_.direction &&
        g->switch_rising_edge == request_.switch_rising_edge && g->final_direction == df()) {
      equivalent = m;
      break;
    }
  }
  report_.timeout = request_.timeout.value_or(homing_timeout(*axis_, equivalent));
  // It homes where that method does, on the index: the same home offset.
  home_offset_ = request_.home_offset.value_or(cia402::home_offset_for(*axis_, equivalent));
  // Seen moving `direction`, the near edge faces -direction, the far one +direction;
  // crossing it moving toward the outside is leaving (active -> inactive).
  const int facing = request_.switch_rising_edge ? -request_.direction : request_.direction;
  entering_ = df() != facing;
}

void Master::ProbeHomingRun::start() {
  started_ = m_.executor_.now();
  const std::uint8_t node = request_.node;
  const std::string who = m_.axis_label(node);
  if (axis_ == nullptr) {
    return fail(Failure{FailureKind::BadArgument, node,
                        fmt::format("node {} is not an axis of {}", node, m_.robot_.source),
                        "name a configured axis (`ds402-master status` lists them)"});
  }
  if (request_.direction != 1 && request_.direction != -1) {
    return fail(Failure{
        FailureKind::BadArgument, node,
        fmt::format("{}: touch-probe homing needs a search direction of +1 or -1, not {} (the "
                    "configured method {} has no touch-probe form)",
                    who, request_.direction, axis_->homing.method),
        "give --direction +1 or -1, or configure one of the switch + index methods 3-14"});
  }
  if (request_.final_direction != 0 && request_.final_direction != 1 &&
      request_.final_direction != -1) {
    return fail(Failure{FailureKind::BadArgument, node,
                        fmt::format("{}: final direction {} is not +1, -1 or 0", who,
                                    request_.final_direction),
                        "give +1, -1, or 0 for the search direction"});
  }
  const auto positive = [](double v) { return std::isfinite(v) && v >= 1.0 && v <= 2.0e9; };
  if (!positive(search_speed_) || !positive(creep_speed_) || !positive(acceleration_)) {
    return fail(Failure{
        FailureKind::BadArgument, node,
        fmt::format("{}: search velocity {}, creep velocity {} and acceleration {} must each be "
                    "between 1 and 2e9 (counts/s, counts/s^2)",
                    who, search_speed_, creep_speed_, acceleration_),
        "check 0x6099:1, 0x6099:2 and 0x609A of the axis's homing settings"});
  }
  m_.logger_->info(
      "{}: touch-probe homing: search {} at {} counts/s, home on the first index after the {} "
      "edge crossed {} at {} counts/s (time-out {})",
      who, direction_text(request_.direction), search_speed_,
      request_.switch_rising_edge ? "near" : "far", direction_text(df()), creep_speed_,
      seconds_text(report_.timeout));
  prepare();
}

// ---- steps --------------------------------------------------------------------

// pv, the ramps, velocity 0, the probe off, Operation enabled, at standstill.
void Master::ProbeHomingRun::prepare() {
  phase_ = Phase::Prepare;
  auto self = shared_from_this();
  set_mode(kProfileVelocity, [self] {
    const auto a = static_cast<std::uint32_t>(std::llround(self->acceleration_));
    self->write<std::uint32_t>(od402::k6083_profile_acceleration, 0, a, [self, a] {
      self->write<std::uint32_t>(od402::k6084_profile_deceleration, 0, a, [self] {
        self->write<std::int32_t>(od402::k60ff_target_velocity, 0, 0, [self] {
          self->write_probe(0, [self] {
            self->m_.drive_to(self->request_.node, DriveState::OperationEnabled,
                              [self](const Failure& f) {
                                if (self->detached_)
                                  return;
                                if (f)
                                  return self->fail(f);
                                self->stop([self] {
                                  // TPDO3 comes on a change only: at rest, ask once.
                                  self->read<std::uint32_t>(
                                      od402::k60fd_digital_inputs, 0,
                                      [self](std::uint32_t in) { self->search(in); });
                                });
                              });
          });
        });
      });
    });
  });
}

// Onto the switch: at Vsw in `direction` until it is active, stop; creep back
// if the stop carried the axis through a narrow cam.
void Master::ProbeHomingRun::search(std::uint32_t inputs) {
  phase_ = Phase::Search;
  auto self = shared_from_this();
  if (cia402::has(inputs, DigitalInput::HomeSwitch)) {
    return approach();
  }
  const int s = request_.direction;
  move(s, search_speed_, [self, s] {
    self->wait_inputs(
        [](std::uint32_t in) { return cia402::has(in, DigitalInput::HomeSwitch); },
        [self, s] {
          self->stop([self, s] {
            if (self->home_switch())
              return self->approach();
            self->move(-s, self->creep_speed_, [self] {
              self->wait_inputs(
                  [](std::uint32_t in) { return cia402::has(in, DigitalInput::HomeSwitch); },
                  [self] { self->stop([self] { self->approach(); }); });
            });
          });
        });
  });
}

// On the switch, at rest: cross E moving Df at Vz with touch probe 1 armed on
// E's transition. Entering E needs the axis outside first.
void Master::ProbeHomingRun::approach() {
  phase_ = Phase::Approach;
  auto self = shared_from_this();
  const auto cross = [self] {
    const bool rising = self->entering_;
    self->write_probe(0, [self, rising] {
      self->write_probe(probe_on_switch(rising), [self, rising] {
        self->move(self->df(), self->creep_speed_, [self, rising] {
          self->wait_inputs(
              [rising](std::uint32_t in) {
                return cia402::has(in, DigitalInput::HomeSwitch) == rising;
              },
              [self] { self->read_edge(); });
        });
      });
    });
  };
  if (!entering_)
    return cross();
  move(-df(), creep_speed_, [self, cross] {
    self->wait_inputs(
        [](std::uint32_t in) { return !cia402::has(in, DigitalInput::HomeSwitch); },
        [self, cross] { self->stop(cross); });
  });
}

// The TPDO showed the switch change; the probe latched it before that.
void Master::ProbeHomingRun::read_edge() {
  auto self = shared_from_this();
  const auto stored = entering_ ? TouchProbeStatus::RisingEdgeStored
                                : TouchProbeStatus::FallingEdgeStored;
  read<std::uint16_t>(od402::k60b9_touch_probe_status, 0, [self, stored](std::uint16_t status) {
    if ((status & cia402::bit(stored)) == 0) {
      return self->fail(Failure{
          FailureKind::HomingError, self->request_.node,
          fmt::format("{}: the home switch changed (0x60FD) but touch probe 1 latched nothing "
                      "(0x60B9 = 0x{:04X})",
                      self->m_.axis_label(self->request_.node), status),
          "wire touch probe 1's input to the home switch (0x60B8 source 00), or home with the "
          "drive's method instead of --touch-probe"});
    }
    const std::uint16_t index = self->entering_ ? od402::k60ba_touch_probe_1_positive_edge
                                                : od402::k60bb_touch_probe_1_negative_edge;
    self->read<std::int32_t>(index, 0, [self](std::int32_t e) {
      self->edge_ = e;
      self->m_.logger_->debug("{}: home switch edge latched at {}",
                              self->m_.axis_label(self->request_.node), e);
      self->arm_index();
    });
  });
}

// Still moving Df at Vz: touch probe 1 on the index; one index period past the
// arming point an index has passed for sure.
void Master::ProbeHomingRun::arm_index() {
  phase_ = Phase::Index;
  auto self = shared_from_this();
  write_probe(0, [self] {
    self->write_probe(kProbeOnIndex, [self] {
      const DriveImage* d = self->m_.image_->drive(self->request_.node);
      // The image lags the axis (which moves on, Df): P + P/4 past it covers the lag.
      self->wait_travel(d->position_actual, self->period_ + self->period_ / 4,
                        [self] { self->read_index(); });
    });
  });
}

void Master::ProbeHomingRun::read_index() {
  auto self = shared_from_this();
  read<std::uint16_t>(od402::k60b9_touch_probe_status, 0, [self](std::uint16_t status) {
    const std::string who = self->m_.axis_label(self->request_.node);
    if ((status & cia402::bit(TouchProbeStatus::RisingEdgeStored)) == 0) {
      return self->fail(Failure{
          FailureKind::HomingError, self->request_.node,
          fmt::format("{}: no index pulse within {} counts (one index period) after the home "
                      "switch edge (0x60B9 = 0x{:04X})",
                      who, self->period_ + self->period_ / 4, status),
          "check the encoder's index (Z) signal and the encoder lines of the configuration"});
    }
    self->read<std::int32_t>(
        od402::k60ba_touch_probe_1_positive_edge, 0, [self, who](std::int32_t z) {
          const int d = self->df();
          const std::int64_t e = self->edge_;
          if ((z - e) * d <= 0) {
            return self->fail(Failure{
                FailureKind::HomingError, self->request_.node,
                fmt::format("{}: the index latch {} does not lie after the switch edge {} in "
                            "the {} direction",
                            who, z, e, direction_text(d)),
                "check that the encoder counts up in the positive direction"});
          }
          // The index pulses are P apart: the first one after e is where the
          // drive's own method homes, even if it passed before the probe was armed.
          std::int64_t home = z;
          while ((home - self->period_ * d - e) * d > 0)
            home -= self->period_ * d;
          if (home != z) {
            self->m_.logger_->debug(
                "{}: index at {} passed before the probe was armed (latched {}): home {}", who,
                home, z, home);
          }
          self->index_seen_ = true;
          self->report_.index_distance = judge_index_distance(
              (home - e) * d, self->period_, self->axis_->homing.index_margin_fraction);
          self->stop([self, home] { self->rebase(home); });
        });
  });
}

// At standstill C: method 37 with 0x607C = C - h + home offset makes h read the home offset.
void Master::ProbeHomingRun::rebase(std::int64_t home) {
  phase_ = Phase::Rebase;
  auto self = shared_from_this();
  read<std::int32_t>(od402::k6064_position_actual_value, 0, [self, home](std::int32_t c) {
    const std::int64_t offset = std::int64_t{c} - home + self->home_offset_;
    if (offset < std::numeric_limits<std::int32_t>::min() ||
        offset > std::numeric_limits<std::int32_t>::max()) {
      return self->fail(Failure{
          FailureKind::BadArgument, self->request_.node,
          fmt::format("{}: standing at {} with the home at {}, the home offset {} cannot be set "
                      "(0x607C would be {}, beyond I32)",
                      self->m_.axis_label(self->request_.node), c, home, self->home_offset_,
                      offset),
          "use a smaller home offset"});
    }
    self->set_position(static_cast<std::int32_t>(offset));
  });
}

void Master::ProbeHomingRun::set_position(std::int32_t offset) {
  auto self = shared_from_this();
  set_mode(kHoming, [self, offset] {
    self->write<std::int8_t>(od402::k6098_homing_method, 0, kCurrentPosition, [self, offset] {
      self->write<std::int32_t>(od402::k607c_home_offset, 0, offset, [self] {
        self->write<std::uint16_t>(od402::k6040_controlword, 0, kEnableOperation, [self] {
          self->write<std::uint16_t>(od402::k6040_controlword, 0, kHomingStart, [self] {
            // Method 37 completes in the control cycle that takes the edge (docs/HOMING.md):
            // any TPDO after the confirmation shows the result.
            self->m_.watch(
                self->request_.node,
                [](const DriveImage& d) {
                  return cia402::has(d.statusword, Statusword::TargetReached) ||
                         cia402::has(d.statusword, Statusword::HomingError);
                },
                self->m_.options_.state_timeout, false, [self](WatchEnd end) {
                  if (self->detached_ || !self->judge(end, "homing method 37"))
                    return;
                  const auto sw = self->m_.image_->drive(self->request_.node)->statusword;
                  if (!cia402::has(sw, Statusword::HomingAttained) ||
                      cia402::has(sw, Statusword::HomingError)) {
                    return self->fail_with_fault(
                        FailureKind::HomingError,
                        fmt::format("{}: homing method 37 (current position) did not complete "
                                    "(statusword 0x{:04X})",
                                    self->m_.axis_label(self->request_.node), sw),
                        "check that the drive supports method 37 (0x60E3)");
                  }
                  self->restore();
                });
          });
        });
      });
    });
  });
}

// Bit 4 low; 0x607C and 0x6098 back to the configuration; the probe off; what it reads now.
void Master::ProbeHomingRun::restore() {
  auto self = shared_from_this();
  const auto& h = axis_->homing;
  write<std::uint16_t>(od402::k6040_controlword, 0, kEnableOperation, [self, h] {
    self->write<std::int32_t>(od402::k607c_home_offset, 0, cia402::home_offset_for(*self->axis_, h.method), [self, h] {
      self->write<std::int8_t>(od402::k6098_homing_method, 0, h.method, [self] {
        self->write_probe(0, [self] {
          self->read<std::int32_t>(
              od402::k6064_position_actual_value, 0, [self](std::int32_t position) {
                self->report_.home_offset_counts = self->home_offset_;
                self->report_.home_offset_deg = degrees_of(self->axis_, self->home_offset_);
                self->report_.position_counts = position;
                self->report_.position_deg = degrees_of(self->axis_, position);
                self->report_.complete = true;
                self->finish();
              });
        });
      });
    });
  });
}

// ---- primitives ---------------------------------------------------------------

void Master::ProbeHomingRun::set_mode(std::int8_t mode, Next next) {
  auto self = shared_from_this();
  write<std::int8_t>(od402::k6060_modes_of_operation, 0, mode, [self, mode, next] {
    self->m_.watch(
        self->request_.node,
        [mode](const DriveImage& d) { return d.has_mode() && d.mode_display == mode; },
        self->m_.options_.state_timeout, true, [self, mode, next](WatchEnd end) {
          if (self->detached_)
            return;
          if (end == WatchEnd::Timeout) {
            return self->fail(Failure{
                FailureKind::StateTimeout, self->request_.node,
                fmt::format("{}: modes of operation display did not show {} within {}",
                            self->m_.axis_label(self->request_.node), mode,
                            seconds_text(self->m_.options_.state_timeout)),
                "check that the drive supports profile velocity (3) and homing (6) "
                "(0x6502 bits 2 and 5)"});
          }
          // Before drive_to() the drive need not be enabled yet.
          if (self->judge(end, "the mode change", false))
            next();
        });
  });
}

// 0x60FF first, then halt off: the drive takes the velocity when halt is released.
void Master::ProbeHomingRun::move(int direction, double speed, Next next) {
  if (halted_) {
    return fail(Failure{FailureKind::Halted, request_.node,
                        fmt::format("{}: not homed: {}", m_.axis_label(request_.node), *halted_),
                        "home the axis again once the other axis is fixed"});
  }
  auto self = shared_from_this();
  const auto v = static_cast<std::int32_t>(std::llround(speed) * direction);
  write<std::int32_t>(od402::k60ff_target_velocity, 0, v, [self, direction, next] {
    self->write<std::uint16_t>(od402::k6040_controlword, 0, kEnableOperation,
                               [self, direction, next] {
                                 self->moving_ = direction;
                                 next();
                               });
  });
}

// Halt (bit 8) with the profile deceleration; with halt, bit 10 = standstill.
void Master::ProbeHomingRun::stop(Next next) {
  auto self = shared_from_this();
  m_.write_controlword(request_.node, kHalt, [self, next](const Failure& f) {
    if (self->detached_)
      return;
    if (f)
      return self->fail(f);
    self->moving_ = 0;
    self->m_.watch(
        self->request_.node,
        [](const DriveImage& d) { return cia402::has(d.statusword, Statusword::TargetReached); },
        self->remaining(), false, [self, next](WatchEnd end) {
          if (self->detached_ || !self->judge(end, "standstill"))
            return;
          if (self->halted_) {
            return self->fail(
                Failure{FailureKind::Halted, self->request_.node,
                        fmt::format("{}: not homed: {}", self->m_.axis_label(self->request_.node),
                                    *self->halted_),
                        "home the axis again once the other axis is fixed"});
          }
          next();
        });
  });
}

// Until `until` holds for 0x60FD; a limit switch ahead ends the run.
void Master::ProbeHomingRun::wait_inputs(InputsPredicate until, Next next) {
  auto self = shared_from_this();
  const auto limit_ahead = [self](std::uint32_t in) {
    return (self->moving_ > 0 && cia402::has(in, DigitalInput::PositiveLimitSwitch)) ||
           (self->moving_ < 0 && cia402::has(in, DigitalInput::NegativeLimitSwitch));
  };
  // 0x60FD is known once a TPDO3 came (it comes on every change); before, the
  // image's inputs are not the drive's.
  const DriveImage* image = m_.image_->drive(request_.node);
  m_.watch(
      request_.node,
      [self, until, limit_ahead](const DriveImage& d) {
        const auto state = cia402::decode_state(d.statusword);
        const bool known = d.received[2] > 0;
        return self->halted_ || !state || *state != DriveState::OperationEnabled ||
               (known && (until(d.digital_inputs) || limit_ahead(d.digital_inputs)));
      },
      remaining(), image != nullptr && image->received[2] > 0, [self, until, limit_ahead, next](WatchEnd end) {
        if (self->detached_ || !self->judge(end, "the home switch"))
          return;
        const std::uint32_t in = self->m_.image_->drive(self->request_.node)->digital_inputs;
        if (self->halted_)
          return self->stop([] {});  // stop() reports Halted at standstill
        if (until(in))
          return next();
        if (limit_ahead(in)) {
          return self->fail(Failure{
              FailureKind::HomingError, self->request_.node,
              fmt::format("{}: the {} limit switch became active before the home switch edge "
                          "(0x60FD = 0x{:08X})",
                          self->m_.axis_label(self->request_.node),
                          direction_text(self->moving_), in),
              "search toward the home switch: give the other --direction (touch-probe homing "
              "does not reverse at a limit)"});
        }
      });
}

// Until the position (TPDO2) is `distance` past `from` in Df.
void Master::ProbeHomingRun::wait_travel(std::int64_t from, std::int64_t distance, Next next) {
  auto self = shared_from_this();
  const int d = df();
  m_.watch(
      request_.node,
      [self, from, distance, d](const DriveImage& i) {
        const auto state = cia402::decode_state(i.statusword);
        return self->halted_ || !state || *state != DriveState::OperationEnabled ||
               (std::int64_t{i.position_actual} - from) * d >= distance;
      },
      remaining(), false, [self, next](WatchEnd end) {
        if (self->detached_ || !self->judge(end, "the index pulse"))
          return;
        if (self->halted_)
          return self->stop([] {});
        next();
      });
}

void Master::ProbeHomingRun::write_probe(std::uint16_t function, Next next) {
  write<std::uint16_t>(od402::k60b8_touch_probe_function, 0, function, std::move(next));
}

template <class T>
void Master::ProbeHomingRun::write(std::uint16_t index, std::uint8_t sub, T value, Next next) {
  auto self = shared_from_this();
  const auto done = [self, next = std::move(next)](const Failure& f) {
    if (self->detached_)
      return;
    if (f)
      return self->fail(f);
    next();
  };
  if (index == od402::k6040_controlword)
    m_.write_controlword(request_.node, static_cast<std::uint16_t>(value), done);
  else if (index == od402::k6098_homing_method)
    m_.write_homing_method(request_.node, static_cast<std::int8_t>(value), done);
  else
    m_.write_value<T>(request_.node, index, sub, value, done);
}

template <class T>
void Master::ProbeHomingRun::read(std::uint16_t index, std::uint8_t sub,
                                  std::function<void(T)> next) {
  auto self = shared_from_this();
  m_.read_value<T>(request_.node, index, sub, [self, next](const Failure& f, T value) {
    if (self->detached_)
      return;
    if (f)
      return self->fail(f);
    next(value);
  });
}

bool Master::ProbeHomingRun::home_switch() const {
  const DriveImage* d = m_.image_->drive(request_.node);
  return d != nullptr && cia402::has(d->digital_inputs, DigitalInput::HomeSwitch);
}

canopen::Duration Master::ProbeHomingRun::remaining() const {
  return std::max(report_.timeout - (m_.executor_.now() - started_), canopen::Duration{0});
}

bool Master::ProbeHomingRun::judge(WatchEnd end, std::string_view waiting_for,
                                   bool require_enabled) {
  const std::uint8_t node = request_.node;
  const std::string who = m_.axis_label(node);
  switch (end) {
    case WatchEnd::BootUp:
      fail(Failure{FailureKind::NodeReset, node,
                   fmt::format("{}: boot-up during touch-probe homing: the drive was reset or "
                               "lost power, its position is no longer referenced",
                               who),
                   "check the drive's power supply, then bring the network up and home again"});
      return false;
    case WatchEnd::Lost:
      fail(Failure{FailureKind::NodeLost, node,
                   fmt::format("{}: lost during touch-probe homing (no TPDO for {} or heartbeat "
                               "timeout)",
                               who, seconds_text(m_.image_->lost_after())),
                   "check the drive's power and CAN cabling, then home again"});
      return false;
    case WatchEnd::Timeout:
      fail(Failure{FailureKind::HomingTimeout, node,
                   fmt::format("{}: touch-probe homing did not finish within {} (waiting for {}); "
                               "the axis was halted",
                               who, seconds_text(report_.timeout), waiting_for),
                   "if the axis is only slow, give more time with --timeout SECONDS or "
                   "homing.timeout_s; otherwise check --direction and that the home switch is "
                   "wired"});
      return false;
    case WatchEnd::Satisfied:
      break;
  }
  if (!require_enabled)
    return true;
  const std::uint16_t sw = m_.image_->drive(node)->statusword;
  const auto state = cia402::decode_state(sw);
  if (state && (*state == DriveState::Fault || *state == DriveState::FaultReactionActive)) {
    fail_with_fault(FailureKind::DriveFault, fmt::format("{}: fault during homing", who),
                    "remove the cause, then home again (the master resets the fault first)");
    return false;
  }
  if (!state || *state != DriveState::OperationEnabled) {
    fail(Failure{FailureKind::HomingInterrupted, node,
                 fmt::format("{}: left Operation enabled during homing: {} (statusword 0x{:04X})",
                             who, state ? cia402::to_string(*state) : "no valid state", sw),
                 "check for a quick stop or a disable from another master, then home again"});
    return false;
  }
  return true;
}

HomingProgress Master::ProbeHomingRun::progress() const {
  HomingProgress p;
  p.node = request_.node;
  p.procedure = report_.procedure;
  p.switch_seen = switch_seen_;
  p.index_seen = index_seen_;
  p.elapsed = m_.executor_.now() - started_;
  switch (phase_) {
    case Phase::Prepare:
      p.phase = "prepare";
      break;
    case Phase::Search:
      p.phase = "search";
      break;
    case Phase::Approach:
      p.phase = "approach";
      break;
    case Phase::Index:
      p.phase = "index";
      break;
    case Phase::Rebase:
    case Phase::Finished:
      p.phase = "set home";
      break;
  }
  return p;
}

void Master::ProbeHomingRun::observe(const DriveImage& image) {
  if (phase_ != Phase::Prepare && cia402::has(image.digital_inputs, DigitalInput::HomeSwitch))
    switch_seen_ = true;
}

void Master::ProbeHomingRun::halt(std::string reason) {
  if (phase_ == Phase::Finished || phase_ == Phase::Rebase || halted_)
    return;
  halted_ = std::move(reason);
  m_.write_controlword(request_.node, kHalt, [](const Failure&) {});
}

void Master::ProbeHomingRun::fail_with_fault(FailureKind kind, std::string message,
                                             std::string hint) {
  auto self = shared_from_this();
  m_.read_fault(request_.node, [self, kind, message = std::move(message), hint = std::move(hint)](
                                   std::uint16_t, std::string fault) {
    if (self->detached_)
      return;
    self->report_.fault_text = fault;
    self->fail(Failure{kind, self->request_.node, fmt::format("{}: {}", message, fault), hint});
  });
}

void Master::ProbeHomingRun::fail(Failure failure) {
  if (phase_ == Phase::Finished)
    return;
  // The drive keeps its profile velocity until told otherwise: stop it.
  if (phase_ == Phase::Search || phase_ == Phase::Approach || phase_ == Phase::Index)
    m_.write_controlword(request_.node, kHalt, [](const Failure&) {});
  report_.failure = m_.bus_judged(std::move(failure), started_);
  finish();
}

void Master::ProbeHomingRun::finish() {
  if (phase_ == Phase::Finished)
    return;
  phase_ = Phase::Finished;
  report_.duration = m_.executor_.now() - started_;
  const auto it = m_.probe_homings_.find(request_.node);
  if (it != m_.probe_homings_.end() && it->second.get() == this)
    m_.probe_homings_.erase(it);
  m_.homing_ended(progress(), report_);
  if (!detached_ && done_)
    done_(report_);
}

}  // namespace master
