// 0x4000 "Simulation only: axis truth" as a master on the bus sees it: an
// SDO upload, a TPDO that maps it, the EDS, and its absence with
// EmulatedDriveOptions::truth_objects = false (ds402-drive-emulator --no-truth).

#include <catch2/catch.hpp>

#include <cstdint>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "canopen/eds.hpp"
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
using canopen::SdoAbort;
using canopen::TimePoint;
namespace od = cia402::od;

namespace {

class Recorder final : public canopen::Service {
 public:
  void on_frame(const Frame& frame, TimePoint, canopen::FrameSink&) override { frames.push_back(frame); }
  void on_time(TimePoint, canopen::FrameSink&) override {}
  std::optional<TimePoint> next_deadline() const override { return std::nullopt; }
  std::vector<Frame> frames;
};

// Node 1 of robot.toml on a sim: bus, and an SDO client for it.
struct OneDrive {
  explicit OneDrive(bool truth_objects)
      : bus(executor), master_bus(bus.attach("master")), driver(executor, *master_bus, test_support::null_logger()),
        client(1, test_support::null_logger()) {
    emulator::EmulatedDriveOptions options;
    options.seed = 3;
    options.truth_objects = truth_objects;
    robot = std::make_unique<emulator::EmulatedRobot>(
        emulator::load_robot_setup(DS402_EXAMPLE_ROBOT_TOML), std::vector<std::uint8_t>{1}, executor,
        [this](std::uint8_t) { return bus.attach("node1"); }, test_support::null_logger(), options);
    driver.add(recorder);
    driver.add(client);
    robot->power_on();
    executor.run_for(10ms);
  }

  // An SDO upload to its end: the abort code (None on success) and the bytes.
  SdoAbort upload(std::uint16_t index, std::uint8_t sub, std::vector<std::uint8_t>& data) {
    std::optional<SdoAbort> code;
    client.upload(executor.now(), driver.sink(), index, sub, [&](const canopen::SdoResult& r) {
      code = r.abort_code();
      data.assign(r.data.begin(), r.data.end());
    });
    driver.poke();
    REQUIRE(executor.run_until([&] { return code.has_value(); }, executor.now() + 5s));
    return *code;
  }

  template <typename T>
  void write(std::uint16_t index, std::uint8_t sub, T value) {
    std::optional<std::error_code> error;
    client.download_value(executor.now(), driver.sink(), index, sub, value,
                          [&](const canopen::SdoResult& r) { error = r.error; });
    driver.poke();
    REQUIRE(executor.run_until([&] { return error.has_value(); }, executor.now() + 5s));
    INFO(fmt::format("write 0x{:04X}:{:02X}", index, sub));
    REQUIRE_FALSE(*error);
  }

  canopen::SimExecutor executor;
  canopen::SimBus bus;
  std::unique_ptr<canopen::Bus> master_bus;
  canopen::ServiceDriver driver;
  Recorder recorder;
  canopen::SdoClient client;
  std::unique_ptr<emulator::EmulatedRobot> robot;
};

double as_real64(const std::uint8_t* bytes) {
  double v = 0.0;
  std::memcpy(&v, bytes, sizeof v);  // CANopen REAL64: IEEE 754, little-endian (as this host)
  return v;
}

}  // namespace

TEST_CASE("0x4000 on the bus: an SDO upload of sub 1 gives the true output angle, a TPDO maps it",
          "[robot][truth][pdo]") {
  OneDrive b(true);
  const emulator::AxisTruth truth = b.robot->drive(1).truth();
  std::vector<std::uint8_t> data;
  REQUIRE(b.upload(od::k4000_truth, od::k4000_sub1_true_output_angle, data) == SdoAbort::None);
  REQUIRE(data.size() == 8);
  CHECK(as_real64(data.data()) == truth.output_position_rad);
  CHECK(truth.output_position_rad != 0.0);  // robot.toml parks node 1 away from HOME

  // TPDO1 carries 0x4000:1 (CiA 301 mapping procedure: invalid, count 0, entry, count 1, valid).
  b.write<std::uint32_t>(0x1800, 1, 0x8000'0181);
  b.write<std::uint8_t>(0x1A00, 0, 0);
  b.write<std::uint32_t>(0x1A00, 1, canopen::pdo_mapping(od::k4000_truth, od::k4000_sub1_true_output_angle, 64));
  b.write<std::uint8_t>(0x1A00, 0, 1);
  b.write<std::uint32_t>(0x1800, 1, 0x0000'0181);
  b.recorder.frames.clear();
  b.driver.sink().send(Frame::make(0x000, {0x01, 0x01}));  // NMT start node 1
  b.driver.poke();
  b.executor.run_for(250ms);  // the event timer (100 ms) sends it even without a change
  const Frame* tpdo = nullptr;
  for (const Frame& f : b.recorder.frames) {
    if (f.id == 0x181) tpdo = &f;
  }
  REQUIRE(tpdo != nullptr);
  REQUIRE(tpdo->len == 8);
  CHECK(as_real64(tpdo->data.data()) == b.robot->drive(1).truth().output_position_rad);

  // The EDS names it "Simulation only".
  const std::string eds = canopen::write_eds(b.robot->drive(1).dictionary(), canopen::EdsWriteOptions{});
  CHECK(eds.find("[4000]") != std::string::npos);
  CHECK(eds.find("ParameterName=Simulation only: axis truth") != std::string::npos);
}

TEST_CASE("0x4000 on the bus: with truth_objects = false (--no-truth) an upload aborts 0x06020000 and the EDS has "
          "no 0x4000",
          "[robot][truth]") {
  OneDrive b(false);
  std::vector<std::uint8_t> data;
  for (std::uint8_t sub = 0; sub <= 7; ++sub) {
    INFO("0x4000:" << int{sub});
    CHECK(b.upload(od::k4000_truth, sub, data) == SdoAbort::ObjectDoesNotExist);
  }
  const std::string eds = canopen::write_eds(b.robot->drive(1).dictionary(), canopen::EdsWriteOptions{});
  CHECK(eds.find("[4000]") == std::string::npos);
  CHECK(eds.find("Simulation only") == std::string::npos);
  // A real drive's objects are all there.
  REQUIRE(b.upload(od::k6064_position_actual_value, 0, data) == SdoAbort::None);
}
