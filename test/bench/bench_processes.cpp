// Figures of the real programs, each run as a child process on an ipc: bus in
// a private folder (DS402_IPC_DIR), in real time.
//
// bm_emulator_memory/nodes:N: ds402-drive-emulator --nodes 1-N serving its own
// hub. Once it says its drives are on, an NMT reset communication to all
// nodes (CiA 301 §7.2.8.3.2.1, 0x000#82 00) must bring N boot-ups (0x700+n,
// data 00); then VmRSS and VmHWM of /proc/PID/status are sampled for 0.5 s of
// running (every drive's control cycle and TPDO timers). rss_MiB is the last
// sample, hwm_MiB the peak the kernel saw; targets (benchmarks issue): <= 16 MiB
// for 5 nodes, <= 64 MiB for 127 (hwm_MiB_target_max: the table says whether
// the peak is within it). The hub is in the emulator's process, so its
// per-client queues (one connection per drive) are counted too.
//
// bm_emulator_idle_cpu: ds402-drive-emulator --nodes 1-5 standing in
// Pre-operational with no client on its own ipc: hub: the CPU the process
// (drives, hub, every thread) uses over 10 s of wall time after it is up,
// from utime + stime of /proc/PID/stat (one clock tick, 10 ms, is 0.1 % of
// 10 s); cpu_percent of one core, target <= 0.2 % (the issue on
// event-driven drives; 1.6 % when every drive ran each 1 ms cycle).
//
// bm_getabspos_latency: libgetabspos.so (linked, as a CNC controller that does
// not dlopen it would) against five emulated drives that ds402-master
// home-all has homed. first_call_ms: the first call, which attaches to the bus
// and waits for every axis's TPDOs (bound 350 ms, getabspos.h); then each
// call is timed alone on the steady clock: p50_us, p99_us, max_us (target
// median <= 10 µs); success_rate: the calls that returned GETABSPOS_OK.

#include <benchmark/benchmark.h>
#include <stdlib.h>

#include <algorithm>
#include <array>
#include <canopen/bus.hpp>
#include <canopen/ipc_bus.hpp>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "bench_can.hpp"
#include "bench_process.hpp"
#include "getabspos.h"

namespace {

using namespace std::chrono_literals;

constexpr double kMiB = 1024.0;  // KiB per MiB
constexpr double kMemoryTargetFiveMiB = 16.0;
constexpr double kMemoryTargetAllMiB = 64.0;  // 127 nodes
constexpr double kGetAbsPosMedianTargetUs = 10.0;
constexpr double kFirstCallBoundMs = 350.0;  // getabspos.h
constexpr int kLatencyCalls = 200'000;
constexpr double kIdleCpuTargetPercent = 0.2;  // five idle drives, natively
constexpr auto kIdleWindow = 10s;

std::vector<std::string> emulator_command(const std::string& bus, int nodes, double time_scale) {
  return {DS402_EMULATOR_PATH, "--bus", bus, "--config", DS402_ROBOT_TOML, "--nodes", "1-" + std::to_string(nodes),
          "--time-scale", std::to_string(time_scale), "--log-level", "info"};
}

/// The emulator, up: its hub's socket exists and it said its drives are on.
/// Throws with its stderr if it does not get there in 30 s.
std::unique_ptr<bench::ChildProcess> start_emulator(const bench::TempDir& dir, const std::string& name, int nodes,
                                                    double time_scale) {
  auto emulator = std::make_unique<bench::ChildProcess>(emulator_command("ipc:" + name, nodes, time_scale),
                                                        dir.file("emulator.out"), dir.file("emulator.err"));
  const std::string said = std::to_string(nodes) + " drive(s) on";
  const bool up = bench::wait_until(
      [&] {
        return !emulator->running() ||
               (std::filesystem::exists(dir.file(name + ".sock")) && emulator->err().find(said) != std::string::npos);
      },
      30s);
  if (!up || !emulator->running()) {
    throw std::runtime_error("ds402-drive-emulator did not come up:\n" + emulator->err());
  }
  return emulator;
}

/// Resets communication on every node and waits until each of `nodes` boot-ups
/// has been heard; false after 10 s.
bool reset_and_await_boot_ups(const std::string& socket_path, int nodes) {
  const std::unique_ptr<canopen::IpcBus> bus = canopen::IpcBus::connect(socket_path);
  canopen::Frame reset;
  reset.id = 0x000;
  reset.len = 2;
  reset.data[0] = 0x82;  // reset communication
  reset.data[1] = 0x00;  // all nodes
  if (bus->send(reset)) {
    return false;
  }
  std::set<std::uint32_t> booted;
  std::array<canopen::RxFrame, 64> batch{};
  return bench::wait_until(
      [&] {
        for (std::size_t n = bus->receive_many(batch); n > 0; n = bus->receive_many(batch)) {
          for (std::size_t i = 0; i < n; ++i) {
            const canopen::Frame& f = batch[i].frame;
            if (f.id > 0x700 && f.id <= 0x77F && f.len == 1 && f.data[0] == 0x00) {
              booted.insert(f.id);
            }
          }
        }
        return booted.size() >= static_cast<std::size_t>(nodes);
      },
      10s);
}

void bm_emulator_memory(benchmark::State& state) {
  const auto nodes = static_cast<int>(state.range(0));
  double rss = 0.0;
  double hwm = 0.0;
  for (auto _ : state) {
    const bench::TempDir dir;
    ::setenv("DS402_IPC_DIR", dir.path().c_str(), 1);
    const auto emulator = start_emulator(dir, "memory", nodes, 1.0);
    if (!reset_and_await_boot_ups(dir.file("memory.sock"), nodes)) {
      state.SkipWithError("not every node booted after an NMT reset communication");
      break;
    }
    const auto until = std::chrono::steady_clock::now() + 500ms;
    while (std::chrono::steady_clock::now() < until) {
      rss = bench::proc_status_kib(emulator->pid(), "VmRSS").value_or(0.0) / kMiB;
      std::this_thread::sleep_for(20ms);
    }
    hwm = bench::proc_status_kib(emulator->pid(), "VmHWM").value_or(0.0) / kMiB;
  }
  state.counters["nodes"] = nodes;
  state.counters["rss_MiB"] = rss;
  state.counters["hwm_MiB"] = hwm;
  state.counters["hwm_MiB_target_max"] = nodes <= 5 ? kMemoryTargetFiveMiB : kMemoryTargetAllMiB;
  state.counters["hwm_KiB_per_node"] = hwm * kMiB / nodes;
}

void bm_emulator_idle_cpu(benchmark::State& state) {
  double percent = 0.0;
  double window_s = 0.0;
  for (auto _ : state) {
    const bench::TempDir dir;
    ::setenv("DS402_IPC_DIR", dir.path().c_str(), 1);
    const auto emulator = start_emulator(dir, "idle", 5, 1.0);
    std::this_thread::sleep_for(1s);  // boot-ups sent: nothing left to do
    const auto begin = std::chrono::steady_clock::now();
    const std::optional<double> before = bench::proc_cpu_seconds(emulator->pid());
    std::this_thread::sleep_for(kIdleWindow);
    const std::optional<double> after = bench::proc_cpu_seconds(emulator->pid());
    window_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
    if (!before || !after || !emulator->running()) {
      state.SkipWithError(("the emulator's /proc/PID/stat could not be read, or it ended:\n" + emulator->err()).c_str());
      break;
    }
    percent = 100.0 * (*after - *before) / window_s;
  }
  state.counters["cpu_percent"] = percent;
  state.counters["cpu_percent_target_max"] = kIdleCpuTargetPercent;
  state.counters["window_s"] = window_s;
}

void bm_getabspos_latency(benchmark::State& state) {
  const bench::TempDir dir;
  ::setenv("DS402_IPC_DIR", dir.path().c_str(), 1);
  ::setenv("DS402_BUS", "ipc:getabspos", 1);
  ::setenv("DS402_CONFIG", DS402_ROBOT_TOML, 1);
  // Physics 10x real time: homing takes seconds of motion.
  const auto emulator = start_emulator(dir, "getabspos", 5, 10.0);
  bench::ChildProcess master({DS402_MASTER_PATH, "--bus", "ipc:getabspos", "--config", DS402_ROBOT_TOML, "home-all"},
                             dir.file("master.out"), dir.file("master.err"));
  if (!master.wait_exit(120s) || master.exit_status() != 0) {
    state.SkipWithError(("ds402-master home-all failed:\n" + master.err()).c_str());
    return;
  }

  std::array<double, 6> v{};
  auto call = [&] { return GetAbsolutePosition(&v[0], &v[1], &v[2], &v[3], &v[4], &v[5]); };
  const auto first_start = std::chrono::steady_clock::now();
  const int first_status = call();
  const double first_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - first_start).count();

  std::vector<double> latencies;
  latencies.reserve(kLatencyCalls);
  std::int64_t ok = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const int status = call();
    const auto t1 = std::chrono::steady_clock::now();
    latencies.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    if (status == GETABSPOS_OK) {
      ++ok;
    }
  }
  std::sort(latencies.begin(), latencies.end());
  const auto at = [&](double q) {
    return latencies[std::min(latencies.size() - 1, static_cast<std::size_t>(q * static_cast<double>(latencies.size())))];
  };
  state.SetItemsProcessed(state.iterations());
  state.counters["success_rate"] = static_cast<double>(ok) / static_cast<double>(latencies.size());
  state.counters["first_call_ms"] = first_ms;
  state.counters["first_call_ms_target_max"] = kFirstCallBoundMs;
  state.counters["first_call_status"] = first_status;
  state.counters["p50_us"] = at(0.50);
  state.counters["p50_us_target_max"] = kGetAbsPosMedianTargetUs;
  state.counters["p99_us"] = at(0.99);
  state.counters["max_us"] = latencies.back();
}

}  // namespace

BENCHMARK(bm_emulator_memory)->ArgName("nodes")->Arg(5)->Arg(127)->Iterations(1)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(bm_emulator_idle_cpu)->Iterations(1)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(bm_getabspos_latency)->Iterations(kLatencyCalls)->UseRealTime();
