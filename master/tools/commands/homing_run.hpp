#pragma once
// What home, home-all and trajectory --home share: a homing run with the live
// display on a terminal (progress_display.hpp), halted on a signal, and its
// report as text and JSON.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "context.hpp"
#include "master/homing_trace.hpp"
#include "progress_display.hpp"

namespace CLI {
class App;
}  // namespace CLI

namespace ds402_master {

json home_json(const master::AxisHomeReport& r);
/// One line per axis: "x  node 1  Home complete  method  3  ...", or FAILED with the failure.
void print_home(const master::AxisHomeReport& r);

/// While homing on a terminal, the live per-axis display (progress_display.hpp)
/// takes the log lines too when stderr is the terminal as well.
class LiveDisplay {
 public:
  LiveDisplay(const Context& c, Session& s, const std::vector<std::uint8_t>& nodes);
  ~LiveDisplay();
  LiveDisplay(const LiveDisplay&) = delete;
  LiveDisplay& operator=(const LiveDisplay&) = delete;

 private:
  std::shared_ptr<spdlog::logger> logger_;
  std::unique_ptr<ProgressDisplay> display_;
  std::vector<std::pair<std::shared_ptr<spdlog::sinks::sink>, spdlog::level::level_enum>>
      silenced_;
};

/// Halts the homings of `nodes` after a signal and gives the frames time to leave.
void halt_after_signal(Session& s, const std::vector<std::uint8_t>& nodes);

/// home / home-all --trace FILE: the option, checked before anything moves.
void add_trace_option(CLI::App& command, std::string& file);

/// Writes the homing trace `c.trace` (home / home-all --trace FILE,
/// master/homing_trace.hpp) once the homing has ended.
void finish_trace(const Context& c, Session& s, master::HomingTraceRecorder& trace);

/// What home-all and trajectory --home run: the groups, in order (--order,
/// else the configuration's [homing] groups), every node of them, and how.
struct HomeAllPlan {
  std::vector<std::vector<std::uint8_t>> groups;
  std::vector<std::uint8_t> nodes;    ///< every node of the groups, in order
  bool touch_probe = false;           ///< --touch-probe: each axis's method by its touch-probe form
  std::optional<std::int8_t> method;  ///< --method for every axis; none: each axis's configured one
};

/// The plan from the command line, checked against the configuration before
/// anything moves: the order's axis names, --method a CiA 402 method, and with
/// --touch-probe no --method and every axis's method one with a touch-probe
/// form. Else the message for the user (exit 2).
std::variant<HomeAllPlan, std::string> plan_home_all(const Context& c, const std::optional<std::string>& order,
                                                     bool touch_probe, std::optional<int> method);

/// Runs `start` and, on a signal, halts the homings and gives the frames time
/// to leave. With `c.trace`, records the homing from the bus while it runs.
template <class Report, class Start>
std::optional<Report> run_homing(const Context& c, Session& s,
                                 const std::vector<std::uint8_t>& nodes, Start start) {
  std::optional<Report> report;
  std::optional<master::HomingTraceRecorder> trace;
  if (!c.trace.empty())
    trace.emplace(*s.master, nodes);
  {
    LiveDisplay display(c, s, nodes);
    report = s.run<Report>(start);
  }
  if (trace && report)
    finish_trace(c, s, *trace);
  if (!report)
    halt_after_signal(s, nodes);
  return report;
}

/// The plan's home-all on `s`, as run_homing runs it (display, trace, halt on a signal).
std::optional<master::HomeAllReport> run_home_all(const Context& c, Session& s, const HomeAllPlan& plan);

}  // namespace ds402_master
