// ds402-master move AXIS --target V: jog one axis to a position, in profile
// position (CiA 402 mode 1: the drive plans the trapezoid) or cyclic
// synchronous position (mode 8: the master interpolates and produces SYNC),
// through Master::move / Master::move_cyclic (master/motion.hpp). The target
// is absolute in 0x6064's frame (counts, or output degrees with --deg), or
// relative to where the axis stands (--relative); a target outside the axis's
// configured travel is refused before anything moves. The drive is left in
// Operation enabled, standing at the target.

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <memory>

#include "arguments.hpp"
#include "cli/cli11.hpp"
#include "commands.hpp"
#include "master/motion.hpp"

namespace ds402_master {

namespace {

struct MoveArgs {
  std::string axis;
  double target = 0.0;
  bool deg = false;
  bool relative = false;
  std::string mode = "pp";
  std::optional<double> velocity;      ///< counts/s
  std::optional<double> acceleration;  ///< counts/s²
};

int cmd_move(const Context& c, const MoveArgs& a) {
  const auto node = parse_node(c.robot, a.axis);
  const cia402::AxisSettings* axis = node ? c.robot.axis_by_node(*node) : nullptr;
  if (axis == nullptr) {
    print_error(fmt::format("\"{}\" is not an axis of {}; name one of its axes or its node-ID", a.axis,
                            c.robot.source));
    return kExitBadArguments;
  }
  if (a.mode != "pp" && a.mode != "csp") {
    print_error(fmt::format("--mode {}: use pp (profile position) or csp (cyclic synchronous position on SYNC)",
                            a.mode));
    return kExitBadArguments;
  }
  if (!std::isfinite(a.target)) {
    print_error("--target must be a finite number");
    return kExitBadArguments;
  }
  for (const auto& [name, value] : {std::pair{"--velocity", a.velocity}, std::pair{"--acceleration", a.acceleration}}) {
    if (value && (!std::isfinite(*value) || *value <= 0.0 || *value > 0xFFFF'FFFF)) {
      print_error(fmt::format("{} {}: give a positive number of counts per second{}", name, *value,
                              std::string_view(name) == "--acceleration" ? " squared" : ""));
      return kExitBadArguments;
    }
  }
  // The travel check is in counts of 0x6064's frame, where the configured travel
  // lies once the axis is homed (before it, the frame is the power-on one).
  const double counts_per_deg = axis->counts_per_output_degree();
  const double step = a.deg ? a.target * counts_per_deg : a.target;
  const auto outside_travel = [&](double wanted) {
    const double low = axis->travel_min_deg * counts_per_deg;
    const double high = axis->travel_max_deg * counts_per_deg;
    if (wanted >= low && wanted <= high) return false;
    print_error(fmt::format("the target {:.0f} counts ({:.4f} deg) lies outside the travel of axis {} "
                            "({} .. {} deg, {:.0f} .. {:.0f} counts)",
                            wanted, wanted / counts_per_deg, axis->name, axis->travel_min_deg,
                            axis->travel_max_deg, low, high));
    return true;
  };
  // An absolute target is judged before anything is sent on the bus.
  if (!a.relative && outside_travel(std::round(step))) return kExitBadArguments;

  Session s(c);
  const auto up = s.run<master::BringUpReport>([&](auto done) { s.master->bring_up({axis->node}, done); });
  if (!up)
    return interrupted(c);
  if (up->failure)
    return report_failure(c, up->failure, false);
  const master::DriveImage* image = s.master->image().drive(axis->node);
  if (a.relative && (image == nullptr || !image->has_position())) {
    print_error(fmt::format("--relative: no position of axis {} has come in a TPDO yet", axis->name));
    return kExitMissingNode;
  }
  const double start = image != nullptr && image->has_position() ? image->position_actual : 0.0;
  const double wanted = std::round(a.relative ? start + step : step);
  if (outside_travel(wanted)) return kExitBadArguments;
  master::AxisMoveTarget target;
  target.node = axis->node;
  target.target = static_cast<std::int32_t>(wanted);
  target.max_velocity = a.velocity.value_or(0.0);
  target.max_acceleration = a.acceleration.value_or(0.0);
  const auto r = s.run<master::MoveReport>([&](auto done) {
    if (a.mode == "pp") {
      s.master->move(master::MoveRequest{{target}, std::nullopt}, done);
    } else {
      master::CyclicMoveRequest request;
      request.axes = {target};
      s.master->move_cyclic(request, done);
    }
  });
  if (!r)
    return interrupted(c);
  if (r->failure)
    return report_failure(c, r->failure, false);
  const auto ms = [](std::optional<canopen::Duration> d) -> json {
    if (!d) return nullptr;
    return std::chrono::duration<double, std::milli>(*d).count();
  };
  const master::AxisMoveReport& m = r->axes.front();
  if (c.json) {
    put_document(c, json{{"ok", true},
                         {"mode", a.mode},
                         {"axis",
                          {{"axis", axis->name},
                           {"node", axis->node},
                           {"start_counts", m.start},
                           {"target_counts", m.target},
                           {"position_counts", m.position},
                           {"position_deg", axis->degrees_of(m.position)},
                           // 0x6081 / 0x6083 as written; csp writes neither (the master interpolates).
                           {"profile_velocity", a.mode == "pp" ? json(m.velocity) : json(nullptr)},
                           {"profile_acceleration", a.mode == "pp" ? json(m.acceleration) : json(nullptr)},
                           {"arrival_ms", ms(m.arrival)}}},
                         {"duration_ms", ms(r->duration)}});
  } else {
    put(fmt::format("{:6} node {:3}  {} -> {} counts ({:.4f} deg), at {} counts{}", axis->name, axis->node, m.start,
                    m.target, axis->degrees_of(m.target), m.position,
                    m.arrival ? fmt::format(" after {:.1f} ms",
                                            std::chrono::duration<double, std::milli>(*m.arrival).count())
                              : std::string(" (already there)")));
  }
  return kExitOk;
}

}  // namespace

void add_move(CLI::App& app, std::vector<Command>& out) {
  auto* move = app.add_subcommand(
      "move", "move one axis to a position (profile position, or cyclic synchronous position on SYNC)");
  auto a = std::make_shared<MoveArgs>();
  move->add_option("axis", a->axis, "axis name or node-ID")->required();
  move->add_option("--target", a->target,
                   "where to: counts of 0x6064's frame (with --deg output degrees; with --relative "
                   "from where the axis stands)")
      ->required();
  move->add_flag("--deg", a->deg, "--target is in output degrees");
  move->add_flag("--relative", a->relative, "--target is a distance from the axis's position");
  move->add_option("--mode", a->mode, "pp: profile position (the drive plans); csp: cyclic synchronous "
                                      "position on a 2 ms SYNC (the master interpolates)")
      ->type_name("{pp,csp}");
  move->add_option("--velocity", a->velocity,
                   "speed limit, counts/s (default: the axis's [axis.homing] switch search speed)");
  move->add_option("--acceleration", a->acceleration,
                   "acceleration limit, counts/s^2 (default: the axis's [axis.homing] acceleration)");
  out.push_back({move, [a](const Context& c) { return cmd_move(c, *a); }});
}

}  // namespace ds402_master
