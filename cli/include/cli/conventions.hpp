#pragma once
// The command-line conventions every ds402 program follows (README "The
// programs"), in one place:
//   - global options before or after the subcommand (CLI11 fallthrough);
//   - --version prints "<program> <ds402::kVersion>";
//   - --log-level LEVEL, else SPDLOG_LEVEL, else info; NO_COLOR (no-color.org)
//     turns the log's colours off;
//   - exit code 2 (usage) for every command-line error CLI11 finds, 0 for
//     --help and --version;
//   - with --json, a failure is a JSON document on stdout too:
//     {"schema": "<program>/error/1", "version": ..., "ok": false, "error": ...,
//      "exit_code": N}; every document carries "schema" and "version"
//     (docs/JSON.md);
//   - hidden --generate-completion / --generate-man print the bash completion
//     and the man page generated from the CLI11 definitions (reference.hpp);
//     the build runs them and installs the output.

#include <spdlog/logger.h>

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <utility>

#include <nlohmann/json.hpp>

#include "cli/cli11.hpp"

namespace ds402::cli {

/// Bad arguments or configuration: the same code in every program.
inline constexpr int kExitUsage = 2;

/// The options add_conventions() defines, as parsed.
struct Common {
  explicit Common(std::string name) : program(std::move(name)) {}

  std::string program;    ///< "ds402-master"
  std::string log_level;  ///< as given with --log-level; empty: not given
  bool json = false;      ///< --json (programs that have add_json_flag)
};

/// --version, --log-level, the hidden generators, and fallthrough (so that
/// subcommands added afterwards accept the global options after their name).
/// Call it before adding subcommands.
void add_conventions(CLI::App& app, Common& common);

/// --json: one JSON document on stdout.
CLI::Option* add_json_flag(CLI::App& app, Common& common, std::string_view help);

/// For a CLI11 parse error: prints it as CLI11 does (help and version on
/// stdout), with --json anywhere on the command line also a failure document
/// on stdout, and returns the exit code: 0 for --help / --version, else 2.
int exit_of_parse_error(const CLI::App& app, const CLI::ParseError& e, const Common& common,
                        int argc, const char* const* argv);

/// The level from --log-level, else from SPDLOG_LEVEL ("debug", or spdlog's
/// "info,NAME=debug" form: the entry of `logger_name` wins), else info. An
/// unknown SPDLOG_LEVEL is reported on stderr and ignored.
spdlog::level::level_enum log_level(const Common& common, std::string_view logger_name);

/// The program's logger on stderr, at log_level(), coloured on a terminal
/// unless NO_COLOR is set.
std::shared_ptr<spdlog::logger> make_logger(const Common& common, const std::string& name);

/// A CLI11 check for a whole number 0..max in decimal digits: CLI11's own
/// conversion to an unsigned type accepts "-1" (as 2^64 - 1) and saturates a
/// 24-digit number, so a seed would wrap silently.
CLI::Validator whole_number(std::uint64_t max = std::numeric_limits<std::uint64_t>::max());

/// "<program>/<document>/1".
std::string schema(const Common& common, std::string_view document, int version = 1);

/// A JSON document's first keys: {"schema": schema(...), "version": kVersion}.
nlohmann::ordered_json document(const Common& common, std::string_view name, int version = 1);

/// {"schema": "<program>/error/1", "version", "ok": false, "error": message, "exit_code": code}.
nlohmann::ordered_json failure_document(const Common& common, std::string_view message,
                                        int exit_code);

}  // namespace ds402::cli
