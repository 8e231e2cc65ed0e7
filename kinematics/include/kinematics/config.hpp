#pragma once
// The [kinematics] section of the robot configuration (TOML).
//
// The robot configuration (examples/robot.toml) is shared by the emulator, the
// master and this library; each reads its own top-level table and ignores the
// others (config/ is the one TOML reader and error type they share). Every error names the file, line, key, the value and the allowed
// range, and the loader reports all of them at once.
//
//   [kinematics]
//   name = "paper 5-DOF ceiling robot"   # optional
//   unit = "in"                          # "in" or "mm": the lengths below
//
//   [[kinematics.joint]]                 # exactly 5, base to tool, standard DH
//   name = "base yaw"                    # optional
//   a = 0.0                              # length
//   alpha_deg = -90.0                    # [-360, 360]
//   d = -20.875                          # length
//   theta_offset_deg = 0.0               # [-360, 360]
//   min_deg = -180.0                     # [-360, 360], min < max
//   max_deg = 180.0
//
//   [kinematics.ik]                      # optional, defaults shown
//   alpha = 1.0                          # (0, 1]
//   tolerance = 1e-10                    # (0, 1e-3]
//   max_iterations = 100                 # [1, 100000]
//   damping = 0.01                       # [0, 100]
//   max_step_rad = 1.0                   # [0, 10], 0: no step limit
//   restart_facing_target = true         # true or false
//
// The DH table must have the paper's structure (robot.hpp): equation (3) and
// the closed-form IK hold only for it.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "config/config_error.hpp"
#include "kinematics/robot.hpp"

namespace kinematics {

/// One error of the section: file, line, column, dotted key ("kinematics.joint[2].alpha_deg")
/// and what is wrong with the allowed range; what() is "robot.toml:14:1: key: message".
using ConfigError = config::ConfigError;

struct RobotConfig {
  std::optional<Robot> robot;  ///< set when errors is empty
  std::vector<ConfigError> errors;

  [[nodiscard]] bool ok() const { return robot.has_value(); }
};

/// Reads a configuration file; a file that cannot be read is one error.
RobotConfig load_robot_config(const std::filesystem::path& file);

/// Parses TOML text; source_name is used as the file in errors.
RobotConfig parse_robot_config(std::string_view toml_text, std::string_view source_name);

}  // namespace kinematics
