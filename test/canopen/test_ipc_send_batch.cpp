// Send batching on the ipc: bus (Bus::hold / flush, IpcBus's sendmmsg) and its use by the
// RealTimeExecutor, which holds every watched bus for one turn of its
// loop. Counted, not timed: what left the client is its tx_frames counter,
// and the order is checked on another client of the same hub.

#include <poll.h>
#include <stdlib.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdint>
#include <functional>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "canopen/ipc_bus.hpp"
#include "canopen/ipc_hub.hpp"
#include "canopen/realtime_executor.hpp"
#include "support/test_sink.hpp"

using namespace canopen;

namespace {

constexpr int kWaitMs = 10'000;  // a bound on every wait, far above what any needs

/// A fresh folder, removed with what is in it.
struct Folder {
  Folder() {
    std::string pattern = (std::filesystem::temp_directory_path() / "ds402-batch-XXXXXX").string();
    REQUIRE(::mkdtemp(pattern.data()) != nullptr);
    path = pattern;
  }
  ~Folder() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
  }
  std::string path;
};

/// A hub in a folder of its own; start() serves it on its own thread.
struct Hub {
  std::string path() const { return folder.path + "/batch.sock"; }
  Folder folder;  // first: it outlives the hub
  IpcHub hub{IpcHub::Options{.socket_path = path()}, test_support::null_logger()};
};

Frame numbered(std::uint32_t n) {
  return Frame::make(0x100 + (n % 0x400), {static_cast<std::uint8_t>(n), static_cast<std::uint8_t>(n >> 8)});
}
std::uint32_t number_of(const Frame& f) {
  return static_cast<std::uint32_t>(f.data[0]) | (static_cast<std::uint32_t>(f.data[1]) << 8);
}

/// The next `n` frames `bus` receives, waiting at most kWaitMs for each.
std::vector<std::uint32_t> receive_numbers(IpcBus& bus, std::size_t n) {
  std::vector<std::uint32_t> numbers;
  while (numbers.size() < n) {
    if (auto rx = bus.receive()) {
      numbers.push_back(number_of(rx->frame));
      continue;
    }
    pollfd p{bus.fd(), POLLIN, 0};
    if (::poll(&p, 1, kWaitMs) <= 0) break;
  }
  return numbers;
}

std::vector<std::uint32_t> zero_to(std::uint32_t n) {
  std::vector<std::uint32_t> v;
  for (std::uint32_t i = 0; i < n; ++i) v.push_back(i);
  return v;
}

/// Both clients accepted by the hub: b's hello reached a.
void settle(IpcBus& a, IpcBus& b) {
  REQUIRE_FALSE(b.send(numbered(0xFFFF)));
  REQUIRE(receive_numbers(a, 1) == std::vector<std::uint32_t>{0xFFFF});
}

}  // namespace

TEST_CASE("ipc: a held bus writes its frames at flush, in order, a full batch at once", "[ipc]") {
  Hub hub;
  hub.hub.start();
  auto a = IpcBus::connect(hub.path());
  auto b = IpcBus::connect(hub.path());
  settle(*a, *b);

  a->hold();
  const std::uint32_t count = IpcBus::kSendBatch * 2 + 10;
  for (std::uint32_t i = 0; i < count; ++i) REQUIRE_FALSE(a->send(numbered(i)));
  CHECK(a->counters().tx_frames == IpcBus::kSendBatch * 2);  // two full batches went at once
  Frame bad;
  bad.id = 0x900;  // 12 bits: not a standard identifier
  CHECK(a->send(bad) == BusErrc::InvalidFrame);  // refused at once, also when held
  a->flush();
  CHECK(a->counters().tx_frames == count);
  CHECK(a->counters().tx_dropped == 0);
  CHECK(receive_numbers(*b, count) == zero_to(count));

  // Released: send() writes at once again.
  REQUIRE_FALSE(a->send(numbered(7)));
  CHECK(a->counters().tx_frames == count + 1);
}

TEST_CASE("ipc: frames a held bus cannot write at flush are counted as tx_dropped", "[ipc]") {
  Hub hub;  // bound and listening but not serving: the packets pile up in the socket
  auto a = IpcBus::connect(hub.path());
  a->hold();
  const std::uint32_t count = 20'000;  // far beyond a socket buffer's worth of packets
  for (std::uint32_t i = 0; i < count; ++i) REQUIRE_FALSE(a->send(numbered(i)));
  a->flush();
  const BusCounters c = a->counters();
  CHECK(c.tx_dropped > 0);
  CHECK(c.tx_frames + c.tx_dropped == count);
}

TEST_CASE("RealTimeExecutor: a callback's frames on a watched ipc: bus leave at the end of its turn, in order",
          "[ipc][executor]") {
  Hub hub;
  hub.hub.start();
  auto a = IpcBus::connect(hub.path());
  auto b = IpcBus::connect(hub.path());
  settle(*a, *b);

  RealTimeExecutor executor;
  std::vector<std::uint32_t> heard;
  executor.watch(*a, [&](const RxFrame& rx) { heard.push_back(number_of(rx.frame)); });
  const std::uint32_t count = IpcBus::kSendBatch * 3 + 5;
  std::uint64_t written_in_turn = 0;
  executor.post([&] {
    for (std::uint32_t i = 0; i < count; ++i) REQUIRE_FALSE(a->send(numbered(i)));
    written_in_turn = a->counters().tx_frames;
    executor.stop();
  });
  executor.run();
  CHECK(written_in_turn == IpcBus::kSendBatch * 3);  // held: only the full batches had gone
  CHECK(a->counters().tx_frames == count);            // the rest when run() returned
  CHECK(receive_numbers(*b, count) == zero_to(count));

  // Outside run() the bus is not held: a frame goes at once.
  REQUIRE_FALSE(a->send(numbered(1)));
  CHECK(a->counters().tx_frames == count + 1);

  // The executor drains a burst b sends (receive_many) in order.
  for (std::uint32_t i = 0; i < count; ++i) {
    while (b->send(numbered(i)) == BusErrc::TxQueueFull) {
      pollfd p{b->fd(), POLLOUT, 0};
      REQUIRE(::poll(&p, 1, kWaitMs) > 0);
    }
  }
  std::function<void()> until_all = [&] {
    if (heard.size() >= count) {
      executor.stop();
      return;
    }
    executor.schedule_after(std::chrono::milliseconds(1), until_all);
  };
  executor.post(until_all);
  executor.run_for(std::chrono::seconds(10));
  CHECK(heard == zero_to(count));
  executor.unwatch(*a);
}
