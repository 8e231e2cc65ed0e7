#include <catch2/catch.hpp>
#include <string>

#include "kinematics/config.hpp"
#include "kinematics/forward.hpp"

using namespace kinematics;

namespace {

// The paper's [kinematics] section; tests edit it with replace_once.
const std::string paper_section = R"([kinematics]
unit = "in"
[[kinematics.joint]]
a = 0.0
alpha_deg = -90.0
d = -20.875
[[kinematics.joint]]
a = 13.0
alpha_deg = 0.0
d = 0.0
[[kinematics.joint]]
a = 13.0
alpha_deg = 0.0
d = 0.0
theta_offset_deg = 90.0
[[kinematics.joint]]
a = 0.0
alpha_deg = 90.0
d = 0.0
[[kinematics.joint]]
a = 0.0
alpha_deg = 0.0
d = 7.0
)";

std::string replace_once(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  return text.replace(at, from.size(), to);
}

std::string all_errors(const RobotConfig& config) {
  std::string text;
  for (const ConfigError& e : config.errors) {
    text += std::string(e.what()) + "\n";
  }
  return text;
}

}  // namespace

TEST_CASE("examples/robot.toml is the paper's robot", "[config]") {
  const RobotConfig config = load_robot_config(DS402_EXAMPLES_DIR "/robot.toml");
  INFO(all_errors(config));
  REQUIRE(config.ok());
  const Robot& robot = *config.robot;
  const Robot paper = paper_robot();
  CHECK(robot.unit == LengthUnit::Inch);
  CHECK(robot.geometry.base_offset == paper.geometry.base_offset);
  CHECK(robot.geometry.upper_arm == paper.geometry.upper_arm);
  CHECK(robot.geometry.forearm == paper.geometry.forearm);
  CHECK(robot.geometry.tool == paper.geometry.tool);
  for (std::size_t i = 0; i < kJointCount; ++i) {
    INFO("joint " << i + 1);
    CHECK(robot.dh[i].a == Approx(paper.dh[i].a).margin(1e-15));
    CHECK(robot.dh[i].alpha == Approx(paper.dh[i].alpha).margin(1e-15));
    CHECK(robot.dh[i].d == Approx(paper.dh[i].d).margin(1e-15));
    CHECK(robot.dh[i].theta_offset == Approx(paper.dh[i].theta_offset).margin(1e-15));
    CHECK(robot.limits[i].lower == Approx(-kPi));
    CHECK(robot.limits[i].upper == Approx(kPi));
  }
  CHECK(robot.ik.alpha == 1.0);
  CHECK(robot.ik.max_iterations == 100);
  CHECK(robot.ik.max_step == 1.0);
  CHECK(robot.ik.restart_facing_target);
  const Position home = fk_dh(robot.dh, JointVector::Zero()).block<3, 1>(0, 3);
  CHECK((home - Position{20.0, 0.0, -33.875}).norm() <= 1e-12);
}

TEST_CASE("other programs' top-level tables are ignored", "[config]") {
  const std::string text =
      "[bus]\nuri = \"ipc:robot\"\n[[axes]]\nnode_id = 1\nhome_switch = \"optical\"\n" +
      paper_section + "[emulator.physics]\nanything = true\n";
  const RobotConfig config = parse_robot_config(text, "robot.toml");
  INFO(all_errors(config));
  CHECK(config.ok());
}

TEST_CASE("lengths come from the DH table in the configured unit", "[config]") {
  std::string text = replace_once(paper_section, "unit = \"in\"", "unit = \"mm\"");
  text = replace_once(text, "d = -20.875", "d = -530.225");
  text = replace_once(text, "d = 7.0", "d = 177.8");
  const RobotConfig config = parse_robot_config(text, "mm.toml");
  INFO(all_errors(config));
  REQUIRE(config.ok());
  CHECK(config.robot->unit == LengthUnit::Millimetre);
  CHECK(config.robot->geometry.base_offset == Approx(530.225));
  CHECK(config.robot->geometry.tool == Approx(177.8));
  CHECK(config.robot->geometry.upper_arm == 13.0);
}

TEST_CASE("errors name the file and line and key and value and allowed range", "[config]") {
  SECTION("angle out of range") {
    const std::string text = replace_once(paper_section, "alpha_deg = 90.0", "alpha_deg = 400.0");
    const RobotConfig config = parse_robot_config(text, "robot.toml");
    REQUIRE(config.errors.size() == 1);
    const ConfigError& e = config.errors.front();
    CHECK(e.file() == "robot.toml");
    CHECK(e.line() == 18);
    CHECK(e.key() == "kinematics.joint[4].alpha_deg");
    CHECK_THAT(e.message(), Catch::Contains("400") && Catch::Contains("[-360, 360]"));
    CHECK_THAT(std::string(e.what()), Catch::StartsWith("robot.toml:18:"));
    CHECK_FALSE(config.ok());
  }
  SECTION("a DH row that breaks the paper's structure") {
    const std::string text =
        replace_once(paper_section, "theta_offset_deg = 90.0", "theta_offset_deg = 45.0");
    const RobotConfig config = parse_robot_config(text, "robot.toml");
    REQUIRE(config.errors.size() == 1);
    CHECK(config.errors[0].line() == 15);
    CHECK(config.errors[0].key() == "kinematics.joint[3].theta_offset_deg");
    CHECK_THAT(config.errors[0].message(), Catch::Contains("45") && Catch::Contains("90 deg"));
  }
  SECTION("a non-positive link length") {
    const std::string text = replace_once(paper_section, "a = 13.0\nalpha_deg = 0.0\nd = 0.0\n[[",
                                          "a = -13.0\nalpha_deg = 0.0\nd = 0.0\n[[");
    const RobotConfig config = parse_robot_config(text, "robot.toml");
    REQUIRE(config.errors.size() == 1);
    CHECK(config.errors[0].key() == "kinematics.joint[2].a");
    CHECK_THAT(config.errors[0].message(), Catch::Contains("> 0"));
  }
  SECTION(
      "wrong type, bad unit, unknown key and limits the wrong way round: all reported at once") {
    std::string text =
        replace_once(paper_section, "unit = \"in\"", "unit = \"furlong\"\nspeed = 3");
    text = replace_once(text, "d = 7.0", "d = \"seven\"\nmin_deg = 10.0\nmax_deg = -10.0");
    const RobotConfig config = parse_robot_config(text, "robot.toml");
    INFO(all_errors(config));
    REQUIRE(config.errors.size() == 4);
    CHECK(config.errors[0].key() == "kinematics.speed");
    CHECK(config.errors[0].line() == 3);
    CHECK_THAT(config.errors[0].message(),
               Catch::Contains("allowed keys here: name, unit, joint, ik"));
    CHECK(config.errors[1].key() == "kinematics.unit");
    CHECK_THAT(config.errors[1].message(),
               Catch::Contains("furlong") && Catch::Contains("\"in\" or \"mm\""));
    CHECK(config.errors[2].key() == "kinematics.joint[5].d");
    CHECK_THAT(config.errors[2].message(), Catch::Contains("not a string"));
    CHECK(config.errors[3].key() == "kinematics.joint[5].min_deg");
  }
  SECTION("four joints") {
    const std::string text = paper_section.substr(0, paper_section.rfind("[[kinematics.joint]]"));
    const RobotConfig config = parse_robot_config(text, "robot.toml");
    REQUIRE(config.errors.size() == 1);
    CHECK(config.errors[0].key() == "kinematics.joint");
    CHECK_THAT(config.errors[0].message(),
               Catch::Contains("4 joints") && Catch::Contains("exactly 5"));
  }
  SECTION("a missing required key") {
    const std::string text =
        replace_once(paper_section, "a = 0.0\nalpha_deg = -90.0\n", "alpha_deg = -90.0\n");
    const RobotConfig config = parse_robot_config(text, "robot.toml");
    REQUIRE(config.errors.size() == 1);
    CHECK(config.errors[0].key() == "kinematics.joint[1].a");
    CHECK(config.errors[0].line() == 3);
    CHECK_THAT(config.errors[0].message(), Catch::Contains("missing"));
  }
  SECTION("iterative settings out of range") {
    const std::string text = paper_section +
                             "[kinematics.ik]\nalpha = 1.5\nmax_iterations = 2.5\ntolerance = 0.0\n"
                             "restart_facing_target = \"yes\"\n";
    const RobotConfig config = parse_robot_config(text, "robot.toml");
    INFO(all_errors(config));
    REQUIRE(config.errors.size() == 4);
    CHECK(config.errors[0].key() == "kinematics.ik.alpha");
    CHECK_THAT(config.errors[0].message(), Catch::Contains("1.5") && Catch::Contains("[0, 1]"));
    CHECK(config.errors[1].key() == "kinematics.ik.tolerance");
    CHECK(config.errors[2].key() == "kinematics.ik.max_iterations");
    CHECK_THAT(config.errors[2].message(), Catch::Contains("integer"));
    CHECK(config.errors[3].key() == "kinematics.ik.restart_facing_target");
    CHECK_THAT(config.errors[3].message(), Catch::Contains("true or false"));
  }
}

TEST_CASE("a file that is not TOML or lacks the section is one clear error", "[config]") {
  SECTION("syntax error") {
    const RobotConfig config = parse_robot_config("[kinematics]\nunit = \n", "broken.toml");
    REQUIRE(config.errors.size() == 1);
    CHECK(config.errors[0].line() == 2);
    CHECK_THAT(config.errors[0].message(), Catch::StartsWith("not valid TOML"));
  }
  SECTION("no [kinematics]") {
    const RobotConfig config = parse_robot_config("[bus]\nuri = \"vcan0\"\n", "bus-only.toml");
    REQUIRE(config.errors.size() == 1);
    CHECK(config.errors[0].key() == "kinematics");
    CHECK_THAT(config.errors[0].message(), Catch::Contains("add a [kinematics] section"));
  }
  SECTION("no file") {
    const RobotConfig config = load_robot_config("/nonexistent/robot.toml");
    REQUIRE(config.errors.size() == 1);
    CHECK(config.errors[0].file() == "/nonexistent/robot.toml");
    CHECK_THAT(config.errors[0].message(), Catch::Contains("cannot be read"));
  }
}
