#include "canopen/sim_bus.hpp"

#include <linux/can/error.h>

#include <algorithm>
#include <array>
#include <bitset>
#include <cmath>
#include <deque>
#include <exception>
#include <optional>
#include <random>
#include <stdexcept>
#include <vector>

namespace canopen {

// ---------------------------------------------------------------------------
// Bits on the wire (can_bit_stream.hpp)

namespace {

constexpr std::uint32_t kCrc15Polynomial = 0x4599;
constexpr std::uint32_t kIntermissionBits = 3;
constexpr std::uint32_t kErrorFlagBits = 6;
constexpr std::uint32_t kErrorDelimiterBits = 8;
// CRC delimiter, ACK slot, ACK delimiter: sent before a receiver that found a
// CRC error starts its error flag.
constexpr std::uint32_t kCrcDelimiterAndAckBits = 3;

// The unstuffed bits of a frame, first bit first, packed MSB-first into
// 64-bit words (this runs for every frame sent on the sim: bus). The largest is
// an extended FD frame with 64 bytes: 41 header bits + 512 data bits.
class BitSequence {
 public:
  /// Appends the low `width` (1..32) bits of `value`, most significant first.
  void push(std::uint32_t value, int width) {
    const std::uint64_t v = value & ((std::uint64_t{1} << width) - 1);
    const std::size_t idx = size_ / 64;
    const int free = 64 - static_cast<int>(size_ % 64);
    if (width <= free) {
      words_[idx] |= v << (free - width);
    } else {
      words_[idx] |= v >> (width - free);
      words_[idx + 1] |= v << (64 - (width - free));
    }
    size_ += static_cast<std::size_t>(width);
  }
  std::uint8_t bit(std::size_t i) const {
    return static_cast<std::uint8_t>((words_[i / 64] >> (63 - i % 64)) & 1u);
  }
  /// The 8 bits starting at bit `i` (i + 8 <= size()).
  std::uint8_t octet(std::size_t i) const {
    const std::size_t idx = i / 64;
    const std::size_t off = i % 64;
    std::uint64_t hi = words_[idx] << off;
    if (off > 56)
      hi |= words_[idx + 1] >> (64 - off);
    return static_cast<std::uint8_t>(hi >> 56);
  }
  std::uint32_t size() const { return static_cast<std::uint32_t>(size_); }

 private:
  std::array<std::uint64_t, 10> words_{};  // 568 bits at most, and a spare word for octet()
  std::size_t size_ = 0;
};

// CRC-15 of 8 more bits, MSB first: the bitwise register update of
// can_crc15() applied 8 times, precomputed.
constexpr std::array<std::uint16_t, 256> make_crc15_table() {
  std::array<std::uint16_t, 256> table{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t reg = i << 7;
    for (int k = 0; k < 8; ++k) {
      const bool top = (reg & 0x4000u) != 0;
      reg = (reg << 1) & 0x7FFFu;
      if (top)
        reg ^= kCrc15Polynomial;
    }
    table[i] = static_cast<std::uint16_t>(reg);
  }
  return table;
}
constexpr auto kCrc15Table = make_crc15_table();

std::uint16_t crc15_of(const BitSequence& seq) {
  std::uint32_t reg = 0;
  std::size_t i = 0;
  for (; i + 8 <= seq.size(); i += 8) {
    reg = ((reg << 8) ^ kCrc15Table[((reg >> 7) ^ seq.octet(i)) & 0xFFu]) & 0x7FFFu;
  }
  for (; i < seq.size(); ++i) {
    const bool next = (seq.bit(i) != 0) != (((reg >> 14) & 1u) != 0);
    reg = (reg << 1) & 0x7FFFu;
    if (next)
      reg ^= kCrc15Polynomial;
  }
  return static_cast<std::uint16_t>(reg);
}

std::uint8_t classic_length(const Frame& f) {
  return std::min<std::uint8_t>(f.len, kClassicMaxLength);
}

// SOF, arbitration field, control field and data field.
void push_header_and_data(const Frame& f, BitSequence& out) {
  const bool fd = f.is_fd();
  const std::uint32_t rtr = (!fd && f.is_remote()) ? 1 : 0;  // RRS in FD frames is always dominant
  out.push(0, 1);                                            // SOF
  if (f.is_extended()) {
    out.push((f.id >> 18) & 0x7FF, 11);  // base identifier
    out.push(1, 1);                      // SRR
    out.push(1, 1);                      // IDE
    out.push(f.id & 0x3FFFF, 18);        // identifier extension
    out.push(rtr, 1);                    // RTR / RRS
    if (!fd)
      out.push(0, 2);  // r1, r0
  } else {
    out.push(f.id & kStandardIdMask, 11);
    out.push(rtr, 1);  // RTR / RRS
    out.push(0, 1);    // IDE
    if (!fd)
      out.push(0, 1);  // r0
  }
  std::uint8_t dlc = 0;
  std::uint8_t data_len = 0;
  if (fd) {
    out.push(1, 1);  // FDF
    out.push(0, 1);  // res
    out.push(f.has(FrameFlag::BitRateSwitch) ? 1 : 0, 1);
    out.push(f.has(FrameFlag::ErrorStateIndicator) ? 1 : 0, 1);
    dlc = fd_length_to_dlc(f.len);
    data_len = fd_dlc_to_length(dlc);
  } else {
    dlc = classic_length(f);
    data_len = f.is_remote() ? 0 : dlc;
  }
  out.push(dlc, 4);
  for (std::size_t i = 0; i < data_len; ++i)
    out.push(f.data[i], 8);
}

// The stuffing state machine: the value of the last bit on the wire (stuff
// bits included; 2 before SOF) and how many equal bits end there (0..4, a
// fifth is a stuff condition). Encoded as previous * 5 + run.
constexpr std::uint8_t kStuffStart = 2 * 5 + 0;

constexpr std::uint8_t stuff_step(std::uint8_t state, std::uint8_t bit, std::uint32_t& inserted) {
  std::uint8_t previous = state / 5;
  std::uint8_t run = state % 5;
  run = (bit == previous) ? static_cast<std::uint8_t>(run + 1) : std::uint8_t{1};
  previous = bit;
  if (run == 5) {
    ++inserted;
    previous = static_cast<std::uint8_t>(1 - bit);  // the stuff bit starts the next run
    run = 1;
  }
  return static_cast<std::uint8_t>(previous * 5 + run);
}

// stuff_step() over 8 bits at once, for every state and octet: the high
// nibble is the stuff bits inserted (0..2), the low nibble the new state. This
// runs for every frame the sim: bus carries.
constexpr std::array<std::array<std::uint8_t, 256>, 15> make_stuff_table() {
  std::array<std::array<std::uint8_t, 256>, 15> table{};
  for (std::uint8_t state = 0; state < 15; ++state) {
    for (std::uint32_t octet = 0; octet < 256; ++octet) {
      std::uint32_t inserted = 0;
      std::uint8_t s = state;
      for (int i = 7; i >= 0; --i)
        s = stuff_step(s, static_cast<std::uint8_t>((octet >> i) & 1u), inserted);
      table[state][octet] = static_cast<std::uint8_t>((inserted << 4) | s);
    }
  }
  return table;
}
constexpr auto kStuffTable = make_stuff_table();

// Dynamic stuff bits the transmitter inserts into `bits`. `stuff_after_last`:
// whether a stuff condition met by the last bit inserts a bit (classic: yes,
// before the CRC delimiter; FD: no, the fixed stuff bit serves).
std::uint32_t count_stuff_bits(const BitSequence& bits, bool stuff_after_last) {
  const std::size_t n = bits.size();
  if (n == 0)
    return 0;
  std::uint32_t inserted = 0;
  std::uint8_t state = kStuffStart;
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const std::uint8_t e = kStuffTable[state][bits.octet(i)];
    inserted += e >> 4;
    state = e & 0x0F;
  }
  for (; i < n; ++i)
    state = stuff_step(state, bits.bit(i), inserted);
  // The last bit on the wire differs from the last bit of the sequence only
  // when a stuff bit followed it.
  if (!stuff_after_last && state / 5 != bits.bit(n - 1))
    --inserted;
  return inserted;
}

// The stuffed sequence as '0'/'1' characters, bit by bit as ISO 11898-1
// states the rule; an independent check of count_stuff_bits() in the tests.
std::string stuffed_text(const BitSequence& bits) {
  std::string out;
  std::uint8_t previous = 2;
  int run = 0;
  for (std::size_t i = 0; i < bits.size(); ++i) {
    const std::uint8_t b = bits.bit(i);
    out.push_back(b != 0 ? '1' : '0');
    run = (b == previous) ? run + 1 : 1;
    previous = b;
    if (run == 5) {
      previous = static_cast<std::uint8_t>(1 - b);  // the stuff bit starts the next run
      run = 1;
      out.push_back(previous != 0 ? '1' : '0');
    }
  }
  return out;
}

void push_crc15(BitSequence& seq) {
  seq.push(crc15_of(seq), 15);
}

}  // namespace

std::uint16_t can_crc15(std::span<const std::uint8_t> bits) {
  // ISO 11898-1 §10.4.2.6, bit by bit as the standard writes it.
  std::uint32_t reg = 0;
  for (const std::uint8_t b : bits) {
    const bool next = ((b & 1u) != 0) != (((reg >> 14) & 1u) != 0);
    reg = (reg << 1) & 0x7FFFu;
    if (next)
      reg ^= kCrc15Polynomial;
  }
  return static_cast<std::uint16_t>(reg);
}

FrameBitCount count_frame_bits(const Frame& frame) {
  FrameBitCount count;
  if (frame.is_error()) {
    count.trailer = kErrorFlagBits + kErrorDelimiterBits;
    return count;
  }
  BitSequence seq;
  push_header_and_data(frame, seq);
  count.header_and_data = seq.size();
  if (frame.is_fd()) {
    const bool crc21 = fd_dlc_to_length(fd_length_to_dlc(frame.len)) > 16;
    count.crc = 4 + (crc21 ? 21u : 17u);
    count.fixed_stuff_bits = crc21 ? 7u : 6u;
    count.stuff_bits = count_stuff_bits(seq, false);
  } else {
    count.crc = 15;
    push_crc15(seq);
    count.stuff_bits = count_stuff_bits(seq, true);
  }
  return count;
}

std::string classic_bit_stream(const Frame& frame, bool stuffed) {
  if (frame.is_fd() || frame.is_error())
    return {};
  BitSequence seq;
  push_header_and_data(frame, seq);
  push_crc15(seq);
  if (stuffed)
    return stuffed_text(seq);
  std::string text;
  for (std::size_t i = 0; i < seq.size(); ++i)
    text.push_back(seq.bit(i) != 0 ? '1' : '0');
  return text;
}

// ---------------------------------------------------------------------------
// Statistics

double SimBusStats::load(Duration over) const {
  if (over <= Duration::zero())
    return 0.0;
  const double l = static_cast<double>(busy.count()) / static_cast<double>(over.count());
  return std::clamp(l, 0.0, 1.0);
}

SimBusStats SimBusStats::since(const SimBusStats& earlier) const {
  SimBusStats d;
  d.frames = frames - earlier.frames;
  d.bits = bits - earlier.bits;
  d.dropped = dropped - earlier.dropped;
  d.corrupted = corrupted - earlier.corrupted;
  d.delayed = delayed - earlier.delayed;
  d.abandoned = abandoned - earlier.abandoned;
  d.busy = busy - earlier.busy;
  return d;
}

// ---------------------------------------------------------------------------
// The bus

namespace {

// Arbitration compares the arbitration field bit by bit, dominant (0) winning.
// As a number: base identifier, then RTR of a base frame or SRR (recessive) of
// an extended one, then IDE, then the identifier extension and the extended
// RTR. Hence standard beats extended with the same base id, data beats remote.
std::uint64_t arbitration_key(const Frame& f) {
  const std::uint64_t rtr = (!f.is_fd() && f.is_remote()) ? 1 : 0;
  if (f.is_extended()) {
    const std::uint64_t base = (f.id >> 18) & 0x7FF;
    const std::uint64_t ext = f.id & 0x3FFFF;
    return (base << 21) | (1ull << 20) | (1ull << 19) | (ext << 1) | rtr;
  }
  return (static_cast<std::uint64_t>(f.id & kStandardIdMask) << 21) | (rtr << 20);
}

Frame crc_error_frame() {
  // What SocketCAN reports for a CRC error (linux/can/error.h).
  Frame f;
  f.id = CAN_ERR_PROT;
  f.len = CAN_ERR_DLC;
  f.set(FrameFlag::Error);
  f.data[2] = CAN_ERR_PROT_UNSPEC;
  f.data[3] = CAN_ERR_PROT_LOC_CRC_SEQ;
  return f;
}

}  // namespace

struct SimBus::Impl {
  class Endpoint;
  enum class Outcome : std::uint8_t { Delivered, Dropped, Corrupted };

  struct Pending {
    Frame frame;
    TimePoint ready;    // when it may first compete (later if delayed)
    std::uint64_t seq;  // send order, the tie-break between equal keys
    std::uint64_t key;  // arbitration_key(frame)
    FrameBitCount bits;
    std::uint32_t failed_attempts = 0;
  };

  SimExecutor& ex;
  SimBusOptions options;
  std::mt19937_64 rng;
  std::vector<Endpoint*> endpoints;  // attach order
  SimBusStats stats;

  std::optional<TimePoint> arbitration_at;  // when the pending arbitration event runs
  TimerId arbitration_event = 0;
  TimerId completion_event = 0;
  TimePoint free_at{};  // earliest SOF of the next frame

  // The attempt on the wire.
  bool on_wire = false;
  Endpoint* transmitter = nullptr;  // null if it detached mid-frame
  Frame frame;
  Outcome outcome = Outcome::Delivered;
  std::uint32_t attempt_bits = 0;  // SOF to the end of EOF (or of the error delimiter)
  TimePoint attempt_start{};

  std::uint64_t next_seq = 0;
  std::vector<Endpoint*> to_notify;
  bool endpoints_changed = false;

  Impl(SimExecutor& e, SimBusOptions o) : ex(e), options(o), rng(o.seed) {}

  double uniform() { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

  Duration bit_time(std::uint64_t bits) const {
    const std::uint64_t rate = options.bitrate;
    return Duration(static_cast<Duration::rep>((bits * 1'000'000'000ull + rate / 2) / rate));
  }

  void enqueue(Endpoint& from, const Frame& f);
  void kick();
  void arbitrate();
  void complete();
  void deliver(const Frame& f, const Endpoint* sender, TimePoint now);
  void notify();
  void detach(Endpoint* e);
};

class SimBus::Impl::Endpoint final : public Bus {
 public:
  Endpoint(Impl* bus, std::string name) : bus_(bus), name_(std::move(name)) {}
  ~Endpoint() override {
    if (bus_ != nullptr)
      bus_->detach(this);
  }

  std::error_code send(const Frame& f) override {
    if (bus_ == nullptr)
      return BusErrc::Disconnected;
    if (!f.valid() || f.is_error())
      return BusErrc::InvalidFrame;
    if (tx_.size() >= kTxQueueDepth) {
      ++counters_.tx_dropped;
      return BusErrc::TxQueueFull;
    }
    bus_->enqueue(*this, f);
    return {};
  }

  std::optional<RxFrame> receive() override {
    if (rx_.empty())
      return std::nullopt;
    RxFrame r = rx_.front();
    rx_.pop_front();
    return r;
  }

  std::size_t receive_many(std::span<RxFrame> out) override {
    const std::size_t n = std::min(out.size(), rx_.size());
    std::copy_n(rx_.begin(), n, out.begin());
    rx_.erase(rx_.begin(), rx_.begin() + static_cast<std::ptrdiff_t>(n));
    return n;
  }

  // hold() / flush(): the defaults. A frame sent is already only queued, for
  // the bus's arbitration on virtual time; there is no system call to save.

  LinkState link_state() const noexcept override {
    return bus_ != nullptr ? LinkState::Up : LinkState::Disconnected;
  }
  std::error_code error() const noexcept override {
    return bus_ != nullptr ? std::error_code{} : make_error_code(BusErrc::Disconnected);
  }

  void set_ready_handler(std::function<void()> handler) override {
    ready_ = std::move(handler);
    if (ready_ && !rx_.empty())
      ready_();  // frames that arrived before the watch
  }

  std::error_code set_filters(std::span<const Filter> filters) override {
    filters_.assign(filters.begin(), filters.end());
    // Every frame is checked against every endpoint's filters: for 11-bit
    // frames the answer is looked up, per CAN-ID and RTR bit.
    standard_pass_.reset();
    for (std::uint32_t id = 0; id <= kStandardIdMask; ++id) {
      for (const bool remote : {false, true}) {
        Frame f;
        f.id = id;
        if (remote)
          f.set(FrameFlag::Remote);
        if (filters_.empty() || std::any_of(filters_.begin(), filters_.end(),
                                            [&](const Filter& flt) { return flt.matches(f); }))
          standard_pass_.set(id * 2 + (remote ? 1 : 0));
      }
    }
    return {};
  }

  std::error_code set_error_frames(bool on) override {
    error_frames_ = on;
    return {};
  }

  bool fd_capable() const noexcept override { return true; }
  std::string interface_name() const override { return name_; }
  BusCounters counters() const override { return counters_; }

  // The bus side.

  bool passes(const Frame& f) const {
    if (filters_.empty())
      return true;
    if (!f.is_extended())
      return standard_pass_.test((f.id & kStandardIdMask) * 2 + (f.is_remote() ? 1 : 0));
    return std::any_of(filters_.begin(), filters_.end(),
                       [&](const Filter& flt) { return flt.matches(f); });
  }

  // Returns whether the receive queue just became non-empty.
  bool accept(const RxFrame& rx) {
    if (rx_.size() >= kRxQueueDepth) {
      ++counters_.rx_dropped;
      return false;
    }
    rx_.push_back(rx);
    ++counters_.rx_frames;
    return rx_.size() == 1;
  }

  Impl* bus_;
  std::string name_;
  std::deque<Pending> tx_;
  std::deque<RxFrame> rx_;
  std::vector<Filter> filters_;
  std::bitset<2 * (kStandardIdMask + 1)> standard_pass_;  // [id * 2 + rtr]: filters_ pass it
  bool error_frames_ = false;
  std::function<void()> ready_;
  BusCounters counters_;
};

void SimBus::Impl::enqueue(Endpoint& from, const Frame& f) {
  TimePoint ready = ex.now();
  // One draw per frame whatever the options, so that the fault sequence of a
  // seed does not shift when a probability is changed from zero.
  const double u = uniform();
  if (u < options.delay_probability && options.delay_max > Duration::zero()) {
    const auto max_ns =
        static_cast<std::uint64_t>(std::chrono::duration_cast<Duration>(options.delay_max).count());
    ready += Duration(static_cast<Duration::rep>(rng() % (max_ns + 1)));
    ++stats.delayed;
  }
  from.tx_.push_back(Pending{f, ready, next_seq++, arbitration_key(f), count_frame_bits(f), 0});
  kick();
}

void SimBus::Impl::kick() {
  if (on_wire)
    return;  // complete() arbitrates next
  const TimePoint when = std::max(ex.now(), free_at);
  if (arbitration_event != 0) {
    if (*arbitration_at <= when)
      return;
    // Waiting for a delayed frame; this one may go sooner.
    ex.cancel(arbitration_event);
  }
  arbitration_at = when;
  arbitration_event = ex.schedule_at(when, [this] { arbitrate(); });
}

void SimBus::Impl::arbitrate() {
  arbitration_event = 0;
  arbitration_at.reset();
  const TimePoint now = ex.now();
  Endpoint* winner = nullptr;
  std::optional<TimePoint> next_ready;
  for (Endpoint* e : endpoints) {
    if (e->tx_.empty())
      continue;
    const Pending& head = e->tx_.front();
    if (head.ready > now) {
      if (!next_ready || head.ready < *next_ready)
        next_ready = head.ready;
      continue;
    }
    if (winner == nullptr) {
      winner = e;
      continue;
    }
    const Pending& best = winner->tx_.front();
    if (head.key < best.key || (head.key == best.key && head.seq < best.seq))
      winner = e;
  }
  if (winner == nullptr) {
    if (next_ready) {
      arbitration_at = *next_ready;
      arbitration_event = ex.schedule_at(*next_ready, [this] { arbitrate(); });
    }
    return;
  }

  const Pending& head = winner->tx_.front();
  // Two draws per attempt, always, for the same reason as in enqueue().
  const double u_corrupt = uniform();
  const double u_drop = uniform();
  if (u_corrupt < options.corrupt_probability) {
    outcome = Outcome::Corrupted;
    attempt_bits =
        head.bits.through_crc() + kCrcDelimiterAndAckBits + kErrorFlagBits + kErrorDelimiterBits;
  } else {
    outcome = u_drop < options.drop_probability ? Outcome::Dropped : Outcome::Delivered;
    attempt_bits = head.bits.frame();
  }
  on_wire = true;
  transmitter = winner;
  frame = head.frame;
  attempt_start = now;
  completion_event = ex.schedule_at(now + bit_time(attempt_bits), [this] { complete(); });
}

void SimBus::Impl::complete() {
  completion_event = 0;
  on_wire = false;
  const TimePoint now = ex.now();
  free_at = attempt_start + bit_time(attempt_bits + kIntermissionBits);
  stats.bits += attempt_bits + kIntermissionBits;
  stats.busy += free_at - attempt_start;
  Endpoint* sender = transmitter;
  transmitter = nullptr;

  switch (outcome) {
    case Outcome::Delivered:
      ++stats.frames;
      if (sender != nullptr) {
        ++sender->counters_.tx_frames;
        sender->tx_.pop_front();
      }
      deliver(frame, sender, now);
      break;
    case Outcome::Dropped:
      ++stats.frames;
      ++stats.dropped;
      if (sender != nullptr) {
        ++sender->counters_.tx_frames;
        sender->tx_.pop_front();
      }
      for (Endpoint* e : endpoints) {
        if (e != sender)
          ++e->counters_.rx_dropped;
      }
      break;
    case Outcome::Corrupted: {
      ++stats.corrupted;
      if (sender != nullptr && ++sender->tx_.front().failed_attempts >= kMaxTransmitAttempts) {
        sender->tx_.pop_front();
        ++sender->counters_.tx_dropped;
        ++stats.abandoned;
      }
      const RxFrame error{crc_error_frame(), std::chrono::nanoseconds(now.time_since_epoch())};
      for (Endpoint* e : endpoints) {
        ++e->counters_.error_frames;
        if (e->error_frames_ && e->accept(error))
          to_notify.push_back(e);
      }
      break;
    }
  }

  const bool more = std::any_of(endpoints.begin(), endpoints.end(),
                                [](const Endpoint* e) { return !e->tx_.empty(); });
  if (more) {
    arbitration_at = free_at;
    arbitration_event = ex.schedule_at(free_at, [this] { arbitrate(); });
  }
  notify();
}

void SimBus::Impl::deliver(const Frame& f, const Endpoint* sender, TimePoint now) {
  const RxFrame rx{f, std::chrono::nanoseconds(now.time_since_epoch())};
  for (Endpoint* e : endpoints) {
    if (e == sender)
      continue;  // no echo
    if (!e->passes(f)) {
      ++e->counters_.rx_filtered;
      continue;
    }
    if (e->accept(rx))
      to_notify.push_back(e);
  }
}

void SimBus::Impl::notify() {
  // Every frame is queued before any handler runs, so a handler that throws,
  // or detaches an endpoint, cannot leave another endpoint half-delivered.
  endpoints_changed = false;
  std::exception_ptr first_error;
  for (std::size_t i = 0; i < to_notify.size(); ++i) {
    Endpoint* e = to_notify[i];
    if (endpoints_changed && std::find(endpoints.begin(), endpoints.end(), e) == endpoints.end())
      continue;
    if (!e->ready_)
      continue;
    try {
      e->ready_();
    } catch (...) {
      if (!first_error)
        first_error = std::current_exception();
    }
  }
  to_notify.clear();
  if (first_error)
    std::rethrow_exception(first_error);
}

void SimBus::Impl::detach(Endpoint* e) {
  std::erase(endpoints, e);
  if (transmitter == e)
    transmitter = nullptr;
  endpoints_changed = true;
}

SimBus::SimBus(SimExecutor& executor, SimBusOptions options) {
  if (options.bitrate == 0 || options.bitrate > 10'000'000) {
    throw std::invalid_argument(
        "sim: bit rate " + std::to_string(options.bitrate) +
        " bit/s is out of range; use 1..10000000 (CANopen uses 10000..1000000)");
  }
  auto check_probability = [](const char* name, double p) {
    if (!(p >= 0.0 && p <= 1.0)) {
      throw std::invalid_argument(std::string("sim: ") + name + " probability " +
                                  std::to_string(p) + " is not in [0, 1]");
    }
  };
  check_probability("drop", options.drop_probability);
  check_probability("corrupt", options.corrupt_probability);
  check_probability("delay", options.delay_probability);
  if (options.delay_max < std::chrono::microseconds::zero()) {
    throw std::invalid_argument("sim: delay_max " + std::to_string(options.delay_max.count()) +
                                " us is negative; use 0 or more");
  }
  impl_ = std::make_unique<Impl>(executor, options);
}

SimBus::~SimBus() {
  if (impl_->arbitration_event != 0)
    impl_->ex.cancel(impl_->arbitration_event);
  if (impl_->completion_event != 0)
    impl_->ex.cancel(impl_->completion_event);
  for (Impl::Endpoint* e : impl_->endpoints)
    e->bus_ = nullptr;
}

std::unique_ptr<Bus> SimBus::attach(std::string interface_name) {
  auto e = std::make_unique<Impl::Endpoint>(impl_.get(), std::move(interface_name));
  impl_->endpoints.push_back(e.get());
  return e;
}

const SimBusOptions& SimBus::options() const {
  return impl_->options;
}

SimBusStats SimBus::stats() const {
  return impl_->stats;
}

bool SimBus::busy() const {
  return impl_->on_wire || std::any_of(impl_->endpoints.begin(), impl_->endpoints.end(),
                                       [](const Impl::Endpoint* e) { return !e->tx_.empty(); });
}

Duration SimBus::frame_duration(const Frame& frame) const {
  return impl_->bit_time(frame_bits(frame));
}

std::uint32_t SimBus::frame_bits(const Frame& frame) {
  return count_frame_bits(frame).total();
}

Duration SimBus::bit_time(std::uint64_t bits) const {
  return impl_->bit_time(bits);
}

}  // namespace canopen
