// The ipc: userspace bus (docs/ARCHITECTURE.md "How a frame travels", README "Bus URIs"): the hub runs on its
// own thread, the clients on the test's. Nothing sleeps: every wait is a poll()
// on a client's descriptor with a bounded timeout, and "the hub has seen X" is
// established by a frame that went through the hub after X.

#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <system_error>
#include <vector>

#include <catch2/catch.hpp>
#include <linux/can.h>
#include <linux/can/error.h>

#include "canopen/bus.hpp"
#include "canopen/ipc_bus.hpp"
#include "canopen/ipc_hub.hpp"
#include "canopen/linux_can.hpp"
#include "support/ipc_test_support.hpp"
#include "support/test_sink.hpp"

using namespace canopen;

namespace {

using test_support::receive_one;
using test_support::ScopedEnv;
using test_support::TempDir;
using test_support::wait_for;

IpcHub::Options hub_options(const std::string& path, std::size_t queue_limit = 4096) {
  IpcHub::Options o;
  o.socket_path = path;
  o.queue_limit = queue_limit;
  return o;
}

std::vector<Frame> receive_n(IpcBus& bus, std::size_t n) {
  std::vector<Frame> frames;
  while (frames.size() < n) {
    auto rx = receive_one(bus);
    if (!rx) break;
    frames.push_back(rx->frame);
  }
  return frames;
}

// Sends, waiting for room while the hub catches up.
std::error_code send_waiting(IpcBus& bus, const Frame& frame) {
  for (;;) {
    const auto ec = bus.send(frame);
    if (ec != BusErrc::TxQueueFull || !wait_for(bus.fd(), POLLOUT)) return ec;
  }
}

// Proves every client in `clients` has been accepted by the hub: the last one
// sends a frame, and each other receives it (the hub delivers only to the
// clients it has accepted, and reads only from one it has accepted). The
// others' queues must be empty.
constexpr std::uint32_t kHelloId = 0x1ABCDEF0;
void settle(const std::vector<IpcBus*>& clients) {
  Frame hello = Frame::make(kHelloId, {0x4E, 0x4C});
  REQUIRE_FALSE(send_waiting(*clients.back(), hello));
  for (std::size_t i = 0; i + 1 < clients.size(); ++i) {
    auto rx = receive_one(*clients[i]);
    REQUIRE(rx);
    REQUIRE(rx->frame == hello);
  }
}

// A frame that says who sent it and its number.
Frame numbered(std::uint8_t sender, std::uint32_t n) {
  return Frame::make(0x180u + sender, {sender, static_cast<std::uint8_t>(n),
                                      static_cast<std::uint8_t>(n >> 8),
                                      static_cast<std::uint8_t>(n >> 16)});
}
std::uint32_t number_of(const Frame& f) {
  return std::uint32_t{f.data[1]} | (std::uint32_t{f.data[2]} << 8) |
         (std::uint32_t{f.data[3]} << 16);
}

// A raw client speaking the wire format directly, to write what IpcBus never would.
int raw_connect(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
  REQUIRE(fd >= 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strncpy(address.sun_path, path.c_str(), sizeof address.sun_path - 1);
  REQUIRE(::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0);
  return fd;
}

// Waits until the hub hangs up on `fd`: recv() gives 0.
bool hung_up(int fd) {
  std::array<std::uint8_t, 128> buffer{};
  for (;;) {
    if (!wait_for(fd, POLLIN)) return false;
    const ssize_t n = ::recv(fd, buffer.data(), buffer.size(), MSG_DONTWAIT);
    if (n == 0) return true;
    if (n < 0 && errno != EAGAIN && errno != EINTR) return errno == ECONNRESET;
  }
}

}  // namespace

TEST_CASE("ipc: every client sees the same sequence, never its own frames", "[ipc]") {
  TempDir dir;
  const std::string path = dir / "bus.sock";
  auto [logger, sink] = test_support::capturing_logger();
  IpcHub hub(hub_options(path), logger);
  hub.start();

  constexpr std::size_t kClients = 4;
  std::vector<std::unique_ptr<IpcBus>> clients;
  std::vector<IpcBus*> all;
  for (std::size_t i = 0; i < kClients; ++i) {
    clients.push_back(IpcBus::connect(path));
    all.push_back(clients.back().get());
  }
  settle(all);

  // The senders interleave in a seeded random order, so the hub reads from
  // several sockets in each round.
  const std::uint32_t seed = 402;
  INFO("seed " << seed);
  std::mt19937 rng(seed);
  constexpr std::uint32_t kFrames = 600;
  std::array<std::size_t, kClients> sent_by{};
  for (std::uint32_t n = 0; n < kFrames; ++n) {
    const auto sender = static_cast<std::uint8_t>(rng() % kClients);
    REQUIRE_FALSE(send_waiting(*clients[sender], numbered(sender, n)));
    ++sent_by[sender];
  }

  std::array<std::vector<Frame>, kClients> seen;
  for (std::size_t i = 0; i < kClients; ++i) {
    const std::size_t expected = kFrames - sent_by[i];
    if (i % 2 == 0) {
      seen[i] = receive_n(*clients[i], expected);
    } else {
      // Half the clients read in batches: the same frames, the same order.
      std::array<RxFrame, 7> batch;
      while (seen[i].size() < expected) {
        const std::size_t got = clients[i]->receive_many(batch);
        for (std::size_t k = 0; k < got; ++k) seen[i].push_back(batch[k].frame);
        if (got == 0 && !wait_for(clients[i]->fd(), POLLIN)) break;
      }
    }
    REQUIRE(seen[i].size() == expected);
    CHECK(clients[i]->counters().rx_frames == expected + (i + 1 < kClients ? 1 : 0));
  }

  for (std::size_t i = 0; i < kClients; ++i) {
    INFO("client " << i);
    std::map<std::uint8_t, std::uint32_t> next_from;  // each sender's frames arrive in its order
    for (const Frame& f : seen[i]) {
      CHECK(f.data[0] != i);  // no echo
      CHECK(number_of(f) >= next_from[f.data[0]]);
      next_from[f.data[0]] = number_of(f) + 1;
    }
  }
  // One global order: what two clients both received, they received in the same order.
  for (std::size_t a = 0; a < kClients; ++a) {
    for (std::size_t b = a + 1; b < kClients; ++b) {
      INFO("clients " << a << " and " << b);
      std::vector<std::uint32_t> common_a;
      std::vector<std::uint32_t> common_b;
      for (const Frame& f : seen[a]) {
        if (f.data[0] != b) common_a.push_back(number_of(f));
      }
      for (const Frame& f : seen[b]) {
        if (f.data[0] != a) common_b.push_back(number_of(f));
      }
      CHECK(common_a.size() == kFrames - sent_by[a] - sent_by[b]);
      CHECK(common_a == common_b);
    }
  }

  // Receive timestamps are CLOCK_REALTIME since the Unix epoch, as candump prints.
  const auto before = std::chrono::system_clock::now().time_since_epoch();
  REQUIRE_FALSE(send_waiting(*clients[1], numbered(1, kFrames)));
  auto rx = receive_one(*clients[0]);
  REQUIRE(rx);
  CHECK(rx->timestamp >= before);
  CHECK(rx->timestamp <= std::chrono::system_clock::now().time_since_epoch());

  const auto stats = hub.stats();
  CHECK(stats.frames == kFrames + 2);  // with the settle hello and the last one
  CHECK(stats.dropped == 0);
  CHECK(stats.connects == kClients);
  REQUIRE(stats.clients.size() == kClients);
  for (std::size_t i = 0; i < kClients; ++i) CHECK(stats.clients[i].dropped == 0);
}

TEST_CASE("ipc: classic, remote, extended and FD frames pass through unchanged", "[ipc]") {
  TempDir dir;
  const std::string path = dir / "fd.sock";
  IpcHub hub(hub_options(path), test_support::null_logger());
  hub.start();
  auto a = IpcBus::connect(path);
  auto b = IpcBus::connect(path);
  settle({b.get(), a.get()});
  CHECK(a->fd_capable());

  std::vector<Frame> frames;
  frames.push_back(Frame::make(0x601, {0x40, 0x00, 0x10, 0x00}));
  frames.push_back(Frame::make(0x1FFFFFFF, {1, 2, 3, 4, 5, 6, 7, 8}));
  Frame remote;
  remote.id = 0x705;
  remote.len = 1;
  remote.set(FrameFlag::Remote);
  frames.push_back(remote);
  std::array<std::uint8_t, 64> sixty_four{};
  for (std::size_t i = 0; i < sixty_four.size(); ++i) {
    sixty_four[i] = static_cast<std::uint8_t>(i * 3 + 1);
  }
  Frame fd64 = Frame::make(0x123, sixty_four);
  fd64.set(FrameFlag::BitRateSwitch);
  frames.push_back(fd64);
  Frame fd12 = Frame::make(0x0ABCDE, std::span<const std::uint8_t>(sixty_four.data(), 12));
  fd12.set(FrameFlag::ErrorStateIndicator);
  frames.push_back(fd12);
  Frame fd_short = Frame::make(0x7E5, {9, 8});
  fd_short.set(FrameFlag::Fd);
  frames.push_back(fd_short);

  for (const auto& f : frames) {
    REQUIRE(f.valid());
    REQUIRE_FALSE(send_waiting(*a, f));
  }
  const auto got = receive_n(*b, frames.size());
  REQUIRE(got.size() == frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    INFO("frame " << i);
    CHECK(got[i] == frames[i]);
  }
  CHECK(a->counters().tx_frames == frames.size() + 1);

  SECTION("error frames are delivered only to a client that asked for them") {
    Frame error;
    error.id = CAN_ERR_BUSOFF;
    error.len = 8;
    error.set(FrameFlag::Error);
    REQUIRE_FALSE(send_waiting(*a, error));
    REQUIRE_FALSE(send_waiting(*a, frames[0]));
    auto rx = receive_one(*b);  // the error frame is skipped
    REQUIRE(rx);
    CHECK(rx->frame == frames[0]);
    CHECK(b->counters().error_frames == 1);

    REQUIRE_FALSE(b->set_error_frames(true));
    REQUIRE_FALSE(send_waiting(*a, error));
    rx = receive_one(*b);
    REQUIRE(rx);
    CHECK(rx->frame == error);
  }
}

TEST_CASE("ipc: filters, refused frames and the interface name", "[ipc]") {
  TempDir dir;
  const std::string path = dir / "ds402.sock";
  IpcHub hub(hub_options(path), test_support::null_logger());
  hub.start();
  auto a = IpcBus::connect(path);
  auto b = IpcBus::connect(path);
  settle({b.get(), a.get()});
  CHECK(a->interface_name() == "ipcds402");

  Frame bad;
  bad.id = 0x800;  // 12 bits in a standard identifier
  CHECK(a->send(bad) == BusErrc::InvalidFrame);
  CHECK(a->counters().tx_frames == 1);  // just the settle hello

  // TPDO1 of any node: COB-ID 0x180..0x1FF.
  const std::array<Filter, 1> tpdo1{Filter{0x180, 0x780}};
  REQUIRE_FALSE(b->set_filters(tpdo1));
  for (std::uint32_t id : {0x181u, 0x701u, 0x1FFu, 0x581u, 0x185u}) {
    REQUIRE_FALSE(send_waiting(*a, Frame::make(id, {0x00})));
  }
  const auto got = receive_n(*b, 3);
  REQUIRE(got.size() == 3);
  CHECK(got[0].id == 0x181);
  CHECK(got[1].id == 0x1FF);
  CHECK(got[2].id == 0x185);
  CHECK(b->counters().rx_filtered == 2);
}

TEST_CASE("ipc: a reader that stops reading stalls no one, and its drops are counted and logged",
          "[ipc]") {
  TempDir dir;
  const std::string path = dir / "slow.sock";
  auto [logger, sink] = test_support::capturing_logger();
  constexpr std::size_t kQueue = 32;
  IpcHub hub(hub_options(path, kQueue), logger);
  hub.start();
  auto sender = IpcBus::connect(path);
  auto fast = IpcBus::connect(path);
  auto slow = IpcBus::connect(path);
  settle({fast.get(), slow.get(), sender.get()});  // from here on `slow` reads nothing

  // Lockstep: the fast reader must get each frame before the next is sent, so
  // it never needs a queue, while the slow one's kernel buffer and hub queue
  // fill up. More frames than both can hold.
  constexpr std::uint32_t kFrames = 6000;
  for (std::uint32_t n = 0; n < kFrames; ++n) {
    REQUIRE_FALSE(send_waiting(*sender, numbered(0, n)));
    auto rx = receive_one(*fast);
    REQUIRE(rx);
    REQUIRE(number_of(rx->frame) == n);
  }

  auto stats = hub.stats();
  REQUIRE(stats.clients.size() == 3);
  const IpcHubClientStats slow_stats = stats.clients[2];  // a copy: `stats` is reassigned below
  REQUIRE(slow_stats.dropped > 0);
  CHECK(slow_stats.queued == kQueue);
  CHECK(stats.clients[1].dropped == 0);
  CHECK(stats.dropped == slow_stats.dropped);
  CHECK(sink->contains("is not reading fast enough", spdlog::level::warn));

  // The queue was full from the first drop on, so what the slow reader gets is
  // exactly the frames before it: a prefix of the bus order.
  const auto kept = kFrames - slow_stats.dropped;
  const auto got = receive_n(*slow, kept);
  REQUIRE(got.size() == kept);
  for (std::uint32_t n = 0; n < kept; ++n) REQUIRE(number_of(got[n]) == n);

  // Caught up, it receives again.
  REQUIRE_FALSE(send_waiting(*sender, numbered(0, kFrames)));
  auto rx = receive_one(*slow);
  REQUIRE(rx);
  CHECK(number_of(rx->frame) == kFrames);
  CHECK(receive_one(*fast));
  stats = hub.stats();
  CHECK(stats.clients[2].queued == 0);
  CHECK(stats.clients[2].dropped == slow_stats.dropped);
  CHECK(sink->contains("has caught up"));
}

TEST_CASE("ipc: a client that leaves is removed, and a new one joins", "[ipc]") {
  TempDir dir;
  const std::string path = dir / "join.sock";
  auto [logger, sink] = test_support::capturing_logger();
  IpcHub hub(hub_options(path), logger);
  hub.start();
  auto a = IpcBus::connect(path);
  auto b = IpcBus::connect(path);
  auto c = IpcBus::connect(path);
  settle({b.get(), c.get(), a.get()});

  // b leaves with a frame unread (the kernel resets the hub's side of such a
  // connection): an ordinary departure, not a warning.
  REQUIRE_FALSE(send_waiting(*a, numbered(0, 0)));
  REQUIRE(receive_one(*c));
  b.reset();
  // A frame sent after b hung up goes through the hub in a round that also
  // sees the hang-up (or after it), so stats() no longer lists b.
  REQUIRE_FALSE(send_waiting(*a, numbered(0, 1)));
  auto rx = receive_one(*c);
  REQUIRE(rx);
  CHECK(number_of(rx->frame) == 1);
  auto stats = hub.stats();
  CHECK(stats.clients.size() == 2);
  CHECK(stats.connects == 3);
  CHECK(sink->contains("disconnected (frames written 0, received 2, lost 0)"));
  CHECK_FALSE(sink->contains("disconnected", spdlog::level::warn));

  b = IpcBus::connect(path);
  settle({a.get(), c.get(), b.get()});
  REQUIRE_FALSE(send_waiting(*a, numbered(0, 2)));
  for (IpcBus* bus : {b.get(), c.get()}) {
    rx = receive_one(*bus);
    REQUIRE(rx);
    CHECK(number_of(rx->frame) == 2);
  }
  stats = hub.stats();
  CHECK(stats.clients.size() == 3);
  CHECK(stats.connects == 4);
}

TEST_CASE("ipc: the last frames of a client that exits with frames unread are delivered",
          "[ipc]") {
  TempDir dir;
  const std::string path = dir / "last.sock";
  auto [logger, sink] = test_support::capturing_logger();
  IpcHub hub(hub_options(path), logger);
  hub.start();
  auto a = IpcBus::connect(path);
  auto leaving = IpcBus::connect(path);
  settle({leaving.get(), a.get()});

  // `leaving` exits with a's frames unread, so the kernel resets the hub's side
  // of it (ECONNRESET comes before the packets still queued there). It writes
  // more than its socket holds, so some are still queued when it closes: they
  // must reach the bus all the same, in order.
  for (std::uint32_t n = 0; n < 3; ++n) REQUIRE_FALSE(send_waiting(*a, numbered(0, n)));
  REQUIRE(receive_one(*leaving));  // a's frames have reached it
  constexpr std::uint32_t kFrames = 2000;
  for (std::uint32_t n = 0; n < kFrames; ++n) {
    REQUIRE_FALSE(send_waiting(*leaving, numbered(1, n)));
  }
  leaving.reset();
  // A frame for `leaving` after it left: the hub's write to it fails (EPIPE)
  // while its last frames may still be unread there; the hub then stops
  // writing to it and reads on (it used to close it and lose them: one run in
  // twenty under load).
  REQUIRE_FALSE(send_waiting(*a, numbered(0, 3)));
  const auto got = receive_n(*a, kFrames);
  REQUIRE(got.size() == kFrames);
  for (std::uint32_t n = 0; n < kFrames; ++n) REQUIRE(number_of(got[n]) == n);
  CHECK_FALSE(sink->contains("disconnected", spdlog::level::warn));
}

TEST_CASE("ipc: a client reads what the hub sent before it went away, then Disconnected",
          "[ipc]") {
  TempDir dir;
  const std::string path = dir / "fake.sock";
  // A stand-in hub that writes frames and leaves without reading the client's.
  const int listener = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strncpy(address.sun_path, path.c_str(), sizeof address.sun_path - 1);
  REQUIRE(::bind(listener, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0);
  REQUIRE(::listen(listener, 4) == 0);
  auto client = IpcBus::connect(path);
  const int hub_side = ::accept(listener, nullptr, nullptr);
  REQUIRE(hub_side >= 0);

  REQUIRE_FALSE(client->send(numbered(1, 0)));  // left unread: the client's side is reset
  std::array<std::uint8_t, linux_can::kCanFdMtu> packet{};
  for (std::uint32_t n = 0; n < 3; ++n) {
    const auto size = linux_can::encode(numbered(0, n), packet);
    REQUIRE(::send(hub_side, packet.data(), size, MSG_NOSIGNAL) == static_cast<ssize_t>(size));
  }
  ::close(hub_side);
  ::close(listener);

  SECTION("one by one") {
    for (std::uint32_t n = 0; n < 3; ++n) {
      auto rx = receive_one(*client);
      REQUIRE(rx);
      CHECK(number_of(rx->frame) == n);
    }
  }
  SECTION("in a batch") {
    std::array<RxFrame, 8> batch;
    REQUIRE(client->receive_many(batch) == 3);
    for (std::uint32_t n = 0; n < 3; ++n) CHECK(number_of(batch[n].frame) == n);
  }
  CHECK_FALSE(client->receive());
  CHECK(client->error() == BusErrc::Disconnected);
}

TEST_CASE("ipc: when the hub restarts, clients see Disconnected and reconnect", "[ipc]") {
  TempDir dir;
  const std::string path = dir / "restart.sock";
  auto hub = std::make_unique<IpcHub>(hub_options(path), test_support::null_logger());
  hub->start();
  auto a = IpcBus::connect(path);
  auto b = IpcBus::connect(path);
  settle({a.get(), b.get()});

  hub.reset();
  CHECK_FALSE(IpcHub::is_serving(path));
  CHECK_FALSE(std::filesystem::exists(path));
  REQUIRE(wait_for(a->fd(), POLLIN));  // the hang-up
  CHECK_FALSE(a->receive());
  CHECK(a->error() == BusErrc::Disconnected);
  CHECK(b->send(numbered(1, 0)) == BusErrc::Disconnected);
  CHECK(b->error() == BusErrc::Disconnected);
  CHECK(a->send(numbered(0, 0)) == BusErrc::Disconnected);

  hub = std::make_unique<IpcHub>(hub_options(path), test_support::null_logger());
  hub->start();
  a = IpcBus::connect(path);
  b = IpcBus::connect(path);
  settle({a.get(), b.get()});
  REQUIRE_FALSE(send_waiting(*a, numbered(0, 7)));
  auto rx = receive_one(*b);
  REQUIRE(rx);
  CHECK(number_of(rx->frame) == 7);
  CHECK_FALSE(b->error());
}

TEST_CASE("ipc: a client writing a packet that is not one frame is disconnected and counted",
          "[ipc]") {
  TempDir dir;
  const std::string path = dir / "bad.sock";
  auto [logger, sink] = test_support::capturing_logger();
  IpcHub hub(hub_options(path), logger);
  hub.start();
  auto a = IpcBus::connect(path);
  const int raw = raw_connect(path);

  // A good frame first: it is delivered, which also proves `a` was accepted.
  std::array<std::uint8_t, linux_can::kCanFdMtu> packet{};
  const Frame good = Frame::make(0x181, {0xAA});
  const auto size = linux_can::encode(good, packet);
  REQUIRE(::send(raw, packet.data(), size, MSG_NOSIGNAL) == static_cast<ssize_t>(size));
  auto rx = receive_one(*a);
  REQUIRE(rx);
  CHECK(rx->frame == good);

  std::string expected_log;
  SECTION("10 bytes") {
    REQUIRE(::send(raw, packet.data(), 10, MSG_NOSIGNAL) == 10);
    expected_log = "a 10-byte packet";
  }
  SECTION("100 bytes") {
    std::array<std::uint8_t, 100> big{};
    REQUIRE(::send(raw, big.data(), big.size(), MSG_NOSIGNAL) == 100);
    expected_log = "a 100-byte packet";
  }
  SECTION("a can_frame whose length field is 9") {
    packet[4] = 9;
    REQUIRE(::send(raw, packet.data(), 16, MSG_NOSIGNAL) == 16);
    expected_log = "length field (9) is out of range";
  }
  SECTION("an empty packet") {
    REQUIRE(::send(raw, packet.data(), 0, MSG_NOSIGNAL) == 0);
    expected_log = "a 0-byte packet";
  }
  CHECK(hung_up(raw));
  ::close(raw);

  // The hub counted it before it hung up.
  const auto stats = hub.stats();
  CHECK(stats.bad_packets == 1);
  CHECK(stats.frames == 1);
  CHECK(stats.clients.size() == 1);
  CHECK(sink->contains(expected_log, spdlog::level::warn));
  CHECK(sink->contains("struct can_frame (16 bytes) or struct canfd_frame (72 bytes)"));

  // The others carry on.
  auto b = IpcBus::connect(path);
  settle({a.get(), b.get()});
}

TEST_CASE("ipc: the socket is owner-only, in a folder created owner-only", "[ipc]") {
  TempDir dir;
  const auto folder = dir.path() / "nested" / "ipc";
  const ScopedEnv env("DS402_IPC_DIR", folder.string() + "/");
  CHECK(ipc_directory() == folder.string());
  const std::string path = ipc_directory() + "/mode.sock";
  {
    IpcHub hub(hub_options(path), test_support::null_logger());
    struct stat st{};
    REQUIRE(::stat(path.c_str(), &st) == 0);
    CHECK(S_ISSOCK(st.st_mode));
    CHECK((st.st_mode & 0777) == 0600);
    REQUIRE(::stat(folder.c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == 0700);
    REQUIRE(::stat(folder.parent_path().c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == 0700);
  }
  CHECK_FALSE(std::filesystem::exists(path));

  auto options = hub_options(path);
  options.mode = 0660;
  IpcHub shared(options, test_support::null_logger());
  struct stat st{};
  REQUIRE(::stat(path.c_str(), &st) == 0);
  CHECK((st.st_mode & 0777) == 0660);
}

TEST_CASE("ipc: the folder is per user: $XDG_RUNTIME_DIR/ds402-ipc when usable, else /tmp/ds402-ipc-<uid>",
          "[ipc]") {
  TempDir runtime;  // mkdtemp: this user's, mode 0700, as XDG requires
  const std::string per_uid = "/tmp/ds402-ipc-" + std::to_string(::geteuid());
  {
    const ScopedEnv no_dir("DS402_IPC_DIR", "");
    {
      const ScopedEnv xdg("XDG_RUNTIME_DIR", runtime.path().string() + "/");
      CHECK(ipc_directory() == runtime.path().string() + "/ds402-ipc");
      CHECK(ipc_directory_origin() == "XDG_RUNTIME_DIR");
      // Others may enter it: not the user's private runtime folder, not used.
      REQUIRE(::chmod(runtime.path().c_str(), 0755) == 0);
      CHECK(ipc_directory() == per_uid);
      CHECK(ipc_directory_origin() == "the default");
    }
    {
      const ScopedEnv xdg("XDG_RUNTIME_DIR", "relative/run");
      CHECK(ipc_directory() == per_uid);
    }
    {
      const ScopedEnv xdg("XDG_RUNTIME_DIR", (runtime.path() / "missing").string());
      CHECK(ipc_directory() == per_uid);
    }
  }
  const ScopedEnv dir("DS402_IPC_DIR", runtime.path().string());
  CHECK(ipc_directory() == runtime.path().string());
  CHECK(ipc_directory_origin() == "DS402_IPC_DIR");
}

TEST_CASE("ipc: serve_if_absent serves once, and a second hub on the path is refused", "[ipc]") {
  TempDir dir;
  const std::string path = dir / "emu.sock";
  CHECK_FALSE(IpcHub::is_serving(path));
  auto hub = IpcHub::serve_if_absent(hub_options(path), test_support::null_logger());
  REQUIRE(hub);
  CHECK(IpcHub::is_serving(path));
  CHECK(hub->socket_path() == path);
  CHECK(IpcHub::serve_if_absent(hub_options(path), test_support::null_logger()) == nullptr);

  try {
    IpcHub second(hub_options(path), test_support::null_logger());
    FAIL("a second hub bound a served path");
  } catch (const std::system_error& e) {
    CHECK(e.code() == std::errc::address_in_use);
    CHECK_THAT(e.what(), Catch::Contains(path) && Catch::Contains("already serves"));
  }

  // The first still serves.
  auto a = IpcBus::connect(path);
  auto b = IpcBus::connect(path);
  settle({a.get(), b.get()});

  hub.reset();
  CHECK_FALSE(IpcHub::is_serving(path));
  CHECK_FALSE(std::filesystem::exists(path));
}

TEST_CASE("ipc: a stale socket file of a dead hub is replaced, other files are not", "[ipc]") {
  TempDir dir;
  const std::string path = dir / "stale.sock";
  {
    // A hub that died: its socket file remains, nobody listens.
    const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::strncpy(address.sun_path, path.c_str(), sizeof address.sun_path - 1);
    REQUIRE(::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0);
    ::close(fd);
  }
  REQUIRE(std::filesystem::is_socket(path));
  CHECK_FALSE(IpcHub::is_serving(path));
  try {
    IpcBus::connect(path);
    FAIL("connected to a dead hub");
  } catch (const std::system_error& e) {
    CHECK(e.code() == BusErrc::HubNotRunning);
    CHECK_THAT(e.what(), Catch::Contains("stale"));
  }

  auto [logger, sink] = test_support::capturing_logger();
  IpcHub hub(hub_options(path), logger);
  hub.start();
  CHECK(sink->contains("stale socket file"));
  auto a = IpcBus::connect(path);
  auto b = IpcBus::connect(path);
  settle({a.get(), b.get()});

  const std::string file = dir / "file.sock";
  std::ofstream(file) << "not a socket";
  try {
    IpcHub other(hub_options(file), test_support::null_logger());
    FAIL("a hub replaced a regular file");
  } catch (const std::system_error& e) {
    CHECK_THAT(e.what(), Catch::Contains("is not a socket"));
  }
  CHECK(std::filesystem::is_regular_file(file));
}

TEST_CASE("ipc: connecting with no hub says how to start one", "[ipc]") {
  TempDir dir;
  const ScopedEnv env("DS402_IPC_DIR", dir.path().string());
  try {
    IpcBus::connect(ipc_directory() + "/axis.sock");
    FAIL("connected without a hub");
  } catch (const std::system_error& e) {
    CHECK(e.code() == BusErrc::HubNotRunning);
    CHECK_THAT(e.what(), Catch::Contains("ds402-can hub ipc:axis") &&
                             Catch::Contains("emulator"));
  }
  // A path outside the ipc folder is named as such.
  const std::string elsewhere = (dir.path() / "sub" / "x.sock").string();
  try {
    IpcBus::connect(elsewhere);
    FAIL("connected without a hub");
  } catch (const std::system_error& e) {
    CHECK(e.code() == BusErrc::HubNotRunning);
    CHECK_THAT(e.what(), Catch::Contains("ds402-can hub ipc:" + elsewhere));
  }
  CHECK_THROWS_AS(IpcBus::connect(""), std::system_error);
  CHECK_THROWS_AS(IpcBus::connect("/" + std::string(200, 'x') + ".sock"), std::system_error);
}

TEST_CASE("ipc: a full send buffer gives TxQueueFull, not a block", "[ipc]") {
  TempDir dir;
  const std::string path = dir / "full.sock";
  // Bound and listening but not yet serving: the client's packets pile up.
  IpcHub hub(hub_options(path), test_support::null_logger());
  auto a = IpcBus::connect(path);
  std::error_code ec;
  std::uint32_t sent = 0;
  for (; sent < 1'000'000 && !ec; ++sent) ec = a->send(numbered(0, sent));
  REQUIRE(ec == BusErrc::TxQueueFull);
  CHECK(a->counters().tx_dropped == 1);
  CHECK(a->counters().tx_frames == sent - 1);

  // Once the hub serves, the backlog drains and sending works again. The hub
  // accepts both waiting connections before it reads a's backlog, so b gets it all.
  auto b = IpcBus::connect(path);
  hub.start();
  CHECK_FALSE(send_waiting(*a, numbered(0, sent)));
  auto rx = receive_one(*b);
  REQUIRE(rx);
  CHECK(number_of(rx->frame) == 0);
}

TEST_CASE("ipc: hundreds of connect and disconnect cycles leave the hub serving, with no client or descriptor left behind",
          "[ipc]") {
  TempDir dir;
  const std::string path = dir / "cycles.sock";
  auto [logger, sink] = test_support::capturing_logger();
  IpcHub hub(hub_options(path), logger);
  hub.start();
  auto reader = IpcBus::connect(path);
  auto writer = IpcBus::connect(path);
  settle({reader.get(), writer.get()});
  const auto open_descriptors = [] {
    return std::distance(std::filesystem::directory_iterator("/proc/self/fd"),
                         std::filesystem::directory_iterator{});
  };
  const auto before = open_descriptors();
  constexpr std::uint32_t kCycles = 300;
  for (std::uint32_t i = 0; i < kCycles; ++i) {
    INFO("cycle " << i);
    auto visitor = IpcBus::connect(path);
    // Every other visitor leaves with a frame of the writer unread; each says
    // hello first, so the hub has accepted it before it goes.
    REQUIRE_FALSE(send_waiting(*visitor, numbered(1, i)));
    auto rx = receive_one(*reader);
    REQUIRE(rx);
    REQUIRE(number_of(rx->frame) == i);
    if (i % 2 == 0) {
      REQUIRE_FALSE(send_waiting(*writer, numbered(2, i)));
      rx = receive_one(*reader);
      REQUIRE(rx);
      REQUIRE(rx->frame == numbered(2, i));
    }
  }
  // A frame through the hub after the last hang-up: the hub has seen them all.
  REQUIRE_FALSE(send_waiting(*writer, numbered(2, kCycles)));
  auto last = receive_one(*reader);
  REQUIRE(last);
  CHECK(last->frame == numbered(2, kCycles));
  for (int round = 0; round < 100 && hub.stats().clients.size() > 2; ++round) {
    REQUIRE_FALSE(send_waiting(*writer, numbered(2, kCycles)));
    REQUIRE(receive_one(*reader));
  }
  const auto stats = hub.stats();
  CHECK(stats.connects == kCycles + 2);
  CHECK(stats.clients.size() == 2);
  CHECK(stats.bad_packets == 0);
  CHECK(open_descriptors() == before);
  CHECK_FALSE(sink->contains("disconnected", spdlog::level::warn));
}
