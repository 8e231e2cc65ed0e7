#include "context.hpp"

#include "canopen/reconnecting_bus.hpp"

#include <signal.h>

#include <cstdio>

#include "canopen/bus_uri.hpp"
#include "kinematics/robot.hpp"

namespace ds402_master {

namespace {

// What the signal handler may touch: an atomic store and the executor's
// async-signal-safe stop().
std::atomic<canopen::RealTimeExecutor*> g_executor{nullptr};

extern "C" void on_signal(int) {
  g_interrupted.store(true);
  if (auto* ex = g_executor.load())
    ex->stop();
}

}  // namespace

std::atomic<bool> g_interrupted{false};

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

namespace {
std::string g_last_error;
bool g_document_written = false;
}  // namespace

void print_error(const std::string& message) {
  g_last_error = message;
  std::fprintf(stderr, "ds402-master: %s\n", message.c_str());
}

const std::string& last_error() { return g_last_error; }

void put_document(const Context& c, const json& body, int code, const std::string& error) {
  json doc = ds402::cli::document(c.cli, c.command);
  for (const auto& [key, value] : body.items())
    doc[key] = value;
  if (code != kExitOk) {
    doc["ok"] = false;
    doc["error"] = error;
    doc["exit_code"] = code;
  }
  put(doc.dump(2));
  g_document_written = true;
}

bool document_written() { return g_document_written; }

void put(const std::string& line) {
  std::fwrite(line.data(), 1, line.size(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}

int exit_code_of(master::FailureKind kind, bool homing) {
  using master::FailureKind;
  switch (kind) {
    case FailureKind::None:
      return kExitOk;
    case FailureKind::BusError:
      return kExitBusError;
    case FailureKind::MissingNode:
      return kExitMissingNode;
    case FailureKind::BadArgument:
      return kExitBadArguments;
    case FailureKind::DuplicateNode:
      return kExitDeviceError;
    case FailureKind::HomingError:
    case FailureKind::HomingTimeout:
    case FailureKind::HomingInterrupted:
    case FailureKind::Halted:
    case FailureKind::NodeReset:
    case FailureKind::NodeLost:
      return kExitHomingFailed;
    default:
      return homing ? kExitHomingFailed : kExitDeviceError;
  }
}

json failure_json(const master::Failure& f) {
  if (!f)
    return nullptr;
  return json{{"kind", master::to_string(f.kind)},
              {"node", f.node},
              {"message", f.message},
              {"hint", f.hint}};
}

int report_failure(const Context& c, const master::Failure& f, bool homing, json doc) {
  const int code = exit_code_of(f.kind, homing);
  if (c.json) {
    doc["failure"] = failure_json(f);
    put_document(c, doc, code, f.text());
  }
  print_error(f.text());
  return code;
}

int interrupted(const Context& c) {
  if (c.json)
    put_document(c, json::object(), kExitInterrupted, "interrupted");
  print_error("interrupted");
  return kExitInterrupted;
}

kinematics::Robot load_kinematics(const Context& c) {
  const auto kin = kinematics::load_robot_config(c.config_path);
  if (kin.ok())
    return *kin.robot;
  for (const auto& e : kin.errors)
    c.logger->warn("{}", e.to_string());
  c.logger->warn("using the paper's robot for the kinematics");
  return kinematics::paper_robot();
}

Session::Session(const Context& c) {
  const auto uri = canopen::BusUri::parse(c.bus_uri);
  bus = canopen::open_reconnecting(uri, c.logger);  // an ipc: hub that restarts is reconnected to
  master::MasterOptions options;
  options.expected_identity = master::expected_identities(c.robot);  // 0x1018 keys of the axes
  // This program runs without real-time priority, on machines it shares: a
  // stall of a few hundred ms must not read as a dead master, so the drives
  // wait 10 heartbeat periods, not the library's 3.
  options.drive_heartbeat_consumer_ms = 1000;
  master = std::make_unique<master::Master>(executor, *bus, c.robot, options, c.logger);
  g_executor.store(&executor);
}

// A command that ends on purpose hands the drives back (Master::release: they
// stop consuming the master's heartbeat); one ended by a signal, or a killed
// process, leaves them to their 0x6007 reaction.
Session::~Session() {
  if (!g_interrupted.load()) {
    try {
      bool released = false;
      master->release([&](const master::Failure&) {
        released = true;
        executor.stop();
      });
      const auto deadline = executor.now() + std::chrono::seconds(1);
      while (!released && !g_interrupted.load() && executor.now() < deadline)
        executor.run_for(deadline - executor.now());
    } catch (const std::exception& e) {
      print_error(fmt::format("while handing the drives back: {}", e.what()));
    }
  }
  g_executor.store(nullptr);
}

}  // namespace ds402_master
