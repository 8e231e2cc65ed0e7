#include "master_cli.hpp"

#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <system_error>
#include <vector>

#include "canopen/bus_uri.hpp"
#include "cli11.hpp"
#include "commands/commands.hpp"
#include "master/defaults.hpp"

namespace ds402_master {

int run(int argc, char** argv) {
  CLI::App app{"ds402-master: bring up, home and read the CiA 402 drives of the robot"};
  app.footer(fmt::format(
      "Bus URIs:\n{}\n\nExit codes: 0 success, 2 bad arguments or configuration, 3 bus error, "
      "4 missing node, 5 homing failed, 6 device error (SDO abort, wrong device, state not "
      "reached), 130 interrupted.",
      canopen::bus_uri_forms()));
  app.require_subcommand(1);
  Context c;
  std::string bus;
  app.add_option(
         "--bus", bus,
         "bus URI (default: [bus] uri of the configuration, else vcan0 if up, else ipc:ds402)")
      ->envname("DS402_BUS");
  c.config_path = master::default_config_path();
  app.add_option("--config", c.config_path, "robot configuration (TOML)")->envname("DS402_CONFIG");
  app.add_flag("--json", c.json, "print one JSON document on stdout");
  app.add_option("--log-level", c.log_level, "trace, debug, info, warn, error, off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));

  std::vector<Command> commands;
  add_scan(app, commands);
  add_status(app, commands);
  add_home(app, commands);
  add_home_all(app, commands);
  add_positions(app, commands);
  add_sdo(app, commands);
  add_nmt(app, commands);
  add_accuracy(app, commands);
  add_trajectory(app, commands);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitBadArguments;
  }

  auto sink = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
  c.logger = std::make_shared<spdlog::logger>("master", sink);
  c.logger->set_level(spdlog::level::from_str(c.log_level));
  c.logger->set_pattern("%H:%M:%S.%e %^%l%$ %v");
  if (!bus.empty())
    c.bus_option = bus;

  try {
    c.robot = cia402::load_robot_settings(c.config_path);
  } catch (const std::exception& e) {
    print_error(fmt::format(
        "{}\n(fix the configuration, or name another with --config FILE / DS402_CONFIG)",
        e.what()));
    return kExitBadArguments;
  }
  c.bus_uri = master::choose_bus_uri(c.bus_option, c.robot);
  install_signal_handlers();

  try {
    for (const auto& command : commands) {
      if (command.app->parsed())
        return command.run(c);
    }
  } catch (const std::invalid_argument& e) {
    print_error(fmt::format("{}\n(check --bus {})", e.what(), c.bus_uri));
    return kExitBadArguments;
  } catch (const std::system_error& e) {
    print_error(fmt::format("bus {}: {}", c.bus_uri, e.what()));
    return kExitBusError;
  } catch (const std::exception& e) {
    print_error(e.what());
    return kExitDeviceError;
  }
  return kExitBadArguments;
}

}  // namespace ds402_master
