// Fuzzes the drive emulator's reading of the robot configuration
// (emulator/physics_config.hpp): parse_robot_setup(parse_config_string(text))
// on any text either gives one usable drive per axis or throws
// config::ConfigError; any other exception escaping is a crash.

#include <cstddef>
#include <cstdint>
#include <string>

#include "config/config_table.hpp"
#include "emulator/physics_config.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string name = "fuzz.toml";
  try {
    const emulator::RobotSetup setup =
        emulator::parse_robot_setup(config::parse_config_string(ds402_fuzz::as_text(data, size), name), name);
    FUZZ_CHECK(setup.drives.size() == setup.settings.axes.size());
    for (const auto& drive : setup.drives) {
      FUZZ_CHECK(emulator::validate(drive.axis).empty());  // documented: the result passes validate()
      FUZZ_CHECK(setup.drive_for(drive.settings.node) == &drive);
    }
  } catch (const config::ConfigError& e) {
    FUZZ_CHECK(e.file() == name);
  }
  return 0;
}
