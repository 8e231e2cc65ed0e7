// Bring-up: NMT reset communication, boot-up, identity, PDO map, heartbeat,
// homing parameters, NMT start, first TPDOs (master.hpp gives the order).

#include <algorithm>
#include <array>

#include "cia402/homing_geometry.hpp"
#include "cia402/objects.hpp"
#include "master_runs.hpp"

namespace master {

using namespace std::chrono_literals;
namespace od301 = canopen::od;
namespace od402 = cia402::od;

namespace {

// NMT commands are unconfirmed (CiA 301 §7.2.8.3.1): on a bus that loses
// frames a reset or a start can be lost without a trace. The bring-up repeats
// each to the nodes that have not answered yet (a boot-up, the first TPDOs);
// both are harmless to repeat to a node that did act on the first one.
constexpr canopen::Duration kNmtRepeat = 250ms;

// Calls `fn` every `period` for as long as it returns true.
void every(canopen::Executor& executor, canopen::Duration period, std::function<bool()> fn) {
  executor.schedule_after(period, [&executor, period, fn = std::move(fn)]() mutable {
    if (fn())
      every(executor, period, std::move(fn));
  });
}

}  // namespace

void run_steps(std::shared_ptr<std::vector<Step>> steps, std::size_t first,
               Master::FailureDone done) {
  if (first >= steps->size()) {
    done(Failure{});
    return;
  }
  (*steps)[first]([steps, first, done](const Failure& f) {
    if (f) {
      done(f);
      return;
    }
    run_steps(steps, first + 1, done);
  });
}

void Master::bring_up(std::vector<std::uint8_t> nodes, Done<BringUpReport> done) {
  if (nodes.empty()) {
    for (const auto& a : robot_.axes)
      nodes.push_back(a.node);
  }
  auto run = std::make_shared<BringUpRun>(*this, std::move(nodes), std::move(done));
  bring_ups_.push_back(run);
  run->start();
}

Master::BringUpRun::BringUpRun(Master& master, std::vector<std::uint8_t> nodes,
                               Done<BringUpReport> done)
    : m_(master), done_(std::move(done)) {
  for (const auto n : nodes) {
    NodeBringUp r;
    r.node = n;
    if (const auto* a = m_.axis(n))
      r.axis = a->name;
    report_.nodes.push_back(r);
  }
}

void Master::BringUpRun::start() {
  started_ = m_.executor_.now();
  for (const auto& r : report_.nodes) {
    if (m_.axis(r.node) == nullptr) {
      auto self = shared_from_this();
      m_.post([self, n = r.node] {
        self->finish(Failure{
            FailureKind::BadArgument, n,
            fmt::format("node {} is not an axis of {}", n, self->m_.robot_.source),
            "add an [[axis]] with this node to the configuration, or name a configured axis"});
      });
      return;
    }
    waiting_.insert(r.node);
  }
  m_.start_heartbeat();
  // The drives stop their TPDOs while they reset: no "lost" alarms meanwhile.
  m_.image_->set_active(false, m_.executor_.now());
  m_.logger_->info("bring-up: NMT reset communication of {} node(s)", report_.nodes.size());
  for (const auto& r : report_.nodes)
    m_.nmt_.reset_communication(r.node, m_.driver_.sink());
  auto self = shared_from_this();
  boot_timer_ = m_.executor_.schedule_after(m_.options_.boot_up_timeout, [self, alive = m_.alive_] {
    if (*alive && !self->detached_)
      self->boot_up_timeout();
  });
  every(m_.executor_, kNmtRepeat, [self, alive = m_.alive_] {
    if (!*alive || self->detached_ || self->phase_ != Phase::WaitBootUp)
      return false;
    for (const auto n : self->waiting_)
      self->m_.nmt_.reset_communication(n, self->m_.driver_.sink());
    self->m_.driver_.poke();
    return true;
  });
  m_.driver_.poke();
}

void Master::BringUpRun::on_boot_up(std::uint8_t node) {
  if (detached_ || (phase_ != Phase::WaitBootUp && phase_ != Phase::Settle))
    return;
  const bool ours = std::any_of(report_.nodes.begin(), report_.nodes.end(),
                                [node](const NodeBringUp& r) { return r.node == node; });
  if (!ours)
    return;
  boot_ups_[node].push_back(m_.executor_.now());
  if (waiting_.erase(node) == 0)
    return;  // a second boot-up: judged when the boot-ups have settled
  for (auto& r : report_.nodes) {
    if (r.node == node)
      r.booted = true;
  }
  if (!waiting_.empty())
    return;
  phase_ = Phase::Settle;
  auto self = shared_from_this();
  m_.executor_.schedule_after(kBootUpSettle, [self, alive = m_.alive_] {
    if (*alive && !self->detached_ && self->phase_ == Phase::Settle)
      self->settled();
  });
}

// One reset, one boot-up (CiA 301 §7.2.8.3.2.1). Two can also be a boot-up of
// the drive's own power-on that crossed the reset on the bus, so a node that
// sent two is reset once more; two again are two devices on one node-ID.
void Master::BringUpRun::settled() {
  std::vector<std::uint8_t> again;
  for (const auto& [node, times] : boot_ups_) {
    if (times.size() < 2)
      continue;
    if (confirming_.count(node) != 0) {
      const auto gap = std::chrono::duration<double, std::milli>(times[1] - times[0]).count();
      const std::string evidence =
          fmt::format("two boot-ups {:.1f} ms apart after one NMT reset, twice", gap);
      m_.node_state(node).duplicate = evidence;
      m_.logger_->error("{}: two devices answer as node-ID {} ({})", m_.axis_label(node), node,
                        evidence);
      on_duplicate(node, evidence);
      return;
    }
    again.push_back(node);
  }
  if (again.empty()) {
    m_.executor_.cancel(boot_timer_);
    configure_all();
    return;
  }
  phase_ = Phase::WaitBootUp;
  m_.executor_.cancel(boot_timer_);
  auto self = shared_from_this();
  boot_timer_ = m_.executor_.schedule_after(m_.options_.boot_up_timeout, [self, alive = m_.alive_] {
    if (*alive && !self->detached_)
      self->boot_up_timeout();
  });
  for (const auto n : again) {
    m_.logger_->info("{}: two boot-ups after one NMT reset; resetting it once more to tell a second "
                     "device from a boot-up of its power-on",
                     m_.axis_label(n));
    confirming_.insert(n);
    boot_ups_[n].clear();
    waiting_.insert(n);
    m_.nmt_.reset_communication(n, m_.driver_.sink());
  }
  m_.driver_.poke();
}

void Master::BringUpRun::on_duplicate(std::uint8_t node, const std::string& evidence) {
  if (detached_ || phase_ == Phase::Finished)
    return;
  const bool ours = std::any_of(report_.nodes.begin(), report_.nodes.end(),
                                [node](const NodeBringUp& r) { return r.node == node; });
  if (!ours)
    return;
  Failure f = m_.duplicate_failure(node, evidence);
  for (auto& r : report_.nodes) {
    if (r.node == node)
      r.failure = f;
  }
  finish(std::move(f));
}

void Master::BringUpRun::boot_up_timeout() {
  if (phase_ != Phase::WaitBootUp || waiting_.empty())
    return;
  std::string missing;
  for (const auto n : waiting_) {
    if (!missing.empty())
      missing += ", ";
    missing += m_.axis_label(n);
  }
  Failure f{FailureKind::MissingNode, *waiting_.begin(),
            fmt::format("no boot-up from {} within {} after NMT reset communication", missing,
                        seconds_text(m_.options_.boot_up_timeout)),
            fmt::format("check that {} powered, set to the right node-ID and on the bus {} "
                        "(`ds402-master scan` lists the nodes that answer)",
                        waiting_.size() == 1 ? "the drive is" : "these drives are",
                        m_.bus_.interface_name())};
  for (auto& r : report_.nodes) {
    if (waiting_.count(r.node) != 0)
      r.failure = f;
  }
  finish(f);
}

void Master::BringUpRun::configure_all() {
  phase_ = Phase::Configure;
  open_ = report_.nodes.size();
  for (std::size_t slot = 0; slot < report_.nodes.size(); ++slot) {
    auto steps = std::make_shared<std::vector<Step>>(
        configuration(report_.nodes[slot].node, report_.nodes[slot]));
    auto self = shared_from_this();
    run_steps(steps, 0, [self, slot](const Failure& f) { self->node_configured(slot, f); });
  }
}

std::vector<Step> Master::BringUpRun::configuration(std::uint8_t node, NodeBringUp& report) {
  Master& m = m_;
  auto self = shared_from_this();
  std::vector<Step> steps;
  // 0x1000: a CiA 402 servo drive.
  steps.emplace_back([&m, self, node, &report](FailureDone next) {
    m.read_value<std::uint32_t>(
        node, od301::k1000_device_type, 0,
        [&m, node, &report, next](const Failure& f, std::uint32_t type) {
          if (f)
            return next(f);
          report.device_type = type;
          if (type != od402::kDeviceTypeServoDrive) {
            return next(Failure{
                FailureKind::WrongDevice, node,
                fmt::format(
                    "{}: device type 0x1000 = 0x{:08X}, expected 0x{:08X} (CiA 402 servo drive)",
                    m.axis_label(node), type, od402::kDeviceTypeServoDrive),
                "check the node-ID in the configuration: this node is not a CiA 402 servo drive"});
          }
          next(Failure{});
        });
  });
  // 0x1018: identity, compared when the options name one.
  for (std::uint8_t sub = od301::k1018_vendor_id; sub <= od301::k1018_serial_number; ++sub) {
    steps.emplace_back([&m, self, node, sub, &report](FailureDone next) {
      m.read_value<std::uint32_t>(
          node, od301::k1018_identity, sub,
          [&m, node, sub, &report, next](const Failure& f, std::uint32_t v) {
            if (f)
              return next(f);
            std::uint32_t expected = 0;
            static constexpr std::array<const char*, 4> kWhat = {"vendor-ID", "product code", "revision number",
                                                                 "serial number"};
            static constexpr std::array<const char*, 4> kKey = {"vendor_id", "product_code", "revision_number",
                                                                "serial_number"};
            const char* what = kWhat[sub - od301::k1018_vendor_id];
            const auto it = m.options_.expected_identity.find(node);
            switch (sub) {
              case od301::k1018_vendor_id:
                report.identity.vendor_id = v;
                if (it != m.options_.expected_identity.end())
                  expected = it->second.vendor_id;
                break;
              case od301::k1018_product_code:
                report.identity.product_code = v;
                if (it != m.options_.expected_identity.end())
                  expected = it->second.product_code;
                break;
              case od301::k1018_revision_number:
                report.identity.revision_number = v;
                if (it != m.options_.expected_identity.end())
                  expected = it->second.revision_number;
                break;
              default:
                report.identity.serial_number = v;
                if (it != m.options_.expected_identity.end())
                  expected = it->second.serial_number;
                break;
            }
            if (expected != 0 && expected != v) {
              return next(Failure{
                  FailureKind::WrongDevice, node,
                  fmt::format("{}: {} (0x1018:{:02X}) is 0x{:08X}, the configuration expects "
                              "0x{:08X}",
                              m.axis_label(node), what, sub, v, expected),
                  fmt::format("check which drive has node-ID {}, or correct the axis's {} in {}",
                              node, kKey[sub - od301::k1018_vendor_id], m.robot_.source)});
            }
            next(Failure{});
          });
    });
  }
  // The drive's TPDOs against the image's map.
  for (std::uint8_t k = 1; k <= kImageTpdoCount; ++k) {
    steps.emplace_back(
        [self, node, k, &report](FailureDone next) { self->check_tpdo(node, k, report, next); });
  }
  // Heartbeat producer, and the homing parameters of the configuration.
  const auto write_u16 = [&m, node](std::uint16_t index, std::uint8_t sub, std::uint16_t v) {
    return Step([&m, node, index, sub, v](FailureDone next) {
      m.write_value<std::uint16_t>(node, index, sub, v, next);
    });
  };
  const auto write_u32 = [&m, node](std::uint16_t index, std::uint8_t sub, std::uint32_t v) {
    return Step([&m, node, index, sub, v](FailureDone next) {
      m.write_value<std::uint32_t>(node, index, sub, v, next);
    });
  };
  steps.push_back(
      write_u16(od301::k1017_producer_heartbeat_time, 0, m.options_.heartbeat_producer_ms));
  // The drive consumes the master's heartbeat (CiA 301 §7.5.2.20: node-ID in
  // bits 23..16, the consumer time in ms in 15..0) and reacts to its loss per
  // 0x6007 (CiA 402): a master that dies mid-motion stops the drives.
  if (m.heartbeat_node_ != 0) {
    const std::uint32_t entry = static_cast<std::uint32_t>(m.heartbeat_node_) << 16 |
                                m.options_.drive_heartbeat_consumer_ms;
    steps.emplace_back([&m, node, entry](FailureDone next) {
      m.write_value<std::uint32_t>(node, od301::k1016_consumer_heartbeat_time, 1, entry,
                                   [&m, node, next](const Failure& f) {
                                     if (!f)
                                       m.consuming_.insert(node);
                                     next(f);
                                   });
    });
  }
  const auto& h = m.axis(node)->homing;
  steps.emplace_back([&m, node, method = h.method](FailureDone next) {
    m.write_homing_method(node, method, next);
  });
  steps.push_back(write_u32(od402::k6099_homing_speeds,
                            od402::k6099_sub1_speed_during_search_for_switch,
                            h.switch_search_speed));
  steps.push_back(write_u32(od402::k6099_homing_speeds,
                            od402::k6099_sub2_speed_during_search_for_zero, h.zero_search_speed));
  steps.push_back(write_u32(od402::k609a_homing_acceleration, 0, h.acceleration));
  steps.emplace_back([&m, node, offset = cia402::home_offset_for(*m.axis(node), h.method)](FailureDone next) {
    m.write_value<std::int32_t>(node, od402::k607c_home_offset, 0, offset, next);
  });
  return steps;
}

// Reads the drive's TPDO k (COB-ID and mapping) and, when it is not what the
// image expects, maps it again by the CiA 301 procedure (§7.5.2.36): invalidate,
// count 0, entries, count, valid. The TPDO1/2 event timer is always set: the
// image's "node lost" deadline is derived from it.
void Master::BringUpRun::check_tpdo(std::uint8_t node, std::uint8_t tpdo, NodeBringUp& report,
                                    FailureDone done) {
  Master& m = m_;
  const auto comm = static_cast<std::uint16_t>(od301::k1800_tpdo_communication + tpdo - 1);
  const auto map = static_cast<std::uint16_t>(od301::k1A00_tpdo_mapping + tpdo - 1);
  const DriveTpdoLayout want = expected_drive_tpdo(tpdo, node);
  struct Seen {
    std::uint32_t cob_id = 0;
    std::uint8_t count = 0;
    std::array<std::uint32_t, 2> mapping{};
  };
  auto seen = std::make_shared<Seen>();
  auto steps = std::make_shared<std::vector<Step>>();
  steps->emplace_back([&m, node, comm, seen](FailureDone next) {
    m.read_value<std::uint32_t>(node, comm, od301::kPdoCobId,
                                [seen, next](const Failure& f, std::uint32_t v) {
                                  seen->cob_id = v;
                                  next(f);
                                });
  });
  steps->emplace_back([&m, node, map, seen](FailureDone next) {
    m.read_value<std::uint8_t>(node, map, 0, [seen, next](const Failure& f, std::uint8_t v) {
      seen->count = v;
      next(f);
    });
  });
  for (std::uint8_t sub = 1; sub <= 2; ++sub) {
    steps->emplace_back([&m, node, map, sub, seen](FailureDone next) {
      m.read_value<std::uint32_t>(node, map, sub,
                                  [seen, sub, next](const Failure& f, std::uint32_t v) {
                                    seen->mapping[sub - 1U] = v;
                                    next(f);
                                  });
    });
  }
  auto self = shared_from_this();
  run_steps(steps, 0,
            [self, &m, node, tpdo, comm, map, want, seen, &report, done](const Failure& f) {
              if (f)
                return done(f);
              const bool matches =
                  seen->cob_id == want.cob_id && seen->count == 2 && seen->mapping == want.mapping;
              auto writes = std::make_shared<std::vector<Step>>();
              const auto w32 = [&m, node](std::uint16_t i, std::uint8_t s, std::uint32_t v) {
                return Step([&m, node, i, s, v](FailureDone next) {
                  m.write_value<std::uint32_t>(node, i, s, v, next);
                });
              };
              const auto w8 = [&m, node](std::uint16_t i, std::uint8_t s, std::uint8_t v) {
                return Step([&m, node, i, s, v](FailureDone next) {
                  m.write_value<std::uint8_t>(node, i, s, v, next);
                });
              };
              if (!matches) {
                if (!m.options_.configure_pdos) {
                  return done(Failure{
                      FailureKind::WrongDevice, node,
                      fmt::format(
                          "{}: TPDO{} is COB-ID 0x{:08X} with {} objects (0x{:08X}, 0x{:08X}); the "
                          "master expects 0x{:08X} with 0x{:08X}, 0x{:08X}",
                          m.axis_label(node), tpdo, seen->cob_id, seen->count, seen->mapping[0],
                          seen->mapping[1], want.cob_id, want.mapping[0], want.mapping[1]),
                      "let the master re-map the TPDOs (MasterOptions::configure_pdos), or restore "
                      "the drive's default PDO set"});
                }
                m.logger_->info("{}: TPDO{} differs from the master's map; mapping it again",
                                m.axis_label(node), tpdo);
                report.remapped_tpdos.push_back(tpdo);
                writes->push_back(w32(comm, od301::kPdoCobId, want.cob_id | od301::kCobIdInvalid));
                writes->push_back(w8(map, 0, 0));
                writes->push_back(w32(map, 1, want.mapping[0]));
                writes->push_back(w32(map, 2, want.mapping[1]));
                writes->push_back(w8(map, 0, 2));
                writes->push_back(w8(comm, od301::kPdoTransmissionType, 255));
                writes->push_back(w32(comm, od301::kPdoCobId, want.cob_id));
              }
              if (tpdo <= 2 && m.options_.image.drive_event_timer_ms != 0) {
                writes->emplace_back([&m, node, comm](FailureDone next) {
                  m.write_value<std::uint16_t>(node, comm, od301::kPdoEventTimer,
                                               m.options_.image.drive_event_timer_ms, next);
                });
              }
              run_steps(writes, 0, done);
            });
}

void Master::BringUpRun::node_configured(std::size_t slot, const Failure& failure) {
  if (detached_ || phase_ == Phase::Finished)
    return;
  if (failure) {
    report_.nodes[slot].failure = failure;
  } else if (const std::string evidence = m_.duplicate_evidence(report_.nodes[slot].node);
             !evidence.empty()) {
    // Every transfer went through, but more answers came than were asked for.
    report_.nodes[slot].failure = m_.duplicate_failure(report_.nodes[slot].node, evidence);
  }
  if (--open_ > 0)
    return;
  for (const auto& r : report_.nodes) {
    if (r.failure)
      return finish(r.failure);
  }
  start_nodes();
}

void Master::BringUpRun::start_nodes() {
  phase_ = Phase::WaitPdo;
  std::uint8_t sub = 1;
  for (const auto& a : m_.robot_.axes) {
    // One consumer entry per configured axis, in configuration order.
    (void)m_.heartbeat_.set_entry(
        sub++, canopen::HeartbeatConsumerEntry{a.node, m_.options_.heartbeat_consumer_ms});
  }
  m_.image_->set_active(true, m_.executor_.now());
  // A drive monitors the master's heartbeat from the first one it hears (CiA
  // 301 §7.2.8.3.2.2): one now, off the 100 ms cadence, so that a master that
  // dies as soon as the PDOs run already stops the drives.
  if (m_.heartbeat_node_ != 0 && !m_.consuming_.empty())
    m_.driver_.sink().send(canopen::make_heartbeat_frame(m_.heartbeat_node_, canopen::NmtState::Operational));
  for (const auto& r : report_.nodes) {
    m_.nmt_.start(r.node, m_.driver_.sink());
    m_.nmt_started_.insert(r.node);
  }
  m_.driver_.poke();
  m_.logger_->info("bring-up: NMT start; waiting for the first TPDOs");
  open_ = report_.nodes.size();
  auto self = shared_from_this();
  every(m_.executor_, kNmtRepeat, [self, alive = m_.alive_] {
    if (!*alive || self->detached_ || self->phase_ != Phase::WaitPdo)
      return false;
    for (const auto& r : self->report_.nodes) {
      const DriveImage* d = self->m_.image_->drive(r.node);
      if (d == nullptr || !d->has_mode() || !d->has_position())
        self->m_.nmt_.start(r.node, self->m_.driver_.sink());
    }
    self->m_.driver_.poke();
    return true;
  });
  for (std::size_t slot = 0; slot < report_.nodes.size(); ++slot) {
    const std::uint8_t n = report_.nodes[slot].node;
    m_.watch(
        n, [](const DriveImage& d) { return d.has_mode() && d.has_position(); },
        m_.options_.first_pdo_timeout, true,
        [self, slot, n](WatchEnd end) {
          if (self->detached_ || self->phase_ == Phase::Finished)
            return;
          if (end != WatchEnd::Satisfied) {
            self->report_.nodes[slot].failure = Failure{
                end == WatchEnd::BootUp ? FailureKind::NodeReset : FailureKind::MissingNode, n,
                fmt::format("{}: no TPDO1 and TPDO2 within {} after NMT start",
                            self->m_.axis_label(n),
                            seconds_text(self->m_.options_.first_pdo_timeout)),
                "check the drive's NMT state (`ds402-master status`) and its PDO configuration"};
          }
          if (--self->open_ > 0)
            return;
          for (const auto& r : self->report_.nodes) {
            if (r.failure)
              return self->finish(r.failure);
          }
          self->finish(Failure{});
        });
  }
}

void Master::BringUpRun::finish(Failure failure) {
  if (phase_ == Phase::Finished)
    return;
  phase_ = Phase::Finished;
  m_.executor_.cancel(boot_timer_);
  report_.failure = m_.bus_judged(std::move(failure), started_);
  report_.duration = m_.executor_.now() - started_;
  auto self = shared_from_this();
  auto& runs = m_.bring_ups_;
  runs.erase(std::remove(runs.begin(), runs.end(), self), runs.end());
  if (report_.failure) {
    m_.logger_->error("bring-up failed: {}", report_.failure.text());
  } else {
    m_.logger_->info("bring-up: {} node(s) operational in {}", report_.nodes.size(),
                     seconds_text(report_.duration));
  }
  if (!detached_ && done_)
    done_(report_);
}

}  // namespace master
