// A user's program built against an installed ds402 (.ci/install-check.sh),
// once with find_package(ds402 CONFIG) (cmake/CMakeLists.txt) and once with
// pkg-config: the installed headers (include/ds402/...) and the prefixed
// libraries are all it needs. It prints the version, the paper's HOME point
// by forward kinematics and, given DS402_CONFIG, the robot's homing groups.

#include <cstdio>
#include <cstdlib>
#include <optional>

#include "canopen/frame.hpp"
#include "cia402/robot_config.hpp"
#include "config/version.hpp"
#include "kinematics/forward.hpp"
#include "kinematics/robot.hpp"
#include "kinematics/trajectory.hpp"
#include "master/homing_plan.hpp"

int main() {
  const auto robot = kinematics::paper_robot();
  const auto home =
      kinematics::fk_equation3(robot.geometry, kinematics::paper_trajectory()[0].joints);
  std::printf("ds402 %.*s: HOME at x %.4f y %.4f z %.4f\n",
              static_cast<int>(ds402::kVersion.size()), ds402::kVersion.data(), home.x(),
              home.y(), home.z());
  if (const char* path = std::getenv("DS402_CONFIG")) {
    const auto settings = cia402::load_robot_settings(path);
    const auto groups = master::home_groups(settings, std::nullopt);
    std::printf("%zu axes in %zu homing group(s)\n", settings.axes.size(), groups.size());
  }
  return home.x() > 19.9 && home.x() < 20.1 ? 0 : 1;
}
