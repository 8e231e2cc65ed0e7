#include "canopen/ipc_bus.hpp"

#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <filesystem>
#include <system_error>

#include <fmt/format.h>

#include "canopen/linux_can.hpp"
#include "ipc_socket.hpp"

namespace canopen {

namespace {

// Frames read per recvmmsg() in receive_many(); the scratch space is on the stack.
constexpr std::size_t kReceiveBatch = 32;

// The receive time as candump prints it: CLOCK_REALTIME since the Unix epoch.
// This is the transport's timestamp (as the kernel's is for SocketCAN), not a
// clock the protocol logic reads.
std::chrono::nanoseconds receive_time() {
  timespec ts{};
  ::clock_gettime(CLOCK_REALTIME, &ts);
  return std::chrono::seconds(ts.tv_sec) + std::chrono::nanoseconds(ts.tv_nsec);
}

// Asked of the kernel for the connection to the hub (it doubles it): what this
// client writes waits there until the hub reads it, at ~768 bytes per small
// packet. The default (net.core.wmem_default, 208 KiB) holds about 278
// frames, fewer than one event-timer round of the TPDOs and heartbeats of 127
// drives on one shared connection (canopen::SharedBus, 381 frames at once):
// the rest of such a burst would be refused at flush() (tx_dropped). 2 MiB
// holds a few thousand. Without the privilege for SO_SNDBUFFORCE the kernel
// caps it at net.core.wmem_max.
constexpr int kSendBuffer = 2 * 1024 * 1024;

void enlarge_send_buffer(int fd) {
  const int size = kSendBuffer;
  if (::setsockopt(fd, SOL_SOCKET, SO_SNDBUFFORCE, &size, sizeof size) != 0) {
    ::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &size, sizeof size);
  }
}

bool is_disconnect(int error) {
  return error == EPIPE || error == ECONNRESET || error == ENOTCONN || error == ECONNREFUSED;
}

}  // namespace

std::unique_ptr<IpcBus> IpcBus::connect(const std::string& socket_path,
                                        const IpcAccess& access) {
  const sockaddr_un address = ipc::socket_address(socket_path);
  const ipc::PeerPolicy policy = ipc::PeerPolicy::resolve(access);
  ipc::check_folder(std::filesystem::path(socket_path).parent_path().string(), policy);
  const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    throw std::system_error(errno, std::generic_category(), "ipc: cannot create a socket");
  }
  // A non-blocking connect on a Unix socket completes at once or fails at once;
  // it never leaves a connection in progress.
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&address), ipc::address_length(address)) !=
      0) {
    const int error = errno;
    ::close(fd);
    const std::string uri = ipc::uri_of(socket_path);
    switch (error) {
      case ENOENT:
      case ECONNREFUSED:
        throw std::system_error(
            make_error_code(BusErrc::HubNotRunning),
            fmt::format("no ipc: hub is running at {} ({}): start one with `ds402-can hub {}`, "
                        "or start the drive emulator, which serves the hub itself",
                        socket_path,
                        error == ENOENT ? "no such socket" : "stale socket, nobody listens", uri));
      case EACCES:
        throw std::system_error(
            error, std::generic_category(),
            fmt::format("ipc: permission denied on {}: the hub's socket is owner-only; run as the "
                        "user that started the hub, or use a hub of your own (another ipc:NAME "
                        "or DS402_IPC_DIR)",
                        socket_path));
      case EAGAIN:
        throw std::system_error(
            error, std::generic_category(),
            fmt::format("ipc: the hub at {} is not accepting connections (its backlog is full); "
                        "is it hung?",
                        socket_path));
      default:
        throw std::system_error(error, std::generic_category(),
                                fmt::format("ipc: cannot connect to {}", socket_path));
    }
  }
  enlarge_send_buffer(fd);
  // The credentials are those of whoever called listen() on the path: the
  // hub, or a process that took the path over.
  const auto hub = ipc::peer_credentials(fd);
  if (!hub || !policy.allows(hub->uid, hub->gid)) {
    ::close(fd);
    throw std::system_error(
        make_error_code(BusErrc::PeerRefused),
        fmt::format("ipc: refusing the hub at {}: it runs as {} (pid {}), and this bus is shared "
                    "only with {}; another user may be impersonating the bus. Check who owns "
                    "the socket and its folder, start your own hub, or share the bus with a "
                    "group (ipc:NAME?group=GROUP)",
                    socket_path,
                    hub ? ipc::describe_uid(hub->uid) : std::string("an unknown user"),
                    hub ? hub->pid : 0, policy.describe()));
  }
  return std::unique_ptr<IpcBus>(new IpcBus(fd, socket_path));
}

IpcBus::IpcBus(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}

IpcBus::~IpcBus() {
  if (fd_ >= 0) ::close(fd_);
}

void IpcBus::fail(std::error_code error) {
  if (!error_) error_ = error;
}

static_assert(linux_can::kCanFdMtu == 72, "IpcBus::queue_ holds struct canfd_frame packets");

std::error_code IpcBus::send(const Frame& frame) {
  if (!frame.valid()) return BusErrc::InvalidFrame;
  if (error_) return BusErrc::Disconnected;
  if (held_) {
    queued_size_[queued_] = static_cast<std::uint8_t>(linux_can::encode(frame, queue_[queued_]));
    if (++queued_ == kSendBatch) write_queued();
    return {};
  }
  std::array<std::uint8_t, linux_can::kCanFdMtu> packet{};
  const std::size_t size = linux_can::encode(frame, packet);
  for (;;) {
    const ssize_t n = ::send(fd_, packet.data(), size, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n >= 0) break;
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS) {
      ++counters_.tx_dropped;
      return BusErrc::TxQueueFull;
    }
    if (is_disconnect(errno)) {
      fail(BusErrc::Disconnected);
      return BusErrc::Disconnected;
    }
    return {errno, std::generic_category()};
  }
  ++counters_.tx_frames;
  return {};
}

void IpcBus::flush() {
  held_ = false;
  if (queued_ > 0) write_queued();
}

void IpcBus::write_queued() {
  std::array<iovec, kSendBatch> iov;
  std::array<mmsghdr, kSendBatch> messages;
  for (std::size_t i = 0; i < queued_; ++i) {
    iov[i] = {queue_[i].data(), queued_size_[i]};
    messages[i] = {};
    messages[i].msg_hdr.msg_iov = &iov[i];
    messages[i].msg_hdr.msg_iovlen = 1;
  }
  std::size_t done = 0;
  while (done < queued_ && !error_) {
    const int n = ::sendmmsg(fd_, messages.data() + done, static_cast<unsigned>(queued_ - done),
                             MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      counters_.tx_frames += static_cast<std::uint64_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && is_disconnect(errno)) fail(BusErrc::Disconnected);
    break;  // EAGAIN / ENOBUFS: the hub is behind; the rest is refused, as send() would
  }
  counters_.tx_dropped += queued_ - done;
  queued_ = 0;
}

bool IpcBus::accept_packet(std::span<const std::uint8_t> packet, Frame& frame) {
  const auto decoded = linux_can::decode(packet);
  if (!decoded) {
    if (const auto refusal = ipc::parse_refusal(packet)) {
      // The hub's last word before it hangs up: say why, not just "disconnected".
      refusal_ = refusal->text;
      fail(refusal->kind == ipc::Refusal::Full ? BusErrc::HubFull : BusErrc::PeerRefused);
      return false;
    }
    // The hub forwards only well-formed packets; count rather than trust.
    ++counters_.rx_dropped;
    return false;
  }
  frame = *decoded;
  if (frame.is_error()) {
    ++counters_.error_frames;
    if (!error_frames_) return false;
  } else if (!filters_.empty() && std::none_of(filters_.begin(), filters_.end(),
                                               [&](const Filter& f) { return f.matches(frame); })) {
    ++counters_.rx_filtered;
    return false;
  }
  ++counters_.rx_frames;
  return true;
}

std::optional<RxFrame> IpcBus::receive() {
  if (error_) return std::nullopt;
  std::array<std::uint8_t, ipc::kReadBufferSize> packet{};
  RxFrame rx;
  for (;;) {
    const ssize_t n = ::recv(fd_, packet.data(), packet.size(), MSG_DONTWAIT | MSG_TRUNC);
    if (n < 0) {
      // ECONNRESET: the hub went away while frames of ours were unread there.
      // The kernel says so once, before the frames the hub had already sent us:
      // read on, the end of the stream follows them.
      if (errno == EINTR || errno == ECONNRESET) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return std::nullopt;
      fail(is_disconnect(errno) ? make_error_code(BusErrc::Disconnected)
                                : std::error_code(errno, std::generic_category()));
      return std::nullopt;
    }
    // The hub never writes an empty packet: 0 is its hang-up.
    if (n == 0) {
      fail(BusErrc::Disconnected);
      return std::nullopt;
    }
    // MSG_TRUNC gives an oversized packet's real length; it is then rejected by size.
    const auto size = static_cast<std::size_t>(n);
    const std::span<const std::uint8_t> bytes(packet.data(), size <= packet.size() ? size : 0);
    if (accept_packet(bytes, rx.frame)) {
      rx.timestamp = receive_time();
      return rx;
    }
  }
}

std::size_t IpcBus::receive_many(std::span<RxFrame> out) {
  if (error_ || out.empty()) return 0;
  // Not zeroed: the kernel writes what is read, and msg_len says how much.
  std::array<std::array<std::uint8_t, ipc::kReadBufferSize>, kReceiveBatch> buffers;
  std::array<iovec, kReceiveBatch> iov;
  std::array<mmsghdr, kReceiveBatch> messages;
  std::size_t written = 0;
  while (written < out.size()) {
    const std::size_t want = std::min(out.size() - written, kReceiveBatch);
    for (std::size_t i = 0; i < want; ++i) {
      iov[i] = {buffers[i].data(), buffers[i].size()};
      messages[i] = {};
      messages[i].msg_hdr.msg_iov = &iov[i];
      messages[i].msg_hdr.msg_iovlen = 1;
    }
    const int n = ::recvmmsg(fd_, messages.data(), static_cast<unsigned>(want),
                             MSG_DONTWAIT | MSG_TRUNC, nullptr);
    if (n < 0) {
      if (errno == EINTR || errno == ECONNRESET) continue;  // as in receive()
      if (errno != EAGAIN && errno != EWOULDBLOCK) {
        fail(is_disconnect(errno) ? make_error_code(BusErrc::Disconnected)
                                  : std::error_code(errno, std::generic_category()));
      }
      break;
    }
    const auto now = receive_time();
    for (std::size_t i = 0; i < static_cast<std::size_t>(n); ++i) {
      const std::size_t size = messages[i].msg_len;
      if (size == 0) {  // recvmmsg reports the hub's hang-up as empty messages
        fail(BusErrc::Disconnected);
        return written;
      }
      const std::span<const std::uint8_t> bytes(buffers[i].data(),
                                                size > buffers[i].size() ? 0 : size);
      if (accept_packet(bytes, out[written].frame)) out[written++].timestamp = now;
    }
    if (static_cast<std::size_t>(n) < want) break;  // the socket is empty
  }
  return written;
}

std::error_code IpcBus::set_filters(std::span<const Filter> filters) {
  filters_.assign(filters.begin(), filters.end());
  return {};
}

std::error_code IpcBus::set_error_frames(bool on) {
  error_frames_ = on;
  return {};
}

std::string IpcBus::interface_name() const {
  return "ipc" + std::filesystem::path(path_).stem().string();
}

}  // namespace canopen
