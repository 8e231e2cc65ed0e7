#include "canopen/tpdo.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <stdexcept>
#include <utility>

#include "canopen/nmt.hpp"

namespace canopen {

namespace {

std::uint16_t checked_number(std::uint16_t number) {
  if (number == 0 || number > kMaxPdoNumber) {
    throw std::invalid_argument(fmt::format("TPDO number {} is not 1..{}", number, kMaxPdoNumber));
  }
  return number;
}

}  // namespace

Tpdo::Tpdo(ObjectDictionary& dict, std::uint16_t number, std::shared_ptr<spdlog::logger> logger,
           TpdoOptions options)
    : dict_(dict),
      number_(checked_number(number)),
      communication_index_(static_cast<std::uint16_t>(kTpdoCommunicationBase + number - 1)),
      mapping_index_(static_cast<std::uint16_t>(kTpdoMappingBase + number - 1)),
      options_(options),
      logger_(logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.tpdo")) {
  add_pdo_mapping_checks(dict_, communication_index_, mapping_index_, PdoDirection::Transmit);
  subscriptions_.bind(dict_);
  mapped_.bind(dict_);
  const auto changed = [this](const Entry&) { reload(); };
  subscriptions_.add(communication_index_, changed);
  subscriptions_.add(mapping_index_, changed);
  reload();
}

Tpdo::~Tpdo() = default;

bool Tpdo::operating() const noexcept {
  return active_ && comm_.valid() && is_usable_cob_id(CobIdEntry{comm_.cob_id}) &&
         !comm_.extended() &&
         !is_reserved_transmission_type(comm_.transmission_type, PdoDirection::Transmit) && map_ok_;
}

void Tpdo::reload() {
  const bool was_operating = operating();
  const PdoCommunication before = comm_;
  comm_ = read_pdo_communication(dict_, communication_index_);
  const SdoAbort a = map_.resolve(dict_, mapping_index_, PdoDirection::Transmit);
  map_ok_ = a == SdoAbort::None && !map_.empty();
  if (a != SdoAbort::None) {
    logger_->error(
        "TPDO{}: the mapping in 0x{:04X} does not resolve ({}, {}); the TPDO is not sent until it "
        "is "
        "mapped again",
        number_, mapping_index_, to_hex(a), meaning(a));
  }
  if (comm_.valid() && comm_.extended()) {
    logger_->error("TPDO{}: COB-ID 0x{:08X} is a 29-bit CAN-ID, which this device does not send",
                   number_, comm_.cob_id);
  }
  // The mapped entries to watch for changes. A reload is never triggered by
  // one of them (the PDO records are not mappable), so re-subscribing here is safe.
  mapped_.clear();
  for (const PdoMappedObject& o : map_.objects()) {
    if (o.entry != nullptr)
      mapped_.add(o.entry->index(), o.entry->sub_index(),
                  [this](const Entry&) { on_mapped_change(); });
  }
  if (!operating()) {
    changed_ = forced_ = false;
    event_due_.reset();
    sampled_.reset();
    return;
  }
  if (!was_operating) {
    restart(now_);
    return;
  }
  // Still operating with new parameters: the data layout or the schedule may have changed.
  last_data_.reset();
  sampled_.reset();
  if (before.transmission_type != comm_.transmission_type) {
    sync_started_ = false;
    sync_count_ = 0;
  }
  if (before.event_timer_ms != comm_.event_timer_ms ||
      before.transmission_type != comm_.transmission_type) {
    event_due_.reset();
    if (is_event_driven_transmission_type(comm_.transmission_type) && comm_.event_timer_ms != 0) {
      event_due_ = now_ + std::chrono::milliseconds(comm_.event_timer_ms);
    }
  }
}

void Tpdo::restart(TimePoint now) {
  changed_ = false;
  forced_ = false;
  last_data_.reset();
  last_sent_at_.reset();
  event_due_.reset();
  sync_started_ = false;
  sync_count_ = 0;
  sampled_.reset();
  if (!operating())
    return;
  const std::uint8_t type = comm_.transmission_type;
  if (options_.send_on_activation &&
      (type == kPdoAcyclicSynchronous || is_event_driven_transmission_type(type))) {
    forced_ = true;
  }
  if (is_event_driven_transmission_type(type) && comm_.event_timer_ms != 0) {
    event_due_ = now + std::chrono::milliseconds(comm_.event_timer_ms);
  }
}

void Tpdo::set_active(bool active, TimePoint now) {
  now_ = std::max(now_, now);
  if (active == active_)
    return;
  active_ = active;
  restart(now);
}

void Tpdo::on_mapped_change() {
  const std::uint8_t type = comm_.transmission_type;
  if (type == kPdoAcyclicSynchronous || is_event_driven_transmission_type(type))
    changed_ = true;
}

bool Tpdo::request_transmission() {
  const std::uint8_t type = comm_.transmission_type;
  if (!operating() || !(type == kPdoAcyclicSynchronous || is_event_driven_transmission_type(type)))
    return false;
  forced_ = true;
  return true;
}

TimePoint Tpdo::inhibit_end() const {
  if (!last_sent_at_)
    return TimePoint::min();
  return *last_sent_at_ + std::chrono::microseconds(100 * std::int64_t{comm_.inhibit_time_100us});
}

Tpdo::Data Tpdo::sample() {
  Data data{};
  for (const PdoMappedObject& o : map_.objects()) {
    if (o.entry == nullptr)
      continue;
    if (const SdoAbort a = dict_.read(*o.entry, Via::Pdo); a != SdoAbort::None) {
      ++counters_.read_aborts;
      if (std::has_single_bit(counters_.read_aborts)) {
        logger_->warn(
            "TPDO{}: reading {} gave {} ({}); the stored value is sent; {} refusals so far",
            number_, o.entry->describe(), to_hex(a), meaning(a), counters_.read_aborts);
      }
    }
    const auto bytes = o.entry->bytes();
    std::copy_n(bytes.begin(), std::min<std::size_t>(o.size, bytes.size()),
                data.begin() + o.offset);
  }
  return data;
}

void Tpdo::send(const Data& data, TimePoint now, FrameSink& out) {
  Frame frame;
  frame.id = comm_.can_id();
  frame.len = static_cast<std::uint8_t>(map_.length());
  std::copy_n(data.begin(), map_.length(), frame.data.begin());
  out.send(frame);
  ++counters_.sent;
  last_data_ = data;
  last_sent_at_ = now;
  if (is_event_driven_transmission_type(comm_.transmission_type) && comm_.event_timer_ms != 0) {
    event_due_ = now + std::chrono::milliseconds(comm_.event_timer_ms);
  }
}

void Tpdo::transmit(TimePoint now, FrameSink& out, bool only_if_changed) {
  // Cleared before sampling: a read hook that writes a mapped value makes a new event.
  changed_ = false;
  forced_ = false;
  const Data data = sample();
  if (only_if_changed && last_data_ && *last_data_ == data) {
    ++counters_.unchanged;
    return;
  }
  send(data, now, out);
}

void Tpdo::on_sync(const SyncEvent& sync, FrameSink& out) {
  now_ = std::max(now_, sync.time);
  if (!operating())
    return;
  const std::uint8_t type = comm_.transmission_type;
  if (type == kPdoAcyclicSynchronous) {
    if (changed_ || forced_)
      transmit(sync.time, out, !forced_);
    return;
  }
  if (type == kPdoSynchronousRtr) {
    sampled_ = sample();
    return;
  }
  if (!is_synchronous_transmission_type(type))
    return;
  if (!sync_started_) {
    // CiA 301 §7.5.2.37 sub 6: with a SYNC counter, the first transmission
    // waits for the SYNC whose counter equals the start value.
    const bool use_start = sync.counter.has_value() && comm_.sync_start_value != 0;
    if (use_start && *sync.counter != comm_.sync_start_value)
      return;
    sync_started_ = true;
    sync_count_ = use_start ? type - 1u : 0u;
  }
  if (++sync_count_ >= type) {
    sync_count_ = 0;
    transmit(sync.time, out, false);
  }
}

void Tpdo::on_frame(const Frame& frame, TimePoint now, FrameSink& out) {
  now_ = std::max(now_, now);
  // An RTR for this COB-ID first: almost every frame is something else.
  if (!frame.is_remote() || frame.id != comm_.can_id() || frame.is_extended() || frame.is_fd() ||
      !operating()) {
    return;
  }
  if (!comm_.rtr_allowed()) {
    ++counters_.rtr_refused;
    logger_->debug("TPDO{}: RTR ignored, COB-ID 0x{:08X} has bit 30 (no RTR allowed) set", number_,
                   comm_.cob_id);
    return;
  }
  if (comm_.transmission_type == kPdoSynchronousRtr) {
    if (sampled_)
      send(*sampled_, now, out);
    return;
  }
  transmit(now, out, false);
}

void Tpdo::on_time(TimePoint now, FrameSink& out) {
  now_ = std::max(now_, now);
  if (!operating() || !is_event_driven_transmission_type(comm_.transmission_type))
    return;
  if (event_due_ && now >= *event_due_)
    forced_ = true;  // the event timer is an event (CiA 301 §7.5.2.37)
  if ((changed_ || forced_) && now >= inhibit_end())
    transmit(now, out, !forced_);
}

std::optional<TimePoint> Tpdo::next_deadline() const {
  // Asked after every frame and timer: nothing pending is the cheap, common answer.
  if (!changed_ && !forced_ && !event_due_)
    return std::nullopt;
  if (!operating() || !is_event_driven_transmission_type(comm_.transmission_type))
    return std::nullopt;
  std::optional<TimePoint> due;
  if (changed_ || forced_)
    due = std::max(now_, inhibit_end());
  if (event_due_) {
    const TimePoint timer = std::max(*event_due_, inhibit_end());
    due = due ? std::min(*due, timer) : timer;
  }
  return due;
}

}  // namespace canopen
