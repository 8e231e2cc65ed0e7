// The emulator's part of the robot configuration: the physics sub-tables of
// each [[axis]] (emulator/physics_config.hpp) and the paper's robot.toml.

#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <string>

#include "config/config_table.hpp"
#include "emulator/physics_config.hpp"
#include "support/config_error_of.hpp"

using namespace emulator;

namespace {

constexpr double kRad = std::numbers::pi / 180.0;

RobotSetup parse(std::string_view text) {
  return parse_robot_setup(config::parse_config_string(text, "robot.toml"), "robot.toml");
}

// The message of the configuration error that parsing `text` throws.
std::string error_of(std::string_view text) {
  return test_support::config_error_of([text] { parse(text); });
}

// Micro switch: 400 um of hysteresis at a 50 mm lever, in output degrees.
const double kMicroHysteresisDeg = 400e-6 / 0.05 / kRad;

}  // namespace

TEST_CASE("physics config: every key of every physics table is read", "[config]") {
  const RobotSetup robot = parse(R"(
[[axis]]
node = 7
encoder_lines = 1000
gear_ratio = 50
travel_min_deg = -100
travel_max_deg = 120
[axis.homing]
method = 11
home_offset = 250
index_margin = 0.2
[axis.encoder_model]
index = true
index_angle_deg = 90
index_width_counts = 2.5
[axis.mechanics]
initial_position_deg = -42.5
lever_radius_mm = 80
[axis.home_switch]
present = true
type = "optical"
geometry = "cam"
lower_deg = -3
upper_deg = 4.5
hysteresis_um = 35
repeatability_um = 15
normally_closed = true
input_inverted = true
wiring = "switch_and_index"
[axis.limits.negative]
present = true
position_deg = -90
type = "inductive_proximity"
hysteresis_um = 120
repeatability_um = 60
normally_closed = true
input_inverted = false
[axis.limits.positive]
present = false
position_deg = 110
type = "optical"
[axis.firmware]
cycle_period_us = 500
attained_reporting = "at_latch"
home_offset_convention = "home_reads_negated_offset"
index_search_distance_counts = 9000
switch_search_travel_counts = 123456
index_margin_counts = 700
error_deceleration = 250000
supported_homing_methods = [11, 12, 35, 37]
following_error_window_counts = 5000
following_error_time_out_ms = 20
position_window_counts = 4
max_profile_velocity = 900000
profile_velocity = 30000
profile_acceleration = 60000
profile_deceleration = 70000
quick_stop_deceleration = 500000
coast_deceleration = 123000.5
limit_switch_reaction = "fault"
csp_trigger = "control_cycle"
tpdo3 = "touch_probe_1"
)");
  REQUIRE(robot.drives.size() == 1);
  const DriveSetup& d = robot.drives[0];
  const AxisConfig& a = d.axis;
  CHECK(d.settings.node == 7);
  CHECK(validate(a).empty());

  // Shared keys.
  CHECK(a.encoder.lines_per_revolution == 1000);
  CHECK(a.gear_ratio == 50.0);
  CHECK(a.hard_stop_negative_rad == Approx(-100.0 * kRad));
  CHECK(a.hard_stop_positive_rad == Approx(120.0 * kRad));

  // [axis.encoder_model], [axis.mechanics]
  CHECK(a.encoder.index_present);
  CHECK(a.encoder.index_angle_rad == Approx(90.0 * kRad));
  CHECK(a.encoder.index_width_counts == 2.5);
  CHECK(a.initial_position_rad == Approx(-42.5 * kRad));
  CHECK(a.lever_radius_m == Approx(0.08));

  // [axis.home_switch]
  CHECK(a.home.present);
  CHECK(a.home.sw.type == SwitchType::Optical);
  CHECK(a.home.geometry == HomeSwitchGeometry::Cam);
  CHECK(a.home.lower_rad == Approx(-3.0 * kRad));
  CHECK(a.home.upper_rad == Approx(4.5 * kRad));
  CHECK(a.home.sw.characteristics.hysteresis_m == Approx(35e-6));
  CHECK(a.home.sw.characteristics.repeatability_m == Approx(15e-6));
  CHECK(a.home.sw.normally_closed);
  CHECK(a.home.sw.input_inverted);
  CHECK(a.home_input == HomeInputWiring::SwitchAndIndex);

  // [axis.limits.*]
  CHECK(a.negative_limit.present);
  CHECK(a.negative_limit.position_rad == Approx(-90.0 * kRad));
  CHECK(a.negative_limit.sw.type == SwitchType::InductiveProximity);
  CHECK(a.negative_limit.sw.characteristics.hysteresis_m == Approx(120e-6));
  CHECK(a.negative_limit.sw.characteristics.repeatability_m == Approx(60e-6));
  CHECK(a.negative_limit.sw.normally_closed);
  CHECK_FALSE(a.negative_limit.sw.input_inverted);
  CHECK_FALSE(a.positive_limit.present);
  CHECK(a.positive_limit.position_rad == Approx(110.0 * kRad));
  // An optical switch without its own imperfections gets the paper's optical ones.
  CHECK(a.positive_limit.sw.characteristics.repeatability_m == Approx(20e-6));

  // [axis.firmware] and what comes from the shared keys.
  const DeviceConfig& c = d.device;
  const HomingConfig& h = c.firmware.homing;
  CHECK(c.node_id == 7);
  CHECK(c.identity.serial_number == 7);
  CHECK(c.firmware.cycle_period == std::chrono::microseconds(500));
  CHECK(h.index_period == 4000);  // 1000 lines x4
  CHECK(h.attained_reporting == AttainedReporting::AtLatch);
  CHECK(h.offset_convention == HomeOffsetConvention::HomeReadsNegatedOffset);
  CHECK(h.index_search_distance == 9000);
  CHECK(h.switch_search_travel == 123456);
  CHECK(h.index_margin == 700);
  CHECK(h.error_deceleration == 250000.0);
  CHECK(h.supported_methods == std::vector<std::int8_t>{11, 12, 35, 37});
  CHECK(c.following_error_window == 5000);
  CHECK(a.following_error_window_counts == 5000.0);  // one window for axis and device
  CHECK(c.following_error_time_out_ms == 20);
  CHECK(c.position_window == 4);
  CHECK(c.max_profile_velocity == 900000);
  CHECK(c.profile_velocity == 30000);
  CHECK(c.profile_acceleration == 60000);
  CHECK(c.profile_deceleration == 70000);
  CHECK(c.quick_stop_deceleration == 500000);
  CHECK(c.coast_deceleration == 123000.5);
  CHECK(c.limit_switch_reaction == LimitSwitchReaction::Fault);
  CHECK(c.csp_trigger == CspTrigger::ControlCycle);
  CHECK(c.pdo.tpdo3 == Tpdo3Content::TouchProbe1);
  // The drive's stored homing parameters are the [axis.homing] ones.
  CHECK(c.homing_method == 11);
  CHECK(c.home_offset == 250);
  CHECK(c.homing_switch_speed == d.settings.homing.switch_search_speed);
}

TEST_CASE("physics config: defaults follow the axis's homing method, encoder and switch", "[config]") {
  const RobotSetup robot = parse(R"(
[[axis]]
node = 1
[[axis]]
node = 2
[axis.homing]
method = 5
[[axis]]
node = 3
[axis.homing]
method = 10
[axis.home_switch]
type = "optical"
[[axis]]
node = 4
travel_min_deg = -20
travel_max_deg = 20
[axis.homing]
method = 17
)");
  REQUIRE(robot.drives.size() == 4);
  const AxisConfig& positive = robot.drives[0].axis;  // method 3 (the default)
  const AxisConfig& negative = robot.drives[1].axis;  // method 5
  const AxisConfig& cam = robot.drives[2].axis;       // method 10, optical
  const AxisConfig& limit_only = robot.drives[3].axis;  // method 17, short travel

  // The paper's encoder, gear and micro switch.
  CHECK(positive.encoder.counts_per_revolution() == 16000);
  CHECK(positive.gear_ratio == 100.0);
  CHECK(positive.home.sw.type == SwitchType::MicroSwitch);
  CHECK(positive.home.sw.characteristics.hysteresis_m == Approx(400e-6));
  CHECK(positive.home_input == HomeInputWiring::SwitchOnly);
  CHECK(positive.initial_position_rad == 0.0);
  CHECK(robot.drives[0].device.firmware.homing.index_period == 16000);
  CHECK(robot.drives[0].device.firmware.homing.index_margin == 1600);  // 0.1 of an index period
  CHECK(robot.drives[0].device.firmware.homing.attained_reporting == AttainedReporting::AtStandstill);

  // The geometry the method family assumes; the switch releases mid-way between
  // two index pulses (index every 3.6 deg, at 0).
  CHECK(positive.home.geometry == HomeSwitchGeometry::Positive);
  CHECK(positive.home.edge_rad / kRad == Approx(1.8 + kMicroHysteresisDeg));
  CHECK(negative.home.geometry == HomeSwitchGeometry::Negative);
  CHECK(negative.home.edge_rad / kRad == Approx(-1.8 - kMicroHysteresisDeg));
  CHECK(cam.home.geometry == HomeSwitchGeometry::Cam);
  const double optical_hysteresis_deg = 30e-6 / 0.05 / kRad;
  CHECK(cam.home.lower_rad / kRad == Approx(-1.8 - optical_hysteresis_deg));
  CHECK(cam.home.upper_rad / kRad == Approx(1.8 + optical_hysteresis_deg));
  CHECK(limit_only.home.geometry == HomeSwitchGeometry::Positive);  // no family: positive

  // Limit switches 5 deg inside the hard stops, or an eighth of a short travel.
  CHECK(positive.negative_limit.position_rad / kRad == Approx(-170.0));
  CHECK(positive.positive_limit.position_rad / kRad == Approx(170.0));
  CHECK(limit_only.negative_limit.position_rad / kRad == Approx(-15.0));
  CHECK(limit_only.positive_limit.position_rad / kRad == Approx(15.0));

  // A node the file does not list gets what an [[axis]] with only its node gives.
  const DriveSetup extra = default_drive_setup(9);
  CHECK(extra.settings.node == 9);
  CHECK(extra.settings.name == "axis9");
  CHECK(extra.device.node_id == 9);
  CHECK(extra.axis.home.edge_rad == Approx(positive.home.edge_rad));
  CHECK(robot.drive_for(2) == &robot.drives[1]);
  CHECK(robot.drive_for(9) == nullptr);
}

TEST_CASE("physics config: errors name the file, line, key and the allowed range", "[config]") {
  const std::string axis = "[[axis]]\nnode = 1\n";  // lines 1-2

  // Ranges.
  CHECK(error_of(axis + "[axis.encoder_model]\nindex_angle_deg = 360\n")
            .find("robot.toml:4: axis[0].encoder_model.index_angle_deg: 360 is one turn too far; allowed: 0 to "
                  "below 360") == 0);
  CHECK(error_of(axis + "[axis.encoder_model]\nindex_width_counts = 0\n")
            .find("robot.toml:4: axis[0].encoder_model.index_width_counts: 0 is out of range; allowed: more than 0, "
                  "less than 16000") == 0);
  CHECK(error_of(axis + "[axis.mechanics]\ninitial_position_deg = 200\n")
            .find("robot.toml:4: axis[0].mechanics.initial_position_deg: 200 is out of range; allowed: -175 to "
                  "175") == 0);
  CHECK(error_of(axis + "[axis.mechanics]\nlever_radius_mm = 0\n")
            .find("robot.toml:4: axis[0].mechanics.lever_radius_mm: 0 is out of range; allowed: 0.1 to 10000") == 0);
  CHECK(error_of(axis + "[axis.home_switch]\nhysteresis_um = -1\n")
            .find("robot.toml:4: axis[0].home_switch.hysteresis_um: -1 is out of range; allowed: 0 to 10000") == 0);
  CHECK(error_of(axis + "[axis.home_switch]\nedge_deg = 171\n")
            .find("robot.toml:4: axis[0].home_switch.edge_deg: 171 deg is out of range; allowed: between the limit "
                  "switches / travel ends, more than -170 and less than 170 deg") == 0);
  CHECK(error_of(axis + "[axis.limits.negative]\nposition_deg = -180\n")
            .find("robot.toml:4: axis[0].limits.negative.position_deg: -180 is out of range") == 0);
  CHECK(error_of(axis + "[axis.firmware]\ncycle_period_us = 10\n")
            .find("robot.toml:4: axis[0].firmware.cycle_period_us: 10 is out of range; allowed: 50 to 100000") == 0);
  CHECK(error_of(axis + "[axis.firmware]\nindex_margin_counts = 9000\n")
            .find("allowed: 0 to 8000") != std::string::npos);
  CHECK(error_of(axis + "[axis.firmware]\nfollowing_error_window_counts = 0\n")
            .find("robot.toml:4: axis[0].firmware.following_error_window_counts: 0 is out of range") == 0);

  // Choices and types.
  CHECK(error_of(axis + "[axis.home_switch]\ntype = \"reed\"\n")
            .find("robot.toml:4: axis[0].home_switch.type: \"reed\" is not allowed; allowed: micro_switch, "
                  "inductive_proximity, optical") == 0);
  CHECK(error_of(axis + "[axis.home_switch]\ngeometry = \"round\"\n").find("allowed: positive, negative, cam") !=
        std::string::npos);
  CHECK(error_of(axis + "[axis.home_switch]\nwiring = \"or\"\n").find("allowed: switch, switch_and_index") !=
        std::string::npos);
  CHECK(error_of(axis + "[axis.firmware]\nlimit_switch_reaction = \"ignore\"\n")
            .find("allowed: stop_and_block, fault") != std::string::npos);
  CHECK(error_of(axis + "[axis.encoder_model]\nindex = 1\n")
            .find("robot.toml:4: axis[0].encoder_model.index: must be true or false") == 0);

  // Keys that do not fit the rest of the axis.
  CHECK(error_of(axis + "[axis.home_switch]\ngeometry = \"positive\"\nlower_deg = -3\n")
            .find("robot.toml:5: axis[0].home_switch.lower_deg: applies to a cam home switch only; this one's "
                  "geometry is \"positive\"") == 0);
  CHECK(error_of(axis + "[axis.home_switch]\ngeometry = \"cam\"\nedge_deg = 1\n")
            .find("robot.toml:5: axis[0].home_switch.edge_deg: applies to a positive or negative home switch only") ==
        0);
  CHECK(error_of(axis + "[axis.home_switch]\ngeometry = \"cam\"\nlower_deg = 5\nupper_deg = 4\n")
            .find("robot.toml:6: axis[0].home_switch.upper_deg: the cam's upper edge U must lie above its lower "
                  "edge L (5 deg)") == 0);
  CHECK(error_of(axis + "[axis.limits.negative]\nposition_deg = 10\n[axis.limits.positive]\nposition_deg = 5\n")
            .find("robot.toml:6: axis[0].limits.positive.position_deg: the positive limit switch must lie above "
                  "the negative one (10 deg)") == 0);
  CHECK(error_of(axis + "[axis.encoder_model]\nindex = false\n[axis.home_switch]\nwiring = \"switch_and_index\"\n")
            .find("robot.toml:6: axis[0].home_switch.wiring: \"switch_and_index\" needs the encoder's index pulse") ==
        0);
  CHECK(error_of(axis + "[axis.firmware]\nsupported_homing_methods = [3, 15]\n")
            .find("robot.toml:4: axis[0].firmware.supported_homing_methods: 15 is not a CiA 402 homing method") == 0);
  CHECK(error_of(axis + "[axis.firmware]\nsupported_homing_methods = [3, 3]\n").find("listed twice") !=
        std::string::npos);
  CHECK(error_of(axis + "[axis.firmware]\nsupported_homing_methods = 3\n").find("must be a non-empty array") !=
        std::string::npos);

  // Unknown keys, in every table, on their own line.
  CHECK(error_of(axis + "[axis.encoder_model]\nlines = 4000\n")
            .find("robot.toml:4: axis[0].encoder_model.lines: unknown key") == 0);
  CHECK(error_of(axis + "[axis.mechanics]\nbacklash_deg = 0.1\n")
            .find("robot.toml:4: axis[0].mechanics.backlash_deg: unknown key") == 0);
  CHECK(error_of(axis + "[axis.home_switch]\nedge = 1\n").find("robot.toml:4: axis[0].home_switch.edge: unknown key") ==
        0);
  CHECK(error_of(axis + "[axis.limits]\nboth = true\n").find("robot.toml:4: axis[0].limits.both: unknown key") == 0);
  CHECK(error_of(axis + "[axis.limits.positive]\nedge_deg = 1\n")
            .find("robot.toml:4: axis[0].limits.positive.edge_deg: unknown key") == 0);
  CHECK(error_of(axis + "[axis.firmware]\ncycle_us = 1\n").find("robot.toml:4: axis[0].firmware.cycle_us: unknown key") ==
        0);
  // The second axis's error names the second axis.
  CHECK(error_of(axis + "[[axis]]\nnode = 2\n[axis.mechanics]\nlever_radius_mm = -5\n")
            .find("robot.toml:6: axis[1].mechanics.lever_radius_mm") == 0);
}

TEST_CASE("physics config: examples/robot.toml is the paper's robot, each axis off its switch", "[config]") {
  const RobotSetup robot = load_robot_setup(DS402_EXAMPLE_ROBOT_TOML);
  REQUIRE(robot.drives.size() == 5);
  for (std::size_t i = 0; i < robot.drives.size(); ++i) {
    const DriveSetup& d = robot.drives[i];
    INFO("axis " << d.settings.name);
    const AxisConfig& a = d.axis;
    CHECK(d.settings.node == i + 1);
    CHECK(validate(a).empty());
    CHECK(a.encoder.counts_per_revolution() == 16000);
    CHECK(a.gear_ratio == 100.0);
    CHECK(a.home.sw.type == SwitchType::MicroSwitch);
    const int method = d.settings.homing.method;
    CHECK((method == 3 || method == 5));  // the paper's motion: fast in, stop, slowly out, index
    REQUIRE(geometry_of_method(method).has_value());
    CHECK(a.home.geometry == *geometry_of_method(method));

    // Powered on off the switch, on the side the method's first search starts from.
    const double hysteresis_rad = a.travel_to_rad(a.home.sw.characteristics.hysteresis_m);
    if (a.home.geometry == HomeSwitchGeometry::Positive) {
      CHECK(a.initial_position_rad < a.home.edge_rad - hysteresis_rad);
    } else {
      CHECK(a.initial_position_rad > a.home.edge_rad + hysteresis_rad);
    }
    // The switch releases mid-way between two index pulses (3.6 deg apart, at 0).
    const double release_deg =
        (a.home.edge_rad + (a.home.geometry == HomeSwitchGeometry::Positive ? -hysteresis_rad : hysteresis_rad)) /
        kRad;
    CHECK(std::abs(release_deg) == Approx(1.8).margin(0.01));
  }
  CHECK(robot.settings.bus_uri.empty());
}
