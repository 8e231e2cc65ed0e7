// The nominal home of a homing method on a configured axis
// (cia402/homing_geometry.hpp): what the master writes to 0x607C so that
// 0x6064 reads the angle from the axis zero after the homing.

#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "cia402/homing_geometry.hpp"
#include "cia402/robot_config_reader.hpp"
#include "config/config_table.hpp"

namespace {

cia402::RobotSettings parse(std::string_view text) {
  return cia402::parse_robot_settings(config::parse_config_string(text, "robot.toml"), "robot.toml");
}

// examples/robot.toml's placement, both sides: the positive switch of axis x
// (method 3) and the negative one of axis y (method 5), 2.258 deg from HOME,
// micro switches (400 um hysteresis at the 50 mm lever), index at 0.
constexpr const char* kPaperAxes = R"(
[[axis]]
node = 1
[axis.homing]
method = 3
[axis.home_switch]
geometry = "positive"
edge_deg = 2.258

[[axis]]
node = 2
[axis.homing]
method = 5
[axis.home_switch]
geometry = "negative"
edge_deg = -2.258
)";

}  // namespace

TEST_CASE("nominal home: the index at HOME for 3 / 5, the release edge for 19 / 21", "[homing][config]") {
  const auto robot = parse(kPaperAxes);
  const cia402::AxisSettings& x = robot.axes[0];
  const cia402::AxisSettings& y = robot.axes[1];
  const double cpd = x.counts_per_output_degree();  // 4444.4 counts per output degree
  // The release edge: 2.258 deg less the hysteresis 0.4 mm / 50 mm = 0.458 deg,
  // 7998.37 counts; moving - (19) the state entered there is 7998, moving +
  // (21) at -7998.37 it is -7999.
  const double release = (2.258 - 0.4 / 50.0 * 180.0 / std::numbers::pi) * cpd;
  CHECK(release == Approx(7998.37).margin(0.01));
  CHECK(cia402::nominal_home_count(x, 19) == 7998);
  CHECK(cia402::nominal_home_count(y, 21) == -7999);
  // Switch + index: the first index after the release edge in Df is the pulse
  // at 0 deg, [0, 1): its own count in both directions.
  CHECK(cia402::nominal_home_count(x, 3) == 0);
  CHECK(cia402::nominal_home_count(y, 5) == 0);
  // A method whose half-range switch faces the other way has no edge here.
  CHECK_FALSE(cia402::nominal_home_count(x, 21));
  CHECK_FALSE(cia402::nominal_home_count(x, 5));
  // 33 / 34 depend on where they start, 35 / 37 home where the axis stands.
  CHECK_FALSE(cia402::nominal_home_count(x, 34));
  CHECK_FALSE(cia402::nominal_home_count(x, 37));

  // 0x607C: the nominal home, else 0; an explicit home_offset wins.
  CHECK(cia402::home_offset_for(x, 19) == 7998);
  CHECK(cia402::home_offset_for(y, 21) == -7999);
  CHECK(cia402::home_offset_for(x, 3) == 0);
  CHECK(cia402::home_offset_for(x, 37) == 0);
  cia402::AxisSettings fixed = x;
  fixed.homing.home_offset = -100;
  CHECK(cia402::home_offset_for(fixed, 19) == -100);
  CHECK(cia402::home_offset_for(fixed, 3) == -100);
}

TEST_CASE("nominal home: limit switches, the index angle, the AND-gated input", "[homing][config]") {
  auto robot = parse(R"(
[[axis]]
node = 1
[axis.encoder_model]
index_angle_deg = 90.0          # a quarter motor turn: pulses at 0.9 + k 3.6 deg output
[axis.home_switch]
geometry = "positive"
edge_deg = 2.258
[axis.limits.negative]
position_deg = -170.0
hysteresis_um = 0.0
[[axis]]
node = 2
[axis.home_switch]
geometry = "positive"
edge_deg = 2.258
wiring = "switch_and_index"
)");
  const cia402::AxisSettings& x = robot.axes[0];
  const double cpd = x.counts_per_output_degree();
  // Method 17: leave the negative limit moving +; no hysteresis: its edge.
  CHECK(cia402::nominal_home_count(x, 17) == static_cast<std::int64_t>(std::floor(-170.0 * cpd)));
  // Method 3 with the index a quarter turn on: the pulse below the release
  // edge (7998.37) is the one at 4000 counts, [4000, 4001).
  CHECK(cia402::nominal_home_count(x, 3) == 4000);
  // The AND-gated input with 19: the first index pulse inside the switch is
  // the one at 3.6 deg = 16000 counts; leaving it moving - enters 15999 (the
  // study's and_wired calibration).
  CHECK(cia402::nominal_home_count(robot.axes[1], 19) == 15999);
}

TEST_CASE("switch-only form of a method: n + 16 for 1-14", "[homing]") {
  CHECK(cia402::switch_only_method(3) == 19);
  CHECK(cia402::switch_only_method(5) == 21);
  CHECK(cia402::switch_only_method(14) == 30);
  CHECK(cia402::switch_only_method(21) == 21);
  CHECK_FALSE(cia402::switch_only_method(33));
  CHECK_FALSE(cia402::switch_only_method(37));
}
