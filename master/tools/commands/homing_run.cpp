#include "homing_run.hpp"

#include "cli/cli11.hpp"
#include "cia402/homing_method.hpp"
#include "master/homing_plan.hpp"

#include <unistd.h>

#include <fmt/format.h>

#include <algorithm>
#include <chrono>

namespace ds402_master {

using namespace std::chrono_literals;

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

namespace {

/// "method  3" (the drive's homing mode), "touch probe" or "PLCopen NAME (execution)".
std::string procedure_text(const master::AxisHomeReport& r) {
  if (r.procedure == "touch probe" || r.procedure.starts_with("PLCopen"))
    return r.procedure;
  return fmt::format("method {:2}", r.method);
}

}  // namespace

void add_trace_option(CLI::App& command, std::string& file) {
  const CLI::Validator trace_file(
      [](std::string& f) { return master::homing_trace_path_problem(f); }, "FILE");
  command.add_option("--trace", file,
                     "record the homing from the bus: FILE (CSV, one row per TPDO) and FILE's .png")
      ->check(trace_file);
}

void finish_trace(const Context& c, Session& s, master::HomingTraceRecorder& trace) {
  const auto t = s.run<master::HomingTrace>([&](auto done) { trace.finish(done); });
  if (!t)
    return;
  if (const auto error = master::write_homing_trace(*t, c.trace))
    print_error(*error);
  else if (!c.json)
    put(fmt::format("trace: {} ({} samples), {}", c.trace, t->samples.size(),
                    master::homing_trace_png_path(c.trace)));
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

LiveDisplay::LiveDisplay(const Context& c, Session& s, const std::vector<std::uint8_t>& nodes)
    : logger_(c.logger) {
  if (c.json || isatty(STDOUT_FILENO) == 0)
    return;
  display_ = std::make_unique<ProgressDisplay>(*s.master, nodes, stdout);
  if (isatty(STDERR_FILENO) != 0) {
    for (auto& sink : logger_->sinks()) {
      silenced_.emplace_back(sink, sink->level());
      sink->set_level(spdlog::level::off);
    }
    logger_->sinks().push_back(display_->log_sink());
  }
  display_->start();
}

LiveDisplay::~LiveDisplay() {
  if (!display_)
    return;
  display_->stop();
  auto& sinks = logger_->sinks();
  sinks.erase(std::remove(sinks.begin(), sinks.end(), display_->log_sink()), sinks.end());
  for (auto& [sink, level] : silenced_)
    sink->set_level(level);
}

void halt_after_signal(Session& s, const std::vector<std::uint8_t>& nodes) {
  for (const auto n : nodes)
    s.master->halt(n, "interrupted by a signal");
  g_interrupted.store(false);
  s.executor.run_for(200ms);
  g_interrupted.store(true);
}

std::variant<HomeAllPlan, std::string> plan_home_all(const Context& c, const std::optional<std::string>& order,
                                                     bool touch_probe, std::optional<int> method) {
  HomeAllPlan plan;
  try {
    plan.groups = master::home_groups(c.robot, order);
  } catch (const std::invalid_argument& e) {
    return std::string(e.what());
  }
  if (method && !cia402::is_standard_homing_method(*method)) {
    return fmt::format("--method {} is not a CiA 402 homing method; use 1-14, 17-30, 33-35 or 37", *method);
  }
  if (touch_probe && method) {
    return std::string(
        "home-all --touch-probe takes each axis's configured method (3-14); leave out --method, or home the "
        "axes one by one with `home AXIS --touch-probe --method M`");
  }
  if (touch_probe) {
    for (const auto& axis : c.robot.axes) {
      if (!master::probe_geometry_for_method(axis.homing.method)) {
        return fmt::format(
            "home-all --touch-probe: axis {} is configured with method {}, which has no touch-probe form; "
            "configure a switch + index method (3-14), or home it with `home {} --touch-probe --direction D`",
            axis.name, axis.homing.method, axis.name);
      }
    }
  }
  for (const auto& g : plan.groups)
    plan.nodes.insert(plan.nodes.end(), g.begin(), g.end());
  plan.touch_probe = touch_probe;
  if (method)
    plan.method = static_cast<std::int8_t>(*method);
  return plan;
}

std::optional<master::HomeAllReport> run_home_all(const Context& c, Session& s, const HomeAllPlan& plan) {
  return run_homing<master::HomeAllReport>(c, s, plan.nodes, [&](auto done) {
    if (plan.touch_probe)
      s.master->home_all_by_touch_probe(plan.groups, done);
    else
      s.master->home_all(plan.groups, plan.method, done);
  });
}

}  // namespace ds402_master
