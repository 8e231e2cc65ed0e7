// ds402-master home AXIS: bring up one axis and home it with the drive's
// homing mode (CiA 402 §6.x, 0x6098 method), by the master with touch probe 1
// (--touch-probe), or with a PLCopen homing block (--plcopen, plcopen_command.hpp).

#include <fmt/format.h>

#include <chrono>
#include <memory>

#include "arguments.hpp"
#include "cia402/homing_method.hpp"
#include "cli/cli11.hpp"
#include "commands.hpp"
#include "homing_run.hpp"
#include "master/homing_plan.hpp"
#include "plcopen_command.hpp"

namespace ds402_master {

namespace {

struct HomeArgs {
  std::string axis;
  std::optional<int> node;
  std::optional<int> method;
  std::optional<double> timeout_s;
  bool touch_probe = false;
  std::optional<std::string> direction;
  PlcopenOptions plcopen;
  std::string trace;  ///< --trace FILE
};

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
int cmd_home_plcopen(const Context& c, const cia402::AxisSettings& axis, const HomeArgs& a) {
  std::string error;
  auto request = parse_plcopen(a.plcopen, a.direction, a.method, axis, error);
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
  PlcopenHoming homing(*s.master, s.executor, axis, std::move(*request), c.logger);
  const auto r =
      run_homing<PlcopenOutcome>(c, s, {axis.node}, [&](auto done) { homing.start(done); });
  if (!r) {
    homing.interrupt();
    return interrupted(c);
  }
  const int code = r->report.complete ? kExitOk : exit_code_of(r->report.failure.kind, true);
  if (c.json) {
    json j = home_json(r->report);
    j["plcopen"] = plcopen_json(*r);
    put_document(c, json{{"ok", r->report.complete}, {"axis", j}}, code, r->report.failure.text());
  } else {
    print_home(r->report);
  }
  return code;
}

int cmd_home(const Context& c, const HomeArgs& a) {
  if (a.axis.empty() && !a.node) {
    print_error("home: name the axis (ds402-master home x) or give --node N");
    return kExitBadArguments;
  }
  const cia402::AxisSettings* axis = nullptr;
  if (a.node)
    axis = c.robot.axis_by_node(static_cast<std::uint8_t>(*a.node));
  else
    axis = master::find_axis(c.robot, a.axis);
  if (axis == nullptr) {
    print_error(fmt::format("\"{}\" is not an axis of {}; name one of its axes (or --node N)",
                            a.node ? std::to_string(*a.node) : a.axis, c.robot.source));
    return kExitBadArguments;
  }
  if (a.method && !cia402::is_standard_homing_method(*a.method)) {
    print_error(fmt::format(
        "--method {} is not a CiA 402 homing method; use 1-14, 17-30, 33-35 or 37", *a.method));
    return kExitBadArguments;
  }
  if (a.plcopen.procedure && (a.touch_probe || a.timeout_s)) {
    print_error(fmt::format("--plcopen {} takes neither --touch-probe nor --timeout (use "
                            "--execution master, --time-limit S)",
                            *a.plcopen.procedure));
    return kExitBadArguments;
  }
  if (a.plcopen.procedure)
    return cmd_home_plcopen(c, *axis, a);
  if (const auto stray = option_without_procedure(a.plcopen)) {
    print_error(fmt::format("{} goes with --plcopen PROCEDURE", *stray));
    return kExitBadArguments;
  }
  std::optional<int> direction;
  if (a.direction) {
    direction = parse_direction(*a.direction);
    if (!direction || !a.touch_probe) {
      print_error(direction ? "--direction goes with --touch-probe"
                            : fmt::format("--direction {}: give +1 (positive) or -1 (negative)",
                                          *a.direction));
      return kExitBadArguments;
    }
  }
  std::optional<master::ProbeHomeRequest> probe;
  if (a.touch_probe) {
    const auto m = static_cast<std::int8_t>(a.method.value_or(axis->homing.method));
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
  if (a.method)
    request.method = static_cast<std::int8_t>(*a.method);
  if (a.timeout_s) {
    request.timeout =
        std::chrono::duration_cast<canopen::Duration>(std::chrono::duration<double>(*a.timeout_s));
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
  const int code = r->complete ? kExitOk : exit_code_of(r->failure.kind, true);
  if (c.json)
    put_document(c, json{{"ok", r->complete}, {"axis", home_json(*r)}}, code, r->failure.text());
  else
    print_home(*r);
  return code;
}

}  // namespace

void add_home(CLI::App& app, std::vector<Command>& out) {
  auto* home =
      app.add_subcommand("home", "bring up one axis and home it with the drive's homing mode "
                                 "(or by touch probe)");
  auto a = std::make_shared<HomeArgs>();
  home->add_option("axis", a->axis, "axis name (x, y, z, a, b) or node-ID");
  home->add_option("--node", a->node, "node-ID instead of an axis name")
      ->check(CLI::Range(1, 127));
  home->add_option("--method", a->method, "homing method (0x6098) instead of the configured one")
      ->check(CLI::Range(-128, 127));
  add_trace_option(*home, a->trace);
  home->add_option("--timeout", a->timeout_s,
                   "homing time-out, s (default: from travel and homing speeds)")
      ->check(CLI::Range(0.001, 86400.0));
  home->add_flag("--touch-probe", a->touch_probe,
                 "home by the master: profile velocity to the home switch, touch probe 1 on the "
                 "index, the same home as the (configured or --method) switch + index method 3-14");
  home->add_option("--direction", a->direction,
                   "with --touch-probe: search direction toward the home switch, +1 or -1 "
                   "(default: the method's); with --plcopen: positive, negative, "
                   "switch-positive, switch-negative");
  PlcopenOptions& plcopen = a->plcopen;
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
  out.push_back({home, [a](const Context& c) {
                   Context traced = c;
                   traced.trace = a->trace;
                   return cmd_home(traced, *a);
                 }});
}

}  // namespace ds402_master
