// The emulated robot on virtual time: five CiA 402 drives on a sim: bus, seen
// by a plain CANopen master that knows nothing of the emulator (SDO and NMT
// frames only).

#include <catch2/catch.hpp>

#include "cia402/drive_state.hpp"

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "canopen/sdo_client.hpp"
#include "canopen/service_driver.hpp"
#include "canopen/sim_bus.hpp"
#include "canopen/sim_executor.hpp"
#include "cia402/objects.hpp"
#include "emulator/emulated_robot.hpp"
#include "emulator/physics_config.hpp"
#include "support/test_sink.hpp"

using namespace std::chrono_literals;
using canopen::Frame;
using canopen::TimePoint;
using emulator::EmulatedRobot;

namespace {

constexpr double kRad = std::numbers::pi / 180.0;

// Every frame the master's endpoint receives.
class Recorder final : public canopen::Service {
 public:
  void on_frame(const Frame& frame, TimePoint now, canopen::FrameSink&) override { frames.push_back({frame, now}); }
  void on_time(TimePoint, canopen::FrameSink&) override {}
  std::optional<TimePoint> next_deadline() const override { return std::nullopt; }

  std::vector<std::uint8_t> boot_ups() const {
    std::vector<std::uint8_t> nodes;
    for (const auto& [f, t] : frames) {
      if (f.id > 0x700 && f.id <= 0x77F && f.len == 1 && f.data[0] == 0x00) {
        nodes.push_back(static_cast<std::uint8_t>(f.id - 0x700));
      }
    }
    return nodes;
  }

  struct Seen {
    Frame frame;
    TimePoint time;
  };
  std::vector<Seen> frames;
};

// A CANopen master on the sim: bus: SDO clients for the nodes, NMT commands.
struct Bench {
  explicit Bench(std::uint64_t seed, std::vector<std::uint8_t> nodes = {1, 2, 3, 4, 5}, double time_scale = 1.0,
                 std::string store_directory = {}, std::shared_ptr<spdlog::logger> log = test_support::null_logger())
      : bus(executor), master_bus(bus.attach("master")), driver(executor, *master_bus, test_support::null_logger()) {
    driver.add(recorder);
    emulator::EmulatedDriveOptions options;
    options.seed = seed;
    options.time_scale = time_scale;
    options.store_directory = std::move(store_directory);
    robot = std::make_unique<EmulatedRobot>(
        emulator::load_robot_setup(DS402_EXAMPLE_ROBOT_TOML), nodes, executor,
        [this](std::uint8_t node) { return bus.attach(fmt::format("node{}", node)); }, std::move(log), options);
    for (const std::uint8_t node : nodes) {
      clients.push_back(std::make_unique<canopen::SdoClient>(node, test_support::null_logger()));
      driver.add(*clients.back());
    }
  }

  canopen::SdoClient& client(std::uint8_t node) {
    for (auto& c : clients) {
      if (c->server_node() == node) return *c;
    }
    FAIL("no SDO client for node " << int{node});
    return *clients.front();
  }

  // One SDO read, run to its end on virtual time.
  template <typename T>
  T read(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
    std::optional<T> value;
    std::error_code error;
    bool done = false;
    client(node).upload(executor.now(), driver.sink(), index, sub, [&](const canopen::SdoResult& r) {
      done = true;
      value = r.value<T>(error);
    });
    driver.poke();
    REQUIRE(executor.run_until([&] { return done; }, executor.now() + 5s));
    INFO(fmt::format("read node {} 0x{:04X}:{:02X}", node, index, sub));
    REQUIRE_FALSE(error);
    return *value;
  }

  template <typename T>
  void write(std::uint8_t node, std::uint16_t index, std::uint8_t sub, T value) {
    std::error_code error;
    bool done = false;
    client(node).download_value(executor.now(), driver.sink(), index, sub, value, [&](const canopen::SdoResult& r) {
      done = true;
      error = r.error;
    });
    driver.poke();
    REQUIRE(executor.run_until([&] { return done; }, executor.now() + 5s));
    INFO(fmt::format("write node {} 0x{:04X}:{:02X} = {}", node, index, sub, value));
    REQUIRE_FALSE(error);
  }

  void nmt(std::uint8_t command, std::uint8_t node) {
    driver.sink().send(Frame::make(0x000, {command, node}));
    driver.poke();
  }

  // Polls the statusword every 20 ms until `done(statusword)` or `limit` of virtual time.
  std::uint16_t poll_statusword(std::uint8_t node, const std::function<bool(std::uint16_t)>& done,
                                canopen::Duration limit) {
    const TimePoint end = executor.now() + limit;
    std::uint16_t sw = read<std::uint16_t>(node, 0x6041, 0);
    while (!done(sw) && executor.now() < end) {
      executor.run_for(20ms);
      sw = read<std::uint16_t>(node, 0x6041, 0);
    }
    return sw;
  }

  canopen::SimExecutor executor;
  canopen::SimBus bus;
  std::unique_ptr<canopen::Bus> master_bus;
  canopen::ServiceDriver driver;
  Recorder recorder;
  std::unique_ptr<EmulatedRobot> robot;
  std::vector<std::unique_ptr<canopen::SdoClient>> clients;
};

// A fresh directory under the system's temporary directory, removed at the end.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "ds402-robot-store-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

constexpr std::uint32_t kSave = 0x6576'6173;  // "save", CiA 301 §7.5.2.13
constexpr std::uint32_t kLoad = 0x6461'6F6C;  // "load", CiA 301 §7.5.2.14

constexpr std::uint16_t kTargetReached = 1U << 10;
constexpr std::uint16_t kHomingAttained = 1U << 12;
constexpr std::uint16_t kHomingError = 1U << 13;

}  // namespace

TEST_CASE("emulated robot: five drives boot and each answers 0x1000 = 0x00020192", "[robot]") {
  const std::uint64_t seed = 11;
  INFO("seed " << seed);
  Bench b(seed);
  CHECK(b.recorder.boot_ups().empty());  // nothing before power-on
  b.robot->power_on();
  b.executor.run_for(10ms);
  CHECK(b.recorder.boot_ups() == std::vector<std::uint8_t>{1, 2, 3, 4, 5});

  for (std::uint8_t node = 1; node <= 5; ++node) {
    INFO("node " << int{node});
    CHECK(b.read<std::uint32_t>(node, 0x1000, 0) == 0x0002'0192);
    CHECK(b.read<std::uint32_t>(node, 0x1018, 4) == node);  // serial number = node-ID
    CHECK(b.read<std::uint16_t>(node, 0x6041, 0) == b.robot->drive(node).device().statusword());
  }
  CHECK(b.robot->drive(2).setup().settings.name == "y");
  CHECK_THROWS_AS(b.robot->drive(6), std::out_of_range);
}

TEST_CASE("emulated robot: node 1 homes by SDO writes only, on the index the truth puts at HOME", "[robot][homing]") {
  const std::uint64_t seed = GENERATE(std::uint64_t{1}, std::uint64_t{2}, std::uint64_t{3});
  INFO("seed " << seed);
  Bench b(seed);
  b.robot->power_on();
  b.executor.run_for(10ms);
  const std::int32_t home_offset = 1000;

  // What a master that knows only CiA 301/402 does: mode, method, offset,
  // the state machine to Operation enabled, then the start edge of bit 4.
  b.write<std::int8_t>(1, 0x6060, 0, 6);
  b.write<std::int8_t>(1, 0x6098, 0, 3);
  b.write<std::int32_t>(1, 0x607C, 0, home_offset);
  b.write<std::uint16_t>(1, 0x6040, 0, 0x0006);
  b.write<std::uint16_t>(1, 0x6040, 0, 0x0007);
  b.write<std::uint16_t>(1, 0x6040, 0, 0x000F);
  CHECK((b.read<std::uint16_t>(1, 0x6041, 0) & 0x006F) == 0x0027);  // Operation enabled
  CHECK(b.read<std::int8_t>(1, 0x6061, 0) == 6);
  b.write<std::uint16_t>(1, 0x6040, 0, 0x001F);
  const TimePoint started = b.executor.now();

  const std::uint16_t sw = b.poll_statusword(
      1, [](std::uint16_t s) { return (s & (kHomingAttained | kTargetReached)) == (kHomingAttained | kTargetReached) ||
                                      (s & kHomingError) != 0; },
      120s);
  INFO(fmt::format("statusword 0x{:04X} after {} ms", sw, (b.executor.now() - started) / 1ms));
  REQUIRE((sw & kHomingError) == 0);
  REQUIRE((sw & (kHomingAttained | kTargetReached)) == (kHomingAttained | kTargetReached));

  // The axis stopped just past the home point, which reads 0x607C: no further
  // than the braking distance from Vz at 0x609A plus one control cycle at Vz.
  auto& drive = b.robot->drive(1);
  const auto& homing = drive.device().firmware().homing();
  REQUIRE(homing.measurement().has_value());
  const std::int32_t stopped = b.read<std::int32_t>(1, 0x6064, 0);
  CHECK(b.read<std::int32_t>(1, 0x607C, 0) == home_offset);
  const double vz = 4000.0, a = 400000.0;
  CHECK(std::abs(stopped - home_offset) <= static_cast<int>(vz * vz / (2 * a) + vz * 0.001) + 2);
  CHECK(stopped < home_offset);  // method 3 ends moving negative

  // The truth: the latched home is the true index pulse (within one count),
  // and it is the pulse at output 0 deg (HOME), since robot.toml puts the
  // switch's release mid-way between two pulses.
  const emulator::Axis& axis = drive.axis();
  const double index_counts = axis.truth_counts_of(0.0);
  CHECK(std::abs(static_cast<double>(homing.measurement()->home_count) - index_counts) <= 1.0);

  // Going back to the home point with a profile position move: 0x6064 reads
  // 0x607C exactly there, and the axis truly stands on the index.
  b.write<std::int8_t>(1, 0x6060, 0, 1);
  b.write<std::int32_t>(1, 0x607A, 0, home_offset);
  b.write<std::uint16_t>(1, 0x6040, 0, 0x000F);
  b.write<std::uint16_t>(1, 0x6040, 0, 0x001F);
  b.write<std::uint16_t>(1, 0x6040, 0, 0x000F);
  const std::uint16_t pp = b.poll_statusword(1, [](std::uint16_t s) { return (s & kTargetReached) != 0; }, 10s);
  CHECK((pp & kTargetReached) != 0);
  CHECK(b.read<std::int32_t>(1, 0x6064, 0) == home_offset);
  const emulator::AxisTruth truth = drive.truth();
  CHECK(std::abs(truth.counts - index_counts) <= 1.0);
  CHECK(std::abs(truth.output_position_rad / kRad) < 3.6 / 16000.0 * 2);  // within 2 counts of 0 deg
  // Virtual time: a minute of homing is milliseconds of test.
  CHECK(b.executor.now() - started < 60s);
}

TEST_CASE("emulated robot: an NMT reset node restores the drive's default PDO set - nothing is saved without a store",
          "[robot][nmt]") {
  const std::uint64_t seed = 5;
  INFO("seed " << seed);
  Bench b(seed, {1, 2});
  b.robot->power_on();
  b.executor.run_for(10ms);
  REQUIRE(b.read<std::uint8_t>(1, 0x1A00, 0) == 2);  // TPDO1: statusword + 0x6061
  REQUIRE(b.read<std::uint32_t>(1, 0x1A00, 1) == 0x6041'0010);
  CHECK(b.read<std::uint32_t>(1, 0x1010, 1) == 0);  // no store directory: the drive does not save

  // The master remaps TPDO1 (CiA 301 procedure: invalid, count 0) and sets a heartbeat.
  b.write<std::uint32_t>(1, 0x1800, 1, 0x8000'0181);
  b.write<std::uint8_t>(1, 0x1A00, 0, 0);
  b.write<std::uint16_t>(1, 0x1017, 0, 100);
  REQUIRE(b.read<std::uint8_t>(1, 0x1A00, 0) == 0);
  // ... and enables the drive.
  for (const std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}}) {
    b.write<std::uint16_t>(1, 0x6040, 0, cw);
  }
  REQUIRE(cia402::decode_state(b.read<std::uint16_t>(1, 0x6041, 0)) == cia402::DriveState::OperationEnabled);

  b.recorder.frames.clear();
  b.nmt(0x81, 1);  // reset node 1
  b.executor.run_for(10ms);
  // The application restarted as after power-on (CiA 301 §7.2.8.3.2.1).
  CHECK(cia402::decode_state(b.read<std::uint16_t>(1, 0x6041, 0)) == cia402::DriveState::SwitchOnDisabled);
  CHECK_FALSE(b.robot->drive(1).device().firmware().homing().homed());
  CHECK(b.recorder.boot_ups() == std::vector<std::uint8_t>{1});  // node 2 untouched
  CHECK(b.read<std::uint8_t>(1, 0x1A00, 0) == 2);
  CHECK(b.read<std::uint32_t>(1, 0x1A00, 1) == 0x6041'0010);
  CHECK(b.read<std::uint32_t>(1, 0x1A00, 2) == 0x6061'0008);
  CHECK((b.read<std::uint32_t>(1, 0x1800, 1) & 0x8000'07FF) == 0x181);  // valid again, pre-defined COB-ID
  CHECK(b.read<std::uint16_t>(1, 0x1017, 0) == 0);
  CHECK(b.read<std::uint32_t>(1, 0x1000, 0) == 0x0002'0192);
}

TEST_CASE("emulated robot: save to 0x1010 survives an NMT reset node, load to 0x1011 gives the defaults back",
          "[robot][nmt][storage]") {
  const std::uint64_t seed = 7;
  INFO("seed " << seed);
  TempDir dir;
  Bench b(seed, {1, 2}, 1.0, dir.path().string());
  b.robot->power_on();
  b.executor.run_for(10ms);
  const auto speed = b.read<std::uint32_t>(1, 0x6099, 1);  // the configuration's homing speed
  for (std::uint8_t sub = 1; sub <= 4; ++sub) {
    CHECK(b.read<std::uint32_t>(1, 0x1010, sub) == 1);  // saves on command
    CHECK(b.read<std::uint32_t>(1, 0x1011, sub) == 1);
  }

  // Node 1 is changed and saved; node 2 changed only.
  for (const std::uint8_t node : {std::uint8_t{1}, std::uint8_t{2}}) {
    b.write<std::uint32_t>(node, 0x6099, 1, speed + 1234);
    b.write<std::uint16_t>(node, 0x1017, 0, 250);
  }
  b.write<std::uint32_t>(1, 0x1010, 1, kSave);
  const auto file = dir.path() / "node-01.params";
  CHECK(std::filesystem::exists(file));
  CHECK_FALSE(std::filesystem::exists(dir.path() / "node-02.params"));

  b.recorder.frames.clear();
  b.nmt(0x81, 0);  // reset node, every node
  b.executor.run_for(10ms);
  CHECK(b.recorder.boot_ups() == std::vector<std::uint8_t>{1, 2});
  CHECK(b.read<std::uint32_t>(1, 0x6099, 1) == speed + 1234);
  CHECK(b.read<std::uint16_t>(1, 0x1017, 0) == 250);
  CHECK(b.read<std::uint32_t>(2, 0x6099, 1) == speed);
  CHECK(b.read<std::uint16_t>(2, 0x1017, 0) == 0);
  CHECK(b.read<std::uint8_t>(1, 0x1A00, 0) == 2);  // the drive's PDO set, saved with the rest
  CHECK(b.read<std::uint32_t>(1, 0x1A00, 1) == 0x6041'0010);

  // "load": nothing changes until the next reset, then the defaults are back.
  b.write<std::uint32_t>(1, 0x1011, 1, kLoad);
  CHECK_FALSE(std::filesystem::exists(file));
  CHECK(b.read<std::uint32_t>(1, 0x6099, 1) == speed + 1234);
  b.nmt(0x81, 1);
  b.executor.run_for(10ms);
  CHECK(b.read<std::uint32_t>(1, 0x6099, 1) == speed);
  CHECK(b.read<std::uint16_t>(1, 0x1017, 0) == 0);
  // The defaults are the drive's factory settings: its PDO set, not an empty mapping.
  CHECK(b.read<std::uint8_t>(1, 0x1A00, 0) == 2);
  CHECK(b.read<std::uint32_t>(1, 0x1A00, 2) == 0x6061'0008);
}

TEST_CASE("emulated robot: stored parameters are loaded at power-on - a corrupt file is an EMCY 0x6300",
          "[robot][storage][emcy]") {
  const std::uint64_t seed = 8;
  INFO("seed " << seed);
  TempDir dir;
  std::uint32_t speed = 0;
  {
    Bench b(seed, {1, 2}, 1.0, dir.path().string());
    b.robot->power_on();
    b.executor.run_for(10ms);
    speed = b.read<std::uint32_t>(1, 0x6099, 1);
    for (const std::uint8_t node : {std::uint8_t{1}, std::uint8_t{2}}) {
      b.write<std::uint32_t>(node, 0x6099, 1, speed + 100 * node);
      b.write<std::uint32_t>(node, 0x1010, 1, kSave);
    }
  }
  // Power off, and node 2's file loses a byte in the middle.
  const auto file2 = dir.path() / "node-02.params";
  std::vector<char> bytes(std::filesystem::file_size(file2));
  {
    std::ifstream in(file2, std::ios::binary);
    in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    REQUIRE(in);
  }
  REQUIRE(bytes.size() > 40);
  bytes.erase(bytes.begin() + static_cast<std::ptrdiff_t>(bytes.size() / 2));
  {
    std::ofstream out(file2, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }

  auto [log, sink] = test_support::capturing_logger();
  Bench b(seed, {1, 2}, 1.0, dir.path().string(), log);
  b.robot->power_on();
  b.executor.run_for(10ms);
  CHECK(b.read<std::uint32_t>(1, 0x6099, 1) == speed + 100);  // node 1: its file
  CHECK(b.read<std::uint32_t>(2, 0x6099, 1) == speed);        // node 2: the defaults
  CHECK(sink->contains(file2.string(), spdlog::level::err));
  CHECK(sink->contains("the defaults are used", spdlog::level::err));
  // EMCY 0x6300 "data set" from node 2 after its boot-up, none from node 1.
  std::vector<Frame> emcy;
  for (const auto& seen : b.recorder.frames) {
    if (seen.frame.id == 0x081 || seen.frame.id == 0x082) emcy.push_back(seen.frame);
  }
  REQUIRE(emcy.size() == 1);
  CHECK(emcy[0] == Frame::make(0x082, {0x00, 0x63, 0x01, 0, 0, 0, 0, 0}));
  CHECK(b.read<std::uint8_t>(2, 0x1001, 0) == 0x01);
  CHECK(b.read<std::uint32_t>(2, 0x1003, 1) == 0x6300);

  // Saving again writes a good file and resets the error.
  b.recorder.frames.clear();
  b.write<std::uint32_t>(2, 0x1010, 1, kSave);
  b.executor.run_for(1ms);
  CHECK(b.read<std::uint8_t>(2, 0x1001, 0) == 0x00);
  bool reset_sent = false;
  for (const auto& seen : b.recorder.frames) {
    reset_sent = reset_sent || seen.frame == Frame::make(0x082, {0, 0, 0, 0, 0, 0, 0, 0});
  }
  CHECK(reset_sent);
}

TEST_CASE("emulated robot: physics runs time_scale times faster than the executor's time", "[robot]") {
  const double scale = GENERATE(0.5, 4.0);
  INFO("time scale " << scale);
  Bench b(1, {1}, scale);
  b.robot->power_on();
  auto& drive = b.robot->drive(1);
  const TimePoint origin = drive.time_scale().origin();
  b.executor.run_for(2s);
  // Standing still, the drive sleeps (event-driven cycles); an SDO upload
  // leaves it asleep, a download wakes it onto its cycle grid: the cycles up
  // to (within one cycle of) 2 s x scale of physics time count as run.
  CHECK(drive.device().asleep());
  (void)b.read<std::uint32_t>(1, 0x1000, 0);
  CHECK(drive.device().asleep());
  b.write<std::int32_t>(1, 0x607C, 0, 0);  // home offset, as it is
  const double physics_s = std::chrono::duration<double>(drive.axis().now() - origin).count();
  CHECK(physics_s == Approx(2.0 * scale).margin(0.0015));

  const emulator::TimeScale ts(TimePoint{} + 5s, scale);
  for (const auto t : {TimePoint{} + 5s, TimePoint{} + 5s + 1ns, TimePoint{} + 7s + 333ns, TimePoint{} + 99s}) {
    const TimePoint p = ts.physics_of(t);
    CHECK(ts.executor_time_of(p) <= t);
    CHECK(ts.physics_of(ts.executor_time_of(p)) >= p);
    CHECK(ts.physics_of(ts.executor_time_of(p + 1ns)) > p);
  }
  CHECK_THROWS_AS(emulator::TimeScale(TimePoint{}, 0.0), std::invalid_argument);
}

TEST_CASE("emulated robot: node sets, and nodes the configuration does not list", "[robot][config]") {
  using emulator::parse_node_set;
  CHECK(parse_node_set("1-5") == std::vector<std::uint8_t>{1, 2, 3, 4, 5});
  CHECK(parse_node_set("1,3,5-7") == std::vector<std::uint8_t>{1, 3, 5, 6, 7});
  CHECK(parse_node_set(" 7 , 1-2,2 ") == std::vector<std::uint8_t>{1, 2, 7});
  CHECK(parse_node_set("127") == std::vector<std::uint8_t>{127});
  for (const char* bad : {"", "0", "128", "1-", "5-3", "a", "1,,2", "1-2-3", "-4"}) {
    INFO("node set \"" << bad << "\"");
    CHECK_THROWS_AS(parse_node_set(bad), std::invalid_argument);
  }
  try {
    parse_node_set("1,200");
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("\"200\" is not a node-ID") != std::string::npos);
  }

  Bench b(3, {4, 9});
  b.robot->power_on();
  b.executor.run_for(10ms);
  CHECK(b.recorder.boot_ups() == std::vector<std::uint8_t>{4, 9});
  CHECK(b.robot->drive(4).setup().settings.name == "a");
  CHECK(b.robot->drive(9).setup().settings.name == "axis9");
  CHECK(b.read<std::uint32_t>(9, 0x1000, 0) == 0x0002'0192);
  // Different seeds per drive: the repeatability draws of two drives differ.
  CHECK(emulator::drive_seed(3, 4) != emulator::drive_seed(3, 9));
  CHECK(emulator::drive_seed(3, 4) != emulator::drive_seed(4, 4));

  canopen::SimExecutor ex;
  canopen::SimBus bus(ex);
  const auto make_bus = [&](std::uint8_t) { return bus.attach(); };
  const emulator::RobotSetup none;
  CHECK_THROWS_AS(EmulatedRobot(none, {1, 1}, ex, make_bus, nullptr), std::invalid_argument);
  CHECK_THROWS_AS(EmulatedRobot(none, {0}, ex, make_bus, nullptr), std::invalid_argument);
}
