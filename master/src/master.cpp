#include "master/master.hpp"

#include <algorithm>
#include <set>
#include <stdexcept>
#include <utility>

#include "cia402/objects.hpp"
#include "master/drive_errors.hpp"
#include "master_internal.hpp"
#include "master_runs.hpp"
#include "motion_runs.hpp"

namespace master {

using cia402::DriveState;
namespace od402 = cia402::od;

namespace {

std::vector<std::uint8_t> configured_nodes(const cia402::RobotSettings& robot) {
  if (robot.axes.empty()) {
    throw std::invalid_argument(
        fmt::format("{}: the configuration has no [[axis]]; add one per drive", robot.source));
  }
  std::vector<std::uint8_t> nodes;
  for (const auto& a : robot.axes)
    nodes.push_back(a.node);
  return nodes;
}

// The node-ID the master's heartbeat carries: the option's, else the highest
// that no configured axis uses; 0 (none) without a heartbeat or a free ID.
std::uint8_t heartbeat_node_of(const cia402::RobotSettings& robot, const MasterOptions& options) {
  if (options.master_heartbeat_ms == 0)
    return 0;
  if (options.node_id) {
    if (!canopen::is_valid_node_id(*options.node_id) ||
        robot.axis_by_node(*options.node_id) != nullptr) {
      throw std::invalid_argument(
          fmt::format("MasterOptions::node_id {}: give a node-ID 1..127 that no axis of {} uses",
                      *options.node_id, robot.source));
    }
    return *options.node_id;
  }
  for (unsigned n = 127; n >= 1; --n) {
    if (robot.axis_by_node(static_cast<std::uint8_t>(n)) == nullptr)
      return static_cast<std::uint8_t>(n);
  }
  return 0;
}

}  // namespace

// Heartbeats of each configured node counted in windows of kWindow producer
// periods (the drive's 0x1017, MasterOptions::heartbeat_producer_ms), by the
// time they are received: one producer gives kWindow per window (a receiver
// that stalls moves some into a later window, it cannot make more); two
// producers of one node-ID give twice as many. kTwoProducers or more in one
// window are two devices.
// The bus's link changes as the executor reports them (Executor::watch's
// on_link): an outage shorter than kLinkPoll is seen too, and before the
// first frames after it (the drives' reaction to it) are judged.
class Master::LinkWatch final : public canopen::Service {
 public:
  explicit LinkWatch(Master& m) : m_(m) {}
  void on_frame(const canopen::Frame&, canopen::TimePoint, canopen::FrameSink&) override {}
  void on_time(canopen::TimePoint, canopen::FrameSink&) override {}
  std::optional<canopen::TimePoint> next_deadline() const override { return std::nullopt; }
  void on_link_change(canopen::LinkState, canopen::TimePoint, canopen::FrameSink&) override {
    m_.look_at_link();
  }

 private:
  Master& m_;
};

class Master::HeartbeatRate final : public canopen::Service {
 public:
  static constexpr int kWindow = 10;
  static constexpr int kTwoProducers = 18;

  explicit HeartbeatRate(Master& m) : m_(m) {}

  void on_frame(const canopen::Frame& f, canopen::TimePoint now, canopen::FrameSink&) override {
    // A heartbeat: 0x700 + node-ID, one byte, not 0 (0 is the boot-up), CiA 301 §7.2.8.3.2.
    if (f.is_extended() || f.is_remote() || f.len != 1 || f.data[0] == 0 || f.id < 0x701 ||
        f.id > 0x77F)
      return;
    const auto node = static_cast<std::uint8_t>(f.id - 0x700);
    const auto period = std::chrono::milliseconds(m_.options_.heartbeat_producer_ms);
    if (period.count() == 0 || m_.axis(node) == nullptr)
      return;
    Window& w = windows_[node];
    if (!w.start || now - *w.start >= kWindow * period) {
      w.start = now;
      w.count = 0;
    }
    if (++w.count == kTwoProducers) {
      m_.duplicate_heartbeats(
          node,
          fmt::format(
              "heartbeats of two producers: {} in {}, one producer of 0x1017 = {} ms sends {}",
              w.count, seconds_text(now - *w.start), period.count(), kWindow));
    }
  }
  void on_time(canopen::TimePoint, canopen::FrameSink&) override {}
  std::optional<canopen::TimePoint> next_deadline() const override { return std::nullopt; }

 private:
  struct Window {
    std::optional<canopen::TimePoint> start;
    int count = 0;
  };
  Master& m_;
  std::map<std::uint8_t, Window> windows_;
};

std::map<std::uint8_t, canopen::od::Identity> expected_identities(
    const cia402::RobotSettings& robot) {
  std::map<std::uint8_t, canopen::od::Identity> out;
  for (const auto& a : robot.axes) {
    if (!a.vendor_id && !a.product_code && !a.revision_number && !a.serial_number)
      continue;
    canopen::od::Identity id{};
    id.vendor_id = a.vendor_id.value_or(0);  // 0: not checked
    id.product_code = a.product_code.value_or(0);
    id.revision_number = a.revision_number.value_or(0);
    id.serial_number = a.serial_number.value_or(0);
    out[a.node] = id;
  }
  return out;
}

std::string AxisHomeReport::summary() const {
  if (complete)
    return "Home complete";
  return failure.text();
}

Master::Master(canopen::Executor& executor, canopen::Bus& bus, cia402::RobotSettings robot,
               MasterOptions options, std::shared_ptr<spdlog::logger> logger)
    : executor_(executor),
      bus_(bus),
      robot_(std::move(robot)),
      options_(std::move(options)),
      logger_(logger ? std::move(logger) : std::make_shared<spdlog::logger>("master")),
      driver_(executor_, bus_, logger_),
      nmt_(logger_),
      heartbeat_(static_cast<std::uint8_t>(
                     std::min<std::size_t>(127, std::max<std::size_t>(1, robot_.axes.size()))),
                 logger_),
      heartbeat_node_(heartbeat_node_of(robot_, options_)),
      own_heartbeat_(heartbeat_node_, 0, logger_),
      emcy_(logger_) {
  const auto nodes = configured_nodes(robot_);
  if (heartbeat_node_ != 0 &&
      options_.drive_heartbeat_consumer_ms <= options_.master_heartbeat_ms) {
    throw std::invalid_argument(fmt::format(
        "MasterOptions: the drives' consumer time {} ms must be longer than the master's heartbeat "
        "period {} ms (CiA 301 §7.2.8.3.2.2); 3 periods are usual",
        options_.drive_heartbeat_consumer_ms, options_.master_heartbeat_ms));
  }
  image_ = std::make_unique<ProcessImage>(nodes, options_.image, logger_);
  emcy_.set_code_namer(drive_error_namer());
  emcy_.set_active(true);
  emcy_.on_emcy([this](const canopen::EmcyMessage& m) {
    node_state(m.node).last_emcy = m;
    if (m.is_reset()) {
      logger_->info("{}: EMCY error reset", axis_label(m.node));
    } else {
      logger_->warn("{}: {}", axis_label(m.node), emcy_.describe(m));
    }
  });
  nmt_.on_boot_up([this](const canopen::BootUpEvent& e) {
    logger_->info("{}: boot-up (#{})", axis_label(e.node), e.count);
    node_state(e.node).controlword.reset();
    node_state(e.node).home_offset.reset();  // the drive's stored value again
    auto runs = bring_ups_;
    for (auto& run : runs)
      run->on_boot_up(e.node);
    end_watches(e.node, WatchEnd::BootUp);
  });
  heartbeat_.on_event([this](const canopen::HeartbeatEvent& e) {
    switch (e.kind) {
      case canopen::HeartbeatEventKind::Timeout: {
        if (bus_was_away()) {
          logger_->warn("{}: no heartbeat while the bus was away: not lost", axis_label(e.node));
          break;
        }
        // Heartbeats lost on a lossy bus while the TPDOs still come: the node
        // is alive (a silent node loses its TPDOs first, at lost_after()).
        const DriveImage* d = image_->drive(e.node);
        const auto last = d != nullptr ? d->last_update() : std::nullopt;
        if (last && executor_.now() - *last < image_->lost_after()) {
          logger_->warn("{}: no heartbeat for {} ms, but its TPDOs come: not lost",
                        axis_label(e.node), options_.heartbeat_consumer_ms);
          break;
        }
        logger_->error("{}: heartbeat lost (no heartbeat for {} ms)", axis_label(e.node),
                       options_.heartbeat_consumer_ms);
        end_watches(e.node, WatchEnd::Lost);
        break;
      }
      case canopen::HeartbeatEventKind::Recovered:
        logger_->info("{}: heartbeat back ({})", axis_label(e.node), canopen::to_string(e.state));
        break;
      case canopen::HeartbeatEventKind::StateChanged:
        logger_->info("{}: NMT {} -> {}", axis_label(e.node), canopen::to_string(e.previous_state),
                      canopen::to_string(e.state));
        break;
      default:
        break;
    }
  });
  image_->on_update([this](const ImageUpdate& u) { on_image_update(u); });
  image_->on_lost([this](const NodeLostEvent& e) {
    if (e.lost && bus_was_away()) {
      logger_->warn("{}: no TPDO{} while the bus was away: not lost", axis_label(e.node), e.tpdo);
    } else if (e.lost && heartbeat_alive(e.node)) {
      // TPDOs lost on a lossy bus while the heartbeat still comes and says
      // Operational: the node is alive (a silent node loses its heartbeat
      // too, and the heartbeat time-out then finds its TPDOs silent: lost
      // then). A heartbeat saying Stopped or Pre-operational explains the
      // silence: lost now.
      logger_->warn("{}: no TPDO{} for {}, but its heartbeat comes: not lost", axis_label(e.node),
                    e.tpdo, seconds_text(image_->lost_after()));
    } else if (e.lost) {
      logger_->error("{}: no TPDO{} for {} (event timer x {}): node lost", axis_label(e.node),
                     e.tpdo, seconds_text(image_->lost_after()), options_.image.lost_factor);
      end_watches(e.node, WatchEnd::Lost);
    } else {
      logger_->info("{}: TPDOs back", axis_label(e.node));
    }
  });
  heartbeat_rate_ = std::make_unique<HeartbeatRate>(*this);
  link_watch_ = std::make_unique<LinkWatch>(*this);
  driver_.add(*link_watch_);
  driver_.add(nmt_);
  driver_.add(heartbeat_);
  driver_.add(*heartbeat_rate_);
  driver_.add(own_heartbeat_);
  driver_.add(emcy_);
  image_->add_to(driver_);
  for (const auto n : nodes)
    (void)sdo(n);
  watch_link();
}

Master::~Master() {
  *alive_ = false;
  for (auto& [id, w] : watches_) {
    if (w->timer != 0)
      executor_.cancel(w->timer);
  }
  watches_.clear();
  for (auto& [n, run] : homings_)
    run->detach();
  for (auto& [n, run] : probe_homings_)
    run->detach();
  for (auto& run : bring_ups_)
    run->detach();
  for (auto& run : home_alls_)
    run->detach();
  for (auto& run : moves_)
    run->detach();
  for (auto& run : cyclic_moves_)
    run->detach();
  image_->remove_from(driver_);
  for (auto& [n, s] : nodes_)
    driver_.remove(*s->sdo);
  driver_.remove(nmt_);
  driver_.remove(heartbeat_);
  driver_.remove(*heartbeat_rate_);
  driver_.remove(own_heartbeat_);
  driver_.remove(emcy_);
}

void Master::post(std::function<void()> fn) {
  executor_.post([alive = alive_, fn = std::move(fn)] {
    if (*alive)
      fn();
  });
}

std::string Master::axis_label(std::uint8_t node) const {
  if (const auto* a = axis(node))
    return fmt::format("node {} ({})", node, a->name);
  return fmt::format("node {}", node);
}

Master::NodeState& Master::node_state(std::uint8_t node) {
  auto& slot = nodes_[node];
  if (!slot) {
    slot = std::make_unique<NodeState>();
    slot->node = node;
  }
  return *slot;
}

canopen::SdoClient& Master::sdo(std::uint8_t node) {
  NodeState& s = node_state(node);
  if (!s.sdo) {
    canopen::SdoClientConfig config;
    config.timeout = options_.sdo_timeout;
    config.retries = options_.sdo_retries;
    s.sdo = std::make_unique<canopen::SdoClient>(node, logger_, config);
    driver_.add(*s.sdo);
  }
  return *s.sdo;
}

std::string Master::duplicate_evidence(std::uint8_t node) {
  NodeState& st = node_state(node);
  if (!st.duplicate.empty())
    return st.duplicate;
  if (st.sdo) {
    const auto extra = st.sdo->counters().unrequested_responses;
    if (extra > 0) {
      return fmt::format("{} SDO answer{} more than the requests sent: two answers to one request",
                         extra, extra == 1 ? "" : "s");
    }
  }
  return {};
}

void Master::duplicate_heartbeats(std::uint8_t node, std::string evidence) {
  NodeState& st = node_state(node);
  if (st.duplicate.empty()) {
    st.duplicate = std::move(evidence);
    logger_->error("{}: two devices answer as node-ID {} ({})", axis_label(node), node,
                   st.duplicate);
  }
  auto runs = bring_ups_;
  for (auto& run : runs)
    run->on_duplicate(node, st.duplicate);
  end_watches(node, WatchEnd::Lost);  // judged as DuplicateNode (bus_judged)
}

Failure Master::duplicate_failure(std::uint8_t node, const std::string& evidence) const {
  return Failure{
      FailureKind::DuplicateNode, node,
      fmt::format("{}: two devices answer as node-ID {} ({})", axis_label(node), node, evidence),
      fmt::format("give each device on the bus {} its own node-ID (the drive's node-ID setting, "
                  "or LSS), then bring the network up again; `ds402-master scan` lists the "
                  "node-IDs that answer",
                  bus_.interface_name())};
}

Failure Master::bus_judged(Failure failure, canopen::TimePoint since) const {
  // Whatever went wrong with a node that two devices answer as: that first.
  if (failure && failure.kind != FailureKind::DuplicateNode && failure.node != 0) {
    if (const auto it = nodes_.find(failure.node);
        it != nodes_.end() && !it->second->duplicate.empty())
      return duplicate_failure(failure.node, it->second->duplicate);
  }
  const canopen::LinkState link = bus_.link_state();
  const bool away_now = link != canopen::LinkState::Up || !link_up_;
  const bool was_away = link_back_at_ && *link_back_at_ >= since;
  if (!failure || (!away_now && !was_away) || failure.kind == FailureKind::BusError ||
      failure.kind == FailureKind::BadArgument || failure.kind == FailureKind::DuplicateNode) {
    return failure;
  }
  Failure f;
  f.kind = FailureKind::BusError;
  f.node = failure.node;
  if (away_now) {
    const std::string why =
        bus_.error() ? bus_.error().message() : std::string(canopen::to_string(link));
    f.message = fmt::format("the bus went away ({} is {}: {}), so: {}", bus_.interface_name(),
                            canopen::to_string(link), why, failure.message);
  } else {
    f.message = fmt::format(
        "the bus went away for {} and came back; then: {} (a drive reacts to the lost connection "
        "per its 0x6007 abort connection option code)",
        seconds_text(last_outage_), failure.message);
  }
  f.hint = fmt::format(
      "the drives were not lost, the master's connection to the bus {} was: bring the bus back "
      "(the ipc: hub: `ds402-can hub` or the drive emulator; a SocketCAN interface: ip link set "
      "up), then run the command again",
      bus_.interface_name());
  return f;
}

Failure Master::sdo_failure(const canopen::SdoResult& result, std::string_view what) const {
  // A transfer that broke off because a second server answered too.
  if (const auto it = nodes_.find(result.node); it != nodes_.end()) {
    const NodeState& st = *it->second;
    const auto extra = st.sdo ? st.sdo->counters().unrequested_responses : 0;
    if (!st.duplicate.empty() || extra > 0) {
      return duplicate_failure(
          result.node,
          !st.duplicate.empty()
              ? st.duplicate
              : fmt::format("{} SDO answer{} more than the requests sent: two answers to "
                            "one request; {} failed",
                            extra, extra == 1 ? "" : "s", what));
    }
  }
  Failure f;
  f.node = result.node;
  const std::string where = fmt::format("{}: {}", axis_label(result.node), what);
  if (result.timed_out()) {
    if (driver_.failed_sends() > 0) {
      f.kind = FailureKind::BusError;
      f.message = fmt::format("{}: no answer, and the bus refused {} frames", where,
                              driver_.failed_sends());
      f.hint =
          fmt::format("check the bus {} (is the hub or the interface up?)", bus_.interface_name());
    } else {
      f.kind = FailureKind::MissingNode;
      f.message =
          fmt::format("{}: no SDO answer within {}{}", where, seconds_text(options_.sdo_timeout),
                      result.attempts > 1 ? fmt::format(", {} attempts", result.attempts) : "");
      f.hint = fmt::format(
          "check that drive {} is powered, has node-ID {} and is on the bus {} "
          "(`ds402-master scan` lists the nodes that answer)",
          result.node, result.node, bus_.interface_name());
    }
    return bus_judged(std::move(f), executor_.now());
  }
  f.kind = FailureKind::SdoFailed;
  f.message = fmt::format("{}: {}", where, result.error.message());
  f.hint =
      result.remote
          ? "the drive refused the access; check the value against the drive's object dictionary"
          : "the transfer broke off; retry, and check the bus for errors";
  return f;
}

// ---- watches ----------------------------------------------------------------

std::uint64_t Master::watch(std::uint8_t node, Predicate predicate, canopen::Duration timeout,
                            bool check_now, WatchDone done) {
  const std::uint64_t id = next_watch_++;
  auto w = std::make_unique<Watch>();
  w->node = node;
  w->predicate = std::move(predicate);
  w->done = std::move(done);
  w->timer = executor_.schedule_after(timeout, [this, id, alive = alive_] {
    if (!*alive)
      return;
    auto it = watches_.find(id);
    if (it == watches_.end())
      return;
    auto finished = std::move(it->second);
    watches_.erase(it);
    finished->done(WatchEnd::Timeout);
  });
  watches_.emplace(id, std::move(w));
  if (check_now) {
    post([this, id] {
      auto it = watches_.find(id);
      if (it == watches_.end())
        return;
      const DriveImage* d = image_->drive(it->second->node);
      if (d == nullptr || !d->has_statusword() || !it->second->predicate(*d))
        return;
      auto finished = std::move(it->second);
      watches_.erase(it);
      executor_.cancel(finished->timer);
      finished->done(WatchEnd::Satisfied);
    });
  }
  return id;
}

void Master::end_watches(std::uint8_t node, WatchEnd reason) {
  std::vector<std::unique_ptr<Watch>> ended;
  for (auto it = watches_.begin(); it != watches_.end();) {
    if (it->second->node == node) {
      ended.push_back(std::move(it->second));
      it = watches_.erase(it);
    } else {
      ++it;
    }
  }
  for (auto& w : ended) {
    executor_.cancel(w->timer);
    w->done(reason);
  }
}

void Master::on_image_update(const ImageUpdate& update) {
  const DriveImage* d = image_->drive(update.node);
  if (d == nullptr)
    return;
  if (const auto h = homings_.find(update.node); h != homings_.end())
    h->second->observe(*d);
  if (const auto p = probe_homings_.find(update.node); p != probe_homings_.end())
    p->second->observe(*d);
  std::vector<std::uint64_t> satisfied;
  for (const auto& [id, w] : watches_) {
    if (w->node == update.node && w->predicate(*d))
      satisfied.push_back(id);
  }
  for (const auto id : satisfied) {
    auto it = watches_.find(id);
    if (it == watches_.end())
      continue;  // ended by an earlier callback
    auto w = std::move(it->second);
    watches_.erase(it);
    executor_.cancel(w->timer);
    w->done(WatchEnd::Satisfied);
  }
}

// ---- CiA 402 state machine ------------------------------------------------

void Master::write_controlword(std::uint8_t node, std::uint16_t controlword, FailureDone done) {
  write_value<std::uint16_t>(node, od402::k6040_controlword, 0, controlword,
                             [this, node, controlword, done = std::move(done)](const Failure& f) {
                               if (!f)
                                 node_state(node).controlword = controlword;
                               done(f);
                             });
}

void Master::read_fault(std::uint8_t node, std::function<void(std::uint16_t, std::string)> done) {
  read_value<std::uint16_t>(
      node, od402::k603f_error_code, 0,
      [this, node, done = std::move(done)](const Failure& f, std::uint16_t code) {
        std::string text = f ? fmt::format("0x603F could not be read ({})", f.message)
                             : fmt::format("0x603F = {}", describe_drive_error(code));
        if (const auto& e = node_state(node).last_emcy; e && !e->is_reset()) {
          text += fmt::format("; last EMCY: {}", emcy_.describe(*e));
        }
        done(f ? 0 : code, std::move(text));
      });
}

void Master::drive_to(std::uint8_t node, DriveState target, FailureDone done) {
  drive_step(node, target, 8, std::move(done));
}

namespace {

struct StateStep {
  std::optional<std::uint16_t> controlword;  // none: only wait
  DriveState expect;
};

// The next controlword on the way from `now` to `target` (IEC 61800-7-201
// figure "state machine"): up through 2, 3, 4 and down through 5, 6, 7, 9, 12.
std::optional<StateStep> next_step(DriveState now, DriveState target) {
  using cia402::DriveCommand;
  const auto cw = [](DriveCommand c) { return cia402::controlword_for(c); };
  const auto rank = [](DriveState s) {
    switch (s) {
      case DriveState::SwitchOnDisabled:
        return 0;
      case DriveState::ReadyToSwitchOn:
        return 1;
      case DriveState::SwitchedOn:
        return 2;
      case DriveState::OperationEnabled:
        return 3;
      default:
        return -1;
    }
  };
  switch (now) {
    case DriveState::NotReadyToSwitchOn:
      return StateStep{std::nullopt, DriveState::SwitchOnDisabled};
    case DriveState::FaultReactionActive:
      return StateStep{std::nullopt, DriveState::Fault};
    case DriveState::QuickStopActive:
      return StateStep{cw(DriveCommand::DisableVoltage), DriveState::SwitchOnDisabled};
    case DriveState::Fault:
      return std::nullopt;  // the caller resets the fault
    default:
      break;
  }
  const int from = rank(now);
  const int to = rank(target);
  if (from < 0 || to < 0 || from == to)
    return std::nullopt;
  if (to > from) {
    switch (now) {
      case DriveState::SwitchOnDisabled:
        return StateStep{cw(DriveCommand::Shutdown), DriveState::ReadyToSwitchOn};
      case DriveState::ReadyToSwitchOn:
        return StateStep{cw(DriveCommand::SwitchOn), DriveState::SwitchedOn};
      default:
        return StateStep{cw(DriveCommand::EnableOperation), DriveState::OperationEnabled};
    }
  }
  switch (target) {
    case DriveState::SwitchedOn:
      return StateStep{cw(DriveCommand::DisableOperation), DriveState::SwitchedOn};
    case DriveState::ReadyToSwitchOn:
      return StateStep{cw(DriveCommand::Shutdown), DriveState::ReadyToSwitchOn};
    default:
      return StateStep{cw(DriveCommand::DisableVoltage), DriveState::SwitchOnDisabled};
  }
}

}  // namespace

void Master::drive_step(std::uint8_t node, DriveState target, int steps_left, FailureDone done) {
  const DriveImage* d = image_->drive(node);
  if (d == nullptr || !d->has_statusword()) {
    done(Failure{FailureKind::MissingNode, node,
                 fmt::format("{}: no statusword TPDO received from the drive", axis_label(node)),
                 "bring the network up first (`ds402-master home` and `home-all` do), and check "
                 "that the drive "
                 "is operational"});
    return;
  }
  const auto state = cia402::decode_state(d->statusword);
  const auto state_text = [&] {
    return fmt::format("{} (statusword 0x{:04X})",
                       state ? cia402::to_string(*state) : "no valid state", d->statusword);
  };
  if (state && *state == target) {
    const std::uint16_t enable = cia402::controlword_for(cia402::DriveCommand::EnableOperation);
    if (target == DriveState::OperationEnabled && node_state(node).controlword != enable) {
      // Bits 4 (homing start) and 8 (halt) low, so that the next 0x1F is an edge.
      write_controlword(node, enable, std::move(done));
      return;
    }
    done(Failure{});
    return;
  }
  if (steps_left <= 0) {
    done(Failure{FailureKind::StateTimeout, node,
                 fmt::format("{}: did not reach {}; it is in {}", axis_label(node),
                             cia402::to_string(target), state_text()),
                 "check the drive's power stage and its error code (`ds402-master status`)"});
    return;
  }
  const auto on_watch = [this, node, target, steps_left, done](WatchEnd end,
                                                               std::string waited_for) {
    const DriveImage* now = image_->drive(node);
    switch (end) {
      case WatchEnd::Satisfied:
        drive_step(node, target, steps_left - 1, done);
        return;
      case WatchEnd::Timeout: {
        const auto s = cia402::decode_state(now->statusword);
        done(Failure{FailureKind::StateTimeout, node,
                     fmt::format("{}: waited {} for {}; the drive shows {} (statusword 0x{:04X})",
                                 axis_label(node), seconds_text(options_.state_timeout), waited_for,
                                 s ? cia402::to_string(*s) : "no valid state", now->statusword),
                     "check the drive's power stage and its error code (`ds402-master status`)"});
        return;
      }
      case WatchEnd::BootUp:
        done(Failure{FailureKind::NodeReset, node,
                     fmt::format("{}: boot-up while waiting for {}: the drive was reset",
                                 axis_label(node), waited_for),
                     "check the drive's power supply, then bring the network up again"});
        return;
      case WatchEnd::Lost:
        done(Failure{FailureKind::NodeLost, node,
                     fmt::format("{}: lost (no TPDO or heartbeat) while waiting for {}",
                                 axis_label(node), waited_for),
                     "check the drive's power and its CAN connection"});
        return;
    }
  };
  if (state && *state == DriveState::Fault) {
    read_fault(node, [this, node, on_watch, done](std::uint16_t, std::string fault) {
      logger_->warn("{}: in Fault: {}; resetting the fault", axis_label(node), fault);
      write_controlword(node, 0x0000, [this, node, on_watch, done, fault](const Failure& f) {
        if (f)
          return done(f);
        write_controlword(
            node, cia402::controlword_for(cia402::DriveCommand::FaultReset),
            [this, node, on_watch, done, fault](const Failure& f2) {
              if (f2)
                return done(f2);
              watch(
                  node,
                  [](const DriveImage& i) {
                    const auto s = cia402::decode_state(i.statusword);
                    return s && *s != DriveState::Fault && *s != DriveState::FaultReactionActive;
                  },
                  options_.state_timeout, true,
                  [this, node, on_watch, done, fault](WatchEnd end) {
                    if (end == WatchEnd::Timeout) {
                      done(Failure{FailureKind::DriveFault, node,
                                   fmt::format("{}: stays in Fault after a fault reset: {}",
                                               axis_label(node), fault),
                                   "remove the cause of the fault, then retry"});
                      return;
                    }
                    on_watch(end, "the fault reset");
                  });
            });
      });
    });
    return;
  }
  const auto step = state ? next_step(*state, target) : std::optional<StateStep>{};
  if (!step) {
    if (!state) {
      watch(
          node, [](const DriveImage& i) { return cia402::decode_state(i.statusword).has_value(); },
          options_.state_timeout, false,
          [on_watch](WatchEnd end) { on_watch(end, "a valid state"); });
      return;
    }
    done(Failure{
        FailureKind::BadArgument, node,
        fmt::format("{}: no way from {} to {}", axis_label(node), state_text(),
                    cia402::to_string(target)),
        "request Switch on disabled, Ready to switch on, Switched on or Operation enabled"});
    return;
  }
  const DriveState expect = step->expect;
  const auto wait = [this, node, expect, on_watch] {
    watch(
        node,
        [expect](const DriveImage& i) {
          const auto s = cia402::decode_state(i.statusword);
          return s && *s == expect;
        },
        options_.state_timeout, true,
        [on_watch, expect](WatchEnd end) {
          on_watch(end, std::string(cia402::to_string(expect)));
        });
  };
  if (!step->controlword) {
    wait();
    return;
  }
  write_controlword(node, *step->controlword, [wait, done](const Failure& f) {
    if (f)
      return done(f);
    wait();
  });
}

// ---- SDO, NMT, listening ---------------------------------------------------

void Master::sdo_read(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                      canopen::SdoClient::Callback done) {
  sdo(node).upload(executor_.now(), driver_.sink(), index, sub, std::move(done));
  driver_.poke();
}

void Master::sdo_write(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                       std::vector<std::uint8_t> data, canopen::SdoClient::Callback done) {
  if (index == cia402::od::k607c_home_offset) {
    // What HomingRun knows of 0x607C (NodeState::home_offset) follows raw writes too.
    std::optional<std::int32_t> value;
    if (data.size() == 4) {
      value = static_cast<std::int32_t>(static_cast<std::uint32_t>(data[0]) | static_cast<std::uint32_t>(data[1]) << 8 |
                                        static_cast<std::uint32_t>(data[2]) << 16 |
                                        static_cast<std::uint32_t>(data[3]) << 24);
    }
    node_state(node).home_offset.reset();
    done = [this, node, value, done = std::move(done)](const canopen::SdoResult& r) {
      if (r && value)
        node_state(node).home_offset = value;
      if (done)
        done(r);
    };
  }
  sdo(node).download(executor_.now(), driver_.sink(), index, sub, data, std::move(done));
  driver_.poke();
}

void Master::nmt(canopen::NmtCommand command, std::uint8_t node) {
  nmt_.command(command, node, driver_.sink());
  driver_.poke();
}

void Master::listen() {
  if (listening_)
    return;
  listening_ = true;
  std::uint8_t sub = 1;
  for (const auto& a : robot_.axes) {
    (void)heartbeat_.set_entry(
        sub++, canopen::HeartbeatConsumerEntry{a.node, options_.heartbeat_consumer_ms});
  }
  image_->set_active(true, executor_.now());
  driver_.poke();
}

void Master::watch_link() {
  look_at_link();
  executor_.schedule_after(kLinkPoll, [this, alive = alive_] {
    if (*alive)
      watch_link();
  });
}

void Master::look_at_link() {
  const bool up = bus_.link_state() == canopen::LinkState::Up;
  const canopen::TimePoint now = executor_.now();
  if (link_up_ && !up) {
    link_lost_at_ = now;
    link_given_up_ = false;
    logger_->error("the bus went away ({}: {}); waiting up to {} for it to come back",
                   bus_.interface_name(),
                   bus_.error() ? bus_.error().message() : canopen::to_string(bus_.link_state()),
                   seconds_text(options_.bus_away_limit));
  } else if (!up && !link_given_up_ && now - link_lost_at_ >= options_.bus_away_limit) {
    // Bounded: the operations waiting on the drives end now, each as a BusError (bus_judged()).
    link_given_up_ = true;
    logger_->error("the bus has been away for {}: ending the running operations",
                   seconds_text(now - link_lost_at_));
    std::set<std::uint8_t> waiting;
    for (const auto& [id, w] : watches_)
      waiting.insert(w->node);
    for (const auto n : waiting)
      end_watches(n, WatchEnd::Lost);
  } else if (!link_up_ && up) {
    last_outage_ = now - link_lost_at_;
    link_back_at_ = now;
    logger_->warn("the bus is back after {}; re-checking the drives", seconds_text(last_outage_));
    link_up_ = true;  // before after_outage(), which sends: a report of the link from inside sees it up
    after_outage();
  }
  link_up_ = up;
}

bool Master::heartbeat_alive(std::uint8_t node) const {
  const auto seen = heartbeat_.last_seen(node);
  return seen && executor_.now() - *seen < std::chrono::milliseconds(options_.heartbeat_consumer_ms) &&
         heartbeat_.remote_state(node) == canopen::NmtState::Operational;
}

bool Master::bus_was_away() const {
  if (!link_up_ || bus_.link_state() != canopen::LinkState::Up)
    return true;
  return link_back_at_ && executor_.now() - *link_back_at_ < image_->lost_after() + kLinkPoll;
}

void Master::after_outage() {
  // The drives lost the master's heartbeat too: CiA 301's error behaviour
  // (0x1029, default Pre-operational) stopped their PDOs. Start them again;
  // what their 0x6007 did to the motion the running operations see in the
  // next TPDOs (a homing that was stopped fails, naming the outage).
  for (const auto n : nmt_started_)
    nmt_.start(n, driver_.sink());
  driver_.poke();
  const canopen::TimePoint back = executor_.now();
  executor_.schedule_after(image_->lost_after() + kLinkPoll, [this, back, alive = alive_] {
    if (!*alive || link_back_at_ != back)
      return;
    for (const auto n : nmt_started_) {
      const DriveImage* d = image_->drive(n);
      const auto last = d != nullptr ? d->last_update() : std::nullopt;
      if (!last || *last < back) {
        logger_->error("{}: no TPDO since the bus came back: node lost", axis_label(n));
        end_watches(n, WatchEnd::Lost);
      }
    }
  });
}

void Master::start_heartbeat() {
  if (heartbeat_node_ == 0 || own_heartbeat_.producer_time() != 0)
    return;
  logger_->info(
      "master heartbeat: node {} every {} ms (COB-ID 0x{:03X}); the drives consume it "
      "with {} ms",
      heartbeat_node_, options_.master_heartbeat_ms, 0x700 + heartbeat_node_,
      options_.drive_heartbeat_consumer_ms);
  (void)own_heartbeat_.set_producer_time(options_.master_heartbeat_ms, executor_.now());
  own_heartbeat_.set_state(canopen::NmtState::Operational, executor_.now());
  driver_.poke();
}

void Master::release(FailureDone done) {
  struct Pending {
    std::size_t open = 0;
    Failure first;
    FailureDone done;
  };
  auto p = std::make_shared<Pending>();
  p->done = std::move(done);
  const std::set<std::uint8_t> nodes = std::exchange(consuming_, {});
  const auto stop_heartbeat = [this, p] {
    (void)own_heartbeat_.set_producer_time(0, executor_.now());
    driver_.poke();
    p->done(p->first);
  };
  if (nodes.empty()) {
    post(stop_heartbeat);
    return;
  }
  p->open = nodes.size();
  for (const auto n : nodes) {
    write_value<std::uint32_t>(n, canopen::od::k1016_consumer_heartbeat_time, 1, 0,
                               [this, p, n, stop_heartbeat](const Failure& f) {
                                 if (f) {
                                   logger_->warn("{}: the master's heartbeat is still consumed: {}",
                                                 axis_label(n), f.text());
                                   if (!p->first)
                                     p->first = f;
                                 }
                                 if (--p->open == 0)
                                   stop_heartbeat();
                               });
  }
}

std::optional<double> Master::position_deg(std::uint8_t node) const {
  const DriveImage* d = image_->drive(node);
  if (d == nullptr || !d->has_position())
    return std::nullopt;
  return degrees_of(axis(node), d->position_actual);
}

std::vector<HomingProgress> Master::homing_progress() const {
  std::map<std::uint8_t, HomingProgress> by_node = ended_homings_;
  for (const auto& [n, run] : homings_)
    by_node[n] = run->progress();
  for (const auto& [n, run] : probe_homings_)
    by_node[n] = run->progress();
  std::vector<HomingProgress> out;
  for (auto& [n, p] : by_node)
    out.push_back(std::move(p));
  return out;
}

std::optional<canopen::EmcyMessage> Master::last_emcy(std::uint8_t node) const {
  const auto it = nodes_.find(node);
  if (it == nodes_.end())
    return std::nullopt;
  return it->second->last_emcy;
}

std::string Master::describe(const canopen::EmcyMessage& message) const {
  return emcy_.describe(message);
}

// ---- status and scan ----------------------------------------------------------

void Master::status(Done<std::vector<NodeStatus>> done) {
  struct Pending {
    std::vector<NodeStatus> nodes;
    std::size_t open = 0;
    Done<std::vector<NodeStatus>> done;
  };
  auto p = std::make_shared<Pending>();
  p->done = std::move(done);
  for (const auto& a : robot_.axes) {
    NodeStatus s;
    s.node = a.node;
    s.axis = a.name;
    s.nmt_state = heartbeat_.remote_state(a.node);
    p->nodes.push_back(s);
  }
  p->open = p->nodes.size();
  for (std::size_t i = 0; i < p->nodes.size(); ++i) {
    const std::uint8_t n = p->nodes[i].node;
    const auto finish = [p, i](const Failure& f) {
      if (f && !p->nodes[i].failure)
        p->nodes[i].failure = f;
      if (--p->open == 0)
        p->done(p->nodes);
    };
    read_value<std::uint16_t>(
        n, od402::k6041_statusword, 0, [this, p, i, n, finish](const Failure& f, std::uint16_t sw) {
          if (f)
            return finish(f);
          NodeStatus& s = p->nodes[i];
          s.answered = true;
          s.statusword = sw;
          s.state = cia402::decode_state(sw);
          read_value<std::int8_t>(
              n, od402::k6061_modes_of_operation_display, 0,
              [this, p, i, n, finish](const Failure& f2, std::int8_t mode) {
                if (f2)
                  return finish(f2);
                p->nodes[i].mode_display = mode;
                p->nodes[i].homed = statusword_homed(p->nodes[i].statusword, mode);
                read_value<std::int32_t>(
                    n, od402::k6064_position_actual_value, 0,
                    [this, p, i, n, finish](const Failure& f3, std::int32_t pos) {
                      if (f3)
                        return finish(f3);
                      p->nodes[i].position_counts = pos;
                      p->nodes[i].position_deg = degrees_of(axis(n), pos);
                      read_value<std::uint16_t>(
                          n, od402::k603f_error_code, 0,
                          [p, i, finish](const Failure& f4, std::uint16_t code) {
                            if (!f4) {
                              p->nodes[i].error_code = code;
                              p->nodes[i].error_text = describe_drive_error(code);
                            }
                            finish(f4);
                          });
                    });
              });
        });
  }
}

void Master::scan(std::vector<std::uint8_t> nodes, canopen::Duration timeout,
                  Done<std::vector<ScanEntry>> done) {
  if (nodes.empty()) {
    for (unsigned n = 1; n <= 127; ++n)
      nodes.push_back(static_cast<std::uint8_t>(n));
  }
  struct Pending {
    std::map<std::uint8_t, ScanEntry> found;
    std::size_t open = 0;
    Done<std::vector<ScanEntry>> done;
  };
  auto p = std::make_shared<Pending>();
  p->done = std::move(done);
  p->open = nodes.size();
  const canopen::SdoRequestOptions quick{.timeout = timeout};
  const auto close = [this, p] {
    if (--p->open > 0)
      return;
    std::vector<ScanEntry> list;
    for (auto& [n, e] : p->found) {
      e.duplicate = duplicate_evidence(n);
      list.push_back(e);
    }
    p->done(list);
  };
  for (const auto n : nodes) {
    auto& client = sdo(n);
    client.upload(
        executor_.now(), driver_.sink(), canopen::od::k1000_device_type, 0,
        [this, p, n, close, quick](const canopen::SdoResult& r) {
          std::error_code ec;
          const auto type = r.value<std::uint32_t>(ec);
          if (ec)
            return close();
          ScanEntry& e = p->found[n];
          e.node = n;
          e.device_type = type;
          auto identity = std::make_shared<canopen::od::Identity>();
          auto& c = sdo(n);
          const auto id = canopen::od::k1018_identity;
          c.upload(
              executor_.now(), driver_.sink(), id, 1,
              [identity](const canopen::SdoResult& x) {
                std::error_code e1;
                identity->vendor_id = x.value<std::uint32_t>(e1);
              },
              quick);
          c.upload(
              executor_.now(), driver_.sink(), id, 2,
              [identity](const canopen::SdoResult& x) {
                std::error_code e2;
                identity->product_code = x.value<std::uint32_t>(e2);
              },
              quick);
          c.upload(
              executor_.now(), driver_.sink(), id, 3,
              [identity](const canopen::SdoResult& x) {
                std::error_code e3;
                identity->revision_number = x.value<std::uint32_t>(e3);
              },
              quick);
          c.upload(
              executor_.now(), driver_.sink(), id, 4,
              [p, n, identity](const canopen::SdoResult& x) {
                std::error_code e4;
                identity->serial_number = x.value<std::uint32_t>(e4);
                p->found[n].identity = *identity;
              },
              quick);
          c.upload(
              executor_.now(), driver_.sink(), canopen::od::k1008_manufacturer_device_name, 0,
              [p, n, close](const canopen::SdoResult& x) {
                std::error_code e5;
                p->found[n].device_name = x.value<std::string>(e5);
                close();
              },
              quick);
          driver_.poke();
        },
        quick);
  }
  driver_.poke();
}

}  // namespace master
