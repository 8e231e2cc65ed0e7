#pragma once
// The sim: bus: an in-memory CAN bus on a SimExecutor's virtual time, with a
// bit-timing model and seeded fault injection.
//
// Timing: a frame occupies the bus for its bit count at the configured bit rate,
// stuff bits included (computed from the actual bits, ISO 11898-1; see
// can_bit_stream.hpp), plus the 3-bit interframe space. Frames that become
// pending while the bus is busy, or at the same instant, are sent in arbitration
// order (lowest identifier first; standard before extended with the same base
// id; data before remote). A frame is delivered to every other attached
// endpoint when its last bit has been sent.
//
// In detail:
// - Each endpoint is one CAN controller with a FIFO transmit queue: a node's
//   frames leave in the order it sent them, and only the head of each queue
//   takes part in arbitration. Two endpoints sending the same identifier (a
//   configuration error that real CAN turns into bit errors) go in send order.
// - Arbitration happens when the bus becomes idle: at the end of the previous
//   frame's intermission, or, on an idle bus, at the instant of the first
//   send() (every frame sent at that same virtual instant competes).
// - Delivery is at the end of EOF, to every other endpoint, in one global order;
//   never to the sender (no echo). Endpoint filters apply (rx_filtered counts
//   what they reject). RxFrame::timestamp is the virtual time since zero.
// - CAN FD frames have their FD bit count, timed entirely at the nominal bit
//   rate (the sim has one bit rate; BRS changes nothing). Every endpoint is
//   FD-capable.
//
// Fault injection, seeded (std::mt19937_64 with options().seed) so that a run
// is reproducible: the same options, sends and times give the same faults.
// - delay: when sent, a frame is held back with delay_probability for a time
//   uniform in [0, delay_max] before it may compete; the frames its node sent
//   after it wait behind it (FIFO).
// - corrupt: each transmission attempt is destroyed with corrupt_probability.
//   Receivers see a CRC error: the attempt occupies the bus from SOF through the
//   ACK delimiter, then an error frame (6-bit flag, 8-bit delimiter) and the
//   intermission; no one receives the frame, every endpoint counts an
//   error_frames (and receives an error message frame, CAN_ERR_PROT with the
//   CRC-sequence location, if it enabled set_error_frames). The transmitter
//   retransmits automatically, competing in arbitration again. After
//   kMaxTransmitAttempts failed attempts in a row the frame is abandoned and
//   counted as the sender's tx_dropped (as an error-active controller reaching
//   bus-off, 32 x 8 = 256, would lose it; the recovery time is not modelled).
// - drop: each attempt that is not corrupted is lost with drop_probability: it
//   takes its full time on the bus, but every receiver loses it (as in a
//   receive overrun) and counts an rx_dropped. The sender counts it sent; no
//   error frame, no retransmission.
//
// Queues: each endpoint holds at most kTxQueueDepth frames to send (send()
// beyond that gives BusErrc::TxQueueFull and counts tx_dropped) and at most
// kRxQueueDepth received frames not yet taken by receive() (more are counted
// as rx_dropped), so an endpoint nobody reads cannot grow without bound.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "canopen/bus.hpp"
#include "canopen/can_bit_stream.hpp"
#include "canopen/sim_executor.hpp"

namespace canopen {

/// Settings of the sim: bus (also its fault injection), from the URI query.
struct SimBusOptions {
  std::uint32_t bitrate = 1'000'000;  ///< nominal bit rate, bit/s
  double drop_probability = 0.0;      ///< each frame lost with this probability
  double corrupt_probability = 0.0;   ///< each frame's data corrupted (CRC error: no receiver sees it, an error frame is counted)
  double delay_probability = 0.0;     ///< each frame delayed by up to delay_max
  std::chrono::microseconds delay_max{0};
  std::uint64_t seed = 1;             ///< the fault injector's seed (runs are reproducible)

  bool operator==(const SimBusOptions&) const = default;
};

struct SimBusStats {
  std::uint64_t frames = 0;     ///< frames that completed transmission (dropped ones included)
  std::uint64_t bits = 0;       ///< bits on the wire, stuff bits, error frames and IFS included
  std::uint64_t dropped = 0;    ///< lost by fault injection
  std::uint64_t corrupted = 0;  ///< attempts destroyed by fault injection (receivers saw an error)
  std::uint64_t delayed = 0;
  std::uint64_t abandoned = 0;  ///< frames given up after kMaxTransmitAttempts corrupted attempts
  Duration busy{0};             ///< total time the bus was occupied
  double load(Duration over) const;  ///< busy / over, 0..1

  /// The counts accumulated since `earlier` (a stats() taken before): with
  /// load(), the bus load over a window, e.g. `b.stats().since(a).load(1s)`.
  SimBusStats since(const SimBusStats& earlier) const;
};

class SimBus {
 public:
  static constexpr std::uint32_t kMaxTransmitAttempts = 32;
  static constexpr std::size_t kTxQueueDepth = 1024;
  static constexpr std::size_t kRxQueueDepth = 16384;

  /// Throws std::invalid_argument for a bit rate of 0 or above 10 Mbit/s, a
  /// probability outside [0, 1], or a negative delay_max.
  SimBus(SimExecutor& executor, SimBusOptions options = {});
  /// Cancels the bus's pending events; endpoints still attached are cut off
  /// (their send() gives BusErrc::Disconnected).
  ~SimBus();
  SimBus(const SimBus&) = delete;
  SimBus& operator=(const SimBus&) = delete;

  /// A new endpoint (like one CAN controller) on this bus. It must not outlive the SimBus.
  std::unique_ptr<Bus> attach(std::string interface_name = "sim0");

  const SimBusOptions& options() const;
  SimBusStats stats() const;
  /// Whether a frame is on the wire or waiting in a transmit queue.
  bool busy() const;

  /// Time the frame occupies the bus: its stuffed bit count / bit rate, IFS included.
  Duration frame_duration(const Frame& frame) const;
  /// The frame's bit count on the wire with stuff bits (SOF to EOF, plus 3 IFS bits).
  static std::uint32_t frame_bits(const Frame& frame);
  /// `bits` bit times at this bus's bit rate, rounded to the nearest nanosecond.
  Duration bit_time(std::uint64_t bits) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace canopen
