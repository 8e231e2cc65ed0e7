// ReconnectingBus (canopen/reconnecting_bus.hpp) against real ipc: hubs: the
// hub goes away, the endpoint waits 50 ms, 100 ms, 200 ms, ... (here capped
// at 200 ms) between attempts, and attaches to the hub that serves the path
// again, with its filters; through a RealTimeExecutor frames flow again. Waits
// are for conditions (poll on the descriptor), each bounded.

#include <poll.h>
#include <stdlib.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "canopen/ipc_bus.hpp"
#include "canopen/ipc_hub.hpp"
#include "canopen/realtime_executor.hpp"
#include "canopen/reconnecting_bus.hpp"
#include "support/test_sink.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

struct TempDir {
  TempDir() {
    char name[] = "/tmp/ds402-reconnect-XXXXXX";
    REQUIRE(::mkdtemp(name) != nullptr);
    path = name;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::string path;
};

std::unique_ptr<IpcHub> serve(const std::string& path) {
  IpcHub::Options o;
  o.socket_path = path;
  auto hub = std::make_unique<IpcHub>(o, test_support::null_logger());
  hub->start();
  return hub;
}

bool readable(int fd, int ms = 5000) {
  pollfd p{fd, POLLIN, 0};
  return ::poll(&p, 1, ms) > 0;
}

// Receives on `bus` until `done` holds or 5 s passed.
template <class Done>
bool pump(ReconnectingBus& bus, Done done) {
  const auto limit = std::chrono::steady_clock::now() + 5s;
  while (!done()) {
    if (std::chrono::steady_clock::now() > limit)
      return false;
    if (readable(bus.fd(), 100))
      (void)bus.receive();
  }
  return true;
}

}  // namespace

TEST_CASE(
    "ReconnectingBus: the hub goes away, attempts back off 50, 100, 200, 200 ms, the new hub is "
    "attached to",
    "[ipc][reconnect]") {
  TempDir dir;
  const std::string path = dir.path + "/r.sock";
  auto hub = serve(path);
  auto [logger, sink] = test_support::capturing_logger("reconnect");
  ReconnectingBus bus([path] { return IpcBus::connect(path); }, {50ms, 200ms}, logger);
  const Filter only_0x181{.id = 0x181, .mask = 0x7FF};
  REQUIRE_FALSE(bus.set_filters(std::span<const Filter>(&only_0x181, 1)));
  CHECK(bus.link_state() == LinkState::Up);
  CHECK(bus.backoff() == 0ms);
  const int fd = bus.fd();

  hub.reset();  // the hub's process ends
  REQUIRE(pump(bus, [&] { return bus.link_state() != LinkState::Up; }));
  CHECK(bus.link_state() == LinkState::Down);  // usable: it carries frames again once back
  CHECK(bus.error() == BusErrc::Disconnected);
  CHECK(bus.send(Frame::make(0x181, {1})) == BusErrc::Disconnected);
  CHECK(bus.fd() == fd);  // one descriptor for the executor, whatever the connection
  CHECK(sink->contains("the bus went away"));

  // No hub: each failed attempt doubles the wait, up to the maximum.
  std::vector<std::chrono::milliseconds> waits{bus.backoff()};
  while (waits.size() < 4) {
    REQUIRE(readable(bus.fd()));  // the back-off timer
    CHECK_FALSE(bus.receive());
    if (bus.backoff() != waits.back() || waits.back() == 200ms)
      waits.push_back(bus.backoff());
  }
  CHECK(waits == std::vector<std::chrono::milliseconds>{50ms, 100ms, 200ms, 200ms});
  CHECK(bus.reconnects() == 0);

  hub = serve(path);
  REQUIRE(pump(bus, [&] { return bus.link_state() == LinkState::Up; }));
  CHECK(bus.reconnects() == 1);
  CHECK(bus.backoff() == 0ms);
  CHECK(sink->contains("reconnected after"));
  auto peer = IpcBus::connect(path);
  // Frames both ways, and the filter is the new connection's too.
  std::optional<RxFrame> got;
  REQUIRE_FALSE(peer->send(Frame::make(0x182, {2})));
  REQUIRE_FALSE(peer->send(Frame::make(0x181, {3})));
  const auto limit = std::chrono::steady_clock::now() + 5s;
  while (!got && std::chrono::steady_clock::now() < limit) {
    if (readable(bus.fd(), 100))
      got = bus.receive();  // 0x182 does not pass the filter
  }
  REQUIRE(got);
  CHECK(got->frame.id == 0x181);
  REQUIRE_FALSE(bus.send(Frame::make(0x201, {4})));
  REQUIRE(readable(peer->fd()));
  const auto echo = peer->receive();
  REQUIRE(echo);
  CHECK(echo->frame.id == 0x201);
}

TEST_CASE(
    "ReconnectingBus on a RealTimeExecutor: frames flow again after the hub restarts, the watch "
    "is told Down and Up",
    "[ipc][reconnect]") {
  TempDir dir;
  const std::string path = dir.path + "/x.sock";
  auto hub = serve(path);
  RealTimeExecutor executor;
  ReconnectingBus bus([path] { return IpcBus::connect(path); }, {}, test_support::null_logger());
  std::vector<std::uint32_t> ids;
  std::vector<LinkState> links;  // Executor::watch's on_link, as the executor reports it
  executor.watch(
      bus, [&](const RxFrame& rx) { ids.push_back(rx.frame.id); },
      [&](LinkState state) { links.push_back(state); });
  const auto run_until = [&](auto done) {
    const auto limit = std::chrono::steady_clock::now() + 5s;
    while (!done() && std::chrono::steady_clock::now() < limit)
      executor.run_for(20ms);
    return done();
  };
  {
    auto peer = IpcBus::connect(path);
    REQUIRE_FALSE(peer->send(Frame::make(0x701, {0x05})));
    REQUIRE(run_until([&] { return ids.size() == 1; }));
  }
  CHECK(links.empty());
  hub.reset();
  REQUIRE(run_until([&] { return !links.empty(); }));  // nothing sent: the hang-up alone tells
  CHECK(links == std::vector<LinkState>{LinkState::Down});
  CHECK(bus.link_state() == LinkState::Down);
  hub = serve(path);
  REQUIRE(run_until([&] { return links.size() == 2; }));
  CHECK(links.back() == LinkState::Up);
  CHECK(bus.link_state() == LinkState::Up);
  auto peer = IpcBus::connect(path);
  REQUIRE_FALSE(peer->send(Frame::make(0x702, {0x05})));
  REQUIRE(run_until([&] { return ids.size() == 2; }));
  CHECK(ids.back() == 0x702);
  executor.unwatch(bus);
}

TEST_CASE(
    "ReconnectingBus on a RealTimeExecutor: a loss found by a send is reported before the reconnect",
    "[ipc][reconnect]") {
  // A send that finds the hub gone drops the connection (and its descriptor
  // from the epoll set) at once; the executor must still hear of it, not only
  // when the reconnect timer fires after the link is back (a 50 ms outage the
  // drives of a shared connection never saw, issue 20's hub restart).
  TempDir dir;
  const std::string path = dir.path + "/s.sock";
  auto hub = serve(path);
  RealTimeExecutor executor;
  ReconnectingBus bus([path] { return IpcBus::connect(path); }, {500ms, 2s}, test_support::null_logger());
  std::vector<LinkState> links;
  executor.watch(
      bus, [](const RxFrame&) {}, [&](LinkState state) { links.push_back(state); });
  executor.run_for(20ms);
  hub.reset();
  // The send finds the hub gone before the executor has looked at the hang-up.
  const auto limit = std::chrono::steady_clock::now() + 2s;
  while (bus.link_state() == LinkState::Up && std::chrono::steady_clock::now() < limit)
    (void)bus.send(Frame::make(0x181, {1}));
  REQUIRE(bus.link_state() == LinkState::Down);
  // Well before the first reconnect attempt (500 ms): the executor reports Down.
  const auto start = std::chrono::steady_clock::now();
  while (links.empty() && std::chrono::steady_clock::now() - start < 300ms)
    executor.run_for(10ms);
  CHECK(links == std::vector<LinkState>{LinkState::Down});
  executor.unwatch(bus);
}
