// ds402-master trajectory: the paper's experiment. The homed robot moves
// through HOME..P10 (profile position, or cyclic synchronous position on
// SYNC); per point the nominal, believed and true tool points
// (master/trajectory.hpp; the tables, CSV and plot of trajectory_command.hpp).

#include <fmt/format.h>

#include <fstream>
#include <memory>

#include "cli/cli11.hpp"
#include "commands.hpp"
#include "homing_run.hpp"
#include "master/homing_plan.hpp"
#include "master/trajectory.hpp"
#include "trajectory_command.hpp"

namespace ds402_master {

namespace {

struct TrajectoryArgs {
  bool home = false;
  bool touch_probe = false;
  std::optional<int> method;
  bool switch_only = false;
  std::string points;
  int repeat = 1;
  std::string mode = "pp";
  std::string csv;
  std::string plot;
};

int cmd_trajectory(const Context& configured, const TrajectoryArgs& a) {
  Context c = configured;
  if ((a.method || a.switch_only) && !a.home) {
    print_error("--method / --switch-only say how to home: add --home");
    return kExitBadArguments;
  }
  if ((a.method || a.switch_only) && a.touch_probe) {
    print_error("--touch-probe homes on the index of each axis's configured method: leave out "
                "--method / --switch-only");
    return kExitBadArguments;
  }
  if (const auto error = choose_homing_methods(c.robot, a.method, a.switch_only)) {
    print_error(*error);
    return kExitBadArguments;
  }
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
  // The methods --method / --switch-only chose are in c.robot already.
  auto planned = plan_home_all(c, std::nullopt, a.touch_probe, std::nullopt);
  if (const auto* error = std::get_if<std::string>(&planned)) {
    print_error(*error);
    return kExitBadArguments;
  }
  const HomeAllPlan& plan = std::get<HomeAllPlan>(planned);
  const kinematics::Robot robot = load_kinematics(c);
  Session s(c);
  const auto up = s.run<master::BringUpReport>([&](auto done) { s.master->bring_up({}, done); });
  if (!up)
    return interrupted(c);
  if (up->failure)
    return report_failure(c, up->failure, false);
  std::vector<master::TrajectoryReport> runs;
  json docs = json::array();
  for (int k = 1; k <= a.repeat; ++k) {
    if (a.home) {
      const auto h = run_home_all(c, s, plan);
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
    docs.push_back(trajectory_json(*r, c.robot));
    if (!c.json) {
      if (const auto line = homing_error_line(*r, c.robot); !line.empty())
        put(line);
      for (const auto& line : trajectory_table(*r, k, a.repeat))
        put(line);
    }
  }
  if (!c.json && runs.size() > 1) {
    for (const auto& line : repeat_summary(runs))
      put(line);
  }
  if (!a.csv.empty()) {
    std::ofstream out(a.csv);
    out << trajectory_csv(runs);
    if (!out) {
      print_error(fmt::format("--csv {}: cannot write the file", a.csv));
      return kExitBadArguments;
    }
  }
  if (!a.plot.empty()) {
    if (const auto error = write_trajectory_plot(runs, a.plot)) {
      print_error(*error);
      return kExitBadArguments;
    }
    if (!c.json)
      put(fmt::format("plot: {}", a.plot));
  }
  if (c.json) {
    put_document(c, json{{"ok", true},
             {"mode", a.mode},
             {"repeat", a.repeat},
             {"runs", docs},
             {"summary", repeat_summary_json(runs)}});
  }
  return kExitOk;
}

}  // namespace

void add_trajectory(CLI::App& app, std::vector<Command>& out) {
  auto* trajectory = app.add_subcommand(
      "trajectory", "move the homed robot through the paper's points: nominal, believed and "
                    "true tool points, error = true - nominal (Tables IV-VII)");
  auto a = std::make_shared<TrajectoryArgs>();
  trajectory->add_flag("--home", a->home, "home-all first (and before each --repeat)");
  trajectory->add_flag("--touch-probe", a->touch_probe, "with --home: home by touch probe");
  trajectory->add_option("--method", a->method,
                         "with --home: homing method (0x6098) for every axis, 0x607C its nominal home");
  trajectory->add_flag("--switch-only", a->switch_only,
                       "with --home: each axis's configured method without the index step "
                       "(3 -> 19, 5 -> 21), 0x607C the switch's nominal edge");
  trajectory->add_option("--points", a->points,
                         "points in order, names and ranges, e.g. HOME,P1-P5 (default HOME..P10)");
  trajectory->add_option("--repeat", a->repeat, "runs, each re-homed (with --home)");
  trajectory->add_option("--mode", a->mode,
                         "pp: profile position, axes arriving together; csp: cyclic synchronous "
                         "position on a 2 ms SYNC")
      ->type_name("{pp,csp}");
  trajectory->add_option("--csv", a->csv, "write one row per point per run");
  trajectory->add_option("--plot", a->plot,
                         "write a PNG of the error along the trajectory (gnuplot)");
  out.push_back({trajectory, [a](const Context& c) { return cmd_trajectory(c, *a); }});
}

}  // namespace ds402_master
