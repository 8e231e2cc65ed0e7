#include <stdlib.h>
#include <sys/stat.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <string>

#include "config/config_table.hpp"
#include "config/read_file.hpp"
#include "support/config_error_of.hpp"

using config::ConfigError;
using config::ConfigTable;

namespace {

// The message of the ConfigError that `fn` throws.
constexpr auto error_of = [](auto&& fn) { return test_support::config_error_of(fn); };

}  // namespace

TEST_CASE("config: typed values with defaults and ranges", "[config]") {
  auto doc = config::parse_config_string(R"(
gear_ratio = 100
lever_mm = 25.5
name = "x"
[homing]
method = 5
)",
                                         "robot.toml");
  ConfigTable top(doc, "robot.toml", "");
  CHECK(top.number("gear_ratio", 1.0, 1.0, 1000.0) == 100.0);  // integer accepted as number
  CHECK(top.number("lever_mm", 0.0, 0.0, 1000.0) == 25.5);
  CHECK(top.number("absent", 7.0) == 7.0);
  CHECK(top.string("name", "") == "x");
  auto homing = top.table("homing");
  REQUIRE(homing);
  CHECK(homing->integer("method", 0, -128, 127) == 5);
  CHECK(homing->path() == "homing");
  CHECK_NOTHROW(homing->finish());
  CHECK_NOTHROW(top.finish());
}

TEST_CASE("config: errors name the file, line, key and the allowed range", "[config]") {
  auto doc = config::parse_config_string("a = 1\n[axis]\nnode = 200\nkind = \"servo\"\n", "robot.toml");
  ConfigTable top(doc, "robot.toml", "");
  auto axis = top.table("axis");
  REQUIRE(axis);
  CHECK(error_of([&] { axis->integer("node", 1, 1, 127); }) ==
        "robot.toml:3: axis.node: 200 is out of range; allowed: 1 to 127");
  CHECK(error_of([&] { axis->choice("kind", "drive", {"drive", "stepper"}); }) ==
        "robot.toml:4: axis.kind: \"servo\" is not allowed; allowed: drive, stepper");
  CHECK(error_of([&] { axis->number("kind", 0.0); }) == "robot.toml:4: axis.kind: must be a number");
  CHECK(error_of([&] { axis->required_number("lever", 0, 1); }).find("axis.lever: is required") != std::string::npos);
}

TEST_CASE("config: unknown keys are refused so a typo never falls back to a default", "[config]") {
  auto doc = config::parse_config_string("gear_ratio = 100\ngear_raito = 50\n", "robot.toml");
  ConfigTable top(doc, "robot.toml", "");
  top.number("gear_ratio", 1.0);
  auto message = error_of([&] { top.finish(); });
  CHECK(message.find("robot.toml:2: gear_raito: unknown key") == 0);

  ConfigTable again(doc, "robot.toml", "");
  again.number("gear_ratio", 1.0);
  again.ignore("gear_raito");
  CHECK_NOTHROW(again.finish());
}

TEST_CASE("config: arrays of tables get indexed paths", "[config]") {
  auto doc = config::parse_config_string("[[axis]]\nnode = 1\n[[axis]]\nnode = 0\n", "robot.toml");
  ConfigTable top(doc, "robot.toml", "");
  auto axes = top.tables("axis");
  REQUIRE(axes.size() == 2);
  CHECK(axes[0].integer("node", 0, 1, 127) == 1);
  CHECK(error_of([&] { axes[1].integer("node", 0, 1, 127); }) ==
        "robot.toml:4: axis[1].node: 0 is out of range; allowed: 1 to 127");
}

TEST_CASE("config: syntax errors and missing files are ConfigErrors with a line", "[config]") {
  CHECK(error_of([] { config::parse_config_string("a = [1,\n", "bad.toml"); }).find("bad.toml:") == 0);
  CHECK(error_of([] { config::parse_config_file("/nonexistent/robot.toml"); }).find("/nonexistent/robot.toml") ==
        0);
}

TEST_CASE("config: one error type names the place, the key and what to do", "[config]") {
  const ConfigError keyed("robot.toml", 14, "axis[2].homing.method", "15 is a reserved homing method");
  CHECK(std::string(keyed.what()) == "robot.toml:14: axis[2].homing.method: 15 is a reserved homing method");
  CHECK(keyed.message() == "15 is a reserved homing method");
  const ConfigError with_column("robot.toml", 18, "kinematics.joint[4].a", "must be a number", 3);
  CHECK(std::string(with_column.what()) == "robot.toml:18:3: kinematics.joint[4].a: must be a number");
  const ConfigError no_place("/etc/robot.toml", 0, "", "cannot be read");
  CHECK(std::string(no_place.what()) == "/etc/robot.toml: cannot be read");
  CHECK(no_place.to_string() == no_place.what());

  const auto syntax = error_of([] { config::parse_config_string("[axis]\nnode = \n", "bad.toml"); });
  CHECK_THAT(syntax, Catch::StartsWith("bad.toml:2:") && Catch::Contains("not valid TOML"));
  const auto missing = error_of([] { config::parse_config_file("/nonexistent/robot.toml"); });
  CHECK_THAT(missing, Catch::Contains("cannot be read") && Catch::Contains("--config"));
}

TEST_CASE("config: read_regular_file refuses a directory, a FIFO, a device and a file over its limit, bounded",
          "[config]") {
  char dir_template[] = "/tmp/ds402-read-file-XXXXXX";
  REQUIRE(::mkdtemp(dir_template) != nullptr);
  const std::filesystem::path dir = dir_template;
  std::string contents;
  std::string why;

  const auto small = dir / "robot.toml";
  { std::ofstream(small) << "[[axis]]\nnode = 1\n"; }
  REQUIRE(config::read_regular_file(small, 64, contents, why));
  CHECK(contents == "[[axis]]\nnode = 1\n");

  CHECK_FALSE(config::read_regular_file(dir, 64, contents, why));
  CHECK(why == "is a directory");
  const auto fifo = dir / "fifo";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  CHECK_FALSE(config::read_regular_file(fifo, 64, contents, why));  // not waited on: no writer ever comes
  CHECK(why == "is a FIFO, not a regular file");
  CHECK_FALSE(config::read_regular_file("/dev/zero", 64, contents, why));  // never read without end
  CHECK(why == "is a character device, not a regular file");
  CHECK_FALSE(config::read_regular_file(small, 8, contents, why));
  CHECK(why == "is larger than 8 bytes (18 bytes)");
  CHECK(contents.empty());
  CHECK_FALSE(config::read_regular_file(dir / "missing.toml", 64, contents, why));
  CHECK(why == "cannot be read: No such file or directory");

  // The configuration reader uses it: a 5 MiB robot.toml is refused before it is parsed.
  const auto huge = dir / "huge.toml";
  { std::ofstream(huge) << std::string(5u << 20, '#'); }
  const auto message = error_of([&] { config::parse_config_file(huge.string()); });
  CHECK_THAT(message, Catch::Contains("is larger than 4 MiB (5242880 bytes)") && Catch::Contains("--config"));

  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}
