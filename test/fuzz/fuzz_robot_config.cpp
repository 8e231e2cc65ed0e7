// Fuzzes the robot configuration reader (cia402/robot_config.hpp):
// parse_robot_settings(parse_config_string(text)) on any text either gives
// settings that keep the file's promises or throws config::ConfigError; any
// other exception escaping is a crash (libFuzzer reports the uncaught throw).

#include <cstddef>
#include <cstdint>
#include <set>
#include <string>

#include "config/config_table.hpp"
#include "cia402/robot_config_reader.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string name = "fuzz.toml";
  try {
    const cia402::RobotSettings robot =
        cia402::parse_robot_settings(config::parse_config_string(ds402_fuzz::as_text(data, size), name), name);
    FUZZ_CHECK(!robot.axes.empty());
    std::set<std::uint8_t> nodes;
    std::set<std::string> names;
    for (const auto& axis : robot.axes) {
      FUZZ_CHECK(axis.node >= 1 && axis.node <= 127);
      FUZZ_CHECK(!axis.name.empty());
      FUZZ_CHECK(nodes.insert(axis.node).second);
      FUZZ_CHECK(names.insert(axis.name).second);
      FUZZ_CHECK(axis.travel_min_deg < axis.travel_max_deg);
      FUZZ_CHECK(axis.counts_per_output_degree() > 0.0);
      FUZZ_CHECK(axis.homing.method <= 0 || cia402::is_standard_homing_method(axis.homing.method));
      FUZZ_CHECK(robot.axis_by_node(axis.node) == &axis);
    }
    std::size_t grouped = 0;
    for (const auto& group : robot.home_groups) {
      FUZZ_CHECK(!group.empty());
      for (const auto& axis_name : group) FUZZ_CHECK(robot.axis_by_name(axis_name) != nullptr);
      grouped += group.size();
    }
    FUZZ_CHECK(robot.home_groups.empty() || grouped == robot.axes.size());
  } catch (const config::ConfigError& e) {
    FUZZ_CHECK(e.file() == name);
  }
  return 0;
}
