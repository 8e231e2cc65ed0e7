#pragma once
// What the bus, SDO and simulation benchmarks share: the CAN limit they are
// compared against, derived from the sim: bus's bit-timing model (never typed
// in), seeded frames with typical stuffing, a private ipc: hub, and a
// service on a real-time thread of its own attached to it.
//
// The limit. A classic 8-byte data frame with an 11-bit identifier is 111 bits
// plus stuff bits (SOF..CRC: up to 24 more), IFS included (can_bit_stream.hpp).
// At 1 Mbit/s that is 9,009 frames/s with no stuff bit, about 8,900 with the
// few a PDO usually gets, and 7,400 in the worst case. Each benchmark prints
// its rate beside this limit as a ratio counter ("x_can_best").

#include <benchmark/benchmark.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <stdlib.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <canopen/frame.hpp>
#include <canopen/ipc_bus.hpp>
#include <canopen/ipc_hub.hpp>
#include <canopen/realtime_executor.hpp>
#include <canopen/sim_bus.hpp>
#include <canopen/sim_executor.hpp>
#include <spdlog/logger.h>
#include <chrono>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <functional>
#include <future>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

namespace bench {

inline constexpr std::uint32_t kBitrate = 1'000'000;  ///< the CAN limit is taken at 1 Mbit/s
inline constexpr std::uint64_t kSeed = 0x5EED'CA4B;

/// `count` classic 8-byte data frames with seeded random payloads on the PDO
/// identifiers 0x181..0x57F: the stuffing real process data gets.
inline std::vector<canopen::Frame> random_frames(std::size_t count, std::uint64_t seed = kSeed) {
  std::mt19937_64 engine(seed);
  std::uniform_int_distribution<std::uint32_t> id(0x181, 0x57F);
  std::uniform_int_distribution<unsigned> byte(0, 255);
  std::vector<canopen::Frame> frames(count);
  for (canopen::Frame& f : frames) {
    f.id = id(engine);
    f.len = 8;
    for (std::size_t i = 0; i < 8; ++i) {
      f.data[i] = static_cast<std::uint8_t>(byte(engine));
    }
  }
  return frames;
}

/// Frame times of classic 8-byte frames on a 1 Mbit/s sim: bus, from
/// SimBus::frame_duration: the shortest (best case: fewest stuff bits) and the
/// mean over seeded random PDO frames (typical), and the longest stuffing a
/// frame can get (all-zero identifier bits and data).
struct CanLimit {
  canopen::Duration best{};
  canopen::Duration typical{};
  canopen::Duration worst{};

  double best_frames_per_s() const { return 1e9 / static_cast<double>(best.count()); }
  double typical_frames_per_s() const { return 1e9 / static_cast<double>(typical.count()); }
  double worst_frames_per_s() const { return 1e9 / static_cast<double>(worst.count()); }
};

inline const CanLimit& can_limit() {
  static const CanLimit limit = [] {
    canopen::SimExecutor executor;
    canopen::SimBus bus(executor, canopen::SimBusOptions{.bitrate = kBitrate});
    const std::vector<canopen::Frame> frames = random_frames(4096);
    canopen::Duration shortest = canopen::Duration::max();
    canopen::Duration sum{0};
    for (const canopen::Frame& f : frames) {
      const canopen::Duration d = bus.frame_duration(f);
      shortest = std::min(shortest, d);
      sum += d;
    }
    // Alternating bits never stuff: 0x555 and 0x55 data are the best case's
    // candidates the random search may miss.
    for (std::uint32_t id : {0x555u, 0x2AAu}) {
      for (std::uint8_t pattern : {std::uint8_t{0x55}, std::uint8_t{0xAA}}) {
        canopen::Frame f;
        f.id = id;
        f.len = 8;
        std::fill_n(f.data.begin(), 8, pattern);
        shortest = std::min(shortest, bus.frame_duration(f));
      }
    }
    canopen::Frame zeros;
    zeros.id = 0x000;
    zeros.len = 8;
    CanLimit l;
    l.best = shortest;
    l.typical = sum / static_cast<canopen::Duration::rep>(frames.size());
    l.worst = bus.frame_duration(zeros);
    return l;
  }();
  return limit;
}

/// Counters that put a measured rate beside a limit: the limit itself and the
/// ratio measured / limit, both in the table's "other counters".
inline void report_against_limit(benchmark::State& state, const std::string& name, double items,
                                 double limit_per_s) {
  state.counters[name] = limit_per_s;
  // kIsRate divides by the run's time: items / s / limit.
  state.counters["x_" + name] = benchmark::Counter(items / limit_per_s, benchmark::Counter::kIsRate);
}

/// Wall and CPU time of the whole process (every thread: the hub's, the
/// server's, the client's) over the measured part of a benchmark. On a loaded
/// machine the wall-clock rate says what the machine gave; per_cpu_s (items
/// per CPU-second of the process) says what the code costs, and cpus_used
/// (CPU / wall) how much of the 2 cores the process got. sleeps_per_item is
/// where the rest of the wall time goes: the voluntary context switches of
/// all the process's threads (getrusage ru_nvcsw: a thread that found nothing
/// to do and slept in epoll_wait until a frame woke it) per item.
class CpuMeter {
 public:
  void start() {
    cpu0_ = process_cpu();
    sleeps0_ = process_sleeps();
    wall0_ = std::chrono::steady_clock::now();
  }
  void stop() {
    cpu_ += process_cpu() - cpu0_;
    sleeps_ += process_sleeps() - sleeps0_;
    wall_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0_).count();
  }
  void report(benchmark::State& state, double items) const {
    if (cpu_ > 0.0 && wall_ > 0.0) {
      state.counters["per_cpu_s"] = items / cpu_;
      state.counters["cpus_used"] = cpu_ / wall_;
    }
    if (items > 0.0) {
      state.counters["sleeps_per_item"] = static_cast<double>(sleeps_) / items;
    }
  }

 private:
  static double process_cpu() {
    timespec ts{};
    ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
  }
  static long process_sleeps() {
    rusage usage{};
    ::getrusage(RUSAGE_SELF, &usage);
    return usage.ru_nvcsw;
  }
  double cpu0_ = 0.0;
  double cpu_ = 0.0;
  long sleeps0_ = 0;
  long sleeps_ = 0;
  double wall_ = 0.0;
  std::chrono::steady_clock::time_point wall0_{};
};

/// A logger without sinks: the engines that require one log nowhere.
inline std::shared_ptr<spdlog::logger> silent_logger() { return std::make_shared<spdlog::logger>("bench"); }

/// A folder for one benchmark's ipc: socket, removed with it.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "ds402-bench-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) {
      throw std::system_error(errno, std::generic_category(), "mkdtemp " + pattern);
    }
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  std::string path() const { return path_.string(); }

 private:
  std::filesystem::path path_;
};

/// Asks for SCHED_FIFO at `priority` (1..99) for the calling thread, as a
/// real-time deployment of a 2 ms cycle would; false where it is not
/// permitted (no CAP_SYS_NICE, RLIMIT_RTPRIO 0). 0 asks for SCHED_OTHER again.
inline bool set_realtime_priority(int priority) {
  sched_param param{};
  param.sched_priority = priority;
  return ::pthread_setschedparam(::pthread_self(), priority > 0 ? SCHED_FIFO : SCHED_OTHER, &param) == 0;
}

/// A hub serving on its own thread in a private folder; with rt_priority > 0
/// that thread asks for SCHED_FIFO at that priority (rt_granted() says
/// whether it got it). busy_poll: IpcHub::Options::busy_poll (the hub's
/// default unless given; 0 makes the hub sleep whenever nothing waits).
class PrivateHub {
 public:
  explicit PrivateHub(std::size_t queue_limit = 4096, int rt_priority = 0,
                      std::chrono::microseconds busy_poll = canopen::IpcHub::Options{}.busy_poll)
      : hub(canopen::IpcHub::Options{.socket_path = dir.file("bench.sock"), .queue_limit = queue_limit,
                                     .busy_poll = busy_poll},
            nullptr) {
    if (rt_priority <= 0) {
      hub.start();
      return;
    }
    std::promise<bool> granted;
    std::future<bool> answer = granted.get_future();
    thread_ = std::thread([this, rt_priority, granted = std::move(granted)]() mutable {
      granted.set_value(set_realtime_priority(rt_priority));
      hub.run();
    });
    rt_granted_ = answer.get();
  }
  ~PrivateHub() {
    if (thread_.joinable()) {
      hub.stop();
      thread_.join();
    }
  }
  PrivateHub(const PrivateHub&) = delete;
  PrivateHub& operator=(const PrivateHub&) = delete;

  const std::string& path() const { return hub.socket_path(); }
  bool rt_granted() const { return rt_granted_; }

  TempDir dir;
  canopen::IpcHub hub;

 private:
  std::thread thread_;
  bool rt_granted_ = false;
};

/// One end of an ipc: benchmark on a thread of its own: a RealTimeExecutor
/// and a connection to the hub, made and used on that thread. `setup` runs
/// there first, builds what the thread serves (engines, a ServiceDriver on
/// the executor and bus it is given) and returns it as an owner, kept until
/// run() has ended and destroyed on the thread. The constructor returns once
/// `setup` has run, and rethrows what it (or the connect) threw.
class IpcServiceThread {
 public:
  using Setup = std::function<std::shared_ptr<void>(canopen::Bus& bus, canopen::RealTimeExecutor& executor)>;

  IpcServiceThread(const std::string& hub_path, Setup setup) {
    std::promise<void> ready;
    std::future<void> started = ready.get_future();
    thread_ = std::thread([this, &ready, hub_path, setup = std::move(setup)] {
      bool announced = false;
      try {
        const std::unique_ptr<canopen::Bus> bus = canopen::IpcBus::connect(hub_path);
        const std::shared_ptr<void> served = setup(*bus, executor_);
        ready.set_value();  // `ready` is not touched after this
        announced = true;
        executor_.run();
      } catch (...) {
        // Before the announcement the constructor rethrows it; after it the
        // service is gone and the other end sees timeouts (success < 100 %).
        if (!announced) {
          ready.set_exception(std::current_exception());
        }
      }
    });
    try {
      started.get();
    } catch (...) {
      thread_.join();
      throw;
    }
  }
  ~IpcServiceThread() { stop(); }
  IpcServiceThread(const IpcServiceThread&) = delete;
  IpcServiceThread& operator=(const IpcServiceThread&) = delete;

  /// Stops the executor and joins the thread; what `setup` made is gone then.
  void stop() {
    if (thread_.joinable()) {
      executor_.stop();
      thread_.join();
    }
  }

 private:
  canopen::RealTimeExecutor executor_;  // made here, used only on thread_ (and stop())
  std::thread thread_;
};

}  // namespace bench
