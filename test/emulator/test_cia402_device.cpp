// The CiA 402 device (IEC 61800-7-201): its objects, the state machine on
// 0x6040/0x6041 with immediate effect, quick stop and fault reactions,
// profile position, profile velocity, cyclic synchronous position, touch
// probes, the default PDO set, and SDO access through the SDO server.

#include <cmath>
#include <cstdlib>
#include <string>

#include <catch2/catch.hpp>

#include "canopen/od_communication.hpp"
#include "canopen/sdo_server.hpp"
#include "device_fixture.hpp"

using namespace emulator;
using namespace test_emulator;
using namespace std::chrono_literals;
namespace od = cia402::od;
namespace co = canopen::od;
using canopen::Access;
using canopen::DataType;
using canopen::SdoAbort;

namespace {

// Statuswords in mode 0 (no mode bits): state bits | voltage enabled (0x10) | remote (0x200).
constexpr std::uint16_t kSwitchOnDisabled = 0x0270;
constexpr std::uint16_t kReadyToSwitchOn = 0x0231;
constexpr std::uint16_t kSwitchedOn = 0x0233;
constexpr std::uint16_t kOperationEnabled = 0x0237;

/// An axis with room to move: no home switch, limits at ±60 deg.
AxisConfig free_axis() { return homing_axis_config(HomeSwitchGeometry::Cam, 0.0); }

void select_mode(DeviceRig& rig, std::int8_t mode) {
  rig.set(od::k6060_modes_of_operation, 0, mode);
  REQUIRE(rig.get<std::int8_t>(od::k6061_modes_of_operation_display) == mode);
}

}  // namespace

TEST_CASE("Device objects: device type, identity, supported modes, types and names", "[402][device]") {
  DeviceRig rig(free_axis());
  CHECK(rig.get<std::uint32_t>(co::k1000_device_type) == 0x0002'0192);
  CHECK(rig.get<std::uint32_t>(co::k1018_identity, 1) == 0x0000'1234);
  CHECK(rig.get<std::uint32_t>(co::k1018_identity, 2) == 0x0040'2001);
  CHECK(rig.get<std::uint32_t>(co::k1018_identity, 3) == 0x0002'0003);
  CHECK(rig.get<std::uint32_t>(co::k1018_identity, 4) == 0x00C0'FFEE);
  // Bits 0 pp, 2 pv, 5 homing, 7 csp, 8 csv.
  CHECK(rig.get<std::uint32_t>(od::k6502_supported_drive_modes) == 0x0000'01A5);
  CHECK(rig.get<std::uint32_t>(od::k608f_position_encoder_resolution, 1) == 16000);
  CHECK(rig.get<std::uint32_t>(od::k6091_gear_ratio, 1) == 100);
  CHECK(rig.get<std::uint32_t>(od::k6091_gear_ratio, 2) == 1);

  struct Expect {
    std::uint16_t index;
    std::uint8_t sub;
    const char* name;
    DataType type;
    Access access;
    bool pdo;
  };
  const Expect table[] = {
      {0x603F, 0, "Error code", DataType::Unsigned16, Access::ReadOnly, true},
      {0x6040, 0, "Controlword", DataType::Unsigned16, Access::ReadWrite, true},
      {0x6041, 0, "Statusword", DataType::Unsigned16, Access::ReadOnly, true},
      {0x605A, 0, "Quick stop option code", DataType::Integer16, Access::ReadWrite, false},
      {0x605E, 0, "Fault reaction option code", DataType::Integer16, Access::ReadWrite, false},
      {0x6060, 0, "Modes of operation", DataType::Integer8, Access::ReadWrite, true},
      {0x6061, 0, "Modes of operation display", DataType::Integer8, Access::ReadOnly, true},
      {0x6062, 0, "Position demand value", DataType::Integer32, Access::ReadOnly, true},
      {0x6064, 0, "Position actual value", DataType::Integer32, Access::ReadOnly, true},
      {0x6065, 0, "Following error window", DataType::Unsigned32, Access::ReadWrite, true},
      {0x606C, 0, "Velocity actual value", DataType::Integer32, Access::ReadOnly, true},
      {0x607A, 0, "Target position", DataType::Integer32, Access::ReadWrite, true},
      {0x607C, 0, "Home offset", DataType::Integer32, Access::ReadWrite, true},
      {0x607D, 1, "Min position limit", DataType::Integer32, Access::ReadWrite, false},
      {0x607D, 2, "Max position limit", DataType::Integer32, Access::ReadWrite, false},
      {0x6081, 0, "Profile velocity", DataType::Unsigned32, Access::ReadWrite, true},
      {0x6083, 0, "Profile acceleration", DataType::Unsigned32, Access::ReadWrite, true},
      {0x6084, 0, "Profile deceleration", DataType::Unsigned32, Access::ReadWrite, true},
      {0x6085, 0, "Quick stop deceleration", DataType::Unsigned32, Access::ReadWrite, true},
      {0x6098, 0, "Homing method", DataType::Integer8, Access::ReadWrite, false},
      {0x6099, 1, "Speed during search for switch", DataType::Unsigned32, Access::ReadWrite, false},
      {0x6099, 2, "Speed during search for zero", DataType::Unsigned32, Access::ReadWrite, false},
      {0x609A, 0, "Homing acceleration", DataType::Unsigned32, Access::ReadWrite, false},
      {0x60B8, 0, "Touch probe function", DataType::Unsigned16, Access::ReadWrite, true},
      {0x60B9, 0, "Touch probe status", DataType::Unsigned16, Access::ReadOnly, true},
      {0x60BA, 0, "Touch probe position 1 positive value", DataType::Integer32, Access::ReadOnly, true},
      {0x60D0, 1, "Touch probe 1 source", DataType::Integer16, Access::ReadWrite, false},
      {0x60D5, 0, "Touch probe 1 positive edge counter", DataType::Unsigned16, Access::ReadOnly, true},
      {0x60E3, 1, "Supported homing method 1", DataType::Integer8, Access::Const, false},
      {0x60F4, 0, "Following error actual value", DataType::Integer32, Access::ReadOnly, true},
      {0x60FD, 0, "Digital inputs", DataType::Unsigned32, Access::ReadOnly, true},
      {0x60FF, 0, "Target velocity", DataType::Integer32, Access::ReadWrite, true},
      {0x6502, 0, "Supported drive modes", DataType::Unsigned32, Access::ReadOnly, false},
      {0x2000, 1, "Edge to index distance", DataType::Integer32, Access::ReadOnly, true},
  };
  for (const Expect& x : table) {
    INFO("0x" << std::hex << x.index << ":" << int{x.sub});
    const canopen::Entry* e = rig.od.find(x.index, x.sub);
    REQUIRE(e != nullptr);
    CHECK(e->name() == x.name);
    CHECK(e->type() == x.type);
    CHECK(e->access() == x.access);
    CHECK(e->pdo_mappable() == x.pdo);
  }
  CHECK(rig.od.object(0x6099)->name == "Homing speeds");
  CHECK(rig.od.object(0x607D)->name == "Software position limit");
  CHECK(rig.od.object(0x60E3)->name == "Supported homing methods");
  // Read-only process values refuse SDO writes; option codes check their range.
  CHECK(rig.write(od::k6041_statusword, 0, std::uint16_t{0}) == SdoAbort::ReadOnly);
  CHECK(rig.write(od::k605a_quick_stop_option_code, 0, std::int16_t{9}) == SdoAbort::ValueTooHigh);
  CHECK(rig.write(od::k6060_modes_of_operation, 0, std::int8_t{2}) == SdoAbort::InvalidValue);
  CHECK(rig.write(od::k6060_modes_of_operation, 0, std::int8_t{7}) == SdoAbort::InvalidValue);
}

TEST_CASE("Default PDO set: CiA 402 mapping, event driven with event timer and inhibit time", "[402][device][pdo]") {
  const auto tpdo3 = GENERATE(Tpdo3Content::DigitalInputs, Tpdo3Content::TouchProbe1);
  DeviceConfig config = device_test_config();
  config.pdo.tpdo3 = tpdo3;
  DeviceRig rig(free_axis(), config);
  using canopen::pdo_mapping;
  const auto mapping = [&](std::uint16_t index) {
    std::vector<std::uint32_t> m;
    const auto n = rig.get<std::uint8_t>(index, 0);
    for (std::uint8_t s = 1; s <= n; ++s) m.push_back(rig.get<std::uint32_t>(index, s));
    return m;
  };
  using V = std::vector<std::uint32_t>;
  CHECK(mapping(0x1600) == V{0x6040'0010, 0x6060'0008});
  CHECK(mapping(0x1601) == V{0x6040'0010, 0x607A'0020});
  CHECK(mapping(0x1602) == V{0x6040'0010, 0x60FF'0020});
  CHECK(mapping(0x1603) == V{0x6040'0010, 0x60B8'0010});
  CHECK(mapping(0x1A00) == V{0x6041'0010, 0x6061'0008});
  CHECK(mapping(0x1A01) == V{0x6041'0010, 0x6064'0020});
  if (tpdo3 == Tpdo3Content::DigitalInputs) {
    CHECK(mapping(0x1A02) == V{0x6041'0010, 0x60FD'0020});
  } else {
    CHECK(mapping(0x1A02) == V{0x60B9'0010, 0x60BA'0020, 0x60D5'0010});
  }
  CHECK(mapping(0x1A03) == V{0x6041'0010, 0x606C'0020});
  for (std::uint16_t n = 0; n < 4; ++n) {
    INFO("PDO " << n + 1);
    for (const auto map : {static_cast<std::uint16_t>(0x1600 + n), static_cast<std::uint16_t>(0x1A00 + n)}) {
      for (const std::uint32_t m : mapping(map)) {
        CHECK(rig.od.check_pdo_mapping(m, map >= 0x1A00 ? canopen::PdoDirection::Transmit
                                                        : canopen::PdoDirection::Receive) == SdoAbort::None);
      }
    }
    const auto offset = 0x100u * std::uint32_t{n} + kNode;
    CHECK(rig.get<std::uint32_t>(static_cast<std::uint16_t>(0x1400 + n), 1) == 0x200u + offset);
    CHECK(rig.get<std::uint32_t>(static_cast<std::uint16_t>(0x1800 + n), 1) == 0x180u + offset);
    CHECK(rig.get<std::uint8_t>(static_cast<std::uint16_t>(0x1400 + n), 2) == 255);
    CHECK(rig.get<std::uint8_t>(static_cast<std::uint16_t>(0x1800 + n), 2) == 255);
    CHECK(rig.get<std::uint16_t>(static_cast<std::uint16_t>(0x1800 + n), 3) == 10);   // 1 ms
    CHECK(rig.get<std::uint16_t>(static_cast<std::uint16_t>(0x1800 + n), 5) == 100);  // 100 ms
  }
}

TEST_CASE("Bring-up 0x06/0x07/0x0F: the statusword read right after each write shows the new state",
          "[402][device][state]") {
  DeviceRig rig(free_axis());
  CHECK(rig.statusword() == kSwitchOnDisabled);
  CHECK(rig.controlword(0x06) == kReadyToSwitchOn);   // transition 2
  CHECK(rig.controlword(0x07) == kSwitchedOn);        // 3
  CHECK(rig.controlword(0x0F) == kOperationEnabled);  // 4
  CHECK(rig.controlword(0x07) == kSwitchedOn);        // 5
  CHECK(rig.controlword(0x06) == kReadyToSwitchOn);   // 6
  CHECK(rig.controlword(0x00) == kSwitchOnDisabled);  // 7
  CHECK(rig.controlword(0x06) == kReadyToSwitchOn);
  CHECK(rig.controlword(0x0F) == kOperationEnabled);  // 3 + 4
  CHECK(rig.controlword(0x06) == kReadyToSwitchOn);   // 8
  CHECK(rig.controlword(0x0F) == kOperationEnabled);
  CHECK(rig.controlword(0x00) == kSwitchOnDisabled);  // 9
  rig.controlword(0x06);
  rig.controlword(0x07);
  CHECK(rig.controlword(0x02) == kSwitchOnDisabled);  // 10
  // The published object and the observer agree, and 0x6041 decodes.
  CHECK(rig.od.get<std::uint16_t>(od::k6041_statusword, 0) == rig.device.statusword());
  CHECK(cia402::decode_state(rig.statusword()) == cia402::DriveState::SwitchOnDisabled);
  // An invalid command changes nothing.
  CHECK(rig.controlword(0x0F) == kSwitchOnDisabled);
}

namespace {
// The stop tests' start: profile velocity at 40000 counts/s, 1 s after enabling.
void run_at_40000(DeviceRig& rig) {
  select_mode(rig, 3);
  rig.set(od::k60ff_target_velocity, 0, std::int32_t{40000});
  rig.enable();
  rig.run_for(1s);
}
}  // namespace

TEST_CASE("Quick stop option codes 0x605A: ramp, state afterwards, transition 16", "[402][device][state]") {
  const auto option = static_cast<std::int16_t>(GENERATE(0, 1, 2, 5, 6));
  INFO("0x605A = " << option);
  DeviceRig rig(free_axis());
  rig.set(od::k605a_quick_stop_option_code, 0, option);
  run_at_40000(rig);
  REQUIRE(std::abs(rig.axis.demand().velocity - 40000.0) < 1.0);
  const std::int32_t at_command = rig.position();

  const std::uint16_t sw = rig.controlword(0x02);
  if (option == 0) {
    CHECK((sw & 0x4F) == 0x40);  // 11 + 12 at once: coast
    return;
  }
  CHECK((sw & 0x6F) == 0x07);  // Quick stop active, bit 5 = 0
  CHECK((sw & 0x0020) == 0);
  REQUIRE(rig.run_until([&] { return rig.axis.demand().at_rest; }, 2s));
  // v²/2a: 8000 counts on 0x6084 (100000), 2000 on 0x6085 (400000); plus up
  // to one cycle of travel.
  const double expected = (option == 1 || option == 5) ? 8000.0 : 2000.0;
  CHECK(std::abs(rig.position() - at_command - expected) <= 45.0);
  rig.run_for(2ms);
  if (option == 1 || option == 2) {
    CHECK((rig.statusword() & 0x4F) == 0x40);  // transition 12
  } else {
    CHECK((rig.statusword() & 0x6F) == 0x07);         // stays
    CHECK((rig.controlword(0x0F) & 0x6F) == 0x27);    // transition 16
  }
}

// From 40000 counts/s in pv: v^2 / 2a is 8000 counts on the slow-down ramp
// 0x6084 (100000), 2000 on the quick-stop ramp 0x6085 (400000), 4000 coasting
// (DeviceConfig::coast_deceleration 200000); plus up to one cycle of travel.
namespace {
constexpr double kSlowDownStop = 8000.0;
constexpr double kQuickStop = 2000.0;
constexpr double kCoastStop = 4000.0;
}  // namespace

TEST_CASE("Shutdown 0x605B and disable operation 0x605C: coast, or the slow-down ramp, then the power is off",
          "[402][device][state]") {
  struct Case {
    std::uint16_t object;
    std::uint16_t controlword;  // 0x06 shutdown (transition 8), 0x07 disable operation (transition 5)
    std::uint16_t state_after;  // statusword & 0x6F: Ready to switch on 0x21, Switched on 0x23
  };
  const Case c = GENERATE(Case{od::k605b_shutdown_option_code, 0x06, 0x21},
                          Case{od::k605c_disable_operation_option_code, 0x07, 0x23});
  const auto option = static_cast<std::int16_t>(GENERATE(0, 1));
  INFO("0x" << std::hex << c.object << " = " << std::dec << option);
  DeviceRig rig(free_axis());
  rig.set(c.object, 0, option);
  run_at_40000(rig);
  REQUIRE(std::abs(rig.axis.demand().velocity - 40000.0) < 1.0);
  const std::int32_t at_command = rig.position();
  // The state changes at once; the axis runs out on the ramp the option names.
  CHECK((rig.controlword(c.controlword) & 0x6F) == c.state_after);
  REQUIRE(rig.run_until([&] { return rig.axis.demand().at_rest; }, 2s));
  const double expected = option == 1 ? kSlowDownStop : kCoastStop;
  CHECK(std::abs(rig.position() - at_command - expected) <= 45.0);
  CHECK((rig.statusword() & 0x6F) == c.state_after);
}

TEST_CASE("Halt option code 0x605D: the slow-down or the quick-stop ramp, Operation enabled throughout",
          "[402][device][state]") {
  const auto option = static_cast<std::int16_t>(GENERATE(1, 2, 3, 4));
  INFO("0x605D = " << option);
  DeviceRig rig(free_axis());
  rig.set(od::k605d_halt_option_code, 0, option);
  run_at_40000(rig);
  const std::int32_t at_command = rig.position();
  rig.controlword(0x10F);
  REQUIRE(rig.run_until([&] { return rig.axis.demand().at_rest; }, 2s));
  // 3 current limit and 4 voltage limit have no ramp of their own in the
  // ideal-servo model: they stop as 2 does.
  const double expected = option == 1 ? kSlowDownStop : kQuickStop;
  CHECK(std::abs(rig.position() - at_command - expected) <= 45.0);
  CHECK((rig.statusword() & 0x6F) == 0x27);  // still Operation enabled
  CHECK((rig.statusword() & 0x0400) != 0);   // halted at rest: target reached
}

TEST_CASE("Following error beyond 0x6065 is a fault 0x8611 with EMCY - fault reset clears it", "[402][device][fault]") {
  // No limit switches: pv drives the axis into its end stop at +63 deg.
  AxisConfig axis = free_axis();
  axis.positive_limit.present = false;
  axis.negative_limit.present = false;
  DeviceRig rig(axis);
  rig.set(od::k6065_following_error_window, 0, std::uint32_t{2000});
  select_mode(rig, 3);
  rig.set(od::k60ff_target_velocity, 0, std::int32_t{100000});
  rig.enable();
  rig.take_frames();
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x4F) == 0x08; }, 10s));
  CHECK(rig.get<std::uint16_t>(od::k603f_error_code) == 0x8611);
  CHECK(rig.device.state() == cia402::DriveState::Fault);
  const auto frames = rig.take_frames();
  REQUIRE(frames.size() == 1);
  CHECK(frames[0] == canopen::Frame::make(0x081, {0x11, 0x86, 0x21, 0, 0, 0, 0, 0}));
  CHECK(rig.get<std::uint32_t>(co::k1003_pre_defined_error_field, 1) == 0x0000'8611);
  CHECK(std::abs(rig.get<std::int32_t>(od::k60f4_following_error_actual_value)) <= 1);  // demand aligned

  // Commands other than fault reset do nothing; a rising edge of bit 7 resets.
  CHECK((rig.controlword(0x0F) & 0x4F) == 0x08);
  CHECK((rig.controlword(0x80) & 0x4F) == 0x40);  // transition 15
  CHECK(rig.get<std::uint16_t>(od::k603f_error_code) == 0);
  rig.run_for(1ms);
  const auto reset = rig.take_frames();
  REQUIRE(reset.size() == 1);
  CHECK(reset[0] == canopen::Frame::make(0x081, {0, 0, 0, 0, 0, 0, 0, 0}));
  CHECK(rig.get<std::uint8_t>(co::k1001_error_register) == 0);
}

TEST_CASE("Fault reaction 0x605E: ramp first (Fault reaction active) or coast at once", "[402][device][fault]") {
  const auto option = static_cast<std::int16_t>(GENERATE(0, 1, 2));
  INFO("0x605E = " << option);
  DeviceRig rig(free_axis());
  rig.set(od::k605e_fault_reaction_option_code, 0, option);
  run_at_40000(rig);
  rig.device.raise_fault(0x7305, canopen::ErrorRegister::None, rig.now);  // e.g. an encoder fault
  const std::uint16_t sw = rig.statusword();
  if (option == 0) {
    CHECK((sw & 0x4F) == 0x08);
  } else {
    CHECK((sw & 0x4F) == 0x0F);
    REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x4F) == 0x08; }, 2s));  // transition 14
  }
  CHECK(rig.get<std::uint16_t>(od::k603f_error_code) == 0x7305);
  rig.run_for(1ms);
  const auto frames = rig.take_frames();
  REQUIRE(frames.size() == 1);
  CHECK(frames[0] == canopen::Frame::make(0x081, {0x05, 0x73, 0x01, 0, 0, 0, 0, 0}));
}

TEST_CASE("A limit switch outside homing: stop, bit 11, no motion further - or a fault 0x8612", "[402][device][fault]") {
  SECTION("stop and block (default)") {
    DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, 55.0));
    select_mode(rig, 3);
    rig.set(od::k60ff_target_velocity, 0, std::int32_t{40000});
    rig.enable();
    REQUIRE(rig.run_until([&] { return (rig.get<std::uint32_t>(od::k60fd_digital_inputs) & 2) != 0; }, 5s));
    REQUIRE(rig.run_until([&] { return rig.axis.demand().at_rest; }, 1s));
    CHECK((rig.statusword() & 0x0800) != 0);
    CHECK((rig.statusword() & 0x6F) == 0x27);
    const std::int32_t stopped = rig.position();
    rig.set(od::k60ff_target_velocity, 0, std::int32_t{30000});  // still toward the limit: held
    rig.run_for(200ms);
    CHECK(rig.position() == stopped);
    rig.set(od::k60ff_target_velocity, 0, std::int32_t{-30000});  // away: executed
    REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0800) == 0; }, 5s));
    CHECK(rig.position() < stopped);
    CHECK(rig.take_frames().empty());
  }
  SECTION("fault") {
    DeviceConfig config = device_test_config();
    config.limit_switch_reaction = LimitSwitchReaction::Fault;
    DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, 55.0), config);
    select_mode(rig, 3);
    rig.set(od::k60ff_target_velocity, 0, std::int32_t{40000});
    rig.enable();
    REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x4F) == 0x08; }, 5s));
    CHECK(rig.get<std::uint16_t>(od::k603f_error_code) == 0x8612);
    const auto frames = rig.take_frames();
    REQUIRE(frames.size() == 1);
    CHECK(frames[0] == canopen::Frame::make(0x081, {0x12, 0x86, 0x21, 0, 0, 0, 0, 0}));
  }
}

TEST_CASE("Profile position: set-point handshake, target reached, relative, immediate and buffered set-points",
          "[402][device][pp]") {
  DeviceRig rig(free_axis());
  select_mode(rig, 1);
  rig.set(od::k6081_profile_velocity, 0, std::uint32_t{50000});
  rig.enable();
  CHECK((rig.statusword() & 0x0400) != 0);  // at rest, no set-point yet

  rig.set(od::k607a_target_position, 0, std::int32_t{100000});
  std::uint16_t sw = rig.controlword(0x1F);
  CHECK((sw & 0x1000) != 0);  // set-point acknowledged at once
  CHECK((sw & 0x0400) == 0);  // target not reached
  sw = rig.controlword(0x0F);
  CHECK((sw & 0x1000) == 0);
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0400) != 0; }, 10s));
  CHECK(std::abs(rig.position() - 100000) <= 10);
  CHECK(std::abs(rig.get<std::int32_t>(od::k6062_position_demand_value) - 100000) <= 1);

  // Relative: +5000 from the previous target.
  rig.set(od::k607a_target_position, 0, std::int32_t{5000});
  rig.controlword(0x5F);
  rig.controlword(0x4F);
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0400) != 0; }, 10s));
  CHECK(std::abs(rig.position() - 105000) <= 10);

  SECTION("change set immediately") {
    rig.set(od::k607a_target_position, 0, std::int32_t{200000});
    rig.controlword(0x1F);
    rig.controlword(0x0F);
    rig.run_for(500ms);
    rig.set(od::k607a_target_position, 0, std::int32_t{150000});
    rig.controlword(0x3F);
    rig.controlword(0x2F);
    REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0400) != 0; }, 10s));
    CHECK(std::abs(rig.position() - 150000) <= 10);
    CHECK(rig.axis.truth().counts < 200000.0 + 1.0);  // overshoot bounded by braking
  }
  SECTION("buffered") {
    rig.set(od::k607a_target_position, 0, std::int32_t{200000});
    rig.controlword(0x1F);
    rig.controlword(0x0F);
    rig.run_for(500ms);
    rig.set(od::k607a_target_position, 0, std::int32_t{120000});
    CHECK((rig.controlword(0x1F) & 0x1000) != 0);
    CHECK((rig.controlword(0x0F) & 0x1000) != 0);  // buffered: stays acknowledged
    std::int32_t furthest = 0;
    REQUIRE(rig.run_until(
        [&] {
          furthest = std::max(furthest, rig.position());
          return (rig.statusword() & 0x1400) == 0x0400;
        },
        20s));
    CHECK(furthest >= 199990);  // the first set-point was completed
    CHECK(std::abs(rig.position() - 120000) <= 10);
  }
  SECTION("halt stops and resumes") {
    rig.set(od::k607a_target_position, 0, std::int32_t{250000});  // limit switch at 266667
    rig.controlword(0x1F);
    rig.controlword(0x0F);
    rig.run_for(500ms);
    rig.controlword(0x10F);
    REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0400) != 0; }, 2s));  // velocity 0
    CHECK(rig.position() < 240000);
    rig.controlword(0x0F);
    CHECK((rig.statusword() & 0x0400) == 0);
    REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0400) != 0; }, 10s));
    CHECK(std::abs(rig.position() - 250000) <= 10);
  }
}

TEST_CASE("Profile velocity: target reached at speed, bit 12 speed = 0, halt", "[402][device][pv]") {
  DeviceRig rig(free_axis());
  select_mode(rig, 3);
  rig.enable();
  CHECK((rig.statusword() & 0x1400) == 0x1400);  // at 0 = target 0, speed 0
  rig.set(od::k60ff_target_velocity, 0, std::int32_t{-20000});
  CHECK((rig.statusword() & 0x0400) == 0);
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0400) != 0; }, 2s));
  rig.run_for(100ms);
  CHECK((rig.statusword() & 0x1000) == 0);
  CHECK(std::abs(rig.get<std::int32_t>(od::k606c_velocity_actual_value) + 20000) <= 1000);
  // 0.2 s of ramp (v/a) and then constant speed.
  rig.controlword(0x10F);
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x1400) == 0x1400; }, 2s));
  CHECK(rig.axis.demand().at_rest);
  rig.controlword(0x0F);
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x1400) == 0x0400; }, 2s));
  rig.set(od::k60ff_target_velocity, 0, std::int32_t{0});
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x1400) == 0x1400; }, 2s));
}

TEST_CASE("Cyclic synchronous position follows a ramp of set-points", "[402][device][csp]") {
  const auto trigger = GENERATE(CspTrigger::Sync, CspTrigger::ControlCycle);
  DeviceConfig config = device_test_config();
  config.csp_trigger = trigger;
  DeviceRig rig(free_axis(), config);
  select_mode(rig, 8);
  rig.set(od::k607a_target_position, 0, rig.position());
  rig.enable();
  CHECK((rig.statusword() & 0x1000) != 0);  // follows the command value

  const std::int32_t start = rig.position();
  constexpr std::int32_t kStep = 30;  // counts per 1 ms: 30000 counts/s
  std::int32_t target = start;
  double worst = 0.0;
  for (int k = 1; k <= 1000; ++k) {
    target = start + kStep * k;
    rig.write(od::k607a_target_position, 0, target, canopen::Via::Pdo);
    if (trigger == CspTrigger::Sync) rig.device.on_sync(rig.now);
    rig.run_for(1ms);
    if (k > 10) worst = std::max(worst, std::abs(static_cast<double>(target - rig.position())));
  }
  INFO("worst lag " << worst << " counts");
  CHECK(worst <= 2.0 * kStep);  // at most two set-points behind
  CHECK(std::abs(rig.get<std::int32_t>(od::k606c_velocity_actual_value) - 30000) <= 1000);
  CHECK((rig.statusword() & 0x2000) == 0);  // no following error
  // The set-points stop: the axis stops at the last one.
  rig.run_for(50ms);
  CHECK(std::abs(rig.position() - target) <= 1);
}

TEST_CASE("Cyclic synchronous velocity follows 0x60FF at each SYNC, halts, and stops when SYNC stops",
          "[402][device][csv]") {
  const auto trigger = GENERATE(CspTrigger::Sync, CspTrigger::ControlCycle);
  DeviceConfig config = device_test_config();
  config.csp_trigger = trigger;
  DeviceRig rig(free_axis(), config);
  select_mode(rig, 9);
  CHECK(rig.get<std::int8_t>(od::k6061_modes_of_operation_display) == 9);
  rig.set(od::k60ff_target_velocity, 0, std::int32_t{0});
  rig.enable();
  CHECK((rig.statusword() & 0x1000) != 0);  // follows the command value
  const auto sync_for = [&](std::chrono::milliseconds d) {
    for (auto t = 0ms; t < d; t += 1ms) {
      if (trigger == CspTrigger::Sync) rig.device.on_sync(rig.now);
      rig.run_for(1ms);
    }
  };
  // The velocity demand changes at the next SYNC (or cycle), not before.
  rig.write(od::k60ff_target_velocity, 0, std::int32_t{25000}, canopen::Via::Pdo);
  sync_for(200ms);
  CHECK(std::abs(rig.get<std::int32_t>(od::k606c_velocity_actual_value) - 25000) <= 1000);
  const std::int32_t before = rig.position();
  sync_for(100ms);
  // 0.1 s at 25000 counts/s, within a count per cycle of quantisation.
  CHECK(std::abs(rig.position() - before - 2500) <= 100);
  // Beyond 0x607F: limited to it.
  rig.set(od::k607f_max_profile_velocity, 0, std::uint32_t{40000});
  rig.write(od::k60ff_target_velocity, 0, std::int32_t{100000}, canopen::Via::Pdo);
  sync_for(100ms);
  CHECK(rig.axis.demand().velocity == Approx(40000.0));
  rig.write(od::k60ff_target_velocity, 0, std::int32_t{-10000}, canopen::Via::Pdo);
  sync_for(300ms);
  CHECK(std::abs(rig.get<std::int32_t>(od::k606c_velocity_actual_value) + 10000) <= 1000);
  // Halt stops it (0x605D), bit 12 falls; released, the next demand resumes.
  rig.controlword(0x10F);
  sync_for(500ms);
  CHECK(rig.axis.demand().at_rest);
  CHECK((rig.statusword() & 0x1000) == 0);
  rig.controlword(0x0F);
  sync_for(200ms);
  CHECK(std::abs(rig.get<std::int32_t>(od::k606c_velocity_actual_value) + 10000) <= 1000);
  CHECK((rig.statusword() & 0x1000) != 0);
  if (trigger == CspTrigger::Sync) {
    // The master goes silent: after 3 SYNC periods without one the axis
    // quick-stops instead of running on at its last velocity.
    rig.run_for(2ms);
    CHECK_FALSE(rig.axis.demand().at_rest);
    rig.run_for(2ms);
    REQUIRE(rig.run_until([&] { return rig.axis.demand().at_rest; }, 1s));
    CHECK((rig.statusword() & 0x1000) == 0);
    CHECK(rig.device.state() == cia402::DriveState::OperationEnabled);
    // SYNC again: it follows 0x60FF again.
    sync_for(200ms);
    CHECK(std::abs(rig.get<std::int32_t>(od::k606c_velocity_actual_value) + 10000) <= 1000);
  }
  // 0 stops it at the corner acceleration.
  rig.write(od::k60ff_target_velocity, 0, std::int32_t{0}, canopen::Via::Pdo);
  sync_for(100ms);
  CHECK(rig.axis.demand().at_rest);
}

TEST_CASE("Modes the drive does not run are refused: 7 interpolated position, 10 cyclic synchronous torque",
          "[402][device][csv]") {
  DeviceRig rig(free_axis());
  CHECK(rig.write(od::k6060_modes_of_operation, 0, std::int8_t{7}) == SdoAbort::InvalidValue);
  CHECK(rig.write(od::k6060_modes_of_operation, 0, std::int8_t{10}) == SdoAbort::InvalidValue);
  CHECK(rig.write(od::k6060_modes_of_operation, 0, std::int8_t{9}) == SdoAbort::None);
}

TEST_CASE("Touch probe through the objects: index latch, status, counter, refused source",
          "[402][device][probe]") {
  DeviceRig rig(free_axis());
  CHECK(rig.write(od::k60b8_touch_probe_function, 0, std::uint16_t{0x000D}) == SdoAbort::InvalidValue);
  // TP1: enabled, continuous, source = encoder index, rising edges.
  rig.set(od::k60b8_touch_probe_function, 0, std::uint16_t{0x0017});
  CHECK((rig.get<std::uint16_t>(od::k60b9_touch_probe_status) & 0x0007) == 0x0001);
  select_mode(rig, 3);
  rig.set(od::k60ff_target_velocity, 0, std::int32_t{40000});
  rig.enable();
  rig.run_for(1500ms);  // about 3.5 index periods
  const auto status = rig.get<std::uint16_t>(od::k60b9_touch_probe_status);
  CHECK((status & 0x0003) == 0x0003);
  const auto count = rig.get<std::uint16_t>(od::k60d5_touch_probe_1_positive_edge_counter);
  CHECK(count >= 2);
  // The latched value is an index position: a multiple of P = 16000 counts
  // (index angle 0, the axis starts at 0), seen in 0x6064 units.
  const auto latched = rig.get<std::int32_t>(od::k60ba_touch_probe_1_positive_edge);
  const std::int32_t r = latched % 16000;
  CHECK(std::min(r, 16000 - r) <= 1);
  CHECK(latched > 0);
  CHECK(latched <= rig.position());
  CHECK(rig.get<std::uint32_t>(od::k60d1_touch_probe_1_positive_edge_time_stamp) > 0);
  // Disabling clears the status bits.
  rig.set(od::k60b8_touch_probe_function, 0, std::uint16_t{0});
  CHECK((rig.get<std::uint16_t>(od::k60b9_touch_probe_status) & 0x0007) == 0);
  CHECK(rig.write(od::k60d0_touch_probe_source, 1, std::int16_t{6}) == SdoAbort::InvalidValue);
  CHECK(rig.write(od::k60d0_touch_probe_source, 1, std::int16_t{1}) == SdoAbort::None);
}

TEST_CASE("RPDO writes act as one set: a mode change and a start edge in one RPDO", "[402][device][pdo]") {
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, 0.0));
  rig.set(od::k6098_homing_method, 0, std::int8_t{37});
  rig.set(od::k607c_home_offset, 0, std::int32_t{-500});
  select_mode(rig, 1);
  rig.enable();
  // RPDO1: controlword 0x1F, modes of operation 6 (in mapping order).
  REQUIRE(rig.write(od::k6040_controlword, 0, std::uint16_t{0x1F}, canopen::Via::Pdo) == SdoAbort::None);
  REQUIRE(rig.write(od::k6060_modes_of_operation, 0, std::int8_t{6}, canopen::Via::Pdo) == SdoAbort::None);
  CHECK(homing_bits(rig.statusword()) == 0x1400);  // the edge acted in mode 6
  CHECK(rig.position() == -500);

  // RPDO2: controlword with a new set-point, then the target position.
  rig.controlword(0x0F);
  select_mode(rig, 1);
  REQUIRE(rig.write(od::k6040_controlword, 0, std::uint16_t{0x1F}, canopen::Via::Pdo) == SdoAbort::None);
  REQUIRE(rig.write(od::k607a_target_position, 0, std::int32_t{20000}, canopen::Via::Pdo) == SdoAbort::None);
  rig.run_for(1ms);
  CHECK((rig.statusword() & 0x1000) != 0);
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0400) != 0; }, 10s));
  CHECK(std::abs(rig.position() - 20000) <= 10);
}

TEST_CASE("Software position limits 0x607D are enforced only once homed", "[402][device][pp]") {
  DeviceRig rig(free_axis());
  rig.set(od::k607d_software_position_limit, 1, std::int32_t{-10000});
  rig.set(od::k607d_software_position_limit, 2, std::int32_t{10000});
  select_mode(rig, 1);
  rig.enable();
  rig.set(od::k607a_target_position, 0, std::int32_t{20000});
  rig.controlword(0x1F);
  rig.controlword(0x0F);
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0400) != 0; }, 10s));
  CHECK(std::abs(rig.position() - 20000) <= 10);  // not homed: not enforced

  // Home on the current position (method 37, home offset 0), back to pp.
  select_mode(rig, 6);
  rig.set(od::k6098_homing_method, 0, std::int8_t{37});
  CHECK(homing_bits(rig.controlword(0x1F)) == 0x1400);
  rig.controlword(0x0F);
  CHECK(rig.position() == 0);
  select_mode(rig, 1);
  rig.set(od::k607a_target_position, 0, std::int32_t{25000});
  CHECK((rig.controlword(0x1F) & 0x0800) != 0);  // internal limit active: target clamped
  rig.controlword(0x0F);
  REQUIRE(rig.run_until([&] { return (rig.statusword() & 0x0400) != 0; }, 10s));
  CHECK(std::abs(rig.position() - 10000) <= 10);
}

TEST_CASE("Through the SDO server: bring-up by expedited SDO, statusword uploads, a homing method abort",
          "[402][device][sdo]") {
  DeviceRig rig(free_axis());
  canopen::SdoServer server(rig.od, kNode, test_support::null_logger());
  canopen::FrameQueue out;
  const auto request = [&](std::initializer_list<std::uint8_t> bytes) {
    out.frames.clear();
    server.on_frame(canopen::Frame::make(0x600 + kNode, bytes), rig.now, out);
    REQUIRE(out.frames.size() == 1);
    return out.frames[0];
  };
  const auto download_u16 = [&](std::uint16_t index, std::uint16_t value) {
    const auto r = request({0x2B, static_cast<std::uint8_t>(index), static_cast<std::uint8_t>(index >> 8), 0,
                            static_cast<std::uint8_t>(value), static_cast<std::uint8_t>(value >> 8), 0, 0});
    CHECK(r == canopen::Frame::make(0x580 + kNode, {0x60, static_cast<std::uint8_t>(index),
                                                    static_cast<std::uint8_t>(index >> 8), 0, 0, 0, 0, 0}));
  };
  const auto statusword = [&] {
    const auto r = request({0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0});
    CHECK(r.data[0] == 0x4B);
    return static_cast<std::uint16_t>(r.data[4] | r.data[5] << 8);
  };
  CHECK(statusword() == kSwitchOnDisabled);
  download_u16(0x6040, 0x06);
  CHECK(statusword() == kReadyToSwitchOn);
  download_u16(0x6040, 0x07);
  CHECK(statusword() == kSwitchedOn);
  download_u16(0x6040, 0x0F);
  CHECK(statusword() == kOperationEnabled);
  // 0x6098 = 15 (reserved): abort 0x06090030.
  CHECK(request({0x2F, 0x98, 0x60, 0x00, 15, 0, 0, 0}) ==
        canopen::Frame::make(0x580 + kNode, {0x80, 0x98, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06}));
}

TEST_CASE("Event-driven cycles: a drive standing still sleeps, an input wakes it on the cycle grid",
          "[402][device][event-driven]") {
  DeviceRig rig(free_axis());
  const canopen::Duration period = rig.device.firmware().cycle_period();
  select_mode(rig, 3);
  rig.enable();
  // Two cycles at rest (the second finds the count unchanged: 0x606C = 0), then nothing to do.
  rig.run_for(2 * period);
  REQUIRE(rig.device.asleep());
  CHECK_FALSE(rig.device.next_deadline().has_value());
  const canopen::TimePoint grid = rig.axis.now();  // the last cycle run

  // 10.3 cycles later a target velocity: the drive wakes, and its next cycle
  // is on the grid, as if every cycle had run.
  rig.now = grid + 10 * period + period * 3 / 10;
  rig.set(od::k60ff_target_velocity, 0, std::int32_t{20000});
  CHECK_FALSE(rig.device.asleep());
  REQUIRE(rig.device.next_deadline());
  CHECK(*rig.device.next_deadline() == grid + 11 * period);
  rig.run_for(period);
  CHECK(rig.axis.now() == grid + 11 * period);
  CHECK(rig.axis.demand().velocity > 0.0);

  // Moving, it never sleeps; stopped and settled, it sleeps again.
  rig.run_for(50ms);
  CHECK_FALSE(rig.device.asleep());
  CHECK(rig.get<std::int32_t>(od::k606c_velocity_actual_value) > 0);
  rig.set(od::k60ff_target_velocity, 0, std::int32_t{0});
  REQUIRE(rig.run_until([&] { return rig.device.asleep(); }, 2s));
  CHECK(rig.axis.demand().at_rest);
  CHECK(rig.get<std::int32_t>(od::k606c_velocity_actual_value) == 0);
}

TEST_CASE("Event-driven cycles off: every cycle runs, also standing still", "[402][device][event-driven]") {
  DeviceConfig config = device_test_config();
  config.event_driven = false;
  DeviceRig rig(free_axis(), config);
  rig.enable();
  rig.run_for(100 * rig.device.firmware().cycle_period());
  CHECK_FALSE(rig.device.asleep());
  REQUIRE(rig.device.next_deadline());
  CHECK(*rig.device.next_deadline() == rig.now + rig.device.firmware().cycle_period());
}
