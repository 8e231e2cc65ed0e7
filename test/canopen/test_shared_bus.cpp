// One bus connection shared by several nodes (canopen/shared_bus.hpp), on the
// sim: bus in virtual time: who gets which frame, in which order, and what a
// refused send or a lost upstream does to the endpoints.

#include <array>
#include <catch2/catch.hpp>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "canopen/shared_bus.hpp"
#include "canopen/sim_bus.hpp"
#include "canopen/sim_executor.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

// Who received what: (receiver, COB-ID), in the order the handlers ran.
using Log = std::vector<std::pair<std::string, std::uint32_t>>;

struct Watched {
  Watched(SimExecutor& executor, std::unique_ptr<Bus> b, std::string n, Log& log)
      : ex(executor), bus(std::move(b)), name(std::move(n)) {
    ex.watch(*bus, [this, &log](const RxFrame& rx) {
      log.emplace_back(name, rx.frame.id);
      if (on_frame) on_frame(rx.frame);
    });
  }
  ~Watched() { ex.unwatch(*bus); }
  SimExecutor& ex;
  std::unique_ptr<Bus> bus;
  std::string name;
  std::function<void(const Frame&)> on_frame;
};

std::vector<std::uint32_t> ids_of(const Log& log, const std::string& who) {
  std::vector<std::uint32_t> ids;
  for (const auto& [name, id] : log) {
    if (name == who) ids.push_back(id);
  }
  return ids;
}

// An upstream whose sends the test refuses, and whose link it can cut.
class Refusing final : public Bus {
 public:
  std::error_code send(const Frame&) override { return refuse; }
  std::optional<RxFrame> receive() override { return std::nullopt; }
  void set_ready_handler(std::function<void()> h) override { ready = std::move(h); }
  std::error_code set_filters(std::span<const Filter>) override { return {}; }
  bool fd_capable() const noexcept override { return false; }
  std::string interface_name() const override { return "refusing0"; }
  BusCounters counters() const override { return {}; }
  LinkState link_state() const noexcept override {
    return gone ? LinkState::Disconnected : LinkState::Up;
  }
  std::error_code error() const noexcept override {
    return gone ? make_error_code(BusErrc::Disconnected) : std::error_code{};
  }
  /// The link goes away (or comes back), and the executor is told, as a
  /// socket polls readable when its peer hangs up.
  void set_gone(bool on) {
    gone = on;
    if (ready) ready();
  }
  std::error_code refuse;
  bool gone = false;
  std::function<void()> ready;
};

}  // namespace

TEST_CASE("shared bus: every endpoint gets the upstream's frames, and an endpoint's frames reach the others and the bus but never itself",
          "[shared-bus]") {
  SimExecutor executor;
  SimBus sim(executor);
  Log log;
  Watched master(executor, sim.attach("master"), "master", log);
  SharedBus shared(executor, sim.attach("emu"));
  Watched a(executor, shared.attach(), "a", log);
  Watched b(executor, shared.attach(), "b", log);
  Watched c(executor, shared.attach(), "c", log);
  CHECK(shared.endpoints() == 3);
  CHECK(a.bus->interface_name() == "emu");

  REQUIRE_FALSE(master.bus->send(Frame::make(0x000, {0x01, 0x00})));  // NMT start all
  executor.run_for(10ms);
  for (const char* who : {"a", "b", "c"}) {
    INFO(who);
    CHECK(ids_of(log, who) == std::vector<std::uint32_t>{0x000});
  }

  log.clear();
  REQUIRE_FALSE(b.bus->send(Frame::make(0x182, {0x37, 0x06})));  // b's TPDO1
  executor.run_for(10ms);
  CHECK(ids_of(log, "a") == std::vector<std::uint32_t>{0x182});
  CHECK(ids_of(log, "c") == std::vector<std::uint32_t>{0x182});
  CHECK(ids_of(log, "b").empty());
  CHECK(ids_of(log, "master") == std::vector<std::uint32_t>{0x182});
  CHECK(b.bus->counters().tx_frames == 1);
  CHECK(a.bus->counters().rx_frames == 2);
}

TEST_CASE("shared bus: a frame sent in answer to another is behind it at every endpoint",
          "[shared-bus]") {
  SimExecutor executor;
  SimBus sim(executor);
  Log log;
  Watched master(executor, sim.attach("master"), "master", log);
  SharedBus shared(executor, sim.attach("emu"));
  Watched a(executor, shared.attach(), "a", log);
  Watched b(executor, shared.attach(), "b", log);
  Watched c(executor, shared.attach(), "c", log);
  // a answers an SDO request to node 1 at once, from inside its handler:
  // b comes before c in the delivery order, c must still see the request first.
  a.on_frame = [&](const Frame& f) {
    if (f.id == 0x601) REQUIRE_FALSE(a.bus->send(Frame::make(0x581, {0x43, 0x00, 0x10})));
  };
  REQUIRE_FALSE(master.bus->send(Frame::make(0x601, {0x40, 0x00, 0x10})));
  executor.run_for(10ms);
  CHECK(ids_of(log, "b") == std::vector<std::uint32_t>{0x601, 0x581});
  CHECK(ids_of(log, "c") == std::vector<std::uint32_t>{0x601, 0x581});
  CHECK(ids_of(log, "a") == std::vector<std::uint32_t>{0x601});
  CHECK(ids_of(log, "master") == std::vector<std::uint32_t>{0x581});
}

TEST_CASE("shared bus: each endpoint has its own filters", "[shared-bus]") {
  SimExecutor executor;
  SimBus sim(executor);
  Log log;
  Watched master(executor, sim.attach("master"), "master", log);
  SharedBus shared(executor, sim.attach("emu"));
  Watched a(executor, shared.attach(), "a", log);
  Watched b(executor, shared.attach(), "b", log);
  const std::array<Filter, 1> heartbeats{Filter{0x700, 0x780}};
  REQUIRE_FALSE(b.bus->set_filters(heartbeats));
  for (std::uint32_t id : {0x181u, 0x705u, 0x601u}) {
    REQUIRE_FALSE(master.bus->send(Frame::make(id, {0x05})));
  }
  executor.run_for(10ms);
  CHECK(ids_of(log, "a") == std::vector<std::uint32_t>{0x181, 0x705, 0x601});
  CHECK(ids_of(log, "b") == std::vector<std::uint32_t>{0x705});
  CHECK(b.bus->counters().rx_filtered == 2);
}

TEST_CASE("shared bus: a frame the upstream refuses reaches no one, error frames only who asks, and the link state is the upstream's",
          "[shared-bus]") {
  SimExecutor executor;
  auto upstream = std::make_unique<Refusing>();
  Refusing& up = *upstream;
  SharedBus shared(executor, std::move(upstream));
  Log log;
  Watched a(executor, shared.attach(), "a", log);
  Watched b(executor, shared.attach(), "b", log);

  up.refuse = BusErrc::TxQueueFull;
  CHECK(a.bus->send(Frame::make(0x181, {1})) == BusErrc::TxQueueFull);
  CHECK(a.bus->counters().tx_dropped == 1);
  Frame bad;
  bad.id = 0x800;  // 12 bits in a standard identifier
  CHECK(a.bus->send(bad) == BusErrc::InvalidFrame);
  Frame fd = Frame::make(0x181, {1});
  fd.set(FrameFlag::Fd);
  CHECK(a.bus->send(fd) == BusErrc::FdNotSupported);
  executor.run_for(10ms);
  CHECK(log.empty());

  up.refuse = {};
  Frame error;
  error.id = 0x040;  // CAN_ERR_BUSOFF
  error.len = 8;
  error.set(FrameFlag::Error);
  REQUIRE_FALSE(a.bus->send(error));
  executor.run_for(10ms);
  CHECK(log.empty());
  CHECK(b.bus->counters().error_frames == 1);
  REQUIRE_FALSE(b.bus->set_error_frames(true));
  REQUIRE_FALSE(a.bus->send(error));
  executor.run_for(10ms);
  CHECK(ids_of(log, "b") == std::vector<std::uint32_t>{0x040});

  CHECK(b.bus->link_state() == LinkState::Up);
  up.set_gone(true);
  CHECK(a.bus->link_state() == LinkState::Disconnected);
  CHECK(b.bus->error() == BusErrc::Disconnected);
}

TEST_CASE("shared bus: a change of the upstream's link reaches every endpoint's watch",
          "[shared-bus]") {
  SimExecutor executor;
  auto upstream = std::make_unique<Refusing>();
  Refusing& up = *upstream;
  SharedBus shared(executor, std::move(upstream));
  std::array<std::unique_ptr<Bus>, 2> endpoints{shared.attach(), shared.attach()};
  std::array<std::vector<LinkState>, 2> links;
  for (std::size_t i = 0; i < endpoints.size(); ++i) {
    executor.watch(
        *endpoints[i], [](const RxFrame&) {}, [&links, i](LinkState s) { links[i].push_back(s); });
  }
  executor.run_for(10ms);
  CHECK(links[0].empty());
  up.set_gone(true);
  executor.run_for(10ms);
  for (const auto& l : links) CHECK(l == std::vector<LinkState>{LinkState::Disconnected});
  up.set_gone(false);
  executor.run_for(10ms);
  for (const auto& l : links) CHECK(l == std::vector<LinkState>{LinkState::Disconnected, LinkState::Up});
  for (auto& e : endpoints) executor.unwatch(*e);
}

TEST_CASE("shared bus: a new upstream (a reconnect) keeps the endpoints", "[shared-bus]") {
  SimExecutor executor;
  SimBus first(executor);
  SimBus second(executor);
  Log log;
  Watched old_master(executor, first.attach("m1"), "m1", log);
  Watched new_master(executor, second.attach("m2"), "m2", log);
  SharedBus shared(executor, first.attach("emu"));
  Watched a(executor, shared.attach(), "a", log);

  shared.replace_upstream(second.attach("emu"));
  REQUIRE_FALSE(old_master.bus->send(Frame::make(0x080, {})));  // SYNC on the old bus
  REQUIRE_FALSE(new_master.bus->send(Frame::make(0x000, {0x81, 0x00})));
  executor.run_for(10ms);
  CHECK(ids_of(log, "a") == std::vector<std::uint32_t>{0x000});
  REQUIRE_FALSE(a.bus->send(Frame::make(0x701, {0x00})));  // boot-up after the reset
  executor.run_for(10ms);
  CHECK(ids_of(log, "m2") == std::vector<std::uint32_t>{0x701});
  CHECK(ids_of(log, "m1").empty());
}
