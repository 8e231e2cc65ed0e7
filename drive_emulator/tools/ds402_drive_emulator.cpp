// ds402-drive-emulator: the paper's robot as CANopen CiA 402 servo drives on a
// CAN bus, one emulated drive (axis physics, encoder, switches, firmware,
// object dictionary, CiA 301 services) per node.
//
//   ds402-drive-emulator [--bus URI] [--nodes SET] [--config FILE] [--seed N]
//                        [--time-scale X] [--store-dir DIR] [--no-truth]
//                        [--unconfigured] [--hub-max-clients N] [--log-level LEVEL]
//   ds402-drive-emulator --write-eds FILE [--node N] [--config FILE] [--no-truth]
//
// --write-eds writes the EDS of node N (default 1) as a freshly powered-on
// drive of that node presents itself (its PDO mappings and timers included,
// no stored parameters) and exits, without a bus.
//
// Bus: --bus, else the configuration's [bus] uri, else vcan0 when that
// interface is up, else ipc:ds402. On ipc: the emulator serves the hub itself
// when none is running (NAME.sock in canopen::ipc_directory()), for at most
// --hub-max-clients clients; a hub of another process that goes away is
// reconnected to (50 ms, doubling to 2 s), the drives keeping their state (and
// reacting per 0x6007) meanwhile.
//
// Configuration: --config, else DS402_CONFIG, else <prefix>/share/ds402/robot.toml
// beside the installed program, else (from a build tree) the source tree's
// examples/robot.toml: the rule of config/data_files.hpp.
//
// Stored parameters: with --store-dir each drive keeps what "save" to 0x1010
// stores in DIR/node-NN.params (created if missing) and loads it at power-on
// and at every NMT reset; without it the drives do not save.
//
// Unconfigured (CiA 305): --unconfigured starts every drive of --nodes without
// a node-ID, silent but for its LSS slave, whose LSS address is the axis's
// 0x1018 (the serial number its serial_number, else its node-ID); an LSS
// master (`ds402-master lss configure`) gives each its node-ID, and the drive
// then boots (emulator/emulated_robot.hpp).
//
// Truth: each drive serves 0x4000 "Simulation only: axis truth" (the true
// angle and homing error, cia402/objects.hpp); --no-truth leaves it out, so
// that the drives cannot be told from real ones on the bus.
//
// Exit codes: 0 ended by SIGINT/SIGTERM (or the EDS written), 1 the EDS could
// not be generated, 2 bad arguments or configuration (a --store-dir that cannot
// be created and a --write-eds path that cannot be written included), 3 bus
// error.

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "canopen/bus_uri.hpp"
#include "canopen/eds.hpp"
#include "canopen/ipc_hub.hpp"
#include "canopen/realtime_executor.hpp"
#include "canopen/reconnecting_bus.hpp"
#include "canopen/sim_bus.hpp"
#include "canopen/shared_bus.hpp"
#include "canopen/sim_executor.hpp"
#include "canopen/socketcan_bus.hpp"
#include "cli/cli11.hpp"
#include "cli/conventions.hpp"
#include "config/config_table.hpp"
#include "config/data_files.hpp"
#include "emulator/emulated_robot.hpp"
#include "emulator/physics_config.hpp"

namespace {

enum Exit : int { kOk = 0, kFileError = 1, kBadArguments = 2, kBusError = 3 };

constexpr const char* kProgram = "ds402-drive-emulator";

// What a signal handler may touch: both stop() calls are async-signal-safe.
std::atomic<canopen::RealTimeExecutor*> g_executor{nullptr};

extern "C" void on_signal(int) {
  if (auto* ex = g_executor.load()) ex->stop();
}

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

void error(const std::string& message) { std::fprintf(stderr, "%s: %s\n", kProgram, message.c_str()); }

struct Options {
  std::string bus;
  std::string nodes = "1-5";
  std::string config;
  std::string write_eds;
  std::optional<unsigned> eds_node;
  std::string store_dir;
  std::uint64_t seed = 1;
  double time_scale = 1.0;
  bool no_truth = false;
  bool unconfigured = false;
  std::size_t hub_max_clients = canopen::IpcHub::kDefaultMaxClients;
};

std::string default_bus(const emulator::RobotSetup& robot, const std::shared_ptr<spdlog::logger>& log) {
  if (!robot.settings.bus_uri.empty()) return robot.settings.bus_uri;
  if (canopen::SocketCanBus::interface_available("vcan0")) return "vcan0";
  log->info("vcan0 is not available ({}); using ipc:ds402",
            canopen::SocketCanBus::unavailable_reason("vcan0"));
  return "ipc:ds402";
}

int write_eds_file(emulator::EmulatedDrive& drive, const std::string& path) {
  canopen::EdsWriteOptions options;
  options.node_id = drive.node_id();
  options.file_info.file_name = std::filesystem::path(path).filename().string();
  options.file_info.description = "ds402-drive-emulator: CiA 402 servo drive of the paper's robot";
  options.file_info.created_by = kProgram;
  options.vendor_name = "ds402 project (emulated)";
  // The drive configures its PDOs after creating the entries: DefaultValue is that power-on setting.
  options.defaults = canopen::EdsWriteOptions::Defaults::PowerOn;
  options.comments.push_back(fmt::format("Object dictionary of emulated node {} ({}), as it is at power-on.",
                                         drive.node_id(), drive.setup().settings.name));
  std::string text;
  try {
    text = canopen::write_eds(drive.dictionary(), options);
  } catch (const std::invalid_argument& e) {
    error(fmt::format("cannot write the EDS: {}", e.what()));
    return kFileError;
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  if (!out) {
    error(fmt::format("cannot write {}: {}; give a writable path to --write-eds", path,
                      std::error_code(errno, std::generic_category()).message()));
    return kBadArguments;
  }
  spdlog::info("EDS of node {} written to {}", drive.node_id(), path);
  return kOk;
}

// --write-eds: one drive of `node`, freshly built on an in-process bus that
// nobody else reaches and without a parameter file, so the EDS shows the
// drive as it powers on.
int write_eds_and_exit(const emulator::RobotSetup& setup, std::uint8_t node, const Options& o) {
  canopen::SimExecutor executor;
  canopen::SimBus bus(executor);
  emulator::EmulatedDriveOptions drive_options;
  drive_options.seed = o.seed;
  drive_options.truth_objects = !o.no_truth;  // the EDS lists 0x4000 only where the drive serves it
  std::unique_ptr<emulator::EmulatedRobot> robot;
  try {
    robot = std::make_unique<emulator::EmulatedRobot>(
        setup, std::vector<std::uint8_t>{node}, executor, [&](std::uint8_t) { return bus.attach(); },
        spdlog::default_logger(), drive_options);
  } catch (const std::invalid_argument& e) {
    error(e.what());
    return kBadArguments;
  }
  return write_eds_file(robot->drive(node), o.write_eds);
}

int run(const Options& o) {
  auto log = spdlog::default_logger();

  // ---- configuration ----------------------------------------------------------
  std::vector<std::uint8_t> nodes;
  try {
    nodes = emulator::parse_node_set(o.nodes);
  } catch (const std::invalid_argument& e) {
    error(fmt::format("--nodes: {}", e.what()));
    return kBadArguments;
  }
  std::string config_path;
  emulator::RobotSetup setup;
  try {
    config_path = config::robot_config_path(o.config);
    setup = emulator::load_robot_setup(config_path);
  } catch (const config::ConfigError& e) {
    error(fmt::format("bad configuration: {}", e.what()));
    return kBadArguments;
  }
  log->info("configuration {}: {} axes", config_path, setup.drives.size());

  if (o.eds_node && o.write_eds.empty()) {
    error("--node chooses the node whose EDS --write-eds writes; give --write-eds FILE too "
          "(--nodes sets the drives to emulate)");
    return kBadArguments;
  }
  if (!o.write_eds.empty()) {
    const unsigned node = o.eds_node.value_or(1);
    if (!canopen::is_valid_node_id(node)) {
      error(fmt::format("--node {} is not a node-ID: give 1..127", node));
      return kBadArguments;
    }
    return write_eds_and_exit(setup, static_cast<std::uint8_t>(node), o);
  }

  // ---- bus ---------------------------------------------------------------------
  const std::string bus_text = o.bus.empty() ? default_bus(setup, log) : o.bus;
  canopen::BusUri uri;
  try {
    uri = canopen::BusUri::parse(bus_text);
  } catch (const std::invalid_argument& e) {
    error(fmt::format("--bus: {}", e.what()));
    return kBadArguments;
  }
  if (uri.kind == canopen::BusUri::Kind::Sim) {
    error("--bus sim: is an in-process bus that no other program can reach; use ipc:NAME or a SocketCAN interface");
    return kBadArguments;
  }
  std::unique_ptr<canopen::IpcHub> hub;
  if (uri.kind == canopen::BusUri::Kind::Ipc) {
    try {
      canopen::IpcHub::Options hub_options;
      hub_options.socket_path = uri.ipc_path;
      hub_options.max_clients = o.hub_max_clients;
      hub_options.access = uri.ipc_access;
      hub = canopen::IpcHub::serve_if_absent(std::move(hub_options), log);
    } catch (const std::invalid_argument& e) {
      error(fmt::format("--bus {}: {}", uri.display(), e.what()));
      return kBadArguments;
    } catch (const std::system_error& e) {
      error(fmt::format("cannot serve the ipc: hub at {}: {}; check DS402_IPC_DIR and the folder's permissions, "
                        "or start a hub with `ds402-can hub {}`",
                        uri.ipc_path, e.what(), uri.display()));
      return kBusError;
    }
    if (hub) {
      log->info("serving the ipc: hub at {}", uri.ipc_path);
    } else {
      log->info("attaching to the ipc: hub already serving {}", uri.ipc_path);
    }
  }

  // ---- the drives ------------------------------------------------------------------
  canopen::RealTimeExecutor executor;
  emulator::EmulatedDriveOptions drive_options;
  drive_options.seed = o.seed;
  drive_options.time_scale = o.time_scale;
  // At most one wake-up per millisecond and drive: faster physics runs several
  // control cycles per wake-up instead of more wake-ups. In real time (scale
  // 1 or slower) no bound: the drives then skip the cycles in which they
  // stand still (event-driven cycles), and idle drives cost no wake-ups.
  if (o.time_scale > 1.0) drive_options.min_wake_interval = std::chrono::milliseconds(1);
  drive_options.truth_objects = !o.no_truth;
  if (!o.store_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.store_dir, ec);
    if (ec || !std::filesystem::is_directory(o.store_dir)) {
      error(fmt::format("--store-dir {}: cannot create the directory ({}); give a writable directory",
                        o.store_dir, ec ? ec.message() : "a file of that name exists"));
      return kBadArguments;
    }
    drive_options.store_directory = o.store_dir;
  }
  // One connection for all the drives, as one device with several nodes has
  // one CAN controller: the hub (or the kernel) fans each frame out to this
  // process once, not once per node.
  std::unique_ptr<canopen::SharedBus> shared;
  std::unique_ptr<emulator::EmulatedRobot> robot;
  try {
    shared = std::make_unique<canopen::SharedBus>(executor, canopen::open_reconnecting(uri, log));
    const auto attach = [&](std::uint8_t) { return shared->attach(); };
    robot = o.unconfigured ? std::make_unique<emulator::EmulatedRobot>(emulator::EmulatedRobot::Unconfigured{}, setup,
                                                                       nodes, executor, attach, log, drive_options)
                           : std::make_unique<emulator::EmulatedRobot>(setup, nodes, executor, attach, log,
                                                                       drive_options);
  } catch (const std::system_error& e) {
    error(fmt::format("cannot open the bus: {}", e.what()));
    return kBusError;
  } catch (const std::invalid_argument& e) {
    error(e.what());
    return kBadArguments;
  }

  // The bus going away for good (a removed SocketCAN interface) ends the
  // emulator with a bus error. An ipc: hub run by another process that goes
  // away is reconnected to (ReconnectingBus: 50 ms doubling to 2 s); the
  // drives keep their state meanwhile, and react per 0x6007.
  int result = kOk;
  std::function<void()> check_bus = [&] {
    for (const canopen::Bus* endpoint : robot->buses()) {
      const canopen::Bus& bus = *endpoint;
      if (bus.link_state() == canopen::LinkState::Disconnected) {
        const std::string advice =
            uri.kind == canopen::BusUri::Kind::Ipc
                ? fmt::format("the hub went away; start one with `ds402-can hub {}` or let the emulator serve it",
                              uri.display())
                : std::string("the interface was removed; create it again");
        error(fmt::format("{}: {} ({}), then start the emulator again", uri.display(), bus.error().message(),
                          advice));
        result = kBusError;
        executor.stop();
        return;
      }
    }
    executor.schedule_after(std::chrono::milliseconds(200), check_bus);
  };
  executor.schedule_after(std::chrono::milliseconds(200), check_bus);

  robot->power_on();
  if (o.unconfigured) {
    log->info("{} drive(s) on {} waiting for a node-ID (LSS), physics time x{:g}, seed {}; SIGINT or SIGTERM ends",
              robot->unconfigured_count(), uri.display(), o.time_scale, o.seed);
  } else {
    log->info("{} drive(s) on {}, physics time x{:g}, seed {}; SIGINT or SIGTERM ends", robot->drives().size(),
              uri.display(), o.time_scale, o.seed);
  }

  g_executor.store(&executor);
  install_signal_handlers();
  try {
    executor.run();
  } catch (const std::exception& e) {
    g_executor.store(nullptr);
    error(fmt::format("stopped: {}", e.what()));
    return kBusError;
  }
  g_executor.store(nullptr);
  robot.reset();
  shared.reset();
  if (hub) hub->stop();
  log->info("stopped");
  return result;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"ds402-drive-emulator: CiA 402 servo drives of the paper's five-axis robot on a CAN bus"};
  ds402::cli::Common common{kProgram};
  ds402::cli::add_conventions(app, common);
  app.add_option("--bus", o.bus,
                 std::string("the bus (default: the configuration's [bus] uri, else vcan0 if it is up, else "
                             "ipc:ds402). ") +
                     std::string(canopen::bus_uri_forms()));
  app.add_option("--nodes", o.nodes, "node-IDs to emulate, e.g. 1-5 or 1,3,5-7; nodes the configuration does "
                                     "not list get the default axis")
      ->capture_default_str();
  app.add_option("--config", o.config,
                 "robot configuration (default: DS402_CONFIG, else share/ds402/robot.toml beside the installed "
                 "program)");
  app.add_option("--write-eds", o.write_eds,
                 "write the EDS of a freshly powered-on drive (node 1, or --node N) to FILE and exit; no bus");
  app.add_option("--node", o.eds_node, "with --write-eds: the node whose EDS is written (1..127)");
  app.add_option("--store-dir", o.store_dir,
                 "directory of the stored parameters (0x1010 \"save\"), one file per node: DIR/node-NN.params, "
                 "loaded at power-on and NMT reset; created if missing (default: the drives do not save)");
  app.add_option("--seed", o.seed, "seed of the switches' repeatability draws (reproducible runs)")
      ->capture_default_str()
      ->check(ds402::cli::whole_number());
  app.add_option("--time-scale", o.time_scale,
                 "physics time per wall time, 0.001..1000: axis motion, control cycles and homing run this much "
                 "faster; CAN timing (heartbeats, SDO timeouts, PDO timers) stays real-time")
      ->capture_default_str();
  app.add_flag("--unconfigured", o.unconfigured,
               "start the drives without a node-ID: silent until an LSS master (CiA 305) gives each one");
  app.add_flag("--no-truth", o.no_truth,
               "leave out 0x4000 \"Simulation only: axis truth\" (true angle, homing error): the drives then "
               "look like real ones on the bus, and their EDS has no such object");
  app.add_option("--hub-max-clients", o.hub_max_clients,
                 "on ipc:, when the emulator serves the hub: clients it serves at once (one more is refused "
                 "with a message that names this option)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 20))
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return ds402::cli::exit_of_parse_error(app, e, common, argc, argv);
  }
  if (!(o.time_scale >= 0.001 && o.time_scale <= 1000.0)) {
    error(fmt::format("--time-scale {} is out of range: give a factor from 0.001 to 1000 (1 = real time)",
                      o.time_scale));
    return kBadArguments;
  }

  auto logger = ds402::cli::make_logger(common, "emulator");
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
  return run(o);
}
