#include "master_cli.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <system_error>
#include <vector>

#include "canopen/bus_uri.hpp"
#include "cli/cli11.hpp"
#include "cli/conventions.hpp"
#include "commands/commands.hpp"
#include "config/data_files.hpp"
#include "master/defaults.hpp"

namespace ds402_master {

namespace {

/// "home-all", "sdo-read": the parsed subcommand's path, for the JSON schema's name.
std::string command_name(const CLI::App& app) {
  std::string name;
  for (const CLI::App* sub = &app; !sub->get_subcommands().empty();) {
    sub = sub->get_subcommands().front();
    name += (name.empty() ? "" : "-") + sub->get_name();
  }
  return name;
}

int run_parsed(Context& c, const std::vector<Command>& commands, const std::string& bus);

}  // namespace

int run(int argc, char** argv) {
  CLI::App app{"ds402-master: bring up, home and read the CiA 402 drives of the robot"};
  app.footer(fmt::format(
      "Bus URIs:\n{}\n\nExit codes: 0 success, 2 bad arguments or configuration, 3 bus error, "
      "4 missing node, 5 homing failed, 6 device error (SDO abort, wrong device, state not "
      "reached, two devices on one node-ID), 130 interrupted.",
      canopen::bus_uri_forms()));
  app.require_subcommand(1);
  Context c;
  ds402::cli::add_conventions(app, c.cli);
  std::string bus;
  app.add_option(
         "--bus", bus,
         "bus URI (default: [bus] uri of the configuration, else vcan0 if up, else ipc:ds402)")
      ->envname("DS402_BUS");
  app.add_option("--config", c.config_path,
                 "robot configuration (TOML; default: DS402_CONFIG, else share/ds402/robot.toml "
                 "beside the installed program)");
  ds402::cli::add_json_flag(app, c.cli, "print one JSON document on stdout, on failure too");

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
  add_move(app, commands);
  add_lss(app, commands);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return ds402::cli::exit_of_parse_error(app, e, c.cli, argc, argv);
  }
  c.json = c.cli.json;
  c.command = command_name(app);
  const int code = run_parsed(c, commands, bus);
  // With --json stdout is never empty: a failure that printed only a message
  // (bad arguments, configuration, bus) still gives its document.
  if (c.json && code != kExitOk && !document_written())
    put(ds402::cli::failure_document(c.cli, last_error(), code).dump(2));
  return code;
}

namespace {

int run_parsed(Context& c, const std::vector<Command>& commands, const std::string& bus) {
  c.logger = ds402::cli::make_logger(c.cli, "master");
  c.logger->set_pattern("%H:%M:%S.%e %^%l%$ %v");
  if (!bus.empty())
    c.bus_option = bus;

  try {
    c.config_path = config::robot_config_path(c.config_path);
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

}  // namespace

}  // namespace ds402_master
