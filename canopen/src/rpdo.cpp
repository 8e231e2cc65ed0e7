#include "canopen/rpdo.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <stdexcept>
#include <utility>

#include "canopen/nmt.hpp"

namespace canopen {

namespace {

std::string_view fault_name(RpdoFault fault) {
  switch (fault) {
    case RpdoFault::LengthError:
      return "PDO not processed due to length error";
    case RpdoFault::LengthExceeded:
      return "PDO length exceeded";
    case RpdoFault::Timeout:
      return "RPDO timeout";
  }
  return "unknown";
}

std::uint16_t checked_number(std::uint16_t number) {
  if (number == 0 || number > kMaxPdoNumber) {
    throw std::invalid_argument(fmt::format("RPDO number {} is not 1..{}", number, kMaxPdoNumber));
  }
  return number;
}

}  // namespace

Rpdo::Rpdo(ObjectDictionary& dict, std::uint16_t number, std::shared_ptr<spdlog::logger> logger)
    : dict_(dict),
      number_(checked_number(number)),
      communication_index_(static_cast<std::uint16_t>(kRpdoCommunicationBase + number - 1)),
      mapping_index_(static_cast<std::uint16_t>(kRpdoMappingBase + number - 1)),
      logger_(logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.rpdo")) {
  add_pdo_mapping_checks(dict_, communication_index_, mapping_index_, PdoDirection::Receive);
  subscriptions_.bind(dict_);
  const auto changed = [this](const Entry&) { reload(); };
  subscriptions_.add(communication_index_, changed);
  subscriptions_.add(mapping_index_, changed);
  reload();
}

Rpdo::~Rpdo() = default;

bool Rpdo::operating() const noexcept {
  return active_ && comm_.valid() && is_usable_cob_id(CobIdEntry{comm_.cob_id}) &&
         !comm_.extended() &&
         !is_reserved_transmission_type(comm_.transmission_type, PdoDirection::Receive) && map_ok_;
}

bool Rpdo::fault_active(RpdoFault fault) const noexcept {
  return faults_[static_cast<std::size_t>(fault)];
}

void Rpdo::reload() {
  ++revision_;
  const PdoCommunication before = comm_;
  comm_ = read_pdo_communication(dict_, communication_index_);
  const SdoAbort a = map_.resolve(dict_, mapping_index_, PdoDirection::Receive);
  map_ok_ = a == SdoAbort::None && !map_.empty();
  if (a != SdoAbort::None) {
    logger_->error(
        "RPDO{}: the mapping in 0x{:04X} does not resolve ({}, {}); the RPDO is not processed "
        "until "
        "it is mapped again",
        number_, mapping_index_, to_hex(a), meaning(a));
  }
  if (comm_.valid() && comm_.extended()) {
    logger_->error("RPDO{}: COB-ID 0x{:08X} is a 29-bit CAN-ID, which this device does not receive",
                   number_, comm_.cob_id);
  }
  // Data waiting for a SYNC belongs to the mapping it was received with.
  pending_.reset();
  if (!operating()) {
    deadline_.reset();
    last_received_.reset();
    for (std::size_t i = 0; i < faults_.size(); ++i)
      set_fault(static_cast<RpdoFault>(i), false, 0, now_);
  } else if (before.event_timer_ms != comm_.event_timer_ms) {
    deadline_.reset();
    if (last_received_ && comm_.event_timer_ms != 0) {
      deadline_ = *last_received_ + std::chrono::milliseconds(comm_.event_timer_ms);
    }
  }
}

void Rpdo::set_active(bool active, TimePoint now) {
  now_ = now;
  if (active == active_)
    return;
  active_ = active;
  pending_.reset();
  deadline_.reset();
  last_received_.reset();
  last_sync_.reset();
  if (!active) {
    for (std::size_t i = 0; i < faults_.size(); ++i)
      set_fault(static_cast<RpdoFault>(i), false, 0, now);
  }
}

void Rpdo::set_fault(RpdoFault fault, bool active, std::uint8_t received, TimePoint now) {
  auto& state = faults_[static_cast<std::size_t>(fault)];
  if (state == active)
    return;
  state = active;
  if (active) {
    logger_->warn("RPDO{} (COB-ID 0x{:03X}): {} (received {} bytes, mapped {})", number_,
                  comm_.can_id(), fault_name(fault), received, map_.length());
  } else {
    logger_->info("RPDO{}: {} cleared", number_, fault_name(fault));
  }
  if (on_fault_) {
    on_fault_(RpdoFaultEvent{number_, fault, active, received,
                             static_cast<std::uint8_t>(map_.length()), now});
  }
}

void Rpdo::on_frame(const Frame& frame, TimePoint now, FrameSink&) {
  now_ = now;
  // The CAN-ID first: almost every frame on a bus is for another engine.
  if (frame.id != comm_.can_id() || frame.is_remote() || frame.is_error() || frame.is_fd() ||
      frame.is_extended() || !operating()) {
    return;
  }
  ++counters_.received;
  const std::size_t mapped = map_.length();
  if (frame.len < mapped) {
    ++counters_.length_errors;
    set_fault(RpdoFault::LengthExceeded, false, frame.len, now);
    set_fault(RpdoFault::LengthError, true, frame.len, now);
    return;
  }
  set_fault(RpdoFault::LengthError, false, frame.len, now);
  set_fault(RpdoFault::LengthExceeded, frame.len > mapped, frame.len, now);

  last_received_ = now;
  deadline_.reset();
  if (comm_.event_timer_ms != 0)
    deadline_ = now + std::chrono::milliseconds(comm_.event_timer_ms);
  set_fault(RpdoFault::Timeout, false, frame.len, now);

  const std::span<const std::uint8_t> data(frame.data.data(), mapped);
  if (is_synchronous_transmission_type(comm_.transmission_type)) {
    if (sync_window_us_ != 0 && last_sync_ &&
        now > *last_sync_ + std::chrono::microseconds(sync_window_us_)) {
      // CiA 301 0x1007: after the window, synchronous RPDOs are discarded
      // until the next SYNC.
      ++counters_.outside_window;
      logger_->debug(
          "RPDO{}: received {} us after the SYNC, outside the 0x1007 window of {} us; discarded",
          number_, std::chrono::duration_cast<std::chrono::microseconds>(now - *last_sync_).count(),
          sync_window_us_);
      return;
    }
    std::array<std::uint8_t, kPdoMaxLength> held{};
    std::copy(data.begin(), data.end(), held.begin());
    pending_ = held;
    return;
  }
  apply(data, now);
}

ParamStatus Rpdo::set_sync_window_length(std::uint32_t us) {
  sync_window_us_ = us;
  return ParamStatus::Ok;
}

void Rpdo::on_sync(const SyncEvent& sync) {
  now_ = std::max(now_, sync.time);
  last_sync_ = sync.time;
  if (!operating() || !pending_)
    return;
  const auto held = *pending_;
  pending_.reset();
  apply(std::span<const std::uint8_t>(held.data(), map_.length()), sync.time);
}

void Rpdo::apply(std::span<const std::uint8_t> data, TimePoint now) {
  const std::uint32_t revision = revision_;
  for (std::size_t i = 0; i < map_.objects().size(); ++i) {
    // A write hook may change this PDO's own parameters; the rest of the old
    // mapping is not applied then.
    if (revision != revision_)
      break;
    const PdoMappedObject o = map_.objects()[i];
    if (o.entry == nullptr)
      continue;  // dummy
    const SdoAbort a = dict_.write(*o.entry, data.subspan(o.offset, o.size), Via::Pdo);
    if (a != SdoAbort::None) {
      ++counters_.write_aborts;
      // Every time would flood the log at the PDO rate: 1st, 2nd, 4th, 8th...
      if (std::has_single_bit(counters_.write_aborts)) {
        logger_->warn("RPDO{}: {} refused the value {} ({}, {}); {} refusals so far", number_,
                      o.entry->describe(),
                      format_encoded(o.entry->type(), data.subspan(o.offset, o.size)), to_hex(a),
                      meaning(a), counters_.write_aborts);
      }
    }
  }
  ++counters_.applied;
  if (on_receive_)
    on_receive_(*this, now);
}

void Rpdo::on_time(TimePoint now, FrameSink&) {
  now_ = std::max(now_, now);
  if (!deadline_ || now < *deadline_)
    return;
  const TimePoint due = *deadline_;
  deadline_.reset();
  ++counters_.timeouts;
  set_fault(RpdoFault::Timeout, true, 0, due);
}

std::optional<TimePoint> Rpdo::next_deadline() const {
  if (!deadline_)
    return std::nullopt;  // asked after every frame and timer: the cheap test first
  return operating() ? deadline_ : std::nullopt;
}

}  // namespace canopen
