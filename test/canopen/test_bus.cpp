// The Bus interface's batch calls (receive_many, hold / flush) and its link
// state (link_state, error): the defaults a transport inherits, and each
// transport's own: sim: and ipc: here, SocketCAN in test_socketcan.cpp (it
// needs vcan, the VM runs it). Counted, not timed: every wait is a bounded
// poll on a descriptor or a run of the executor, no assertion is about a
// duration.

#include <poll.h>
#include <sys/ioctl.h>
#include <stdlib.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/ipc_bus.hpp"
#include "canopen/ipc_hub.hpp"
#include "canopen/realtime_executor.hpp"
#include "canopen/sim_bus.hpp"
#include "canopen/sim_executor.hpp"
#include "support/test_sink.hpp"

using namespace canopen;

namespace {

constexpr int kWaitMs = 10'000;  // a bound on every wait, far above what any needs

Frame numbered(std::uint32_t n) {
  return Frame::make(0x100 + (n % 0x400), {static_cast<std::uint8_t>(n), static_cast<std::uint8_t>(n >> 8)});
}
std::uint32_t number_of(const Frame& f) {
  return static_cast<std::uint32_t>(f.data[0]) | (static_cast<std::uint32_t>(f.data[1]) << 8);
}
std::vector<std::uint32_t> zero_to(std::uint32_t n) {
  std::vector<std::uint32_t> v;
  for (std::uint32_t i = 0; i < n; ++i) v.push_back(i);
  return v;
}

/// A transport that implements only what Bus requires: every batch and link
/// call is the interface's default. It records what reaches send().
class MinimalBus final : public Bus {
 public:
  std::error_code send(const Frame& f) override {
    sent.push_back(f);
    return {};
  }
  std::optional<RxFrame> receive() override {
    ++receive_calls;
    if (rx.empty()) return std::nullopt;
    RxFrame r{rx.front(), std::chrono::nanoseconds(rx.size())};
    rx.pop_front();
    return r;
  }
  std::error_code set_filters(std::span<const Filter>) override { return {}; }
  bool fd_capable() const noexcept override { return false; }
  std::string interface_name() const override { return "minimal0"; }
  BusCounters counters() const override { return {}; }

  std::deque<Frame> rx;
  std::vector<Frame> sent;
  int receive_calls = 0;
};

/// A fresh folder, removed with what is in it.
struct Folder {
  Folder() {
    std::string pattern = (std::filesystem::temp_directory_path() / "ds402-bus-XXXXXX").string();
    REQUIRE(::mkdtemp(pattern.data()) != nullptr);
    path = pattern;
  }
  ~Folder() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
  }
  std::string path;
};

std::unique_ptr<IpcHub> start_hub(const std::string& path) {
  auto hub = std::make_unique<IpcHub>(IpcHub::Options{.socket_path = path}, test_support::null_logger());
  hub->start();
  return hub;
}

/// The next `n` frames `bus` gives through receive_many(), waiting at most
/// kWaitMs for each batch; and how many receive_many() calls returned some.
struct Batches {
  std::vector<std::uint32_t> numbers;
  int calls_with_frames = 0;
};
Batches receive_many_numbers(Bus& bus, std::size_t n) {
  Batches out;
  std::array<RxFrame, 16> batch{};
  while (out.numbers.size() < n) {
    const std::size_t got = bus.receive_many(batch);
    if (got > 0) {
      ++out.calls_with_frames;
      for (std::size_t i = 0; i < got; ++i) out.numbers.push_back(number_of(batch[i].frame));
      continue;
    }
    pollfd p{bus.fd(), POLLIN, 0};
    if (::poll(&p, 1, kWaitMs) <= 0) break;
  }
  return out;
}

/// Both clients accepted by the hub: b's hello reached a.
void settle(IpcBus& a, IpcBus& b) {
  REQUIRE_FALSE(b.send(numbered(0xFFFF)));
  REQUIRE(receive_many_numbers(a, 1).numbers == std::vector<std::uint32_t>{0xFFFF});
}

}  // namespace

TEST_CASE("Bus defaults: receive_many loops receive, hold/flush send at once, the link is Up", "[bus]") {
  MinimalBus bus;
  for (std::uint32_t i = 0; i < 5; ++i) bus.rx.push_back(numbered(i));

  std::array<RxFrame, 3> three{};
  REQUIRE(bus.receive_many(three) == 3);  // a full span ends the batch
  CHECK(number_of(three[0].frame) == 0);
  CHECK(number_of(three[2].frame) == 2);
  CHECK(three[0].timestamp == std::chrono::nanoseconds(5));  // as receive() gave it
  std::array<RxFrame, 8> eight{};
  REQUIRE(bus.receive_many(eight) == 2);  // then the rest, and it found the bus empty
  CHECK(number_of(eight[1].frame) == 4);
  CHECK(bus.receive_many(eight) == 0);
  CHECK(bus.receive_many(std::span<RxFrame>{}) == 0);

  bus.hold();
  REQUIRE_FALSE(bus.send(numbered(7)));
  CHECK(bus.sent.size() == 1);  // no queue: held or not, send() hands it over
  bus.flush();
  CHECK(bus.sent.size() == 1);

  CHECK(bus.link_state() == LinkState::Up);
  CHECK_FALSE(bus.error());
  CHECK(std::string(to_string(LinkState::Disconnected)) == "disconnected");
}

TEST_CASE("sim: receive_many takes the endpoint's frames in bus order, and the link goes Disconnected with the SimBus",
          "[bus][sim]") {
  SimExecutor ex;
  std::unique_ptr<Bus> listener;
  {
    SimBus sim(ex);
    auto talker = sim.attach("talker");
    listener = sim.attach("listener");
    const std::array filters{Filter{.id = 0x100, .mask = 0x7FF, .inverted = true}};  // all but 0x100
    REQUIRE_FALSE(listener->set_filters(filters));
    talker->hold();  // the default: the sim: bus queues every frame anyway
    for (std::uint32_t i = 0; i < 40; ++i) REQUIRE_FALSE(talker->send(numbered(i)));
    talker->flush();
    ex.run_all(TimePoint::max());

    std::array<RxFrame, 16> batch{};
    std::vector<std::uint32_t> got;
    for (std::size_t n = listener->receive_many(batch); n > 0; n = listener->receive_many(batch))
      for (std::size_t i = 0; i < n; ++i) got.push_back(number_of(batch[i].frame));
    std::vector<std::uint32_t> expected = zero_to(40);
    std::erase(expected, 0u);  // numbered(0) is 0x100: filtered
    CHECK(got == expected);
    CHECK(listener->counters().rx_filtered == 1);
    CHECK(listener->link_state() == LinkState::Up);
    CHECK_FALSE(listener->error());
  }
  CHECK(listener->link_state() == LinkState::Disconnected);
  CHECK(listener->error() == BusErrc::Disconnected);
}

TEST_CASE("ipc: receive_many and hold/flush through Bus, in order, in batches", "[bus][ipc]") {
  Folder folder;
  const auto hub = start_hub(folder.path + "/bus.sock");
  std::unique_ptr<Bus> a = IpcBus::connect(folder.path + "/bus.sock");
  std::unique_ptr<Bus> b = IpcBus::connect(folder.path + "/bus.sock");
  settle(static_cast<IpcBus&>(*a), static_cast<IpcBus&>(*b));

  constexpr std::uint32_t kCount = 100;
  a->hold();
  for (std::uint32_t i = 0; i < kCount; ++i) REQUIRE_FALSE(a->send(numbered(i)));
  CHECK(a->counters().tx_frames == IpcBus::kSendBatch);  // held: only the full queue went
  a->flush();
  CHECK(a->counters().tx_frames == kCount);
  // Wait (bounded) until the hub has put all of them in b's socket, so that the
  // batch count below does not race the hub's forwarding: on a SOCK_SEQPACKET
  // socket FIONREAD is the whole queue's size (16 bytes per classic frame).
  const auto queued_bytes = [&] {
    int n = 0;
    return ::ioctl(b->fd(), FIONREAD, &n) == 0 ? n : -1;
  };
  for (int waited_ms = 0; queued_bytes() < static_cast<int>(kCount * 16) && waited_ms < 5000; waited_ms += 5)
    ::poll(nullptr, 0, 5);
  REQUIRE(queued_bytes() == static_cast<int>(kCount * 16));
  const Batches got = receive_many_numbers(*b, kCount);
  CHECK(got.numbers == zero_to(kCount));
  CHECK(got.calls_with_frames == static_cast<int>((kCount + 15) / 16));  // 16 per call: one recvmmsg each
  CHECK(a->link_state() == LinkState::Up);
  CHECK_FALSE(a->error());
}

TEST_CASE("ipc: a watched client's link goes from Up to Disconnected when the hub goes away", "[bus][ipc][executor]") {
  Folder folder;
  const std::string path = folder.path + "/gone.sock";
  auto hub = start_hub(path);
  std::unique_ptr<Bus> a = IpcBus::connect(path);
  std::unique_ptr<Bus> b = IpcBus::connect(path);
  settle(static_cast<IpcBus&>(*a), static_cast<IpcBus&>(*b));

  RealTimeExecutor executor;
  std::vector<LinkState> seen;  // each change, as a program's periodic check sees it
  executor.watch(*a, [](const RxFrame&) {});
  std::function<void()> check = [&] {
    const LinkState now = a->link_state();
    if (seen.empty() || seen.back() != now) seen.push_back(now);
    if (now == LinkState::Disconnected) {
      executor.stop();
      return;
    }
    executor.schedule_after(std::chrono::milliseconds(1), check);
  };
  executor.post(check);
  executor.post([&] { hub.reset(); });  // the hub goes away while the executor runs
  executor.run_for(std::chrono::seconds(10));
  executor.unwatch(*a);

  CHECK(seen == std::vector<LinkState>{LinkState::Up, LinkState::Disconnected});
  CHECK(a->error() == BusErrc::Disconnected);
  CHECK(a->send(numbered(1)) == BusErrc::Disconnected);
}
