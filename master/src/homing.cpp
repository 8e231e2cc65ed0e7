// Homing one axis with the drive's homing mode, and home-all (the paper's F8).
// The statusword is judged from the TPDOs (docs/HOMING.md, "Homing status bits"), never
// polled by SDO.

#include <algorithm>

#include "cia402/homing_geometry.hpp"
#include "cia402/objects.hpp"
#include "cia402/touch_probe_bits.hpp"
#include "master/drive_errors.hpp"
#include "master_runs.hpp"

namespace master {

using cia402::DriveState;
using cia402::Statusword;
namespace od402 = cia402::od;

namespace {

constexpr std::uint16_t kEnableOperation = cia402::kControlwordEnableOperation;
constexpr std::uint16_t kHomingStart = cia402::kControlwordHomingStart;
// Halt with bit 4 still set: a falling bit 4 would interrupt the homing instead.
constexpr std::uint16_t kHalt = cia402::with_halt(kHomingStart);

std::string homing_bits_text(std::uint16_t sw) {
  return fmt::format("bits 13,12,10 = {},{},{}", cia402::has(sw, Statusword::HomingError) ? 1 : 0,
                     cia402::has(sw, Statusword::HomingAttained) ? 1 : 0,
                     cia402::has(sw, Statusword::TargetReached) ? 1 : 0);
}

}  // namespace

void Master::home(const HomeRequest& request, Done<AxisHomeReport> done) {
  if (homings_.count(request.node) != 0 || probe_homings_.count(request.node) != 0) {
    post([this, request, done] {
      AxisHomeReport r;
      r.node = request.node;
      r.failure = Failure{FailureKind::BadArgument, request.node,
                          fmt::format("{}: a homing is already running", axis_label(request.node)),
                          "wait for it to finish"};
      done(r);
    });
    return;
  }
  auto run = std::make_shared<HomingRun>(*this, request, std::move(done));
  homings_[request.node] = run;
  post([run] { run->start(); });
}

void Master::halt(std::uint8_t node, std::string reason) {
  if (const auto it = homings_.find(node); it != homings_.end())
    it->second->halt(std::move(reason));
  else if (const auto p = probe_homings_.find(node); p != probe_homings_.end())
    p->second->halt(std::move(reason));
}

Master::HomingRun::HomingRun(Master& master, HomeRequest request, Done<AxisHomeReport> done)
    : m_(master), request_(request), done_(std::move(done)), axis_(master.axis(request.node)) {
  report_.node = request_.node;
  if (axis_ != nullptr) {
    report_.axis = axis_->name;
    report_.method = request_.method.value_or(axis_->homing.method);
    report_.procedure = fmt::format("CiA 402 method {}", report_.method);
    report_.timeout = request_.timeout.value_or(homing_timeout(*axis_, report_.method));
  }
}

void Master::HomingRun::start() {
  started_ = m_.executor_.now();
  if (axis_ == nullptr) {
    return fail(
        Failure{FailureKind::BadArgument, request_.node,
                fmt::format("node {} is not an axis of {}", request_.node, m_.robot_.source),
                "name a configured axis (`ds402-master status` lists them)"});
  }
  if (report_.method == 0 || !cia402::is_standard_homing_method(report_.method)) {
    return fail(Failure{FailureKind::BadArgument, request_.node,
                        fmt::format("{}: {} is not a CiA 402 homing method",
                                    m_.axis_label(request_.node), report_.method),
                        "use one of 1-14, 17-30, 33-35, 37"});
  }
  m_.logger_->info("{}: homing with method {} (time-out {})", m_.axis_label(request_.node),
                   report_.method, seconds_text(report_.timeout));
  set_mode();
}

bool Master::HomingRun::check_halt() {
  if (!halted_)
    return false;
  fail(Failure{FailureKind::Halted, request_.node,
               fmt::format("{}: not homed: {}", m_.axis_label(request_.node), *halted_),
               "home the axis again once the other axis is fixed"});
  return true;
}

// 0x6060 = 6 and 0x6061 = 6 seen in TPDO1.
void Master::HomingRun::set_mode() {
  phase_ = Phase::SetMode;
  auto self = shared_from_this();
  m_.write_value<std::int8_t>(
      request_.node, od402::k6060_modes_of_operation, 0,
      static_cast<std::int8_t>(cia402::OperationMode::Homing), [self](const Failure& f) {
        if (self->detached_)
          return;
        if (f)
          return self->fail(f);
        self->m_.watch(
            self->request_.node,
            [](const DriveImage& d) { return d.has_mode() && d.mode_display == 6; },
            self->m_.options_.state_timeout, true,
            [self](WatchEnd end) {
              if (self->detached_)
                return;
              if (end == WatchEnd::Satisfied)
                return self->wait_standstill();
              self->ended(end);
            });
      });
}

// A drive that has just reported a homing error (or was halted) may still be
// braking with 0x609A, and refuses 0x6098 until it stands (SDO abort
// 0x0800'0022): wait, bounded, for bit 10 (target reached) or velocity 0.
// On a time-out the write goes ahead and its abort, if any, says why.
void Master::HomingRun::wait_standstill() {
  const auto standing = [](const DriveImage& d) {
    const auto state = cia402::decode_state(d.statusword);
    if (!state || *state != DriveState::OperationEnabled)
      return true;  // not enabled: no motion to wait for
    if (cia402::has(d.statusword, Statusword::TargetReached))
      return true;
    return d.received[3] > 0 && d.velocity_actual == 0;  // TPDO4 carries 0x606C
  };
  auto self = shared_from_this();
  m_.watch(request_.node, standing, m_.options_.state_timeout, true, [self](WatchEnd end) {
    if (self->detached_)
      return;
    if (end == WatchEnd::BootUp || end == WatchEnd::Lost)
      return self->ended(end);
    self->write_method();
  });
}

// 0x607C first (CiA 402 homing mode: the home position is the position found
// plus the home offset), so that the home reads what a perfect homing of this
// method would find (cia402/homing_geometry.hpp), then 0x6098. 0x607C is
// written only when the master's last write to it (NodeState::home_offset)
// was another value.
void Master::HomingRun::write_method() {
  if (check_halt())
    return;
  auto self = shared_from_this();
  const auto write = [self] {
    self->m_.write_homing_method(self->request_.node, self->report_.method, [self](const Failure& f) {
      if (self->detached_)
        return;
      if (f)
        return self->fail(f);
      self->enable();
    });
  };
  if (request_.keep_home_offset)
    return write();
  const std::int32_t offset =
      request_.home_offset.value_or(cia402::home_offset_for(*axis_, report_.method));
  if (m_.node_state(request_.node).home_offset == offset)
    return write();  // the drive holds it already (bring-up wrote the configured method's)
  m_.write_value<std::int32_t>(request_.node, od402::k607c_home_offset, 0, offset,
                               [self, write](const Failure& f) {
                                 if (self->detached_)
                                   return;
                                 if (f)
                                   return self->fail(f);
                                 write();
                               });
}

// The one place the master writes 0x6098: the drive refuses a method it does
// not offer (0x60E3) with an SDO abort, which the caller's Failure carries.
void Master::write_homing_method(std::uint8_t node, std::int8_t method, FailureDone done) {
  write_value<std::int8_t>(node, od402::k6098_homing_method, 0, method, std::move(done));
}

void Master::HomingRun::enable() {
  if (check_halt())
    return;
  phase_ = Phase::Enable;
  auto self = shared_from_this();
  m_.drive_to(request_.node, DriveState::OperationEnabled, [self](const Failure& f) {
    if (self->detached_)
      return;
    if (f)
      return self->fail(f);
    self->start_edge();
  });
}

// 0x0F -> 0x1F: the rising edge of bit 4 (drive_to left 0x0F written).
void Master::HomingRun::start_edge() {
  if (check_halt())
    return;
  phase_ = Phase::Start;
  auto self = shared_from_this();
  m_.write_controlword(request_.node, kHomingStart, [self](const Failure& f) {
    if (self->detached_)
      return;
    if (f)
      return self->fail(f);
    self->edge_at_ = self->m_.executor_.now();
    self->running();
  });
}

// From the SDO confirmation on, the drive has applied the edge (the device
// clears bits 10, 12, 13 in the same step), so every TPDO that follows shows
// the procedure: no TPDO sent before the write can arrive after its answer.
void Master::HomingRun::running() {
  phase_ = Phase::Running;
  if (halted_) {
    m_.write_controlword(request_.node, kHalt, [](const Failure&) {});
  }
  const auto done = [](const DriveImage& d) {
    const std::uint16_t sw = d.statusword;
    const auto state = cia402::decode_state(sw);
    if (!state || *state != DriveState::OperationEnabled)
      return true;
    if (cia402::has(sw, Statusword::HomingError))
      return true;
    return cia402::has(sw, Statusword::TargetReached);  // 0,1,1 done or 0,0,1 interrupted
  };
  const auto remaining = report_.timeout - (m_.executor_.now() - started_);
  auto self = shared_from_this();
  m_.watch(request_.node, done, std::max(remaining, canopen::Duration{0}), false,
           [self](WatchEnd end) {
             if (!self->detached_)
               self->ended(end);
           });
}

void Master::HomingRun::ended(WatchEnd end) {
  const std::uint8_t node = request_.node;
  const std::string who = m_.axis_label(node);
  const DriveImage* d = m_.image_->drive(node);
  const std::uint16_t sw = d != nullptr ? d->statusword : 0;
  switch (end) {
    case WatchEnd::BootUp:
      return fail(Failure{
          FailureKind::NodeReset, node,
          fmt::format(
              "{}: boot-up during homing: the drive was reset or lost power, its position is "
              "no longer referenced",
              who),
          "check the drive's power supply, then bring the network up and home again"});
    case WatchEnd::Lost:
      return fail(
          Failure{FailureKind::NodeLost, node,
                  fmt::format("{}: lost during homing (no TPDO for {} or heartbeat timeout)", who,
                              seconds_text(m_.image_->lost_after())),
                  "check the drive's power and CAN cabling, then home again"});
    case WatchEnd::Timeout: {
      if (phase_ != Phase::Running) {
        return fail(
            Failure{FailureKind::StateTimeout, node,
                    fmt::format("{}: modes of operation display did not show 6 (homing) within {}",
                                who, seconds_text(m_.options_.state_timeout)),
                    "check that the drive supports homing mode (0x6502 bit 5)"});
      }
      return fail(Failure{
          FailureKind::HomingTimeout, node,
          fmt::format("{}: homing (method {}) did not finish within {}; the drive shows statusword "
                      "0x{:04X} ({}); the "
                      "homing was interrupted",
                      who, report_.method, seconds_text(report_.timeout), sw, homing_bits_text(sw)),
          "if the axis is only slow, give more time with --timeout SECONDS or homing.timeout_s; "
          "otherwise check "
          "that the home switch is wired and the homing speeds are right"});
    }
    case WatchEnd::Satisfied:
      break;
  }
  if (phase_ != Phase::Running)
    return write_method();  // (the mode watch)
  const auto state = cia402::decode_state(sw);
  if (state && (*state == DriveState::Fault || *state == DriveState::FaultReactionActive)) {
    return fail_with_fault(FailureKind::DriveFault, fmt::format("{}: fault during homing", who),
                           "remove the cause, then home again (the master resets the fault first)");
  }
  if (!state || *state != DriveState::OperationEnabled) {
    // The drive's own reason, if it sent one: EMCY 0x8130 when it lost the
    // master's heartbeat and its 0x6007 stopped it.
    std::string emcy;
    if (const auto& e = m_.node_state(node).last_emcy; e && !e->is_reset())
      emcy = fmt::format("; last EMCY: {}", m_.emcy_.describe(*e));
    return fail(
        Failure{FailureKind::HomingInterrupted, node,
                fmt::format("{}: left Operation enabled during homing: {} (statusword 0x{:04X}){}",
                            who, state ? cia402::to_string(*state) : "no valid state", sw, emcy),
                "check for a quick stop or a disable from another master, or the drive's 0x6007 "
                "reaction to a lost connection (EMCY 0x8130), then home again"});
  }
  if (cia402::has(sw, Statusword::HomingError)) {
    return fail_with_fault(
        FailureKind::HomingError,
        fmt::format("{}: homing error (method {}, {})", who, report_.method, homing_bits_text(sw)),
        "check the switches the method uses (`ds402-master status`), the method and the travel");
  }
  if (cia402::has(sw, Statusword::HomingAttained)) {
    measure();
    return;
  }
  if (halted_) {
    check_halt();
    return;
  }
  fail(Failure{
      FailureKind::HomingInterrupted, node,
      fmt::format(
          "{}: the drive reports homing interrupted or not started ({}) after the start edge", who,
          homing_bits_text(sw)),
      "check that halt (controlword bit 8) is clear and that no other master writes the "
      "controlword"});
}

// Home complete: clear bit 4, then read what the drive measured.
void Master::HomingRun::measure() {
  phase_ = Phase::Measure;
  const std::uint8_t node = request_.node;
  auto self = shared_from_this();
  auto steps = std::make_shared<std::vector<Step>>();
  steps->emplace_back([self, node](Master::FailureDone next) {
    self->m_.write_controlword(node, kEnableOperation, next);
  });
  steps->emplace_back([self, node](Master::FailureDone next) {
    self->m_.read_value<std::int32_t>(node, od402::k607c_home_offset, 0,
                                      [self, next](const Failure& f, std::int32_t v) {
                                        self->report_.home_offset_counts = v;
                                        self->report_.home_offset_deg = degrees_of(self->axis_, v);
                                        next(f);
                                      });
  });
  steps->emplace_back([self, node](Master::FailureDone next) {
    self->m_.read_value<std::int32_t>(node, od402::k6064_position_actual_value, 0,
                                      [self, next](const Failure& f, std::int32_t v) {
                                        self->report_.position_counts = v;
                                        self->report_.position_deg = degrees_of(self->axis_, v);
                                        next(f);
                                      });
  });
  // 0x2000 (the drive's switch-to-index measurement): optional, a drive without
  // it is not an error; meaningless for a method without an index (17-30, 35, 37).
  steps->emplace_back([self, node](Master::FailureDone next) {
    if (!homing_method_uses_index(self->report_.method))
      return next(Failure{});
    self->m_.read_value<std::uint8_t>(
        node, od402::k2000_home_switch_distance, od402::k2000_sub8_measurement_valid,
        [self, node, next](const Failure& f, std::uint8_t valid) {
          if (f || valid == 0)
            return next(Failure{});
          self->m_.read_value<std::int32_t>(
              node, od402::k2000_home_switch_distance, od402::k2000_sub1_edge_to_index_distance,
              [self, node, next](const Failure& f2, std::int32_t distance) {
                if (f2)
                  return next(Failure{});
                self->m_.read_value<std::uint32_t>(
                    node, od402::k2000_home_switch_distance, od402::k2000_sub6_index_period,
                    [self, distance, next](const Failure& f3, std::uint32_t period) {
                      const std::int64_t p =
                          f3 || period == 0 ? self->axis_->counts_per_motor_revolution() : period;
                      self->report_.index_distance = judge_index_distance(
                          distance, p, self->axis_->homing.index_margin_fraction);
                      next(Failure{});
                    });
              });
        });
  });
  run_steps(steps, 0, [self](const Failure& f) {
    if (self->detached_)
      return;
    if (f)
      return self->fail(f);
    self->report_.complete = true;
    self->finish();
  });
}

void Master::HomingRun::halt(std::string reason) {
  if (phase_ == Phase::Finished || phase_ == Phase::Measure || halted_)
    return;
  halted_ = std::move(reason);
  if (phase_ == Phase::Running) {
    m_.write_controlword(request_.node, kHalt, [](const Failure&) {});
  }
}

HomingProgress Master::HomingRun::progress() const {
  HomingProgress p;
  p.node = request_.node;
  p.procedure = report_.procedure;
  p.switch_seen = switch_seen_;
  p.elapsed = m_.executor_.now() - started_;
  switch (phase_) {
    case Phase::Prepare:
    case Phase::SetMode:
      p.phase = "mode 6";
      break;
    case Phase::Enable:
    case Phase::Start:
      p.phase = "enable";
      break;
    case Phase::Running:
      p.phase = "homing";
      break;
    case Phase::Measure:
    case Phase::Finished:
      p.phase = "measure";
      break;
  }
  p.index_seen = index_seen_ || phase_ == Phase::Measure;
  return p;
}

void Master::HomingRun::observe(const DriveImage& image) {
  if (phase_ != Phase::Running)
    return;
  if (cia402::has(image.digital_inputs, cia402::DigitalInput::HomeSwitch))
    switch_seen_ = true;
  // Bit 12 rises when the drive has latched the home (docs/HOMING.md, "Homing status bits").
  if (image.mode_display == 6 && cia402::has(image.statusword, Statusword::HomingAttained) &&
      !cia402::has(image.statusword, Statusword::HomingError))
    index_seen_ = true;
}

void Master::HomingRun::fail_with_fault(FailureKind kind, std::string message, std::string hint) {
  auto self = shared_from_this();
  m_.read_fault(request_.node, [self, kind, message = std::move(message), hint = std::move(hint)](
                                   std::uint16_t, std::string fault) {
    if (self->detached_)
      return;
    self->report_.fault_text = fault;
    self->fail(Failure{kind, self->request_.node, fmt::format("{}: {}", message, fault), hint});
  });
}

void Master::HomingRun::fail(Failure failure) {
  report_.failure = m_.bus_judged(std::move(failure), started_);
  // Once bit 4 may be set (error, time-out, halt), let it fall so that the
  // procedure is interrupted (the drive stops with 0x609A) and the next
  // homing gets a clean rising edge; only while the drive is still enabled.
  const DriveImage* d = m_.image_->drive(request_.node);
  const auto state = d != nullptr ? cia402::decode_state(d->statusword) : std::nullopt;
  if ((phase_ == Phase::Start || phase_ == Phase::Running) && state &&
      *state == DriveState::OperationEnabled) {
    m_.write_controlword(request_.node, kEnableOperation, [](const Failure&) {});
  }
  finish();
}

void Master::HomingRun::finish() {
  if (phase_ == Phase::Finished)
    return;
  phase_ = Phase::Finished;
  report_.duration = m_.executor_.now() - started_;
  const auto it = m_.homings_.find(request_.node);
  if (it != m_.homings_.end() && it->second.get() == this)
    m_.homings_.erase(it);
  m_.homing_ended(progress(), report_);
  if (!detached_ && done_)
    done_(report_);
}

void Master::homing_ended(HomingProgress last, const AxisHomeReport& report) {
  last.phase = report.complete ? "complete" : "failed";
  ended_homings_[report.node] = std::move(last);
  log_home_result(report);
}

// "Home complete (...)" with where the home is and the axis stands, or the failure.
void Master::log_home_result(const AxisHomeReport& r) const {
  if (!r.complete) {
    logger_->error("{}", r.failure.text());
    return;
  }
  logger_->info(
      "{}: Home complete ({}, {}): home point {} counts = {:.4f} deg, standing at {} counts = "
      "{:.4f} deg",
      axis_label(r.node),
      r.procedure == "touch probe" ? r.procedure : fmt::format("method {}", r.method),
      seconds_text(r.duration), r.home_offset_counts,
      r.home_offset_deg, r.position_counts, r.position_deg);
  if (r.index_distance && r.index_distance->too_close)
    logger_->warn("{}: {}", axis_label(r.node), r.index_distance->warning);
}

// ---- home-all -----------------------------------------------------------------

// The touch-probe request of an axis's configured method; direction 0 (refused
// by the run, naming the method) when the method has no touch-probe form.
ProbeHomeRequest Master::HomeAllRun::probe_request_for_axis(std::uint8_t node) const {
  ProbeHomeRequest r;
  r.node = node;
  r.direction = 0;
  if (const auto* a = m_.axis(node)) {
    if (const auto g = probe_geometry_for_method(a->homing.method)) {
      r.direction = g->direction;
      r.switch_rising_edge = g->switch_rising_edge;
      r.final_direction = g->final_direction;
    }
  }
  return r;
}

void Master::home_all(std::vector<std::vector<std::uint8_t>> groups,
                      std::optional<std::int8_t> method, Done<HomeAllReport> done) {
  auto run =
      std::make_shared<HomeAllRun>(*this, std::move(groups), method, false, std::move(done));
  home_alls_.push_back(run);
  post([run] { run->start(); });
}

void Master::home_all_by_touch_probe(std::vector<std::vector<std::uint8_t>> groups,
                                     Done<HomeAllReport> done) {
  auto run = std::make_shared<HomeAllRun>(*this, std::move(groups), std::nullopt, true,
                                          std::move(done));
  home_alls_.push_back(run);
  post([run] { run->start(); });
}

Master::HomeAllRun::HomeAllRun(Master& master, std::vector<std::vector<std::uint8_t>> groups,
                               std::optional<std::int8_t> method, bool touch_probe,
                               Done<HomeAllReport> done)
    : m_(master), method_(method), touch_probe_(touch_probe), done_(std::move(done)) {
  report_.groups = std::move(groups);
}

void Master::HomeAllRun::start() {
  started_ = m_.executor_.now();
  m_.logger_->info("home-all: {} group(s)", report_.groups.size());
  start_group();
}

void Master::HomeAllRun::start_group() {
  if (detached_)
    return;
  if (group_ >= report_.groups.size())
    return finish();
  const auto& group = report_.groups[group_];
  std::string names;
  for (const auto n : group)
    names += (names.empty() ? "" : ", ") + m_.axis_label(n);
  m_.logger_->info("home-all: group {}: {}", group_ + 1, names);
  for (const auto n : group)
    running_.insert(n);
  auto self = shared_from_this();
  for (const auto n : group) {
    const auto on_done = [self](const AxisHomeReport& report) { self->axis_done(report); };
    if (touch_probe_) {
      m_.home_by_touch_probe(probe_request_for_axis(n), on_done);
      continue;
    }
    HomeRequest r;
    r.node = n;
    r.method = method_;
    m_.home(r, on_done);
  }
  if (group.empty()) {
    ++group_;
    start_group();
  }
}

void Master::HomeAllRun::axis_done(const AxisHomeReport& report) {
  if (detached_)
    return;
  results_[report.node] = report;
  running_.erase(report.node);
  if (report.failure && report.failure.kind != FailureKind::Halted && !report_.failure) {
    report_.failure = report.failure;
    const std::string reason = fmt::format("halted because {} failed", m_.axis_label(report.node));
    for (const auto n : running_)
      m_.halt(n, reason);
  }
  if (!running_.empty())
    return;
  ++group_;
  if (report_.failure)
    return finish();
  start_group();
}

void Master::HomeAllRun::finish() {
  for (const auto& group : report_.groups) {
    for (const auto n : group) {
      const auto it = results_.find(n);
      if (it != results_.end()) {
        report_.axes.push_back(it->second);
        continue;
      }
      AxisHomeReport r;
      r.node = n;
      if (const auto* a = m_.axis(n)) {
        r.axis = a->name;
        r.method = method_.value_or(a->homing.method);
        r.procedure =
            touch_probe_ ? "touch probe" : fmt::format("CiA 402 method {}", r.method);
      }
      r.failure = Failure{FailureKind::Halted, n,
                          fmt::format("{}: not started: home-all stopped after {} failed",
                                      m_.axis_label(n), m_.axis_label(report_.failure.node)),
                          "home the axis again once the failed axis is fixed"};
      report_.axes.push_back(r);
    }
  }
  report_.duration = m_.executor_.now() - started_;
  auto self = shared_from_this();
  auto& runs = m_.home_alls_;
  runs.erase(std::remove(runs.begin(), runs.end(), self), runs.end());
  if (report_.failure) {
    m_.logger_->error("home-all failed: {}", report_.failure.text());
  } else {
    m_.logger_->info("home-all: Home complete, {} axes in {}", report_.axes.size(),
                     seconds_text(report_.duration));
  }
  if (!detached_ && done_)
    done_(report_);
}

}  // namespace master
