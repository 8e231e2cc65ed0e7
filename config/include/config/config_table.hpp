#pragma once
// Reading the robot configuration file (TOML) with errors a user can act on:
// every error (config/config_error.hpp) names the file, the line, the key,
// what was wrong and the range that is allowed. Unknown keys are errors too,
// so a typo never silently falls back to a default. Used by every reader of
// the robot configuration.

#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

#include "config/config_error.hpp"

namespace config {

/// A parsed configuration document; throws ConfigError for a file that cannot
/// be read ("cannot be read; check the path ...") or a TOML syntax error
/// ("not valid TOML: ...", at the parser's line and column).
toml::table parse_config_file(const std::string& path);
toml::table parse_config_string(std::string_view text, const std::string& name);

/// One TOML table of the document, with the dotted path that leads to it (for
/// messages). Reads typed values with ranges; remembers which keys were read so
/// finish() can refuse the ones nobody knows.
class ConfigTable {
 public:
  ConfigTable(const toml::table& table, std::string file, std::string path);

  /// Numbers: integers are accepted where a floating value is wanted.
  double number(std::string_view key, double fallback, double min = -std::numeric_limits<double>::infinity(),
                double max = std::numeric_limits<double>::infinity());
  std::int64_t integer(std::string_view key, std::int64_t fallback, std::int64_t min, std::int64_t max);
  bool boolean(std::string_view key, bool fallback);
  std::string string(std::string_view key, std::string fallback);
  /// A string that must be one of `allowed`.
  std::string choice(std::string_view key, std::string fallback, const std::vector<std::string_view>& allowed);

  /// The key must be present.
  double required_number(std::string_view key, double min, double max);
  std::int64_t required_integer(std::string_view key, std::int64_t min, std::int64_t max);

  bool contains(std::string_view key) const;
  std::optional<ConfigTable> table(std::string_view key);
  /// An array of tables ([[axis]]); empty when absent.
  std::vector<ConfigTable> tables(std::string_view key);

  /// Marks keys as known without reading them (sections another reader handles).
  void ignore(std::string_view key);

  /// Throws for the first key that was neither read nor ignored.
  void finish() const;

  /// An error at `key` of this table (its line if present, else the table's).
  [[noreturn]] void fail(std::string_view key, const std::string& message) const;

  const std::string& path() const { return path_; }
  const std::string& file() const { return file_; }
  const toml::table& raw() const { return *table_; }

 private:
  std::string key_path(std::string_view key) const;
  std::uint32_t line_of(std::string_view key) const;
  const toml::node* find(std::string_view key);

  const toml::table* table_;
  std::string file_;
  std::string path_;
  std::vector<std::string> seen_;
};

}  // namespace config
