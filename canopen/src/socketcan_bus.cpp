#include "canopen/socketcan_bus.hpp"

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <net/if_arp.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <system_error>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <spdlog/logger.h>

#include "canopen/linux_can.hpp"

namespace canopen {

namespace {

// Closes the socket unless open() hands it to the bus.
class FdGuard {
 public:
  explicit FdGuard(int fd) : fd_(fd) {}
  ~FdGuard() {
    if (fd_ >= 0) ::close(fd_);
  }
  FdGuard(const FdGuard&) = delete;
  FdGuard& operator=(const FdGuard&) = delete;
  int get() const { return fd_; }
  int release() { return std::exchange(fd_, -1); }

 private:
  int fd_;
};

std::string errno_text(int err) { return std::system_category().message(err); }

[[noreturn]] void throw_errno(int err, const std::string& what) {
  throw std::system_error(err, std::system_category(), what);
}

std::string create_vcan_commands(const std::string& interface) {
  return fmt::format("modprobe vcan; ip link add dev {0} type vcan; ip link set up {0}", interface);
}

// socket(AF_CAN) fails with one of these when the kernel lacks the can
// (EAFNOSUPPORT) or can_raw (EPROTONOSUPPORT) support.
bool is_no_can_errno(int err) {
  return err == EAFNOSUPPORT || err == EPROTONOSUPPORT || err == ESOCKTNOSUPPORT ||
         err == EPFNOSUPPORT;
}

void set_option(int fd, int level, int name, int value, const char* what) {
  if (::setsockopt(fd, level, name, &value, sizeof value) != 0) {
    throw_errno(errno, fmt::format("setsockopt({}) on a CAN_RAW socket", what));
  }
}

ifreq interface_request(const std::string& interface) {
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, interface.data(), interface.size());  // size < IFNAMSIZ checked
  return ifr;
}

// Filter -> struct can_filter. The Extended / Remote conditions become the
// CAN_EFF_FLAG / CAN_RTR_FLAG bits of id and mask, compared by the kernel
// together with the identifier, exactly as Filter::matches() defines.
can_filter to_can_filter(const Filter& f) {
  can_filter k{};
  k.can_id = f.id & CAN_EFF_MASK;
  k.can_mask = f.mask & CAN_EFF_MASK;
  if (f.match_extended) {
    k.can_mask |= CAN_EFF_FLAG;
    if (f.extended) k.can_id |= CAN_EFF_FLAG;
  }
  if (f.match_remote) {
    k.can_mask |= CAN_RTR_FLAG;
    if (f.remote) k.can_id |= CAN_RTR_FLAG;
  }
  if (f.inverted) k.can_id |= CAN_INV_FILTER;
  return k;
}

int open_raw_socket(const std::string& where) {
  const int sock = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (sock >= 0) return sock;
  const int err = errno;
  if (is_no_can_errno(err)) {
    throw std::system_error(
        make_error_code(BusErrc::CanNotSupported),
        fmt::format("{}: this kernel has no SocketCAN (socket(AF_CAN, SOCK_RAW, CAN_RAW): {}): "
                    "use the bus URI ipc:ds402 (the userspace bus) instead, or load the can and can_raw modules "
                    "(modprobe can_raw)",
                    where, errno_text(err)));
  }
  throw_errno(err, where + ": socket(AF_CAN, SOCK_RAW, CAN_RAW)");
}

struct InterfaceInfo {
  unsigned index = 0;
  int mtu = 0;
};

// The interface's index and MTU, once it is known to exist, to be CAN and to be up.
InterfaceInfo inspect_interface(int sock, const std::string& interface, const std::string& where) {
  InterfaceInfo info;
  info.index = ::if_nametoindex(interface.c_str());
  if (info.index == 0) {
    throw std::system_error(
        make_error_code(BusErrc::NoSuchInterface),
        fmt::format("{}: there is no network interface '{}' ({}); for a virtual CAN bus run: {} "
                    "(or use the bus URI ipc:ds402, the userspace bus, instead)",
                    where, interface, errno_text(errno), create_vcan_commands(interface)));
  }

  ifreq ifr = interface_request(interface);
  if (::ioctl(sock, SIOCGIFHWADDR, &ifr) == 0 && ifr.ifr_hwaddr.sa_family != ARPHRD_CAN) {
    throw std::system_error(
        make_error_code(BusErrc::NoSuchInterface),
        fmt::format("{}: '{}' is not a CAN interface (link type {}, CAN is {}); list the CAN "
                    "interfaces with: ip link show type can; ip link show type vcan; or create "
                    "one: {}",
                    where, interface, ifr.ifr_hwaddr.sa_family, ARPHRD_CAN,
                    create_vcan_commands("vcan0")));
  }

  ifr = interface_request(interface);
  if (::ioctl(sock, SIOCGIFFLAGS, &ifr) != 0) throw_errno(errno, where + ": SIOCGIFFLAGS");
  if ((ifr.ifr_flags & IFF_UP) == 0) {
    throw std::system_error(
        std::make_error_code(std::errc::network_down),
        fmt::format("{}: interface {} is down; bring it up with: ip link set up {} (a real CAN "
                    "controller needs its bit rate first: ip link set {} type can bitrate 1000000)",
                    where, interface, interface, interface));
  }

  ifr = interface_request(interface);
  if (::ioctl(sock, SIOCGIFMTU, &ifr) != 0) throw_errno(errno, where + ": SIOCGIFMTU");
  info.mtu = ifr.ifr_mtu;
  return info;
}

void configure(int sock, const SocketCanBus::Options& options, bool fd_enabled) {
  if (fd_enabled) set_option(sock, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, 1, "CAN_RAW_FD_FRAMES");
  if (options.receive_own) set_option(sock, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, 1, "CAN_RAW_RECV_OWN_MSGS");
  if (options.error_frames) {
    set_option(sock, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, static_cast<int>(CAN_ERR_MASK), "CAN_RAW_ERR_FILTER");
  }

  // Kernel receive timestamps in nanoseconds; SO_TIMESTAMP (microseconds) on
  // kernels without SO_TIMESTAMPNS.
  int on = 1;
  if (::setsockopt(sock, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) != 0) {
    set_option(sock, SOL_SOCKET, SO_TIMESTAMP, 1, "SO_TIMESTAMP");
  }
  // The kernel's count of frames dropped on a full receive queue comes with
  // every frame; a kernel without it just leaves rx_dropped at 0.
  (void)::setsockopt(sock, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on);
}

void bind_to(int sock, const std::string& interface, unsigned index, const std::string& where) {
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(sock, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0) return;
  const int err = errno;
  if (err == ENODEV) {  // removed since if_nametoindex()
    throw std::system_error(make_error_code(BusErrc::NoSuchInterface),
                            fmt::format("{}: interface {} disappeared while opening it ({}); for a "
                                        "virtual CAN bus run: {}",
                                        where, interface, errno_text(err), create_vcan_commands(interface)));
  }
  throw_errno(err, where + ": bind()");
}

}  // namespace

std::unique_ptr<SocketCanBus> SocketCanBus::open(const std::string& interface, Options options) {
  const std::string where = "socketcan:" + interface;
  if (interface.empty() || interface.size() >= IFNAMSIZ) {
    throw std::system_error(
        make_error_code(BusErrc::NoSuchInterface),
        fmt::format("{}: '{}' is not an interface name (1 to {} characters, e.g. vcan0 or can0)",
                    where, interface, IFNAMSIZ - 1));
  }
  FdGuard sock(open_raw_socket(where));
  const InterfaceInfo info = inspect_interface(sock.get(), interface, where);
  // CAN FD only where the interface carries it: MTU CANFD_MTU, or a CAN XL
  // interface (larger MTU), which carries FD frames too. The raw socket would
  // accept FD frames either way and fail each write with EINVAL.
  const bool fd_enabled = options.enable_fd && info.mtu >= static_cast<int>(CANFD_MTU);
  configure(sock.get(), options, fd_enabled);
  bind_to(sock.get(), interface, info.index, where);
  return std::unique_ptr<SocketCanBus>(
      new SocketCanBus(sock.release(), interface, fd_enabled, std::move(options)));
}

bool SocketCanBus::interface_available(const std::string& interface) noexcept {
  try {
    return unavailable_reason(interface).empty();
  } catch (...) {
    return false;
  }
}

std::string SocketCanBus::unavailable_reason(const std::string& interface) {
  try {
    (void)open(interface);
    return {};
  } catch (const std::system_error& e) {
    return e.what();
  }
}

SocketCanBus::SocketCanBus(int fd, std::string interface, bool fd_enabled, Options options)
    : fd_(fd), interface_(std::move(interface)), fd_enabled_(fd_enabled), options_(std::move(options)) {}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0) ::close(fd_);
}

namespace {

bool is_would_block(int err) { return err == EAGAIN || err == EWOULDBLOCK; }

// Room for SCM_TIMESTAMPNS (or SCM_TIMESTAMP) and SO_RXQ_OVFL.
constexpr std::size_t kControlSize =
    CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(timeval)) + CMSG_SPACE(sizeof(std::uint32_t));

struct ReceiveBuffer {
  std::array<std::uint8_t, linux_can::kCanFdMtu> packet{};
  alignas(cmsghdr) std::array<char, kControlSize> control{};
  iovec iov{};

  void prepare(msghdr& msg) {
    iov = {packet.data(), packet.size()};
    msg = {};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.data();
    msg.msg_controllen = control.size();
  }
};

// What the control messages of one received frame say.
struct ControlData {
  std::optional<std::chrono::nanoseconds> stamp;
  std::optional<std::uint32_t> kernel_drops;  // SO_RXQ_OVFL's running total
};

ControlData read_control(msghdr& msg) {
  ControlData out;
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SCM_TIMESTAMPNS) {
      timespec ts{};
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      out.stamp = std::chrono::seconds(ts.tv_sec) + std::chrono::nanoseconds(ts.tv_nsec);
    } else if (c->cmsg_type == SCM_TIMESTAMP) {
      timeval tv{};
      std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
      out.stamp = std::chrono::seconds(tv.tv_sec) + std::chrono::microseconds(tv.tv_usec);
    } else if (c->cmsg_type == SO_RXQ_OVFL) {
      std::uint32_t total = 0;
      std::memcpy(&total, CMSG_DATA(c), sizeof total);
      out.kernel_drops = total;
    }
  }
  return out;
}

}  // namespace

std::error_code SocketCanBus::send(const Frame& frame) {
  if (!frame.valid()) return BusErrc::InvalidFrame;
  if (frame.is_fd() && !fd_enabled_) return BusErrc::FdNotSupported;
  if (link_ == LinkState::Disconnected) {
    ++counters_.tx_dropped;
    return BusErrc::Disconnected;
  }
  if (held_) {
    queued_size_[queued_] = static_cast<std::uint8_t>(linux_can::encode(frame, queue_[queued_]));
    if (++queued_ == kSendBatch) write_queued();
    return {};
  }

  std::array<std::uint8_t, linux_can::kCanFdMtu> packet{};
  const std::size_t size = linux_can::encode(frame, packet);
  for (;;) {
    const ssize_t n = ::send(fd_, packet.data(), size, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n == static_cast<ssize_t>(size)) {
      ++counters_.tx_frames;
      note_link_up();
      return {};
    }
    const int err = n < 0 ? errno : EIO;  // a raw CAN socket sends a frame whole or not at all
    if (err == EINTR) continue;
    ++counters_.tx_dropped;
    note_send_error(err);
    switch (err) {
      case EAGAIN:
#if EWOULDBLOCK != EAGAIN
      case EWOULDBLOCK:
#endif
      case ENOBUFS:
        return BusErrc::TxQueueFull;
      case ENODEV:
      case ENXIO:
        return BusErrc::Disconnected;
      case EINVAL:
        // An FD frame the interface no longer carries (its MTU was lowered).
        if (frame.is_fd()) return BusErrc::FdNotSupported;
        break;
      default:
        break;
    }
    return {err, std::system_category()};
  }
}

void SocketCanBus::flush() {
  held_ = false;
  if (queued_ > 0) write_queued();
}

void SocketCanBus::write_queued() {
  std::array<iovec, kSendBatch> iov;
  std::array<mmsghdr, kSendBatch> messages;
  for (std::size_t i = 0; i < queued_; ++i) {
    iov[i] = {queue_[i].data(), queued_size_[i]};
    messages[i] = {};
    messages[i].msg_hdr.msg_iov = &iov[i];
    messages[i].msg_hdr.msg_iovlen = 1;
  }
  std::size_t done = 0;
  while (done < queued_) {
    const int n = ::sendmmsg(fd_, messages.data() + done, static_cast<unsigned>(queued_ - done),
                             MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      counters_.tx_frames += static_cast<std::uint64_t>(n);
      note_link_up();
      continue;
    }
    const int err = n < 0 ? errno : EIO;
    if (err == EINTR) continue;
    // A frame the kernel refuses is dropped, as send() would refuse it; the
    // rest go on unless the queue is full or the interface is gone, where
    // each of them would be refused too. An EINVAL is one FD frame on an
    // interface whose MTU was lowered since open(): skip just that one.
    note_send_error(err);
    if (err == EINVAL) {
      ++counters_.tx_dropped;
      ++done;
      continue;
    }
    break;
  }
  counters_.tx_dropped += queued_ - done;
  queued_ = 0;
}

void SocketCanBus::note_kernel_drops(std::uint32_t total) {
  // SO_RXQ_OVFL reports the socket's running total as a wrapping 32-bit count.
  const std::uint32_t fresh = total - kernel_drops_;
  if (fresh == 0) return;
  kernel_drops_ = total;
  counters_.rx_dropped += fresh;
  if (options_.logger) {
    options_.logger->warn("{}: the kernel dropped {} received frame(s), {} in all: the socket's "
                          "receive queue was full (frames arrive faster than they are read)",
                          interface_, fresh, counters_.rx_dropped);
  }
}

void SocketCanBus::note_receive_error(int err) {
  if (options_.logger) {
    // ENETDOWN when the interface went down, ENODEV when it was removed.
    options_.logger->warn("{}: receive failed: {}", interface_, errno_text(err));
  }
  note_send_error(err);
}

void SocketCanBus::note_send_error(int err) {
  if (link_ == LinkState::Disconnected) return;
  if (err == ENODEV || err == ENXIO) {
    // The interface was removed: the kernel unbinds the socket (raw.c,
    // NETDEV_UNREGISTER), nothing arrives on it again.
    link_ = LinkState::Disconnected;
    link_error_ = make_error_code(BusErrc::Disconnected);
  } else if (err == ENETDOWN) {
    link_ = LinkState::Down;
    link_error_ = std::make_error_code(std::errc::network_down);
  }
}

void SocketCanBus::note_link_up() noexcept {
  if (link_ != LinkState::Down) return;
  link_ = LinkState::Up;
  link_error_.clear();
}

LinkState SocketCanBus::link_state() const noexcept {
  if (link_ == LinkState::Down) {
    ifreq ifr = interface_request(interface_);
    if (::ioctl(fd_, SIOCGIFFLAGS, &ifr) == 0 && (ifr.ifr_flags & IFF_UP) != 0) {
      link_ = LinkState::Up;
      link_error_.clear();
    }
  }
  return link_;
}

std::error_code SocketCanBus::error() const noexcept {
  (void)link_state();  // a Down link that came back up has no error
  return link_error_;
}

std::optional<RxFrame> SocketCanBus::accept(std::span<const std::uint8_t> packet,
                                            std::optional<std::chrono::nanoseconds> stamp) {
  auto frame = linux_can::decode(packet);
  if (!frame) return std::nullopt;  // not a can_frame / canfd_frame: nothing a CAN_RAW socket delivers
  if (frame->is_error()) {
    ++counters_.error_frames;
  } else {
    ++counters_.rx_frames;
  }
  note_link_up();
  // Every socket with timestamps on gets the kernel's stamp; the clock here is
  // only a fallback for a kernel that gave none.
  const auto timestamp = stamp.value_or(std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::system_clock::now().time_since_epoch()));
  return RxFrame{*frame, timestamp};
}

std::optional<RxFrame> SocketCanBus::receive() {
  for (;;) {
    ReceiveBuffer buffer;
    msghdr msg{};
    buffer.prepare(msg);
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      if (!is_would_block(err)) note_receive_error(err);
      return std::nullopt;
    }
    const ControlData control = read_control(msg);
    if (control.kernel_drops) note_kernel_drops(*control.kernel_drops);
    if (auto rx = accept(std::span<const std::uint8_t>(buffer.packet.data(), static_cast<std::size_t>(n)),
                         control.stamp)) {
      return rx;
    }
  }
}

std::size_t SocketCanBus::receive_many(std::span<RxFrame> out) {
  std::array<ReceiveBuffer, kReceiveBatch> buffers;
  std::array<mmsghdr, kReceiveBatch> messages{};
  std::size_t written = 0;
  while (written < out.size()) {
    const std::size_t want = std::min(out.size() - written, kReceiveBatch);
    for (std::size_t i = 0; i < want; ++i) {
      messages[i] = {};
      buffers[i].prepare(messages[i].msg_hdr);
    }
    const int n = ::recvmmsg(fd_, messages.data(), static_cast<unsigned>(want), MSG_DONTWAIT, nullptr);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      if (!is_would_block(err)) note_receive_error(err);
      break;
    }
    for (std::size_t i = 0; i < static_cast<std::size_t>(n); ++i) {
      const ControlData control = read_control(messages[i].msg_hdr);
      if (control.kernel_drops) note_kernel_drops(*control.kernel_drops);
      const std::span<const std::uint8_t> packet(buffers[i].packet.data(), messages[i].msg_len);
      if (auto rx = accept(packet, control.stamp)) out[written++] = *rx;
    }
    if (static_cast<std::size_t>(n) < want) break;  // the socket is empty
  }
  return written;
}

std::error_code SocketCanBus::set_filters(std::span<const Filter> filters) {
  if (filters.size() > CAN_RAW_FILTER_MAX) return std::make_error_code(std::errc::invalid_argument);
  std::vector<can_filter> kernel;
  kernel.reserve(filters.empty() ? 1 : filters.size());
  for (const Filter& f : filters) kernel.push_back(to_can_filter(f));
  if (kernel.empty()) kernel.push_back(can_filter{0, 0});  // pass everything
  const auto bytes = static_cast<socklen_t>(kernel.size() * sizeof(can_filter));
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, kernel.data(), bytes) != 0) {
    return {errno, std::system_category()};
  }
  return {};
}

std::error_code SocketCanBus::set_error_frames(bool on) {
  const can_err_mask_t mask = on ? CAN_ERR_MASK : 0;
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask) != 0) {
    return {errno, std::system_category()};
  }
  return {};
}

}  // namespace canopen
