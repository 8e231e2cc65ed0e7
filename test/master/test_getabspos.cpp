// libgetabspos.so loaded the way a CNC controller loads it (dlopen, dlsym,
// CncGetAbsolutePositionType), against the emulated robot and a master on an
// ipc: hub of the test's own (DS402_IPC_DIR), in real time. Waits are bounded
// waits for a condition, never fixed sleeps.

#include <dlfcn.h>
#include <stdlib.h>

#include <algorithm>
#include <array>
#include <catch2/catch.hpp>
#include <cstring>
#include <filesystem>
#include <future>
#include <memory>
#include <string>
#include <thread>

#include "canopen/bus_uri.hpp"
#include "canopen/ipc_hub.hpp"
#include "canopen/realtime_executor.hpp"
#include "canopen/reconnecting_bus.hpp"
#include "emulator/emulated_robot.hpp"
#include "emulator/physics_config.hpp"
#include "getabspos.h"
#include "master/master.hpp"
#include "support/test_sink.hpp"

using namespace std::chrono_literals;

namespace {

/// The drives and a master on a RealTimeExecutor thread, on an ipc: hub.
class IpcRobot {
 public:
  explicit IpcRobot(const std::string& uri_text)
      : setup_(emulator::load_robot_setup(DS402_EXAMPLE_ROBOT_TOML)) {
    const auto uri = canopen::BusUri::parse(uri_text);
    hub_path_ = uri.ipc_path;
    start_hub();
    std::promise<void> ready;
    auto made = ready.get_future();
    thread_ = std::thread([this, uri, &ready] {
      emulator::EmulatedDriveOptions options;
      options.time_scale = 20.0;  // homing takes seconds of physics time
      robot_ = std::make_unique<emulator::EmulatedRobot>(
          setup_, std::vector<std::uint8_t>{1, 2, 3, 4, 5}, executor_,
          [&uri](std::uint8_t) {
            return canopen::open_reconnecting(uri, test_support::null_logger());
          },
          test_support::null_logger(), options);
      robot_->power_on();
      master_bus_ = canopen::open_reconnecting(uri, test_support::null_logger());
      master_ =
          std::make_unique<master::Master>(executor_, *master_bus_, setup_.settings,
                                           master::MasterOptions{}, test_support::null_logger());
      ready.set_value();
      executor_.run();
      master_.reset();
      master_bus_.reset();
      robot_.reset();
    });
    REQUIRE(made.wait_for(10s) == std::future_status::ready);
  }
  ~IpcRobot() {
    executor_.stop();
    thread_.join();
  }
  IpcRobot(const IpcRobot&) = delete;
  IpcRobot& operator=(const IpcRobot&) = delete;

  /// Runs `start(done)` on the executor's thread and waits (at most `limit`) for its report.
  template <class Report, class Start>
  Report run(Start start, std::chrono::seconds limit = 60s) {
    auto promise = std::make_shared<std::promise<Report>>();
    auto future = promise->get_future();
    executor_.post([this, start, promise] {
      start(*master_, [promise](const Report& r) { promise->set_value(r); });
    });
    REQUIRE(future.wait_for(limit) == std::future_status::ready);
    return future.get();
  }
  /// `f()` on the executor's thread.
  template <class F>
  auto call(F f) {
    using R = decltype(f());
    auto promise = std::make_shared<std::promise<R>>();
    auto future = promise->get_future();
    executor_.post([f, promise] { promise->set_value(f()); });
    REQUIRE(future.wait_for(10s) == std::future_status::ready);
    return future.get();
  }

  /// The hub's process ends / a new one serves the same path.
  void stop_hub() { hub_.reset(); }
  void start_hub() {
    hub_ = std::make_unique<canopen::IpcHub>(canopen::IpcHub::Options{.socket_path = hub_path_},
                                             test_support::null_logger());
    hub_->start();
  }

  emulator::EmulatedRobot& robot() { return *robot_; }
  master::Master& master() { return *master_; }
  const emulator::RobotSetup& setup() const { return setup_; }

 private:
  emulator::RobotSetup setup_;
  std::string hub_path_;
  std::unique_ptr<canopen::IpcHub> hub_;
  canopen::RealTimeExecutor executor_;
  std::unique_ptr<emulator::EmulatedRobot> robot_;
  std::unique_ptr<canopen::Bus> master_bus_;
  std::unique_ptr<master::Master> master_;
  std::thread thread_;
};

struct Library {
  explicit Library(const char* path) : handle(dlopen(path, RTLD_NOW | RTLD_LOCAL)) {}
  ~Library() {
    if (handle != nullptr)
      dlclose(handle);
  }
  Library(const Library&) = delete;
  Library& operator=(const Library&) = delete;
  void* handle;
};

struct Positions {
  int status = -1;
  std::array<double, 6> v{};
};

Positions call(CncGetAbsolutePositionType get) {
  Positions p;
  p.v.fill(-999.0);
  p.status = get(&p.v[0], &p.v[1], &p.v[2], &p.v[3], &p.v[4], &p.v[5]);
  return p;
}

}  // namespace

TEST_CASE(
    "GetAbsolutePosition: dlopen'ed, passive on the TPDOs: not homed, homed, hub restart, node "
    "lost",
    "[master][e2e]") {
  char dir_template[] = "/tmp/ds402-getabspos-XXXXXX";
  REQUIRE(mkdtemp(dir_template) != nullptr);
  const std::string dir = dir_template;
  REQUIRE(setenv("DS402_IPC_DIR", dir.c_str(), 1) == 0);
  REQUIRE(setenv("DS402_BUS", "ipc:getabspos", 1) == 0);
  REQUIRE(setenv("DS402_CONFIG", DS402_EXAMPLE_ROBOT_TOML, 1) == 0);

  Library lib(DS402_GETABSPOS_PATH);
  INFO("dlopen: " << (lib.handle == nullptr ? dlerror() : "ok"));
  REQUIRE(lib.handle != nullptr);
  void* symbol = dlsym(lib.handle, "GetAbsolutePosition");
  REQUIRE(symbol != nullptr);
  CncGetAbsolutePositionType get = nullptr;
  static_assert(sizeof(get) == sizeof(symbol));
  std::memcpy(&get, &symbol, sizeof(get));  // POSIX: a function pointer from dlsym
  // Only GetAbsolutePosition is exported: the library's C++ insides are not.
  CHECK(dlsym(lib.handle, "_ZN6master12ProcessImageD1Ev") == nullptr);

  double one = 0;
  CHECK(get(nullptr, &one, &one, &one, &one, &one) == GETABSPOS_INVALID_ARGUMENT);

  {
    // No hub yet: the bus is down (and the call came back).
    const auto p = call(get);
    CHECK(p.status == GETABSPOS_BUS_DOWN);
  }

  IpcRobot world("ipc:getabspos");
  const auto up =
      world.run<master::BringUpReport>([](master::Master& m, auto done) { m.bring_up({}, done); });
  INFO(up.failure.text());
  REQUIRE_FALSE(up.failure);

  // The library retries the bus at most once a second: wait for it to attach.
  Positions p;
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  do {
    std::this_thread::yield();
    p = call(get);
  } while (p.status == GETABSPOS_BUS_DOWN && std::chrono::steady_clock::now() < deadline);
  CHECK(p.status == GETABSPOS_NOT_HOMED);

  const auto homed = world.run<master::HomeAllReport>(
      [](master::Master& m, auto done) {
        m.home_all({{1, 2, 3, 4, 5}}, std::nullopt, done);
      },
      120s);
  INFO(homed.failure.text());
  REQUIRE(homed.complete());

  // The library is another client of the hub: it may be a few frames behind
  // the master. Wait (bounded) until it shows what the drives hold.
  const auto drive_degrees = [&] {
    return world.call([&] {
      std::array<double, 5> v{};
      for (std::size_t i = 0; i < 5; ++i) {
        const auto& axis = world.setup().settings.axes[i];
        v[i] = axis.degrees_of(
            world.robot().drive(axis.node).dictionary().get<std::int32_t>(0x6064, 0));
      }
      return v;
    });
  };
  std::array<double, 5> expected{};
  // Calls until the library answers OK with what the drives hold, or `limit` passed.
  const auto until_it_agrees = [&](std::chrono::seconds limit) {
    const auto give_up = std::chrono::steady_clock::now() + limit;
    do {
      std::this_thread::yield();
      p = call(get);
      expected = drive_degrees();
    } while ((p.status != GETABSPOS_OK || !std::equal(expected.begin(), expected.end(), p.v.begin())) &&
             std::chrono::steady_clock::now() < give_up);
  };
  until_it_agrees(5s);
  REQUIRE(p.status == GETABSPOS_OK);
  CHECK(p.v[5] == 0.0);  // c: the robot has five axes
  for (std::size_t i = 0; i < 5; ++i) {
    const auto& report = homed.axes[i];
    INFO("axis " << report.axis << " (node " << int{report.node} << ")");
    // Axes 1-5 are x, y, z, a, b (nodes 1-5): the homed counts in output degrees.
    CHECK(p.v[i] == expected[i]);
    CHECK(std::abs(p.v[i]) < 3.6);
  }

  // The hub restarts: while it is away the calls say BUS_DOWN; the library,
  // the drives and the master reconnect (50 ms doubling to 2 s), and the
  // calls answer again with what the drives hold (homed: bit 15 survives the
  // drives' quick stop on the lost bus, 0x6007 = 3).
  world.stop_hub();
  const auto down_deadline = std::chrono::steady_clock::now() + 5s;
  do {
    std::this_thread::yield();
    p = call(get);
  } while (p.status != GETABSPOS_BUS_DOWN && std::chrono::steady_clock::now() < down_deadline);
  CHECK(p.status == GETABSPOS_BUS_DOWN);
  world.start_hub();
  until_it_agrees(10s);
  CHECK(p.status == GETABSPOS_OK);
  for (std::size_t i = 0; i < 5; ++i)
    CHECK(p.v[i] == expected[i]);

  // Node 3 stops sending (NMT stop): after 3 event timers it is lost. The
  // test's master reconnects on its own back-off, maybe after the library,
  // and once it sees the bus back it starts its nodes again (NMT start): the
  // NMT stop waits for that, or the start would undo it.
  const auto master_deadline = std::chrono::steady_clock::now() + 10s;
  while (!world.call([&] { return world.master().bus_up(); }) &&
         std::chrono::steady_clock::now() < master_deadline) {
    std::this_thread::sleep_for(10ms);
  }
  REQUIRE(world.call([&] { return world.master().bus_up(); }));
  world.call([&] {
    world.master().nmt(canopen::NmtCommand::Stop, 3);
    return 0;
  });
  const auto lost_deadline = std::chrono::steady_clock::now() + 5s;
  do {
    std::this_thread::yield();
    p = call(get);
  } while (p.status == GETABSPOS_OK && std::chrono::steady_clock::now() < lost_deadline);
  CHECK(p.status == GETABSPOS_NODE_LOST);

  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}
