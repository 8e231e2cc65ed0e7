// Event-driven drives (Cia402Device "Event-driven cycles") against the
// reference that runs every control cycle: the same seed, the same robot, the
// same master, home-all by every homing strategy of the accuracy study (switch
// only, switch + index, the AND-wired home input, the master's touch probe),
// from seeded start positions. Every frame on the bus (CAN-ID, flags, data,
// the time it completed, in order), the master's report, and each drive's
// statusword, positions, touch-probe latches, homing measurement and true
// position must come out identical, to the bit; only the number of executor
// events may (and does) differ.

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "canopen/sim_bus.hpp"
#include "canopen/sim_executor.hpp"
#include "cia402/objects.hpp"
#include "emulator/emulated_robot.hpp"
#include "emulator/physics_config.hpp"
#include "master/homing_plan.hpp"
#include "master/master.hpp"

namespace {

using namespace std::chrono_literals;
namespace od = cia402::od;

enum class Strategy { SwitchOnly, SwitchIndex, AndWired, TouchProbe };

const char* name_of(Strategy s) {
  switch (s) {
    case Strategy::SwitchOnly:
      return "switch only";
    case Strategy::SwitchIndex:
      return "switch + index";
    case Strategy::AndWired:
      return "AND-wired";
    case Strategy::TouchProbe:
      return "touch probe";
  }
  return "?";
}

/// The paper's robot set up for `strategy`, each axis 1..6 degrees before its
/// switch (drawn from `seed`), the home switches all of `type`.
emulator::RobotSetup setup_for(Strategy strategy, emulator::SwitchType type, std::uint64_t seed) {
  emulator::RobotSetup setup = emulator::load_robot_setup(DS402_EXAMPLE_ROBOT_TOML);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> away_deg(1.0, 6.0);
  for (emulator::DriveSetup& drive : setup.drives) {
    emulator::AxisConfig& axis = drive.axis;
    const emulator::SwitchConfig wired = axis.home.sw;
    axis.home.sw = emulator::SwitchConfig::of_type(type);
    axis.home.sw.normally_closed = wired.normally_closed;
    axis.home.sw.input_inverted = wired.input_inverted;
    axis.home_input = strategy == Strategy::AndWired ? emulator::HomeInputWiring::SwitchAndIndex
                                                     : emulator::HomeInputWiring::SwitchOnly;
    const bool positive = axis.home.geometry == emulator::HomeSwitchGeometry::Positive;
    const double away = emulator::degrees_to_rad(away_deg(rng));
    axis.initial_position_rad = positive ? axis.home.edge_rad - away : axis.home.edge_rad + away;
    // 3 / 5: switch + index; 19 / 21 the same switch without the index.
    const bool index = strategy == Strategy::SwitchIndex || strategy == Strategy::TouchProbe;
    const std::int8_t method = static_cast<std::int8_t>((positive ? 3 : 5) + (index ? 0 : 16));
    drive.settings.homing.method = method;
    for (cia402::AxisSettings& a : setup.settings.axes) {
      if (a.node == drive.settings.node)
        a.homing.method = method;
    }
  }
  return setup;
}

struct BusFrame {
  std::int64_t time_ns = 0;
  canopen::Frame frame;
  bool operator==(const BusFrame& o) const {
    return time_ns == o.time_ns && frame.id == o.frame.id && frame.flags == o.frame.flags && frame.len == o.frame.len &&
           frame.data == o.frame.data;
  }
};

/// What one drive shows at the end.
struct DriveEnd {
  std::uint16_t statusword = 0;
  std::int32_t position_actual = 0;
  std::int32_t velocity_actual = 0;
  std::int32_t position_demand = 0;
  std::vector<std::int32_t> probe_values;  ///< 0x60BA..0x60BD
  std::vector<std::int32_t> home_measurement;  ///< 0x2000:1, 2, 4, 5
  double true_counts = 0.0;
  std::uint32_t homing_starts = 0;
  bool operator==(const DriveEnd&) const = default;
};

struct Outcome {
  std::vector<BusFrame> frames;
  std::vector<DriveEnd> drives;
  bool complete = false;
  std::string failure;
  std::int64_t end_ns = 0;
  std::uint64_t events = 0;
};

Outcome run(Strategy strategy, emulator::SwitchType type, std::uint64_t seed, bool event_driven) {
  const emulator::RobotSetup setup = setup_for(strategy, type, seed);
  const std::vector<std::uint8_t> nodes{1, 2, 3, 4, 5};
  canopen::SimExecutor executor;
  canopen::SimBus bus(executor, canopen::SimBusOptions{.bitrate = 1'000'000});
  emulator::EmulatedDriveOptions options;
  options.seed = seed;
  options.event_driven = event_driven;
  emulator::EmulatedRobot robot(setup, nodes, executor, [&](std::uint8_t) { return bus.attach(); }, nullptr,
                                options);
  Outcome out;
  auto sniffer = bus.attach("sniffer");
  executor.watch(*sniffer, [&](const canopen::RxFrame& rx) {
    out.frames.push_back(BusFrame{rx.timestamp.count(), rx.frame});
  });
  auto master_bus = bus.attach("master");
  master::Master master(executor, *master_bus, setup.settings, master::MasterOptions{},
                        std::make_shared<spdlog::logger>("master"));

  robot.power_on();
  std::optional<master::BringUpReport> up;
  master.bring_up({}, [&](const master::BringUpReport& r) { up = r; });
  executor.run_until([&] { return up.has_value(); }, executor.now() + 60s);
  REQUIRE(up);
  REQUIRE_FALSE(up->failure);

  const auto groups = master::home_groups(setup.settings, std::nullopt);
  std::optional<master::HomeAllReport> report;
  const auto done = [&](const master::HomeAllReport& r) { report = r; };
  if (strategy == Strategy::TouchProbe) {
    master.home_all_by_touch_probe(groups, done);
  } else {
    master.home_all(groups, std::nullopt, done);
  }
  executor.run_until([&] { return report.has_value(); }, executor.now() + 600s);
  // A while standing still after the report: heartbeats and event timers only.
  executor.run_for(500ms);
  REQUIRE(report);
  out.complete = report->complete();
  out.failure = report->failure ? report->failure.text() : "";
  out.end_ns = executor.now().time_since_epoch().count();
  out.events = executor.events_run();

  for (const std::uint8_t node : nodes) {
    emulator::EmulatedDrive& drive = robot.drive(node);
    canopen::ObjectDictionary& d = drive.dictionary();
    DriveEnd e;
    e.statusword = d.get<std::uint16_t>(od::k6041_statusword, 0);
    e.position_actual = d.get<std::int32_t>(od::k6064_position_actual_value, 0);
    e.velocity_actual = d.get<std::int32_t>(od::k606c_velocity_actual_value, 0);
    e.position_demand = d.get<std::int32_t>(od::k6062_position_demand_value, 0);
    for (const std::uint16_t index : {od::k60ba_touch_probe_1_positive_edge, od::k60bb_touch_probe_1_negative_edge,
                                      od::k60bc_touch_probe_2_positive_edge, od::k60bd_touch_probe_2_negative_edge})
      e.probe_values.push_back(d.get<std::int32_t>(index, 0));
    for (const std::uint8_t sub : {od::k2000_sub1_edge_to_index_distance, od::k2000_sub2_distance_from_optimum,
                                   od::k2000_sub4_home_position_count, od::k2000_sub5_edge_position_count})
      e.home_measurement.push_back(d.get<std::int32_t>(od::k2000_home_switch_distance, sub));
    e.true_counts = drive.truth().counts;
    e.homing_starts = drive.device().firmware().homing_starts();
    out.drives.push_back(e);
  }
  executor.unwatch(*sniffer);
  return out;
}

}  // namespace

TEST_CASE("Event-driven drives give the same bus, positions, latches and statuswords as every cycle run",
          "[402][homing][event-driven]") {
  const std::vector<Strategy> strategies{Strategy::SwitchOnly, Strategy::SwitchIndex, Strategy::AndWired,
                                         Strategy::TouchProbe};
  const std::vector<emulator::SwitchType> types{emulator::SwitchType::MicroSwitch,
                                                emulator::SwitchType::InductiveProximity,
                                                emulator::SwitchType::Optical};
  const std::vector<std::uint64_t> seeds{1, 7, 1234};
  for (const std::uint64_t seed : seeds) {
    for (std::size_t s = 0; s < strategies.size(); ++s) {
      const Strategy strategy = strategies[s];
      const emulator::SwitchType type = types[(s + seed) % types.size()];
      INFO("seed " << seed << ", " << name_of(strategy) << ", " << emulator::to_string(type));
      const Outcome every = run(strategy, type, seed, false);
      const Outcome events = run(strategy, type, seed, true);
      CHECK(every.complete);
      CHECK(events.complete == every.complete);
      CHECK(events.failure == every.failure);
      CHECK(events.end_ns == every.end_ns);
      REQUIRE(events.frames.size() == every.frames.size());
      for (std::size_t i = 0; i < every.frames.size(); ++i) {
        if (!(events.frames[i] == every.frames[i])) {
          FAIL_CHECK("frame " << i << " of " << every.frames.size() << " differs: every cycle 0x" << std::hex
                              << every.frames[i].frame.id << " at " << std::dec << every.frames[i].time_ns
                              << " ns, event-driven 0x" << std::hex << events.frames[i].frame.id << " at "
                              << std::dec << events.frames[i].time_ns << " ns");
          break;
        }
      }
      REQUIRE(events.drives.size() == every.drives.size());
      for (std::size_t d = 0; d < every.drives.size(); ++d) {
        INFO("node " << d + 1);
        CHECK(events.drives[d] == every.drives[d]);
        CHECK(events.drives[d].homing_starts == 1);
      }
      // The point of it: far fewer events (control cycles at standstill skipped).
      CHECK(events.events < every.events);
    }
  }
}
