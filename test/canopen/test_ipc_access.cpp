// Who may use an ipc: bus (canopen/ipc_access.hpp): the socket folder, the
// peers' credentials (SO_PEERCRED) both ways, the hub's client limit. The
// tests that need a second user run as root (CTest here does) and switch a
// forked child to uid 65534 (nobody); as another user they say why they skip.

#include <grp.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include <catch2/catch.hpp>

#include "canopen/bus.hpp"
#include "canopen/ipc_bus.hpp"
#include "canopen/ipc_hub.hpp"
#include "support/ipc_test_support.hpp"
#include "support/test_sink.hpp"

using namespace canopen;
using test_support::receive_one;
using test_support::TempDir;

namespace {

constexpr uid_t kNobody = 65534;

IpcHub::Options hub_options(const std::string& path) {
  IpcHub::Options o;
  o.socket_path = path;
  return o;
}

// The what() of the system_error `f` throws with `code`; fails the test otherwise.
template <typename F>
std::string refusal_of(F&& f, BusErrc code) {
  try {
    f();
  } catch (const std::system_error& e) {
    CHECK(e.code() == code);
    return e.what();
  }
  FAIL("no refusal");
  return {};
}

// A bound socket's path for a raw (non-IpcBus) peer.
sockaddr_un address_of(const std::string& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
  return a;
}

// Reads what the child wrote into `fd` until it closes it (bounded by the poll).
std::string read_all(int fd) {
  std::string out;
  std::array<char, 1024> buffer{};
  while (test_support::wait_for(fd, POLLIN)) {
    const ssize_t n = ::read(fd, buffer.data(), buffer.size());
    if (n <= 0) break;
    out.append(buffer.data(), static_cast<std::size_t>(n));
  }
  return out;
}

int exit_status(pid_t pid) {
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// setuid(2) straight to the kernel: in a forked child only async-signal-safe calls.
bool become(uid_t uid, gid_t gid) {
  return ::syscall(SYS_setgroups, 0, nullptr) == 0 && ::syscall(SYS_setgid, gid) == 0 &&
         ::syscall(SYS_setuid, uid) == 0;
}

}  // namespace

TEST_CASE("ipc: a socket folder others may write to (mode 0777) is refused by the hub and by its clients",
          "[ipc][access]") {
  TempDir dir;
  const auto folder = dir.path() / "open";
  REQUIRE(::mkdir(folder.c_str(), 0700) == 0);
  REQUIRE(::chmod(folder.c_str(), 0777) == 0);
  const std::string path = (folder / "bus.sock").string();

  const std::string hub_says = refusal_of(
      [&] { IpcHub hub(hub_options(path), test_support::null_logger()); }, BusErrc::UnsafeFolder);
  CHECK_THAT(hub_says, Catch::Contains(folder.string()) && Catch::Contains("mode is 0777") &&
                           Catch::Contains("writable by its group and others") &&
                           Catch::Contains("chmod go-w"));
  CHECK_FALSE(std::filesystem::exists(path));

  // A hub that started while the folder was safe; then the folder is opened
  // to others: a client refuses it before it connects.
  REQUIRE(::chmod(folder.c_str(), 0700) == 0);
  IpcHub hub(hub_options(path), test_support::null_logger());
  hub.start();
  CHECK(IpcBus::connect(path));
  REQUIRE(::chmod(folder.c_str(), 0777) == 0);
  CHECK_THAT(refusal_of([&] { IpcBus::connect(path); }, BusErrc::UnsafeFolder),
             Catch::Contains("mode is 0777"));
  REQUIRE(::chmod(folder.c_str(), 0720) == 0);
  CHECK_THAT(refusal_of([&] { IpcBus::connect(path); }, BusErrc::UnsafeFolder),
             Catch::Contains("mode is 0720, writable by its group,"));

  // /tmp itself is root's and sticky: nobody can take another user's socket
  // there, so a socket directly in it is accepted.
  struct stat st {};
  REQUIRE(::stat("/tmp", &st) == 0);
  if (st.st_uid == 0 && (st.st_mode & S_ISVTX) != 0) {
    const std::string in_tmp =
        "/tmp/ds402-access-test-" + std::to_string(::getpid()) + ".sock";
    IpcHub tmp_hub(hub_options(in_tmp), test_support::null_logger());
    tmp_hub.start();
    CHECK(IpcBus::connect(in_tmp));
  }
}

TEST_CASE("ipc: a socket folder owned by another user is refused by the hub and by its clients",
          "[ipc][access]") {
  if (::geteuid() != 0) {
    WARN("skipped: giving a folder to another user needs root (chown); this runs as uid "
         << ::geteuid());
    return;
  }
  TempDir dir;
  const auto folder = dir.path() / "theirs";
  REQUIRE(::mkdir(folder.c_str(), 0700) == 0);
  REQUIRE(::chown(folder.c_str(), kNobody, kNobody) == 0);
  const std::string path = (folder / "bus.sock").string();
  const std::string says = refusal_of(
      [&] { IpcHub hub(hub_options(path), test_support::null_logger()); }, BusErrc::UnsafeFolder);
  CHECK_THAT(says, Catch::Contains(folder.string()) && Catch::Contains("belongs to uid 65534") &&
                       Catch::Contains("not to the user uid 0") &&
                       Catch::Contains("DS402_IPC_DIR"));

  REQUIRE(::chown(folder.c_str(), 0, 0) == 0);
  IpcHub hub(hub_options(path), test_support::null_logger());
  hub.start();
  REQUIRE(::chown(folder.c_str(), kNobody, kNobody) == 0);
  CHECK_THAT(refusal_of([&] { IpcBus::connect(path); }, BusErrc::UnsafeFolder),
             Catch::Contains("belongs to uid 65534"));
  CHECK(hub.stats().connects == 0);
}

TEST_CASE("ipc: a hub run by another user is refused by its clients (SO_PEERCRED)",
          "[ipc][access]") {
  if (::geteuid() != 0) {
    WARN("skipped: an impostor of another user needs root to switch a child to uid 65534; this "
         "runs as uid "
         << ::geteuid());
    return;
  }
  TempDir dir;
  const std::string path = dir / "bus.sock";
  // The impostor: binds the path (as the folder's owner could after renaming
  // the real hub's socket away), becomes uid 65534, and listens: the
  // credentials a client sees are those of listen().
  int ready[2];
  int hold[2];
  REQUIRE(::pipe(ready) == 0);
  REQUIRE(::pipe(hold) == 0);
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::close(ready[0]);
    ::close(hold[1]);
    const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET, 0);
    const sockaddr_un a = address_of(path);
    if (fd < 0 || ::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 ||
        !become(kNobody, kNobody) || ::listen(fd, 8) != 0) {
      ::_exit(2);
    }
    const char ok = 'y';
    if (::write(ready[1], &ok, 1) != 1) ::_exit(3);
    char c = 0;
    [[maybe_unused]] const auto n = ::read(hold[0], &c, 1);  // until the parent lets go
    ::_exit(0);
  }
  ::close(ready[1]);
  ::close(hold[0]);
  char c = 0;
  REQUIRE(test_support::wait_for(ready[0], POLLIN));
  REQUIRE(::read(ready[0], &c, 1) == 1);

  const std::string says = refusal_of([&] { IpcBus::connect(path); }, BusErrc::PeerRefused);
  CHECK_THAT(says, Catch::Contains(path) && Catch::Contains("runs as uid 65534") &&
                       Catch::Contains("pid " + std::to_string(child)) &&
                       Catch::Contains("impersonating") &&
                       Catch::Contains("ipc:NAME?group=GROUP"));
  ::close(hold[1]);
  ::close(ready[0]);
  CHECK(exit_status(child) == 0);
}

TEST_CASE("ipc: the hub refuses a client run by another user, tells it why and logs it",
          "[ipc][access]") {
  if (::geteuid() != 0) {
    WARN("skipped: a client of another user needs root to switch a child to uid 65534; this "
         "runs as uid "
         << ::geteuid());
    return;
  }
  TempDir dir;
  // Reachable by everyone: only the credential check stands in the way.
  REQUIRE(::chmod(dir.path().c_str(), 0711) == 0);
  const std::string path = dir / "bus.sock";
  auto [logger, sink] = test_support::capturing_logger();
  auto options = hub_options(path);
  options.mode = 0666;
  IpcHub hub(options, logger);
  hub.start();

  // Two children of uid 65534: one of a group the bus is not shared with,
  // one of the group it is (below). Each writes what the hub sent it.
  const auto visit = [&](gid_t gid) {
    int out[2];
    REQUIRE(::pipe(out) == 0);
    const pid_t child = ::fork();
    REQUIRE(child >= 0);
    if (child == 0) {
      ::close(out[0]);
      if (!become(kNobody, gid)) ::_exit(2);
      const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET, 0);
      const sockaddr_un a = address_of(path);
      if (fd < 0 || ::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
        ::_exit(3);
      }
      // A frame, so that a served client gets an answer to wait for: the hub
      // forwards it to the parent's client.
      std::array<std::uint8_t, 16> frame{0x81, 0x01, 0, 0, 1, 0, 0, 0, 0x42};
      [[maybe_unused]] const auto sent = ::send(fd, frame.data(), frame.size(), MSG_NOSIGNAL);
      std::array<char, 600> packet{};
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, test_support::kIpcWaitMs) <= 0) ::_exit(4);
      // The hub hung up with our frame unread: the kernel says ECONNRESET
      // once, before the packet the hub wrote.
      ssize_t n = -1;
      do {
        n = ::recv(fd, packet.data(), packet.size(), 0);
      } while (n < 0 && (errno == ECONNRESET || errno == EINTR));
      if (n > 0 && ::write(out[1], packet.data(), static_cast<std::size_t>(n)) != n) ::_exit(5);
      ::_exit(n == 0 ? 6 : 0);  // 6: hung up without a word
    }
    ::close(out[1]);
    std::string got = read_all(out[0]);
    ::close(out[0]);
    const int status = exit_status(child);
    return std::pair{status, got};
  };

  auto own = IpcBus::connect(path);
  const auto [status, got] = visit(kNobody);
  CHECK(status == 0);
  CHECK_THAT(got, Catch::StartsWith("ds402-ipc refused (peer): ") &&
                      Catch::Contains("serves only the user uid 0") &&
                      Catch::Contains("runs as uid 65534") &&
                      Catch::Contains("ipc:NAME?group=GROUP"));
  const auto stats = hub.stats();
  CHECK(stats.refused_peers == 1);
  CHECK(stats.connects == 1);
  CHECK(sink->contains("refused a client run by uid 65534", spdlog::level::warn));
  // Its frame never reached the bus: the parent's client saw nothing of it.
  CHECK_FALSE(own->receive());
}

TEST_CASE("ipc: ?group= shares the bus with the members of a group", "[ipc][access]") {
  TempDir dir;
  const std::string path = dir / "bus.sock";
  CHECK_THROWS_WITH(IpcBus::connect(path, IpcAccess{"no-such-group-ds402"}),
                    Catch::Contains("?group=no-such-group-ds402: there is no such group"));
  auto bad = hub_options(path);
  bad.access.group = "no-such-group-ds402";
  CHECK_THROWS_AS(IpcHub(bad, test_support::null_logger()), std::invalid_argument);

  // This process's own group: the socket becomes 0660 of that group.
  const group* own = ::getgrgid(::getegid());
  REQUIRE(own != nullptr);
  const std::string name = own->gr_name;
  const gid_t gid = own->gr_gid;
  auto options = hub_options(path);
  options.access.group = name;
  IpcHub hub(options, test_support::null_logger());
  hub.start();
  struct stat st {};
  REQUIRE(::stat(path.c_str(), &st) == 0);
  CHECK((st.st_mode & 0777) == 0660);
  CHECK(st.st_gid == gid);
  auto a = IpcBus::connect(path, IpcAccess{name});
  auto b = IpcBus::connect(path);
  REQUIRE_FALSE(a->send(Frame::make(0x181, {1})));
  auto rx = receive_one(*b);
  REQUIRE(rx);
  CHECK(rx->frame.id == 0x181);

  if (::geteuid() != 0) {
    WARN("skipped the part with a second user: it needs root; this runs as uid " << ::geteuid());
    return;
  }
  // uid 65534 in that group is served; the hub's folder must let it in.
  REQUIRE(::chmod(dir.path().c_str(), 0711) == 0);
  int out[2];
  REQUIRE(::pipe(out) == 0);
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::close(out[0]);
    if (!become(kNobody, gid)) ::_exit(2);
    const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET, 0);
    const sockaddr_un addr = address_of(path);
    if (fd < 0 || ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
      ::_exit(3);
    }
    std::array<std::uint8_t, 16> frame{0x82, 0x01, 0, 0, 1, 0, 0, 0, 0x43};
    if (::send(fd, frame.data(), frame.size(), MSG_NOSIGNAL) != 16) ::_exit(4);
    std::array<char, 600> packet{};
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, test_support::kIpcWaitMs) <= 0) ::_exit(5);
    const ssize_t n = ::recv(fd, packet.data(), packet.size(), 0);
    ::_exit(n == 16 ? 0 : 6);  // the frame a sends below, not a refusal
  }
  ::close(out[1]);
  rx = receive_one(*b);  // the child's frame: it was served
  REQUIRE(rx);
  CHECK(rx->frame.id == 0x182);
  REQUIRE_FALSE(a->send(Frame::make(0x183, {2})));
  CHECK(exit_status(child) == 0);
  ::close(out[0]);
  CHECK(hub.stats().refused_peers == 0);
}

TEST_CASE("ipc: a full hub refuses with the reason and the option to raise, logs once per burst, and serves again when a client leaves",
          "[ipc][access]") {
  TempDir dir;
  const std::string path = dir / "full.sock";
  auto [logger, sink] = test_support::capturing_logger();
  auto options = hub_options(path);
  options.max_clients = 3;
  IpcHub hub(options, logger);
  hub.start();
  std::vector<std::unique_ptr<IpcBus>> served;
  for (int i = 0; i < 3; ++i) served.push_back(IpcBus::connect(path));
  // The third one's frame reaches the first two: all three are served.
  REQUIRE_FALSE(served[2]->send(Frame::make(0x701, {0x05})));
  REQUIRE(receive_one(*served[0]));
  REQUIRE(receive_one(*served[1]));

  constexpr int kRefused = 50;
  for (int i = 0; i < kRefused; ++i) {
    INFO("connection " << i);
    auto extra = IpcBus::connect(path);  // the kernel queues it; the hub then says no
    CHECK_FALSE(receive_one(*extra));
    CHECK(extra->link_state() == LinkState::Disconnected);
    CHECK(extra->error() == BusErrc::HubFull);
    CHECK_THAT(extra->error().message(), Catch::Contains("--max-clients"));
    CHECK_THAT(extra->refusal(), Catch::StartsWith("ds402-ipc refused (full): ") &&
                                     Catch::Contains("its limit of 3 clients") &&
                                     Catch::Contains("ds402-can hub --max-clients N") &&
                                     Catch::Contains("--hub-max-clients N"));
  }
  auto stats = hub.stats();
  CHECK(stats.refused_full == kRefused);
  CHECK(stats.clients.size() == 3);
  std::size_t full_lines = 0;
  for (const auto& line : sink->lines()) {
    if (line.text.find("the hub is full") != std::string::npos) ++full_lines;
  }
  // One line for the burst (a summary follows only after two seconds of it).
  CHECK(full_lines == 1);

  // One leaves: the next is served.
  served.erase(served.begin());
  REQUIRE_FALSE(served[0]->send(Frame::make(0x702, {0x05})));
  REQUIRE(receive_one(*served[1]));  // the hub has seen the departure by now
  served.push_back(IpcBus::connect(path));
  REQUIRE_FALSE(served[2]->send(Frame::make(0x703, {0x05})));
  auto rx = receive_one(*served[0]);
  REQUIRE(rx);
  CHECK(rx->frame.id == 0x703);
  CHECK(hub.stats().refused_full == kRefused);
}
