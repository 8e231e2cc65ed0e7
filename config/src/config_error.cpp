#include "config/config_error.hpp"

#include <fmt/format.h>

namespace config {

namespace {

std::string place(const std::string& file, std::uint32_t line, std::uint32_t column) {
  if (line == 0) return file;
  if (column == 0) return fmt::format("{}:{}", file, line);
  return fmt::format("{}:{}:{}", file, line, column);
}

}  // namespace

ConfigError::ConfigError(std::string file, std::uint32_t line, std::string key, std::string message,
                         std::uint32_t column)
    : std::runtime_error(key.empty() ? fmt::format("{}: {}", place(file, line, column), message)
                                     : fmt::format("{}: {}: {}", place(file, line, column), key, message)),
      file_(std::move(file)),
      line_(line),
      column_(column),
      key_(std::move(key)),
      message_(std::move(message)) {}

}  // namespace config
