// Frames per second through each transport, against the CAN limit at 1 Mbit/s
// (bench_can.hpp: derived from SimBus::frame_duration, about 8,900 classic
// 8-byte frames/s at best).
//
// Topology, the same on every transport: N talkers (1 or 6) and one listener
// (a candump), all endpoints of one bus, driven round-robin by the benchmark's
// thread: each round every talker offers a burst of frames, then every
// endpoint reads what it has (ipc: with IpcBus::receive_many; a talker's
// burst in one send() per frame, or batched: in one sendmmsg). On ipc: the
// talkers keep at most kWindow frames in flight (offered, not yet heard by the
// listener), so the rate is what the hub carries without loss. Counted:
//   items/s        frames the listener received: the bus's frame rate;
//   offered_per_s  frames the talkers' send() accepted;
//   refused_per_s  frames send() refused (TxQueueFull: the transport is behind);
//   fanout_per_s   frames delivered to all endpoints (each talker also
//                  receives the others': N = 6 gives 6 receivers per frame);
//   hub_dropped    ipc: frames the hub dropped for a full client queue.
// Target (benchmarks issue): ipc >= 100,000 frames/s with 6 clients.
//
// sim: runs on virtual time: items/s is frames simulated per wall second, and
// virtual_per_s the frames per simulated second, which the bit-timing model
// holds at the CAN limit (x_can_best of it is at most 1).
//
// socketcan: only where vcan0 exists and is up; elsewhere the rows say why
// they were skipped.

#include <benchmark/benchmark.h>
#include <poll.h>

#include <array>
#include <canopen/bus.hpp>
#include <canopen/ipc_bus.hpp>
#include <canopen/sim_bus.hpp>
#include <canopen/sim_executor.hpp>
#include <canopen/socketcan_bus.hpp>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "bench_can.hpp"

namespace {

using namespace std::chrono_literals;

constexpr std::size_t kBurst = 8;          // frames per talker per round
constexpr std::size_t kFrameRing = 4096;   // distinct frames cycled through
constexpr std::size_t kWindow = 192;       // ipc: frames in flight (below the sockets' buffers)
constexpr double kIpcTarget = 100'000.0;   // frames/s with 6 clients
constexpr char kVcan[] = "vcan0";

struct Tally {
  std::uint64_t offered = 0;
  std::uint64_t refused = 0;
  std::uint64_t heard = 0;   // by the listener
  std::uint64_t fanout = 0;  // by every endpoint
};

void report(benchmark::State& state, const Tally& t, const bench::CpuMeter& meter) {
  using benchmark::Counter;
  meter.report(state, static_cast<double>(t.heard));
  state.SetItemsProcessed(static_cast<std::int64_t>(t.heard));
  state.counters["offered_per_s"] = Counter(static_cast<double>(t.offered), Counter::kIsRate);
  state.counters["refused_per_s"] = Counter(static_cast<double>(t.refused), Counter::kIsRate);
  state.counters["fanout_per_s"] = Counter(static_cast<double>(t.fanout), Counter::kIsRate);
  bench::report_against_limit(state, "can_best", static_cast<double>(t.heard),
                              bench::can_limit().best_frames_per_s());
}

// One round: each talker offers kBurst frames; `before_burst` / `after_burst`
// (if given) run around each talker's burst.
void offer(std::span<const std::unique_ptr<canopen::Bus>> talkers, const std::vector<canopen::Frame>& frames,
           std::size_t& next, Tally& t, void (*before_burst)(canopen::Bus&) = nullptr,
           void (*after_burst)(canopen::Bus&) = nullptr) {
  for (std::size_t i = 0; i < talkers.size(); ++i) {
    if (before_burst != nullptr) {
      before_burst(*talkers[i]);
    }
    for (std::size_t k = 0; k < kBurst; ++k) {
      canopen::Frame f = frames[next];
      next = (next + 1) % frames.size();
      // Talker i owns identifiers i mod N, as every node owns its COB-IDs.
      f.id = static_cast<std::uint32_t>(0x181 + i);
      if (talkers[i]->send(f)) {
        ++t.refused;
      } else {
        ++t.offered;
      }
    }
    if (after_burst != nullptr) {
      after_burst(*talkers[i]);
    }
  }
}

// Every endpoint reads what it has, one receive() at a time.
void receive_all(std::span<const std::unique_ptr<canopen::Bus>> talkers, canopen::Bus& listener, Tally& t) {
  for (const auto& talker : talkers) {
    while (talker->receive()) {
      ++t.fanout;
    }
  }
  while (listener.receive()) {
    ++t.heard;
    ++t.fanout;
  }
}

// ---- sim: ---------------------------------------------------------------------

void bm_sim_frames(benchmark::State& state) {
  const auto talker_count = static_cast<std::size_t>(state.range(0));
  canopen::SimExecutor executor;
  canopen::SimBus bus(executor, canopen::SimBusOptions{.bitrate = bench::kBitrate});
  std::vector<std::unique_ptr<canopen::Bus>> talkers;
  for (std::size_t i = 0; i < talker_count; ++i) {
    talkers.push_back(bus.attach());
  }
  const std::unique_ptr<canopen::Bus> listener = bus.attach();
  const std::vector<canopen::Frame> frames = bench::random_frames(kFrameRing);
  std::size_t next = 0;
  Tally t;
  const canopen::TimePoint start = executor.now();
  bench::CpuMeter meter;
  meter.start();
  for (auto _ : state) {
    offer(talkers, frames, next, t);
    executor.run_all(canopen::TimePoint::max());  // until the last frame is delivered
    receive_all(talkers, *listener, t);
  }
  meter.stop();
  report(state, t, meter);
  const double virtual_s = std::chrono::duration<double>(executor.now() - start).count();
  state.counters["virtual_per_s"] = virtual_s > 0.0 ? static_cast<double>(t.heard) / virtual_s : 0.0;
  state.counters["bus_load"] = bus.stats().load(executor.now() - start);
}

// ---- ipc: ---------------------------------------------------------------------

// batched 1: each talker's burst goes out in one sendmmsg (Bus::hold /
// flush), as the RealTimeExecutor sends what an engine emits in one turn;
// 0: one send() system call per frame.
void hold(canopen::Bus& bus) { bus.hold(); }
void flush(canopen::Bus& bus) { bus.flush(); }

void bm_ipc_frames(benchmark::State& state) {
  const auto talker_count = static_cast<std::size_t>(state.range(0));
  const bool batched = state.range(1) != 0;
  bench::PrivateHub hub;
  std::vector<std::unique_ptr<canopen::Bus>> talkers;
  std::vector<canopen::IpcBus*> readers;  // talkers and listener: everyone reads
  for (std::size_t i = 0; i < talker_count; ++i) {
    auto bus = canopen::IpcBus::connect(hub.path());
    readers.push_back(bus.get());
    talkers.push_back(std::move(bus));
  }
  const std::unique_ptr<canopen::IpcBus> listener = canopen::IpcBus::connect(hub.path());
  readers.push_back(listener.get());
  const std::vector<canopen::Frame> frames = bench::random_frames(kFrameRing);
  std::array<canopen::RxFrame, 64> batch{};
  std::size_t next = 0;
  Tally t;
  const std::uint64_t dropped_before = hub.hub.stats().dropped;
  std::uint64_t batch_dropped = 0;
  bench::CpuMeter meter;
  meter.start();
  for (auto _ : state) {
    // Flow control: at most kWindow frames offered and not yet heard, so the
    // figure is what the hub carries without loss; while the window is full
    // the thread waits in poll() and leaves the CPU to the hub.
    if (t.offered - t.heard + talker_count * kBurst <= kWindow) {
      if (batched) {
        offer(talkers, frames, next, t, hold, flush);
        // What the socket refused at flush() is counted by the bus, not returned.
        std::uint64_t dropped = 0;
        for (const auto& talker : talkers) {
          dropped += talker->counters().tx_dropped;
        }
        t.refused += dropped - batch_dropped;
        t.offered -= dropped - batch_dropped;
        batch_dropped = dropped;
      } else {
        offer(talkers, frames, next, t);
      }
    } else {
      pollfd p{listener->fd(), POLLIN, 0};
      ::poll(&p, 1, 10);
    }
    for (canopen::IpcBus* reader : readers) {
      std::size_t n = 0;
      do {
        n = reader->receive_many(batch);
        t.fanout += n;
        if (reader == listener.get()) {
          t.heard += n;
        }
      } while (n == batch.size());
    }
  }
  meter.stop();
  report(state, t, meter);
  if (talker_count == 6) {
    state.counters["target_rate"] = kIpcTarget;
  }
  state.counters["hub_dropped"] = static_cast<double>(hub.hub.stats().dropped - dropped_before);
}

// ---- socketcan: (vcan0) ---------------------------------------------------------

void bm_socketcan_frames(benchmark::State& state) {
  if (!canopen::SocketCanBus::interface_available(kVcan)) {
    // The reason's first clause ("socketcan:vcan0: this kernel has no SocketCAN"), not its advice.
    std::string why = canopen::SocketCanBus::unavailable_reason(kVcan);
    why = "skipped: " + why.substr(0, why.find(" ("));
    state.SkipWithError(why.c_str());
    for (auto _ : state) {
    }
    return;
  }
  const auto talker_count = static_cast<std::size_t>(state.range(0));
  std::vector<std::unique_ptr<canopen::Bus>> talkers;
  for (std::size_t i = 0; i < talker_count; ++i) {
    talkers.push_back(canopen::SocketCanBus::open(kVcan));
  }
  const std::unique_ptr<canopen::Bus> listener = canopen::SocketCanBus::open(kVcan);
  const std::vector<canopen::Frame> frames = bench::random_frames(kFrameRing);
  std::size_t next = 0;
  Tally t;
  bench::CpuMeter meter;
  meter.start();
  for (auto _ : state) {
    offer(talkers, frames, next, t);
    receive_all(talkers, *listener, t);
  }
  meter.stop();
  report(state, t, meter);
}

}  // namespace

BENCHMARK(bm_sim_frames)->ArgName("clients")->Arg(1)->Arg(6)->UseRealTime();
BENCHMARK(bm_ipc_frames)->ArgNames({"clients", "batched"})->Args({1, 0})->Args({6, 0})->Args({1, 1})->Args({6, 1})->UseRealTime();
BENCHMARK(bm_socketcan_frames)->ArgName("clients")->Arg(1)->Arg(6)->UseRealTime();
