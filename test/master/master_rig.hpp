#pragma once
// The master against the emulated robot on one SimExecutor and SimBus,
// virtual time: each drive is its own bus endpoint, the master another one,
// wrapped in a RecordingBus so that tests can see every frame it sent.

#include <catch2/catch.hpp>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "canopen/sim_bus.hpp"
#include "canopen/sim_executor.hpp"
#include "emulator/emulated_robot.hpp"
#include "emulator/physics_config.hpp"
#include "master/master.hpp"
#include "support/test_sink.hpp"

namespace test_master {

using namespace std::chrono_literals;

/// The paper's robot as examples/robot.toml describes it.
inline emulator::RobotSetup paper_setup() {
  return emulator::load_robot_setup(DS402_EXAMPLE_ROBOT_TOML);
}

/// A Bus that forwards to another and keeps what was sent through it (unless
/// `keep` is false); `cut` takes the link away, as a hub that went away.
class RecordingBus final : public canopen::Bus {
 public:
  explicit RecordingBus(std::unique_ptr<canopen::Bus> inner, bool keep = true)
      : inner_(std::move(inner)), keep_(keep) {}
  std::error_code send(const canopen::Frame& frame) override {
    if (cut)
      return make_error_code(canopen::BusErrc::Disconnected);
    if (keep_)
      sent.push_back(frame);
    return inner_->send(frame);
  }
  std::optional<canopen::RxFrame> receive() override {
    if (cut) {
      while (inner_->receive()) {
      }  // what arrives at a link that is gone is lost
      return std::nullopt;
    }
    for (;;) {
      auto rx = inner_->receive();
      if (!rx || !drop_received || !drop_received(rx->frame))
        return rx;
    }
  }
  canopen::LinkState link_state() const noexcept override {
    return cut ? canopen::LinkState::Disconnected : canopen::LinkState::Up;
  }
  std::error_code error() const noexcept override {
    return cut ? make_error_code(canopen::BusErrc::Disconnected) : std::error_code{};
  }
  int fd() const noexcept override { return inner_->fd(); }
  void set_ready_handler(std::function<void()> handler) override {
    ready_ = handler;
    inner_->set_ready_handler(std::move(handler));
  }
  std::error_code set_filters(std::span<const canopen::Filter> filters) override {
    return inner_->set_filters(filters);
  }
  bool fd_capable() const noexcept override { return inner_->fd_capable(); }
  std::string interface_name() const override { return inner_->interface_name(); }
  canopen::BusCounters counters() const override { return inner_->counters(); }

  /// SDO uploads (reads) of index:sub sent since frame `from`.
  std::size_t sdo_reads(std::uint8_t node, std::uint16_t index, std::size_t from = 0) const {
    std::size_t n = 0;
    for (std::size_t i = from; i < sent.size(); ++i) {
      const auto& f = sent[i];
      if (f.id == 0x600U + node && f.len == 8 && (f.data[0] & 0xE0) == 0x40 &&
          (f.data[1] | (f.data[2] << 8)) == index) {
        ++n;
      }
    }
    return n;
  }
  std::vector<canopen::Frame> sent;
  /// No frame goes out or comes in; link_state() is Disconnected (an ipc: hub
  /// that hung up). The executor is told, as a socket polls readable when its
  /// peer hangs up.
  void set_cut(bool on) {
    cut = on;
    if (ready_)
      ready_();
  }
  bool cut = false;
  /// Received frames it returns true for are lost at this endpoint only.
  std::function<bool(const canopen::Frame&)> drop_received;

 private:
  std::function<void()> ready_;
  std::unique_ptr<canopen::Bus> inner_;
  bool keep_ = true;
};

struct RigOptions {
  std::vector<std::uint8_t> emulated{1, 2, 3, 4, 5};
  std::function<void(emulator::RobotSetup&)> tweak_drives;   ///< what the drives are (physics)
  std::function<void(cia402::RobotSettings&)> tweak_master;  ///< what the master is told
  master::MasterOptions master{};
  canopen::SimBusOptions bus{};  ///< bit rate and seeded fault injection of the sim: bus
  /// The drives start without a node-ID (EmulatedRobot::Unconfigured): LSS gives them one.
  bool unconfigured = false;
};

struct Rig {
  explicit Rig(RigOptions options = {}) : bus(executor, options.bus) {
    auto [l, s] = test_support::capturing_logger("master");
    logger = l;
    sink = s;
    setup = paper_setup();
    if (options.tweak_drives)
      options.tweak_drives(setup);
    const auto attach = [this](std::uint8_t node) {
      auto b = std::make_unique<RecordingBus>(bus.attach(fmt::format("node{}", node)), false);
      drive_buses[node] = b.get();
      return b;
    };
    if (options.unconfigured) {
      robot = std::make_unique<emulator::EmulatedRobot>(emulator::EmulatedRobot::Unconfigured{}, setup,
                                                        options.emulated, executor, attach,
                                                        test_support::null_logger());
    } else {
      robot = std::make_unique<emulator::EmulatedRobot>(setup, options.emulated, executor, attach,
                                                        test_support::null_logger());
      robot->power_on();
    }
    auto recorder = std::make_unique<RecordingBus>(bus.attach("master"));
    recording = recorder.get();
    master_bus = std::move(recorder);
    cia402::RobotSettings settings = setup.settings;
    if (options.tweak_master)
      options.tweak_master(settings);
    master =
        std::make_unique<master::Master>(executor, *master_bus, settings, options.master, logger);
  }

  /// Starts an operation and runs virtual time until its report, at most `limit`.
  template <class Report, class Start>
  std::optional<Report> run(Start start, canopen::Duration limit = 120s) {
    std::optional<Report> report;
    start([&report](const Report& r) { report = r; });
    executor.run_until([&] { return report.has_value(); }, executor.now() + limit);
    return report;
  }

  master::BringUpReport bring_up(std::vector<std::uint8_t> nodes = {}) {
    auto r = run<master::BringUpReport>([&](auto done) { master->bring_up(nodes, done); });
    REQUIRE(r);
    return *r;
  }

  master::AxisHomeReport home(master::HomeRequest request) {
    auto r = run<master::AxisHomeReport>([&](auto done) { master->home(request, done); });
    REQUIRE(r);
    return *r;
  }

  master::HomeAllReport home_all(std::vector<std::vector<std::uint8_t>> groups) {
    auto r = run<master::HomeAllReport>(
        [&](auto done) { master->home_all(groups, std::nullopt, done); }, 600s);
    REQUIRE(r);
    return *r;
  }

  /// The drive's own 0x6064 (what its OD holds now).
  std::int32_t drive_position(std::uint8_t node) {
    return robot->drive(node).dictionary().get<std::int32_t>(0x6064, 0);
  }

  canopen::SimExecutor executor;
  canopen::SimBus bus;
  emulator::RobotSetup setup;
  std::unique_ptr<emulator::EmulatedRobot> robot;
  RecordingBus* recording = nullptr;
  std::map<std::uint8_t, RecordingBus*>
      drive_buses;  ///< each drive's endpoint (cut to take its bus away)
  std::unique_ptr<canopen::Bus> master_bus;
  std::shared_ptr<spdlog::logger> logger;
  std::shared_ptr<test_support::CapturingSink> sink;
  std::unique_ptr<master::Master> master;
};

}  // namespace test_master
