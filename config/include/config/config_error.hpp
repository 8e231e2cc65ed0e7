#pragma once
// The one error type of every reader of the robot configuration file (TOML):
// the emulator's physics, the drive/master settings (cia402/robot_config.hpp)
// and the kinematics section (kinematics/config.hpp). It names the place in
// the file and the dotted key, says what was wrong and what is allowed:
//
//   robot.toml:14: axis[2].homing.method: 15 is a reserved homing method; allowed: ...
//   robot.toml:18:1: kinematics.joint[4].alpha_deg: 400 is out of range; allowed [-360, 360]
//
// Free of toml++, so headers that only report configuration errors do not
// pull the parser in.

#include <cstdint>
#include <stdexcept>
#include <string>

namespace config {

class ConfigError : public std::runtime_error {
 public:
  /// `line` and `column` are 1-based, 0 when the error has no place in the
  /// file (a file that cannot be read); `key` may be empty (a syntax error).
  ConfigError(std::string file, std::uint32_t line, std::string key, std::string message,
              std::uint32_t column = 0);

  const std::string& file() const { return file_; }
  std::uint32_t line() const { return line_; }
  std::uint32_t column() const { return column_; }
  /// The dotted path of the key, e.g. "kinematics.joint[2].alpha_deg".
  const std::string& key() const { return key_; }
  /// What is wrong, with the value and the allowed range (what() adds the place).
  const std::string& message() const { return message_; }
  /// what() as a string (the kinematics reader's callers print its errors so).
  std::string to_string() const { return what(); }

 private:
  std::string file_;
  std::uint32_t line_;
  std::uint32_t column_;
  std::string key_;
  std::string message_;
};

}  // namespace config
