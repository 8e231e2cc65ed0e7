// RealTimeExecutor: epoll + timerfd + eventfd on the steady clock. These are the
// only tests that wait on the wall clock; every wait is bounded by run_for() with
// a generous limit, and no assertion is about a duration: only about order and
// about things happening (or not).

#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <catch2/catch.hpp>
#include <csignal>
#include <cstring>
#include <deque>
#include <future>
#include <stdexcept>
#include <thread>
#include <vector>

#include "canopen/realtime_executor.hpp"
#include "support/fake_bus.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

// A safety net: if the code under test fails to stop, the test ends here and
// fails on its assertions rather than hanging.
constexpr Duration kLimit = std::chrono::seconds(20);

// A Bus backed by one end of a SOCK_SEQPACKET socketpair; the test writes raw
// Frames into the other end. Stands in for a real fd transport.
class SocketPairBus final : public Bus {
 public:
  SocketPairBus() {
    int sv[2];
    REQUIRE(::socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv) == 0);
    mine_ = sv[0];
    peer_ = sv[1];
  }
  ~SocketPairBus() override {
    ::close(mine_);
    close_peer();
  }

  /// Writes a frame as if it came from the bus (any thread; blocks while the
  /// socket buffer is full). False if the write failed.
  bool inject(const Frame& f) {
    return ::send(peer_, &f, sizeof f, MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof f);
  }
  void close_peer() {
    if (peer_ >= 0)
      ::close(peer_);
    peer_ = -1;
  }

  std::error_code send(const Frame&) override { return {}; }
  std::optional<RxFrame> receive() override {
    Frame f;
    const auto n = ::recv(mine_, &f, sizeof f, MSG_DONTWAIT);
    if (n != static_cast<ssize_t>(sizeof f))
      return std::nullopt;
    ++counters_.rx_frames;
    return RxFrame{f, {}};
  }
  int fd() const noexcept override { return mine_; }
  std::error_code set_filters(std::span<const Filter>) override { return {}; }
  bool fd_capable() const noexcept override { return false; }
  std::string interface_name() const override { return "pair0"; }
  BusCounters counters() const override { return counters_; }

 private:
  int mine_ = -1;
  int peer_ = -1;
  BusCounters counters_;
};

// An fd-less bus (like sim:): it announces frames through the ready handler.
using test_support::HandFedBus;

RealTimeExecutor* g_signal_target = nullptr;
extern "C" void stop_on_signal(int) {
  g_signal_target->stop();
}

}  // namespace

TEST_CASE("RealTimeExecutor runs timers by due time, equal times in scheduling order",
          "[executor]") {
  RealTimeExecutor ex;
  std::vector<char> order;
  const auto t0 = ex.now();
  ex.schedule_at(t0 + 3ms, [&] { order.push_back('d'); });
  ex.schedule_at(t0 + 1ms, [&] { order.push_back('a'); });
  ex.schedule_at(t0 + 2ms, [&] { order.push_back('b'); });
  ex.schedule_at(t0 + 2ms, [&] { order.push_back('c'); });
  ex.schedule_at(t0 - 5ms, [&] { order.push_back('0'); });  // already due: runs first
  ex.schedule_at(t0 + 4ms, [&] { ex.stop(); });
  ex.run_for(kLimit);
  CHECK(order == std::vector<char>{'0', 'a', 'b', 'c', 'd'});
}

TEST_CASE("RealTimeExecutor never runs a timer before its due time", "[executor]") {
  RealTimeExecutor ex;
  TimePoint due{};
  TimePoint ran{};
  due = ex.now() + 2ms;
  ex.schedule_at(due, [&] {
    ran = ex.now();
    ex.stop();
  });
  ex.run_for(kLimit);
  CHECK(ran >= due);
}

TEST_CASE("RealTimeExecutor cancel removes a pending timer only", "[executor]") {
  RealTimeExecutor ex;
  bool cancelled_ran = false;
  bool kept_ran = false;
  const TimerId gone = ex.schedule_after(1ms, [&] { cancelled_ran = true; });
  const TimerId kept = ex.schedule_after(1ms, [&] { kept_ran = true; });
  ex.schedule_after(3ms, [&] { ex.stop(); });
  CHECK(gone != 0);
  CHECK(ex.cancel(gone));
  CHECK_FALSE(ex.cancel(gone));
  CHECK_FALSE(ex.cancel(0));
  ex.run_for(kLimit);
  CHECK_FALSE(cancelled_ran);
  CHECK(kept_ran);
  CHECK_FALSE(ex.cancel(kept));  // it already ran
}

TEST_CASE("RealTimeExecutor runs callbacks posted from another thread, in order", "[executor]") {
  RealTimeExecutor ex;
  constexpr int kCount = 1000;
  std::vector<int> seen;  // touched only on the executor's thread
  std::thread producer([&] {
    for (int i = 0; i < kCount; ++i)
      ex.post([&seen, i] { seen.push_back(i); });
    ex.post([&] { ex.stop(); });
  });
  ex.run_for(kLimit);
  producer.join();
  REQUIRE(seen.size() == kCount);
  for (int i = 0; i < kCount; ++i)
    REQUIRE(seen[static_cast<std::size_t>(i)] == i);
}

TEST_CASE("RealTimeExecutor stops from another thread and from a signal handler", "[executor]") {
  RealTimeExecutor ex;
  bool limit_timer_ran = false;
  // If stop() did not work, run_for would run into this timer at its limit.
  ex.schedule_after(kLimit - 1s, [&] { limit_timer_ran = true; });

  SECTION("another thread") {
    std::promise<void> started;
    ex.post([&] { started.set_value(); });
    std::thread stopper([&] {
      started.get_future().wait();
      ex.stop();
    });
    ex.run_for(kLimit);
    stopper.join();
    CHECK_FALSE(limit_timer_ran);
  }
  SECTION("a signal handler") {
    g_signal_target = &ex;
    auto* previous = std::signal(SIGUSR1, stop_on_signal);
    ex.post([] { std::raise(SIGUSR1); });
    ex.run_for(kLimit);
    std::signal(SIGUSR1, previous);
    g_signal_target = nullptr;
    CHECK_FALSE(limit_timer_ran);
  }
  SECTION("a stop before run() is not lost") {
    ex.stop();
    ex.run_for(kLimit);  // returns at once
    CHECK_FALSE(limit_timer_ran);
    // ... and is consumed: the next run goes on until the next stop.
    bool ran = false;
    ex.post([&] {
      ran = true;
      ex.stop();
    });
    ex.run_for(kLimit);
    CHECK(ran);
  }
}

TEST_CASE("RealTimeExecutor lets exceptions from callbacks out of run() and stays usable",
          "[executor]") {
  RealTimeExecutor ex;
  std::vector<int> order;
  ex.post([&] { order.push_back(1); });
  ex.post([] { throw std::runtime_error("boom"); });
  ex.post([&] { order.push_back(2); });
  ex.post([&] { ex.stop(); });
  CHECK_THROWS_WITH(ex.run_for(kLimit), "boom");
  CHECK(order == std::vector<int>{1});
  ex.run_for(kLimit);  // the rest was kept
  CHECK(order == std::vector<int>{1, 2});

  ex.schedule_after(0ms, [] { throw std::logic_error("timer"); });
  CHECK_THROWS_AS(ex.run_for(kLimit), std::logic_error);
}

TEST_CASE("RealTimeExecutor does not let a timer that reschedules itself starve posts",
          "[executor]") {
  RealTimeExecutor ex;
  int spins = 0;
  std::function<void()> again = [&] {
    ++spins;
    ex.schedule_at(ex.now(), again);
  };
  ex.schedule_at(ex.now(), again);
  std::thread([&] { ex.post([&] { ex.stop(); }); }).join();
  ex.run_for(kLimit);
  CHECK(spins >= 1);
}

TEST_CASE("RealTimeExecutor delivers a watched fd bus's frames in order", "[executor]") {
  RealTimeExecutor ex;
  SocketPairBus bus;
  constexpr std::uint32_t kFrames = 300;  // more than one wakeup's worth
  std::vector<std::uint32_t> ids;
  ex.watch(bus, [&](const RxFrame& rx) {
    ids.push_back(rx.frame.id);
    if (ids.size() == kFrames)
      ex.stop();
  });
  std::atomic<bool> writes_ok{true};
  std::thread writer([&] {
    for (std::uint32_t i = 0; i < kFrames; ++i) {
      if (!bus.inject(Frame::make(i, {0x01})))
        writes_ok = false;
    }
  });
  ex.run_for(kLimit);
  writer.join();
  REQUIRE(writes_ok);
  REQUIRE(ids.size() == kFrames);
  for (std::uint32_t i = 0; i < kFrames; ++i)
    REQUIRE(ids[i] == i);

  SECTION("unwatch from inside the handler stops delivery") {
    std::vector<std::uint32_t> after;
    ex.unwatch(bus);
    ex.watch(bus, [&](const RxFrame& rx) {
      after.push_back(rx.frame.id);
      ex.unwatch(bus);
      ex.schedule_after(2ms, [&] { ex.stop(); });
    });
    REQUIRE(bus.inject(Frame::make(0x10, {})));
    REQUIRE(bus.inject(Frame::make(0x11, {})));
    ex.run_for(kLimit);
    CHECK(after == std::vector<std::uint32_t>{0x10});
    // 0x11 came in the same receive_many() batch as 0x10: it is discarded
    // with the watch, as closing the bus would. What arrives after the
    // unwatch stays in the bus: the executor reads it no more.
    REQUIRE(bus.inject(Frame::make(0x12, {})));
    ex.schedule_after(2ms, [&] { ex.stop(); });
    ex.run_for(kLimit);
    const auto left = bus.receive();
    REQUIRE(left.has_value());
    CHECK(left->frame.id == 0x12);
  }
  SECTION("a hung-up peer does not keep the executor busy or stop timers") {
    bus.close_peer();
    bool ran = false;
    ex.schedule_after(2ms, [&] {
      ran = true;
      ex.stop();
    });
    ex.run_for(kLimit);
    CHECK(ran);
  }
  SECTION("watching the same bus twice is refused") {
    CHECK_THROWS_AS(ex.watch(bus, [](const RxFrame&) {}), std::invalid_argument);
  }
}

TEST_CASE("RealTimeExecutor drains an fd-less bus through its ready handler", "[executor]") {
  RealTimeExecutor ex;
  HandFedBus bus;
  std::vector<std::uint32_t> ids;
  ex.watch(bus, [&](const RxFrame& rx) {
    ids.push_back(rx.frame.id);
    if (ids.size() == 200)
      ex.stop();
  });
  REQUIRE(bus.has_handler());
  ex.post([&] {
    for (std::uint32_t i = 0; i < 200; ++i)
      bus.inject(Frame::make(i, {}));
  });
  ex.run_for(kLimit);
  REQUIRE(ids.size() == 200);
  for (std::uint32_t i = 0; i < 200; ++i)
    REQUIRE(ids[i] == i);
  ex.unwatch(bus);
  CHECK_FALSE(bus.has_handler());
}

namespace {

// A bus with an fd that counts the batch calls the executor makes on it:
// receive_many() takes from a queue (its eventfd polls readable while the
// queue has frames), send() while held queues, flush() hands over.
class BatchCountingBus final : public Bus {
 public:
  BatchCountingBus() : fd_(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)) { REQUIRE(fd_ >= 0); }
  ~BatchCountingBus() override { ::close(fd_); }

  void inject(const Frame& f) {
    rx_.push_back(f);
    const std::uint64_t one = 1;
    REQUIRE(::write(fd_, &one, sizeof one) == static_cast<ssize_t>(sizeof one));
  }

  std::error_code send(const Frame& f) override {
    (held_ ? queued_ : handed_over).push_back(f);
    return {};
  }
  std::optional<RxFrame> receive() override {
    std::array<RxFrame, 1> one{};
    if (receive_many(one) == 0) return std::nullopt;
    return one[0];
  }
  std::size_t receive_many(std::span<RxFrame> out) override {
    ++receive_many_calls;
    std::size_t n = 0;
    while (n < out.size() && !rx_.empty()) {
      out[n++] = RxFrame{rx_.front(), {}};
      rx_.pop_front();
    }
    if (rx_.empty()) {
      std::uint64_t value = 0;
      [[maybe_unused]] const auto r = ::read(fd_, &value, sizeof value);  // not readable any more
    }
    return n;
  }
  void hold() noexcept override {
    held_ = true;
    ++holds;
  }
  void flush() override {
    held_ = false;
    ++flushes;
    handed_over.insert(handed_over.end(), queued_.begin(), queued_.end());
    queued_.clear();
  }
  int fd() const noexcept override { return fd_; }
  std::error_code set_filters(std::span<const Filter>) override { return {}; }
  bool fd_capable() const noexcept override { return false; }
  std::string interface_name() const override { return "batch0"; }
  BusCounters counters() const override { return {}; }

  std::size_t queued() const { return queued_.size(); }

  std::vector<Frame> handed_over;
  int receive_many_calls = 0;
  int holds = 0;
  int flushes = 0;

 private:
  int fd_;
  bool held_ = false;
  std::deque<Frame> rx_;
  std::vector<Frame> queued_;
};

}  // namespace

TEST_CASE("RealTimeExecutor drains any watched bus with receive_many and holds its sends for a turn",
          "[executor]") {
  RealTimeExecutor ex;
  BatchCountingBus bus;
  std::vector<std::uint32_t> ids;
  std::size_t queued_in_handler = 0;
  ex.watch(bus, [&](const RxFrame& rx) {
    ids.push_back(rx.frame.id);
    REQUIRE_FALSE(bus.send(Frame::make(0x580 + (rx.frame.id & 0x7F), {})));  // an answer per frame
    queued_in_handler = bus.queued();
    if (ids.size() == 100)
      ex.stop();
  });
  for (std::uint32_t i = 0; i < 100; ++i)
    bus.inject(Frame::make(i, {}));
  ex.run_for(kLimit);

  REQUIRE(ids.size() == 100);
  for (std::uint32_t i = 0; i < 100; ++i)
    REQUIRE(ids[i] == i);
  CHECK(bus.receive_many_calls == 2);  // 64 frames per wakeup, then the other 36
  CHECK(queued_in_handler > 0);        // the handlers' answers were held ...
  CHECK(bus.handed_over.size() == 100);  // ... and all flushed by the time run() returned
  CHECK(bus.queued() == 0);
  CHECK(bus.holds >= bus.flushes);
  CHECK(bus.flushes >= 1);

  SECTION("a handler that throws loses no frame of the batch") {
    ids.clear();
    ex.unwatch(bus);
    bool thrown = false;
    ex.watch(bus, [&](const RxFrame& rx) {
      if (rx.frame.id == 3 && !thrown) {
        thrown = true;
        throw std::runtime_error("handler failed on frame 3");
      }
      ids.push_back(rx.frame.id);
      if (ids.size() == 9)
        ex.stop();
    });
    for (std::uint32_t i = 0; i < 10; ++i)
      bus.inject(Frame::make(i, {}));
    CHECK_THROWS_WITH(ex.run_for(kLimit), "handler failed on frame 3");
    ex.run_for(kLimit);
    CHECK(ids == std::vector<std::uint32_t>{0, 1, 2, 4, 5, 6, 7, 8, 9});
  }
}
