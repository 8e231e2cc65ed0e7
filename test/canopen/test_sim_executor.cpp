// SimExecutor: virtual time, event to event.

#include <catch2/catch.hpp>
#include <deque>
#include <map>
#include <random>
#include <stdexcept>
#include <vector>

#include "canopen/sim_executor.hpp"
#include "support/fake_bus.hpp"
#include "support/virtual_time.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

using test_support::at;

using test_support::HandFedBus;  // an fd-less bus the test feeds by hand

class FdBus final : public Bus {
 public:
  std::error_code send(const Frame&) override { return {}; }
  std::optional<RxFrame> receive() override { return std::nullopt; }
  int fd() const noexcept override { return 0; }
  std::error_code set_filters(std::span<const Filter>) override { return {}; }
  bool fd_capable() const noexcept override { return false; }
  std::string interface_name() const override { return "fd0"; }
  BusCounters counters() const override { return {}; }
};

}  // namespace

TEST_CASE("SimExecutor fires timers at exactly their virtual time", "[sim][executor]") {
  SimExecutor ex;
  std::vector<std::pair<char, TimePoint>> ran;
  ex.schedule_at(at(5ms), [&] { ran.emplace_back('c', ex.now()); });
  ex.schedule_at(at(1ms), [&] { ran.emplace_back('a', ex.now()); });
  ex.schedule_at(at(1ms) + 1ns, [&] { ran.emplace_back('b', ex.now()); });
  CHECK(ex.now() == TimePoint{});
  CHECK(ex.pending() == 3);

  REQUIRE(ex.step());
  CHECK(ex.now() == at(1ms));
  REQUIRE(ex.step());
  CHECK(ex.now() == at(1ms) + 1ns);
  REQUIRE(ex.step());
  CHECK(ex.now() == at(5ms));
  CHECK_FALSE(ex.step());
  CHECK(ex.now() == at(5ms));
  CHECK(ran == std::vector<std::pair<char, TimePoint>>{
                   {'a', at(1ms)}, {'b', at(1ms) + 1ns}, {'c', at(5ms)}});
  CHECK(ex.events_run() == 3);
}

TEST_CASE("SimExecutor runs same-time events in scheduling order - post and past times run now",
          "[sim][executor]") {
  SimExecutor ex(at(10ms));
  std::vector<int> order;
  ex.schedule_at(at(12ms), [&] { order.push_back(1); });
  ex.schedule_at(at(12ms), [&] {
    order.push_back(2);
    ex.post([&] { order.push_back(5); });                   // after what is due at 12 ms
    ex.schedule_at(at(12ms), [&] { order.push_back(6); });  // the same
    ex.schedule_at(at(3ms), [&] { order.push_back(7); });   // past: now, in order
  });
  ex.schedule_at(at(12ms), [&] { order.push_back(3); });
  ex.schedule_at(at(12ms), [&] { order.push_back(4); });
  ex.schedule_after(3ms, [&] { order.push_back(8); });  // 13 ms
  ex.run_until(at(20ms));
  CHECK(order == std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8});
  CHECK(ex.now() == at(20ms));
}

TEST_CASE("SimExecutor cancel", "[sim][executor]") {
  SimExecutor ex;
  bool a = false;
  bool b = false;
  const TimerId ida = ex.schedule_at(at(1ms), [&] { a = true; });
  CHECK(ida != 0);
  CHECK(ex.cancel(ida));
  CHECK_FALSE(ex.cancel(ida));
  CHECK_FALSE(ex.cancel(0));
  CHECK_FALSE(ex.cancel(0xDEAD'BEEF'0000'0042));
  CHECK(ex.pending() == 0);

  // The freed slot is reused; the old id must not cancel the new event.
  const TimerId idb = ex.schedule_at(at(1ms), [&] { b = true; });
  CHECK(idb != ida);
  CHECK_FALSE(ex.cancel(ida));
  ex.run_until(at(2ms));
  CHECK_FALSE(a);
  CHECK(b);
  CHECK_FALSE(ex.cancel(idb));  // already ran

  // A callback may cancel a later event due at the same time.
  bool c = false;
  TimerId idc = 0;
  ex.schedule_at(at(3ms), [&] { CHECK(ex.cancel(idc)); });
  idc = ex.schedule_at(at(3ms), [&] { c = true; });
  ex.run_until(at(4ms));
  CHECK_FALSE(c);
}

TEST_CASE("SimExecutor run_until a time runs what is due up to and including it",
          "[sim][executor]") {
  SimExecutor ex;
  int count = 0;
  ex.schedule_at(at(1ms), [&] { ++count; });
  ex.schedule_at(at(2ms), [&] { ++count; });
  ex.schedule_at(at(2ms) + 1ns, [&] { ++count; });
  ex.run_until(at(2ms));
  CHECK(count == 2);
  CHECK(ex.now() == at(2ms));
  ex.run_for(1ns);
  CHECK(count == 3);
  CHECK(ex.now() == at(2ms) + 1ns);
  ex.run_until(at(1ms));  // never backwards
  CHECK(ex.now() == at(2ms) + 1ns);
}

TEST_CASE("SimExecutor run_until a predicate stops at the event that made it true",
          "[sim][executor]") {
  SimExecutor ex;
  int ticks = 0;
  std::function<void()> tick = [&] {
    ++ticks;
    ex.schedule_after(10ms, tick);
  };
  ex.schedule_at(at(10ms), tick);

  SECTION("true at the fifth tick") {
    CHECK(ex.run_until([&] { return ticks == 5; }, at(1s)));
    CHECK(ex.now() == at(50ms));
    CHECK(ticks == 5);
  }
  SECTION("already true: nothing runs") {
    CHECK(ex.run_until([] { return true; }, at(1s)));
    CHECK(ticks == 0);
    CHECK(ex.now() == TimePoint{});
  }
  SECTION("never true: time stops at the limit, events after it stay pending") {
    CHECK_FALSE(ex.run_until([] { return false; }, at(35ms)));
    CHECK(ticks == 3);
    CHECK(ex.now() == at(35ms));
    CHECK(ex.pending() == 1);
  }
  SECTION("an event exactly at the limit still runs") {
    CHECK(ex.run_until([&] { return ticks == 4; }, at(40ms)));
    CHECK(ex.now() == at(40ms));
  }
}

TEST_CASE("SimExecutor run_all runs until the queue is empty or the limit", "[sim][executor]") {
  SimExecutor ex;
  for (int i = 1; i <= 4; ++i)
    ex.schedule_at(at(i * 1ms), [] {});
  CHECK(ex.run_all(at(2500us)) == 2);
  CHECK(ex.now() == at(2500us));  // events remain: time goes to the limit
  CHECK(ex.run_all(at(1s)) == 2);
  CHECK(ex.now() == at(4ms));  // queue empty: time stays at the last event
  CHECK(ex.pending() == 0);
}

TEST_CASE("SimExecutor lets callback exceptions out and refuses reentrant runs",
          "[sim][executor]") {
  SimExecutor ex;
  std::vector<int> order;
  ex.schedule_at(at(1ms), [] { throw std::runtime_error("boom"); });
  ex.schedule_at(at(1ms), [&] { order.push_back(1); });
  ex.schedule_at(at(2ms), [&] {
    CHECK_THROWS_AS(ex.step(), std::logic_error);
    order.push_back(2);
  });
  CHECK_THROWS_WITH(ex.run_until(at(5ms)), "boom");
  CHECK(ex.now() == at(1ms));
  ex.run_until(at(5ms));
  CHECK(order == std::vector<int>{1, 2});
}

TEST_CASE("SimExecutor matches a reference model under random schedules and cancels",
          "[sim][executor]") {
  const std::uint64_t seed = GENERATE(1u, 2u, 3u, 0xC0FFEEu);
  INFO("seed " << seed);
  std::mt19937_64 rng(seed);
  SimExecutor ex;
  // Reference: (due, order of scheduling) -> tag.
  std::map<std::pair<TimePoint, int>, int> model;
  std::map<int, std::pair<TimerId, TimePoint>> live;
  std::vector<int> ran;
  int next_tag = 0;

  auto schedule = [&](TimePoint when) {
    const int tag = next_tag++;
    const TimePoint due = std::max(when, ex.now());
    const TimerId id = ex.schedule_at(when, [&ran, &live, tag] {
      ran.push_back(tag);
      live.erase(tag);
    });
    model.emplace(std::pair{due, tag}, tag);
    live.emplace(tag, std::pair{id, due});
  };

  for (int round = 0; round < 2000; ++round) {
    const auto r = rng() % 10;
    if (r < 6) {
      // Coarse times so that many events share a time.
      schedule(ex.now() + Duration(static_cast<std::int64_t>(rng() % 20) * 1000) - 2us);
    } else if (r < 9 && !live.empty()) {
      auto it = live.begin();
      std::advance(it, static_cast<long>(rng() % live.size()));
      REQUIRE(ex.cancel(it->second.first));
      model.erase(std::pair{it->second.second, it->first});
      live.erase(it);
    } else {
      const auto before = ran.size();
      REQUIRE(ex.step() == !model.empty());
      if (ran.size() > before) {
        REQUIRE(model.begin()->second == ran.back());
        REQUIRE(model.begin()->first.first == ex.now());
        model.erase(model.begin());
      }
    }
    REQUIRE(ex.pending() == model.size());
  }
  while (ex.step()) {
    REQUIRE(model.begin()->second == ran.back());
    model.erase(model.begin());
  }
  CHECK(model.empty());
}

TEST_CASE("SimExecutor watches fd-less buses through the ready handler", "[sim][executor]") {
  SimExecutor ex;
  HandFedBus bus;
  std::vector<std::pair<std::uint32_t, TimePoint>> got;
  ex.watch(bus, [&](const RxFrame& rx) { got.emplace_back(rx.frame.id, ex.now()); });
  REQUIRE(bus.has_handler());

  ex.schedule_at(at(1ms), [&] {
    bus.inject(Frame::make(0x181, {}));
    bus.inject(Frame::make(0x182, {}));
  });
  ex.schedule_at(at(2ms), [&] { bus.inject(Frame::make(0x183, {})); });
  ex.run_until(at(3ms));
  CHECK(got == std::vector<std::pair<std::uint32_t, TimePoint>>{
                   {0x181, at(1ms)}, {0x182, at(1ms)}, {0x183, at(2ms)}});

  SECTION("unwatch stops delivery and clears the handler") {
    ex.unwatch(bus);
    CHECK_FALSE(bus.has_handler());
    bus.inject(Frame::make(0x184, {}));
    ex.run_until(at(4ms));
    CHECK(got.size() == 3);
    CHECK(bus.queued() == 1);
  }
  SECTION("frames reported outside a run are drained by a posted event, which unwatch cancels") {
    bus.inject(Frame::make(0x185, {}));  // between runs: a drain event is posted
    CHECK(ex.pending() == 1);
    CHECK(got.size() == 3);
    ex.unwatch(bus);
    CHECK(ex.pending() == 0);
    ex.run_until(at(6ms));
    CHECK(got.size() == 3);
  }
  SECTION("frames reported outside a run arrive at the time the run continues") {
    bus.inject(Frame::make(0x186, {}));
    ex.run_until(at(6ms));
    REQUIRE(got.size() == 4);
    CHECK(got[3] == std::pair<std::uint32_t, TimePoint>{0x186, at(3ms)});
  }
  SECTION("a handler that throws leaves the remaining frames for the next run") {
    ex.unwatch(bus);
    std::vector<std::uint32_t> ids;
    ex.watch(bus, [&](const RxFrame& rx) {
      ids.push_back(rx.frame.id);
      if (rx.frame.id == 0x1)
        throw std::runtime_error("handler");
    });
    bus.inject(Frame::make(0x1, {}));
    bus.inject(Frame::make(0x2, {}));
    CHECK_THROWS(ex.run_until(at(10ms)));
    CHECK(ids == std::vector<std::uint32_t>{0x1});
    ex.run_until(at(10ms));
    CHECK(ids == std::vector<std::uint32_t>{0x1, 0x2});
  }
  SECTION("a handler that makes its own bus ready again is not re-entered") {
    ex.unwatch(bus);
    std::vector<std::uint32_t> ids;
    int depth = 0;
    ex.watch(bus, [&](const RxFrame& rx) {
      CHECK(++depth == 1);
      ids.push_back(rx.frame.id);
      if (rx.frame.id < 0x3)
        bus.inject(Frame::make(rx.frame.id + 1, {}));
      --depth;
    });
    ex.schedule_at(at(8ms), [&] { bus.inject(Frame::make(0x1, {})); });
    ex.run_until(at(10ms));
    CHECK(ids == std::vector<std::uint32_t>{0x1, 0x2, 0x3});
  }
  SECTION("watching twice, or a bus with a file descriptor, is refused") {
    CHECK_THROWS_AS(ex.watch(bus, [](const RxFrame&) {}), std::invalid_argument);
    FdBus fd_bus;
    CHECK_THROWS_AS(ex.watch(fd_bus, [](const RxFrame&) {}), std::invalid_argument);
  }
}
