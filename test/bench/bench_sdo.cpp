// SDO client to server (CiA 301 §7.2.4): expedited round trips per second,
// and segmented / block throughput in bytes per second, over sim: (virtual
// time, one thread) and over ipc: (server and client on two threads, each
// with its own RealTimeExecutor and hub connection; the hub on a third).
//
// Each row's "items" are round trips (expedited) or value bytes (segmented,
// block: a 4 KiB and a 64 KiB DOMAIN). Beside each rate: can_1M, the rate of
// the same transfer on a 1 Mbit/s CAN bus, measured in the same run on the
// sim: bus's bit-timing model (frames back to back, stuff bits included), and
// x_can_1M, the measured rate over it. Failed transfers show as success < 100 %.
// per_cpu_s / cpus_used: see bench::CpuMeter (the load-independent cost).
//
// Targets over ipc: (benchmarks issue): >= 50,000 expedited round trips/s,
// >= 5 MB/s block transfer.
//
// Where an ipc: round trip's time goes. It makes four hops: client -> hub ->
// server -> hub -> client, each one thread reading with one recvmmsg() and
// writing with one sendmmsg() (the executor's receive_many / hold-flush, the
// hub's batches): CPU per round trip is 1 / per_cpu_s, all threads together.
// The rest of the wall time is the threads waking: sleeps_per_item counts
// the voluntary context switches per item, i.e. a thread that found nothing
// to do, slept in epoll_wait and was woken by the next frame (about 3 per
// round trip with the hub sleeping: the client, the server and the hub at
// least once). On a VM a wakeup costs more than the hop's system calls; with
// the hub busy-polling (the *_hub_polls rows, IpcHub::Options::busy_poll)
// it catches the answers without sleeping, at the price of CPU. cpus_used
// says how much of the machine the process got: on a loaded machine the
// wall-clock rate is mostly the scheduler's.

#include <benchmark/benchmark.h>

#include <array>
#include <canopen/bus.hpp>
#include <canopen/ipc_bus.hpp>
#include <canopen/od.hpp>
#include <canopen/realtime_executor.hpp>
#include <canopen/sdo_client.hpp>
#include <canopen/sdo_server.hpp>
#include <canopen/service_driver.hpp>
#include <canopen/sim_bus.hpp>
#include <canopen/sim_executor.hpp>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <random>
#include <vector>

#include "bench_can.hpp"

namespace {

using namespace std::chrono_literals;
using canopen::DataType;
using canopen::SdoResult;
using canopen::TimePoint;

constexpr std::uint8_t kNode = 5;
constexpr std::uint16_t kU32 = 0x2000;              // expedited: 4 bytes
constexpr std::uint16_t kSegmentedDomain = 0x2011;  // segmented: kSegmentedBytes
constexpr std::uint16_t kBlockDomain = 0x2012;      // block: kBlockBytes
constexpr std::size_t kSegmentedBytes = 4 * 1024;
constexpr std::size_t kBlockBytes = 64 * 1024;
constexpr std::uint32_t kU32Value = 0x1234'5678;

constexpr double kExpeditedTarget = 50'000.0;  // round trips/s over ipc
constexpr double kBlockTarget = 5e6;           // bytes/s over ipc

enum class Transfer {
  ExpeditedUpload,
  ExpeditedDownload,
  SegmentedUpload,
  SegmentedDownload,
  BlockUpload,
  BlockDownload,
};

bool expedited(Transfer t) { return t == Transfer::ExpeditedUpload || t == Transfer::ExpeditedDownload; }
bool block(Transfer t) { return t == Transfer::BlockUpload || t == Transfer::BlockDownload; }

/// What one transfer counts for: a round trip, or its value's bytes.
double items_of(Transfer t) {
  if (expedited(t)) {
    return 1.0;
  }
  return static_cast<double>(block(t) ? kBlockBytes : kSegmentedBytes);
}

std::vector<std::uint8_t> seeded_bytes(std::size_t n) {
  std::mt19937_64 engine(bench::kSeed);
  std::uniform_int_distribution<unsigned> byte(0, 255);
  std::vector<std::uint8_t> out(n);
  for (std::uint8_t& b : out) {
    b = static_cast<std::uint8_t>(byte(engine));
  }
  return out;
}

const std::vector<std::uint8_t>& segmented_value() {
  static const std::vector<std::uint8_t> v = seeded_bytes(kSegmentedBytes);
  return v;
}
const std::vector<std::uint8_t>& block_value() {
  static const std::vector<std::uint8_t> v = seeded_bytes(kBlockBytes);
  return v;
}

/// The server's dictionary: one UNSIGNED32 and two DOMAINs holding the values
/// the uploads read (downloads write values of the same size back).
std::unique_ptr<canopen::ObjectDictionary> make_dictionary() {
  auto od = std::make_unique<canopen::ObjectDictionary>();
  od->add_var(kU32, {.name = "u32", .type = DataType::Unsigned32});
  od->add_var(kSegmentedDomain, {.name = "segmented domain", .type = DataType::Domain})
      .assign(std::span<const std::uint8_t>(segmented_value()));
  od->add_var(kBlockDomain, {.name = "block domain", .type = DataType::Domain})
      .assign(std::span<const std::uint8_t>(block_value()));
  return od;
}

/// Starts one transfer of kind `t`; `done` gets the result.
void start(Transfer t, canopen::SdoClient& client, TimePoint now, canopen::FrameSink& out,
           canopen::SdoClient::Callback done) {
  const canopen::SdoRequestOptions by_block{.block = true};
  switch (t) {
    case Transfer::ExpeditedUpload:
      client.upload(now, out, kU32, 0, std::move(done));
      break;
    case Transfer::ExpeditedDownload:
      client.download_value(now, out, kU32, 0, kU32Value, std::move(done));
      break;
    case Transfer::SegmentedUpload:
      client.upload(now, out, kSegmentedDomain, 0, std::move(done));
      break;
    case Transfer::SegmentedDownload:
      client.download(now, out, kSegmentedDomain, 0, segmented_value(), std::move(done));
      break;
    case Transfer::BlockUpload:
      client.upload(now, out, kBlockDomain, 0, std::move(done), by_block);
      break;
    case Transfer::BlockDownload:
      client.download(now, out, kBlockDomain, 0, block_value(), std::move(done), by_block);
      break;
  }
}

/// Whether the transfer succeeded and an upload brought the whole value.
bool succeeded(Transfer t, const SdoResult& r) {
  if (!r) {
    return false;
  }
  switch (t) {
    case Transfer::ExpeditedUpload:
      return r.data.size() == 4;
    case Transfer::SegmentedUpload:
      return r.data.size() == kSegmentedBytes;
    case Transfer::BlockUpload:
      return r.data.size() == kBlockBytes;
    default:
      return true;
  }
}

// ---- sim: ---------------------------------------------------------------------

/// Client and server on one sim: bus, one SimExecutor.
struct SimPair {
  SimPair() {
    server_driver.add(server);
    client_driver.add(client);
  }

  bool run_one(Transfer t) {
    bool done = false;
    bool ok = false;
    start(t, client, executor.now(), client_driver.sink(), [&](const SdoResult& r) {
      done = true;
      ok = succeeded(t, r);
    });
    client_driver.poke();
    executor.run_until([&] { return done; }, executor.now() + 60s);
    return ok;
  }

  std::shared_ptr<spdlog::logger> log = bench::silent_logger();
  canopen::SimExecutor executor;
  canopen::SimBus bus{executor, canopen::SimBusOptions{.bitrate = bench::kBitrate}};
  std::unique_ptr<canopen::Bus> server_bus = bus.attach();
  std::unique_ptr<canopen::Bus> client_bus = bus.attach();
  std::unique_ptr<canopen::ObjectDictionary> dictionary = make_dictionary();
  canopen::SdoServer server{*dictionary, kNode, log};
  canopen::SdoClient client{kNode, log};
  canopen::ServiceDriver server_driver{executor, *server_bus, nullptr};
  canopen::ServiceDriver client_driver{executor, *client_bus, nullptr};
};

/// Items per second of transfer `t` on a 1 Mbit/s CAN bus: one transfer's
/// virtual time on the sim: bus (after a first one, so nothing is cold).
double can_rate_of(Transfer t) {
  static std::map<Transfer, double> rates;
  auto it = rates.find(t);
  if (it == rates.end()) {
    SimPair pair;
    pair.run_one(t);
    const TimePoint before = pair.executor.now();
    const bool ok = pair.run_one(t);
    const double seconds = std::chrono::duration<double>(pair.executor.now() - before).count();
    it = rates.emplace(t, ok && seconds > 0.0 ? items_of(t) / seconds : 0.0).first;
  }
  return it->second;
}

void report(benchmark::State& state, Transfer t, std::uint64_t ok, std::uint64_t tried,
            const bench::CpuMeter& meter) {
  const double items = items_of(t) * static_cast<double>(ok);
  meter.report(state, items);
  state.SetItemsProcessed(static_cast<std::int64_t>(items));
  state.counters["success_rate"] = tried > 0 ? static_cast<double>(ok) / static_cast<double>(tried) : 0.0;
  bench::report_against_limit(state, "can_1M", items, can_rate_of(t));
}

void bm_sdo_sim(benchmark::State& state, Transfer t) {
  SimPair pair;
  pair.run_one(t);  // warm: buffers grown, pools filled
  std::uint64_t ok = 0;
  std::uint64_t tried = 0;
  bench::CpuMeter meter;
  meter.start();
  for (auto _ : state) {
    if (pair.run_one(t)) {
      ++ok;
    }
    ++tried;
  }
  meter.stop();
  report(state, t, ok, tried, meter);
}

// ---- ipc: ---------------------------------------------------------------------

/// The SDO server and its dictionary, on an IpcServiceThread.
struct IpcServer {
  std::unique_ptr<canopen::ObjectDictionary> dictionary = make_dictionary();
  canopen::SdoServer server{*dictionary, kNode, bench::silent_logger()};
  std::unique_ptr<canopen::ServiceDriver> driver;  // last: it goes first
};

std::shared_ptr<void> serve_sdo(canopen::Bus& bus, canopen::RealTimeExecutor& executor) {
  auto served = std::make_shared<IpcServer>();
  served->driver = std::make_unique<canopen::ServiceDriver>(executor, bus, nullptr);
  served->driver->add(served->server);
  return served;
}

/// hub_busy_poll true: the same with the hub busy-polling kHubBusyPoll after
/// each frame (IpcHub::Options::busy_poll, off by default), measured in the
/// same run: sleeps_per_item shows the wakeups it saves, per_cpu_s what it costs.
constexpr std::chrono::microseconds kHubBusyPoll{50};

void bm_sdo_ipc(benchmark::State& state, Transfer t, bool hub_busy_poll) {
  bench::PrivateHub hub(4096, 0, hub_busy_poll ? kHubBusyPoll : std::chrono::microseconds{0});
  bench::IpcServiceThread server(hub.path(), serve_sdo);
  // The client, on the benchmark's thread.
  canopen::RealTimeExecutor executor;
  const std::unique_ptr<canopen::IpcBus> bus = canopen::IpcBus::connect(hub.path());
  canopen::SdoClient client(kNode, bench::silent_logger());
  canopen::ServiceDriver driver(executor, *bus, nullptr);
  driver.add(client);
  auto run_one = [&] {
    bool ok = false;
    start(t, client, executor.now(), driver.sink(), [&](const SdoResult& r) {
      ok = succeeded(t, r);
      executor.stop();
    });
    driver.poke();
    executor.run();
    return ok;
  };
  // The hub takes a moment to accept both connections: warm up until a
  // transfer has gone through (a first request may time out).
  for (int i = 0; i < 3 && !run_one(); ++i) {
  }
  std::uint64_t ok = 0;
  std::uint64_t tried = 0;
  bench::CpuMeter meter;
  meter.start();
  for (auto _ : state) {
    if (run_one()) {
      ++ok;
    }
    ++tried;
  }
  meter.stop();
  report(state, t, ok, tried, meter);
  if (hub_busy_poll) {
    return;  // the alternative, not the default the target is for
  }
  if (expedited(t)) {
    state.counters["target_rate"] = kExpeditedTarget;
  } else if (block(t)) {
    state.counters["target_rate"] = kBlockTarget;
  }
}

}  // namespace

BENCHMARK_CAPTURE(bm_sdo_sim, expedited_upload_round_trips, Transfer::ExpeditedUpload)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_sim, expedited_download_round_trips, Transfer::ExpeditedDownload)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_sim, segmented_upload_4KiB_bytes, Transfer::SegmentedUpload)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_sim, segmented_download_4KiB_bytes, Transfer::SegmentedDownload)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_sim, block_upload_64KiB_bytes, Transfer::BlockUpload)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_sim, block_download_64KiB_bytes, Transfer::BlockDownload)->UseRealTime();

BENCHMARK_CAPTURE(bm_sdo_ipc, expedited_upload_round_trips, Transfer::ExpeditedUpload, false)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_ipc, expedited_download_round_trips, Transfer::ExpeditedDownload, false)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_ipc, segmented_upload_4KiB_bytes, Transfer::SegmentedUpload, false)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_ipc, segmented_download_4KiB_bytes, Transfer::SegmentedDownload, false)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_ipc, block_upload_64KiB_bytes, Transfer::BlockUpload, false)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_ipc, block_download_64KiB_bytes, Transfer::BlockDownload, false)->UseRealTime();
// The hub busy-polling 50 us after each frame (off by default).
BENCHMARK_CAPTURE(bm_sdo_ipc, expedited_upload_round_trips_hub_polls, Transfer::ExpeditedUpload, true)->UseRealTime();
BENCHMARK_CAPTURE(bm_sdo_ipc, block_upload_64KiB_bytes_hub_polls, Transfer::BlockUpload, true)->UseRealTime();
