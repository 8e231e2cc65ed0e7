#include "cli/conventions.hpp"

#include <unistd.h>

#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>

#include "cli/reference.hpp"
#include "config/version.hpp"

namespace ds402::cli {

namespace {

constexpr std::array<std::string_view, 7> kLevels = {"trace", "debug", "info", "warn",
                                                      "error", "critical", "off"};

std::optional<spdlog::level::level_enum> level_of(std::string_view text) {
  for (const auto name : kLevels) {
    if (name == text)
      return spdlog::level::from_str(std::string(name));
  }
  return std::nullopt;
}

std::string level_list() {
  std::string s;
  for (const auto name : kLevels)
    s += fmt::format("{}{}", s.empty() ? "" : ", ", name);
  return s;
}

}  // namespace

void add_conventions(CLI::App& app, Common& common) {
  app.fallthrough();
  app.set_version_flag("--version", fmt::format("{} {}", common.program, ds402::kVersion),
                       "print the program's name and version and exit");
  std::vector<std::string> levels(kLevels.begin(), kLevels.end());
  app.add_option("--log-level", common.log_level,
                 fmt::format("{} (default: SPDLOG_LEVEL, else info)", level_list()))
      ->check(CLI::IsMember(levels));
  // Hidden (group ""): the build runs these to generate what it installs.
  app.add_flag_callback(
         "--generate-completion",
         [&app, &common] {
           std::cout << bash_completion(app, common.program);
           throw CLI::Success();
         },
         "print the bash completion script and exit")
      ->group("");
  app.add_flag_callback(
         "--generate-man",
         [&app, &common] {
           std::cout << man_page(app, common.program, ds402::kVersion);
           throw CLI::Success();
         },
         "print the man page (roff) and exit")
      ->group("");
}

CLI::Option* add_json_flag(CLI::App& app, Common& common, std::string_view help) {
  return app.add_flag("--json", common.json, std::string(help));
}

int exit_of_parse_error(const CLI::App& app, const CLI::ParseError& e, const Common& common,
                        int argc, const char* const* argv) {
  const int code = app.exit(e);
  if (code == 0)
    return 0;
  bool json = common.json;
  for (int i = 1; i < argc && !json; ++i)
    json = std::string_view(argv[i]) == "--json";
  if (json) {
    std::cout << failure_document(common, fmt::format("{} (see --help)", e.what()), kExitUsage)
                     .dump(2)
              << std::endl;
  }
  return kExitUsage;
}

spdlog::level::level_enum log_level(const Common& common, std::string_view logger_name) {
  if (!common.log_level.empty()) {
    if (const auto l = level_of(common.log_level))
      return *l;
  }
  const char* env = std::getenv("SPDLOG_LEVEL");
  if (env == nullptr || *env == '\0')
    return spdlog::level::info;
  // spdlog's SPDLOG_LEVEL syntax: "LEVEL" or "LEVEL,NAME=LEVEL,...".
  std::optional<spdlog::level::level_enum> global;
  std::optional<spdlog::level::level_enum> mine;
  const std::string_view text(env);
  std::size_t start = 0;
  while (start <= text.size()) {
    const auto comma = text.find(',', start);
    const auto part = text.substr(start, comma == std::string_view::npos ? text.npos : comma - start);
    const auto eq = part.find('=');
    const auto value = eq == std::string_view::npos ? part : part.substr(eq + 1);
    const auto level = level_of(value);
    if (!level) {
      std::fprintf(stderr,
                   "%s: SPDLOG_LEVEL=%s: \"%.*s\" is not a level; use one of %s (ignored)\n",
                   common.program.c_str(), env, static_cast<int>(value.size()), value.data(),
                   level_list().c_str());
      return spdlog::level::info;
    }
    if (eq == std::string_view::npos)
      global = level;
    else if (part.substr(0, eq) == logger_name)
      mine = level;
    if (comma == std::string_view::npos)
      break;
    start = comma + 1;
  }
  return mine ? *mine : global.value_or(spdlog::level::info);
}

std::shared_ptr<spdlog::logger> make_logger(const Common& common, const std::string& name) {
  const char* no_color = std::getenv("NO_COLOR");
  const auto mode = no_color != nullptr && *no_color != '\0' ? spdlog::color_mode::never
                                                             : spdlog::color_mode::automatic;
  auto logger = std::make_shared<spdlog::logger>(
      name, std::make_shared<spdlog::sinks::stderr_color_sink_mt>(mode));
  logger->set_level(log_level(common, name));
  return logger;
}

CLI::Validator whole_number(std::uint64_t max) {
  return CLI::Validator(
      [max](std::string& text) -> std::string {
        std::uint64_t value = 0;
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
        const bool digits = !text.empty() && std::all_of(text.begin(), text.end(), [](char c) {
          return c >= '0' && c <= '9';
        });
        if (!digits || ec != std::errc{} || end != text.data() + text.size() || value > max)
          return fmt::format("\"{}\" is not a whole number from 0 to {}", text, max);
        return {};
      },
      fmt::format("UINT 0..{}", max), "whole number");
}

std::string schema(const Common& common, std::string_view document, int version) {
  return fmt::format("{}/{}/{}", common.program, document, version);
}

nlohmann::ordered_json document(const Common& common, std::string_view name, int version) {
  return nlohmann::ordered_json{{"schema", schema(common, name, version)},
                                {"version", std::string(ds402::kVersion)}};
}

nlohmann::ordered_json failure_document(const Common& common, std::string_view message,
                                        int exit_code) {
  auto doc = document(common, "error");
  doc["ok"] = false;
  doc["error"] = std::string(message);
  doc["exit_code"] = exit_code;
  return doc;
}

}  // namespace ds402::cli
