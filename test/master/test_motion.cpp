// Coordinated moves (master/motion.hpp) against the emulated robot on the sim
// bus, virtual time: profile position with synchronized profiles, and cyclic
// synchronous position on the master's SYNC.

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

#include "cia402/objects.hpp"
#include "master/motion.hpp"
#include "master_rig.hpp"

using namespace test_master;

namespace {

// Unequal distances (one axis standing still) so that the scaling matters.
const std::vector<std::int32_t> kTargets{20000, -5000, 0, 1000, 13333};

master::MoveReport run_move(Rig& rig, bool cyclic) {
  std::vector<master::AxisMoveTarget> axes;
  for (std::uint8_t n = 1; n <= 5; ++n)
    axes.push_back(master::AxisMoveTarget{n, kTargets[n - 1u]});
  auto r = rig.run<master::MoveReport>([&](auto done) {
    if (cyclic)
      rig.master->move_cyclic(master::CyclicMoveRequest{axes, 2ms, std::nullopt}, done);
    else
      rig.master->move(master::MoveRequest{axes, std::nullopt}, done);
  });
  if (!r) {
    for (const auto& l : rig.sink->lines())
      UNSCOPED_INFO(l.text);
  }
  REQUIRE(r);
  return *r;
}

std::size_t frames_with_id(const Rig& rig, std::uint32_t id, std::size_t from) {
  return static_cast<std::size_t>(std::count_if(rig.recording->sent.begin() + static_cast<long>(from),
                                                rig.recording->sent.end(),
                                                [id](const canopen::Frame& f) { return f.id == id; }));
}

}  // namespace

TEST_CASE("synchronized_profile gives every axis the same time shape within its limits", "[motion]") {
  const std::vector<double> d{20000, -5000, 0, 1000};
  const auto p = master::synchronized_profile(d, {80000, 80000, 80000, 10000}, {400000, 400000, 400000, 400000});
  REQUIRE(p.velocity.size() == 4);
  for (std::size_t i = 0; i < d.size(); ++i) {
    CHECK(p.velocity[i] <= (i == 3 ? 10000.0 : 80000.0) + 1e-9);
    CHECK(p.acceleration[i] <= 400000.0 + 1e-9);
    if (std::abs(d[i]) >= 1) {
      // The same normalised profile: v_i / D_i and a_i / D_i equal for all.
      CHECK(p.velocity[i] / std::abs(d[i]) == Approx(p.velocity[0] / d[0]));
      CHECK(p.acceleration[i] / std::abs(d[i]) == Approx(p.acceleration[0] / d[0]));
    }
  }
  // The slowest axis (the longest at 80000; 1000 at 10000 is not limiting) is at its limit.
  CHECK(p.velocity[0] == Approx(80000));
  CHECK(p.duration_s == Approx(20000.0 / 80000 + 80000.0 / 400000));
}

TEST_CASE("quintic blend: ends at rest, duration respects the limits", "[motion]") {
  CHECK(master::quintic_blend(0) == 0);
  CHECK(master::quintic_blend(1) == 1);
  CHECK(master::quintic_blend(0.5) == Approx(0.5));
  const double t = master::quintic_duration({13333, 0}, {80000, 80000}, {400000, 400000});
  // Peak velocity 1.875 D / T and acceleration 5.7735 D / T^2 at or below the limits.
  CHECK(1.875 * 13333 / t <= 80000 * (1 + 1e-12));
  CHECK(10.0 / std::sqrt(3.0) * 13333 / (t * t) <= 400000 * (1 + 1e-12));
}

TEST_CASE("profile position move: the axes start together and arrive together", "[motion][402]") {
  Rig rig;
  REQUIRE(!rig.bring_up().failure);
  const auto r = run_move(rig, false);
  INFO(r.failure.text());
  REQUIRE(r.complete());
  REQUIRE(r.axes.size() == 5);
  for (std::size_t i = 0; i < 5; ++i) {
    const auto& a = r.axes[i];
    INFO("node " << int(a.node) << " arrival " << (a.arrival ? a.arrival->count() : -1) << " ns, v "
                  << a.velocity << " a " << a.acceleration << " from " << a.start);
    CHECK(a.target == kTargets[i]);
    if (a.start == a.target) {
      CHECK_FALSE(a.arrival);  // node 3 stands at its target: no set-point
      continue;
    }
    REQUIRE(a.arrival);
    // Target reached means |0x607A - 0x6064| <= 0x6067 (10 counts) at rest.
    CHECK(std::abs(a.position - a.target) <= 10);
    CHECK(std::abs(rig.drive_position(a.node) - a.target) <= 10);
    CHECK(rig.robot->drive(a.node).dictionary().get<std::int8_t>(0x6061, 0) == 1);
  }
  // One burst of RPDO edges: the drives start in the same control cycle (1 ms)
  // and, with the same time shapes, arrive within a control cycle or two.
  // (start_spread is when each acknowledge was seen: the TPDOs of five drives
  // changing at once queue behind each other, so it is not checked here.)
  CHECK(r.arrival_spread <= 2ms);
  // Each axis arrives about when the common profile says (plus frame and cycle times).
  for (const auto& a : r.axes) {
    if (!a.arrival)
      continue;
    CHECK(*a.arrival >= r.planned - 2ms);
    CHECK(*a.arrival <= r.planned + 5ms);
  }
}

TEST_CASE("cyclic synchronous position move on the master's SYNC", "[motion][402]") {
  Rig rig;
  REQUIRE(!rig.bring_up().failure);
  const std::size_t from = rig.recording->sent.size();
  const auto r = run_move(rig, true);
  INFO(r.failure.text());
  REQUIRE(r.complete());
  for (std::size_t i = 0; i < 5; ++i) {
    const auto& a = r.axes[i];
    INFO("node " << int(a.node) << " arrival " << (a.arrival ? a.arrival->count() : -1) << " ns");
    REQUIRE(a.arrival);
    CHECK(std::abs(a.position - a.target) <= 10);
    CHECK(rig.robot->drive(a.node).dictionary().get<std::int8_t>(0x6061, 0) == 8);
    // RPDO2, TPDO2 and TPDO4 back to event driven.
    CHECK(rig.robot->drive(a.node).dictionary().get<std::uint8_t>(0x1401, 2) == 255);
    CHECK(rig.robot->drive(a.node).dictionary().get<std::uint8_t>(0x1801, 2) == 255);
    CHECK(rig.robot->drive(a.node).dictionary().get<std::uint8_t>(0x1803, 2) == 255);
    // One RPDO2 per SYNC cycle while the targets were sent.
    CHECK(frames_with_id(rig, 0x300U + a.node, from) >= static_cast<std::size_t>(r.planned / 2ms));
  }
  // SYNC every 2 ms over the profile's duration and until the axes stand, then no more.
  const std::size_t syncs = frames_with_id(rig, 0x080, from);
  CHECK(syncs >= static_cast<std::size_t>(r.planned / 2ms));
  CHECK(syncs <= static_cast<std::size_t>(r.planned / 2ms) + 15);
  rig.executor.run_until([] { return false; }, rig.executor.now() + 100ms);
  CHECK(frames_with_id(rig, 0x080, from) == syncs);
  // Every axis gets its final target on the same SYNC, and is seen standing
  // on it (TPDO2 on every SYNC, TPDO4 on every second) a few cycles later.
  for (const auto& a : r.axes)
    CHECK(*a.arrival <= r.planned + 12ms);
  CHECK(r.arrival_spread <= 4ms);
}

TEST_CASE("a move to an axis that is not configured fails clearly", "[motion]") {
  Rig rig;
  REQUIRE(!rig.bring_up().failure);
  auto r = rig.run<master::MoveReport>([&](auto done) {
    rig.master->move(master::MoveRequest{{{9, 100}}, std::nullopt}, done);
  });
  REQUIRE(r);
  CHECK(r->failure.kind == master::FailureKind::BadArgument);
  CHECK_THAT(r->failure.message, Catch::Contains("node 9"));
}
