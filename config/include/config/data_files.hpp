#pragma once
// Where the programs and libgetabspos.so find the robot configuration and the
// other data files the project installs (robot.toml, the drive's EDS, the
// examples) when they are told nothing: one rule for all of them, so an
// installed tree works wherever it was copied to.
//
//   1. --config FILE (the program's option), else
//   2. the environment variable DS402_CONFIG, else
//   3. <prefix>/share/ds402/robot.toml, <prefix> being the parent of the folder
//      of the binary this code is linked into: the program (/proc/self/exe) or
//      the shared library (dladdr), so bin/ds402-master and
//      lib/libgetabspos.so of one prefix find the same file;
//   4. run from the build tree (no installed copy beside the binary): the
//      source tree's examples/robot.toml.

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace config {

/// <prefix>/share/ds402 of the binary this code is linked into, if that folder exists.
std::optional<std::filesystem::path> installed_data_dir();

/// A data file by name ("robot.toml", "ds402-drive.eds"): in installed_data_dir(),
/// else where the build tree keeps it (the source's examples/, the build's
/// data/); nullopt if neither has it.
std::optional<std::filesystem::path> data_file(std::string_view name);

/// The robot configuration by the rule above: `given` when not empty, else
/// $DS402_CONFIG when set and not empty, else data_file("robot.toml").
/// Throws ConfigError with the same message in every program when none is found.
std::string robot_config_path(std::string_view given = {});

}  // namespace config
