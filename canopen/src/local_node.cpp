#include "canopen/local_node.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>
#include <utility>

#include "canopen/od_communication.hpp"

namespace canopen {

namespace {

constexpr std::uint16_t k1006_communication_cycle_period = 0x1006;
constexpr std::uint16_t k1007_synchronous_window_length = 0x1007;
constexpr std::uint16_t k1019_sync_counter_overflow = 0x1019;
constexpr std::uint16_t k1029_error_behaviour = 0x1029;
constexpr std::uint8_t k1029_communication_error = 1;

std::shared_ptr<spdlog::logger> or_silent(std::shared_ptr<spdlog::logger> logger) {
  return logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.node");
}

std::uint64_t value_or(const ObjectDictionary& dict, std::uint16_t index, std::uint8_t sub,
                       std::uint64_t fallback) {
  const Entry* e = dict.find(index, sub);
  if (e == nullptr || e->size() == 0 || e->size() > 8)
    return fallback;
  return load_le(e->bytes().data(), e->size());
}

std::uint8_t array_length(const ObjectDictionary& dict, std::uint16_t index) {
  std::uint8_t n = 0;
  while (n < 254 && dict.find(index, static_cast<std::uint8_t>(n + 1)) != nullptr)
    ++n;
  return n;
}

std::uint8_t checked_node_id(std::uint8_t node_id) {
  if (!is_valid_node_id(node_id)) {
    throw std::invalid_argument(fmt::format("local node: node-ID {} is not 1..127", node_id));
  }
  return node_id;
}

}  // namespace

SdoAbort sdo_abort_of(ParamStatus status) noexcept {
  switch (status) {
    case ParamStatus::Ok:
      return SdoAbort::None;
    case ParamStatus::InvalidValue:
      return SdoAbort::InvalidValue;
    case ParamStatus::ParameterIncompatible:
      return SdoAbort::ParameterIncompatibility;
    case ParamStatus::WrongDeviceState:
      return SdoAbort::DeviceState;
    case ParamStatus::SubindexDoesNotExist:
      return SdoAbort::SubIndexDoesNotExist;
  }
  return SdoAbort::GeneralError;
}

/// Makes `out` the node's sink and `now` its time for one call; frames queued
/// between calls go out first, in order.
class LocalNode::CallScope {
 public:
  CallScope(LocalNode& node, TimePoint now, FrameSink& out) : node_(node) {
    node_.now_ = std::max(node_.now_, now);
    for (const Frame& f : node_.sink_.deferred.frames)
      out.send(f);
    node_.sink_.deferred.frames.clear();
    node_.sink_.current = &out;
  }
  ~CallScope() {
    node_.mirror_emcy();
    node_.sink_.current = nullptr;
  }
  CallScope(const CallScope&) = delete;
  CallScope& operator=(const CallScope&) = delete;

 private:
  LocalNode& node_;
};

LocalNode::LocalNode(ObjectDictionary& dict, std::uint8_t node_id,
                     std::shared_ptr<spdlog::logger> logger, LocalNodeConfig config)
    : dict_(dict),
      node_id_(checked_node_id(node_id)),
      config_(config),
      logger_(or_silent(std::move(logger))),
      nmt_(node_id_, logger_),
      sdo_(dict_, node_id_, logger_, config_.sdo),
      heartbeat_producer_(
          node_id_,
          static_cast<std::uint16_t>(value_or(dict_, od::k1017_producer_heartbeat_time, 0, 0)),
          logger_),
      heartbeat_consumer_(array_length(dict_, od::k1016_consumer_heartbeat_time), logger_),
      sync_consumer_(
          static_cast<std::uint32_t>(value_or(dict_, od::k1005_cob_id_sync, 0, kDefaultCobIdSync)),
          static_cast<std::uint8_t>(value_or(dict_, k1019_sync_counter_overflow, 0, 0)), logger_),
      sync_producer_(
          static_cast<std::uint32_t>(value_or(dict_, od::k1005_cob_id_sync, 0, kDefaultCobIdSync)),
          static_cast<std::uint32_t>(value_or(dict_, k1006_communication_cycle_period, 0, 0)),
          static_cast<std::uint8_t>(value_or(dict_, k1019_sync_counter_overflow, 0, 0)), logger_),
      emcy_(node_id_,
            EmcyProducerOptions{
                .history_capacity = array_length(dict_, od::k1003_pre_defined_error_field),
                .queue_capacity = config_.emcy_queue_capacity},
            logger_),
      life_guarding_(node_id_, logger_),
      time_stamp_(
          static_cast<std::uint32_t>(value_or(dict_, k1012_cob_id_time, 0, kDefaultCobIdTime)),
          logger_) {
  heartbeat_producer_.set_send_on_state_change(config_.heartbeat_on_state_change);
  sdo_.set_enabled(false);

  const auto has_records = [this](std::uint16_t communication, std::uint16_t mapping,
                                  std::uint16_t n) {
    return dict_.find(static_cast<std::uint16_t>(communication + n), 1) != nullptr &&
           dict_.find(static_cast<std::uint16_t>(mapping + n), 0) != nullptr;
  };
  for (std::uint16_t n = 0;
       n < kMaxPdoNumber && has_records(kRpdoCommunicationBase, kRpdoMappingBase, n); ++n) {
    rpdos_.push_back(std::make_unique<Rpdo>(dict_, static_cast<std::uint16_t>(n + 1), logger_));
    rpdos_.back()->on_fault([this](const RpdoFaultEvent& e) { handle_rpdo_fault(e); });
  }
  for (std::uint16_t n = 0;
       n < kMaxPdoNumber && has_records(kTpdoCommunicationBase, kTpdoMappingBase, n); ++n) {
    tpdos_.push_back(
        std::make_unique<Tpdo>(dict_, static_cast<std::uint16_t>(n + 1), logger_, config_.tpdo));
  }

  dict_.for_each_entry([this](const Entry& e) {
    Entry* mutable_entry = dict_.find(e.index(), e.sub_index());
    (e.index() >= 0x1000 && e.index() <= 0x1FFF ? communication_entries_ : application_entries_)
        .push_back(mutable_entry);
  });

  nmt_.on_reset([this](NmtReset reset, TimePoint now) { handle_reset(reset, now); });
  nmt_.on_state_change([this](const NmtStateChange& change) { handle_state(change); });
  sync_consumer_.on_sync([this](const SyncEvent& sync) { handle_sync(sync); });
  sync_producer_.on_sync([this](const SyncEvent& sync) { handle_sync(sync); });
  sync_consumer_.on_length_error([this](const SyncLengthError& e) {
    EmcyError error{.code = EmcyCode::SyncDataLength,
                    .register_bits = ErrorRegister::Communication};
    error.manufacturer[0] = e.received;
    (void)emcy_.raise(error, e.time, sink_);
  });
  heartbeat_consumer_.on_event([this](const HeartbeatEvent& e) { handle_heartbeat(e); });
  life_guarding_.on_event([this](const LifeGuardingEvent& e) { handle_life_guarding(e); });

  subscriptions_.bind(dict_);
  wire_parameters();
  load_parameters();

  // The COB-IDs of the acceptance filters (see the header).
  const ChangeCallback acceptance_changed = [this](const Entry&) { update_acceptance(); };
  const auto watch = [&](std::uint16_t index, std::uint8_t sub) {
    if (dict_.find(index, sub) != nullptr)
      subscriptions_.add(index, sub, acceptance_changed);
  };
  watch(od::k1005_cob_id_sync, 0);
  watch(k1012_cob_id_time, 0);
  watch(od::k1200_sdo_server_parameter, od::k1200_cob_id_client_to_server);
  for (std::uint8_t s = 1; s <= heartbeat_consumer_.entry_count(); ++s)
    watch(od::k1016_consumer_heartbeat_time, s);
  for (std::size_t n = 0; n < rpdos_.size(); ++n)
    watch(static_cast<std::uint16_t>(kRpdoCommunicationBase + n), od::kPdoCobId);
  for (std::size_t n = 0; n < tpdos_.size(); ++n)
    watch(static_cast<std::uint16_t>(kTpdoCommunicationBase + n), od::kPdoCobId);
  update_acceptance();
}

LocalNode::~LocalNode() {
  // The OD keeps the hooks (it cannot drop them); from now on they do nothing.
  *alive_ = false;
}

Rpdo& LocalNode::rpdo(std::size_t n) {
  if (n == 0 || n > rpdos_.size()) {
    throw std::out_of_range(
        fmt::format("local node {}: no RPDO{} (the node has {})", node_id_, n, rpdos_.size()));
  }
  return *rpdos_[n - 1];
}

Tpdo& LocalNode::tpdo(std::size_t n) {
  if (n == 0 || n > tpdos_.size()) {
    throw std::out_of_range(
        fmt::format("local node {}: no TPDO{} (the node has {})", node_id_, n, tpdos_.size()));
  }
  return *tpdos_[n - 1];
}

// ---- parameters ---------------------------------------------------------------

template <ScalarValue T>
void LocalNode::wire(std::uint16_t index, std::uint8_t sub,
                     std::function<ParamStatus(T, ParamWrite)> set) {
  // A write hook lets the engine judge a remote value; a subscription hands
  // every change of the stored value (local ones, resets) to the engine.
  Entry* e = dict_.find(index, sub);
  if (e == nullptr)
    return;
  if (e->type() != data_type_of<T>) {
    logger_->warn("local node {}: {} is {}, not {}; it is not passed on to its engine", node_id_,
                  e->describe(), data_type_name(e->type()), data_type_name(data_type_of<T>));
    return;
  }
  dict_.add_write_hook(index, sub, [alive = alive_, set](WriteRequest& req) {
    if (!*alive)
      return SdoAbort::None;
    return sdo_abort_of(set(decode<T>(req.value.data()), ParamWrite::Remote));
  });
  subscriptions_.add(index, sub, [this, set](const Entry& entry) {
    if (const ParamStatus s = set(entry.get<T>(), ParamWrite::Reload); s != ParamStatus::Ok) {
      logger_->error(
          "local node {}: {} = {} is refused by its engine ({}); the engine keeps its old value",
          node_id_, entry.describe(), format_encoded(entry.type(), entry.bytes()),
          meaning(sdo_abort_of(s)));
    }
  });
}

void LocalNode::wire_parameters() {
  using W = ParamWrite;
  wire<std::uint16_t>(od::k1017_producer_heartbeat_time, 0, [this](std::uint16_t ms, W) {
    life_guarding_.set_heartbeat_producer_time(ms);
    return heartbeat_producer_.set_producer_time(ms, now_);
  });
  wire<std::uint16_t>(od::k100C_guard_time, 0,
                      [this](std::uint16_t ms, W) { return life_guarding_.set_guard_time(ms); });
  wire<std::uint8_t>(od::k100D_life_time_factor, 0, [this](std::uint8_t factor, W) {
    return life_guarding_.set_life_time_factor(factor);
  });
  wire<std::uint32_t>(k1012_cob_id_time, 0,
                      [this](std::uint32_t v, W) { return time_stamp_.set_cob_id(v); });
  for (std::uint8_t s = 1; s <= heartbeat_consumer_.entry_count(); ++s) {
    wire<std::uint32_t>(od::k1016_consumer_heartbeat_time, s, [this, s](std::uint32_t v, W) {
      return heartbeat_consumer_.set_entry(s, v);
    });
  }
  // The producer's rules are the stricter (CAN-ID fixed while generating; 0x1019
  // fixed while 0x1006 runs): it judges first, the consumer follows.
  wire<std::uint32_t>(od::k1005_cob_id_sync, 0, [this](std::uint32_t v, W how) {
    const ParamStatus s = sync_producer_.set_cob_id(v, now_, how);
    return s != ParamStatus::Ok ? s : sync_consumer_.set_cob_id(v);
  });
  wire<std::uint32_t>(k1006_communication_cycle_period, 0, [this](std::uint32_t us, W) {
    return sync_producer_.set_cycle_period(us, now_);
  });
  wire<std::uint32_t>(k1007_synchronous_window_length, 0, [this](std::uint32_t us, W) {
    for (auto& r : rpdos_)
      (void)r->set_sync_window_length(us);
    return ParamStatus::Ok;
  });
  wire<std::uint8_t>(k1019_sync_counter_overflow, 0, [this](std::uint8_t v, W how) {
    const ParamStatus s = sync_producer_.set_counter_overflow(v, how);
    return s != ParamStatus::Ok ? s : sync_consumer_.set_counter_overflow(v);
  });
  wire<std::uint32_t>(od::k1014_cob_id_emcy, 0,
                      [this](std::uint32_t v, W how) { return emcy_.set_cob_id(v, how); });
  wire<std::uint16_t>(od::k1015_inhibit_time_emcy, 0,
                      [this](std::uint16_t v, W) { return emcy_.set_inhibit_time(v); });
  wire<std::uint8_t>(k1029_error_behaviour, k1029_communication_error,
                     [this](std::uint8_t v, W) { return nmt_.set_error_behaviour(v); });

  // 0x1003 / 0x1001 mirror the EMCY producer. An SDO write of 0 to 0x1003:00
  // clears its history (the OD's own hook clears the entries and refuses other values).
  if (dict_.find(od::k1003_pre_defined_error_field, 0) != nullptr) {
    dict_.add_write_hook(od::k1003_pre_defined_error_field, 0,
                         [this, alive = alive_](WriteRequest& req) {
                           if (!*alive)
                             return SdoAbort::None;
                           return sdo_abort_of(emcy_.write_history_count(req.value[0]));
                         });
    dict_.add_read_hook(od::k1003_pre_defined_error_field, 0, [this, alive = alive_](ReadRequest&) {
      if (*alive)
        mirror_emcy();
      return SdoAbort::None;
    });
  }
  if (dict_.find(od::k1001_error_register, 0) != nullptr) {
    dict_.add_read_hook(od::k1001_error_register, 0, [this, alive = alive_](ReadRequest&) {
      if (*alive)
        mirror_emcy();
      return SdoAbort::None;
    });
  }
  // Any change of these entries not made by mirror_emcy() (a reset restoring
  // defaults, an SDO write clearing the history) makes it look again.
  const ChangeCallback mirror_changed = [this](const Entry&) { emcy_mirror_.valid = false; };
  if (dict_.find(od::k1001_error_register, 0) != nullptr)
    subscriptions_.add(od::k1001_error_register, 0, mirror_changed);
  subscriptions_.add(od::k1003_pre_defined_error_field, mirror_changed);
}

void LocalNode::load_parameters() {
  // After a reset the engines take what the OD holds, as at power-on (ParamWrite::Reload).
  const auto u32 = [this](std::uint16_t index, std::uint8_t sub, std::uint64_t fallback) {
    return static_cast<std::uint32_t>(value_or(dict_, index, sub, fallback));
  };
  const auto producer_time =
      static_cast<std::uint16_t>(u32(od::k1017_producer_heartbeat_time, 0, 0));
  (void)heartbeat_producer_.set_producer_time(producer_time, now_);
  life_guarding_.set_heartbeat_producer_time(producer_time);
  (void)life_guarding_.set_guard_time(static_cast<std::uint16_t>(u32(od::k100C_guard_time, 0, 0)));
  (void)life_guarding_.set_life_time_factor(
      static_cast<std::uint8_t>(u32(od::k100D_life_time_factor, 0, 0)));
  (void)time_stamp_.set_cob_id(u32(k1012_cob_id_time, 0, kDefaultCobIdTime));
  for (std::uint8_t s = 1; s <= heartbeat_consumer_.entry_count(); ++s) {
    (void)heartbeat_consumer_.set_entry(s, u32(od::k1016_consumer_heartbeat_time, s, 0));
  }
  const std::uint32_t cob_sync = u32(od::k1005_cob_id_sync, 0, kDefaultCobIdSync);
  const auto overflow = static_cast<std::uint8_t>(u32(k1019_sync_counter_overflow, 0, 0));
  (void)sync_producer_.set_cycle_period(0, now_);  // so that the overflow may change
  (void)sync_producer_.set_cob_id(cob_sync, now_, ParamWrite::Reload);
  (void)sync_producer_.set_counter_overflow(overflow, ParamWrite::Reload);
  (void)sync_producer_.set_cycle_period(u32(k1006_communication_cycle_period, 0, 0), now_);
  (void)sync_consumer_.set_cob_id(cob_sync);
  (void)sync_consumer_.set_counter_overflow(overflow);
  for (auto& r : rpdos_)
    (void)r->set_sync_window_length(u32(k1007_synchronous_window_length, 0, 0));
  (void)emcy_.set_cob_id(u32(od::k1014_cob_id_emcy, 0, cob_id(FunctionCode::SyncOrEmcy, node_id_)),
                         ParamWrite::Reload);
  (void)emcy_.set_inhibit_time(static_cast<std::uint16_t>(u32(od::k1015_inhibit_time_emcy, 0, 0)));
  if (dict_.find(k1029_error_behaviour, k1029_communication_error) != nullptr) {
    (void)nmt_.set_error_behaviour(
        static_cast<std::uint8_t>(u32(k1029_error_behaviour, k1029_communication_error, 0)));
  }
}

// ---- acceptance filters ------------------------------------------------------------

void LocalNode::update_acceptance() {
  // Read from the OD (a subscription may run before the engine's own) and
  // from the engines (one may hold a value it kept after refusing one): the
  // union never misses a frame either listens to.
  std::vector<std::uint32_t> ids{kCobIdNmt, cob_id(FunctionCode::Heartbeat, node_id_)};
  const auto od_value = [this](std::uint16_t index, std::uint8_t sub) -> std::optional<std::uint32_t> {
    const Entry* e = dict_.find(index, sub);
    if (e == nullptr || e->size() != 4)
      return std::nullopt;
    return static_cast<std::uint32_t>(load_le(e->bytes().data(), 4));
  };
  const auto add = [&ids](std::optional<std::uint32_t> cob) {
    if (cob && (*cob & od::kCobIdExtended) == 0)
      ids.push_back(*cob & kStandardIdMask);
  };
  add(od_value(od::k1005_cob_id_sync, 0));
  add(sync_consumer_.cob_id());
  add(od_value(k1012_cob_id_time, 0));
  add(time_stamp_.cob_id());
  add(od_value(od::k1200_sdo_server_parameter, od::k1200_cob_id_client_to_server));
  add(sdo_.request_cob_id());
  for (std::uint8_t s = 1; s <= heartbeat_consumer_.entry_count(); ++s) {
    if (const auto v = od_value(od::k1016_consumer_heartbeat_time, s)) {
      const auto node = static_cast<std::uint8_t>((*v >> 16) & 0xFFU);
      if (is_valid_node_id(node))
        ids.push_back(cob_id(FunctionCode::Heartbeat, node));
    }
    if (const auto e = heartbeat_consumer_.entry(s); e && is_valid_node_id(e->node))
      ids.push_back(cob_id(FunctionCode::Heartbeat, e->node));
  }
  for (std::size_t n = 0; n < rpdos_.size(); ++n) {
    add(od_value(static_cast<std::uint16_t>(kRpdoCommunicationBase + n), od::kPdoCobId));
    add(rpdos_[n]->communication().cob_id);
  }
  for (std::size_t n = 0; n < tpdos_.size(); ++n) {
    add(od_value(static_cast<std::uint16_t>(kTpdoCommunicationBase + n), od::kPdoCobId));
    add(tpdos_[n]->communication().cob_id);
  }
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());

  std::vector<Filter> filters;
  filters.reserve(ids.size() + 1);
  for (const std::uint32_t id : ids) {
    filters.push_back(Filter{.id = id, .mask = kStandardIdMask, .match_extended = true, .extended = false});
  }
  filters.push_back(Filter{.id = 0, .mask = 0, .match_extended = true, .extended = true});
  const auto same = [](const Filter& a, const Filter& b) {
    return a.id == b.id && a.mask == b.mask && a.match_extended == b.match_extended && a.extended == b.extended;
  };
  if (std::equal(filters.begin(), filters.end(), acceptance_.begin(), acceptance_.end(), same))
    return;
  acceptance_ = std::move(filters);
  if (on_acceptance_change_)
    on_acceptance_change_();
}

// ---- NMT ------------------------------------------------------------------------

void LocalNode::restore(bool communication_area) {
  // Local writes without hooks: the OD's checks are for remote writes, and a
  // default is always acceptable. Subscribers (the engines) see each change.
  for (Entry* e : communication_area ? communication_entries_ : application_entries_) {
    (void)dict_.write(*e, e->default_bytes(), Via::Local, RunHooks::No);
  }
}

void LocalNode::handle_reset(NmtReset reset, TimePoint now) {
  now_ = std::max(now_, now);
  if (reset == NmtReset::Application) {
    logger_->info("local node {}: reset application", node_id_);
    restore(false);
    reset_node_ = true;
    return;
  }
  logger_->info("local node {}: reset communication", node_id_);
  restore(true);
  (void)emcy_.write_history_count(0);
  heartbeat_consumer_.restart();
  const ResetKind kind = reset_node_ ? ResetKind::Node : ResetKind::Communication;
  reset_node_ = false;
  if (on_reset_)
    on_reset_(kind);
  load_parameters();
  mirror_emcy();
}

void LocalNode::handle_state(const NmtStateChange& change) {
  const NmtState s = change.to;
  const TimePoint t = change.time;
  heartbeat_producer_.set_state(s, t);
  life_guarding_.set_state(s);
  time_stamp_.set_active(nmt_service_runs(s, NmtService::Time));
  sdo_.set_enabled(nmt_service_runs(s, NmtService::Sdo));
  sync_consumer_.set_active(nmt_service_runs(s, NmtService::Sync));
  sync_producer_.set_active(nmt_service_runs(s, NmtService::Sync), t);
  emcy_.set_active(nmt_service_runs(s, NmtService::Emcy), t);
  const bool pdo = nmt_service_runs(s, NmtService::Pdo);
  for (auto& r : rpdos_)
    r->set_active(pdo, t);
  for (auto& p : tpdos_)
    p->set_active(pdo, t);
  logger_->info("local node {}: NMT {} -> {}", node_id_, to_string(change.from),
                to_string(change.to));
  if (on_state_change_)
    on_state_change_(change);
}

void LocalNode::start(TimePoint now, FrameSink& out) {
  const CallScope scope(*this, now, out);
  nmt_.boot(now, sink_);
}

// ---- events ---------------------------------------------------------------------

void LocalNode::handle_sync(const SyncEvent& sync) {
  if (emcy_.is_active(EmcyCode::SyncDataLength))
    (void)emcy_.clear(EmcyCode::SyncDataLength, sync.time, sink_);
  for (auto& r : rpdos_)
    r->on_sync(sync);
  if (on_sync_)
    on_sync_(sync);
  for (auto& p : tpdos_)
    p->on_sync(sync, sink_);
}

void LocalNode::handle_rpdo_fault(const RpdoFaultEvent& event) {
  const EmcyCode code = emcy_code_of(event.fault);
  if (event.active) {
    EmcyError error{.code = code, .register_bits = ErrorRegister::Communication};
    error.manufacturer[0] = static_cast<std::uint8_t>(event.pdo);
    error.manufacturer[1] = event.received_length;
    error.manufacturer[2] = event.mapped_length;
    (void)emcy_.raise(error, event.time, sink_);
    return;
  }
  // One EMCY code stands for the fault on every RPDO: it clears with the last one.
  const bool still = std::any_of(rpdos_.begin(), rpdos_.end(), [&](const auto& r) {
    return r->number() != event.pdo && r->fault_active(event.fault);
  });
  if (!still)
    (void)emcy_.clear(code, event.time, sink_);
}

void LocalNode::handle_heartbeat(const HeartbeatEvent& event) {
  switch (event.kind) {
    case HeartbeatEventKind::Timeout: {
      EmcyError error{.code = EmcyCode::HeartbeatError,
                      .register_bits = ErrorRegister::Communication};
      error.manufacturer[0] = event.node;
      (void)emcy_.raise(error, event.time, sink_);
      nmt_.communication_error(event.time, sink_);
      break;
    }
    case HeartbeatEventKind::Recovered:
    case HeartbeatEventKind::MonitoringStarted:
      if (!error_control_failing() && emcy_.is_active(EmcyCode::HeartbeatError))
        (void)emcy_.clear(EmcyCode::HeartbeatError, event.time, sink_);
      break;
    case HeartbeatEventKind::BootUp:
    case HeartbeatEventKind::StateChanged:
      break;
  }
  if (on_heartbeat_)
    on_heartbeat_(event);
}

bool LocalNode::error_control_failing() const {
  // EMCY 0x8130 stands for both a heartbeat and a life-guarding failure: it
  // clears when neither is left.
  if (life_guarding_.timed_out())
    return true;
  for (std::uint8_t s = 1; s <= heartbeat_consumer_.entry_count(); ++s) {
    const auto entry = heartbeat_consumer_.entry(s);
    if (entry && entry->used() &&
        heartbeat_consumer_.status(entry->node) == HeartbeatStatus::TimedOut) {
      return true;
    }
  }
  return false;
}

void LocalNode::handle_life_guarding(const LifeGuardingEvent& event) {
  switch (event.kind) {
    case LifeGuardingEventKind::Timeout: {
      const EmcyError error{.code = EmcyCode::HeartbeatError,
                            .register_bits = ErrorRegister::Communication};
      (void)emcy_.raise(error, event.time, sink_);
      nmt_.communication_error(event.time, sink_);
      break;
    }
    case LifeGuardingEventKind::Recovered:
      if (!error_control_failing() && emcy_.is_active(EmcyCode::HeartbeatError))
        (void)emcy_.clear(EmcyCode::HeartbeatError, event.time, sink_);
      break;
  }
  if (on_life_guarding_)
    on_life_guarding_(event);
}

bool LocalNode::emcy_mirrored() const {
  const EmcyMirror& m = emcy_mirror_;
  if (!m.valid || m.error_register != emcy_.error_register() ||
      m.history.size() != emcy_.history_count())
    return false;
  for (std::size_t i = 0; i < m.history.size(); ++i) {
    if (emcy_.history_entry(static_cast<std::uint8_t>(i + 1)) != m.history[i])
      return false;
  }
  return true;
}

void LocalNode::mirror_emcy() {
  // Called around every frame and timer: most calls find nothing to do.
  if (emcy_mirrored())
    return;
  // What is written below, taken first: a subscriber woken by the writes may
  // raise an EMCY, which the next call must then see as a difference.
  EmcyMirror seen{.valid = false, .error_register = emcy_.error_register(), .history = {}};
  for (std::uint8_t s = 1; s <= emcy_.history_count(); ++s)
    seen.history.push_back(emcy_.history_entry(s).value_or(0));
  mirror_emcy_entries();
  seen.valid = true;
  emcy_mirror_ = std::move(seen);
}

void LocalNode::mirror_emcy_entries() {
  // Local writes without hooks; a change notifies (a TPDO mapping 0x1001 sees it).
  if (Entry* reg = dict_.find(od::k1001_error_register, 0);
      reg != nullptr && reg->type() == DataType::Unsigned8) {
    const std::uint8_t value = emcy_.error_register();
    if (reg->bytes()[0] != value)
      (void)dict_.write(*reg, std::span<const std::uint8_t>(&value, 1), Via::Local, RunHooks::No);
  }
  Entry* count = dict_.find(od::k1003_pre_defined_error_field, 0);
  if (count == nullptr || count->type() != DataType::Unsigned8)
    return;
  for (std::uint8_t s = 1; s <= emcy_.history_capacity(); ++s) {
    Entry* field = dict_.find(od::k1003_pre_defined_error_field, s);
    if (field == nullptr || field->type() != DataType::Unsigned32)
      break;
    std::array<std::uint8_t, 4> b{};
    encode(emcy_.history_entry(s).value_or(0), b.data());
    if (!std::equal(b.begin(), b.end(), field->bytes().begin()))
      (void)dict_.write(*field, b, Via::Local, RunHooks::No);
  }
  const std::uint8_t n = emcy_.history_count();
  if (count->bytes()[0] != n)
    (void)dict_.write(*count, std::span<const std::uint8_t>(&n, 1), Via::Local, RunHooks::No);
}

bool LocalNode::raise_error(const EmcyError& error) {
  const bool raised = emcy_.raise(error, now_, sink_);
  mirror_emcy();
  return raised;
}

bool LocalNode::clear_error(EmcyCode code) {
  const bool cleared = emcy_.clear(code, now_, sink_);
  mirror_emcy();
  return cleared;
}

bool LocalNode::send_time(const TimeOfDay& time_of_day) {
  return time_stamp_.send(time_of_day, sink_);
}

bool LocalNode::request_tpdo(std::size_t n) {
  if (n == 0 || n > tpdos_.size())
    return false;
  return tpdos_[n - 1]->request_transmission();
}

// ---- Service ----------------------------------------------------------------------

void LocalNode::on_frame(const Frame& frame, TimePoint now, FrameSink& out) {
  const CallScope scope(*this, now, out);
  mirror_emcy();  // an SDO upload of 0x1003:n reads the stored value
  nmt_.on_frame(frame, now, sink_);
  if (nmt_.state() == NmtState::Initialising)
    return;
  sdo_.on_frame(frame, now, sink_);
  heartbeat_consumer_.on_frame(frame, now, sink_);
  life_guarding_.on_frame(frame, now, sink_);
  sync_consumer_.on_frame(frame, now, sink_);
  time_stamp_.on_frame(frame, now, sink_);
  for (auto& r : rpdos_)
    r->on_frame(frame, now, sink_);
  for (auto& p : tpdos_)
    p->on_frame(frame, now, sink_);
}

void LocalNode::on_time(TimePoint now, FrameSink& out) {
  const CallScope scope(*this, now, out);
  // Every engine: on_time() is harmless for one with nothing due, and keeps
  // each one's notion of the latest time current.
  sdo_.on_time(now, sink_);
  heartbeat_producer_.on_time(now, sink_);
  heartbeat_consumer_.on_time(now, sink_);
  life_guarding_.on_time(now, sink_);
  sync_producer_.on_time(now, sink_);
  for (auto& r : rpdos_)
    r->on_time(now, sink_);
  for (auto& p : tpdos_)
    p->on_time(now, sink_);
  emcy_.on_time(now, sink_);  // last: EMCYs raised above go out in this round
}

std::optional<TimePoint> LocalNode::next_deadline() const {
  if (!sink_.deferred.frames.empty())
    return now_;
  std::optional<TimePoint> due;
  const auto consider = [&due](std::optional<TimePoint> d) {
    if (d && (!due || *d < *due))
      due = d;
  };
  consider(sdo_.next_deadline());
  consider(heartbeat_producer_.next_deadline());
  consider(heartbeat_consumer_.next_deadline());
  consider(life_guarding_.next_deadline());
  consider(sync_producer_.next_deadline());
  consider(emcy_.next_deadline());
  for (const auto& r : rpdos_)
    consider(r->next_deadline());
  for (const auto& p : tpdos_)
    consider(p->next_deadline());
  return due;
}

}  // namespace canopen
