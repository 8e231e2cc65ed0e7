#pragma once
// The one interface every CAN transport implements: SocketCAN, the ipc: hub
// client, and the sim: in-memory bus. See docs/ARCHITECTURE.md "How a frame travels".

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <system_error>
#include <vector>

#include "canopen/frame.hpp"

namespace canopen {

/// A received frame and when it was received. For SocketCAN this is the kernel
/// timestamp, for ipc: the client's receive time, both since the Unix epoch (as
/// candump prints them); for sim: the virtual time since the start of the run.
struct RxFrame {
  Frame frame;
  std::chrono::nanoseconds timestamp{0};
};

/// A receive filter in SocketCAN's sense (CAN_RAW_FILTER): a frame passes when
/// (frame_id & mask) == (id & mask), compared on the identifier together with the
/// Extended and Remote flags; `inverted` passes what does not match. No filters
/// at all means everything passes; several filters pass the union.
struct Filter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;
  bool match_extended = false;  ///< compare the Extended flag too (CAN_EFF_FLAG in the mask)
  bool extended = false;
  bool match_remote = false;    ///< compare the Remote flag too (CAN_RTR_FLAG in the mask)
  bool remote = false;
  bool inverted = false;        ///< CAN_INV_FILTER

  bool matches(const Frame& f) const;
};

/// Counters a transport keeps; shown by the tools and asserted in tests.
struct BusCounters {
  std::uint64_t tx_frames = 0;
  std::uint64_t rx_frames = 0;
  std::uint64_t tx_dropped = 0;  ///< frames the transport could not send (queue full, ENOBUFS)
  std::uint64_t rx_dropped = 0;  ///< frames lost before receive() (overrun, hub queue full)
  std::uint64_t rx_filtered = 0; ///< frames received but rejected by the filters
  std::uint64_t error_frames = 0;

  /// Adds another endpoint's counts (a ReconnectingBus sums its endpoints').
  BusCounters& operator+=(const BusCounters& o) {
    tx_frames += o.tx_frames;
    rx_frames += o.rx_frames;
    tx_dropped += o.tx_dropped;
    rx_dropped += o.rx_dropped;
    rx_filtered += o.rx_filtered;
    error_frames += o.error_frames;
    return *this;
  }
};

/// Whether an endpoint can carry frames, in the transports' own words (not a
/// CAN controller's error state: that comes as error frames, CiA 301 EMCY).
enum class LinkState {
  Up,            ///< sending and receiving
  Down,          ///< the interface is down (SocketCAN ENETDOWN); it carries frames again once
                 ///< it is brought up, the endpoint stays usable
  Disconnected,  ///< the peer went away for good (the ipc: hub hung up, the SocketCAN interface
                 ///< was removed, the SimBus was destroyed): open a new endpoint to reattach
};

/// "up", "down", "disconnected": for logs and tools.
const char* to_string(LinkState state) noexcept;

/// A CAN bus endpoint. All calls are non-blocking and are made from one thread
/// (the executor's). Errors are std::error_code values: errc values for
/// system errors, BusErrc (below) for the transports' own conditions.
///
/// Besides one frame at a time (send(), receive()), the interface has the
/// batch calls an executor uses to spend one system call on many frames:
/// receive_many() and hold() / flush(). Each has a default in terms of the
/// single-frame calls, so a transport that cannot batch still works; the
/// link state (link_state(), error()) defaults to "up, no error".
class Bus {
 public:
  virtual ~Bus() = default;
  Bus() = default;
  Bus(const Bus&) = delete;
  Bus& operator=(const Bus&) = delete;

  /// Queues one frame for transmission. A frame that is not valid() is refused
  /// with BusErrc::InvalidFrame; an FD frame on a classic-only bus with
  /// BusErrc::FdNotSupported. Never blocks: a full queue gives
  /// BusErrc::TxQueueFull and counts a tx_dropped.
  virtual std::error_code send(const Frame& frame) = 0;

  /// The next received frame that passes the filters, if any. Never blocks.
  /// Frames this endpoint sent itself are not received (no echo, as the ipc:
  /// contract and CAN_RAW_RECV_OWN_MSGS=0 define).
  virtual std::optional<RxFrame> receive() = 0;

  /// Up to out.size() received frames, in order, as receive() would give them
  /// one by one; returns how many were written to out[0..n). 0 means nothing
  /// was waiting (frames the filters reject never end a batch early). Never
  /// blocks. Default: receive() until it is empty or out is full.
  virtual std::size_t receive_many(std::span<RxFrame> out);

  /// Send batching. After hold(), send() may queue valid frames instead of
  /// handing each to the transport; flush() hands over what is queued, in
  /// order, and ends the hold. A frame the transport refuses at flush() is
  /// counted in tx_dropped, as send() would have refused it; send() while
  /// held still refuses at once what it can tell without the transport
  /// (InvalidFrame, FdNotSupported, Disconnected). A transport may flush on
  /// its own when its queue is full. The executor holds every bus it watches
  /// for one turn of its loop, so the frames an engine emits at once (an SDO
  /// block, the TPDOs of a SYNC) leave in one system call. Default: no
  /// queue, send() hands over at once, flush() does nothing.
  virtual void hold() noexcept {}
  virtual void flush() {}

  /// Whether the endpoint carries frames now. Default: always Up.
  virtual LinkState link_state() const noexcept { return LinkState::Up; }
  /// Why the link is not Up (BusErrc::Disconnected, std::errc::network_down,
  /// the errno of a failed read...); empty while Up. Default: always empty.
  virtual std::error_code error() const noexcept { return {}; }

  /// A file descriptor that polls readable when receive() may return a frame, or
  /// -1 when the bus is driven by its executor directly (sim:), in which case
  /// set_ready_handler() is how the executor learns of new frames.
  virtual int fd() const noexcept { return -1; }

  /// For fd-less buses: called on the executor's thread whenever receive() has
  /// become non-empty. fd-based buses ignore it.
  virtual void set_ready_handler(std::function<void()> handler) { (void)handler; }

  /// Replaces the receive filters (empty: receive everything).
  virtual std::error_code set_filters(std::span<const Filter> filters) = 0;

  /// Whether error frames are delivered by receive() (SocketCAN CAN_RAW_ERR_FILTER).
  virtual std::error_code set_error_frames(bool on) { (void)on; return {}; }

  /// Whether this endpoint can send and receive CAN FD frames.
  virtual bool fd_capable() const noexcept = 0;

  /// The interface name candump prints in its IFACE column ("vcan0", "ipc0"...).
  virtual std::string interface_name() const = 0;

  virtual BusCounters counters() const = 0;
};

/// The transports' own error conditions.
enum class BusErrc {
  InvalidFrame = 1,   ///< frame failed Frame::valid()
  FdNotSupported,     ///< FD frame on a classic-only interface
  TxQueueFull,        ///< transmit queue full; the frame was dropped
  Disconnected,       ///< the peer (hub, interface) went away
  NoSuchInterface,    ///< SocketCAN interface does not exist
  CanNotSupported,    ///< the kernel has no SocketCAN (socket(AF_CAN) fails)
  HubNotRunning,      ///< no ipc: hub listens on the socket path
  InvalidUri,
  UnsafeFolder,       ///< the ipc: socket folder is another user's, or others may write to it
  PeerRefused,        ///< the ipc: peer runs as a user this bus is not shared with (SO_PEERCRED)
  HubFull,            ///< the ipc: hub serves its client limit and refused this connection
};

const std::error_category& bus_category() noexcept;
std::error_code make_error_code(BusErrc e) noexcept;

}  // namespace canopen

template <>
struct std::is_error_code_enum<canopen::BusErrc> : std::true_type {};
