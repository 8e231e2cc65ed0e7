// ds402-master home-all: bring up every axis and home them all, group by group
// (the paper's F8).

#include <fmt/format.h>

#include <chrono>
#include <memory>

#include "cia402/homing_method.hpp"
#include "cli/cli11.hpp"
#include "commands.hpp"
#include "homing_run.hpp"
#include "master/homing_plan.hpp"

namespace ds402_master {

namespace {

struct HomeAllArgs {
  std::optional<std::string> order;
  std::optional<int> method;
  bool touch_probe = false;
  std::string trace;  ///< --trace FILE
};

int cmd_home_all(const Context& c, const HomeAllArgs& a) {
  std::vector<std::vector<std::uint8_t>> groups;
  try {
    groups = master::home_groups(c.robot, a.order);
  } catch (const std::invalid_argument& e) {
    print_error(e.what());
    return kExitBadArguments;
  }
  if (a.method && !cia402::is_standard_homing_method(*a.method)) {
    print_error(fmt::format(
        "--method {} is not a CiA 402 homing method; use 1-14, 17-30, 33-35 or 37", *a.method));
    return kExitBadArguments;
  }
  if (a.touch_probe && a.method) {
    print_error("home-all --touch-probe takes each axis's configured method (3-14); leave out "
                "--method, or home the axes one by one with `home AXIS --touch-probe --method M`");
    return kExitBadArguments;
  }
  if (a.touch_probe) {
    for (const auto& axis : c.robot.axes) {
      if (!master::probe_geometry_for_method(axis.homing.method)) {
        print_error(fmt::format("home-all --touch-probe: axis {} is configured with method {}, "
                                "which has no touch-probe form; configure a switch + index "
                                "method (3-14), or home it with `home {} --touch-probe "
                                "--direction D`",
                                axis.name, axis.homing.method, axis.name));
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
      a.method ? std::optional<std::int8_t>(static_cast<std::int8_t>(*a.method)) : std::nullopt;
  const auto r = run_homing<master::HomeAllReport>(c, s, all, [&](auto done) {
    if (a.touch_probe)
      s.master->home_all_by_touch_probe(groups, done);
    else
      s.master->home_all(groups, m, done);
  });
  if (!r)
    return interrupted(c);
  const int code = r->complete() ? kExitOk : exit_code_of(r->failure.kind, true);
  if (c.json) {
    json axes = json::array();
    for (const auto& axis : r->axes)
      axes.push_back(home_json(axis));
    put_document(c,
                 json{{"ok", r->complete()},
                      {"message", r->complete() ? "Home complete" : r->failure.text()},
                      {"duration_s", std::chrono::duration<double>(r->duration).count()},
                      {"groups", r->groups},
                      {"axes", axes}},
                 code, r->failure.text());
  } else {
    for (const auto& axis : r->axes)
      print_home(axis);
    put(r->complete() ? fmt::format("Home complete ({} axes, {:.3f} s)", r->axes.size(),
                                    std::chrono::duration<double>(r->duration).count())
                      : fmt::format("home-all FAILED: {}", r->failure.text()));
  }
  return code;
}

}  // namespace

void add_home_all(CLI::App& app, std::vector<Command>& out) {
  auto* home_all =
      app.add_subcommand("home-all", "bring up every axis and home them all (the paper's F8)");
  auto a = std::make_shared<HomeAllArgs>();
  home_all->add_option(
      "--order", a->order,
      "groups in order, axes homed together joined by +, e.g. a+b,x+y+z (default: [homing] groups, "
      "else all together)");
  home_all->add_option("--method", a->method, "homing method for every axis")
      ->check(CLI::Range(-128, 127));
  home_all->add_flag("--touch-probe", a->touch_probe,
                     "home each axis by touch probe, where its configured method (3-14) homes");
  add_trace_option(*home_all, a->trace);
  out.push_back({home_all, [a](const Context& c) {
                   Context traced = c;
                   traced.trace = a->trace;
                   return cmd_home_all(traced, *a);
                 }});
}

}  // namespace ds402_master
