// Homing mode (6) of the CiA 402 device, driven through its object
// dictionary as a master would: 0x6060, 0x6098, 0x6099, 0x609A, 0x607C,
// the 0x6040 bit-4 edge, and 0x6041 bits 13/12/10 (docs/HOMING.md "Homing
// status bits"), the errors with 0x603F and EMCY, the switch-to-index
// measurement in 0x2000 (docs/HOMING.md "Where the index lies").

#include <algorithm>
#include <cmath>
#include <optional>

#include <catch2/catch.hpp>

#include "canopen/od_communication.hpp"
#include "device_fixture.hpp"
#include "emulator/homing_method.hpp"

using namespace emulator;
using namespace test_emulator;
using namespace std::chrono_literals;
namespace od = cia402::od;
using canopen::SdoAbort;

namespace {

constexpr std::uint16_t kInProgress = 0x0000;
constexpr std::uint16_t kIdle = 0x0400;  // also "interrupted"
constexpr std::uint16_t kCompleted = 0x1400;
constexpr std::uint16_t kErrorMoving = 0x2000;
constexpr std::uint16_t kErrorAtRest = 0x2400;
constexpr std::int32_t kHomeOffset = 12345;

HomeSwitchGeometry geometry_for(std::int8_t method) {
  const HomingMethodInfo m = *homing_method_info(method);
  return m.family == HomingFamily::HalfRangeSwitch || m.family == HomingFamily::CamSwitch
             ? m.geometry
             : HomeSwitchGeometry::Cam;
}

/// Mode 6, method, speeds, offset and Operation enabled, all through the OD.
void prepare_homing(DeviceRig& rig, std::int8_t method, std::int32_t offset = kHomeOffset) {
  rig.set(od::k6060_modes_of_operation, 0, std::int8_t{6});
  REQUIRE(rig.get<std::int8_t>(od::k6061_modes_of_operation_display) == 6);
  rig.set(od::k6098_homing_method, 0, method);
  rig.set(od::k6099_homing_speeds, 1, static_cast<std::uint32_t>(kVsw));
  rig.set(od::k6099_homing_speeds, 2, static_cast<std::uint32_t>(kVz));
  rig.set(od::k609a_homing_acceleration, 0, static_cast<std::uint32_t>(kAccel));
  rig.set(od::k607c_home_offset, 0, offset);
  rig.enable();
  REQUIRE(homing_bits(rig.statusword()) == kIdle);  // idle in mode 6: 0,0,1
}

bool homing_finished(DeviceRig& rig) {
  const std::uint16_t bits = homing_bits(rig.statusword());
  return bits == kCompleted || bits == kErrorAtRest;
}

}  // namespace

TEST_CASE("Homing through the object dictionary reaches bits 12+10 at the home, within a count of the truth",
          "[402][device][homing]") {
  struct Case {
    std::int8_t method;
    double start_deg;
  };
  const Case c = GENERATE(Case{1, 0.0}, Case{3, -30.0}, Case{3, 45.0}, Case{5, 45.0}, Case{8, 0.0},
                          Case{8, 40.0}, Case{19, -30.0}, Case{21, 45.0}, Case{33, 1.0}, Case{35, 5.3},
                          Case{37, 5.3});
  const std::uint64_t seed = GENERATE(1U, 5U);
  INFO("method " << int{c.method} << " from " << c.start_deg << " deg, seed " << seed);

  DeviceRig rig(homing_axis_config(geometry_for(c.method), c.start_deg, seed));
  prepare_homing(rig, c.method);

  // Every statusword the OD ever holds: bit 12 never without bit 10 (the
  // project DEFAULT: they rise together at standstill).
  std::vector<std::uint16_t> seen;
  rig.od.subscribe(od::k6041_statusword, 0,
                   [&](const canopen::Entry& e) { seen.push_back(e.get<std::uint16_t>()); });

  const std::uint16_t right_after = rig.controlword(0x1F);
  const HomingMethodInfo m = *homing_method_info(c.method);
  if (m.family == HomingFamily::CurrentPosition) {
    CHECK(homing_bits(right_after) == kCompleted);  // 35/37: done in the start step
    CHECK(rig.position() == kHomeOffset);
    return;
  }
  CHECK(homing_bits(right_after) == kInProgress);  // cleared within the write

  REQUIRE(rig.run_until([&] { return homing_finished(rig); }, 120s));
  const std::uint16_t sw = rig.statusword();
  REQUIRE(homing_bits(sw) == kCompleted);
  CHECK((sw & 0x6F) == 0x27);  // still Operation enabled
  CHECK(rig.get<std::uint16_t>(od::k603f_error_code) == 0);
  for (const std::uint16_t s : seen) {
    INFO("statusword 0x" << std::hex << s);
    CHECK(homing_bits(s) != 0x1000);  // never 0,1,0
  }

  // 0x2000:4 is the latched home (raw count); 0x6064 - 0x6063 the rebase
  // offset, so the home point reads 0x607C.
  const auto home_raw = rig.get<std::int32_t>(od::k2000_home_switch_distance, od::k2000_sub4_home_position_count);
  const std::int64_t offset = std::int64_t{rig.position()} -
                              rig.get<std::int32_t>(od::k6063_position_actual_internal_value);
  CHECK(home_raw + offset == kHomeOffset);
  CHECK(rig.get<std::uint8_t>(od::k2000_home_switch_distance, od::k2000_sub8_measurement_valid) == 1);

  // The truth: where the physical signal defining home really changed.
  const auto& log = rig.axis.truth_edges();
  const int df = m.final_direction;
  if (m.uses_index) {
    const auto z = std::find_if(log.begin(), log.end(), [&](const TruthEdge& t) {
      return t.signal == TruthSignal::IndexPulse && t.active && t.direction == df &&
             std::abs(t.counts - static_cast<double>(home_raw)) <= 1.0;
    });
    INFO("home latched at raw count " << home_raw);
    REQUIRE(z != log.end());
    if (m.family != HomingFamily::IndexOnly) {
      const auto d = rig.get<std::int32_t>(od::k2000_home_switch_distance, od::k2000_sub1_edge_to_index_distance);
      const auto e = rig.get<std::int32_t>(od::k2000_home_switch_distance, od::k2000_sub5_edge_position_count);
      CHECK(d == (home_raw - e) * df);
      CHECK(d > 0);
      CHECK(d <= 16000);
      CHECK(rig.get<std::int32_t>(od::k2000_home_switch_distance, od::k2000_sub2_distance_from_optimum) ==
            d - 8000);
    }
  } else {
    const auto e = std::find_if(log.begin(), log.end(), [&](const TruthEdge& t) {
      return t.signal != TruthSignal::IndexPulse && t.direction == df &&
             std::abs(t.counts - static_cast<double>(home_raw)) <= 1.0;
    });
    REQUIRE(e != log.end());
  }

  // The homed flag survives leaving mode 6; bits 12/13 show only in mode 6.
  rig.set(od::k6060_modes_of_operation, 0, std::int8_t{1});
  CHECK(rig.get<std::int8_t>(od::k6061_modes_of_operation_display) == 1);
  CHECK((rig.statusword() & 0x2000) == 0);
  rig.controlword(0x07);  // disable operation
  rig.controlword(0x0F);
  rig.set(od::k6060_modes_of_operation, 0, std::int8_t{6});
  CHECK(homing_bits(rig.statusword()) == kCompleted);
}

TEST_CASE("A limit switch during homing: bit 13, 0x603F, EMCY byte-exact, 0x1003 - the next start clears it",
          "[402][device][homing]") {
  // Method 3 expects a positive home switch; without one the search runs into
  // the positive limit switch, which method 3 does not use.
  AxisConfig axis = homing_axis_config(HomeSwitchGeometry::Positive, 50.0);
  axis.home.present = false;
  DeviceRig rig(axis);
  prepare_homing(rig, 3);
  rig.take_frames();

  std::vector<std::uint16_t> bits;
  rig.od.subscribe(od::k6041_statusword, 0,
                   [&](const canopen::Entry& e) { bits.push_back(homing_bits(e.get<std::uint16_t>())); });
  CHECK(homing_bits(rig.controlword(0x1F)) == kInProgress);
  REQUIRE(rig.run_until([&] { return homing_finished(rig); }, 30s));

  CHECK(homing_bits(rig.statusword()) == kErrorAtRest);
  CHECK(std::find(bits.begin(), bits.end(), kErrorMoving) != bits.end());  // 1,0,0 while braking
  CHECK(rig.get<std::uint16_t>(od::k603f_error_code) == 0xFF04);
  CHECK((rig.statusword() & 0x0800) != 0);  // bit 11: on the limit switch
  CHECK((rig.statusword() & 0x6F) == 0x27);  // a homing error is not a drive fault

  const auto frames = rig.take_frames();
  REQUIRE(frames.size() == 1);
  CHECK(frames[0] == canopen::Frame::make(0x081, {0x04, 0xFF, 0x81, 0x03, 0x00, 0x00, 0x00, 0x00}));
  CHECK(rig.get<std::uint8_t>(canopen::od::k1001_error_register) == 0x81);
  CHECK(rig.get<std::uint8_t>(canopen::od::k1003_pre_defined_error_field, 0) == 1);
  CHECK(rig.get<std::uint32_t>(canopen::od::k1003_pre_defined_error_field, 1) == 0x0000'FF04);

  // A new start edge clears the error (EMCY error reset) and 0x603F.
  rig.controlword(0x0F);
  rig.set(od::k6098_homing_method, 0, std::int8_t{37});
  CHECK(homing_bits(rig.controlword(0x1F)) == kCompleted);
  CHECK(rig.get<std::uint16_t>(od::k603f_error_code) == 0);
  rig.run_for(1ms);
  const auto reset = rig.take_frames();
  REQUIRE(reset.size() == 1);
  CHECK(reset[0] == canopen::Frame::make(0x081, {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00}));
}

TEST_CASE("An index pulse that never comes ends homing with 0xFF08", "[402][device][homing]") {
  AxisConfig axis = homing_axis_config(HomeSwitchGeometry::Cam, 1.0);
  axis.encoder.index_present = false;
  DeviceRig rig(axis);
  prepare_homing(rig, 33);
  rig.controlword(0x1F);
  REQUIRE(rig.run_until([&] { return homing_finished(rig); }, 30s));
  CHECK(homing_bits(rig.statusword()) == kErrorAtRest);
  CHECK(rig.get<std::uint16_t>(od::k603f_error_code) == 0xFF08);
  const auto frames = rig.take_frames();
  REQUIRE(frames.size() == 1);
  CHECK(frames[0] == canopen::Frame::make(0x081, {0x08, 0xFF, 0x81, 33, 0x00, 0x00, 0x00, 0x00}));
}

TEST_CASE("0x6098: reserved and unsupported methods are refused with 0x06090030", "[402][device][homing]") {
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, 0.0));
  for (const int n : {15, 16, 31, 32, 36, -1, -128, 38, 127}) {
    const auto m = static_cast<std::int8_t>(n);
    INFO("method " << int{m});
    CHECK(rig.write(od::k6098_homing_method, 0, m) == SdoAbort::InvalidValue);
  }
  CHECK(rig.get<std::int8_t>(od::k6098_homing_method) == 0);
  for (const int n : {0, 1, 14, 17, 30, 33, 34, 35, 37}) {
    const auto m = static_cast<std::int8_t>(n);
    INFO("method " << int{m});
    CHECK(rig.write(od::k6098_homing_method, 0, m) == SdoAbort::None);
  }
  // 0x60E3 lists exactly what the engine accepts.
  const auto count = rig.get<std::uint8_t>(od::k60e3_supported_homing_methods, 0);
  CHECK(count == 32);
  for (std::uint8_t s = 1; s <= count; ++s) {
    const auto m = rig.get<std::int8_t>(od::k60e3_supported_homing_methods, s);
    CHECK_FALSE(is_reserved_homing_method(m));
    CHECK(rig.write(od::k6098_homing_method, 0, m) == SdoAbort::None);
  }
}

TEST_CASE("Homing parameters cannot be written while a procedure runs (0x08000022)", "[402][device][homing]") {
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, 0.0));
  prepare_homing(rig, 8);
  rig.controlword(0x1F);
  rig.run_for(50ms);
  REQUIRE(rig.device.firmware().homing().running());
  CHECK(rig.write(od::k6098_homing_method, 0, std::int8_t{10}) == SdoAbort::DeviceState);
  CHECK(rig.write(od::k6099_homing_speeds, 1, std::uint32_t{1000}) == SdoAbort::DeviceState);
  CHECK(rig.write(od::k6099_homing_speeds, 2, std::uint32_t{1000}) == SdoAbort::DeviceState);
  CHECK(rig.write(od::k609a_homing_acceleration, 0, std::uint32_t{1000}) == SdoAbort::DeviceState);
  CHECK(rig.write(od::k607c_home_offset, 0, std::int32_t{1}) == SdoAbort::DeviceState);
  CHECK(rig.get<std::int8_t>(od::k6098_homing_method) == 8);
  // Other objects stay writable, and after the procedure the parameters are too.
  CHECK(rig.write(od::k6081_profile_velocity, 0, std::uint32_t{1000}) == SdoAbort::None);
  REQUIRE(rig.run_until([&] { return homing_finished(rig); }));
  CHECK(rig.write(od::k607c_home_offset, 0, std::int32_t{1}) == SdoAbort::None);
  CHECK(rig.write(od::k6098_homing_method, 0, std::int8_t{10}) == SdoAbort::None);
}

TEST_CASE("Homing interrupted by bit 4 falling and by halt: 0,0,0 while braking, then 0,0,1, not homed",
          "[402][device][homing]") {
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, -30.0));
  prepare_homing(rig, 8);

  SECTION("bit 4 falls") {
    rig.controlword(0x1F);
    rig.run_for(200ms);  // searching at Vsw
    CHECK(homing_bits(rig.controlword(0x0F)) == kInProgress);  // braking
    REQUIRE(rig.run_until([&] { return homing_bits(rig.statusword()) == kIdle; }, 2s));
    CHECK(rig.axis.demand().at_rest);
  }
  SECTION("halt") {
    rig.controlword(0x1F);
    rig.run_for(200ms);
    CHECK(homing_bits(rig.controlword(0x11F)) == kInProgress);
    REQUIRE(rig.run_until([&] { return homing_bits(rig.statusword()) == kIdle; }, 2s));
    // Releasing halt does not restart: a new bit-4 edge is needed.
    rig.controlword(0x1F);
    rig.run_for(100ms);
    CHECK(homing_bits(rig.statusword()) == kIdle);
    CHECK(rig.axis.demand().at_rest);
    CHECK(homing_bits(rig.controlword(0x0F)) == kIdle);
    CHECK(homing_bits(rig.controlword(0x1F)) == kInProgress);
    REQUIRE(rig.run_until([&] { return homing_finished(rig); }));
    CHECK(homing_bits(rig.statusword()) == kCompleted);
    return;
  }
  CHECK_FALSE(rig.device.firmware().homing().homed());
  CHECK(rig.get<std::uint8_t>(od::k2000_home_switch_distance, od::k2000_sub8_measurement_valid) == 0);
}

TEST_CASE("0x6060 changed during homing: stop with 0x609A first, then switch", "[402][device][homing]") {
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, -30.0));
  prepare_homing(rig, 8);
  rig.controlword(0x1F);
  rig.run_for(200ms);
  rig.set(od::k6060_modes_of_operation, 0, std::int8_t{3});
  CHECK(rig.get<std::int8_t>(od::k6061_modes_of_operation_display) == 6);  // still braking
  REQUIRE(rig.run_until([&] { return rig.get<std::int8_t>(od::k6061_modes_of_operation_display) == 3; }, 2s));
  CHECK(rig.axis.demand().at_rest);
  CHECK_FALSE(rig.device.firmware().homing().homed());
  // The stop took the homing ramp: v = 40000 counts/s braked at 100000 counts/s².
  CHECK(rig.device.firmware().homing().state() == HomingState::Interrupted);
}

TEST_CASE("Quick stop or disable during homing aborts the procedure", "[402][device][homing]") {
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, -30.0));
  prepare_homing(rig, 8);
  rig.controlword(0x1F);
  rig.run_for(200ms);
  const std::uint16_t sw = rig.controlword(0x0B);  // quick stop, option 2
  CHECK((sw & 0x6F) == 0x07);
  CHECK_FALSE(rig.device.firmware().homing().running());
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x4F) == 0x40; }, 2s));  // transition 12
  CHECK(rig.axis.demand().at_rest);
  CHECK_FALSE(rig.device.firmware().homing().homed());
}

TEST_CASE("An index pulse too close to the switch edge raises statusword bit 7 and 0x2000:3",
          "[402][device][homing]") {
  // A switch without hysteresis or scatter whose edge lies 0.05 deg (222
  // counts) above an index pulse: method 3 leaves it moving - and latches
  // that index 222 counts later, well inside the margin m = 1600.
  AxisConfig axis = homing_axis_config(HomeSwitchGeometry::Positive, -10.0);
  axis.home.edge_rad = degrees_to_rad(10.85);
  axis.home.sw.characteristics = {0.0, 0.0};
  DeviceRig rig(axis);
  prepare_homing(rig, 3);
  rig.controlword(0x1F);
  REQUIRE(rig.run_until([&] { return homing_finished(rig); }));
  const std::uint16_t sw = rig.statusword();
  CHECK(homing_bits(sw) == kCompleted);
  CHECK((sw & 0x0080) != 0);
  CHECK(rig.get<std::uint8_t>(od::k2000_home_switch_distance, od::k2000_sub3_index_too_close) == 1);
  const auto d = rig.get<std::int32_t>(od::k2000_home_switch_distance, od::k2000_sub1_edge_to_index_distance);
  CHECK(std::abs(d - 222) <= 2);
  CHECK(rig.get<std::int32_t>(od::k2000_home_switch_distance, od::k2000_sub2_distance_from_optimum) == d - 8000);
}

TEST_CASE("AttainedReporting::AtLatch (bit 12 at the latch) shows 0,1,0 while braking",
          "[402][device][homing]") {
  DeviceConfig config = device_test_config();
  config.firmware.homing.attained_reporting = AttainedReporting::AtLatch;
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, 0.0), config);
  prepare_homing(rig, 10);
  std::vector<std::uint16_t> bits;
  rig.od.subscribe(od::k6041_statusword, 0,
                   [&](const canopen::Entry& e) { bits.push_back(homing_bits(e.get<std::uint16_t>())); });
  rig.controlword(0x1F);
  REQUIRE(rig.run_until([&] { return homing_finished(rig); }));
  CHECK(homing_bits(rig.statusword()) == kCompleted);
  CHECK(std::find(bits.begin(), bits.end(), std::uint16_t{0x1000}) != bits.end());
}
