#pragma once
// Linux SocketCAN raw socket (CAN_RAW), bound by interface name: the
// `socketcan:vcan0` transport of docs/ARCHITECTURE.md "How a frame travels".
//
// What the socket is set up with, and why:
//   - non-blocking (SOCK_NONBLOCK): the executor polls fd(); nothing here waits;
//   - CAN_RAW_FD_FRAMES when the interface's MTU is CANFD_MTU (or CAN XL's,
//     which carries FD too) and Options::enable_fd: fd_capable() says which;
//   - CAN_RAW_RECV_OWN_MSGS off (the kernel default): no echo to this socket,
//     as on ipc:. CAN_RAW_LOOPBACK stays on (also the default), so other sockets
//     on the same host see our frames, as every node on a real bus would;
//   - CAN_RAW_ERR_FILTER = CAN_ERR_MASK when error frames are wanted, else 0;
//   - SO_TIMESTAMPNS (SO_TIMESTAMP as fallback): RxFrame::timestamp is the
//     kernel's receive time since the Unix epoch, the one candump prints;
//   - SO_RXQ_OVFL: frames the kernel dropped because the socket's receive queue
//     was full are counted in BusCounters::rx_dropped.
//
// Counters: rx_frames counts data and remote frames, error_frames the error
// frames received (those are not in rx_frames); tx_dropped counts every valid
// frame send() could not hand to the kernel. rx_filtered stays 0: the kernel
// applies the filters and does not tell how many frames they rejected.

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "canopen/bus.hpp"

namespace spdlog {
class logger;
}

namespace canopen {

class SocketCanBus final : public Bus {
 public:
  struct Options {
    bool enable_fd = true;        ///< CAN_RAW_FD_FRAMES when the interface's MTU allows it
    bool error_frames = false;    ///< CAN_RAW_ERR_FILTER = all error classes
    bool receive_own = false;     ///< CAN_RAW_RECV_OWN_MSGS (off: no echo, as on ipc:)
    /// Warnings: receive errors (interface went down), frames the kernel dropped.
    /// None are logged when null.
    std::shared_ptr<spdlog::logger> logger = nullptr;
  };

  /// Opens and binds a raw socket on `interface` (its name, at most 15
  /// characters). Throws std::system_error with
  ///   - BusErrc::CanNotSupported: the kernel has no SocketCAN (socket(AF_CAN)
  ///     fails); the message names ipc: as the alternative;
  ///   - BusErrc::NoSuchInterface: no interface of that name, or it is not a CAN
  ///     interface; the message gives the `modprobe vcan; ip link add ...` commands;
  ///   - std::errc::network_down: the interface exists but is down; the message
  ///     gives `ip link set up <interface>`;
  ///   - any other errno of socket(), setsockopt() or bind().
  /// Post: fd() is a non-blocking socket bound to `interface`, receiving every
  /// frame (no filters) and, with Options::error_frames, the error frames.
  static std::unique_ptr<SocketCanBus> open(const std::string& interface, Options options);
  static std::unique_ptr<SocketCanBus> open(const std::string& interface) { return open(interface, Options{}); }

  /// Whether the kernel has SocketCAN and `interface` exists, is CAN and is up,
  /// i.e. whether open(interface) would succeed; never throws.
  static bool interface_available(const std::string& interface) noexcept;

  /// Why open(interface) fails (the what() it throws), or empty when it works.
  static std::string unavailable_reason(const std::string& interface);

  ~SocketCanBus() override;

  /// Besides the Bus contract: TxQueueFull for EAGAIN/ENOBUFS (the socket's or
  /// the interface's queue is full), FdNotSupported also when the interface's
  /// MTU was lowered since open(), std::errc::network_down when the interface
  /// is down, BusErrc::Disconnected when it was removed.
  std::error_code send(const Frame& frame) override;

  /// The next queued frame, with its kernel timestamp. A receive error (the
  /// interface went down) is logged and gives nullopt; the socket stays bound
  /// and receives again once the interface is back up.
  std::optional<RxFrame> receive() override;

  /// Up to out.size() frames with one recvmmsg() per kReceiveBatch, each with
  /// its own kernel timestamp; receive errors as receive().
  std::size_t receive_many(std::span<RxFrame> out) override;
  static constexpr std::size_t kReceiveBatch = 32;

  /// Send batching (Bus::hold): until flush(), send() checks and queues the
  /// frames; flush() writes them with one sendmmsg() per kSendBatch, in order.
  /// What the kernel refuses there (a full queue: ENOBUFS, EAGAIN; the
  /// interface down) is counted in tx_dropped; a down or removed interface
  /// also shows in link_state(). A full queue is written at once, still held.
  void hold() noexcept override { held_ = true; }
  void flush() override;
  static constexpr std::size_t kSendBatch = 64;

  /// Up; Down after a read or write failed with ENETDOWN, until the interface
  /// is up again (asked of the kernel, SIOCGIFFLAGS, while Down) or a frame
  /// goes through; Disconnected, for good, once the interface was removed
  /// (ENODEV: the kernel unbinds the socket). error() says which errno.
  LinkState link_state() const noexcept override;
  std::error_code error() const noexcept override;

  int fd() const noexcept override { return fd_; }

  /// CAN_RAW_FILTER; an empty list installs the pass-all filter {0, 0} (the
  /// kernel's own empty list would pass nothing). At most 512 filters
  /// (CAN_RAW_FILTER_MAX), else std::errc::invalid_argument.
  std::error_code set_filters(std::span<const Filter> filters) override;
  std::error_code set_error_frames(bool on) override;
  bool fd_capable() const noexcept override { return fd_enabled_; }
  std::string interface_name() const override { return interface_; }
  BusCounters counters() const override { return counters_; }

 private:
  SocketCanBus(int fd, std::string interface, bool fd_enabled, Options options);
  void note_kernel_drops(std::uint32_t total);
  /// One received packet and its kernel timestamp as a frame (nullopt: not one).
  std::optional<RxFrame> accept(std::span<const std::uint8_t> packet,
                                std::optional<std::chrono::nanoseconds> stamp);
  /// A failed read: logged, and the link state it implies.
  void note_receive_error(int err);
  /// The errno of a failed write, as the link state it implies.
  void note_send_error(int err);
  void note_link_up() noexcept;
  void write_queued();

  int fd_ = -1;
  std::string interface_;
  bool fd_enabled_ = false;
  Options options_;
  BusCounters counters_;
  std::uint32_t kernel_drops_ = 0;  ///< last SO_RXQ_OVFL value (the kernel's running total, wraps)
  // link_state() refreshes a Down state from the kernel, hence mutable.
  mutable LinkState link_ = LinkState::Up;
  mutable std::error_code link_error_;
  bool held_ = false;
  std::size_t queued_ = 0;
  std::array<std::array<std::uint8_t, 72>, kSendBatch> queue_{};  // struct canfd_frame each
  std::array<std::uint8_t, kSendBatch> queued_size_{};
};

}  // namespace canopen
