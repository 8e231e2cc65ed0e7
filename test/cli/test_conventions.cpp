// cli/conventions.hpp and cli/reference.hpp on a small CLI11 app, in process.

#include <catch2/catch.hpp>

#include <spdlog/sinks/ansicolor_sink.h>

#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#include "cli/conventions.hpp"
#include "cli/reference.hpp"
#include "config/version.hpp"

namespace {

/// Sets or clears an environment variable for one scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name))
      old_ = old;
    if (value != nullptr)
      ::setenv(name, value, 1);
    else
      ::unsetenv(name);
  }
  ~ScopedEnv() {
    if (old_)
      ::setenv(name_, old_->c_str(), 1);
    else
      ::unsetenv(name_);
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

struct TestApp {
  CLI::App app{"ds402-test: a program for the tests"};
  ds402::cli::Common common{"ds402-test"};
  std::string order;
  CLI::App* run = nullptr;
  TestApp() {
    ds402::cli::add_conventions(app, common);
    ds402::cli::add_json_flag(app, common, "print JSON");
    app.require_subcommand(1);
    run = app.add_subcommand("run", "runs");
    run->add_option("--order", order, "the order");
  }
  /// The exit code as main() would return it.
  int parse(std::vector<std::string> args) {
    std::vector<const char*> argv{"ds402-test"};
    for (const auto& a : args)
      argv.push_back(a.c_str());
    try {
      app.parse(static_cast<int>(argv.size()), const_cast<char**>(argv.data()));
    } catch (const CLI::ParseError& e) {
      return ds402::cli::exit_of_parse_error(app, e, common, static_cast<int>(argv.size()),
                                             argv.data());
    }
    return 0;
  }
};

}  // namespace

TEST_CASE("cli: global options are taken after the subcommand too", "[cli]") {
  TestApp t;
  REQUIRE(t.parse({"run", "--order", "a+b", "--json", "--log-level", "warn"}) == 0);
  CHECK(t.common.json);
  CHECK(t.common.log_level == "warn");
  CHECK(t.order == "a+b");
}

TEST_CASE("cli: every usage error exits 2, whatever CLI11's own code", "[cli]") {
  CHECK(TestApp().parse({"--bogus"}) == ds402::cli::kExitUsage);            // CLI11: 109
  CHECK(TestApp().parse({}) == ds402::cli::kExitUsage);                     // no subcommand
  CHECK(TestApp().parse({"run", "--log-level", "loud"}) == ds402::cli::kExitUsage);  // 105
  CHECK(TestApp().parse({"--version"}) == 0);
}

TEST_CASE("cli: the JSON failure document carries schema, version and exit code", "[cli]") {
  const ds402::cli::Common common{"ds402-test"};
  const auto doc = ds402::cli::failure_document(common, "what went wrong", 3);
  CHECK(doc["schema"] == "ds402-test/error/1");
  CHECK(doc["version"] == std::string(ds402::kVersion));
  CHECK(doc["ok"] == false);
  CHECK(doc["error"] == "what went wrong");
  CHECK(doc["exit_code"] == 3);
  CHECK(ds402::cli::document(common, "scan")["schema"] == "ds402-test/scan/1");
}

TEST_CASE("cli: the log level is --log-level, else SPDLOG_LEVEL, else info", "[cli]") {
  ds402::cli::Common common{"ds402-test"};
  {
    ScopedEnv env("SPDLOG_LEVEL", nullptr);
    CHECK(ds402::cli::log_level(common, "master") == spdlog::level::info);
  }
  {
    ScopedEnv env("SPDLOG_LEVEL", "debug");
    CHECK(ds402::cli::log_level(common, "master") == spdlog::level::debug);
    common.log_level = "error";
    CHECK(ds402::cli::log_level(common, "master") == spdlog::level::err);
    common.log_level.clear();
  }
  {
    ScopedEnv env("SPDLOG_LEVEL", "warn,master=trace");  // spdlog's per-logger form
    CHECK(ds402::cli::log_level(common, "master") == spdlog::level::trace);
    CHECK(ds402::cli::log_level(common, "hub") == spdlog::level::warn);
  }
  {
    ScopedEnv env("SPDLOG_LEVEL", "loud");  // reported on stderr, then ignored
    CHECK(ds402::cli::log_level(common, "master") == spdlog::level::info);
  }
}

TEST_CASE("cli: NO_COLOR turns the log's colours off", "[cli]") {
  const ds402::cli::Common common{"ds402-test"};
  ScopedEnv env("NO_COLOR", "1");
  const auto logger = ds402::cli::make_logger(common, "master");
  REQUIRE(logger->sinks().size() == 1);
  auto* sink =
      dynamic_cast<spdlog::sinks::ansicolor_stderr_sink_mt*>(logger->sinks().front().get());
  REQUIRE(sink != nullptr);
  CHECK_FALSE(sink->should_color());
}

TEST_CASE("cli: whole_number refuses what CLI11 would wrap", "[cli]") {
  const auto check = ds402::cli::whole_number();
  std::string text = "-1";
  CHECK_THAT(check(text), Catch::Contains("is not a whole number"));
  text = "123456789012345678901234";
  CHECK_THAT(check(text), Catch::Contains("from 0 to 18446744073709551615"));
  text = "18446744073709551615";
  CHECK(check(text).empty());
  text = "42";
  CHECK(check(text).empty());
}

TEST_CASE("cli: the completion and man page come from the definition", "[cli]") {
  TestApp t;
  const std::string completion = ds402::cli::bash_completion(t.app, "ds402-test");
  CHECK_THAT(completion, Catch::Contains("complete -F _ds402_test ds402-test"));
  CHECK_THAT(completion, Catch::Matches("[\\s\\S]*\"/run\"\\) words=\"[^\"]*--order[^\"]*--json[\\s\\S]*"));
  CHECK_THAT(completion, !Catch::Contains("--generate-man"));  // hidden options stay hidden
  const std::string man = ds402::cli::man_page(t.app, "ds402-test", ds402::kVersion);
  CHECK_THAT(man, Catch::StartsWith(".TH DS402-TEST 1"));
  CHECK_THAT(man, Catch::Contains(".SS \"ds402\\-test run\""));  // roff: \- is a hyphen
  CHECK_THAT(man, Catch::Contains("\\fB\\-\\-order\\fR"));
}
