// ServiceDriver: engines on a bus and an executor, one timer at the earliest deadline.

#include <catch2/catch.hpp>
#include <deque>
#include <functional>
#include <vector>

#include "canopen/service_driver.hpp"
#include "canopen/sim_bus.hpp"
#include "support/test_sink.hpp"
#include "support/virtual_time.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

using test_support::at;

// A scriptable engine that records how it was called.
class FakeService final : public Service {
 public:
  std::optional<TimePoint> deadline;
  std::function<void(TimePoint, FrameSink&)> when_due;  // default: clear the deadline
  std::function<void(const Frame&, TimePoint, FrameSink&)> when_frame;  // default: nothing
  std::vector<TimePoint> on_time_calls;
  std::vector<std::pair<std::uint32_t, TimePoint>> frames;
  std::vector<std::pair<LinkState, TimePoint>> links;

  void on_frame(const Frame& f, TimePoint now, FrameSink& out) override {
    frames.emplace_back(f.id, now);
    if (when_frame)
      when_frame(f, now, out);
  }
  void on_time(TimePoint now, FrameSink& out) override {
    on_time_calls.push_back(now);
    if (when_due) {
      when_due(now, out);
    } else {
      deadline.reset();
    }
  }
  std::optional<TimePoint> next_deadline() const override { return deadline; }
  void on_link_change(LinkState state, TimePoint now, FrameSink&) override {
    links.emplace_back(state, now);
  }
};

// A bus whose send() always fails, to see the driver count and log it.
class RefusingBus final : public Bus {
 public:
  std::error_code send(const Frame&) override { return BusErrc::TxQueueFull; }
  std::optional<RxFrame> receive() override { return std::nullopt; }
  std::error_code set_filters(std::span<const Filter>) override { return {}; }
  bool fd_capable() const noexcept override { return false; }
  std::string interface_name() const override { return "refuse0"; }
  BusCounters counters() const override { return {}; }
  void set_ready_handler(std::function<void()> h) override { ready = std::move(h); }
  LinkState link_state() const noexcept override { return link; }
  std::function<void()> ready;
  LinkState link = LinkState::Up;
};

struct Rig {
  SimExecutor ex;
  SimBus sim{ex};
  std::unique_ptr<Bus> node = sim.attach("node");
  std::unique_ptr<Bus> peer = sim.attach("peer");
  std::vector<std::pair<Frame, TimePoint>> peer_got;
  Rig() {
    ex.watch(*peer, [this](const RxFrame& rx) { peer_got.emplace_back(rx.frame, ex.now()); });
  }
  ~Rig() { ex.unwatch(*peer); }
  std::vector<std::uint32_t> peer_ids() const {
    std::vector<std::uint32_t> v;
    for (const auto& [f, t] : peer_got)
      v.push_back(f.id);
    return v;
  }
};

}  // namespace

TEST_CASE("ServiceDriver arms one timer at the earliest deadline and wakes only due engines",
          "[driver]") {
  Rig rig;
  FakeService a;
  FakeService b;
  a.deadline = at(5ms);
  b.deadline = at(3ms);
  b.when_due = [&](TimePoint now, FrameSink&) { b.deadline = now + 10ms; };
  ServiceDriver driver(rig.ex, *rig.node, test_support::null_logger());
  CHECK_FALSE(driver.armed_deadline());
  driver.add(a);
  CHECK(driver.armed_deadline() == at(5ms));
  driver.add(b);
  CHECK(driver.armed_deadline() == at(3ms));
  CHECK(rig.ex.pending() == 1);  // exactly one timer

  rig.ex.run_until(at(3ms));
  CHECK(b.on_time_calls == std::vector<TimePoint>{at(3ms)});
  CHECK(a.on_time_calls.empty());
  CHECK(driver.armed_deadline() == at(5ms));
  CHECK(rig.ex.pending() == 1);

  rig.ex.run_until(at(5ms));
  CHECK(a.on_time_calls == std::vector<TimePoint>{at(5ms)});
  CHECK(driver.armed_deadline() == at(13ms));  // a has none now; b's next

  rig.ex.run_until(at(30ms));
  CHECK(b.on_time_calls == std::vector<TimePoint>{at(3ms), at(13ms), at(23ms)});
  CHECK(driver.armed_deadline() == at(33ms));
  CHECK(rig.ex.pending() == 1);
}

TEST_CASE("ServiceDriver re-arms on poke, add and remove", "[driver]") {
  Rig rig;
  FakeService a;
  ServiceDriver driver(rig.ex, *rig.node, test_support::null_logger());
  driver.add(a);
  CHECK_FALSE(driver.armed_deadline());
  CHECK(rig.ex.pending() == 0);

  a.deadline = at(7ms);  // the application called into the engine directly
  CHECK_FALSE(driver.armed_deadline());
  driver.poke();
  CHECK(driver.armed_deadline() == at(7ms));
  a.deadline = at(2ms);
  driver.poke();
  CHECK(driver.armed_deadline() == at(2ms));
  a.deadline = at(9ms);  // later: the earlier timer is cancelled, not left to fire
  driver.poke();
  CHECK(driver.armed_deadline() == at(9ms));
  CHECK(rig.ex.pending() == 1);
  driver.add(a);  // again: no change, no double dispatch
  driver.remove(a);
  CHECK_FALSE(driver.armed_deadline());
  CHECK(rig.ex.pending() == 0);
  rig.ex.run_until(at(20ms));
  CHECK(a.on_time_calls.empty());
}

TEST_CASE("ServiceDriver hands received frames to every engine and sends what they emit",
          "[driver]") {
  Rig rig;
  FakeService a;
  FakeService b;
  // b answers an SDO request as a server would, and wants a timeout 1 s later.
  b.when_frame = [&](const Frame& f, TimePoint now, FrameSink& out) {
    if (f.id == 0x601) {
      out.send(Frame::make(0x581, {0x4B, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00}));
      b.deadline = now + 1s;
    }
  };
  ServiceDriver driver(rig.ex, *rig.node, test_support::null_logger());
  driver.add(a);
  driver.add(b);

  rig.ex.schedule_at(at(1ms), [&] {
    REQUIRE(!rig.peer->send(Frame::make(0x601, {0x40, 0x00, 0x10, 0x00})));
  });
  rig.ex.run_until(at(10ms));
  const auto request_end =
      at(1ms) +
      rig.sim.bit_time(SimBus::frame_bits(Frame::make(0x601, {0x40, 0x00, 0x10, 0x00})) - 3);
  CHECK(a.frames == std::vector<std::pair<std::uint32_t, TimePoint>>{{0x601, request_end}});
  CHECK(b.frames == a.frames);
  CHECK(rig.peer_ids() == std::vector<std::uint32_t>{0x581});
  CHECK(driver.armed_deadline() == request_end + 1s);

  SECTION("error message frames are not handed on") {
    // A bus on which every attempt is corrupted, with error frames enabled on
    // the driver's endpoint: it receives only CAN_ERR_PROT error frames.
    SimExecutor ex2;
    SimBusOptions opt;
    opt.corrupt_probability = 1.0;
    SimBus noisy(ex2, opt);
    auto n1 = noisy.attach("n1");
    auto n2 = noisy.attach("n2");
    REQUIRE(!n1->set_error_frames(true));
    FakeService d;
    {
      ServiceDriver d2(ex2, *n1, test_support::null_logger());
      d2.add(d);
      ex2.schedule_at(TimePoint{}, [&] { REQUIRE(!n2->send(Frame::make(kCobIdSync, {}))); });
      ex2.run_until(at(1s));
      CHECK(n1->counters().error_frames == SimBus::kMaxTransmitAttempts);
      CHECK(n1->counters().rx_frames == SimBus::kMaxTransmitAttempts);  // they were received...
    }
    CHECK(d.frames.empty());  // ... and not handed to the engine
  }
}

TEST_CASE("ServiceDriver keeps the order of frames emitted at the same virtual time", "[driver]") {
  Rig rig;
  FakeService a;
  FakeService b;
  a.deadline = at(4ms);
  b.deadline = at(4ms);
  // Descending identifiers: arbitration would reorder them if they competed;
  // from one node they leave in the order they were emitted.
  a.when_due = [&](TimePoint, FrameSink& out) {
    out.send(Frame::make(0x704, {0x05}));
    out.send(Frame::make(0x603, {}));
    a.deadline.reset();
  };
  b.when_due = [&](TimePoint, FrameSink& out) {
    out.send(Frame::make(0x502, {}));
    out.send(Frame::make(0x181, {}));
    b.deadline.reset();
  };
  ServiceDriver driver(rig.ex, *rig.node, test_support::null_logger());
  driver.add(a);
  driver.add(b);
  rig.ex.run_until(at(10ms));
  CHECK(a.on_time_calls == std::vector<TimePoint>{at(4ms)});
  CHECK(b.on_time_calls == std::vector<TimePoint>{at(4ms)});
  CHECK(rig.peer_ids() == std::vector<std::uint32_t>{0x704, 0x603, 0x502, 0x181});
  CHECK(driver.failed_sends() == 0);
}

TEST_CASE("ServiceDriver counts and logs a failed send, never throws", "[driver]") {
  SimExecutor ex;
  RefusingBus bus;
  auto [logger, sink] = test_support::capturing_logger();
  FakeService a;
  a.deadline = at(1ms);
  a.when_due = [&](TimePoint, FrameSink& out) {
    for (int i = 0; i < 5; ++i)
      out.send(Frame::make(0x181, {static_cast<std::uint8_t>(i)}));
    a.deadline.reset();
  };
  ServiceDriver driver(ex, bus, logger);
  driver.add(a);
  CHECK_NOTHROW(ex.run_until(at(2ms)));
  CHECK(driver.failed_sends() == 5);
  CHECK(sink->contains("refuse0: could not send frame 181", spdlog::level::warn));
  CHECK(sink->contains("transmit queue full"));
  CHECK(sink->contains("(1 failed send so far)", spdlog::level::warn));
  CHECK(sink->contains("(4 failed sends so far)", spdlog::level::warn));
  CHECK_FALSE(sink->contains("(3 failed sends so far)", spdlog::level::warn));  // rate-limited
  CHECK(sink->contains("(3 failed sends so far)", spdlog::level::debug));
  // The application's own sends through sink() are treated alike.
  driver.sink().send(Frame::make(0x000, {0x01, 0x00}));
  CHECK(driver.failed_sends() == 6);
}

TEST_CASE("ServiceDriver tolerates an engine removed from inside a callback", "[driver]") {
  Rig rig;
  FakeService a;
  FakeService b;
  ServiceDriver driver(rig.ex, *rig.node, test_support::null_logger());
  a.when_frame = [&](const Frame&, TimePoint, FrameSink&) { driver.remove(b); };
  driver.add(a);
  driver.add(b);
  rig.ex.schedule_at(at(1ms), [&] { REQUIRE(!rig.peer->send(Frame::make(0x000, {0x01, 0x00}))); });
  rig.ex.schedule_at(at(2ms), [&] { REQUIRE(!rig.peer->send(Frame::make(0x080, {}))); });
  rig.ex.run_until(at(5ms));
  CHECK(a.frames.size() == 2);
  CHECK(b.frames.empty());
}

TEST_CASE("ServiceDriver does not spin on an engine whose deadline never moves", "[driver]") {
  Rig rig;
  auto [logger, sink] = test_support::capturing_logger();
  FakeService stuck;
  stuck.deadline = at(1ms);
  stuck.when_due = [](TimePoint, FrameSink&) {};  // breaks the contract: stays due
  ServiceDriver driver(rig.ex, *rig.node, logger);
  driver.add(stuck);
  rig.ex.run_until(at(3500us));
  // Rounds at 1, 2 and 3 ms, a bounded number each, then a retry 1 ms later.
  CHECK(stuck.on_time_calls.size() == 3 * 8);
  CHECK(stuck.on_time_calls.back() == at(3ms));
  CHECK(sink->contains("still asks to be woken", spdlog::level::err));
  CHECK(driver.armed_deadline() == at(4ms));
}

TEST_CASE("ServiceDriver's destructor unwatches the bus and cancels its timer", "[driver]") {
  Rig rig;
  FakeService a;
  a.deadline = at(5ms);
  {
    ServiceDriver driver(rig.ex, *rig.node, nullptr);  // a null logger is allowed
    driver.add(a);
    CHECK(rig.ex.pending() == 1);
  }
  CHECK(rig.ex.pending() == 0);
  rig.ex.schedule_at(at(1ms), [&] { REQUIRE(!rig.peer->send(Frame::make(0x080, {}))); });
  rig.ex.run_until(at(10ms));
  CHECK(a.frames.empty());
  CHECK(a.on_time_calls.empty());
  // The frame still reached the node's endpoint; nobody took it.
  CHECK(rig.node->receive());
}

TEST_CASE("ServiceDriver tells every engine when the bus's link changes, once per change, asleep or not",
          "[driver]") {
  SimExecutor ex;
  RefusingBus bus;
  ServiceDriver driver(ex, bus, nullptr);
  FakeService a;
  FakeService b;
  driver.add(a);
  driver.add(b);
  ex.run_until(at(100ms));  // no deadline: neither engine is woken for time
  CHECK(a.on_time_calls.empty());

  bus.link = LinkState::Disconnected;  // the hub hung up: the transport makes itself read
  bus.ready();
  ex.run_until(at(101ms));
  const std::vector<std::pair<LinkState, TimePoint>> gone{{LinkState::Disconnected, at(100ms)}};
  CHECK(a.links == gone);
  CHECK(b.links == gone);
  bus.ready();  // read again, nothing changed: not told again
  ex.run_until(at(102ms));
  CHECK(a.links.size() == 1);

  bus.link = LinkState::Up;
  bus.ready();
  ex.run_until(at(200ms));
  REQUIRE(a.links.size() == 2);
  CHECK(a.links.back() == std::pair{LinkState::Up, at(102ms)});
  CHECK(b.links.size() == 2);
}
