#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

#include "cia402/robot_config_reader.hpp"
#include "config/config_table.hpp"
#include "support/config_error_of.hpp"


namespace {

cia402::RobotSettings parse(std::string_view text) {
  return cia402::parse_robot_settings(config::parse_config_string(text, "robot.toml"), "robot.toml");
}

// The message of the configuration error that parsing `text` throws.
std::string error_of(std::string_view text) {
  return test_support::config_error_of([text] { parse(text); });
}

}  // namespace

TEST_CASE("robot config: axes, homing parameters and units", "[config]") {
  auto robot = parse(R"(
[bus]
uri = "ipc:ds402"

[kinematics]      # read by the kinematics library, skipped here
a = 1

[[axis]]
node = 1
[axis.homing]
method = 5
speed_switch = 40000
home_offset = -100
[axis.home_switch]  # physics: read into AxisSettings::physics (cia402/axis_physics.hpp)
edge_deg = -3.0
[axis.firmware]     # checked here, acted on by the emulator only
cycle_period_us = 500

[[axis]]
node = 2
name = "shoulder"
gear_ratio = 50
)");
  REQUIRE(robot.axes.size() == 2);
  CHECK(robot.bus_uri == "ipc:ds402");
  CHECK(robot.axes[0].name == "x");  // default names follow GetAbsolutePosition's x, y, z, a, b
  CHECK(robot.axes[0].homing.method == 5);
  CHECK(robot.axes[0].homing.switch_search_speed == 40000);
  CHECK(robot.axes[0].homing.home_offset == -100);
  CHECK(robot.axes[0].physics.home_switch.geometry == cia402::HomeSwitchGeometry::Negative);  // method 5's
  CHECK(robot.axes[0].physics.home_switch.edge_deg == -3.0);
  CHECK_FALSE(robot.axes[1].homing.home_offset);  // absent: the method's nominal home
  CHECK(robot.axes[1].name == "shoulder");
  // 16000 counts per motor revolution x 100 / 360 degrees.
  CHECK(robot.axes[0].counts_per_output_degree() == Approx(16000.0 * 100.0 / 360.0));
  CHECK(robot.axes[1].degrees_of(16000 * 50) == Approx(360.0));
  CHECK(robot.axis_by_node(2) == &robot.axes[1]);
  CHECK(robot.axis_by_name("nothing") == nullptr);
}

TEST_CASE("robot config: reserved homing methods and duplicates are refused with their line", "[config]") {
  CHECK(error_of("[[axis]]\nnode = 1\n[axis.homing]\nmethod = 15\n").find("robot.toml:4: axis[0].homing.method: 15 "
                                                                       "is a reserved homing method") == 0);
  CHECK(error_of("[[axis]]\nnode = 1\n[[axis]]\nnode = 1\n").find("robot.toml:4: axis[1].node: node-ID 1 is used "
                                                              "by two axes") == 0);
  CHECK(error_of("[[axis]]\nnode = 128\n").find("allowed: 1 to 127") != std::string::npos);
  CHECK(error_of("[[axis]]\nnode = 1\ntravel_min_deg = 10\ntravel_max_deg = 5\n").find("travel_max_deg") !=
        std::string::npos);
  CHECK(error_of("[bus]\nuri = \"vcan0\"\n").find("at least one [[axis]]") != std::string::npos);
  CHECK(error_of("[[axis]]\nnode = 1\nnode_id = 3\n").find("axis[0].node_id: unknown key") != std::string::npos);
}

TEST_CASE("robot config: method 0 (no homing method assigned) is refused at configuration time",
          "[config]") {
  CHECK(error_of("[[axis]]\nnode = 1\n[axis.homing]\nmethod = 0\n")
            .find("robot.toml:4: axis[0].homing.method: 0 is no homing method (CiA 402: none "
                  "assigned); allowed: ") == 0);
}

TEST_CASE("robot config: a directory or a device as the file says what it is", "[config]") {
  const auto dir = std::filesystem::temp_directory_path();
  const std::string as_dir =
      test_support::config_error_of([&] { cia402::load_robot_settings(dir.string()); });
  CHECK_THAT(as_dir, Catch::Contains("is a directory, not a robot configuration file"));
  const std::string as_device =
      test_support::config_error_of([] { cia402::load_robot_settings("/dev/zero"); });
  CHECK_THAT(as_device, Catch::Contains("/dev/zero: is not a regular file (a character device)"));
  CHECK_THAT(as_device, !Catch::Contains("[[axis]]"));
}

TEST_CASE("robot config: home-all groups name every axis once", "[config]") {
  const std::string axes = "[[axis]]\nnode = 1\n[[axis]]\nnode = 2\n[[axis]]\nnode = 3\n";
  auto robot = parse(axes + "[homing]\ngroups = [[\"z\"], [\"x\", \"y\"]]\n");
  REQUIRE(robot.home_groups.size() == 2);
  CHECK(robot.home_groups[0] == std::vector<std::string>{"z"});
  CHECK(error_of(axes + "[homing]\ngroups = [[\"z\"], [\"x\"]]\n").find("every axis must be in exactly one group") !=
        std::string::npos);
  CHECK(error_of(axes + "[homing]\ngroups = [[\"z\", \"q\"]]\n").find("q is not the name of an axis") !=
        std::string::npos);
}

TEST_CASE("robot config: the built-in defaults are the paper's five axes", "[config]") {
  auto robot = cia402::default_robot_settings();
  REQUIRE(robot.axes.size() == 5);
  CHECK(robot.axes[4].name == "b");
  CHECK(robot.axes[4].node == 5);
  CHECK(robot.axes[0].counts_per_motor_revolution() == 16000);
  CHECK(cia402::is_standard_homing_method(37));
  CHECK_FALSE(cia402::is_standard_homing_method(36));
  CHECK_FALSE(cia402::is_standard_homing_method(16));
}

TEST_CASE("robot config: the 0x1018 identity a drive must report, per axis", "[config]") {
  const auto robot = parse(R"(
[[axis]]
node = 1
vendor_id = 0x000000AB
product_code = 0x00000402

[[axis]]
node = 2
)");
  CHECK(robot.axes[0].vendor_id == 0xABU);
  CHECK(robot.axes[0].product_code == 0x402U);
  CHECK_FALSE(robot.axes[1].vendor_id);
  CHECK_FALSE(robot.axes[1].product_code);
  CHECK(error_of("[[axis]]\nnode = 1\nvendor_id = 0\n").find("robot.toml:3: axis[0].vendor_id") == 0);
  CHECK(error_of("[[axis]]\nnode = 1\nproduct_code = 0x100000000\n").find("axis[0].product_code") !=
        std::string::npos);
}

TEST_CASE(
    "robot config: the master's reader refuses a misspelt key in the physics tables, as the "
    "emulator does (file:line:key)",
    "[config]") {
  // The master reads the same [axis.encoder_model], [axis.mechanics],
  // [axis.home_switch], [axis.limits] and [axis.firmware] as the emulator
  // (cia402/axis_physics), so a typo there fails ds402-master as it fails
  // ds402-drive-emulator (the emulator's use of [axis.firmware]:
  // test_physics_config.cpp).
  const std::string axis = "[[axis]]\nnode = 1\n";
  CHECK(error_of(axis + "[axis.firmware]\ncycle_period = 500\n")
            .find("robot.toml:4: axis[0].firmware.cycle_period: unknown key") == 0);
  CHECK(error_of(axis + "[axis.firmware]\ncycle_period_us = 10\n")
            .find("robot.toml:4: axis[0].firmware.cycle_period_us") == 0);
  CHECK(error_of(axis + "[axis.firmware]\ntpdo3 = \"touch_probe\"\n").find("robot.toml:4: axis[0].firmware.tpdo3") ==
        0);
  CHECK(error_of(axis + "[axis.firmware]\nsupported_homing_methods = [3, 36]\n")
            .find("robot.toml:4: axis[0].firmware.supported_homing_methods") == 0);
  // Half the index spacing of the paper's encoder (16000 counts a turn) at most.
  CHECK(error_of(axis + "[axis.firmware]\nindex_margin_counts = 8001\n")
            .find("robot.toml:4: axis[0].firmware.index_margin_counts") == 0);
  const auto firmware = parse(axis + "[axis.firmware]\ncycle_period_us = 250\ncsp_trigger = \"control_cycle\"\n");
  CHECK(firmware.axes[0].physics.firmware.cycle_period_us == 250);
  CHECK(firmware.axes[0].physics.firmware.csp_trigger == "control_cycle");
  CHECK_FALSE(firmware.axes[0].physics.firmware.tpdo3);
  CHECK(error_of(axis + "[axis.encoder_model]\nlines = 4000\n")
            .find("robot.toml:4: axis[0].encoder_model.lines: unknown key") == 0);
  CHECK(error_of(axis + "[axis.mechanics]\nbacklash_deg = 0.1\n")
            .find("robot.toml:4: axis[0].mechanics.backlash_deg: unknown key") == 0);
  CHECK(error_of(axis + "[axis.home_switch]\nedge = 1\n")
            .find("robot.toml:4: axis[0].home_switch.edge: unknown key") == 0);
  CHECK(error_of(axis + "[axis.limits]\nboth = true\n").find("robot.toml:4: axis[0].limits.both: unknown key") ==
        0);
  CHECK(error_of(axis + "[axis.mechanics]\nlever_radius_mm = -5\n").find("robot.toml:4: axis[0].mechanics.lever_radius_mm") ==
        0);
}
