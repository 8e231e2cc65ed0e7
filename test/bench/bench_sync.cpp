// The 2 ms SYNC cycle (CiA 301 §7.2.5) of the five-axis robot.
//
// bm_sync_jitter_ipc_2ms: a SyncProducer (0x1005 = 0x40000080, 0x1006 =
// 2000 µs) on a RealTimeExecutor of its own thread sends SYNC over ipc:; a
// consumer on another thread and executor takes each SYNC's arrival time
// (its executor's clock when the frame is handed to it). Jitter is
// |arrival interval - 2 ms|: p50/p99/max in µs, beside the target p99 <= 100 µs
// (x_p99_target = p99 / 100 µs; above 1 misses). producer_p99_us is the same
// figure for the producer's own send times, and latency_p50/p99_us the
// one-way delay from send to arrival, so the table shows how much of the
// jitter is the producer's timer wake-up and how much the transport and the
// consumer's wake-up. Real time: the machine's load shows directly in these
// numbers. rt:0 asks for no real-time priority (as the programs run); rt:1
// runs the producer, the hub and the consumer at SCHED_FIFO 50 (skipped where
// that is not permitted), which is how a 2 ms cycle is deployed.
//
// bm_cycle_2ms_five_axes_sim: the bus load a 2 ms cycle of five axes needs at
// 1 Mbit/s: per SYNC one RPDO2 to each axis (controlword + target position,
// 6 bytes) and one TPDO2 from each (statusword + position actual, 6 bytes),
// CiA 402's default PDO set. Computed from SimBus::frame_duration (bus_load:
// seeded random payloads; bus_load_worst: payloads of zeros, the heaviest
// stuffing), and cross-checked by running the cycle on the sim: bus
// (bus_load_sim, from SimBusStats; cycle_busy_us_max: from the SYNC's start
// to the end of the cycle's last frame, with x_period its share of the
// 2000 µs period). items/s: cycles simulated per wall second.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <canopen/bus.hpp>
#include <canopen/ipc_bus.hpp>
#include <canopen/realtime_executor.hpp>
#include <canopen/service.hpp>
#include <canopen/service_driver.hpp>
#include <canopen/sim_bus.hpp>
#include <canopen/sim_executor.hpp>
#include <canopen/sync.hpp>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "bench_can.hpp"

namespace {

using namespace std::chrono_literals;
using canopen::Duration;
using canopen::TimePoint;

constexpr std::uint32_t kCobIdSyncProducer = 0x4000'0080;  // 0x1005: bit 30 = generate, CAN-ID 0x080
constexpr std::uint32_t kPeriodUs = 2000;                  // 0x1006
constexpr Duration kPeriod = std::chrono::microseconds(kPeriodUs);
constexpr Duration kJitterRun = 4s;  // 2000 SYNCs: a p99 of 20 samples
constexpr double kP99TargetUs = 100.0;
constexpr std::uint8_t kAxes = 5;
constexpr std::size_t kPdoBytes = 6;  // RPDO2 / TPDO2 of the default PDO set
constexpr int kCyclesPerIteration = 500;  // one simulated second
constexpr int kRtPriority = 50;           // SCHED_FIFO, as a cyclic task would run

double us(Duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

struct Jitter {
  double p50 = 0.0;
  double p99 = 0.0;
  double max = 0.0;
  std::size_t intervals = 0;
};

/// |interval - period| over successive times, in µs.
Jitter jitter_of(const std::vector<TimePoint>& times) {
  std::vector<double> deviations;
  for (std::size_t i = 1; i < times.size(); ++i) {
    deviations.push_back(std::abs(us(times[i] - times[i - 1]) - static_cast<double>(kPeriodUs)));
  }
  Jitter j;
  if (deviations.empty()) {
    return j;
  }
  std::sort(deviations.begin(), deviations.end());
  auto at = [&](double q) {
    return deviations[std::min(deviations.size() - 1, static_cast<std::size_t>(q * static_cast<double>(deviations.size())))];
  };
  j.p50 = at(0.50);
  j.p99 = at(0.99);
  j.max = deviations.back();
  j.intervals = deviations.size();
  return j;
}

// ---- SYNC jitter over ipc: -----------------------------------------------------

/// The SYNC producer, on an IpcServiceThread: the times it sent SYNCs go to
/// `sent`, to be read once the thread has stopped.
struct IpcProducer {
  canopen::SyncProducer producer{kCobIdSyncProducer, kPeriodUs, 0, bench::silent_logger()};
  std::unique_ptr<canopen::ServiceDriver> driver;  // last: it goes first
};

bench::IpcServiceThread::Setup produce_sync(std::vector<TimePoint>& sent, int rt_priority, bool& rt_granted) {
  return [&sent, rt_priority, &rt_granted](canopen::Bus& bus, canopen::RealTimeExecutor& executor) {
    rt_granted = rt_priority > 0 && bench::set_realtime_priority(rt_priority);
    auto served = std::make_shared<IpcProducer>();
    served->producer.on_sync([&sent](const canopen::SyncEvent& sync) { sent.push_back(sync.time); });
    served->driver = std::make_unique<canopen::ServiceDriver>(executor, bus, nullptr);
    served->producer.set_active(true, executor.now());
    served->driver->add(served->producer);
    return std::shared_ptr<void>(served);
  };
}

void bm_sync_jitter_ipc_2ms(benchmark::State& state) {
  const int rt_priority = state.range(0) != 0 ? kRtPriority : 0;
  bench::PrivateHub hub(4096, rt_priority);
  const bool consumer_rt = rt_priority > 0 && bench::set_realtime_priority(rt_priority);
  canopen::RealTimeExecutor executor;
  const std::unique_ptr<canopen::IpcBus> bus = canopen::IpcBus::connect(hub.path());
  std::vector<TimePoint> arrivals;
  arrivals.reserve(4096);
  executor.watch(*bus, [&](const canopen::RxFrame& rx) {
    if (rx.frame.id == canopen::kCobIdSync && !rx.frame.is_extended()) {
      arrivals.push_back(executor.now());
    }
  });
  std::vector<TimePoint> sent_times;
  sent_times.reserve(4096);
  bool producer_rt = false;
  bench::IpcServiceThread producer(hub.path(), produce_sync(sent_times, rt_priority, producer_rt));
  for (auto _ : state) {
    executor.run_for(kJitterRun);
  }
  producer.stop();
  executor.unwatch(*bus);
  if (consumer_rt) {
    bench::set_realtime_priority(0);
  }
  if (rt_priority > 0 && !(consumer_rt && producer_rt && hub.rt_granted())) {
    state.SkipWithError("skipped: SCHED_FIFO is not permitted here (needs CAP_SYS_NICE or RLIMIT_RTPRIO)");
    return;
  }

  const Jitter consumer = jitter_of(arrivals);
  const Jitter sent = jitter_of(sent_times);
  state.SetItemsProcessed(static_cast<std::int64_t>(arrivals.size()));
  state.counters["p50_us"] = consumer.p50;
  state.counters["p99_us"] = consumer.p99;
  state.counters["max_us"] = consumer.max;
  state.counters["p99_target_us"] = kP99TargetUs;
  state.counters["x_p99_target"] = consumer.p99 / kP99TargetUs;
  state.counters["producer_p99_us"] = sent.p99;
  state.counters["producer_max_us"] = sent.max;
  // One-way latency, producer's send to consumer's arrival: both executors
  // read the same steady clock. SYNC n pairs with arrival n (the consumer
  // listens before the producer starts, and the hub dropped nothing).
  std::vector<double> latencies;
  for (std::size_t i = 0; i < std::min(arrivals.size(), sent_times.size()); ++i) {
    latencies.push_back(us(arrivals[i] - sent_times[i]));
  }
  std::sort(latencies.begin(), latencies.end());
  if (!latencies.empty()) {
    state.counters["latency_p50_us"] = latencies[latencies.size() / 2];
    state.counters["latency_p99_us"] = latencies[latencies.size() * 99 / 100];
  }
  state.counters["hub_dropped"] = static_cast<double>(hub.hub.stats().dropped);
  state.counters["syncs_sent"] = static_cast<double>(sent_times.size());
  state.counters["syncs_heard"] = static_cast<double>(arrivals.size());
}

// ---- the five-axis cycle on sim: ------------------------------------------------

canopen::Frame pdo(std::uint32_t id, std::mt19937_64* engine) {
  canopen::Frame f;
  f.id = id;
  f.len = kPdoBytes;
  if (engine != nullptr) {
    std::uniform_int_distribution<unsigned> byte(0, 255);
    for (std::size_t i = 0; i < kPdoBytes; ++i) {
      f.data[i] = static_cast<std::uint8_t>(byte(*engine));
    }
  }
  return f;
}

/// One cycle's bus time: SYNC, then an RPDO2 and a TPDO2 per axis. With an
/// engine, random payloads (mean over many cycles: typical stuffing); without,
/// payloads of zeros (the heaviest stuffing).
Duration cycle_bus_time(const canopen::SimBus& bus, std::mt19937_64* engine) {
  Duration total = bus.frame_duration(canopen::make_sync_frame(canopen::kDefaultCobIdSync, std::nullopt));
  for (std::uint8_t n = 1; n <= kAxes; ++n) {
    total += bus.frame_duration(pdo(canopen::cob_id(canopen::FunctionCode::Rpdo2, n), engine));
    total += bus.frame_duration(pdo(canopen::cob_id(canopen::FunctionCode::Tpdo2, n), engine));
  }
  return total;
}

/// The master's side of the cycle: on each SYNC (from SyncProducer::on_sync)
/// it sends the RPDO2s.
void send_rpdos(canopen::FrameSink& out, std::mt19937_64& engine) {
  for (std::uint8_t n = 1; n <= kAxes; ++n) {
    out.send(pdo(canopen::cob_id(canopen::FunctionCode::Rpdo2, n), &engine));
  }
}

/// A listener that measures how long each cycle keeps the bus busy: from the
/// start of the SYNC (the producer's send time: the bus is idle then) to the
/// end of the cycle's last frame.
class CycleMonitor {
 public:
  void on_sync_sent(TimePoint t) {
    close_cycle();
    sync_sent_ = t;
  }
  void on_frame(TimePoint delivered) { last_ = delivered; }
  Duration busy_max() {
    close_cycle();
    return busy_max_;
  }

 private:
  void close_cycle() {
    if (sync_sent_ && last_ > *sync_sent_) {
      busy_max_ = std::max(busy_max_, last_ - *sync_sent_);
    }
  }
  std::optional<TimePoint> sync_sent_;
  TimePoint last_{};
  Duration busy_max_{0};
};

void bm_cycle_2ms_five_axes_sim(benchmark::State& state) {
  canopen::SimExecutor executor;
  canopen::SimBus bus(executor, canopen::SimBusOptions{.bitrate = bench::kBitrate});

  // Computed from the bit-timing model.
  std::mt19937_64 engine(bench::kSeed);
  constexpr int kSampleCycles = 4096;
  Duration sum{0};
  for (int i = 0; i < kSampleCycles; ++i) {
    sum += cycle_bus_time(bus, &engine);
  }
  const double load = us(sum / kSampleCycles) / static_cast<double>(kPeriodUs);
  const double load_worst = us(cycle_bus_time(bus, nullptr)) / static_cast<double>(kPeriodUs);

  // Run on the sim: bus: the master with SYNC producer, five axes answering each SYNC.
  const std::unique_ptr<canopen::Bus> master_bus = bus.attach();
  const std::unique_ptr<canopen::Bus> monitor_bus = bus.attach();
  CycleMonitor monitor;
  executor.watch(*monitor_bus, [&](const canopen::RxFrame&) { monitor.on_frame(executor.now()); });
  canopen::SyncProducer producer(kCobIdSyncProducer, kPeriodUs, 0, bench::silent_logger());
  canopen::ServiceDriver driver(executor, *master_bus, nullptr);  // after the producer: it outlives the driver
  producer.on_sync([&](const canopen::SyncEvent& sync) {
    monitor.on_sync_sent(sync.time);
    send_rpdos(driver.sink(), engine);
  });
  producer.set_active(true, executor.now());
  driver.add(producer);
  std::vector<std::unique_ptr<canopen::Bus>> axes;
  for (std::uint8_t n = 1; n <= kAxes; ++n) {
    axes.push_back(bus.attach());
    canopen::Bus* axis = axes.back().get();
    executor.watch(*axis, [axis, n, &engine](const canopen::RxFrame& rx) {
      if (rx.frame.id == canopen::kCobIdSync) {
        axis->send(pdo(canopen::cob_id(canopen::FunctionCode::Tpdo2, n), &engine));
      }
    });
  }
  executor.run_for(10 * kPeriod);  // settled
  const canopen::SimBusStats before = bus.stats();
  const TimePoint start = executor.now();
  std::int64_t cycles = 0;
  bench::CpuMeter meter;
  meter.start();
  for (auto _ : state) {
    executor.run_for(kCyclesPerIteration * kPeriod);
    cycles += kCyclesPerIteration;
  }
  meter.stop();
  meter.report(state, static_cast<double>(cycles));
  const Duration simulated = executor.now() - start;
  const double load_sim = bus.stats().since(before).load(simulated);
  for (const auto& axis : axes) {
    executor.unwatch(*axis);
  }
  executor.unwatch(*monitor_bus);

  state.SetItemsProcessed(cycles);
  state.counters["bus_load"] = load;
  state.counters["bus_load_worst"] = load_worst;
  state.counters["bus_load_sim"] = load_sim;
  const Duration busy = monitor.busy_max();
  state.counters["cycle_busy_us_max"] = us(busy);
  state.counters["x_period"] = us(busy) / static_cast<double>(kPeriodUs);
}

}  // namespace

// rt 0: as the programs run (SCHED_OTHER); 1: producer, hub and consumer
// threads at SCHED_FIFO 50, as a real-time deployment of the cycle would run.
BENCHMARK(bm_sync_jitter_ipc_2ms)->ArgName("rt")->Arg(0)->Arg(1)->Iterations(1)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(bm_cycle_2ms_five_axes_sim)->UseRealTime();
