#pragma once
// The robot settings (cia402/robot_config.hpp) read from a TOML document that
// the caller has parsed already: the emulator reads its physics from the same
// [[axis]] tables (emulator/physics_config.hpp), tests parse text.

#include <string>

#include <toml++/toml.h>

#include "cia402/robot_config.hpp"

namespace cia402 {

/// As load_robot_settings, from a document; `source` names it in errors.
RobotSettings parse_robot_settings(const toml::table& document, const std::string& source);

}  // namespace cia402
