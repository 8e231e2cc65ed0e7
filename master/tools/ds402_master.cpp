// ds402-master: bring up, home and read the drives of the robot.
//
//   ds402-master [--bus URI] [--config FILE] [--json] [--log-level L] COMMAND
//     scan [--nodes SET] [--timeout MS]      which nodes answer (0x1000, 0x1018, 0x1008)
//     status                                 CiA 402 state, mode, position, error of each axis
//     home AXIS | --node N [--method M] [--timeout S] [--touch-probe [--direction D]]
//     home-all [--order ORDER] [--method M] [--touch-probe]  the paper's F8
//     positions                              from the TPDOs, no SDO
//     sdo read NODE INDEX[:SUB] [--type T]
//     sdo write NODE INDEX[:SUB] VALUE [--type T]
//     nmt start|stop|preop|reset|reset-comm NODE|all
//     accuracy [--reference POINT]           homing error (truth) -> tool error along the trajectory
//     trajectory [--home] [--points LIST] [--repeat N] [--mode pp|csp] [--csv F] [--plot F.png]
//
// Exit codes (kExit* below): 0 success, 2 bad arguments or configuration,
// 3 bus error, 4 missing node, 5 homing failed, 6 device error (SDO abort,
// wrong device, state not reached, two devices on one node-ID), 130 interrupted.

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

// GCC 12 reports a false -Wnull-dereference inside CLI11's own string helpers
// (CLI::detail::split, inlined into this file); the pragma covers that header only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <CLI/CLI.hpp>
#pragma GCC diagnostic pop
#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <nlohmann/json.hpp>

#include "canopen/bus_uri.hpp"
#include "canopen/od_communication.hpp"
#include "canopen/realtime_executor.hpp"
#include "canopen/reconnecting_bus.hpp"
#include "cia402/config_table.hpp"
#include "cia402/objects.hpp"
#include "kinematics/config.hpp"
#include "kinematics/error_propagation.hpp"
#include "kinematics/forward.hpp"
#include "kinematics/trajectory.hpp"
#include "master/defaults.hpp"
#include "master/drive_errors.hpp"
#include "master/homing_plan.hpp"
#include "master/master.hpp"
#include "master/trajectory.hpp"
#include "plcopen_command.hpp"
#include "progress_display.hpp"
#include "trajectory_command.hpp"

namespace {

using json = nlohmann::ordered_json;
using namespace std::chrono_literals;

enum Exit : int {
  kExitOk = 0,
  kExitBadArguments = 2,
  kExitBusError = 3,
  kExitMissingNode = 4,
  kExitHomingFailed = 5,
  kExitDeviceError = 6,
  kExitInterrupted = 130,
};

std::atomic<canopen::RealTimeExecutor*> g_executor{nullptr};
std::atomic<bool> g_interrupted{false};

extern "C" void on_signal(int) {
  g_interrupted.store(true);
  if (auto* ex = g_executor.load())
    ex->stop();
}

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

struct Context {
  std::string config_path;
  std::optional<std::string> bus_option;
  bool json = false;
  std::string log_level = "info";
  cia402::RobotSettings robot;
  std::string bus_uri;
  std::shared_ptr<spdlog::logger> logger;
};

void print_error(const std::string& message) {
  std::fprintf(stderr, "ds402-master: %s\n", message.c_str());
}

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

/// The executor, the bus and the master of one command.
struct Session {
  canopen::RealTimeExecutor executor;
  std::unique_ptr<canopen::Bus> bus;
  std::unique_ptr<master::Master> master;

  explicit Session(const Context& c) {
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
  ~Session() {
    if (!g_interrupted.load()) {
      try {
        bool released = false;
        master->release([&](const master::Failure&) {
          released = true;
          executor.stop();
        });
        const auto deadline = executor.now() + 1s;
        while (!released && !g_interrupted.load() && executor.now() < deadline)
          executor.run_for(deadline - executor.now());
      } catch (const std::exception& e) {
        print_error(fmt::format("while handing the drives back: {}", e.what()));
      }
    }
    g_executor.store(nullptr);
  }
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

// ---- numbers in arguments --------------------------------------------------------

std::optional<std::uint64_t> parse_unsigned(std::string text, int base) {
  if (base == 16 && (text.rfind("0x", 0) == 0 || text.rfind("0X", 0) == 0))
    text = text.substr(2);
  if (base == 10 && (text.rfind("0x", 0) == 0 || text.rfind("0X", 0) == 0)) {
    text = text.substr(2);
    base = 16;
  }
  std::uint64_t v = 0;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), v, base);
  if (text.empty() || ec != std::errc{} || p != text.data() + text.size())
    return std::nullopt;
  return v;
}

struct ObjectAddress {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
};

/// "6060", "0x6060", "6099:1", "0x6099:0x02": the index in hex, the sub-index decimal (or 0x hex).
std::optional<ObjectAddress> parse_address(const std::string& text) {
  const auto colon = text.find(':');
  const auto index = parse_unsigned(text.substr(0, colon), 16);
  if (!index || *index > 0xFFFF)
    return std::nullopt;
  std::uint64_t sub = 0;
  if (colon != std::string::npos) {
    const auto s = parse_unsigned(text.substr(colon + 1), 10);
    if (!s || *s > 0xFF)
      return std::nullopt;
    sub = *s;
  }
  return ObjectAddress{static_cast<std::uint16_t>(*index), static_cast<std::uint8_t>(sub)};
}

std::optional<std::uint8_t> parse_node(const cia402::RobotSettings& robot,
                                       const std::string& text) {
  if (const auto* a = master::find_axis(robot, text))
    return a->node;
  const auto v = parse_unsigned(text, 10);
  if (!v || *v < 1 || *v > 127)
    return std::nullopt;
  return static_cast<std::uint8_t>(*v);
}

// ---- SDO values ------------------------------------------------------------------

struct ValueType {
  std::string name;
  std::size_t size;  // 0: variable (string / bytes)
  bool is_signed;
  bool is_real;
  bool is_string;
};

const std::vector<ValueType>& value_types() {
  static const std::vector<ValueType> types = {
      {"u8", 1, false, false, false},  {"u16", 2, false, false, false},
      {"u32", 4, false, false, false}, {"u64", 8, false, false, false},
      {"i8", 1, true, false, false},   {"i16", 2, true, false, false},
      {"i32", 4, true, false, false},  {"i64", 8, true, false, false},
      {"f32", 4, true, true, false},   {"f64", 8, true, true, false},
      {"str", 0, false, false, true},  {"bytes", 0, false, false, false},
  };
  return types;
}

const ValueType* find_type(const std::string& name) {
  for (const auto& t : value_types()) {
    if (t.name == name)
      return &t;
  }
  return nullptr;
}

std::string type_names() {
  std::string s;
  for (const auto& t : value_types())
    s += (s.empty() ? "" : ", ") + t.name;
  return s;
}

std::string hex_bytes(std::span<const std::uint8_t> data) {
  std::string s;
  for (const auto b : data)
    s += fmt::format("{}{:02X}", s.empty() ? "" : " ", b);
  return s;
}

/// The value in words: by type when given, else by size (1/2/4/8 bytes: unsigned, with hex).
json decode_value(std::span<const std::uint8_t> data, const ValueType* type, std::string& text) {
  const auto le = [&] { return canopen::load_le(data.data(), data.size()); };
  if (type != nullptr && type->is_string) {
    text = std::string(data.begin(), data.end());
    return text;
  }
  const bool fixed = data.size() == 1 || data.size() == 2 || data.size() == 4 || data.size() == 8;
  if (type != nullptr && type->size == 0) {
    text = hex_bytes(data);
    return text;
  }
  if (type != nullptr && type->size != data.size()) {
    text = fmt::format("{} ({} bytes received, {} is {} bytes)", hex_bytes(data), data.size(),
                       type->name, type->size);
    return hex_bytes(data);
  }
  if (!fixed) {
    const bool printable =
        std::all_of(data.begin(), data.end(), [](std::uint8_t c) { return c >= 0x20 && c < 0x7F; });
    text = printable && !data.empty() ? fmt::format("\"{}\"", std::string(data.begin(), data.end()))
                                      : hex_bytes(data);
    return printable ? json(std::string(data.begin(), data.end())) : json(hex_bytes(data));
  }
  if (type != nullptr && type->is_real) {
    const double v = data.size() == 4 ? static_cast<double>(canopen::decode<float>(data.data()))
                                      : canopen::decode<double>(data.data());
    text = fmt::format("{}", v);
    return v;
  }
  if (type != nullptr && type->is_signed) {
    const std::int64_t v = canopen::load_le_signed(data.data(), data.size());
    text = fmt::format("{} (0x{:0{}X})", v, le(), data.size() * 2);
    return v;
  }
  const std::uint64_t v = le();
  text = fmt::format("0x{:0{}X} ({})", v, data.size() * 2, v);
  return v;
}

/// Encodes `value` as `type` (nullptr: `size` bytes, signed if it starts with '-').
std::optional<std::vector<std::uint8_t>> encode_value(const std::string& value,
                                                      const ValueType* type, std::size_t size,
                                                      std::string& error) {
  if (type != nullptr && type->is_string)
    return std::vector<std::uint8_t>(value.begin(), value.end());
  if (type != nullptr && type->size == 0) {
    std::vector<std::uint8_t> bytes;
    std::string digits;
    for (const char c : value) {
      if (c != ' ' && c != ':')
        digits.push_back(c);
    }
    if (digits.size() % 2 != 0) {
      error = fmt::format("\"{}\" is not a byte string; write hex bytes, e.g. \"01 02 0A\"", value);
      return std::nullopt;
    }
    for (std::size_t i = 0; i < digits.size(); i += 2) {
      const auto b = parse_unsigned(digits.substr(i, 2), 16);
      if (!b) {
        error =
            fmt::format("\"{}\" is not a byte string; write hex bytes, e.g. \"01 02 0A\"", value);
        return std::nullopt;
      }
      bytes.push_back(static_cast<std::uint8_t>(*b));
    }
    return bytes;
  }
  const std::size_t n = type != nullptr ? type->size : size;
  std::vector<std::uint8_t> out(n);
  if (type != nullptr && type->is_real) {
    double v = 0;
    try {
      v = std::stod(value);
    } catch (const std::exception&) {
      error = fmt::format("\"{}\" is not a number", value);
      return std::nullopt;
    }
    if (n == 4)
      canopen::encode(static_cast<float>(v), out.data());
    else
      canopen::encode(v, out.data());
    return out;
  }
  const bool negative = !value.empty() && value[0] == '-';
  const auto magnitude = parse_unsigned(negative ? value.substr(1) : value, 10);
  if (!magnitude) {
    error = fmt::format("\"{}\" is not an integer (decimal, or hex with 0x)", value);
    return std::nullopt;
  }
  const unsigned bits = static_cast<unsigned>(8 * n);
  const bool is_signed = negative || (type != nullptr && type->is_signed);
  if (is_signed) {
    const std::int64_t limit_hi = bits == 64 ? INT64_MAX : (std::int64_t{1} << (bits - 1)) - 1;
    const std::uint64_t limit_lo =
        bits == 64 ? std::uint64_t{1} << 63 : std::uint64_t{1} << (bits - 1);
    if ((negative && *magnitude > limit_lo) ||
        (!negative && *magnitude > static_cast<std::uint64_t>(limit_hi))) {
      error = fmt::format("{} does not fit a signed {}-bit value", value, bits);
      return std::nullopt;
    }
    const std::uint64_t raw = negative ? ~*magnitude + 1 : *magnitude;
    canopen::store_le(raw, out.data(), n);
    return out;
  }
  if (bits < 64 && *magnitude >> bits != 0) {
    error = fmt::format("{} does not fit an unsigned {}-bit value", value, bits);
    return std::nullopt;
  }
  canopen::store_le(*magnitude, out.data(), n);
  return out;
}

// ---- commands ----------------------------------------------------------------------

int report_failure(const Context& c, const master::Failure& f, bool homing,
                   json doc = json::object()) {
  if (c.json) {
    doc["ok"] = false;
    doc["error"] = failure_json(f);
    put(doc.dump(2));
  }
  print_error(f.text());
  return exit_code_of(f.kind, homing);
}

int interrupted(const Context& c) {
  if (c.json)
    put(json{{"ok", false}, {"error", "interrupted"}}.dump(2));
  print_error("interrupted");
  return kExitInterrupted;
}

std::string identity_text(const canopen::od::Identity& id) {
  return fmt::format("vendor 0x{:08X} product 0x{:08X} revision 0x{:08X} serial 0x{:08X}",
                     id.vendor_id, id.product_code, id.revision_number, id.serial_number);
}

int cmd_scan(const Context& c, const std::string& node_set, int timeout_ms) {
  std::vector<std::uint8_t> nodes;
  if (!node_set.empty()) {
    // "1-5" or "1,3,7": the same syntax as the emulator's --nodes.
    std::string part;
    const auto flush = [&]() -> bool {
      if (part.empty())
        return false;
      const auto dash = part.find('-');
      const auto lo = parse_unsigned(part.substr(0, dash), 10);
      const auto hi = dash == std::string::npos ? lo : parse_unsigned(part.substr(dash + 1), 10);
      if (!lo || !hi || *lo < 1 || *hi > 127 || *lo > *hi)
        return false;
      for (auto n = *lo; n <= *hi; ++n)
        nodes.push_back(static_cast<std::uint8_t>(n));
      part.clear();
      return true;
    };
    for (const char ch : node_set + ",") {
      if (ch == ',') {
        if (!flush()) {
          print_error(fmt::format("--nodes \"{}\": write node-IDs 1..127 as \"1-5\" or \"1,3,7\"",
                                  node_set));
          return kExitBadArguments;
        }
      } else {
        part.push_back(ch);
      }
    }
  }
  Session s(c);
  const auto found = s.run<std::vector<master::ScanEntry>>(
      [&](auto done) { s.master->scan(nodes, std::chrono::milliseconds(timeout_ms), done); });
  if (!found)
    return interrupted(c);
  json doc = json::array();
  for (const auto& e : *found) {
    const auto* axis = c.robot.axis_by_node(e.node);
    json j{{"node", e.node},
           {"axis", axis != nullptr ? json(axis->name) : json(nullptr)},
           {"device_type", fmt::format("0x{:08X}", e.device_type)},
           {"device_name", e.device_name}};
    j["duplicate"] = e.duplicate.empty() ? json(nullptr) : json(e.duplicate);
    if (e.identity) {
      j["identity"] = {{"vendor_id", e.identity->vendor_id},
                       {"product_code", e.identity->product_code},
                       {"revision_number", e.identity->revision_number},
                       {"serial_number", e.identity->serial_number}};
    }
    doc.push_back(j);
    if (!c.json) {
      put(fmt::format(
          "node {:3}  {:6}  device type 0x{:08X}{}  {}  \"{}\"", e.node,
          axis != nullptr ? axis->name : "-", e.device_type,
          e.device_type == cia402::od::kDeviceTypeServoDrive ? " (CiA 402 servo drive)" : "",
          e.identity ? identity_text(*e.identity) : "identity unreadable", e.device_name));
      if (!e.duplicate.empty())
        put(fmt::format("node {}: two devices answer ({})", e.node, e.duplicate));
    }
  }
  const auto duplicates = std::count_if(found->begin(), found->end(),
                                        [](const auto& e) { return !e.duplicate.empty(); });
  std::vector<std::string> missing;
  for (const auto& a : c.robot.axes) {
    if (std::none_of(found->begin(), found->end(),
                     [&](const auto& e) { return e.node == a.node; })) {
      missing.push_back(fmt::format("node {} ({})", a.node, a.name));
    }
  }
  if (c.json)
    put(json{{"ok", missing.empty() && duplicates == 0}, {"nodes", doc}}.dump(2));
  else
    put(fmt::format("{} node(s) answered", found->size()));
  if (duplicates > 0) {
    print_error(fmt::format("{} node-ID(s) answered by two devices; give each device its own "
                            "node-ID (the drive's setting, or LSS)",
                            duplicates));
    return kExitDeviceError;
  }
  if (!missing.empty()) {
    print_error(fmt::format("configured but silent: {}; check their power, node-IDs and the bus {}",
                            fmt::join(missing, ", "), c.bus_uri));
    return kExitMissingNode;
  }
  return kExitOk;
}

/// Listens for `d` so that heartbeats and TPDOs are heard.
void listen_for(Session& s, canopen::Duration d) {
  s.master->listen();
  s.run_for(d);
}

int cmd_status(const Context& c) {
  Session s(c);
  listen_for(s, 250ms);
  const auto status =
      s.run<std::vector<master::NodeStatus>>([&](auto done) { s.master->status(done); });
  if (!status)
    return interrupted(c);
  json doc = json::array();
  master::Failure first;
  for (const auto& n : *status) {
    if (n.failure && !first)
      first = n.failure;
    json j{{"node", n.node}, {"axis", n.axis}, {"answered", n.answered}};
    if (n.answered) {
      j["statusword"] = fmt::format("0x{:04X}", n.statusword);
      j["state"] = n.state ? std::string(cia402::to_string(*n.state)) : "unknown";
      j["mode"] = n.mode_display;
      j["homed"] = n.homed;
      j["position_counts"] = n.position_counts;
      j["position_deg"] = n.position_deg;
      j["error_code"] = fmt::format("0x{:04X}", n.error_code);
      j["error"] = n.error_text;
    }
    j["nmt"] = n.nmt_state ? json(std::string(canopen::to_string(*n.nmt_state))) : json(nullptr);
    if (n.failure)
      j["failure"] = failure_json(n.failure);
    doc.push_back(j);
    if (!c.json) {
      if (!n.answered) {
        put(fmt::format("{:6} node {:3}  no answer: {}", n.axis, n.node, n.failure.text()));
        continue;
      }
      put(fmt::format(
          "{:6} node {:3}  {:22}  sw 0x{:04X}  mode {:2}  {}  {:>11} counts  {:>10.4f} deg  NMT {} "
          " "
          "error {}",
          n.axis, n.node, n.state ? cia402::to_string(*n.state) : "unknown", n.statusword,
          n.mode_display, n.homed ? "homed    " : "not homed", n.position_counts, n.position_deg,
          n.nmt_state ? canopen::to_string(*n.nmt_state) : "no heartbeat", n.error_text));
    }
  }
  if (c.json)
    put(json{{"ok", !first}, {"axes", doc}}.dump(2));
  if (first) {
    print_error(first.text());
    return exit_code_of(first.kind, false);
  }
  return kExitOk;
}

json home_json(const master::AxisHomeReport& r) {
  json j{{"node", r.node},
         {"axis", r.axis},
         {"procedure", r.procedure},
         {"method", r.method},
         {"complete", r.complete},
         {"message", r.summary()},
         {"duration_s", std::chrono::duration<double>(r.duration).count()},
         {"timeout_s", std::chrono::duration<double>(r.timeout).count()}};
  if (r.complete) {
    j["home_offset_counts"] = r.home_offset_counts;
    j["home_offset_deg"] = r.home_offset_deg;
    j["position_counts"] = r.position_counts;
    j["position_deg"] = r.position_deg;
    if (r.index_distance) {
      j["switch_to_index"] = {{"distance_counts", r.index_distance->distance},
                              {"index_period_counts", r.index_distance->index_period},
                              {"fraction_of_period", r.index_distance->fraction_of_period},
                              {"margin_counts", r.index_distance->margin},
                              {"too_close", r.index_distance->too_close},
                              {"warning", r.index_distance->warning}};
    } else {
      j["switch_to_index"] = nullptr;
    }
  }
  if (r.failure)
    j["error"] = failure_json(r.failure);
  if (!r.fault_text.empty())
    j["fault"] = r.fault_text;
  return j;
}

/// "method  3" (the drive's homing mode), "touch probe" or "PLCopen NAME (execution)".
std::string procedure_text(const master::AxisHomeReport& r) {
  if (r.procedure == "touch probe" || r.procedure.starts_with("PLCopen"))
    return r.procedure;
  return fmt::format("method {:2}", r.method);
}

void print_home(const master::AxisHomeReport& r) {
  if (!r.complete) {
    put(fmt::format("{:6} node {:3}  FAILED  {}  after {:.3f} s: {}", r.axis, r.node,
                    procedure_text(r), std::chrono::duration<double>(r.duration).count(),
                    r.failure.text()));
    return;
  }
  std::string distance = "switch-to-index distance: not measured (method without index)";
  if (r.index_distance) {
    distance =
        fmt::format("switch-to-index distance {} counts ({:.1f} % of the index period)",
                    r.index_distance->distance, 100.0 * r.index_distance->fraction_of_period);
  }
  put(fmt::format(
      "{:6} node {:3}  Home complete  {}  {:.3f} s  home {} counts = {:.4f} deg  now at "
      "{} "
      "counts = {:.4f} deg  {}",
      r.axis, r.node, procedure_text(r), std::chrono::duration<double>(r.duration).count(),
      r.home_offset_counts, r.home_offset_deg, r.position_counts, r.position_deg, distance));
  if (r.index_distance && r.index_distance->too_close) {
    put(fmt::format("{:6} node {:3}  WARNING: {}", r.axis, r.node, r.index_distance->warning));
  }
}

/// While homing on a terminal, the live per-axis display (progress_display.hpp)
/// takes the log lines too when stderr is the terminal as well.
class LiveDisplay {
 public:
  LiveDisplay(const Context& c, Session& s, const std::vector<std::uint8_t>& nodes)
      : logger_(c.logger) {
    if (c.json || isatty(STDOUT_FILENO) == 0)
      return;
    display_ = std::make_unique<ds402_master::ProgressDisplay>(*s.master, nodes, stdout);
    if (isatty(STDERR_FILENO) != 0) {
      for (auto& sink : logger_->sinks()) {
        silenced_.emplace_back(sink, sink->level());
        sink->set_level(spdlog::level::off);
      }
      logger_->sinks().push_back(display_->log_sink());
    }
    display_->start();
  }
  ~LiveDisplay() {
    if (!display_)
      return;
    display_->stop();
    auto& sinks = logger_->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), display_->log_sink()), sinks.end());
    for (auto& [sink, level] : silenced_)
      sink->set_level(level);
  }
  LiveDisplay(const LiveDisplay&) = delete;
  LiveDisplay& operator=(const LiveDisplay&) = delete;

 private:
  std::shared_ptr<spdlog::logger> logger_;
  std::unique_ptr<ds402_master::ProgressDisplay> display_;
  std::vector<std::pair<std::shared_ptr<spdlog::sinks::sink>, spdlog::level::level_enum>>
      silenced_;
};

/// Runs `op` and, on a signal, halts the homings and gives the frames time to leave.
template <class Report, class Start>
std::optional<Report> run_homing(const Context& c, Session& s,
                                 const std::vector<std::uint8_t>& nodes, Start start) {
  std::optional<Report> report;
  {
    LiveDisplay display(c, s, nodes);
    report = s.run<Report>(start);
  }
  if (!report) {
    for (const auto n : nodes)
      s.master->halt(n, "interrupted by a signal");
    g_interrupted.store(false);
    s.executor.run_for(200ms);
    g_interrupted.store(true);
  }
  return report;
}

/// --direction: +1, -1, positive, negative (or + / -).
std::optional<int> parse_direction(const std::string& text) {
  if (text == "+1" || text == "1" || text == "+" || text == "positive")
    return 1;
  if (text == "-1" || text == "-" || text == "negative")
    return -1;
  return std::nullopt;
}

/// The touch-probe request for `axis`: the geometry of `method` (3-14), the
/// search direction of --direction if given.
std::optional<master::ProbeHomeRequest> probe_request(const cia402::AxisSettings& axis,
                                                      std::int8_t method,
                                                      std::optional<int> direction) {
  master::ProbeHomeRequest r;
  r.node = axis.node;
  if (const auto g = master::probe_geometry_for_method(method)) {
    r.direction = direction.value_or(g->direction);
    r.switch_rising_edge = g->switch_rising_edge;
    r.final_direction = g->final_direction;
    return r;
  }
  if (!direction)
    return std::nullopt;
  r.direction = *direction;  // near edge, crossed and the index searched in the search direction
  return r;
}

/// home AXIS --plcopen PROCEDURE: the block of plcopen_command.hpp, reported like a homing.
int cmd_home_plcopen(const Context& c, const cia402::AxisSettings& axis, std::optional<int> method,
                     const std::optional<std::string>& direction,
                     const ds402_master::PlcopenOptions& options) {
  std::string error;
  auto request = ds402_master::parse_plcopen(options, direction, method, axis, error);
  if (!request) {
    print_error(error);
    return kExitBadArguments;
  }
  Session s(c);
  const auto up =
      s.run<master::BringUpReport>([&](auto done) { s.master->bring_up({axis.node}, done); });
  if (!up)
    return interrupted(c);
  if (up->failure)
    return report_failure(c, up->failure, false);
  ds402_master::PlcopenHoming homing(*s.master, s.executor, axis, std::move(*request), c.logger);
  const auto r = run_homing<ds402_master::PlcopenOutcome>(
      c, s, {axis.node}, [&](auto done) { homing.start(done); });
  if (!r) {
    homing.interrupt();
    return interrupted(c);
  }
  if (c.json) {
    json j = home_json(r->report);
    j["plcopen"] = ds402_master::plcopen_json(*r);
    put(json{{"ok", r->report.complete}, {"axis", j}}.dump(2));
  } else {
    print_home(r->report);
  }
  if (!r->report.complete)
    return exit_code_of(r->report.failure.kind, true);
  return kExitOk;
}

int cmd_home(const Context& c, const std::string& axis_name, std::optional<int> node_option,
             std::optional<int> method, std::optional<double> timeout_s, bool touch_probe,
             const std::optional<std::string>& direction_text,
             const ds402_master::PlcopenOptions& plcopen) {
  const cia402::AxisSettings* axis = nullptr;
  if (node_option)
    axis = c.robot.axis_by_node(static_cast<std::uint8_t>(*node_option));
  else
    axis = master::find_axis(c.robot, axis_name);
  if (axis == nullptr) {
    print_error(fmt::format("\"{}\" is not an axis of {}; name one of its axes (or --node N)",
                            node_option ? std::to_string(*node_option) : axis_name,
                            c.robot.source));
    return kExitBadArguments;
  }
  if (method && !cia402::is_standard_homing_method(*method)) {
    print_error(fmt::format(
        "--method {} is not a CiA 402 homing method; use 1-14, 17-30, 33-35 or 37", *method));
    return kExitBadArguments;
  }
  if (plcopen.procedure && (touch_probe || timeout_s)) {
    print_error(fmt::format("--plcopen {} takes neither --touch-probe nor --timeout (use "
                            "--execution master, --time-limit S)",
                            *plcopen.procedure));
    return kExitBadArguments;
  }
  if (plcopen.procedure)
    return cmd_home_plcopen(c, *axis, method, direction_text, plcopen);
  if (const auto stray = ds402_master::option_without_procedure(plcopen)) {
    print_error(fmt::format("{} goes with --plcopen PROCEDURE", *stray));
    return kExitBadArguments;
  }
  std::optional<int> direction;
  if (direction_text) {
    direction = parse_direction(*direction_text);
    if (!direction || !touch_probe) {
      print_error(direction ? "--direction goes with --touch-probe"
                            : fmt::format("--direction {}: give +1 (positive) or -1 (negative)",
                                          *direction_text));
      return kExitBadArguments;
    }
  }
  std::optional<master::ProbeHomeRequest> probe;
  if (touch_probe) {
    const auto m = static_cast<std::int8_t>(method.value_or(axis->homing.method));
    probe = probe_request(*axis, m, direction);
    if (!probe) {
      print_error(fmt::format(
          "--touch-probe: method {} of axis {} has no touch-probe form; give --method 3-14 (a "
          "switch + index method) or --direction +1/-1",
          m, axis->name));
      return kExitBadArguments;
    }
  }
  Session s(c);
  const auto up =
      s.run<master::BringUpReport>([&](auto done) { s.master->bring_up({axis->node}, done); });
  if (!up)
    return interrupted(c);
  if (up->failure)
    return report_failure(c, up->failure, false);
  master::HomeRequest request;
  request.node = axis->node;
  if (method)
    request.method = static_cast<std::int8_t>(*method);
  if (timeout_s) {
    request.timeout =
        std::chrono::duration_cast<canopen::Duration>(std::chrono::duration<double>(*timeout_s));
  }
  if (probe)
    probe->timeout = request.timeout;
  const auto r = run_homing<master::AxisHomeReport>(c, s, {axis->node}, [&](auto done) {
    if (probe)
      s.master->home_by_touch_probe(*probe, done);
    else
      s.master->home(request, done);
  });
  if (!r)
    return interrupted(c);
  if (c.json)
    put(json{{"ok", r->complete}, {"axis", home_json(*r)}}.dump(2));
  else
    print_home(*r);
  if (!r->complete)
    return exit_code_of(r->failure.kind, true);
  return kExitOk;
}

int cmd_home_all(const Context& c, const std::optional<std::string>& order,
                 std::optional<int> method, bool touch_probe) {
  std::vector<std::vector<std::uint8_t>> groups;
  try {
    groups = master::home_groups(c.robot, order);
  } catch (const std::invalid_argument& e) {
    print_error(e.what());
    return kExitBadArguments;
  }
  if (method && !cia402::is_standard_homing_method(*method)) {
    print_error(fmt::format(
        "--method {} is not a CiA 402 homing method; use 1-14, 17-30, 33-35 or 37", *method));
    return kExitBadArguments;
  }
  if (touch_probe && method) {
    print_error("home-all --touch-probe takes each axis's configured method (3-14); leave out "
                "--method, or home the axes one by one with `home AXIS --touch-probe --method M`");
    return kExitBadArguments;
  }
  if (touch_probe) {
    for (const auto& a : c.robot.axes) {
      if (!master::probe_geometry_for_method(a.homing.method)) {
        print_error(fmt::format("home-all --touch-probe: axis {} is configured with method {}, "
                                "which has no touch-probe form; configure a switch + index "
                                "method (3-14), or home it with `home {} --touch-probe "
                                "--direction D`",
                                a.name, a.homing.method, a.name));
        return kExitBadArguments;
      }
    }
  }
  Session s(c);
  const auto up = s.run<master::BringUpReport>([&](auto done) { s.master->bring_up({}, done); });
  if (!up)
    return interrupted(c);
  if (up->failure)
    return report_failure(c, up->failure, false);
  std::vector<std::uint8_t> all;
  for (const auto& g : groups)
    all.insert(all.end(), g.begin(), g.end());
  const std::optional<std::int8_t> m =
      method ? std::optional<std::int8_t>(static_cast<std::int8_t>(*method)) : std::nullopt;
  const auto r = run_homing<master::HomeAllReport>(c, s, all, [&](auto done) {
    if (touch_probe)
      s.master->home_all_by_touch_probe(groups, done);
    else
      s.master->home_all(groups, m, done);
  });
  if (!r)
    return interrupted(c);
  if (c.json) {
    json axes = json::array();
    for (const auto& a : r->axes)
      axes.push_back(home_json(a));
    put(json{{"ok", r->complete()},
             {"message", r->complete() ? "Home complete" : r->failure.text()},
             {"duration_s", std::chrono::duration<double>(r->duration).count()},
             {"groups", r->groups},
             {"axes", axes}}
            .dump(2));
  } else {
    for (const auto& a : r->axes)
      print_home(a);
    put(r->complete() ? fmt::format("Home complete ({} axes, {:.3f} s)", r->axes.size(),
                                    std::chrono::duration<double>(r->duration).count())
                      : fmt::format("home-all FAILED: {}", r->failure.text()));
  }
  if (!r->complete())
    return exit_code_of(r->failure.kind, true);
  return kExitOk;
}

struct Reading {
  const cia402::AxisSettings* axis;
  const master::DriveImage* image;
};

/// Listens until every axis has sent TPDO1 and TPDO2, or the loss deadline passes.
std::vector<Reading> read_positions(Session& s, const Context& c, master::Failure& failure) {
  s.master->listen();
  const auto limit = s.master->image().lost_after() + 50ms;
  const auto deadline = s.executor.now() + limit;
  const auto all_seen = [&] {
    for (const auto& a : c.robot.axes) {
      const auto* d = s.master->image().drive(a.node);
      if (d == nullptr || !d->has_position() || !d->has_mode())
        return false;
    }
    return true;
  };
  while (!all_seen() && s.executor.now() < deadline && !g_interrupted.load())
    s.executor.run_for(10ms);
  std::vector<Reading> readings;
  std::vector<std::string> silent;
  for (const auto& a : c.robot.axes) {
    const auto* d = s.master->image().drive(a.node);
    readings.push_back({&a, d});
    if (d == nullptr || !d->has_position())
      silent.push_back(fmt::format("node {} ({})", a.node, a.name));
  }
  if (!silent.empty()) {
    failure = master::Failure{
        master::FailureKind::MissingNode, 0,
        fmt::format("no position TPDO (TPDO2) from {} within {:.3f} s", fmt::join(silent, ", "),
                    std::chrono::duration<double>(limit).count()),
        fmt::format(
            "check that the drives are operational on {} (`ds402-master home-all` brings them up; "
            "`ds402-master status` shows their NMT state)",
            c.bus_uri)};
  }
  return readings;
}

int cmd_positions(const Context& c) {
  Session s(c);
  master::Failure failure;
  const auto readings = read_positions(s, c, failure);
  if (g_interrupted.load())
    return interrupted(c);
  json axes = json::array();
  for (const auto& r : readings) {
    const bool have = r.image != nullptr && r.image->has_position();
    const bool homed = have && r.image->has_mode() &&
                       master::statusword_homed(r.image->statusword, r.image->mode_display);
    json j{{"axis", r.axis->name}, {"node", r.axis->node}};
    if (have) {
      j["position_counts"] = r.image->position_actual;
      j["position_deg"] = r.axis->degrees_of(r.image->position_actual);
      j["homed"] = homed;
      j["statusword"] = fmt::format("0x{:04X}", r.image->statusword);
    } else {
      j["position_counts"] = nullptr;
    }
    axes.push_back(j);
    if (!c.json) {
      if (have) {
        put(fmt::format("{:6} node {:3}  {:>11} counts  {:>10.4f} deg  {}", r.axis->name,
                        r.axis->node, r.image->position_actual,
                        r.axis->degrees_of(r.image->position_actual),
                        homed ? "homed" : "NOT HOMED"));
      } else {
        put(fmt::format("{:6} node {:3}  no TPDO", r.axis->name, r.axis->node));
      }
    }
  }
  if (c.json)
    put(json{{"ok", !failure}, {"axes", axes}, {"error", failure_json(failure)}}.dump(2));
  if (failure) {
    print_error(failure.text());
    return exit_code_of(failure.kind, false);
  }
  return kExitOk;
}

int cmd_sdo(const Context& c, bool write, const std::string& node_text,
            const std::string& address_text, const std::string& value,
            const std::string& type_name) {
  const auto node = parse_node(c.robot, node_text);
  if (!node) {
    print_error(fmt::format("\"{}\" is not a node-ID 1..127 or an axis name", node_text));
    return kExitBadArguments;
  }
  const auto address = parse_address(address_text);
  if (!address) {
    print_error(
        fmt::format("\"{}\" is not an object address; write INDEX[:SUB], the index in hex "
                    "(6041, 0x6041), the sub-index decimal (6099:1)",
                    address_text));
    return kExitBadArguments;
  }
  const ValueType* type = nullptr;
  if (!type_name.empty()) {
    type = find_type(type_name);
    if (type == nullptr) {
      print_error(fmt::format("--type {}: unknown; use one of {}", type_name, type_names()));
      return kExitBadArguments;
    }
  }
  Session s(c);
  const std::string where =
      fmt::format("node {} 0x{:04X}:{:02X}", *node, address->index, address->sub);
  const auto fail = [&](const canopen::SdoResult& r) {
    const std::string hint =
        r.timed_out()
            ? fmt::format("check that node {} is powered and on the bus {}", *node, c.bus_uri)
        : canopen::to_sdo_abort(r.error) == canopen::SdoAbort::LengthMismatch ||
                canopen::to_sdo_abort(r.error) == canopen::SdoAbort::LengthTooHigh ||
                canopen::to_sdo_abort(r.error) == canopen::SdoAbort::LengthTooLow
            ? "give the object's type with --type"
            : "check the index, sub-index and value against the drive's object dictionary";
    master::Failure f{
        r.timed_out() ? master::FailureKind::MissingNode : master::FailureKind::SdoFailed, *node,
        fmt::format("{}: {}", where, r.error.message()), hint};
    return report_failure(c, f, false);
  };
  struct Copy {
    canopen::SdoResult result;
    std::vector<std::uint8_t> data;
  };
  const auto transfer = [&](auto start) -> std::optional<Copy> {
    return s.run<Copy>([&](auto done) {
      start([done](const canopen::SdoResult& r) {
        Copy copy{r, {r.data.begin(), r.data.end()}};
        copy.result.data = {};
        done(copy);
      });
    });
  };
  if (!write) {
    const auto r =
        transfer([&](auto cb) { s.master->sdo_read(*node, address->index, address->sub, cb); });
    if (!r)
      return interrupted(c);
    if (!r->result)
      return fail(r->result);
    std::string text;
    const json v = decode_value(r->data, type, text);
    if (c.json) {
      put(json{{"ok", true},
               {"node", *node},
               {"index", fmt::format("0x{:04X}", address->index)},
               {"sub", address->sub},
               {"value", v},
               {"bytes", hex_bytes(r->data)}}
              .dump(2));
    } else {
      put(fmt::format("{} = {}", where, text));
    }
    return kExitOk;
  }
  // Without --type, the object's own size (read first) decides the encoding.
  std::size_t size = 4;
  if (type == nullptr) {
    const auto r =
        transfer([&](auto cb) { s.master->sdo_read(*node, address->index, address->sub, cb); });
    if (!r)
      return interrupted(c);
    if (r->result && !r->data.empty() && r->data.size() <= 8)
      size = r->data.size();
  }
  std::string error;
  const auto bytes = encode_value(value, type, size, error);
  if (!bytes) {
    print_error(fmt::format("{}: {}", where, error));
    return kExitBadArguments;
  }
  const auto w = transfer(
      [&](auto cb) { s.master->sdo_write(*node, address->index, address->sub, *bytes, cb); });
  if (!w)
    return interrupted(c);
  if (!w->result)
    return fail(w->result);
  if (c.json) {
    put(json{{"ok", true},
             {"node", *node},
             {"index", fmt::format("0x{:04X}", address->index)},
             {"sub", address->sub},
             {"bytes", hex_bytes(*bytes)}}
            .dump(2));
  } else {
    put(fmt::format("{} written: {}", where, hex_bytes(*bytes)));
  }
  return kExitOk;
}

int cmd_nmt(const Context& c, const std::string& command, const std::string& target) {
  static const std::map<std::string, canopen::NmtCommand> kCommands = {
      {"start", canopen::NmtCommand::Start},
      {"stop", canopen::NmtCommand::Stop},
      {"preop", canopen::NmtCommand::EnterPreOperational},
      {"reset", canopen::NmtCommand::ResetNode},
      {"reset-comm", canopen::NmtCommand::ResetCommunication}};
  const auto it = kCommands.find(command);
  if (it == kCommands.end()) {
    print_error(fmt::format("nmt {}: unknown command; use start, stop, preop, reset or reset-comm",
                            command));
    return kExitBadArguments;
  }
  std::uint8_t node = canopen::kNmtAllNodes;
  if (target != "all") {
    const auto n = parse_node(c.robot, target);
    if (!n) {
      print_error(fmt::format("\"{}\" is not a node-ID 1..127, an axis name or \"all\"", target));
      return kExitBadArguments;
    }
    node = *n;
  }
  Session s(c);
  s.master->nmt(it->second, node);
  s.run_for(20ms);  // let the frame leave before the bus closes
  const std::string who = node == 0 ? "all nodes" : fmt::format("node {}", node);
  if (c.json)
    put(json{{"ok", true}, {"command", command}, {"node", node}}.dump(2));
  else
    put(fmt::format("NMT {} sent to {}", canopen::to_string(it->second), who));
  return kExitOk;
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

/// 0x4000:4 (homing error, counts, believed - true) of each axis, when its
/// 0x4000:7 bit 0 says it is meaningful; nullopt for all when a drive has no
/// 0x4000 (SDO abort 0x06020000: a real drive, or the emulator's --no-truth).
struct TruthRead {
  bool available = true;
  std::string note;
  std::vector<std::optional<double>> homing_error_counts;
  master::Failure failure;
};

TruthRead read_homing_errors(Session& s, const std::vector<Reading>& readings) {
  TruthRead out;
  namespace od402 = cia402::od;
  struct Copy {
    bool ok = false;
    bool missing = false;
    std::vector<std::uint8_t> data;
    std::string error;
  };
  const auto read = [&](std::uint8_t node, std::uint8_t sub) {
    return s.run<Copy>([&](auto done) {
      s.master->sdo_read(node, od402::k4000_truth, sub, [done](const canopen::SdoResult& r) {
        Copy copy{static_cast<bool>(r), false, {r.data.begin(), r.data.end()}, ""};
        copy.missing = r.remote && (r.abort_code() == canopen::SdoAbort::ObjectDoesNotExist ||
                                    r.abort_code() == canopen::SdoAbort::SubIndexDoesNotExist);
        if (!r)
          copy.error = fmt::format("node {}: reading 0x4000:{:02X}: {}", r.node, r.sub_index,
                                   r.error.message());
        done(copy);
      });
    });
  };
  for (const auto& r : readings) {
    const auto valid = read(r.axis->node, od402::k4000_sub7_truth_valid);
    if (!valid) {
      out.failure = {master::FailureKind::BusError, 0, "interrupted", ""};
      return out;
    }
    if (valid->missing) {
      out.available = false;
      out.note = fmt::format("node {} has no 0x4000 (SDO abort 0x06020000): truth unavailable",
                             r.axis->node);
      out.homing_error_counts.clear();
      return out;
    }
    if (!valid->ok || valid->data.size() != 1) {
      out.failure = {master::FailureKind::SdoFailed, r.axis->node, valid->error,
                     "check the drive's 0x4000 object"};
      return out;
    }
    if ((valid->data[0] & 0x01U) == 0) {
      out.homing_error_counts.emplace_back();
      continue;
    }
    const auto e = read(r.axis->node, od402::k4000_sub4_homing_error);
    if (!e || !e->ok || e->data.size() != 8) {
      out.failure = {master::FailureKind::SdoFailed, r.axis->node,
                     e ? e->error : std::string("interrupted"), "check the drive's 0x4000 object"};
      return out;
    }
    out.homing_error_counts.emplace_back(canopen::decode<double>(e->data.data()));
  }
  return out;
}

int cmd_accuracy(const Context& c, const std::string& reference) {
  const kinematics::Robot robot = load_kinematics(c);
  const auto ref = kinematics::find_trajectory_point(reference);
  if (!ref) {
    print_error(fmt::format("--reference {}: no such point; use HOME or P1..P10", reference));
    return kExitBadArguments;
  }
  if (c.robot.axes.size() < static_cast<std::size_t>(kinematics::kJointCount)) {
    print_error(fmt::format("{} has {} axes; the kinematics needs {} (q1..q5 in [[axis]] order)",
                            c.robot.source, c.robot.axes.size(), kinematics::kJointCount));
    return kExitBadArguments;
  }
  Session s(c);
  master::Failure failure;
  const auto readings = read_positions(s, c, failure);
  if (g_interrupted.load())
    return interrupted(c);
  if (failure)
    return report_failure(c, failure, false);
  const TruthRead truth = read_homing_errors(s, readings);
  if (g_interrupted.load())
    return interrupted(c);
  if (truth.failure)
    return report_failure(c, truth.failure, false);
  // The axes in [[axis]] order are q1..q5; each reads 0 at its home point (HOME of Table I).
  kinematics::JointVector measured;
  for (int i = 0; i < kinematics::kJointCount; ++i) {
    const auto& r = readings[static_cast<std::size_t>(i)];
    measured[i] = kinematics::radians(r.axis->degrees_of(r.image->position_actual));
  }
  bool have_error = truth.available;
  kinematics::JointVector homing_error = kinematics::JointVector::Zero();  // rad, believed - true
  for (int i = 0; i < kinematics::kJointCount && have_error; ++i) {
    const auto& e = truth.homing_error_counts[static_cast<std::size_t>(i)];
    if (!e)
      have_error = false;
    else
      homing_error[i] = kinematics::radians(
          *e / readings[static_cast<std::size_t>(i)].axis->counts_per_output_degree());
  }
  // With truth: the robot commanded to q stands at q - e, so the tool is off
  // by FK(q - e) - FK(q) (propagation). Without: the deviation of the joints
  // read from the reference pose, carried along the trajectory.
  const kinematics::JointVector offsets = have_error ? kinematics::JointVector(-homing_error)
                                                     : kinematics::JointVector(measured - ref->joints);
  const double mm = kinematics::millimetres_per(robot.unit);
  const auto unit = kinematics::to_string(robot.unit);
  const kinematics::Position tool = kinematics::fk_equation3(robot.geometry, measured);
  const std::string quantity =
      have_error ? "tool error caused by the homing error (from truth): FK(q - e) - FK(q)"
                 : fmt::format("pose deviation from the reference {} (not a homing error: {})",
                               ref->name,
                               truth.available ? "the drives are not homed, truth has no homing "
                                                 "error"
                                               : "truth unavailable");
  json points = json::array();
  if (!c.json) {
    if (have_error) {
      std::string line = "homing error per axis (0x4000:4, believed - true):";
      for (int i = 0; i < kinematics::kJointCount; ++i) {
        const auto& r = readings[static_cast<std::size_t>(i)];
        const double counts = *truth.homing_error_counts[static_cast<std::size_t>(i)];
        line += fmt::format("\n  {:6} node {:3}  {:+9.3f} counts  {:+10.5f} mdeg", r.axis->name,
                            r.axis->node, counts,
                            1000.0 * counts / r.axis->counts_per_output_degree());
      }
      put(line);
    } else {
      std::string q;
      for (int i = 0; i < kinematics::kJointCount; ++i) {
        q += fmt::format("{}q{} {:.5f} deg (offset {:+.5f})", i == 0 ? "" : ", ", i + 1,
                         kinematics::degrees(measured[i]), kinematics::degrees(offsets[i]));
      }
      put(fmt::format("joints read: {} (reference {})", q, ref->name));
      if (!truth.available)
        put(truth.note + "; the homing error cannot be known from the bus");
    }
    put(fmt::format("tool point by FK of the joints read: x {:.4f} y {:.4f} z {:.4f} {}", tool.x(),
                    tool.y(), tool.z(), unit));
    put(quantity + ", along the paper's trajectory:");
    put(fmt::format("{:5} {:>10} {:>10} {:>10}   {:>9} {:>9} {:>9} {:>9}   {:>9}", "point", "x",
                    "y", "z", "dx mm", "dy mm", "dz mm", "|d| mm", "|d| in"));
  }
  double worst = 0;
  for (const auto& p : kinematics::paper_trajectory()) {
    const auto nominal = kinematics::fk_equation3(robot.geometry, p.joints);
    const auto e = kinematics::cartesian_error(robot.geometry, p.joints, offsets);
    const kinematics::Position d = e.exact * mm;
    worst = std::max(worst, d.norm());
    points.push_back(json{{"point", p.name},
                          {"nominal", {nominal.x(), nominal.y(), nominal.z()}},
                          {"error_mm", {d.x(), d.y(), d.z()}},
                          {"error_norm_mm", d.norm()},
                          {"error_norm_in", d.norm() / kinematics::kMillimetresPerInch}});
    if (!c.json) {
      put(fmt::format(
          "{:5} {:>10.4f} {:>10.4f} {:>10.4f}   {:>9.4f} {:>9.4f} {:>9.4f} {:>9.4f}   {:>9.5f}",
          p.name, nominal.x(), nominal.y(), nominal.z(), d.x(), d.y(), d.z(), d.norm(),
          d.norm() / kinematics::kMillimetresPerInch));
    }
  }
  if (c.json) {
    json joints = json::array();
    for (int i = 0; i < kinematics::kJointCount; ++i) {
      const auto& r = readings[static_cast<std::size_t>(i)];
      json j{{"axis", r.axis->name},
             {"measured_deg", kinematics::degrees(measured[i])},
             {"offset_deg", kinematics::degrees(offsets[i])}};
      if (have_error) {
        const double counts = *truth.homing_error_counts[static_cast<std::size_t>(i)];
        j["homing_error_counts"] = counts;
        j["homing_error_mdeg"] = 1000.0 * counts / r.axis->counts_per_output_degree();
      }
      joints.push_back(j);
    }
    put(json{{"ok", true},
             {"truth_available", truth.available},
             {"quantity", have_error ? "homing error propagation" : "pose deviation"},
             {"reference", have_error ? json(nullptr) : json(ref->name)},
             {"unit", unit},
             {"joints", joints},
             {"tool", {tool.x(), tool.y(), tool.z()}},
             {"trajectory", points},
             {"worst_error_mm", worst}}
            .dump(2));
  } else {
    put(fmt::format("worst {} along the trajectory: {:.4f} mm",
                    have_error ? "tool error from the homing error" : "pose deviation", worst));
  }
  return kExitOk;
}

struct TrajectoryArgs {
  bool home = false;
  bool touch_probe = false;
  std::string points;
  int repeat = 1;
  std::string mode = "pp";
  std::string csv;
  std::string plot;
};

int cmd_trajectory(const Context& c, const TrajectoryArgs& a) {
  master::TrajectoryOptions options;
  try {
    if (!a.points.empty())
      options.points = master::parse_point_list(a.points);
  } catch (const std::invalid_argument& e) {
    print_error(e.what());
    return kExitBadArguments;
  }
  if (a.mode != "pp" && a.mode != "csp") {
    print_error(fmt::format("--mode {}: use pp (profile position) or csp (cyclic synchronous "
                            "position on SYNC)",
                            a.mode));
    return kExitBadArguments;
  }
  options.mode = a.mode == "pp" ? master::MotionMode::ProfilePosition
                                : master::MotionMode::CyclicSynchronousPosition;
  if (a.repeat < 1 || a.repeat > 1000) {
    print_error(fmt::format("--repeat {}: give 1..1000 runs", a.repeat));
    return kExitBadArguments;
  }
  if (a.repeat > 1 && !a.home) {
    print_error("--repeat re-homes before each run: add --home");
    return kExitBadArguments;
  }
  if (a.touch_probe && !a.home) {
    print_error("--touch-probe says how to home: add --home");
    return kExitBadArguments;
  }
  std::vector<std::vector<std::uint8_t>> groups;
  try {
    groups = master::home_groups(c.robot, std::nullopt);
  } catch (const std::invalid_argument& e) {
    print_error(e.what());
    return kExitBadArguments;
  }
  const kinematics::Robot robot = load_kinematics(c);
  Session s(c);
  const auto up = s.run<master::BringUpReport>([&](auto done) { s.master->bring_up({}, done); });
  if (!up)
    return interrupted(c);
  if (up->failure)
    return report_failure(c, up->failure, false);
  std::vector<std::uint8_t> all;
  for (const auto& g : groups)
    all.insert(all.end(), g.begin(), g.end());
  std::vector<master::TrajectoryReport> runs;
  json docs = json::array();
  for (int k = 1; k <= a.repeat; ++k) {
    if (a.home) {
      const auto h = run_homing<master::HomeAllReport>(c, s, all, [&](auto done) {
        if (a.touch_probe)
          s.master->home_all_by_touch_probe(groups, done);
        else
          s.master->home_all(groups, std::nullopt, done);
      });
      if (!h)
        return interrupted(c);
      if (!c.json) {
        for (const auto& r : h->axes)
          print_home(r);
      }
      if (!h->complete())
        return report_failure(c, h->failure, true, json{{"runs", docs}});
    }
    const auto r = s.run<master::TrajectoryReport>([&](auto done) {
      master::run_trajectory(*s.master, robot, options, done);
    });
    if (!r)
      return interrupted(c);
    if (r->failure)
      return report_failure(c, r->failure, false, json{{"runs", docs}});
    runs.push_back(*r);
    docs.push_back(ds402_master::trajectory_json(*r, c.robot));
    if (!c.json) {
      if (const auto line = ds402_master::homing_error_line(*r, c.robot); !line.empty())
        put(line);
      for (const auto& line : ds402_master::trajectory_table(*r, k, a.repeat))
        put(line);
    }
  }
  if (!c.json && runs.size() > 1) {
    for (const auto& line : ds402_master::repeat_summary(runs))
      put(line);
  }
  if (!a.csv.empty()) {
    std::ofstream out(a.csv);
    out << ds402_master::trajectory_csv(runs);
    if (!out) {
      print_error(fmt::format("--csv {}: cannot write the file", a.csv));
      return kExitBadArguments;
    }
  }
  if (!a.plot.empty()) {
    if (const auto error = ds402_master::write_trajectory_plot(runs, a.plot)) {
      print_error(*error);
      return kExitBadArguments;
    }
    if (!c.json)
      put(fmt::format("plot: {}", a.plot));
  }
  if (c.json) {
    put(json{{"ok", true},
             {"mode", a.mode},
             {"repeat", a.repeat},
             {"runs", docs},
             {"summary", ds402_master::repeat_summary_json(runs)}}
            .dump(2));
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ds402-master: bring up, home and read the CiA 402 drives of the robot"};
  app.footer(fmt::format(
      "Bus URIs:\n{}\n\nExit codes: 0 success, 2 bad arguments or configuration, 3 bus error, "
      "4 missing node, 5 homing failed, 6 device error (SDO abort, wrong device, state not "
      "reached, two devices on one node-ID), 130 interrupted.",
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

  auto* scan = app.add_subcommand("scan", "list the nodes that answer an SDO read of 0x1000");
  std::string scan_nodes;
  int scan_timeout = 100;
  scan->add_option("--nodes", scan_nodes, "node-IDs to ask, e.g. 1-5 or 1,3,7 (default 1-127)");
  scan->add_option("--timeout", scan_timeout, "SDO time-out per node, ms")
      ->check(CLI::Range(1, 10000));

  auto* status =
      app.add_subcommand("status", "CiA 402 state, mode, position and error code of every axis");

  auto* home =
      app.add_subcommand("home", "bring up one axis and home it with the drive's homing mode "
                                 "(or by touch probe)");
  std::string home_axis;
  std::optional<int> home_node;
  std::optional<int> home_method;
  std::optional<double> home_timeout;
  home->add_option("axis", home_axis, "axis name (x, y, z, a, b) or node-ID");
  home->add_option("--node", home_node, "node-ID instead of an axis name")
      ->check(CLI::Range(1, 127));
  home->add_option("--method", home_method, "homing method (0x6098) instead of the configured one")
      ->check(CLI::Range(-128, 127));
  home->add_option("--timeout", home_timeout,
                   "homing time-out, s (default: from travel and homing speeds)")
      ->check(CLI::Range(0.001, 86400.0));
  bool home_touch_probe = false;
  std::optional<std::string> home_direction;
  home->add_flag("--touch-probe", home_touch_probe,
                 "home by the master: profile velocity to the home switch, touch probe 1 on the "
                 "index, the same home as the (configured or --method) switch + index method 3-14");
  home->add_option("--direction", home_direction,
                   "with --touch-probe: search direction toward the home switch, +1 or -1 "
                   "(default: the method's); with --plcopen: positive, negative, "
                   "switch-positive, switch-negative");
  ds402_master::PlcopenOptions plcopen;
  home->add_option("--plcopen", plcopen.procedure,
                   "home with a PLCopen block: HomeAbsSwitch, HomeLimitSwitch, HomeRefPulse, "
                   "HomeDirect, HomeAbsolute, MC_Home (the drive's method when one matches, "
                   "else master-driven)");
  home->add_option("--switch-mode", plcopen.switch_mode,
                   "with --plcopen: on, off, edge-on, edge-off, edge-on-inverse, "
                   "edge-off-inverse, edge-switch-positive, edge-switch-negative");
  home->add_option("--velocity", plcopen.velocity,
                   "with --plcopen: search velocity, counts/s (default 0x6099:1)");
  home->add_option("--creep-velocity", plcopen.creep_velocity,
                   "with --plcopen: final approach velocity, counts/s (default 0x6099:2)");
  home->add_option("--acceleration", plcopen.acceleration,
                   "with --plcopen: acceleration, counts/s^2 (default 0x609A)");
  home->add_option("--set-position", plcopen.set_position,
                   "with --plcopen: the position the reference reads, counts (default 0x607C)");
  home->add_option("--time-limit", plcopen.time_limit_s, "with --plcopen: TimeLimit, s (0 = none)")
      ->check(CLI::Range(0.0, 86400.0));
  home->add_option("--distance-limit", plcopen.distance_limit,
                   "with --plcopen: DistanceLimit, counts (0 = none)")
      ->check(CLI::Range(std::int64_t{0}, std::int64_t{1} << 40));
  home->add_option("--execution", plcopen.execution,
                   "with --plcopen: auto, drive (the drive's CiA 402 method) or master "
                   "(master-driven)");
  home->add_option("--after", plcopen.after,
                   "with --plcopen HomeRefPulse: the switch searched before the index: "
                   "abs-switch, limit-switch or none");

  auto* home_all =
      app.add_subcommand("home-all", "bring up every axis and home them all (the paper's F8)");
  std::optional<std::string> order;
  std::optional<int> all_method;
  home_all->add_option(
      "--order", order,
      "groups in order, axes homed together joined by +, e.g. a+b,x+y+z (default: [homing] groups, "
      "else all together)");
  home_all->add_option("--method", all_method, "homing method for every axis")
      ->check(CLI::Range(-128, 127));
  bool all_touch_probe = false;
  home_all->add_flag("--touch-probe", all_touch_probe,
                     "home each axis by touch probe, where its configured method (3-14) homes");

  auto* positions =
      app.add_subcommand("positions", "axis positions from the TPDOs (no SDO, no NMT)");

  auto* sdo = app.add_subcommand("sdo", "read or write an object of a node");
  sdo->require_subcommand(1);
  std::string sdo_node;
  std::string sdo_address;
  std::string sdo_value;
  std::string sdo_type;
  auto* sdo_read = sdo->add_subcommand("read", "SDO upload");
  sdo_read->add_option("node", sdo_node, "node-ID or axis name")->required();
  sdo_read->add_option("index", sdo_address, "INDEX[:SUB], index hex, sub-index decimal (6099:1)")
      ->required();
  sdo_read->add_option("--type", sdo_type, "u8 u16 u32 u64 i8 i16 i32 i64 f32 f64 str bytes");
  auto* sdo_write = sdo->add_subcommand("write", "SDO download");
  sdo_write->add_option("node", sdo_node, "node-ID or axis name")->required();
  sdo_write->add_option("index", sdo_address, "INDEX[:SUB]")->required();
  sdo_write
      ->add_option("value", sdo_value,
                   "the value (decimal, 0x hex, text for str, hex bytes for bytes)")
      ->required();
  sdo_write->add_option("--type", sdo_type,
                        "u8 u16 u32 u64 i8 i16 i32 i64 f32 f64 str bytes (default: the "
                        "object's size, read first)");

  auto* nmt = app.add_subcommand("nmt", "send an NMT command");
  std::string nmt_command;
  std::string nmt_target;
  nmt->add_option("command", nmt_command, "start, stop, preop, reset, reset-comm")->required();
  nmt->add_option("node", nmt_target, "node-ID, axis name or all")->required();

  auto* accuracy = app.add_subcommand(
      "accuracy", "positions -> FK -> the tool error along the paper's trajectory");
  std::string reference = "HOME";
  accuracy->add_option("--reference", reference,
                       "the pose the robot is meant to be in (HOME, P1..P10)");

  auto* trajectory = app.add_subcommand(
      "trajectory", "move the homed robot through the paper's points: nominal, believed and "
                    "true tool points, error = true - nominal (Tables IV-VII)");
  TrajectoryArgs traj;
  trajectory->add_flag("--home", traj.home, "home-all first (and before each --repeat)");
  trajectory->add_flag("--touch-probe", traj.touch_probe, "with --home: home by touch probe");
  trajectory->add_option("--points", traj.points,
                         "points in order, names and ranges, e.g. HOME,P1-P5 (default HOME..P10)");
  trajectory->add_option("--repeat", traj.repeat, "runs, each re-homed (with --home)");
  trajectory->add_option("--mode", traj.mode,
                         "pp: profile position, axes arriving together; csp: cyclic synchronous "
                         "position on a 2 ms SYNC");
  trajectory->add_option("--csv", traj.csv, "write one row per point per run");
  trajectory->add_option("--plot", traj.plot, "write a PNG of the error along the trajectory (gnuplot)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitBadArguments;
  }
  if (home->parsed() && home_axis.empty() && !home_node) {
    print_error("home: name the axis (ds402-master home x) or give --node N");
    return kExitBadArguments;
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
    if (scan->parsed())
      return cmd_scan(c, scan_nodes, scan_timeout);
    if (status->parsed())
      return cmd_status(c);
    if (home->parsed())
      return cmd_home(c, home_axis, home_node, home_method, home_timeout, home_touch_probe,
                      home_direction, plcopen);
    if (home_all->parsed())
      return cmd_home_all(c, order, all_method, all_touch_probe);
    if (positions->parsed())
      return cmd_positions(c);
    if (sdo_read->parsed())
      return cmd_sdo(c, false, sdo_node, sdo_address, "", sdo_type);
    if (sdo_write->parsed())
      return cmd_sdo(c, true, sdo_node, sdo_address, sdo_value, sdo_type);
    if (nmt->parsed())
      return cmd_nmt(c, nmt_command, nmt_target);
    if (accuracy->parsed())
      return cmd_accuracy(c, reference);
    if (trajectory->parsed())
      return cmd_trajectory(c, traj);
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
