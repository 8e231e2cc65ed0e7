#pragma once
// One robot and its master on one SimExecutor and sim: bus (private to the
// study library): what every cycle of the study and the hazard sweep builds.

#include <spdlog/logger.h>

#include <chrono>
#include <ctime>
#include <exception>
#include <thread>
#include <cstdint>
#include <memory>
#include <algorithm>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/sim_bus.hpp"
#include "canopen/sim_executor.hpp"
#include "emulator/emulated_robot.hpp"
#include "master/master.hpp"

namespace study::detail {

/// A logger with no sinks: the study's robots and masters log nowhere.
inline std::shared_ptr<spdlog::logger> silent_logger() {
  return std::make_shared<spdlog::logger>("study");
}

struct World {
  World(const emulator::RobotSetup& setup, const std::vector<std::uint8_t>& nodes, std::uint64_t seed,
        canopen::Duration min_wake_interval)
      : robot(setup, nodes, executor, [this](std::uint8_t) { return bus.attach(); }, nullptr,
              drive_options(seed, min_wake_interval)),
        master_bus(bus.attach("master")),
        master(executor, *master_bus, setup.settings, master::MasterOptions{}, silent_logger()) {}

  static emulator::EmulatedDriveOptions drive_options(std::uint64_t seed, canopen::Duration min_wake_interval) {
    emulator::EmulatedDriveOptions options;
    options.seed = seed;
    options.min_wake_interval = min_wake_interval;
    return options;
  }
  static canopen::SimBusOptions bus_options() {
    canopen::SimBusOptions options;
    options.bitrate = 1'000'000;
    return options;
  }

  /// Power-on and bring-up of `nodes`; the failure's text, or empty.
  std::string bring_up(const std::vector<std::uint8_t>& nodes) {
    robot.power_on();
    std::optional<master::BringUpReport> report;
    master.bring_up(nodes, [&](const master::BringUpReport& r) { report = r; });
    executor.run_until([&] { return report.has_value(); }, executor.now() + std::chrono::seconds(60));
    if (!report)
      return "bring-up gave no report in 60 s of virtual time";
    return report->failure ? report->failure.text() : std::string{};
  }

  /// Runs an operation to its report (at most `limit` of virtual time).
  template <class Report, class Start>
  std::optional<Report> run(Start start, canopen::Duration limit) {
    std::optional<Report> report;
    start([&report](const Report& r) { report = r; });
    executor.run_until([&] { return report.has_value(); }, executor.now() + limit);
    return report;
  }

  double seconds() const { return std::chrono::duration<double>(executor.now().time_since_epoch()).count(); }

  canopen::SimExecutor executor;
  canopen::SimBus bus{executor, bus_options()};
  emulator::EmulatedRobot robot;
  std::unique_ptr<canopen::Bus> master_bus;
  master::Master master;
};

/// Where a homed axis's home point truly is, output rad: the true angle now
/// minus the angle the drive believes it has moved from its home point.
/// `home_offset` is what 0x6064 reads at the home point.
double true_home_rad(emulator::EmulatedDrive& drive, std::int32_t home_offset);

/// believed - true, output rad (0x6064 against the true angle, home offset included).
double believed_minus_true_rad(emulator::EmulatedDrive& drive);
/// The same in whole counts: 0x6064 minus the count an ideal encoder would show
/// at the true angle (the floor of the true angle in counts).
std::int64_t believed_minus_true_count(emulator::EmulatedDrive& drive);

/// CPU time of the whole process (every thread), s.
inline double cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

/// Runs `worker` on up to `threads` threads (this one included; no more than
/// `items`, the work it shares out) and rethrows the first exception one of
/// them threw. A worker that throws must make the others stop taking work.
/// When the system refuses another thread, the ones started do the work (the
/// results do not depend on how many). Returns the threads that ran.
template <class Worker>
unsigned run_on_threads(unsigned threads, std::size_t items, Worker worker, std::exception_ptr& error) {
  const auto wanted = static_cast<unsigned>(std::max<std::size_t>(1, std::min<std::size_t>(threads, items)));
  std::vector<std::thread> pool;
  pool.reserve(wanted - 1);
  for (unsigned t = 1; t < wanted; ++t) {
    try {
      pool.emplace_back(worker);
    } catch (const std::system_error&) {
      break;  // EAGAIN: fewer workers, same results
    }
  }
  worker();
  for (std::thread& t : pool)
    t.join();
  if (error)
    std::rethrow_exception(error);
  return static_cast<unsigned>(pool.size()) + 1;
}

}  // namespace study::detail
