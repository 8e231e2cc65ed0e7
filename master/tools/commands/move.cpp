// ds402-master move AXIS --target V: jog one axis to a position, in profile
// position (CiA 402 mode 1: the drive plans the trapezoid) or cyclic
// synchronous position (mode 8: the master interpolates and produces SYNC),
// through Master::move / Master::move_cyclic (master/motion.hpp). The target
// is absolute in 0x6064's frame (counts, or output degrees with --deg), or
// relative to where the axis stands (--relative); a target outside the axis's
// configured travel is refused before anything moves. The drive is left in
// Operation enabled, standing at the target.
//
// --mode pv --target V --duration S: profile velocity (mode 3): 0x60FF = V
// (counts/s, or output degrees/s with --deg) for S seconds, then 0 and the
// drive's ramp (0x6084) to standstill; refused before it starts when the
// axis would come to rest beyond its travel. --mode csv: the same in cyclic
// synchronous velocity (mode 9) on the master's SYNC (2 ms, COB-ID 0x080),
// which the drive takes 0x60FF at; SYNC runs until the axis is at rest (a
// drive whose SYNC stops while it moves quick-stops).

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <memory>

#include "arguments.hpp"
#include "cli/cli11.hpp"
#include "commands.hpp"
#include "canopen/od_types.hpp"
#include "canopen/sync.hpp"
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
  std::optional<double> duration_s;    ///< pv: how long at the target velocity
};

/// The SDO transfer `start` begins, run to its end; nullopt if interrupted.
template <class Start>
std::optional<canopen::SdoResult> transfer(Session& s, Start start) {
  return s.run<canopen::SdoResult>([&](auto done) {
    start([done](const canopen::SdoResult& r) {
      canopen::SdoResult copy = r;
      copy.data = {};
      done(copy);
    });
  });
}

int sdo_failure(const Context& c, const canopen::SdoResult& r) {
  master::Failure f{r.timed_out() ? master::FailureKind::MissingNode : master::FailureKind::SdoFailed, r.node,
                    fmt::format("node {} 0x{:04X}:{:02X}: {}", r.node, r.index, r.sub_index, r.error.message()),
                    "check that the drive is operational and offers profile velocity (0x6502 bit 2)"};
  return report_failure(c, f, false);
}

/// A scalar as an SDO download carries it (canopen::encode: little-endian).
template <canopen::ScalarValue T>
std::vector<std::uint8_t> little_endian(T value) {
  std::vector<std::uint8_t> bytes(canopen::encoded_size<T>());
  canopen::encode(value, bytes.data());
  return bytes;
}

int cmd_move_velocity(const Context& c, const MoveArgs& a, const cia402::AxisSettings& axis) {
  const bool cyclic = a.mode == "csv";
  if (a.relative) {
    print_error("--relative goes with a position (pp, csp); in pv --target is a velocity");
    return kExitBadArguments;
  }
  if (!a.duration_s || !std::isfinite(*a.duration_s) || *a.duration_s <= 0.0 || *a.duration_s > 3600.0) {
    print_error(fmt::format("--mode {} runs for --duration S seconds: give 0 < S <= 3600", a.mode));
    return kExitBadArguments;
  }
  if (a.velocity) {
    print_error(fmt::format("--mode {}: the velocity is --target; --velocity limits pp and csp moves", a.mode));
    return kExitBadArguments;
  }
  const double counts_per_deg = axis.counts_per_output_degree();
  const double v = std::round(a.deg ? a.target * counts_per_deg : a.target);
  if (std::abs(v) > 0x7FFF'FFFF) {
    print_error(fmt::format("--target {}: 0x60FF holds at most 2147483647 counts/s", a.target));
    return kExitBadArguments;
  }
  const auto node = axis.node;
  Session s(c);
  const auto up = s.run<master::BringUpReport>([&](auto done) { s.master->bring_up({node}, done); });
  if (!up)
    return interrupted(c);
  if (up->failure)
    return report_failure(c, up->failure, false);
  const master::DriveImage* image = s.master->image().drive(node);
  if (image == nullptr || !image->has_position()) {
    print_error(fmt::format("no position of axis {} has come in a TPDO", axis.name));
    return kExitMissingNode;
  }
  const std::int32_t start = image->position_actual;
  // The deceleration the stop will use: --acceleration (written), else the drive's 0x6084.
  double deceleration = a.acceleration.value_or(0.0);
  if (a.acceleration) {
    for (const std::uint16_t index : {std::uint16_t{0x6083}, std::uint16_t{0x6084}}) {
      const auto w = transfer(s, [&](auto cb) {
        s.master->sdo_write(node, index, 0, little_endian(static_cast<std::uint32_t>(*a.acceleration)), cb);
      });
      if (!w) return interrupted(c);
      if (!*w) return sdo_failure(c, *w);
    }
  } else {
    std::uint32_t read = 0;
    const auto r = s.run<canopen::SdoResult>([&](auto done) {
      s.master->sdo_read(node, 0x6084, 0, [&read, done](const canopen::SdoResult& x) {
        if (x && x.data.size() == 4) read = canopen::decode<std::uint32_t>(x.data.data());
        canopen::SdoResult copy = x;
        copy.data = {};
        done(copy);
      });
    });
    if (!r) return interrupted(c);
    if (!*r) return sdo_failure(c, *r);
    deceleration = read;
  }
  if (deceleration <= 0.0) {
    print_error(fmt::format("axis {}: 0x6084 profile deceleration is 0; give --acceleration", axis.name));
    return kExitBadArguments;
  }
  // Where it would rest: the run at v, then the ramp down (csv stops at the
  // drive's own, steeper, corner acceleration: 0x6084 over-estimates it).
  const double rest = start + v * *a.duration_s + (v < 0 ? -1.0 : 1.0) * v * v / (2.0 * deceleration);
  const double low = axis.travel_min_deg * counts_per_deg;
  const double high = axis.travel_max_deg * counts_per_deg;
  if (rest < low || rest > high) {
    print_error(fmt::format("{:.0f} counts/s for {} s from {} counts would bring axis {} to rest at {:.0f} counts "
                            "({:.2f} deg), outside its travel ({} .. {} deg)",
                            v, *a.duration_s, start, axis.name, rest, rest / counts_per_deg, axis.travel_min_deg,
                            axis.travel_max_deg));
    return kExitBadArguments;
  }
  // SYNC first in csv: the drive takes 0x60FF at each one.
  std::unique_ptr<canopen::SyncProducer> sync;
  if (cyclic) {
    constexpr std::uint32_t kSyncProducer = 0x4000'0080;  // 0x1005: bit 30 produce, COB-ID 0x080
    sync = std::make_unique<canopen::SyncProducer>(kSyncProducer, 2000, 0, c.logger);
    s.master->driver().add(*sync);
    sync->set_active(true, s.executor.now());
    s.master->driver().poke();
  }
  struct SyncOff {
    Session& s;
    std::unique_ptr<canopen::SyncProducer>& sync;
    ~SyncOff() {
      if (!sync) return;
      sync->set_active(false, s.executor.now());
      s.master->driver().remove(*sync);
    }
  } sync_off{s, sync};
  // The mode with 0x60FF = 0, Operation enabled, then the velocity.
  const auto write = [&](std::uint16_t index, std::vector<std::uint8_t> bytes) {
    return transfer(s, [&](auto cb) { s.master->sdo_write(node, index, 0, bytes, cb); });
  };
  const std::int8_t mode = cyclic ? 9 : 3;
  for (const auto& [index, bytes] : {std::pair{std::uint16_t{0x60FF}, little_endian(std::int32_t{0})},
                                     std::pair{std::uint16_t{0x6060}, little_endian(mode)}}) {
    const auto w = write(index, bytes);
    if (!w) return interrupted(c);
    if (!*w) return sdo_failure(c, *w);
  }
  const auto enabled = s.run<master::Failure>(
      [&](auto done) { s.master->drive_to(node, cia402::DriveState::OperationEnabled, done); });
  if (!enabled) return interrupted(c);
  if (*enabled) return report_failure(c, *enabled, false);
  const auto t0 = s.executor.now();
  if (const auto w = write(0x60FF, little_endian(static_cast<std::int32_t>(v))); !w || !*w) {
    return w ? sdo_failure(c, *w) : interrupted(c);
  }
  double fastest = 0.0;
  const auto watch = [&](canopen::Duration d) {
    const auto until = s.executor.now() + d;
    while (s.executor.now() < until && !g_interrupted.load()) {
      s.run_for(std::chrono::milliseconds(10));
      fastest = std::max(fastest, std::abs(static_cast<double>(image->velocity_actual)));
    }
  };
  watch(std::chrono::duration_cast<canopen::Duration>(std::chrono::duration<double>(*a.duration_s)));
  // Stop: 0x60FF = 0 (also when interrupted: the axis must not run on).
  const bool interrupted_run = g_interrupted.load();
  g_interrupted.store(false);
  const auto stop = write(0x60FF, little_endian(std::int32_t{0}));
  if (interrupted_run) {
    g_interrupted.store(true);
    return interrupted(c);
  }
  if (!stop) return interrupted(c);
  if (!*stop) return sdo_failure(c, *stop);
  // Standstill: the TPDO's velocity 0 (at most the ramp's time and a second).
  const auto limit = s.executor.now() + std::chrono::duration_cast<canopen::Duration>(
                                            std::chrono::duration<double>(std::abs(v) / deceleration + 1.0));
  while (image->velocity_actual != 0 && s.executor.now() < limit && !g_interrupted.load())
    s.run_for(std::chrono::milliseconds(10));
  if (image->velocity_actual != 0) {
    return report_failure(c,
                          master::Failure{master::FailureKind::StateTimeout, node,
                                          fmt::format("axis {} still moves ({} counts/s) after 0x60FF = 0",
                                                      axis.name, image->velocity_actual),
                                          "check the drive's 0x6084 and its state"},
                          false);
  }
  const double seconds = std::chrono::duration<double>(s.executor.now() - t0).count();
  const std::int32_t end = image->position_actual;
  if (c.json) {
    put_document(c, json{{"ok", true},
                         {"mode", a.mode},
                         {"axis",
                          {{"axis", axis.name},
                           {"node", node},
                           {"start_counts", start},
                           {"target_velocity", v},
                           {"fastest_velocity", fastest},
                           {"position_counts", end},
                           {"position_deg", axis.degrees_of(end)}}},
                         {"duration_ms", seconds * 1000.0}});
  } else {
    put(fmt::format("{:6} node {:3}  {} {:.0f} counts/s for {} s (fastest seen {:.0f}): {} -> {} counts ({:.4f} deg)",
                    axis.name, node, a.mode, v, *a.duration_s, fastest, start, end, axis.degrees_of(end)));
  }
  return kExitOk;
}

int cmd_move(const Context& c, const MoveArgs& a) {
  const auto node = parse_node(c.robot, a.axis);
  const cia402::AxisSettings* axis = node ? c.robot.axis_by_node(*node) : nullptr;
  if (axis == nullptr) {
    print_error(fmt::format("\"{}\" is not an axis of {}; name one of its axes or its node-ID", a.axis,
                            c.robot.source));
    return kExitBadArguments;
  }
  if (a.mode != "pp" && a.mode != "csp" && a.mode != "pv" && a.mode != "csv") {
    print_error(fmt::format("--mode {}: use pp (profile position), csp (cyclic synchronous position on SYNC), "
                            "pv (profile velocity for --duration) or csv (cyclic synchronous velocity on SYNC)",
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
  if (a.mode == "pv" || a.mode == "csv") return cmd_move_velocity(c, a, *axis);
  if (a.duration_s) {
    print_error("--duration goes with --mode pv or csv; a pp or csp move ends at its target");
    return kExitBadArguments;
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
                   "from where the axis stands); pv, csv: the velocity, counts/s (--deg: degrees/s)")
      ->required();
  move->add_flag("--deg", a->deg, "--target is in output degrees");
  move->add_flag("--relative", a->relative, "--target is a distance from the axis's position");
  move->add_option("--mode", a->mode, "pp: profile position (the drive plans); csp: cyclic synchronous "
                                      "position on a 2 ms SYNC (the master interpolates); pv: profile "
                                      "velocity for --duration; csv: cyclic synchronous velocity on a 2 ms SYNC")
      ->type_name("{pp,csp,pv,csv}");
  move->add_option("--duration", a->duration_s, "pv, csv: seconds at the target velocity, then the ramp to rest");
  move->add_option("--velocity", a->velocity,
                   "speed limit, counts/s (default: the axis's [axis.homing] switch search speed)");
  move->add_option("--acceleration", a->acceleration,
                   "acceleration limit, counts/s^2 (default: the axis's [axis.homing] acceleration)");
  out.push_back({move, [a](const Context& c) { return cmd_move(c, *a); }});
}

}  // namespace ds402_master
