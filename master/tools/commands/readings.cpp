#include "readings.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <chrono>

namespace ds402_master {

using namespace std::chrono_literals;

void listen_for(Session& s, canopen::Duration d) {
  s.master->listen();
  s.run_for(d);
}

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

}  // namespace ds402_master
