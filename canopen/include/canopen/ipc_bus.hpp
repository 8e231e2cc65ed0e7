#pragma once
// Client of the ipc: userspace bus (docs/ARCHITECTURE.md "How a frame travels", README "Bus URIs"): one
// AF_UNIX SOCK_SEQPACKET connection to the hub; each packet is exactly one
// Linux struct can_frame (16 bytes) or struct canfd_frame (72 bytes).
//
// Before it sends anything the client checks the socket's folder and the hub's
// credentials (canopen/ipc_access.hpp): a folder another user could change,
// or a hub run by a user the bus is not shared with, is refused at connect().
// A hub that refuses the client (full, or not its user) sends one text packet
// and hangs up: link_state() is then Disconnected, error() HubFull or
// PeerRefused, and refusal() the hub's words.
//
// The hub delivers every frame another client writes, in the one order all
// clients see, and never echoes this client's own frames. Frames the hub had
// to drop because this client read too slowly are counted by the hub
// (IpcHub::stats() and its log), not here: the wire carries frames only.

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/ipc_access.hpp"

namespace canopen {

class IpcBus final : public Bus {
 public:
  /// Connects to the hub at `socket_path` (see ipc_directory() for ipc:NAME).
  /// Throws std::system_error with BusErrc::HubNotRunning when nothing listens
  /// there (no socket file, or a stale one); its message names the path and says
  /// to start `ds402-can hub ipc:NAME` or the drive emulator. Other failures
  /// (EACCES on another user's hub, a path too long) throw with their errno;
  /// a folder another user could change with BusErrc::UnsafeFolder, a hub run
  /// by a user `access` does not allow with BusErrc::PeerRefused (each message
  /// names the folder or the users, and what to do); std::invalid_argument
  /// when access.group names no group.
  static std::unique_ptr<IpcBus> connect(const std::string& socket_path,
                                         const IpcAccess& access = {});

  ~IpcBus() override;

  /// Writes one packet, never blocking. InvalidFrame for a frame that is not
  /// valid(); TxQueueFull (tx_dropped counted) when the socket's send buffer is
  /// full, i.e. the hub is behind: wait for fd() to poll writable and retry;
  /// Disconnected once the hub has gone. While held (hold()), the frame is
  /// queued instead and only InvalidFrame and Disconnected are returned.
  std::error_code send(const Frame& frame) override;

  /// Send batching (Bus::hold): until flush(), send() queues the frames, and
  /// flush() writes them with one sendmmsg() per kSendBatch, in order. A burst
  /// an engine emits at once (an SDO block, a SYNC's TPDOs) then reaches the
  /// hub, and through it the other clients, as one batch rather than one
  /// wakeup per frame. Frames the socket refuses at flush() (the hub is
  /// behind) are counted in tx_dropped. A full queue (kSendBatch frames) is
  /// written at once, still held.
  void hold() noexcept override { held_ = true; }
  void flush() override;
  static constexpr std::size_t kSendBatch = 64;

  /// The next frame that passes the filters, timestamped with CLOCK_REALTIME
  /// at the moment it was read. nullopt when none is waiting, or when the hub
  /// has gone: then link_state() is Disconnected and fd() stays readable
  /// (hang-up) until this object is destroyed; connect anew to reattach.
  std::optional<RxFrame> receive() override;

  /// Up to out.size() frames with one recvmmsg() per 32, in order, all of one
  /// call with the same receive time.
  std::size_t receive_many(std::span<RxFrame> out) override;

  int fd() const noexcept override { return fd_; }
  std::error_code set_filters(std::span<const Filter> filters) override;

  /// Error frames (FrameFlag::Error) another client sent are delivered only
  /// when on (off by default, as CAN_RAW_ERR_FILTER); they bypass the filters.
  std::error_code set_error_frames(bool on) override;

  bool fd_capable() const noexcept override { return true; }

  /// "ipc" + the socket's stem: "ipcds402" for ds402.sock, "ipc0" for 0.sock.
  std::string interface_name() const override;

  BusCounters counters() const override { return counters_; }

  /// Up while connected; Disconnected once the hub hung up or a read failed.
  /// Sticky: a new connect() is the way back.
  LinkState link_state() const noexcept override {
    return error_ ? LinkState::Disconnected : LinkState::Up;
  }
  /// Empty while connected; BusErrc::Disconnected once the hub hung up,
  /// HubFull or PeerRefused when it refused this client, or the errno of a
  /// failed read.
  std::error_code error() const noexcept override { return error_; }

  /// What the hub said when it refused this client ("ds402-ipc refused
  /// (full): ..."); empty otherwise.
  const std::string& refusal() const noexcept { return refusal_; }

  const std::string& socket_path() const noexcept { return path_; }

 private:
  IpcBus(int fd, std::string path);

  /// Classifies one packet: true when it is a frame receive() should return.
  /// A hub's refusal (a text packet) fails the bus with it.
  bool accept_packet(std::span<const std::uint8_t> packet, Frame& frame);
  void fail(std::error_code error);
  void write_queued();

  int fd_ = -1;
  std::string path_;
  std::vector<Filter> filters_;
  bool error_frames_ = false;
  std::error_code error_;
  std::string refusal_;
  BusCounters counters_;
  bool held_ = false;
  std::size_t queued_ = 0;
  std::array<std::array<std::uint8_t, 72>, kSendBatch> queue_{};  // struct canfd_frame each
  std::array<std::uint8_t, kSendBatch> queued_size_{};
};

}  // namespace canopen
