#include "config/config_table.hpp"

#include "config/read_file.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <system_error>
#include <sstream>

#include <fmt/format.h>

namespace config {

toml::table parse_config_file(const std::string& path) {
  // Say what the path is when it is not a file to read: toml++ would read a
  // directory as nothing and /dev/zero without end.
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::is_directory(status)) {
    throw ConfigError(path, 0, "",
                      "is a directory, not a robot configuration file; give the TOML file "
                      "(--config FILE, DS402_CONFIG)");
  }
  if (!ec && !std::filesystem::is_regular_file(status)) {
    throw ConfigError(path, 0, "",
                      fmt::format("is not a regular file ({}); give the robot configuration "
                                  "file, TOML (--config FILE, DS402_CONFIG)",
                                  std::filesystem::is_character_file(status) ? "a character device"
                                  : std::filesystem::is_block_file(status)   ? "a block device"
                                  : std::filesystem::is_fifo(status)         ? "a FIFO"
                                  : std::filesystem::is_socket(status)       ? "a socket"
                                                                             : "not a file"));
  }
  // Bounded: a huge file is refused before it is read whole.
  std::string text;
  std::string why;
  if (!read_regular_file(path, kMaxConfigFileBytes, text, why)) {
    throw ConfigError(path, 0, "", fmt::format("{}; check the path (--config) and its permissions", why));
  }
  try {
    return toml::parse(text, path);
  } catch (const toml::parse_error& e) {
    const auto& where = e.source().begin;
    throw ConfigError(path, where.line, "", fmt::format("not valid TOML: {}", e.description()), where.column);
  }
}

toml::table parse_config_string(std::string_view text, const std::string& name) {
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    const auto& where = e.source().begin;
    throw ConfigError(name, where.line, "", fmt::format("not valid TOML: {}", e.description()), where.column);
  }
}

ConfigTable::ConfigTable(const toml::table& table, std::string file, std::string path)
    : table_(&table), file_(std::move(file)), path_(std::move(path)) {}

std::string ConfigTable::key_path(std::string_view key) const {
  return path_.empty() ? std::string(key) : fmt::format("{}.{}", path_, key);
}

std::uint32_t ConfigTable::line_of(std::string_view key) const {
  if (const auto* node = table_->get(key)) return node->source().begin.line;
  return table_->source().begin.line;
}

void ConfigTable::fail(std::string_view key, const std::string& message) const {
  throw ConfigError(file_, line_of(key), key_path(key), message);
}

const toml::node* ConfigTable::find(std::string_view key) {
  if (std::find(seen_.begin(), seen_.end(), key) == seen_.end()) seen_.emplace_back(key);
  return table_->get(key);
}

bool ConfigTable::contains(std::string_view key) const { return table_->contains(key); }

void ConfigTable::ignore(std::string_view key) {
  if (std::find(seen_.begin(), seen_.end(), key) == seen_.end()) seen_.emplace_back(key);
}

namespace {
std::string format_number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}
}  // namespace

double ConfigTable::number(std::string_view key, double fallback, double min, double max) {
  const auto* node = find(key);
  if (node == nullptr) return fallback;
  std::optional<double> v;
  if (const auto* i = node->as_integer()) v = static_cast<double>(i->get());
  if (const auto* f = node->as_floating_point()) v = f->get();
  if (!v) fail(key, "must be a number");
  if (!std::isfinite(*v) || *v < min || *v > max) {
    fail(key, fmt::format("{} is out of range; allowed: {} to {}", format_number(*v), format_number(min),
                          format_number(max)));
  }
  return *v;
}

std::int64_t ConfigTable::integer(std::string_view key, std::int64_t fallback, std::int64_t min, std::int64_t max) {
  const auto* node = find(key);
  if (node == nullptr) return fallback;
  const auto* i = node->as_integer();
  if (i == nullptr) fail(key, "must be an integer");
  const std::int64_t v = i->get();
  if (v < min || v > max) fail(key, fmt::format("{} is out of range; allowed: {} to {}", v, min, max));
  return v;
}

bool ConfigTable::boolean(std::string_view key, bool fallback) {
  const auto* node = find(key);
  if (node == nullptr) return fallback;
  const auto* b = node->as_boolean();
  if (b == nullptr) fail(key, "must be true or false");
  return b->get();
}

std::string ConfigTable::string(std::string_view key, std::string fallback) {
  const auto* node = find(key);
  if (node == nullptr) return fallback;
  const auto* s = node->as_string();
  if (s == nullptr) fail(key, "must be a string");
  return s->get();
}

std::string ConfigTable::choice(std::string_view key, std::string fallback,
                                const std::vector<std::string_view>& allowed) {
  std::string v = string(key, std::move(fallback));
  if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    fail(key, fmt::format("\"{}\" is not allowed; allowed: {}", v, fmt::join(allowed, ", ")));
  }
  return v;
}

double ConfigTable::required_number(std::string_view key, double min, double max) {
  if (!contains(key)) fail(key, "is required");
  return number(key, 0.0, min, max);
}

std::int64_t ConfigTable::required_integer(std::string_view key, std::int64_t min, std::int64_t max) {
  if (!contains(key)) fail(key, "is required");
  return integer(key, 0, min, max);
}

std::optional<ConfigTable> ConfigTable::table(std::string_view key) {
  const auto* node = find(key);
  if (node == nullptr) return std::nullopt;
  const auto* t = node->as_table();
  if (t == nullptr) fail(key, "must be a table");
  return ConfigTable(*t, file_, key_path(key));
}

std::vector<ConfigTable> ConfigTable::tables(std::string_view key) {
  std::vector<ConfigTable> out;
  const auto* node = find(key);
  if (node == nullptr) return out;
  const auto* array = node->as_array();
  if (array == nullptr || !array->is_array_of_tables()) fail(key, fmt::format("must be an array of tables ([[{}]])", key));
  std::size_t n = 0;
  for (const auto& element : *array) {
    out.emplace_back(*element.as_table(), file_, fmt::format("{}[{}]", key_path(key), n++));
  }
  return out;
}

void ConfigTable::finish() const {
  for (const auto& [k, v] : *table_) {
    if (std::find(seen_.begin(), seen_.end(), k.str()) == seen_.end()) {
      throw ConfigError(file_, v.source().begin.line, key_path(k.str()),
                        "unknown key (misspelt? see examples/robot.toml for the keys of this table)");
    }
  }
}

}  // namespace config
