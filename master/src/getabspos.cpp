// GetAbsolutePosition (master/include/getabspos.h): a passive listener to the
// drives' TPDOs on a bus where a master already brought them up.
//
// On the first call the library reads DS402_CONFIG and DS402_BUS, opens the
// bus and starts one background thread running a RealTimeExecutor with the
// process image (RPDO engines on the master's own OD). It sends nothing: no
// NMT, no SDO (another master owns the drives' SDO channels). Every call then
// answers from a snapshot the background thread keeps under a mutex.
//
// Bounds: the first call (and a call that reconnects after the bus went down,
// at most once per kRetryInterval) waits for the first TPDO1 and TPDO2 of
// every axis until kFirstCallWait after the call began (the configuration,
// the bus and the thread started within it); any other call only takes the
// mutex. What the bound cannot cover is the scheduler: the caller's thread
// runs again when the kernel wakes it after the deadline.
//
// Status, in this order of precedence: NOT_CONFIGURED (the configuration could
// not be read), BUS_DOWN (the bus could not be opened, or the hub hung up),
// NODE_LOST (an axis sent no TPDO within 3 x its 100 ms event timer),
// NOT_HOMED (the axis's TPDO1 does not show mode 6, or the statusword of the
// TPDO2 that carried its position does not have bit 12 set and bit 13 clear:
// the drive shows "homing attained" only in homing mode, so a drive switched
// to another mode reads as not homed), OK.

#include "getabspos.h"

#include <spdlog/logger.h>

#include <array>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "canopen/bus_uri.hpp"
#include "canopen/realtime_executor.hpp"
#include "canopen/reconnecting_bus.hpp"
#include "canopen/service_driver.hpp"
#include "cia402/robot_config.hpp"
#include "config/data_files.hpp"
#include "master/defaults.hpp"
#include "master/master.hpp"
#include "master/process_image.hpp"

namespace {

using namespace std::chrono_literals;

constexpr auto kFirstCallWait = 350ms;
constexpr auto kRetryInterval = 1s;
constexpr std::size_t kAxes = 5;
constexpr std::array<const char*, kAxes> kAxisNames = {"x", "y", "z", "a", "b"};

struct AxisSnapshot {
  bool configured = false;
  std::uint8_t node = 0;
  double counts_per_degree = 1.0;
  bool have_position = false;
  bool have_mode = false;
  std::int32_t position = 0;
  std::uint16_t statusword = 0;
  std::int8_t mode = 0;
  std::optional<canopen::TimePoint> last;
};

const char* env(const char* name) {
  const char* v =
      std::getenv(name);  // NOLINT(concurrency-mt-unsafe): read under the listener's mutex
  return v != nullptr && *v != '\0' ? v : nullptr;
}

/// The background listener. One per process, made on the first call.
class Listener {
 public:
  int read(double* out) {
    // The bound runs from the call: reading the configuration, opening the bus
    // and starting the thread count against it, not only the wait.
    const auto deadline = std::chrono::steady_clock::now() + kFirstCallWait;
    std::unique_lock lock(mutex_);
    if (!configured_) {
      configure();
      if (!configured_)
        return GETABSPOS_NOT_CONFIGURED;
    }
    if (running_ && bus_down_)
      stop_locked(lock);
    if (!running_) {
      const auto now = std::chrono::steady_clock::now();
      if (last_attempt_ && now - *last_attempt_ < kRetryInterval)
        return GETABSPOS_BUS_DOWN;
      last_attempt_ = now;
      if (!start_locked())
        return GETABSPOS_BUS_DOWN;
      ready_.wait_until(lock, deadline, [this] { return all_seen() || bus_down_; });
    }
    if (bus_down_ || link_away_)
      return GETABSPOS_BUS_DOWN;
    const canopen::TimePoint now = executor_->now();
    int status = GETABSPOS_OK;
    for (std::size_t i = 0; i < kAxes; ++i) {
      const AxisSnapshot& a = axes_[i];
      out[i] = 0.0;
      if (!a.configured)
        continue;
      if (!a.have_position || !a.last || now - *a.last > lost_after_) {
        status = GETABSPOS_NODE_LOST;
      } else if (status == GETABSPOS_OK && !master::statusword_homed(a.statusword, a.mode)) {
        status = GETABSPOS_NOT_HOMED;
      }
      if (a.have_position)
        out[i] = static_cast<double>(a.position) / a.counts_per_degree;
    }
    return status;
  }

  ~Listener() {
    std::unique_lock lock(mutex_);
    stop_locked(lock);
  }

 private:
  void configure() {
    try {
      // DS402_CONFIG, else share/ds402/robot.toml beside this library (dladdr):
      // the rule every program follows (config/data_files.hpp).
      robot_ = cia402::load_robot_settings(config::robot_config_path());
    } catch (const std::exception&) {
      return;
    }
    const char* bus = env("DS402_BUS");
    bus_uri_ = master::choose_bus_uri(
        bus != nullptr ? std::optional<std::string>(bus) : std::nullopt, robot_);
    for (std::size_t i = 0; i < kAxes; ++i) {
      const cia402::AxisSettings* a = robot_.axis_by_name(kAxisNames[i]);
      if (a == nullptr && i < robot_.axes.size())
        a = &robot_.axes[i];  // names differ: [[axis]] order
      if (a == nullptr)
        continue;
      axes_[i].configured = true;
      axes_[i].node = a->node;
      axes_[i].counts_per_degree = a->counts_per_output_degree();
      nodes_.push_back(a->node);
    }
    configured_ = !nodes_.empty();
  }

  bool all_seen() const {
    for (const auto& a : axes_) {
      if (a.configured && (!a.have_position || !a.have_mode))
        return false;
    }
    return true;
  }

  bool start_locked() {
    try {
      executor_ = std::make_unique<canopen::RealTimeExecutor>();
      auto logger =
          std::make_shared<spdlog::logger>("getabspos");  // no sinks: the host owns the console
      // An ipc: hub that restarts is reconnected to (50 ms doubling to 2 s);
      // calls meanwhile return GETABSPOS_BUS_DOWN at once.
      bus_ = canopen::open_reconnecting(canopen::BusUri::parse(bus_uri_), logger);
      driver_ = std::make_unique<canopen::ServiceDriver>(*executor_, *bus_, logger);
      image_ = std::make_unique<master::ProcessImage>(nodes_, master::ImageOptions{}, logger);
      lost_after_ = image_->lost_after();
      image_->on_update([this](const master::ImageUpdate& u) { update(u); });
      image_->add_to(*driver_);
      image_->set_active(true, executor_->now());
    } catch (const std::exception&) {
      image_.reset();
      driver_.reset();
      bus_.reset();
      executor_.reset();
      return false;
    }
    for (auto& a : axes_) {
      a.have_position = a.have_mode = false;
      a.last.reset();
    }
    bus_down_ = false;
    link_away_ = false;
    running_ = true;
    schedule_bus_check();
    thread_ = std::thread([this] {
      try {
        executor_->run();
      } catch (const std::exception&) {
        const std::lock_guard lock(mutex_);
        bus_down_ = true;
      }
      ready_.notify_all();
    });
    return true;
  }

  // A bus gone for good (the interface was removed) shows in
  // Bus::link_state(); so does one being reconnected to (Down: the ipc: hub
  // went away); look at it every 100 ms.
  void schedule_bus_check() {
    executor_->schedule_after(100ms, [this] {
      {
        const std::lock_guard lock(mutex_);
        link_away_ = bus_->link_state() != canopen::LinkState::Up;
      }
      if (bus_->link_state() == canopen::LinkState::Disconnected) {
        {
          const std::lock_guard lock(mutex_);
          bus_down_ = true;
        }
        ready_.notify_all();
        return;
      }
      schedule_bus_check();
    });
  }

  // On the executor's thread.
  void update(const master::ImageUpdate& u) {
    const master::DriveImage* d = image_->drive(u.node);
    {
      const std::lock_guard lock(mutex_);
      for (auto& a : axes_) {
        if (!a.configured || a.node != u.node)
          continue;
        a.last = u.time;
        if (u.tpdo == 1) {
          a.mode = d->mode_display;
          a.have_mode = true;
        }
        if (u.tpdo == 2) {
          // The position and the statusword of one TPDO2 go together: the
          // drive rebases 0x6064 and sets "homing attained" in one cycle, so a
          // call never pairs a homed status with a position from before.
          a.position = d->position_actual;
          a.statusword = d->statusword;
          a.have_position = true;
        }
      }
    }
    ready_.notify_all();
  }

  void stop_locked(std::unique_lock<std::mutex>& lock) {
    if (!running_)
      return;
    running_ = false;
    executor_->stop();
    std::thread t = std::move(thread_);
    lock.unlock();  // the executor thread takes the mutex in update()
    if (t.joinable())
      t.join();
    lock.lock();
    image_.reset();
    driver_.reset();
    bus_.reset();
    executor_.reset();
  }

  std::mutex mutex_;
  std::condition_variable ready_;
  bool configured_ = false;
  cia402::RobotSettings robot_;
  std::string bus_uri_;
  std::vector<std::uint8_t> nodes_;
  std::array<AxisSnapshot, kAxes> axes_{};
  bool running_ = false;
  bool bus_down_ = false;
  bool link_away_ = false;  // the bus is being reconnected to (ReconnectingBus)
  std::optional<std::chrono::steady_clock::time_point> last_attempt_;
  canopen::Duration lost_after_{std::chrono::milliseconds(300)};
  std::unique_ptr<canopen::RealTimeExecutor> executor_;
  std::unique_ptr<canopen::Bus> bus_;
  std::unique_ptr<canopen::ServiceDriver> driver_;
  std::unique_ptr<master::ProcessImage> image_;
  std::thread thread_;
};

Listener& listener() {
  static Listener instance;  // thread-safe initialisation; stopped and joined at exit / dlclose
  return instance;
}

}  // namespace

extern "C" GETABSPOS_API int GETABSPOS_CALL GetAbsolutePosition(double* x, double* y, double* z,
                                                                double* a, double* b, double* c) {
  if (x == nullptr || y == nullptr || z == nullptr || a == nullptr || b == nullptr ||
      c == nullptr) {
    return GETABSPOS_INVALID_ARGUMENT;
  }
  try {
    std::array<double, kAxes> values{};
    const int status = listener().read(values.data());
    *x = values[0];
    *y = values[1];
    *z = values[2];
    *a = values[3];
    *b = values[4];
    *c = 0.0;
    return status;
  } catch (...) {
    return GETABSPOS_INTERNAL_ERROR;
  }
}
