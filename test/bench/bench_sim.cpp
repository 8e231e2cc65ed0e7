// Simulated seconds per wall second: the paper's five axes (examples/robot.toml)
// homed together (home-all, the paper's F8) by the master, over the sim: bus
// at 1 Mbit/s on virtual time: five EmulatedDrives (1 ms control cycles) and
// the Master on one SimExecutor. min_wake_ms:0/event_driven:1 is full fidelity
// (every frame, edge, latch and state change at its exact time: the drives
// skip only the cycles that cannot change anything, the equivalence test in
// test/master/test_event_driven.cpp); event_driven:0 runs every cycle (the
// reference, in the same run); min_wake_ms:10 wakes the drives at most every
// 10 ms, which batches cycles and so their TPDOs (fewer frames: not the same
// bus any more).
//
// Each iteration builds a fresh robot, powers it on and brings it up (not
// timed), then times home-all from its start to its report. items/s is
// simulated seconds per wall second (target >= 1000, the benchmarks issue;
// x_target = the rate / 1000);
// sim_s_per_home is how long one home-all takes on virtual time;
// success_rate the axes that reported "Home complete"; per_cpu_s simulated
// seconds per CPU-second (bench::CpuMeter: independent of the machine's load);
// bus_load, frames_per_sim_s and events_per_sim_s: the work one simulated
// second of homing holds (bus frames; SimExecutor events: control cycles,
// frame deliveries, timers).
//
// bm_home_all_vs_slowest_axis_sim: how much home-all (all axes in one group,
// the paper's F8) costs over homing the slowest axis alone, on virtual time
// (so the figure is exact and independent of the machine): each axis homed
// alone on a fresh robot (single_max_s: the slowest of them), then home-all on
// another fresh robot (home_all_s), each timed from the request to its report.
// ratio = home_all_s / single_max_s, target <= 1.1 (benchmarks issue): the
// axes share the bus, and the master's SDO set-up of each axis is serial.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <canopen/bus.hpp>
#include <canopen/sim_bus.hpp>
#include <canopen/sim_executor.hpp>
#include <chrono>
#include <cstdint>
#include <emulator/emulated_robot.hpp>
#include <emulator/physics_config.hpp>
#include <master/homing_plan.hpp>
#include <master/master.hpp>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench_can.hpp"

namespace {

using namespace std::chrono_literals;

constexpr double kTarget = 1000.0;  // simulated seconds per wall second
const std::vector<std::uint8_t> kNodes = {1, 2, 3, 4, 5};

emulator::EmulatedDriveOptions drive_options(canopen::Duration min_wake_interval, bool event_driven) {
  emulator::EmulatedDriveOptions options;
  options.seed = bench::kSeed;
  options.min_wake_interval = min_wake_interval;
  options.event_driven = event_driven;
  return options;
}

/// A powered, brought-up robot with its master on one sim: bus.
struct World {
  World(const emulator::RobotSetup& setup, canopen::Duration min_wake_interval, bool event_driven = true)
      : robot(setup, kNodes, executor, [this](std::uint8_t) { return bus.attach(); }, nullptr,
              drive_options(min_wake_interval, event_driven)),
        master_bus(bus.attach("sim0")),
        master(executor, *master_bus, setup.settings, master::MasterOptions{}, bench::silent_logger()) {
    robot.power_on();
    std::optional<master::BringUpReport> report;
    master.bring_up({}, [&](const master::BringUpReport& r) { report = r; });
    executor.run_until([&] { return report.has_value(); }, executor.now() + 60s);
    if (!report || report->failure) {
      throw std::runtime_error("bring-up failed: " + (report ? report->failure.text() : "no report in 60 s"));
    }
  }

  canopen::SimExecutor executor;
  canopen::SimBus bus{executor, canopen::SimBusOptions{.bitrate = bench::kBitrate}};
  emulator::EmulatedRobot robot;
  std::unique_ptr<canopen::Bus> master_bus;
  master::Master master;
};

void bm_home_all_five_axes_sim(benchmark::State& state) {
  const emulator::RobotSetup setup = emulator::load_robot_setup(DS402_ROBOT_TOML);
  const auto groups = master::home_groups(setup.settings, std::nullopt);
  const canopen::Duration min_wake_interval = std::chrono::milliseconds(state.range(0));
  const bool event_driven = state.range(1) != 0;
  double simulated_s = 0.0;
  std::uint64_t axes = 0;
  std::uint64_t homed = 0;
  std::uint64_t homings = 0;
  std::uint64_t frames = 0;  // on the bus during home-all
  std::uint64_t events = 0;  // run by the SimExecutor during home-all
  canopen::Duration busy{0};
  bench::CpuMeter meter;
  for (auto _ : state) {
    state.PauseTiming();
    auto world = std::make_unique<World>(setup, min_wake_interval, event_driven);
    state.ResumeTiming();
    meter.start();
    const canopen::TimePoint start = world->executor.now();
    const canopen::SimBusStats bus_before = world->bus.stats();
    const std::uint64_t events_before = world->executor.events_run();
    std::optional<master::HomeAllReport> report;
    world->master.home_all(groups, std::nullopt, [&](const master::HomeAllReport& r) { report = r; });
    world->executor.run_until([&] { return report.has_value(); }, start + 600s);
    meter.stop();
    simulated_s += std::chrono::duration<double>(world->executor.now() - start).count();
    const canopen::SimBusStats on_bus = world->bus.stats().since(bus_before);
    frames += on_bus.frames;
    busy += on_bus.busy;
    events += world->executor.events_run() - events_before;
    ++homings;
    axes += kNodes.size();
    if (report) {
      for (const master::AxisHomeReport& axis : report->axes) {
        if (axis.complete) {
          ++homed;
        }
      }
    }
    state.PauseTiming();
    world.reset();
    state.ResumeTiming();
  }
  state.counters["items_per_second"] = benchmark::Counter(simulated_s, benchmark::Counter::kIsRate);
  state.counters["target_rate"] = kTarget;
  meter.report(state, simulated_s);
  state.counters["x_target"] = benchmark::Counter(simulated_s / kTarget, benchmark::Counter::kIsRate);
  state.counters["sim_s_per_home"] = homings > 0 ? simulated_s / static_cast<double>(homings) : 0.0;
  if (simulated_s > 0.0) {
    state.counters["bus_load"] = std::chrono::duration<double>(busy).count() / simulated_s;
    state.counters["frames_per_sim_s"] = static_cast<double>(frames) / simulated_s;
    state.counters["events_per_sim_s"] = static_cast<double>(events) / simulated_s;
  }
  state.counters["success_rate"] = axes > 0 ? static_cast<double>(homed) / static_cast<double>(axes) : 0.0;
}

bool complete(const master::AxisHomeReport& r) { return r.complete; }
bool complete(const master::HomeAllReport& r) { return r.complete(); }

/// Virtual seconds from `start(done)` to its report, on a fresh robot;
/// `homed` says whether it reported every axis homed.
template <class Report, class Start>
double timed_on_fresh_world(const emulator::RobotSetup& setup, Start start, bool& homed) {
  World world(setup, canopen::Duration{0});
  const canopen::TimePoint begin = world.executor.now();
  std::optional<Report> report;
  start(world.master, [&](const Report& r) { report = r; });
  world.executor.run_until([&] { return report.has_value(); }, begin + 600s);
  homed = report.has_value() && complete(*report);
  return std::chrono::duration<double>(world.executor.now() - begin).count();
}

void bm_home_all_vs_slowest_axis_sim(benchmark::State& state) {
  const emulator::RobotSetup setup = emulator::load_robot_setup(DS402_ROBOT_TOML);
  const std::vector<std::vector<std::uint8_t>> together = {kNodes};
  double single_max = 0.0;
  double home_all = 0.0;
  std::uint64_t homed = 0;
  std::uint64_t tried = 0;
  for (auto _ : state) {
    for (const std::uint8_t node : kNodes) {
      bool done = false;
      const double s = timed_on_fresh_world<master::AxisHomeReport>(
          setup, [node](master::Master& m, auto report) {
            master::HomeRequest request;
            request.node = node;
            m.home(request, report);
          }, done);
      single_max = std::max(single_max, s);
      homed += done ? 1 : 0;
      ++tried;
    }
    bool done = false;
    home_all = timed_on_fresh_world<master::HomeAllReport>(
        setup, [&](master::Master& m, auto report) { m.home_all(together, std::nullopt, report); }, done);
    homed += done ? 1 : 0;
    ++tried;
  }
  state.counters["single_max_s"] = single_max;
  state.counters["home_all_s"] = home_all;
  state.counters["ratio"] = single_max > 0.0 ? home_all / single_max : 0.0;
  state.counters["ratio_target_max"] = 1.1;
  state.counters["success_rate"] = static_cast<double>(homed) / static_cast<double>(tried);
}

}  // namespace

// min_wake_ms 0: every cycle that can change anything is an event (exact
// timing, the tests' setting); event_driven 0: every cycle is; min_wake_ms 10:
// the drives wake every 10 ms and run the cycles due.
BENCHMARK(bm_home_all_five_axes_sim)
    ->ArgNames({"min_wake_ms", "event_driven"})
    ->Args({0, 1})
    ->Args({0, 0})
    ->Args({10, 1})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(bm_home_all_vs_slowest_axis_sim)->Iterations(1)->UseRealTime()->Unit(benchmark::kMillisecond);
