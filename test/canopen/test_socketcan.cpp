// SocketCanBus on real SocketCAN: vcan0 and vcan1, and the real can-utils
// (candump, cansend) as the reference for what is on the bus.
//
// Needs a kernel with CAN and vcan0 + vcan1 up, i.e. the vcan VM on hosts
// without kernel CAN: .ci/vcan-tests.sh runs this binary there. Elsewhere
// main() exits 77, which CTest reports as skipped. The tests that take vcan1
// down and change its MTU run only inside the VM (VCAN_VM=1, as root).
//
// Waits are bounded polls on file descriptors (the VM has several ms of
// scheduling jitter, so the bounds are seconds); nothing sleeps and nothing
// asserts a duration. "Nothing else arrives" is shown with a terminator frame
// sent after the frame that must not arrive: on one interface the kernel
// delivers a sender's frames to every socket in the order they were sent.

#define CATCH_CONFIG_CONSOLE_WIDTH 1000  // one test name per line for discovery (test/support/catch_main.cpp)
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/utsname.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <system_error>
#include <tuple>
#include <vector>

#include <fmt/format.h>

#include "canopen/bus.hpp"
#include "canopen/frame.hpp"
#include "canopen/socketcan_bus.hpp"
#include "support/test_sink.hpp"

using namespace canopen;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

extern char** environ;

namespace {

constexpr auto kFrameTimeout = 5s;  // generous: the VM runs under software emulation

// ---------------------------------------------------------------- frames --

Frame classic(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) { return Frame::make(id, bytes); }

Frame extended(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  Frame f = Frame::make(id, bytes);
  f.set(FrameFlag::Extended);
  return f;
}

Frame remote(std::uint32_t id, std::uint8_t requested_len, bool ext = false) {
  Frame f;
  f.id = id;
  f.len = requested_len;
  f.set(FrameFlag::Remote);
  f.set(FrameFlag::Extended, ext);
  return f;
}

Frame fd_frame(std::uint32_t id, std::uint8_t len, bool brs, bool esi, bool ext = false) {
  Frame f;
  f.id = id;
  f.len = len;
  f.set(FrameFlag::Fd);
  f.set(FrameFlag::BitRateSwitch, brs);
  f.set(FrameFlag::ErrorStateIndicator, esi);
  f.set(FrameFlag::Extended, ext);
  for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(0xA0 + i);
  return f;
}

// A frame no test sends otherwise: 8 bytes "TERMINAT".
Frame terminator(std::uint32_t id = 0x7F0) {
  return classic(id, {'T', 'E', 'R', 'M', 'I', 'N', 'A', 'T'});
}

std::string describe(const Frame& f) {
  std::string s = fmt::format("{}{:X} len {}", f.is_extended() ? "ext " : "", f.id, f.len);
  if (f.is_remote()) s += " RTR";
  if (f.is_error()) s += " ERR";
  if (f.is_fd()) s += fmt::format(" FD{}{}", f.has(FrameFlag::BitRateSwitch) ? " BRS" : "",
                                 f.has(FrameFlag::ErrorStateIndicator) ? " ESI" : "");
  for (auto b : f.payload()) s += fmt::format(" {:02X}", b);
  return s;
}

auto frame_key(const Frame& f) {
  return std::make_tuple(f.flags, f.id, f.len, f.is_remote() ? std::array<std::uint8_t, kFdMaxLength>{} : f.data);
}

// ------------------------------------------------------------- receiving --

bool wait_readable(int fd, Clock::time_point deadline) {
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left < 0ms) return false;
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(left.count()) + 1);
    if (r > 0) return true;
    if (r == 0) return false;
    if (errno != EINTR) return false;
  }
}

// The next frame `bus` receives within `timeout`.
std::optional<RxFrame> next_frame(Bus& bus, std::chrono::milliseconds timeout = kFrameTimeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    if (auto rx = bus.receive()) return rx;
    if (!wait_readable(bus.fd(), deadline)) return bus.receive();
  }
}

// Frames `bus` receives up to and including `last`, or until the timeout.
std::vector<Frame> frames_until(Bus& bus, const Frame& last, std::chrono::milliseconds timeout = kFrameTimeout) {
  std::vector<Frame> got;
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    auto rx = next_frame(bus, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()));
    if (!rx) break;
    got.push_back(rx->frame);
    if (rx->frame == last) break;
  }
  return got;
}

void send_ok(Bus& bus, const Frame& f) {
  INFO("sending " << describe(f) << " on " << bus.interface_name());
  const auto ec = bus.send(f);
  INFO("error: " << ec.message());
  REQUIRE_FALSE(ec);
}

std::chrono::nanoseconds wall_now() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch());
}

// ------------------------------------------------ interfaces (VM only) --

int interface_mtu(const std::string& name) {
  const int s = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  REQUIRE(s >= 0);
  ifreq ifr{};
  std::snprintf(ifr.ifr_name, IFNAMSIZ, "%s", name.c_str());
  const int r = ::ioctl(s, SIOCGIFMTU, &ifr);
  ::close(s);
  REQUIRE(r == 0);
  return ifr.ifr_mtu;
}

// `ip link set NAME up|down` and `ip link set NAME mtu N` (root only; vcan
// takes a new MTU only while down), with the ioctls ip uses.
void set_link(const std::string& name, bool up) {
  const int s = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  REQUIRE(s >= 0);
  ifreq ifr{};
  std::snprintf(ifr.ifr_name, IFNAMSIZ, "%s", name.c_str());
  int r = ::ioctl(s, SIOCGIFFLAGS, &ifr);
  if (r == 0) {
    const int flags = up ? (ifr.ifr_flags | IFF_UP) : (ifr.ifr_flags & ~IFF_UP);
    ifr.ifr_flags = static_cast<short>(flags);
    r = ::ioctl(s, SIOCSIFFLAGS, &ifr);
  }
  const int err = errno;
  ::close(s);
  INFO("ip link set " << name << (up ? " up: " : " down: ") << std::strerror(err));
  REQUIRE(r == 0);
}

void set_mtu(const std::string& name, int mtu) {
  const int s = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  REQUIRE(s >= 0);
  ifreq ifr{};
  std::snprintf(ifr.ifr_name, IFNAMSIZ, "%s", name.c_str());
  ifr.ifr_mtu = mtu;
  const int r = ::ioctl(s, SIOCSIFMTU, &ifr);
  const int err = errno;
  ::close(s);
  INFO("ip link set " << name << " mtu " << mtu << ": " << std::strerror(err));
  REQUIRE(r == 0);
}

bool inside_vcan_vm() { return std::getenv("VCAN_VM") != nullptr && ::geteuid() == 0; }

// ---------------------------------------------------------- child processes --

std::optional<std::string> find_on_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  std::string dirs = path != nullptr ? path : "/usr/bin:/bin";
  std::size_t start = 0;
  while (start <= dirs.size()) {
    const auto end = std::min(dirs.find(':', start), dirs.size());
    const std::string candidate = dirs.substr(start, end - start) + "/" + program;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    start = end + 1;
  }
  return std::nullopt;
}

std::string require_program(const std::string& program) {
  auto found = find_on_path(program);
  INFO(program << " is not on PATH: install can-utils (.ci/vcan-tests.sh copies /usr/bin/" << program
               << " into the VM)");
  REQUIRE(found.has_value());
  return *found;
}

// A child process with stdin from /dev/null and stdout + stderr into a pipe we read.
class Child {
 public:
  explicit Child(const std::vector<std::string>& argv) {
    std::array<int, 2> pipe_fds{};
    REQUIRE(::pipe2(pipe_fds.data(), O_CLOEXEC) == 0);
    out_ = pipe_fds[0];
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], 1);
    posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], 2);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    const int err = ::posix_spawn(&pid_, argv.front().c_str(), &actions, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    ::close(pipe_fds[1]);
    INFO("posix_spawn " << argv.front() << ": " << std::strerror(err));
    REQUIRE(err == 0);
  }
  ~Child() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    if (out_ >= 0) ::close(out_);
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  /// The next complete output line (without '\n'), or nullopt at the deadline or end of output.
  std::optional<std::string> read_line(Clock::time_point deadline) {
    for (;;) {
      const auto nl = buffer_.find('\n');
      if (nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        return line;
      }
      if (eof_ || !wait_readable(out_, deadline)) return std::nullopt;
      std::array<char, 4096> chunk{};
      const ssize_t n = ::read(out_, chunk.data(), chunk.size());
      if (n <= 0) {
        if (n < 0 && errno == EINTR) continue;
        eof_ = true;
      } else {
        buffer_.append(chunk.data(), static_cast<std::size_t>(n));
        all_output_.append(chunk.data(), static_cast<std::size_t>(n));
      }
    }
  }

  /// Waits for the process to end (its output to close) within `timeout`;
  /// its exit status, or -1 after killing it at the timeout.
  int wait(std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (!eof_ && read_line(deadline)) {
    }
    int status = 0;
    if (!eof_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, &status, 0);
      pid_ = -1;
      return -1;
    }
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }

  const std::string& output() const { return all_output_; }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  bool eof_ = false;
  std::string buffer_;
  std::string all_output_;
};

// One candump -L line: "(1797276455.993680) vcan0 123#DEADBEEF".
struct CandumpLine {
  std::int64_t microseconds = 0;  ///< the timestamp, since the epoch
  std::string rest;               ///< "vcan0 123#DEADBEEF"
};

std::optional<CandumpLine> parse_candump_line(const std::string& line) {
  unsigned long long sec = 0;
  unsigned long long usec = 0;
  int consumed = 0;
  if (std::sscanf(line.c_str(), "(%llu.%6llu) %n", &sec, &usec, &consumed) != 2 || consumed == 0) {
    return std::nullopt;
  }
  return CandumpLine{static_cast<std::int64_t>(sec * 1'000'000 + usec), line.substr(static_cast<std::size_t>(consumed))};
}

constexpr std::uint32_t kSyncId = 0x7E5;

// Starts `candump -L vcan0` and returns once it prints: our bus sends
// numbered sync frames (id 7E5) until one shows up in candump's output. Sync
// lines still to come are skipped by next_candump_line().
std::unique_ptr<Child> start_candump(Bus& bus) {
  auto candump = std::make_unique<Child>(std::vector<std::string>{require_program("candump"), "-L", "vcan0"});
  const auto deadline = Clock::now() + 30s;
  for (std::uint8_t n = 0; Clock::now() < deadline; ++n) {
    send_ok(bus, classic(kSyncId, {n}));
    if (auto line = candump->read_line(Clock::now() + 200ms)) {
      if (line->find(fmt::format(" vcan0 {:03X}#", kSyncId)) != std::string::npos) return candump;
      FAIL("candump printed an unexpected line: " << *line);
    }
  }
  FAIL("candump -L vcan0 printed nothing within 30 s; its output: " << candump->output());
  return nullptr;
}

std::optional<CandumpLine> next_candump_line(Child& candump, Clock::time_point deadline) {
  while (auto line = candump.read_line(deadline)) {
    if (line->find(fmt::format(" vcan0 {:03X}#", kSyncId)) != std::string::npos) continue;
    auto parsed = parse_candump_line(*line);
    INFO("candump line: " << *line);
    REQUIRE(parsed.has_value());
    return parsed;
  }
  return std::nullopt;
}

// Linux 6.0 (CAN XL support) marks every CAN FD frame with CANFD_FDF (0x04)
// in can_send(); candump prints the flags nibble as it comes from the kernel.
std::uint8_t kernel_fd_flag() {
  utsname u{};
  ::uname(&u);
  int major = 0;
  std::sscanf(u.release, "%d", &major);
  return static_cast<std::uint8_t>(major >= 6 ? CANFD_FDF : 0);
}

}  // namespace

// =============================================================== transport ==

TEST_CASE("classic, extended and remote frames cross vcan0 unchanged", "[socketcan]") {
  auto a = SocketCanBus::open("vcan0");
  auto b = SocketCanBus::open("vcan0");
  CHECK(a->interface_name() == "vcan0");

  const std::vector<Frame> frames = {
      classic(0x123, {0xDE, 0xAD, 0xBE, 0xEF}),
      classic(0x000, {0x01, 0x05}),  // NMT start node 5
      classic(0x7FF, {}),
      classic(0x601, {0x40, 0x17, 0x10, 0x00, 0, 0, 0, 0}),  // SDO upload 1017h
      extended(0x12345678, {0x01}),
      extended(0x00000123, {0x11, 0x22}),  // extended format with a small identifier
      extended(0x1FFFFFFF, {1, 2, 3, 4, 5, 6, 7, 8}),
      remote(0x701, 0),
      remote(0x5A1, 7),
      remote(0x1ABCDE0F, 8, true),
  };
  for (const auto& f : frames) send_ok(*a, f);

  for (const auto& sent : frames) {
    auto rx = next_frame(*b);
    INFO("expected " << describe(sent));
    REQUIRE(rx.has_value());
    INFO("received " << describe(rx->frame));
    CHECK(rx->frame == sent);
    CHECK(rx->frame.is_extended() == sent.is_extended());
    CHECK(rx->frame.is_remote() == sent.is_remote());
  }
  CHECK(a->counters().tx_frames == frames.size());
  CHECK(a->counters().tx_dropped == 0);
  CHECK(b->counters().rx_frames == frames.size());
  CHECK(b->counters().rx_dropped == 0);
}

TEST_CASE("CAN FD frames cross vcan0 when its MTU is CANFD_MTU; classic-only sockets neither send nor get them",
          "[socketcan]") {
  const int mtu = interface_mtu("vcan0");
  INFO("vcan0 MTU " << mtu);
  auto a = SocketCanBus::open("vcan0");
  auto b = SocketCanBus::open("vcan0");
  auto classic_only = SocketCanBus::open("vcan0", SocketCanBus::Options{.enable_fd = false});
  CHECK(a->fd_capable() == (mtu >= static_cast<int>(CANFD_MTU)));
  CHECK_FALSE(classic_only->fd_capable());
  REQUIRE(a->fd_capable());  // vcan interfaces are created with MTU 72; the VM's are

  const std::vector<Frame> frames = {
      fd_frame(0x123, 12, true, false),
      fd_frame(0x456, 0, false, false),
      fd_frame(0x181, 8, false, true),  // an FD frame with a classic length stays FD
      fd_frame(0x1F334455, 64, true, true, true),
  };
  for (const auto& f : frames) send_ok(*a, f);
  send_ok(*a, terminator());

  for (const auto& sent : frames) {
    auto rx = next_frame(*b);
    INFO("expected " << describe(sent));
    REQUIRE(rx.has_value());
    INFO("received " << describe(rx->frame));
    CHECK(rx->frame == sent);
  }

  // The classic-only socket skips the FD frames: the terminator comes first.
  const auto got = frames_until(*classic_only, terminator());
  REQUIRE(got.size() == 1);
  CHECK(got.front() == terminator());

  CHECK(classic_only->send(frames.front()) == BusErrc::FdNotSupported);
  CHECK(classic_only->counters().tx_frames == 0);
}

TEST_CASE("a socket never receives its own frames unless asked to; a second socket always does", "[socketcan]") {
  auto a = SocketCanBus::open("vcan0");
  auto b = SocketCanBus::open("vcan0");
  auto marker_sender = SocketCanBus::open("vcan0");

  const Frame x = classic(0x181, {0x11, 0x22});
  send_ok(*a, x);
  auto at_b = next_frame(*b);
  REQUIRE(at_b.has_value());
  CHECK(at_b->frame == x);

  // a sent x before the marker existed: had a got its own frame, x would come first.
  send_ok(*marker_sender, terminator());
  const auto at_a = frames_until(*a, terminator());
  REQUIRE(at_a.size() == 1);
  CHECK(at_a.front() == terminator());
  CHECK(a->counters().rx_frames == 1);

  // receive_own (CAN_RAW_RECV_OWN_MSGS) turns the echo on.
  auto echoing = SocketCanBus::open("vcan0", SocketCanBus::Options{.receive_own = true});
  const Frame y = classic(0x182, {0x33});
  send_ok(*echoing, y);
  auto own = next_frame(*echoing);
  REQUIRE(own.has_value());
  CHECK(own->frame == y);
}

TEST_CASE("kernel filters pass exactly what Filter::matches passes", "[socketcan]") {
  const std::uint32_t seed = 402;
  INFO("seed " << seed);
  std::mt19937 rng(seed);

  // Identifiers at the edges of the filters below, standard and extended.
  const std::vector<std::uint32_t> edges = {0x000, 0x080, 0x100, 0x17F, 0x180, 0x181, 0x18F, 0x190,
                                            0x1FF, 0x600, 0x601, 0x67F, 0x680, 0x700, 0x701, 0x7FF};
  std::vector<Frame> frames;
  for (int i = 0; i < 160; ++i) {
    Frame f;
    const auto kind = rng() % 4;
    const auto edge = edges[rng() % edges.size()];
    if (kind == 0) {
      f.id = static_cast<std::uint32_t>(rng() % 0x800);
    } else if (kind == 1) {
      f.id = edge;
    } else {
      f.set(FrameFlag::Extended);
      f.id = kind == 2 ? ((static_cast<std::uint32_t>(rng()) << 11) | edge) & kExtendedIdMask : 0x12345;
    }
    f.len = static_cast<std::uint8_t>(rng() % 5);
    if (rng() % 4 == 0) {
      f.set(FrameFlag::Remote);
    } else {
      for (std::uint8_t k = 0; k < f.len; ++k) f.data[k] = static_cast<std::uint8_t>(rng());
    }
    frames.push_back(f);
  }

  struct Case {
    const char* name;
    std::vector<Filter> filters;
  };
  const std::vector<Case> cases = {
      {"no filters: everything", {}},
      {"180h/7F0h, either format", {Filter{.id = 0x180, .mask = 0x7F0}}},
      {"180h/7F0h, standard only",
       {Filter{.id = 0x180, .mask = 0x7F0, .match_extended = true, .extended = false}}},
      {"extended 12345h exactly",
       {Filter{.id = 0x12345, .mask = kExtendedIdMask, .match_extended = true, .extended = true}}},
      {"inverted 600h/780h: all but SDO requests", {Filter{.id = 0x600, .mask = 0x780, .inverted = true}}},
      {"remote frames in 100h..1FFh",
       {Filter{.id = 0x100, .mask = 0x700, .match_remote = true, .remote = true}}},
      {"inverted extended: standard frames only",
       {Filter{.mask = 0, .match_extended = true, .extended = true, .inverted = true}}},
      {"overlapping union, each frame once",
       {Filter{.id = 0x180, .mask = 0x7F0}, Filter{.id = 0x181, .mask = 0x7FF},
        Filter{.id = 0x701, .mask = 0x7FF, .match_remote = true, .remote = false}}},
  };

  auto sender = SocketCanBus::open("vcan0");
  for (const auto& c : cases) {
    INFO("filters: " << c.name);
    auto passes = [&](const Frame& f) {
      return c.filters.empty() ||
             std::any_of(c.filters.begin(), c.filters.end(), [&](const Filter& flt) { return flt.matches(f); });
    };
    auto receiver = SocketCanBus::open("vcan0");
    REQUIRE_FALSE(receiver->set_filters(c.filters));

    // A terminator this filter set passes: a data frame "TERMINAT" or a remote
    // frame of length 8 (the test frames are shorter), on a filter's own
    // identifier or the first standard one that passes.
    std::vector<std::uint32_t> ids;
    for (const auto& flt : c.filters) ids.push_back(flt.id);
    for (std::uint32_t id = 0; id < 0x800; ++id) ids.push_back(id);
    std::optional<Frame> last;
    for (std::size_t i = 0; i < ids.size() && !last; ++i) {
      for (bool ext : {false, true}) {
        for (bool rtr : {false, true}) {
          Frame t = rtr ? remote(ids[i], 8, ext) : terminator(ids[i]);
          t.set(FrameFlag::Extended, ext);
          if (!last && t.valid() && passes(t)) last = t;
        }
      }
    }
    REQUIRE(last.has_value());

    std::vector<Frame> expected;
    for (const auto& f : frames) {
      send_ok(*sender, f);
      if (passes(f)) expected.push_back(f);
    }
    send_ok(*sender, *last);

    auto got = frames_until(*receiver, *last);
    REQUIRE_FALSE(got.empty());
    CHECK(got.back() == *last);
    got.pop_back();
    auto by_key = [](const Frame& l, const Frame& r) { return frame_key(l) < frame_key(r); };
    std::sort(expected.begin(), expected.end(), by_key);
    std::sort(got.begin(), got.end(), by_key);
    CHECK(got.size() == expected.size());
    for (std::size_t i = 0; i < std::min(got.size(), expected.size()); ++i) {
      INFO("expected " << describe(expected[i]) << ", received " << describe(got[i]));
      CHECK(got[i] == expected[i]);
    }
  }

  // More than the kernel's CAN_RAW_FILTER_MAX is refused, and the old filters stay.
  auto receiver = SocketCanBus::open("vcan0");
  std::vector<Filter> too_many(CAN_RAW_FILTER_MAX + 1, Filter{.id = 0x123, .mask = 0x7FF});
  CHECK(receiver->set_filters(too_many) == std::errc::invalid_argument);
}

TEST_CASE("error frames reach only the sockets that asked for them (CAN_RAW_ERR_FILTER)", "[socketcan]") {
  auto wants_errors = SocketCanBus::open("vcan0", SocketCanBus::Options{.error_frames = true});
  auto plain = SocketCanBus::open("vcan0");
  auto sender = SocketCanBus::open("vcan0");

  // What a CAN controller reports on reaching the error-warning level (linux/can/error.h).
  Frame error;
  error.set(FrameFlag::Error);
  error.id = CAN_ERR_CRTL;
  error.len = CAN_ERR_DLC;
  error.data[1] = CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING;
  REQUIRE(error.valid());
  // vcan has no controller that could raise one; a raw socket may inject it.
  send_ok(*sender, error);
  send_ok(*sender, terminator());

  auto got = frames_until(*wants_errors, terminator());
  REQUIRE(got.size() == 2);
  CHECK(got[0].is_error());
  CHECK(got[0].id == CAN_ERR_CRTL);
  CHECK(got[0].data[1] == (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING));
  CHECK(wants_errors->counters().error_frames == 1);
  CHECK(wants_errors->counters().rx_frames == 1);  // the terminator only

  const auto at_plain = frames_until(*plain, terminator());
  REQUIRE(at_plain.size() == 1);
  CHECK(at_plain.front() == terminator());
  CHECK(plain->counters().error_frames == 0);

  // Turned off again, and on for the plain socket.
  REQUIRE_FALSE(wants_errors->set_error_frames(false));
  REQUIRE_FALSE(plain->set_error_frames(true));
  send_ok(*sender, error);
  send_ok(*sender, terminator());
  const auto after_off = frames_until(*wants_errors, terminator());
  REQUIRE(after_off.size() == 1);
  CHECK(after_off.front() == terminator());
  const auto after_on = frames_until(*plain, terminator());
  REQUIRE(after_on.size() == 2);
  CHECK(after_on.front().is_error());

  // Error filters are independent of the data filters: a socket filtering data
  // down to nothing useful still gets the error frames it asked for.
  REQUIRE_FALSE(plain->set_filters(std::vector<Filter>{Filter{.id = 0x7F0, .mask = 0x7FF}}));
  send_ok(*sender, error);
  send_ok(*sender, terminator());
  const auto filtered = frames_until(*plain, terminator());
  REQUIRE(filtered.size() == 2);
  CHECK(filtered.front().is_error());
}

TEST_CASE("kernel timestamps are wall-clock time since the epoch and never go backwards", "[socketcan]") {
  auto a = SocketCanBus::open("vcan0");
  auto b = SocketCanBus::open("vcan0");
  std::chrono::nanoseconds previous{0};
  for (std::uint8_t i = 0; i < 20; ++i) {
    send_ok(*a, classic(0x280, {i}));
    auto rx = next_frame(*b);
    REQUIRE(rx.has_value());
    const auto now = wall_now();
    INFO("frame " << int{i} << ": kernel timestamp " << rx->timestamp.count() << " ns, system_clock "
                  << now.count() << " ns");
    // Within a few seconds of now: the kernel's CLOCK_REALTIME, not a boot-relative clock.
    CHECK(rx->timestamp <= now + 1s);
    CHECK(rx->timestamp >= now - 10s);
    CHECK(rx->timestamp >= previous);
    previous = rx->timestamp;
  }
}

TEST_CASE("frames the kernel drops on a full receive queue are counted (SO_RXQ_OVFL)", "[socketcan]") {
  auto sender = SocketCanBus::open("vcan0");
  auto slow = SocketCanBus::open("vcan0");
  // The smallest receive buffer the kernel allows (SOCK_MIN_RCVBUF) holds a few frames only.
  int bytes = 0;
  REQUIRE(::setsockopt(slow->fd(), SOL_SOCKET, SO_RCVBUF, &bytes, sizeof bytes) == 0);

  constexpr int kBurst = 200;
  for (int i = 0; i < kBurst; ++i) {
    const Frame f = classic(0x300, {static_cast<std::uint8_t>(i)});
    // The sender's own queue may fill too: wait for room, boundedly, and resend.
    std::error_code ec;
    const auto deadline = Clock::now() + kFrameTimeout;
    while ((ec = sender->send(f)) == BusErrc::TxQueueFull && Clock::now() < deadline) {
      pollfd p{sender->fd(), POLLOUT, 0};
      ::poll(&p, 1, 100);
    }
    INFO("frame " << i << ": " << ec.message());
    REQUIRE_FALSE(ec);
  }
  std::uint64_t received = 0;
  while (slow->receive()) ++received;

  // The kernel tells the drops with the next frame it queues: send one more.
  send_ok(*sender, terminator());
  const auto rest = frames_until(*slow, terminator());
  REQUIRE_FALSE(rest.empty());
  CHECK(rest.back() == terminator());
  received += rest.size();

  const auto c = slow->counters();
  INFO("received " << received << ", dropped " << c.rx_dropped);
  CHECK(c.rx_frames == received);
  CHECK(c.rx_dropped > 0);
  CHECK(c.rx_frames + c.rx_dropped == kBurst + 1);
}

TEST_CASE("a burst of sends never blocks: each frame is sent or refused as TxQueueFull", "[socketcan]") {
  auto sender = SocketCanBus::open("vcan0");
  constexpr int kBurst = 5000;
  std::uint64_t sent = 0;
  std::uint64_t full = 0;
  std::vector<std::string> other_errors;
  for (int i = 0; i < kBurst; ++i) {
    const auto ec = sender->send(classic(0x481, {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8)}));
    if (!ec) {
      ++sent;
    } else if (ec == BusErrc::TxQueueFull) {
      ++full;
    } else {
      other_errors.push_back(ec.message());
    }
  }
  INFO("sent " << sent << ", TxQueueFull " << full);
  CHECK(other_errors.empty());
  CHECK(sender->counters().tx_frames == sent);
  CHECK(sender->counters().tx_dropped == full);
  CHECK(sent + full == kBurst);
}

TEST_CASE("frames stay on the interface they were sent on", "[socketcan]") {
  REQUIRE(SocketCanBus::interface_available("vcan1"));
  auto on0 = SocketCanBus::open("vcan0");
  auto listen0 = SocketCanBus::open("vcan0");
  auto on1 = SocketCanBus::open("vcan1");
  auto listen1 = SocketCanBus::open("vcan1");
  CHECK(on1->interface_name() == "vcan1");

  const Frame x = classic(0x222, {0x0A});
  send_ok(*on0, x);
  send_ok(*on1, terminator());
  const auto at1 = frames_until(*listen1, terminator());
  REQUIRE(at1.size() == 1);
  CHECK(at1.front() == terminator());
  auto at0 = next_frame(*listen0);
  REQUIRE(at0.has_value());
  CHECK(at0->frame == x);
}

TEST_CASE("invalid frames are refused before the kernel sees them", "[socketcan]") {
  auto a = SocketCanBus::open("vcan0");
  auto b = SocketCanBus::open("vcan0");
  Frame too_long = classic(0x123, {});
  too_long.len = 9;
  Frame id_too_big = classic(0x123, {1});
  id_too_big.id = 0x800;
  Frame fd_remote = fd_frame(0x123, 8, false, false);
  fd_remote.set(FrameFlag::Remote);
  for (const auto& f : {too_long, id_too_big, fd_remote}) {
    INFO(describe(f));
    CHECK(a->send(f) == BusErrc::InvalidFrame);
  }
  CHECK(a->counters().tx_frames == 0);
  send_ok(*a, terminator());
  const auto got = frames_until(*b, terminator());
  REQUIRE(got.size() == 1);
}

TEST_CASE("receive_many takes a burst in order with kernel timestamps; hold/flush send it in one go", "[socketcan]") {
  auto a = SocketCanBus::open("vcan0");
  auto b = SocketCanBus::open("vcan0");
  constexpr std::uint32_t kCount = 100;  // more than one recvmmsg (kReceiveBatch) and one sendmmsg (kSendBatch)

  const auto before = wall_now();
  a->hold();
  for (std::uint32_t i = 0; i < kCount; ++i)
    send_ok(*a, classic(0x200 + (i % 0x100), {static_cast<std::uint8_t>(i)}));
  CHECK(a->counters().tx_frames == SocketCanBus::kSendBatch);  // held: only the full queue went
  a->flush();
  CHECK(a->counters().tx_frames + a->counters().tx_dropped == kCount);
  CHECK(a->counters().tx_dropped == 0);  // 100 frames fit vcan's queue and b's socket

  std::vector<RxFrame> got;
  std::array<RxFrame, 40> batch{};
  const auto deadline = Clock::now() + kFrameTimeout;
  while (got.size() < kCount && Clock::now() < deadline) {
    const std::size_t n = b->receive_many(batch);
    got.insert(got.end(), batch.begin(), batch.begin() + static_cast<std::ptrdiff_t>(n));
    if (n == 0) wait_readable(b->fd(), deadline);
  }
  REQUIRE(got.size() == kCount);
  for (std::uint32_t i = 0; i < kCount; ++i) {
    INFO("frame " << i);
    CHECK(got[i].frame == classic(0x200 + (i % 0x100), {static_cast<std::uint8_t>(i)}));
    CHECK(got[i].timestamp >= before - 1s);  // the kernel's wall-clock stamp, per frame
    if (i > 0) CHECK(got[i].timestamp >= got[i - 1].timestamp);
  }
  CHECK(b->counters().rx_frames == kCount);
  std::array<RxFrame, 4> none{};
  CHECK(b->receive_many(none) == 0);
  CHECK(a->link_state() == LinkState::Up);
  CHECK_FALSE(a->error());
}

TEST_CASE("link_state follows an interface taken down and brought up again", "[socketcan][vm]") {
  if (!inside_vcan_vm()) {
    WARN("not run: it takes vcan1 down, so only inside the vcan VM (VCAN_VM=1, root)");
    return;
  }
  auto bus = SocketCanBus::open("vcan1");
  auto peer = SocketCanBus::open("vcan1");
  struct Restore {
    ~Restore() {
      try {
        set_link("vcan1", true);
      } catch (...) {
      }
    }
  } restore;
  REQUIRE(bus->link_state() == LinkState::Up);

  set_link("vcan1", false);
  std::array<RxFrame, 4> batch{};
  CHECK(bus->receive_many(batch) == 0);  // the kernel's ENETDOWN, reported once
  CHECK(bus->link_state() == LinkState::Down);
  CHECK(bus->error() == std::errc::network_down);
  // A held frame the kernel refuses at flush() is counted, and says Down too.
  CHECK(peer->send(classic(0x321, {1})) == std::errc::network_down);
  CHECK(peer->link_state() == LinkState::Down);
  peer->hold();
  send_ok(*peer, classic(0x321, {2}));
  peer->flush();
  CHECK(peer->counters().tx_dropped == 2);

  set_link("vcan1", true);
  CHECK(bus->link_state() == LinkState::Up);  // asked of the kernel while Down
  CHECK_FALSE(bus->error());
  send_ok(*peer, classic(0x322, {3}));
  auto rx = next_frame(*bus);
  REQUIRE(rx.has_value());
  CHECK(rx->frame == classic(0x322, {3}));
  CHECK(peer->link_state() == LinkState::Up);
}

TEST_CASE("an interface taken down and up again, and one whose MTU is lowered to classic CAN", "[socketcan][vm]") {
  if (!inside_vcan_vm()) {
    WARN("not run: it takes vcan1 down and changes its MTU, so only inside the vcan VM (VCAN_VM=1, root)");
    return;
  }
  auto [logger, sink] = test_support::capturing_logger();
  auto old = SocketCanBus::open("vcan1", SocketCanBus::Options{.logger = logger});
  auto peer = SocketCanBus::open("vcan1");
  REQUIRE(old->fd_capable());

  // Whatever fails below, vcan1 is left up with MTU 72 for the other tests.
  struct Restore {
    ~Restore() {
      try {
        set_link("vcan1", false);
        set_mtu("vcan1", static_cast<int>(CANFD_MTU));
        set_link("vcan1", true);
      } catch (...) {
      }
    }
  } restore;

  set_link("vcan1", false);
  try {
    (void)SocketCanBus::open("vcan1");
    FAIL("open(vcan1) succeeded on a down interface");
  } catch (const std::system_error& e) {
    INFO("what(): " << e.what());
    CHECK(e.code() == std::errc::network_down);
    CHECK_THAT(std::string(e.what()), Catch::Contains("ip link set up vcan1"));
  }
  CHECK_FALSE(SocketCanBus::interface_available("vcan1"));
  // The kernel flags the open socket with ENETDOWN: the next receive() reports it.
  CHECK_FALSE(old->receive().has_value());
  CHECK(sink->contains("vcan1: receive failed: Network is down", spdlog::level::warn));
  CHECK(old->send(classic(0x123, {1})) == std::errc::network_down);
  CHECK(old->counters().tx_dropped == 1);

  // Classic CAN only: MTU 16.
  set_mtu("vcan1", static_cast<int>(CAN_MTU));
  set_link("vcan1", true);
  auto now_classic = SocketCanBus::open("vcan1");
  CHECK_FALSE(now_classic->fd_capable());
  CHECK(now_classic->send(fd_frame(0x123, 12, true, false)) == BusErrc::FdNotSupported);
  // The socket opened while the MTU was 72 still thinks FD works; the kernel says no.
  CHECK(old->send(fd_frame(0x123, 12, true, false)) == BusErrc::FdNotSupported);

  // The old socket stays bound through the down/up and works again.
  send_ok(*old, classic(0x124, {2}));
  auto rx = next_frame(*peer);
  REQUIRE(rx.has_value());
  CHECK(rx->frame == classic(0x124, {2}));
}

// ======================================================= can-utils interop ==

TEST_CASE("candump -L prints exactly the frames SocketCanBus sent", "[socketcan][interop]") {
  auto bus = SocketCanBus::open("vcan0");
  REQUIRE(bus->fd_capable());
  auto candump = start_candump(*bus);

  const auto fdf = kernel_fd_flag();
  const std::string fd_flags_brs = fmt::format("{:X}", CANFD_BRS | fdf);
  const std::string fd_flags_esi_brs = fmt::format("{:X}", CANFD_BRS | CANFD_ESI | fdf);
  const std::string fd_flags_none = fmt::format("{:X}", fdf);
  std::string bytes64;
  for (int i = 0; i < 64; ++i) bytes64 += fmt::format("{:02X}", 0xA0 + i);

  const std::vector<std::pair<Frame, std::string>> cases = {
      {classic(0x123, {0xDE, 0xAD, 0xBE, 0xEF}), "vcan0 123#DEADBEEF"},
      {extended(0x12345678, {0x01}), "vcan0 12345678#01"},
      {extended(0x123, {0x11, 0x22}), "vcan0 00000123#1122"},
      {classic(0x7FF, {}), "vcan0 7FF#"},
      {classic(0x000, {0x01, 0x00}), "vcan0 000#0100"},
      {remote(0x123, 0), "vcan0 123#R"},
      {remote(0x5A1, 7), "vcan0 5A1#R7"},
      {remote(0x1ABCDE0F, 8, true), "vcan0 1ABCDE0F#R8"},
      {fd_frame(0x123, 12, true, false), "vcan0 123##" + fd_flags_brs + "A0A1A2A3A4A5A6A7A8A9AAAB"},
      {fd_frame(0x456, 0, false, false), "vcan0 456##" + fd_flags_none},
      {fd_frame(0x1F334455, 64, true, true, true), "vcan0 1F334455##" + fd_flags_esi_brs + bytes64},
  };
  for (const auto& [frame, line] : cases) send_ok(*bus, frame);

  const auto deadline = Clock::now() + 20s;
  for (const auto& [frame, expected] : cases) {
    INFO("sent " << describe(frame));
    auto line = next_candump_line(*candump, deadline);
    REQUIRE(line.has_value());
    CHECK(line->rest == expected);
    const auto stamp = std::chrono::microseconds(line->microseconds);
    CHECK(stamp <= wall_now() + 1s);
    CHECK(stamp >= wall_now() - 10s);
  }
}

TEST_CASE("SocketCanBus receives exactly what cansend sent, with the kernel timestamp candump prints",
          "[socketcan][interop]") {
  const std::string cansend = require_program("cansend");
  auto bus = SocketCanBus::open("vcan0");
  REQUIRE(bus->fd_capable());
  auto candump = start_candump(*bus);

  const auto fdf = kernel_fd_flag();
  std::string bytes64;
  for (int i = 0; i < 64; ++i) bytes64 += fmt::format("{:02X}", 0xA0 + i);
  Frame fd12 = fd_frame(0x123, 12, true, false);
  for (std::uint8_t i = 0; i < 12; ++i) fd12.data[i] = static_cast<std::uint8_t>(0xAA + 0x11 * (i % 6));

  struct Case {
    std::string cansend_arg;
    Frame expected;
    std::string candump_line;
  };
  const std::vector<Case> cases = {
      {"123#DEADBEEF", classic(0x123, {0xDE, 0xAD, 0xBE, 0xEF}), "vcan0 123#DEADBEEF"},
      {"12345678#01", extended(0x12345678, {0x01}), "vcan0 12345678#01"},
      {"00000123#11.22", extended(0x123, {0x11, 0x22}), "vcan0 00000123#1122"},
      {"7FF#", classic(0x7FF, {}), "vcan0 7FF#"},
      {"123#R", remote(0x123, 0), "vcan0 123#R"},
      {"5A1#R7", remote(0x5A1, 7), "vcan0 5A1#R7"},
      {"123##1AABBCCDDEEFFAABBCCDDEEFF", fd12,
       fmt::format("vcan0 123##{:X}AABBCCDDEEFFAABBCCDDEEFF", CANFD_BRS | fdf)},
      {"1F334455##3" + bytes64, fd_frame(0x1F334455, 64, true, true, true),
       fmt::format("vcan0 1F334455##{:X}{}", CANFD_BRS | CANFD_ESI | fdf, bytes64)},
  };

  const auto deadline = Clock::now() + 60s;
  for (const auto& c : cases) {
    INFO("cansend vcan0 " << c.cansend_arg);
    Child child({cansend, "vcan0", c.cansend_arg});
    const int status = child.wait(10s);
    INFO("cansend output: " << child.output());
    REQUIRE(status == 0);

    auto rx = next_frame(*bus);
    REQUIRE(rx.has_value());
    INFO("expected " << describe(c.expected) << ", received " << describe(rx->frame));
    CHECK(rx->frame == c.expected);

    auto line = next_candump_line(*candump, deadline);
    REQUIRE(line.has_value());
    CHECK(line->rest == c.candump_line);
    // The same skb reached both sockets: candump's microseconds are our nanoseconds, truncated.
    CHECK(line->microseconds == std::chrono::duration_cast<std::chrono::microseconds>(rx->timestamp).count());
  }
  CHECK(bus->counters().rx_frames == cases.size());
}

int main(int argc, char* argv[]) {
  const std::string reason = SocketCanBus::unavailable_reason("vcan0");
  if (!reason.empty()) {
    std::cerr << "test_socketcan: skipped, vcan0 is not usable here (run .ci/vcan-tests.sh for the vcan VM):\n  "
              << reason << '\n';
    return 77;  // CTest: SKIP_RETURN_CODE
  }
  return Catch::Session().run(argc, argv);
}
