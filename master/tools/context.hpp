#pragma once
// What every ds402-master subcommand shares (master/tools/commands/): the
// global options as parsed, the robot, the logger; how results and errors are
// printed; the exit codes; and the Session (executor, bus, master) a command
// runs on.
//
// Exit codes (README "The programs"): 0 success, 2 bad arguments or
// configuration, 3 bus error, 4 missing node, 5 homing failed, 6 device error
// (SDO abort, wrong device, state not reached, two devices on one node-ID), 130 interrupted.

#include <spdlog/logger.h>

#include <atomic>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "canopen/bus.hpp"
#include "cli/conventions.hpp"
#include "canopen/realtime_executor.hpp"
#include "cia402/robot_config.hpp"
#include "kinematics/config.hpp"
#include "master/failure.hpp"
#include "master/master.hpp"

namespace ds402_master {

using json = nlohmann::ordered_json;

enum Exit : int {
  kExitOk = 0,
  kExitBadArguments = 2,
  kExitBusError = 3,
  kExitMissingNode = 4,
  kExitHomingFailed = 5,
  kExitDeviceError = 6,
  kExitInterrupted = 130,
};

/// The global options and what main() made of them.
struct Context {
  ds402::cli::Common cli{"ds402-master"};  ///< --log-level, --json (cli/conventions.hpp)
  std::string command;                     ///< "home-all", "sdo-read": the JSON schema's name
  std::string config_path;
  std::optional<std::string> bus_option;
  bool json = false;
  cia402::RobotSettings robot;
  std::string bus_uri;
  std::shared_ptr<spdlog::logger> logger;
  std::string trace;  ///< home / home-all --trace FILE (master/homing_trace.hpp)
};

/// Set by SIGINT / SIGTERM (install_signal_handlers); a running Session stops.
extern std::atomic<bool> g_interrupted;
void install_signal_handlers();

/// "ds402-master: MESSAGE" on stderr (kept for the --json failure document).
void print_error(const std::string& message);
/// The last message print_error() printed.
const std::string& last_error();
/// One line (or JSON document) on stdout, flushed.
void put(const std::string& line);

/// With --json, the command's document on stdout: "schema"
/// ("ds402-master/<command>/1", docs/JSON.md), "version", then `body`'s keys;
/// for a failure (`code` not 0) "ok": false, "error": `error` and "exit_code".
void put_document(const Context& c, const json& body, int code = kExitOk,
                  const std::string& error = {});
/// Whether a document was put (main() puts a failure document when none was).
bool document_written();

int exit_code_of(master::FailureKind kind, bool homing);
json failure_json(const master::Failure& f);

/// Prints `f` (with --json also `doc` with ok false and the error) and returns its exit code.
int report_failure(const Context& c, const master::Failure& f, bool homing,
                   json doc = json::object());
/// The exit of a command stopped by a signal.
int interrupted(const Context& c);

/// The [kinematics] section of the configuration; warns and falls back to the
/// paper's robot when it has errors.
kinematics::Robot load_kinematics(const Context& c);

/// The executor, the bus and the master of one command.
struct Session {
  canopen::RealTimeExecutor executor;
  std::unique_ptr<canopen::Bus> bus;
  std::unique_ptr<master::Master> master;

  explicit Session(const Context& c);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  /// Starts an operation and runs until its report (nullopt: interrupted by a signal).
  template <class Report, class Start>
  std::optional<Report> run(Start start) {
    std::optional<Report> report;
    start([&](const Report& r) {
      report = r;
      executor.stop();
    });
    while (!report && !g_interrupted.load())
      executor.run();
    return report;
  }
  /// Runs the executor for `d` (or until a signal).
  void run_for(canopen::Duration d) {
    if (!g_interrupted.load())
      executor.run_for(d);
  }
};

}  // namespace ds402_master
