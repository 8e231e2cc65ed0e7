#include "canopen/emcy.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <utility>

namespace canopen {

namespace {

struct CodeName {
  std::uint16_t code;
  std::string_view name;
};

// CiA 301 table "emergency error codes". Exact codes and class prefixes share
// the table: a class is a code whose trailing digits are zero.
constexpr std::array kCodeNames{
    CodeName{0x0000, "error reset or no error"},
    CodeName{0x1000, "generic error"},
    CodeName{0x2000, "current"},
    CodeName{0x2100, "current, CANopen device input side"},
    CodeName{0x2200, "current inside the CANopen device"},
    CodeName{0x2300, "current, CANopen device output side"},
    CodeName{0x3000, "voltage"},
    CodeName{0x3100, "mains voltage"},
    CodeName{0x3200, "voltage inside the CANopen device"},
    CodeName{0x3300, "output voltage"},
    CodeName{0x4000, "temperature"},
    CodeName{0x4100, "ambient temperature"},
    CodeName{0x4200, "device temperature"},
    CodeName{0x5000, "CANopen device hardware"},
    CodeName{0x6000, "CANopen device software"},
    CodeName{0x6100, "internal software"},
    CodeName{0x6200, "user software"},
    CodeName{0x6300, "data set"},
    CodeName{0x7000, "additional modules"},
    CodeName{0x8000, "monitoring"},
    CodeName{0x8100, "communication"},
    CodeName{0x8110, "CAN overrun (objects lost)"},
    CodeName{0x8120, "CAN in error passive mode"},
    CodeName{0x8130, "life guard error or heartbeat error"},
    CodeName{0x8140, "recovered from bus off"},
    CodeName{0x8150, "CAN-ID collision"},
    CodeName{0x8200, "protocol error"},
    CodeName{0x8210, "PDO not processed due to length error"},
    CodeName{0x8220, "PDO length exceeded"},
    CodeName{0x8230, "DAM MPDO not processed, destination object not available"},
    CodeName{0x8240, "unexpected SYNC data length"},
    CodeName{0x8250, "RPDO timeout"},
    CodeName{0x9000, "external error"},
    CodeName{0xF000, "additional functions"},
    CodeName{0xFF00, "device specific"},
};

std::optional<std::string_view> lookup(std::uint16_t code) {
  for (const auto& entry : kCodeNames) {
    if (entry.code == code)
      return entry.name;
  }
  return std::nullopt;
}

constexpr std::uint8_t kEmcyLength = 8;
constexpr std::uint32_t kEmcyPredefinedBase = 0x080;

}  // namespace

std::optional<std::string_view> emcy_code_name(std::uint16_t code) {
  return lookup(code);
}

std::string_view emcy_code_class(std::uint16_t code) {
  // 0xFFxx is one class; otherwise the first two digits, then the first one.
  if (auto name = lookup(static_cast<std::uint16_t>(code & 0xFF00)))
    return *name;
  if (auto name = lookup(static_cast<std::uint16_t>(code & 0xF000)))
    return *name;
  return "unknown error class";
}

std::string error_register_text(std::uint8_t error_register) {
  static constexpr std::array<std::string_view, 8> kBits{
      "generic",       "current",        "voltage",  "temperature",
      "communication", "device profile", "reserved", "manufacturer"};
  if (error_register == 0)
    return "none";
  std::string text;
  for (std::size_t bit = 0; bit < kBits.size(); ++bit) {
    if ((error_register & (1U << bit)) == 0)
      continue;
    if (!text.empty())
      text += ", ";
    text += kBits[bit];
  }
  return text;
}

std::string describe(const EmcyMessage& m, const EmcyCodeNamer& namer) {
  const std::uint16_t code = m.code_value();
  std::string name;
  if (auto profile = namer ? namer(code) : std::nullopt) {
    name = std::string(*profile);
  } else if (auto generic = lookup(code)) {
    name = std::string(*generic);
  } else {
    name = fmt::format("{} (unlisted code)", emcy_code_class(code));
  }
  const auto& b = m.manufacturer;
  return fmt::format(
      "node {} EMCY 0x{:04X} {}; error register 0x{:02X} ({}); manufacturer "
      "{:02X} {:02X} {:02X} {:02X} {:02X}",
      m.node, code, name, m.error_register, error_register_text(m.error_register), b[0], b[1], b[2],
      b[3], b[4]);
}

std::optional<EmcyMessage> decode_emcy(const Frame& frame, std::uint8_t node) {
  if (frame.is_remote() || frame.is_error() || frame.is_fd() || frame.len != kEmcyLength)
    return std::nullopt;
  EmcyMessage m;
  m.node = node;
  m.code = static_cast<EmcyCode>(frame.data[0] | (frame.data[1] << 8));
  m.error_register = frame.data[2];
  std::copy_n(frame.data.begin() + 3, m.manufacturer.size(), m.manufacturer.begin());
  return m;
}

std::optional<EmcyMessage> decode_emcy(const Frame& frame) {
  if (frame.is_extended() || frame.id <= kEmcyPredefinedBase ||
      frame.id > kEmcyPredefinedBase + 127) {
    return std::nullopt;
  }
  return decode_emcy(frame, static_cast<std::uint8_t>(frame.id - kEmcyPredefinedBase));
}

Frame make_emcy_frame(std::uint32_t cob_id_emcy, const EmcyMessage& m) {
  const CobIdEntry cob{cob_id_emcy};
  Frame frame;
  frame.id = cob.can_id();
  frame.set(FrameFlag::Extended, cob.extended());
  frame.len = kEmcyLength;
  frame.data[0] = static_cast<std::uint8_t>(m.code_value() & 0xFF);
  frame.data[1] = static_cast<std::uint8_t>(m.code_value() >> 8);
  frame.data[2] = m.error_register;
  std::copy(m.manufacturer.begin(), m.manufacturer.end(), frame.data.begin() + 3);
  return frame;
}

// --- producer -------------------------------------------------------------

EmcyProducer::EmcyProducer(std::uint8_t node_id, EmcyProducerOptions options,
                           std::shared_ptr<spdlog::logger> logger)
    : node_id_(node_id),
      options_(options),
      cob_id_{kEmcyPredefinedBase + node_id},
      logger_(logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.emcy")) {
  if (options_.history_capacity > 254) {
    logger_->error("EMCY producer: 0x1003 holds at most 254 errors, not {}; using 254",
                   options_.history_capacity);
    options_.history_capacity = 254;
  }
  if (!is_valid_node_id(node_id)) {
    logger_->error("EMCY producer: node-ID {} is not in 1..127; COB-ID EMCY marked not valid",
                   node_id);
    cob_id_.value = CobIdEntry::kInvalidBit | kEmcyPredefinedBase;
  }
}

ParamStatus EmcyProducer::set_cob_id(std::uint32_t value, ParamWrite how) {
  const CobIdEntry entry{value};
  if (!entry.invalid() && !is_usable_cob_id(entry))
    return ParamStatus::InvalidValue;
  if (how == ParamWrite::Remote && !cob_id_.invalid() && !entry.invalid() &&
      entry.id_bits() != cob_id_.id_bits()) {
    return ParamStatus::InvalidValue;  // CiA 301: set bit 31 first, then change the CAN-ID
  }
  cob_id_ = entry;
  if (cob_id_.invalid() && !queue_.empty()) {
    logger_->debug("EMCY producer node {}: COB-ID not valid, {} queued EMCY discarded", node_id_,
                   queue_.size());
    queue_.clear();
  }
  return ParamStatus::Ok;
}

ParamStatus EmcyProducer::set_inhibit_time(std::uint16_t hundred_us) {
  inhibit_100us_ = hundred_us;
  return ParamStatus::Ok;
}

void EmcyProducer::set_active(bool active, TimePoint now) {
  if (active && !active_)
    active_since_ = now;
  active_ = active;
}

bool EmcyProducer::inhibited(TimePoint now) const {
  return last_sent_ && now < *last_sent_ + std::chrono::microseconds(100U * inhibit_100us_);
}

std::optional<TimePoint> EmcyProducer::next_deadline() const {
  if (!can_send() || queue_.empty())
    return std::nullopt;
  TimePoint due = active_since_;
  if (last_sent_)
    due = std::max(due, *last_sent_ + std::chrono::microseconds(100U * inhibit_100us_));
  return due;
}

void EmcyProducer::send(const Pending& p, TimePoint now, FrameSink& out) {
  out.send(make_emcy_frame(cob_id_.value,
                           EmcyMessage{node_id_, p.code, p.error_register, p.manufacturer, now}));
  last_sent_ = now;
}

void EmcyProducer::submit(const Pending& p, TimePoint now, FrameSink& out) {
  if (cob_id_.invalid())
    return;  // the EMCY object does not exist: nothing to send or keep
  if (can_send() && queue_.empty() && !inhibited(now)) {
    send(p, now, out);
    return;
  }
  if (queue_.size() >= options_.queue_capacity) {
    ++dropped_;
    logger_->warn("EMCY producer node {}: queue full ({}), EMCY 0x{:04X} dropped", node_id_,
                  options_.queue_capacity, static_cast<std::uint16_t>(p.code));
    return;
  }
  queue_.push_back(p);
}

void EmcyProducer::on_time(TimePoint now, FrameSink& out) {
  while (can_send() && !queue_.empty() && now >= active_since_ && !inhibited(now)) {
    send(queue_.front(), now, out);
    queue_.pop_front();
  }
}

std::uint8_t EmcyProducer::error_register() const {
  if (active_codes_.empty())
    return 0;
  std::uint8_t bits = to_byte(ErrorRegister::Generic);
  for (ErrorRegister b : active_bits_)
    bits = static_cast<std::uint8_t>(bits | to_byte(b));
  return static_cast<std::uint8_t>(bits & ~to_byte(ErrorRegister::Reserved));
}

bool EmcyProducer::is_active(EmcyCode code) const {
  return std::find(active_codes_.begin(), active_codes_.end(), code) != active_codes_.end();
}

bool EmcyProducer::raise(const EmcyError& error, TimePoint now, FrameSink& out) {
  if (error.code == EmcyCode::NoError || is_active(error.code))
    return false;
  active_codes_.push_back(error.code);
  active_bits_.push_back(error.register_bits);
  if (options_.history_capacity > 0) {
    history_.push_front((static_cast<std::uint32_t>(error.history_info) << 16) |
                        static_cast<std::uint16_t>(error.code));
    if (history_.size() > options_.history_capacity)
      history_.pop_back();
  }
  logger_->info("EMCY producer node {}: 0x{:04X} raised, register 0x{:02X}", node_id_,
                static_cast<std::uint16_t>(error.code), error_register());
  submit(Pending{error.code, error_register(), error.manufacturer}, now, out);
  return true;
}

bool EmcyProducer::clear(EmcyCode code, TimePoint now, FrameSink& out) {
  const auto it = std::find(active_codes_.begin(), active_codes_.end(), code);
  if (it == active_codes_.end())
    return false;
  const auto index = it - active_codes_.begin();
  active_codes_.erase(it);
  active_bits_.erase(active_bits_.begin() + index);
  logger_->info("EMCY producer node {}: 0x{:04X} cleared, register 0x{:02X}", node_id_,
                static_cast<std::uint16_t>(code), error_register());
  if (active_codes_.empty() || options_.reset_on_partial_clear) {
    submit(Pending{EmcyCode::NoError, error_register(), {}}, now, out);
  }
  return true;
}

void EmcyProducer::clear_all(TimePoint now, FrameSink& out) {
  if (active_codes_.empty())
    return;
  active_codes_.clear();
  active_bits_.clear();
  submit(Pending{EmcyCode::NoError, 0, {}}, now, out);
}

std::optional<std::uint32_t> EmcyProducer::history_entry(std::uint8_t subindex) const {
  if (subindex == 0 || subindex > history_.size())
    return std::nullopt;
  return history_[subindex - 1U];
}

ParamStatus EmcyProducer::write_history_count(std::uint8_t value) {
  if (value != 0)
    return ParamStatus::InvalidValue;
  history_.clear();
  return ParamStatus::Ok;
}

// --- consumer -------------------------------------------------------------

EmcyConsumer::EmcyConsumer(std::shared_ptr<spdlog::logger> logger)
    : logger_(logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.emcy")) {
  cob_ids_[0].value = CobIdEntry::kInvalidBit;
  for (std::uint32_t node = 1; node < cob_ids_.size(); ++node)
    cob_ids_[node].value = kEmcyPredefinedBase + node;
  index_cob_ids();
}

void EmcyConsumer::index_cob_ids() {
  standard_ids_.reset();
  for (std::size_t node = 1; node < cob_ids_.size(); ++node) {
    const CobIdEntry cob = cob_ids_[node];
    if (!cob.invalid() && !cob.extended())
      standard_ids_.set(cob.can_id() & kStandardIdMask);
  }
}

ParamStatus EmcyConsumer::set_consumer_cob_id(std::uint8_t node, std::uint32_t value) {
  if (!is_valid_node_id(node))
    return ParamStatus::SubindexDoesNotExist;
  const CobIdEntry entry{value};
  if (!entry.invalid() && !is_usable_cob_id(entry))
    return ParamStatus::InvalidValue;
  cob_ids_[node] = entry;
  index_cob_ids();
  return ParamStatus::Ok;
}

std::optional<std::uint32_t> EmcyConsumer::consumer_cob_id(std::uint8_t node) const {
  if (!is_valid_node_id(node))
    return std::nullopt;
  return cob_ids_[node].value;
}

void EmcyConsumer::on_frame(const Frame& frame, TimePoint now, FrameSink&) {
  if (!active_ || frame.is_remote() || frame.is_error() || frame.is_fd())
    return;
  if (!frame.is_extended() && !standard_ids_.test(frame.id & kStandardIdMask))
    return;
  for (std::size_t node = 1; node < cob_ids_.size(); ++node) {
    const CobIdEntry cob = cob_ids_[node];
    if (cob.invalid() || cob.extended() != frame.is_extended() || cob.can_id() != frame.id)
      continue;
    auto message = decode_emcy(frame, static_cast<std::uint8_t>(node));
    if (!message) {
      ++malformed_;
      logger_->warn("EMCY consumer: node {} sent an EMCY of {} bytes (expected 8); ignored", node,
                    frame.len);
      return;
    }
    message->time = now;
    logger_->warn("{}", describe(*message));
    if (on_emcy_)
      on_emcy_(*message);
    return;
  }
}

}  // namespace canopen
