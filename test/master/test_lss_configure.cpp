// LSS (CiA 305) end to end on virtual time: five drives started without a
// node-ID are found by fastscan, given their axes' node-IDs by the master
// (master/lss_configure.hpp), boot, and are then brought up and homed as any
// others; a device no axis has is named and left alone.

#include <catch2/catch.hpp>

#include <algorithm>

#include "master/lss_configure.hpp"
#include "master_rig.hpp"

namespace {

using namespace test_master;

master::LssConfigureReport configure(Rig& rig) {
  master::LssConfigureRequest request;
  request.axes = master::axis_lss_addresses(rig.master->robot());
  request.step_timeout = 10ms;
  auto r = rig.run<master::LssConfigureReport>(
      [&](auto done) { master::lss_configure(*rig.master, request, done); }, 60s);
  REQUIRE(r);
  return *r;
}

}  // namespace

TEST_CASE("LSS: five unconfigured drives are silent, get their axes' node-IDs by fastscan, boot, and home",
          "[master][lss]") {
  RigOptions options;
  options.unconfigured = true;
  // The drives' serial numbers are not their node-IDs: node 1's drive is serial 0x5101, ...
  options.tweak_drives = [](emulator::RobotSetup& setup) {
    for (auto& d : setup.drives) d.device.identity.serial_number = 0x5100U + d.settings.node;
  };
  options.tweak_master = [](cia402::RobotSettings& robot) {
    for (auto& a : robot.axes) a.serial_number = 0x5100U + a.node;
  };
  Rig rig(options);
  rig.executor.run_for(500ms);
  // Nothing but LSS could make them speak, and nothing did.
  CHECK(rig.robot->drives().empty());
  CHECK(rig.robot->unconfigured_count() == 5);
  const std::size_t before = rig.recording->sent.size();

  const auto r = configure(rig);
  INFO(r.failure.text());
  REQUIRE_FALSE(r.failure);
  REQUIRE(r.configured.size() == 5);
  std::vector<std::uint8_t> nodes;
  for (const auto& k : r.configured) {
    CHECK(k.address.serial_number == 0x5100U + k.node);
    CHECK(k.address.product_code == 0x402U);
    nodes.push_back(k.node);
  }
  std::sort(nodes.begin(), nodes.end());
  CHECK(nodes == std::vector<std::uint8_t>{1, 2, 3, 4, 5});
  // 5 x (1 + 4 x 33) fastscan steps, the final restart and identify, 10 ms each.
  CHECK(r.duration >= 5 * 133 * 10ms + 20ms);
  CHECK(r.duration < 5 * 133 * 10ms + 200ms);
  CHECK(rig.robot->unconfigured_count() == 0);
  // Every frame the master sent was LSS (0x7E5) or its own heartbeat.
  for (std::size_t i = before; i < rig.recording->sent.size(); ++i) {
    const auto& f = rig.recording->sent[i];
    CHECK((f.id == 0x7E5 || f.id == 0x77F));
  }
  // Each drive now is the axis it was found as: its 0x1018:4 and node-ID.
  for (std::uint8_t node = 1; node <= 5; ++node) {
    INFO("node " << int(node));
    REQUIRE(rig.robot->find(node) != nullptr);
    CHECK(rig.robot->drive(node).dictionary().get<std::uint32_t>(0x1018, 4) == 0x5100U + node);
  }
  // Bring-up checks the serial numbers (0x1018:4 against serial_number), and home-all homes them.
  const auto up = rig.bring_up();
  INFO(up.failure.text());
  REQUIRE_FALSE(up.failure);
  const auto homed = rig.home_all({{1, 2, 3, 4, 5}});
  INFO(homed.failure.text());
  CHECK(homed.complete());

  // A second scan finds nobody: one restart step and the identify, no answer.
  const auto again = configure(rig);
  CHECK_FALSE(again.failure);
  CHECK(again.configured.empty());
  CHECK(again.duration == 20ms);
}

TEST_CASE("LSS: a device no axis has is named, left without a node-ID, and the run fails", "[master][lss]") {
  RigOptions options;
  options.unconfigured = true;
  options.emulated = {1, 2};
  // The master knows node 1's drive only.
  options.tweak_master = [](cia402::RobotSettings& robot) {
    for (auto& a : robot.axes) a.serial_number = a.node == 1 ? std::optional<std::uint32_t>(1) : std::nullopt;
  };
  Rig rig(options);
  const auto r = configure(rig);
  CHECK(r.failure.kind == master::FailureKind::WrongDevice);
  REQUIRE(r.unknown);
  CHECK(r.unknown->serial_number == 2);
  CHECK_THAT(r.failure.text(), Catch::Contains("serial 0x00000002") && Catch::Contains("no axis of"));
  // Node 1 may have been found first and configured; node 2's drive stays silent.
  CHECK(rig.robot->find(2) == nullptr);
  CHECK(rig.robot->unconfigured_count() >= 1);
}

TEST_CASE("LSS: two axes one device could match are refused before any scan", "[master][lss]") {
  cia402::RobotSettings robot = test_master::paper_setup().settings;
  robot.axes[0].serial_number = 7;
  robot.axes[1].serial_number = 7;
  robot.axes[1].product_code = std::nullopt;  // matches any product, so also axis 0's
  CHECK_THROWS_WITH(master::axis_lss_addresses(robot), Catch::Contains("axes x and y could have the same LSS address"));
  robot.axes[1].product_code = 0x999;  // now they differ in the product code
  CHECK(master::axis_lss_addresses(robot).size() == robot.axes.size());
}

TEST_CASE("LSS: a fastscan answer lost on the way is noticed (identify non-configured) and the scan runs again",
          "[master][lss]") {
  RigOptions options;
  options.unconfigured = true;
  options.emulated = {1};  // one device: each answer is the only one to its step
  Rig rig(options);
  // The third fastscan answer (cs 0x4F on 0x7E4) to reach the master is lost.
  int answers = 0;
  rig.recording->drop_received = [&](const canopen::Frame& f) {
    return f.id == 0x7E4 && f.len == 8 && f.data[0] == 0x4F && ++answers == 3;
  };
  const auto r = configure(rig);
  INFO(r.failure.text());
  REQUIRE_FALSE(r.failure);
  CHECK(r.configured.size() == 1);
  CHECK(rig.sink->contains("the fastscan lost it", spdlog::level::warn));
  CHECK(rig.robot->unconfigured_count() == 0);
}
