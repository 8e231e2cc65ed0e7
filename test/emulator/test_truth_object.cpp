// 0x4000 "Simulation only: axis truth" of the CiA 402 device (cia402/objects.hpp,
// emulator/homing_truth.hpp): the true angle, and after a homing the homing
// error against the home a perfect homing would have found, read through the
// object dictionary as a master would.

#include <cmath>
#include <cstdint>

#include <catch2/catch.hpp>

#include "device_fixture.hpp"
#include "emulator/homing_method.hpp"

using namespace emulator;
using namespace test_emulator;
using namespace std::chrono_literals;
namespace od = cia402::od;
using canopen::SdoAbort;

namespace {

constexpr std::int32_t kHomeOffset = 12345;
constexpr std::uint8_t kHomedValid = 1U << 0U;
constexpr std::uint8_t kEdgeValid = 1U << 1U;
constexpr std::uint8_t kIndexValid = 1U << 2U;

HomeSwitchGeometry geometry_for(std::int8_t method) {
  const HomingMethodInfo m = *homing_method_info(method);
  return m.family == HomingFamily::HalfRangeSwitch || m.family == HomingFamily::CamSwitch
             ? m.geometry
             : HomeSwitchGeometry::Cam;
}

double truth(DeviceRig& rig, std::uint8_t sub) { return rig.get<double>(od::k4000_truth, sub); }

/// Mode 6, the method and 0x607C, Operation enabled, the start edge, and
/// control cycles until the procedure has ended at rest.
void home(DeviceRig& rig, std::int8_t method) {
  rig.set(od::k6060_modes_of_operation, 0, std::int8_t{6});
  rig.set(od::k6098_homing_method, 0, method);
  rig.set(od::k607c_home_offset, 0, kHomeOffset);
  rig.enable();
  rig.controlword(0x1F);
  REQUIRE(rig.run_until(
      [&] {
        const std::uint16_t bits = homing_bits(rig.statusword());
        return bits == 0x1400 || bits == 0x2400;
      },
      120s));
  REQUIRE(homing_bits(rig.statusword()) == 0x1400);  // completed
}

}  // namespace

TEST_CASE("0x4000 truth: sub 1 and 2 are the axis's truth at every read, before any homing subs 3-6 read 0",
          "[402][device][truth]") {
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, -7.3));
  CHECK(truth(rig, od::k4000_sub1_true_output_angle) == rig.axis.truth().output_position_rad);
  CHECK(truth(rig, od::k4000_sub1_true_output_angle) == Approx(degrees_to_rad(-7.3)));
  CHECK(truth(rig, od::k4000_sub2_true_encoder_position) == rig.axis.truth().counts);
  CHECK(rig.get<std::uint8_t>(od::k4000_truth, od::k4000_sub7_truth_valid) == 0);
  for (std::uint8_t sub = 3; sub <= 6; ++sub) CHECK(truth(rig, sub) == 0.0);

  // Moving (profile velocity), the truth follows: floor(sub 2) is the raw count.
  rig.set(od::k6060_modes_of_operation, 0, std::int8_t{3});
  rig.enable();
  rig.set(od::k60ff_target_velocity, 0, std::int32_t{10000});
  rig.run_for(300ms);
  CHECK(truth(rig, od::k4000_sub1_true_output_angle) == rig.axis.truth().output_position_rad);
  CHECK(truth(rig, od::k4000_sub1_true_output_angle) > degrees_to_rad(-7.3));
  CHECK(std::floor(truth(rig, od::k4000_sub2_true_encoder_position)) ==
        static_cast<double>(rig.get<std::int32_t>(od::k6063_position_actual_internal_value)));

  // Read-only, in the dictionary's own words.
  CHECK(rig.write(od::k4000_truth, od::k4000_sub1_true_output_angle, 1.0) == SdoAbort::ReadOnly);
  CHECK(rig.od.at(od::k4000_truth, od::k4000_sub1_true_output_angle).name().starts_with("Simulation only: "));
  CHECK(rig.od.at(od::k4000_truth, od::k4000_sub4_homing_error).pdo_mappable());
  CHECK(rig.od.at(od::k4000_truth, od::k4000_sub4_homing_error).type() == canopen::DataType::Real64);
}

TEST_CASE("0x4000 truth after homing, per method family: sub 4 = 0x6064 - sub 3, index homing within a count, "
          "switch homing off by the switch's repeatability",
          "[402][device][truth][homing]") {
  struct Case {
    std::int8_t method;
    double start_deg;
    HomeInputWiring wiring = HomeInputWiring::SwitchOnly;
  };
  // Both final directions of every family: 1 / 2 (limit + index), 3 / 5 (half-range + index), 7 / 8 (cam +
  // index), 33 / 34 (index only), 17, 19 / 21, 24 (switch only), 19 / 21 on the AND-gated input, 35, 37.
  const Case c = GENERATE(Case{1, 0.0}, Case{2, 0.0}, Case{3, -30.0}, Case{3, 45.0}, Case{5, 45.0}, Case{7, 0.0},
                          Case{8, 0.0}, Case{8, 40.0}, Case{33, 1.0}, Case{34, 1.0}, Case{17, 0.0}, Case{19, -30.0},
                          Case{21, 45.0}, Case{24, 40.0}, Case{19, -30.0, HomeInputWiring::SwitchAndIndex},
                          Case{21, 45.0, HomeInputWiring::SwitchAndIndex}, Case{35, 5.3}, Case{37, 5.3});
  const std::uint64_t seed = GENERATE(1U, 5U);
  INFO("method " << int{c.method} << " from " << c.start_deg << " deg, wiring " << to_string(c.wiring) << ", seed "
                 << seed);
  AxisConfig axis = homing_axis_config(geometry_for(c.method), c.start_deg, seed);
  axis.home_input = c.wiring;
  DeviceRig rig(axis);
  home(rig, c.method);
  const HomingMethodInfo m = *homing_method_info(c.method);

  const std::uint8_t valid = rig.get<std::uint8_t>(od::k4000_truth, od::k4000_sub7_truth_valid);
  REQUIRE((valid & kHomedValid) != 0);
  const double p = static_cast<double>(rig.position());
  const double sub3 = truth(rig, od::k4000_sub3_true_position);
  const double sub4 = truth(rig, od::k4000_sub4_homing_error);
  INFO("0x6064 " << p << ", sub 3 " << sub3 << ", sub 4 " << sub4);
  CHECK(sub4 == p - sub3);
  CHECK(truth(rig, od::k4000_sub1_true_output_angle) == rig.axis.truth().output_position_rad);
  CHECK(truth(rig, od::k4000_sub2_true_encoder_position) == rig.axis.truth().counts);

  const bool gated = c.wiring == HomeInputWiring::SwitchAndIndex;
  if (m.uses_index || gated || m.family == HomingFamily::CurrentPosition) {
    // Nothing but the encoder's quantisation: believed - true = floor(x) - x.
    CHECK(sub4 <= 0.0);
    CHECK(sub4 > -1.0);
  }
  if (m.family == HomingFamily::CurrentPosition) {
    CHECK(valid == kHomedValid);
    return;
  }
  if (m.family == HomingFamily::IndexOnly) {
    CHECK(valid == (kHomedValid | kIndexValid));
    CHECK(truth(rig, od::k4000_sub6_true_index_position) - kHomeOffset == (m.final_direction > 0 ? 0.0 : 1.0));
    return;
  }
  REQUIRE((valid & kEdgeValid) != 0);
  const double sub5 = truth(rig, od::k4000_sub5_true_switch_edge);
  const SwitchConfig& sw = m.signal == HomingSignal::NegativeLimit   ? axis.negative_limit.sw
                           : m.signal == HomingSignal::PositiveLimit ? axis.positive_limit.sw
                                                                     : axis.home.sw;
  const double sw_band = axis.travel_to_rad(sw.characteristics.repeatability_m) * axis.counts_per_output_rad();
  if (m.uses_index) {
    REQUIRE(valid == (kHomedValid | kEdgeValid | kIndexValid));
    const double sub6 = truth(rig, od::k4000_sub6_true_index_position);
    // The latched index pulse is where the home reads 0x607C: moving + its
    // lower end is the home count's boundary, moving - its upper end one above.
    CHECK(sub6 - kHomeOffset == (m.final_direction > 0 ? 0.0 : 1.0));
    // Edge to index, truly, as the drive measured it in 0x2000:1.
    const auto d = rig.get<std::int32_t>(od::k2000_home_switch_distance, od::k2000_sub1_edge_to_index_distance);
    CHECK(std::abs((sub6 - sub5) * m.final_direction - d) <= 1.0);
  } else if (!gated) {
    REQUIRE(valid == (kHomedValid | kEdgeValid));
    // Homed on the switch alone: the switch's error this time is the homing
    // error (believed - true = nominal - actual edge), quantised.
    CHECK(std::abs(sub4 + (sub5 - kHomeOffset)) < 1.0);
    CHECK(std::abs(sub4) <= sw_band + 1.0);
    CHECK(std::abs(sub4) > 1.0);  // a repeatability error of several counts, not the index's quantisation
  } else {
    // AND gate: the edge that ended the gated input is an index edge, on a count boundary.
    CHECK(sub5 == std::round(sub5));
    CHECK(std::abs(sub5 - kHomeOffset) <= 1.0);
  }
}

TEST_CASE("0x4000 truth: a count jump after homing shows in sub 4, a new homing start hides subs 3-6 until it ends",
          "[402][device][truth]") {
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Negative, 45.0));
  home(rig, 5);
  const double before = truth(rig, od::k4000_sub4_homing_error);
  // A whole index period: the encoder's index check cannot see it (Axis::encoder_error).
  constexpr std::int64_t kJump = 16000;
  rig.axis.inject_count_jump(kJump);
  rig.run_for(2ms);
  CHECK(truth(rig, od::k4000_sub4_homing_error) == Approx(before + kJump));

  rig.controlword(0x0F);
  rig.set(od::k6098_homing_method, 0, std::int8_t{34});
  rig.controlword(0x1F);
  CHECK(rig.get<std::uint8_t>(od::k4000_truth, od::k4000_sub7_truth_valid) == 0);
  CHECK(truth(rig, od::k4000_sub4_homing_error) == 0.0);
  REQUIRE(rig.run_until([&] { return homing_bits(rig.statusword()) == 0x1400; }, 60s));
  // The jump happened before this homing: the new home absorbs it.
  CHECK(rig.get<std::uint8_t>(od::k4000_truth, od::k4000_sub7_truth_valid) == (kHomedValid | kIndexValid));
  CHECK(truth(rig, od::k4000_sub4_homing_error) <= 0.0);
  CHECK(truth(rig, od::k4000_sub4_homing_error) > -1.0);
}

TEST_CASE("0x4000 truth: DeviceConfig::truth_objects = false leaves the object out (0x06020000)",
          "[402][device][truth]") {
  DeviceConfig config = device_test_config();
  config.truth_objects = false;
  DeviceRig rig(homing_axis_config(HomeSwitchGeometry::Cam, 0.0), config);
  canopen::Entry* entry = nullptr;
  CHECK(rig.od.lookup(od::k4000_truth, od::k4000_sub1_true_output_angle, entry) == SdoAbort::ObjectDoesNotExist);
  CHECK_FALSE(rig.od.contains(od::k4000_truth));
  // The drive works as before.
  rig.set(od::k6060_modes_of_operation, 0, std::int8_t{6});
  rig.set(od::k6098_homing_method, 0, std::int8_t{37});
  rig.enable();
  CHECK(homing_bits(rig.controlword(0x1F)) == 0x1400);
}
