// ds402-master home-all: bring up every axis and home them all, group by group
// (the paper's F8).

#include <fmt/format.h>

#include <chrono>
#include <memory>

#include "cli/cli11.hpp"
#include "commands.hpp"
#include "homing_run.hpp"

namespace ds402_master {

namespace {

struct HomeAllArgs {
  std::optional<std::string> order;
  std::optional<int> method;
  bool touch_probe = false;
  std::string trace;  ///< --trace FILE
};

int cmd_home_all(const Context& c, const HomeAllArgs& a) {
  auto planned = plan_home_all(c, a.order, a.touch_probe, a.method);
  if (const auto* error = std::get_if<std::string>(&planned)) {
    print_error(*error);
    return kExitBadArguments;
  }
  const HomeAllPlan& plan = std::get<HomeAllPlan>(planned);
  Session s(c);
  const auto up = s.run<master::BringUpReport>([&](auto done) { s.master->bring_up({}, done); });
  if (!up)
    return interrupted(c);
  if (up->failure)
    return report_failure(c, up->failure, false);
  const auto r = run_home_all(c, s, plan);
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
