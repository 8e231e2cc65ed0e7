#include "canopen/ipc_hub.hpp"

#include <poll.h>
#include <sched.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <filesystem>
#include <mutex>
#include <span>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "canopen/linux_can.hpp"
#include "ipc_socket.hpp"

namespace canopen {

namespace {

using SteadyClock = std::chrono::steady_clock;

// Packets read from one client, or written to one, per system call. Reads are
// one batch per client per round, so a client that writes flat out cannot
// starve the others.
constexpr std::size_t kBatch = 64;
constexpr int kMaxEvents = 64;

// Asked of the kernel for each client connection (it doubles it and caps at
// net.core.wmem_max). A Unix socket's queue toward a reader is charged to the
// writer's send buffer at ~1 KiB per small packet, so this holds a few hundred
// frames in the kernel: enough to ride out a reader's scheduling gap at full
// rate, while the hub's own bounded queue decides what is dropped.
constexpr int kClientSendBuffer = 128 * 1024;

// Largest queue_limit accepted: 1 Mi frames is ~73 MiB per client.
constexpr std::size_t kMaxQueueLimit = std::size_t{1} << 20;

// A client that keeps dropping is reported at most this often.
constexpr auto kDropReportInterval = std::chrono::seconds(2);

std::string errno_text(int error) {
  return std::error_code(error, std::generic_category()).message();
}

[[noreturn]] void throw_errno(int error, const std::string& what) {
  throw std::system_error(error, std::generic_category(), what);
}

class UniqueFd {
 public:
  UniqueFd() = default;
  explicit UniqueFd(int fd) : fd_(fd) {}
  UniqueFd(UniqueFd&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}
  UniqueFd& operator=(UniqueFd&& other) noexcept {
    if (this != &other) reset(std::exchange(other.fd_, -1));
    return *this;
  }
  ~UniqueFd() { reset(); }
  int get() const noexcept { return fd_; }
  void reset(int fd = -1) noexcept {
    if (fd_ >= 0) ::close(fd_);
    fd_ = fd;
  }

 private:
  int fd_ = -1;
};

// One packet as it travels: the can_frame / canfd_frame bytes as the sender wrote them.
struct Slot {
  std::uint8_t size = 0;
  std::array<std::uint8_t, linux_can::kCanFdMtu> bytes{};
};

struct Client {
  UniqueFd fd;
  int id = 0;
  int pid = 0;
  // The packets waiting for the socket, at most queue_limit. A deque grows in
  // blocks as frames come and frees them as they leave, so an idle client holds
  // one small block; a ring of queue_limit slots per client (300 KB zeroed at
  // every accept) made a flood of connections cost gigabytes.
  std::deque<Slot> queue;
  bool closed = false;     // hung up or thrown out; removed at the end of the round
  // Its peer has gone (a write failed with EPIPE / ECONNRESET): nothing more is
  // queued or written for it, but the packets it wrote before it left may
  // still wait in the socket; they are read as usual, and the end of the
  // stream closes it (read_from).
  bool hung_up = false;
  bool blocked = false;    // its socket is full: wait for EPOLLOUT before writing again
  bool out_armed = false;  // EPOLLOUT is in its epoll event mask
  std::uint64_t frames_in = 0;
  std::uint64_t frames_out = 0;
  std::uint64_t dropped = 0;
  // Drop reporting: the first drop of an episode is logged at once, the rest
  // summed and logged at most every kDropReportInterval.
  bool dropping = false;
  std::uint64_t unreported = 0;
  SteadyClock::time_point last_report{};

  std::string name() const {
    return pid > 0 ? fmt::format("client {} (pid {})", id, pid) : fmt::format("client {}", id);
  }
};

// Why a packet is not one frame; empty when it is.
std::string packet_problem(const std::uint8_t* bytes, std::size_t size) {
  if (size != linux_can::kCanMtu && size != linux_can::kCanFdMtu) {
    return fmt::format("a {}-byte packet", size);
  }
  if (!linux_can::decode(std::span<const std::uint8_t>(bytes, size))) {
    return fmt::format("a {}-byte packet whose length field ({}) is out of range", size,
                       static_cast<unsigned>(bytes[4]));
  }
  return {};
}

// Creates the missing folders of `dir`, each owner-only; with a group, the
// socket's own folder (the last) is opened to that group for search only
// (0710), which is all a client needs to reach the socket in it. Then the
// folder must pass ipc::check_folder, whoever created it.
void ensure_directory(const std::filesystem::path& dir, const ipc::PeerPolicy& policy,
                      spdlog::logger& log) {
  if (dir.empty()) return;
  std::filesystem::path partial;
  for (const auto& part : dir) {
    partial /= part;
    struct stat st {};
    if (::stat(partial.c_str(), &st) == 0) continue;
    if (::mkdir(partial.c_str(), 0700) != 0 && errno != EEXIST) {
      throw_errno(errno, fmt::format("ipc: cannot create the socket folder {}", partial.string()));
    }
    if (partial == dir && policy.group() &&
        (::chown(partial.c_str(), static_cast<uid_t>(-1), *policy.group()) != 0 ||
         ::chmod(partial.c_str(), 0710) != 0)) {
      throw_errno(errno, fmt::format("ipc: cannot give the socket folder {} to the group {}",
                                     partial.string(), policy.group_name()));
    }
  }
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    throw_errno(ENOTDIR,
                fmt::format("ipc: {} is not a folder; set DS402_IPC_DIR to one", dir.string()));
  }
  ipc::check_folder(dir.string(), policy);
  if (policy.group() && !(st.st_gid == *policy.group() && (st.st_mode & 0010) != 0) &&
      (st.st_mode & 0001) == 0) {
    log.warn("ipc: the group {} cannot reach the socket: its folder {} is mode {:04o}, group {}; "
             "`chgrp {} {}` and `chmod g+x {}`",
             policy.group_name(), dir.string(), st.st_mode & 07777, st.st_gid,
             policy.group_name(), dir.string(), dir.string());
  }
}

// The soft RLIMIT_NOFILE raised to hold `clients` connections and the hub's
// own descriptors; never above the hard limit (what is left is logged).
void ensure_descriptors(std::size_t clients, spdlog::logger& log) {
  constexpr rlim_t kOwnDescriptors = 64;  // the hub's, and its host program's
  const rlim_t wanted = static_cast<rlim_t>(clients) + kOwnDescriptors;
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) != 0 || limit.rlim_cur >= wanted) return;
  const rlim_t before = limit.rlim_cur;
  limit.rlim_cur = std::min(wanted, limit.rlim_max);
  if (limit.rlim_cur > before && ::setrlimit(RLIMIT_NOFILE, &limit) == 0) {
    log.info("ipc: raised the open-file limit from {} to {} for up to {} clients", before,
             limit.rlim_cur, clients);
  } else {
    limit.rlim_cur = before;
  }
  if (limit.rlim_cur < wanted) {
    log.warn("ipc: this process may open only {} files (hard limit {}), too few for {} clients: "
             "clients beyond about {} are refused when the descriptors run out; raise `ulimit "
             "-n` or lower the client limit",
             limit.rlim_cur, limit.rlim_max, clients,
             limit.rlim_cur > kOwnDescriptors ? limit.rlim_cur - kOwnDescriptors : 0);
  }
}

// Refusals of one kind: the first of a burst is logged at once, the rest
// summed and logged at most every kDropReportInterval.
struct RefusalLog {
  std::uint64_t total = 0;
  std::uint64_t unreported = 0;
  bool active = false;
  SteadyClock::time_point last_report{};
  SteadyClock::time_point last_refusal{};
};

}  // namespace

struct IpcHub::Impl {
  Options options;
  std::shared_ptr<spdlog::logger> log;
  UniqueFd listen_fd;
  UniqueFd epoll_fd;
  UniqueFd wake_fd;
  dev_t socket_dev = 0;  // identity of the socket file this hub created
  ino_t socket_ino = 0;

  std::atomic<bool> stop_requested{false};
  std::atomic<bool> serving{false};
  std::thread thread;

  // Everything below is the hub thread's, guarded by `mutex` so that stats()
  // sees a consistent picture; the hub holds it for one round of events.
  mutable std::mutex mutex;
  std::vector<std::unique_ptr<Client>> clients;
  int next_id = 1;
  std::uint64_t frames = 0;
  std::uint64_t dropped = 0;
  std::uint64_t bad_packets = 0;
  std::uint64_t connects = 0;
  std::size_t live = 0;  // clients not closed
  bool accept_paused = false;
  SteadyClock::time_point now{};
  ipc::PeerPolicy policy;
  RefusalLog refused_full;
  RefusalLog refused_peers;

  // Scratch space for recvmmsg / sendmmsg, reused every round.
  std::array<std::array<std::uint8_t, ipc::kReadBufferSize>, kBatch> rx_buffers{};
  std::array<iovec, kBatch> rx_iov{};
  std::array<mmsghdr, kBatch> rx_msgs{};
  std::array<iovec, kBatch> tx_iov{};
  std::array<mmsghdr, kBatch> tx_msgs{};

  Impl(Options o, std::shared_ptr<spdlog::logger> logger);
  ~Impl();

  void bind_socket();
  void serve();
  void handle(const epoll_event& event);
  void accept_clients();
  void refuse(UniqueFd fd, ipc::Refusal kind, const std::string& why, RefusalLog& record,
              const std::string& first_line);
  void read_from(Client& c);
  void deliver(const Client& sender, const std::uint8_t* bytes, std::size_t size);
  void drop(Client& c);
  void flush(Client& c);
  void update_events(Client& c);
  void set_listening(bool on);
  void close_client(Client& c, spdlog::level::level_enum level, const std::string& reason);
  void report_drops();
  void report_refusals(RefusalLog& record, std::string_view what);
  int next_timeout_ms() const;
  void reap();
};

IpcHub::Impl::Impl(Options o, std::shared_ptr<spdlog::logger> logger)
    : options(std::move(o)),
      log(logger ? std::move(logger) : std::make_shared<spdlog::logger>("ipc-hub")) {
  if (options.queue_limit == 0 || options.queue_limit > kMaxQueueLimit) {
    throw std::invalid_argument(fmt::format("ipc hub: queue_limit {} is out of range 1..{}",
                                            options.queue_limit, kMaxQueueLimit));
  }
  if (options.max_clients == 0 || options.max_clients > kMaxQueueLimit) {
    throw std::invalid_argument(fmt::format("ipc hub: a client limit of {} is out of range 1..{}",
                                            options.max_clients, kMaxQueueLimit));
  }
  policy = ipc::PeerPolicy::resolve(options.access);
  if (policy.group() && options.mode == 0600) options.mode = 0660;
  ensure_directory(std::filesystem::path(options.socket_path).parent_path(), policy, *log);
  ensure_descriptors(options.max_clients, *log);
  bind_socket();
  try {
    if (::listen(listen_fd.get(), SOMAXCONN) != 0) {
      throw_errno(errno, fmt::format("ipc: cannot listen on {}", options.socket_path));
    }
    epoll_fd = UniqueFd(::epoll_create1(EPOLL_CLOEXEC));
    wake_fd = UniqueFd(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    if (epoll_fd.get() < 0 || wake_fd.get() < 0) throw_errno(errno, "ipc hub: epoll/eventfd");
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.ptr = &listen_fd;
    if (::epoll_ctl(epoll_fd.get(), EPOLL_CTL_ADD, listen_fd.get(), &ev) != 0) {
      throw_errno(errno, "ipc hub: epoll_ctl");
    }
    ev.data.ptr = &wake_fd;
    if (::epoll_ctl(epoll_fd.get(), EPOLL_CTL_ADD, wake_fd.get(), &ev) != 0) {
      throw_errno(errno, "ipc hub: epoll_ctl");
    }
  } catch (...) {
    ::unlink(options.socket_path.c_str());
    throw;
  }
  log->info("ipc: hub serving {} ({}) for {}, up to {} clients, queue of {} frames per client",
            options.socket_path, ipc::uri_of(options.socket_path), policy.describe(),
            options.max_clients, options.queue_limit);
}

void IpcHub::Impl::bind_socket() {
  const std::string& path = options.socket_path;
  const sockaddr_un address = ipc::socket_address(path);
  listen_fd = UniqueFd(::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (listen_fd.get() < 0) throw_errno(errno, "ipc hub: cannot create a socket");
  const auto* sa = reinterpret_cast<const sockaddr*>(&address);
  const socklen_t len = ipc::address_length(address);

  // At most one stale file to replace; a second EADDRINUSE means another hub
  // bound the path in between.
  for (int attempt = 0;; ++attempt) {
    if (::bind(listen_fd.get(), sa, len) == 0) break;
    if (errno != EADDRINUSE) throw_errno(errno, fmt::format("ipc: cannot bind {}", path));
    struct stat st {};
    if (::lstat(path.c_str(), &st) == 0 && !S_ISSOCK(st.st_mode)) {
      throw_errno(EEXIST, fmt::format("ipc: {} exists and is not a socket; remove it or choose "
                                      "another ipc: name",
                                      path));
    }
    const int probed = ipc::probe(path);
    if (probed == 0) {
      throw std::system_error(
          std::make_error_code(std::errc::address_in_use),
          fmt::format("ipc: a hub already serves {}: connect to it as a client ({}), or stop it, "
                      "or choose another ipc: name",
                      path, ipc::uri_of(path)));
    }
    if (attempt > 0) throw_errno(EADDRINUSE, fmt::format("ipc: cannot bind {}", path));
    if (probed == ECONNREFUSED) {
      if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
        throw_errno(errno, fmt::format("ipc: cannot remove the stale socket file {}", path));
      }
      log->info("ipc: replaced the stale socket file {} (its hub is no longer running)", path);
    } else if (probed != ENOENT) {
      throw_errno(probed, fmt::format("ipc: cannot bind {}", path));
    }
  }

  // The permissions are set before listen(): until then every connect is
  // refused, so no one gets in through the umask's wider mode.
  struct stat st {};
  if ((policy.group() && ::chown(path.c_str(), static_cast<uid_t>(-1), *policy.group()) != 0) ||
      ::chmod(path.c_str(), static_cast<mode_t>(options.mode)) != 0 ||
      ::stat(path.c_str(), &st) != 0) {
    const int error = errno;
    ::unlink(path.c_str());
    throw_errno(error, fmt::format("ipc: cannot set the permissions of {}", path));
  }
  socket_dev = st.st_dev;
  socket_ino = st.st_ino;
}

IpcHub::Impl::~Impl() {
  // Remove the socket file only if it is still ours: a hub that replaced it
  // after we stopped answering must keep its own.
  struct stat st {};
  if (::lstat(options.socket_path.c_str(), &st) == 0 && st.st_dev == socket_dev &&
      st.st_ino == socket_ino) {
    ::unlink(options.socket_path.c_str());
  }
  std::lock_guard lock(mutex);
  for (auto& c : clients) c->fd.reset();
}

void IpcHub::Impl::serve() {
  std::array<epoll_event, kMaxEvents> events{};
  // Busy polling (Options::busy_poll): until this time the hub looks for
  // packets without sleeping. A frame's answer usually comes within tens of
  // microseconds (an SDO server's response, a client's next request); caught
  // here, it is forwarded without the hub's thread being woken, which on a
  // VM costs more than the forwarding itself.
  SteadyClock::time_point poll_until{};
  while (!stop_requested.load(std::memory_order_acquire)) {
    const bool polling = SteadyClock::now() < poll_until;
    int timeout = 0;
    if (!polling) {
      std::lock_guard lock(mutex);
      timeout = next_timeout_ms();
    }
    const int n = ::epoll_wait(epoll_fd.get(), events.data(), kMaxEvents, timeout);
    if (n < 0) {
      if (errno == EINTR) continue;
      log->error("ipc: hub stops: epoll_wait failed: {}", errno_text(errno));
      return;
    }
    if (n == 0 && polling) {
      // Nothing yet: let a thread that has work (the one whose answer this
      // waits for, on a machine with few cores) run first, then look again.
      ::sched_yield();
      continue;
    }
    std::lock_guard lock(mutex);
    now = SteadyClock::now();
    const std::uint64_t frames_before = frames;
    for (int i = 0; i < n; ++i) handle(events[static_cast<std::size_t>(i)]);
    if (frames != frames_before && options.busy_poll.count() > 0) poll_until = now + options.busy_poll;
    // Writing after every read of the round lets each sendmmsg carry what the
    // whole round queued for that client.
    for (auto& c : clients) {
      if (!c->closed && !c->blocked && !c->queue.empty()) flush(*c);
      if (!c->closed) update_events(*c);
    }
    report_drops();
    report_refusals(refused_full, "the hub is full");
    report_refusals(refused_peers, "their user may not use this bus");
    reap();
  }
}

void IpcHub::Impl::handle(const epoll_event& event) {
  if (event.data.ptr == &listen_fd) {
    accept_clients();
    return;
  }
  if (event.data.ptr == &wake_fd) {
    std::uint64_t value = 0;
    [[maybe_unused]] const auto ignored = ::read(wake_fd.get(), &value, sizeof value);
    return;
  }
  auto& c = *static_cast<Client*>(event.data.ptr);
  if (c.closed) return;
  // A hang-up or an error is read like data: packets the client wrote before
  // it left come first, then the end of the stream (read_from closes it).
  if ((event.events & (EPOLLIN | EPOLLERR | EPOLLHUP | EPOLLRDHUP)) != 0) read_from(c);
  if (!c.closed && (event.events & EPOLLOUT) != 0) c.blocked = false;
}

void IpcHub::Impl::accept_clients() {
  // At most kAcceptsPerRound: the listening socket is level-triggered, so the
  // rest come next round, after this round's frames have been forwarded.
  for (std::size_t accepted = 0; accepted < kAcceptsPerRound; ++accepted) {
    UniqueFd fd(::accept4(listen_fd.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC));
    if (fd.get() < 0) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;
      // Out of descriptors or memory: stop accepting until a client leaves,
      // rather than spin on a listening socket that stays readable.
      log->warn("ipc: hub cannot accept a new client on {}: {}; accepting again when one leaves",
                options.socket_path, errno_text(errno));
      set_listening(false);
      return;
    }
    const auto cred = ipc::peer_credentials(fd.get());
    if (!cred || !policy.allows(cred->uid, cred->gid)) {
      const std::string who = cred ? fmt::format("{} (pid {})", ipc::describe_uid(cred->uid),
                                                 cred->pid)
                                   : std::string("a process the kernel gave no credentials for");
      refuse(std::move(fd), ipc::Refusal::Peer,
             fmt::format("the hub at {} serves only {}, and this client runs as {}; run it as "
                         "that user, or share the bus with a group: ipc:NAME?group=GROUP on "
                         "the hub and its clients",
                         options.socket_path, policy.describe(),
                         cred ? ipc::describe_uid(cred->uid) : std::string("an unknown user")),
             refused_peers,
             fmt::format("ipc: refused a client run by {}: the hub serves only {} (share the bus "
                         "with a group: ipc:NAME?group=GROUP)",
                         who, policy.describe()));
      continue;
    }
    if (live >= options.max_clients) {
      refuse(std::move(fd), ipc::Refusal::Full,
             fmt::format("the hub at {} serves its limit of {} clients; raise it "
                         "(`ds402-can hub --max-clients N`, `ds402-drive-emulator "
                         "--hub-max-clients N`) or close clients you do not need",
                         options.socket_path, options.max_clients),
             refused_full,
             fmt::format("ipc: the hub is full ({} clients): refusing new connections; raise "
                         "the limit with `ds402-can hub --max-clients N` or "
                         "`ds402-drive-emulator --hub-max-clients N`",
                         options.max_clients));
      continue;
    }
    const int size = kClientSendBuffer;
    ::setsockopt(fd.get(), SOL_SOCKET, SO_SNDBUF, &size, sizeof size);

    auto c = std::make_unique<Client>();
    c->id = next_id++;
    c->pid = cred->pid;
    epoll_event ev{};
    ev.events = EPOLLIN | EPOLLRDHUP;
    ev.data.ptr = c.get();
    if (::epoll_ctl(epoll_fd.get(), EPOLL_CTL_ADD, fd.get(), &ev) != 0) {
      log->warn("ipc: hub cannot watch a new client: {}", errno_text(errno));
      continue;
    }
    c->fd = std::move(fd);
    ++connects;
    ++live;
    log->info("ipc: {} connected", c->name());
    clients.push_back(std::move(c));
  }
}

void IpcHub::Impl::refuse(UniqueFd fd, ipc::Refusal kind, const std::string& why,
                          RefusalLog& record, const std::string& first_line) {
  // The reason, as one packet a frame-only client discards for its size, then
  // the hang-up (the UniqueFd closes). A client already gone gets nothing.
  const std::string packet = ipc::refusal_packet(kind, why);
  [[maybe_unused]] const auto sent =
      ::send(fd.get(), packet.data(), packet.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
  ++record.total;
  // A burst is refusals less than a report interval apart; a new one starts
  // with a line of its own.
  if (record.active && now - record.last_refusal < kDropReportInterval) {
    ++record.unreported;
  } else {
    record.active = true;
    record.unreported = 0;
    record.last_report = now;
    log->warn("{}", first_line);
  }
  record.last_refusal = now;
}

void IpcHub::Impl::report_refusals(RefusalLog& record, std::string_view what) {
  if (!record.active || now - record.last_report < kDropReportInterval) return;
  if (record.unreported > 0) {
    log->warn("ipc: refused {} more connections in the last {} s ({}; {} in all)",
              record.unreported,
              std::chrono::duration_cast<std::chrono::seconds>(now - record.last_report).count(),
              what, record.total);
  }
  record.unreported = 0;
  record.last_report = now;
  if (now - record.last_refusal >= kDropReportInterval) record.active = false;  // the burst is over
}

void IpcHub::Impl::read_from(Client& c) {
  for (std::size_t i = 0; i < kBatch; ++i) {
    rx_iov[i] = {rx_buffers[i].data(), rx_buffers[i].size()};
    rx_msgs[i] = {};
    rx_msgs[i].msg_hdr.msg_iov = &rx_iov[i];
    rx_msgs[i].msg_hdr.msg_iovlen = 1;
  }
  int n;
  for (;;) {
    // MSG_TRUNC: an oversized packet reports its real length.
    n = ::recvmmsg(c.fd.get(), rx_msgs.data(), kBatch, MSG_DONTWAIT | MSG_TRUNC, nullptr);
    // ECONNRESET: the client left with frames of ours unread. The kernel reports
    // that once, before the packets it wrote that are still queued here; read
    // on, they are part of the bus, and the end of the stream follows them.
    if (n < 0 && (errno == EINTR || errno == ECONNRESET)) continue;
    break;
  }
  if (n < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK) return;
    close_client(c, spdlog::level::warn, fmt::format("read failed: {}", errno_text(errno)));
    return;
  }
  for (std::size_t i = 0; i < static_cast<std::size_t>(n); ++i) {
    const std::uint8_t* bytes = rx_buffers[i].data();
    const std::size_t size = rx_msgs[i].msg_len;
    if (size == 0) {
      // End of stream, or an empty packet from a client that is still there.
      pollfd p{c.fd.get(), POLLRDHUP, 0};
      if (::poll(&p, 1, 0) > 0 && (p.revents & (POLLRDHUP | POLLHUP)) != 0) {
        close_client(c, spdlog::level::info, {});
        return;
      }
    }
    if (const std::string problem = packet_problem(bytes, size); !problem.empty()) {
      ++bad_packets;
      close_client(c, spdlog::level::warn,
                   fmt::format("it wrote {}, and an ipc: packet is exactly one struct can_frame "
                               "({} bytes) or struct canfd_frame ({} bytes)",
                               problem, linux_can::kCanMtu, linux_can::kCanFdMtu));
      return;
    }
    ++c.frames_in;
    ++frames;
    deliver(c, bytes, size);
  }
}

void IpcHub::Impl::deliver(const Client& sender, const std::uint8_t* bytes, std::size_t size) {
  for (auto& up : clients) {
    Client& r = *up;
    if (&r == &sender || r.closed || r.hung_up) continue;
    if (r.queue.size() >= options.queue_limit) {
      drop(r);
      continue;
    }
    Slot& slot = r.queue.emplace_back();
    std::memcpy(slot.bytes.data(), bytes, size);
    slot.size = static_cast<std::uint8_t>(size);
  }
}

void IpcHub::Impl::drop(Client& c) {
  ++c.dropped;
  ++dropped;
  if (c.dropping) {
    ++c.unreported;
    return;
  }
  c.dropping = true;
  c.last_report = now;
  log->warn(
      "ipc: {} is not reading fast enough: its queue of {} frames is full, dropping frames "
      "for it (the other clients are not affected)",
      c.name(), options.queue_limit);
}

void IpcHub::Impl::flush(Client& c) {
  while (!c.queue.empty()) {
    const std::size_t n = std::min(c.queue.size(), kBatch);
    for (std::size_t i = 0; i < n; ++i) {
      Slot& slot = c.queue[i];
      tx_iov[i] = {slot.bytes.data(), slot.size};
      tx_msgs[i] = {};
      tx_msgs[i].msg_hdr.msg_iov = &tx_iov[i];
      tx_msgs[i].msg_hdr.msg_iovlen = 1;
    }
    const int sent = ::sendmmsg(c.fd.get(), tx_msgs.data(), static_cast<unsigned>(n),
                                MSG_DONTWAIT | MSG_NOSIGNAL);
    if (sent < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS) {
        c.blocked = true;
        return;
      }
      const int error = errno;
      if (error == EPIPE || error == ECONNRESET) {
        // The client has left. Closing it now would throw away what it wrote
        // before it went that is still unread here: those frames are part of
        // the bus. Stop writing to it and read on to the end of its stream.
        c.hung_up = true;
        c.blocked = false;
        c.queue.clear();
        return;
      }
      close_client(c, spdlog::level::warn, fmt::format("write failed: {}", errno_text(error)));
      return;
    }
    const auto done = static_cast<std::size_t>(sent);
    c.queue.erase(c.queue.begin(), c.queue.begin() + static_cast<std::ptrdiff_t>(done));
    c.frames_out += done;
    if (done < n) {  // the socket filled up part way
      c.blocked = true;
      return;
    }
  }
  if (c.dropping) {
    log->info("ipc: {} has caught up; it lost {} frames in all", c.name(), c.dropped);
    c.dropping = false;
    c.unreported = 0;
  }
}

void IpcHub::Impl::update_events(Client& c) {
  if (c.blocked == c.out_armed) return;
  epoll_event ev{};
  ev.events = EPOLLIN | EPOLLRDHUP | (c.blocked ? EPOLLOUT : 0u);
  ev.data.ptr = &c;
  if (::epoll_ctl(epoll_fd.get(), EPOLL_CTL_MOD, c.fd.get(), &ev) == 0) c.out_armed = c.blocked;
}

void IpcHub::Impl::set_listening(bool on) {
  epoll_event ev{};
  ev.events = on ? EPOLLIN : 0u;
  ev.data.ptr = &listen_fd;
  ::epoll_ctl(epoll_fd.get(), EPOLL_CTL_MOD, listen_fd.get(), &ev);
  accept_paused = !on;
}

void IpcHub::Impl::close_client(Client& c, spdlog::level::level_enum level,
                                const std::string& reason) {
  ::epoll_ctl(epoll_fd.get(), EPOLL_CTL_DEL, c.fd.get(), nullptr);
  c.fd.reset();
  c.closed = true;
  --live;
  log->log(level, "ipc: {} disconnected{}{} (frames written {}, received {}, lost {})", c.name(),
           reason.empty() ? "" : ": ", reason, c.frames_in, c.frames_out, c.dropped);
  if (accept_paused) set_listening(true);
}

void IpcHub::Impl::report_drops() {
  for (auto& c : clients) {
    if (c->closed || c->unreported == 0 || now - c->last_report < kDropReportInterval) continue;
    log->warn("ipc: {} dropped {} more frames ({} in all); it is still not reading fast enough",
              c->name(), c->unreported, c->dropped);
    c->unreported = 0;
    c->last_report = now;
  }
}

int IpcHub::Impl::next_timeout_ms() const {
  int timeout = -1;
  for (const auto& c : clients) {
    if (c->closed || c->unreported == 0) continue;
    const auto due = c->last_report + kDropReportInterval - SteadyClock::now();
    const auto ms =
        std::max<std::int64_t>(0, std::chrono::ceil<std::chrono::milliseconds>(due).count());
    const int t = static_cast<int>(std::min<std::int64_t>(ms, 60'000));
    timeout = timeout < 0 ? t : std::min(timeout, t);
  }
  for (const RefusalLog* record : {&refused_full, &refused_peers}) {
    if (!record->active) continue;
    const auto due = record->last_report + kDropReportInterval - SteadyClock::now();
    const auto ms =
        std::max<std::int64_t>(0, std::chrono::ceil<std::chrono::milliseconds>(due).count());
    const int t = static_cast<int>(std::min<std::int64_t>(ms, 60'000));
    timeout = timeout < 0 ? t : std::min(timeout, t);
  }
  return timeout;
}

void IpcHub::Impl::reap() {
  std::erase_if(clients, [](const std::unique_ptr<Client>& c) { return c->closed; });
}

// ---------------------------------------------------------------------------

IpcHub::IpcHub(Options options, std::shared_ptr<spdlog::logger> logger)
    : impl_(std::make_unique<Impl>(std::move(options), std::move(logger))) {}

IpcHub::~IpcHub() {
  stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

void IpcHub::run() {
  if (impl_->serving.exchange(true)) throw std::logic_error("ipc hub: already serving");
  impl_->serve();
  impl_->serving.store(false);
}

void IpcHub::start() {
  if (impl_->serving.exchange(true)) throw std::logic_error("ipc hub: already serving");
  impl_->thread = std::thread([impl = impl_.get()] {
    try {
      impl->serve();
    } catch (const std::exception& e) {
      impl->log->error("ipc: hub stops: {}", e.what());
    }
    impl->serving.store(false);
  });
}

void IpcHub::stop() noexcept {
  impl_->stop_requested.store(true, std::memory_order_release);
  const std::uint64_t one = 1;
  [[maybe_unused]] const auto ignored = ::write(impl_->wake_fd.get(), &one, sizeof one);
}

IpcHubStats IpcHub::stats() const {
  std::lock_guard lock(impl_->mutex);
  IpcHubStats s;
  s.frames = impl_->frames;
  s.dropped = impl_->dropped;
  s.bad_packets = impl_->bad_packets;
  s.connects = impl_->connects;
  s.refused_full = impl_->refused_full.total;
  s.refused_peers = impl_->refused_peers.total;
  for (const auto& c : impl_->clients) {
    if (c->closed || c->hung_up) continue;
    s.clients.push_back({c->id, c->pid, c->frames_in, c->frames_out, c->dropped, c->queue.size()});
  }
  return s;
}

const std::string& IpcHub::socket_path() const {
  return impl_->options.socket_path;
}

bool IpcHub::is_serving(const std::string& socket_path) {
  return ipc::probe(socket_path) == 0;
}

std::unique_ptr<IpcHub> IpcHub::serve_if_absent(Options options,
                                                std::shared_ptr<spdlog::logger> logger) {
  if (is_serving(options.socket_path)) return nullptr;
  std::unique_ptr<IpcHub> hub;
  try {
    hub = std::make_unique<IpcHub>(std::move(options), std::move(logger));
  } catch (const std::system_error& e) {
    // Another process won the race to bind the path: it serves, we need not.
    if (e.code() == std::errc::address_in_use) return nullptr;
    throw;
  }
  hub->start();
  return hub;
}

}  // namespace canopen
