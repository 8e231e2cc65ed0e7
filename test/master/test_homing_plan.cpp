// The master's arithmetic and tables without a bus: homing time-out, the
// switch-to-index verdict, home-all groups, drive error names, and the
// process image decoding TPDO frames.

#include <catch2/catch.hpp>
#include <type_traits>

#include "canopen/frame.hpp"
#include "canopen/service_driver.hpp"
#include "canopen/sim_bus.hpp"
#include "canopen/sim_executor.hpp"
#include "cia402/homing_errors.hpp"
#include "emulator/homing_engine.hpp"
#include "master/drive_errors.hpp"
#include "master/homing_plan.hpp"
#include "master/process_image.hpp"
#include "support/test_sink.hpp"

using namespace std::chrono_literals;

namespace {

cia402::AxisSettings paper_axis() {
  cia402::AxisSettings
      a;  // 16000 counts/rev, 1:100, -175..175 deg, 80000 / 4000 counts/s, 400000 counts/s²
  a.name = "x";
  a.node = 1;
  return a;
}

double seconds(canopen::Duration d) {
  return std::chrono::duration<double>(d).count();
}

}  // namespace

TEST_CASE("homing time-out: travel / Vsw + 2 index periods / Vz + ramps, with margins",
          "[master][homing]") {
  const auto axis = paper_axis();
  // travel 350 deg = 1555555.6 counts; / 80000 = 19.444 s; 2 x 16000 / 4000 = 8 s; 6 x 80000 /
  // 400000 = 1.2 s
  const double variable = 1555555.5556 / 80000.0 + 8.0 + 1.2;
  CHECK(seconds(master::homing_timeout(axis, 3)) ==
        Approx(variable * master::kHomingTimeoutFactor + 2.0).epsilon(1e-6));
  // A cam method that may reverse at a limit travels the range twice.
  const double reversing = 2 * 1555555.5556 / 80000.0 + 8.0 + 1.2;
  CHECK(seconds(master::homing_timeout(axis, 7)) ==
        Approx(reversing * master::kHomingTimeoutFactor + 2.0).epsilon(1e-6));
  // Slower speeds, longer time-out.
  auto slow = axis;
  slow.homing.switch_search_speed = 40000;
  CHECK(master::homing_timeout(slow, 3) > master::homing_timeout(axis, 3));
  // The configuration's timeout_s replaces the derivation.
  auto fixed = axis;
  fixed.homing.timeout_s = 4.5;
  CHECK(master::homing_timeout(fixed, 3) == 4500ms);
}

TEST_CASE("switch-to-index distance: warned below the margin and above P minus the margin",
          "[master][homing]") {
  const auto mid = master::judge_index_distance(8000, 16000, 0.1);
  CHECK_FALSE(mid.too_close);
  CHECK(mid.warning.empty());
  CHECK(mid.fraction_of_period == Approx(0.5));
  CHECK(mid.margin == 1600);

  const auto near = master::judge_index_distance(1200, 16000, 0.1);
  CHECK(near.too_close);
  CHECK_THAT(near.warning, Catch::Contains("1200 counts after the home switch edge"));
  CHECK_THAT(near.warning, Catch::Contains("one index period"));

  const auto far = master::judge_index_distance(15000, 16000, 0.1);
  CHECK(far.too_close);
  CHECK_THAT(far.warning, Catch::Contains("1000 counts"));

  CHECK_FALSE(master::judge_index_distance(1600, 16000, 0.1).too_close);  // exactly at the margin
  CHECK(master::judge_index_distance(1599, 16000, 0.1).too_close);
}

TEST_CASE("home-all groups: --order, then the configuration's groups, then all together",
          "[master][homing]") {
  cia402::RobotSettings robot = cia402::default_robot_settings();  // x..b = nodes 1..5
  using Groups = std::vector<std::vector<std::uint8_t>>;
  CHECK(master::home_groups(robot, std::nullopt) == Groups{{1, 2, 3, 4, 5}});
  robot.home_groups = {{"a", "b"}, {"x", "y", "z"}};
  CHECK(master::home_groups(robot, std::nullopt) == Groups{{4, 5}, {1, 2, 3}});
  CHECK(master::home_groups(robot, std::string("z,x+y,5+4")) == Groups{{3}, {1, 2}, {5, 4}});
  CHECK_THROWS_WITH(master::home_groups(robot, std::string("x,q")),
                    Catch::Contains("\"q\" is not an axis"));
  CHECK_THROWS_WITH(master::home_groups(robot, std::string("x,x")), Catch::Contains("named twice"));
  CHECK_THROWS_WITH(master::home_groups(robot, std::string("x,,y")),
                    Catch::Contains("empty axis name"));
}

TEST_CASE("drive error codes read as words, every homing error of the drive included",
          "[master][402]") {
  // The drive's codes (emulator::HomingError is cia402::HomingError: one table).
  static_assert(std::is_same_v<emulator::HomingError, cia402::HomingError>);
  for (const auto e : cia402::kHomingErrors) {
    const auto code = static_cast<std::uint16_t>(e);
    INFO("code 0x" << std::hex << code);
    CHECK(master::is_homing_error_code(code));
    REQUIRE(master::drive_error_name(code));
    CHECK(std::string(*master::drive_error_name(code)) ==
          "homing error: " + std::string(cia402::to_string(e)));
  }
  CHECK_FALSE(master::is_homing_error_code(0xFF00));
  CHECK_FALSE(master::is_homing_error_code(0xFF0A));
  CHECK(cia402::homing_error_of_code(0xFF08) == cia402::HomingError::IndexNotFound);
  CHECK(master::describe_drive_error(0x8611) ==
        "0x8611 following error (|0x60F4| above 0x6065 for longer than 0x6066)");
  CHECK(master::describe_drive_error(0xFF04) ==
        "0xFF04 homing error: a limit switch the method does not use became active");
  CHECK(master::describe_drive_error(0x0000) == "no error");
  CHECK_THAT(master::describe_drive_error(0x2399), Catch::StartsWith("0x2399 current"));
}

TEST_CASE(
    "process image: TPDO1 and TPDO2 land in the image, a silent node is lost after 3 event timers",
    "[master][pdo]") {
  canopen::SimExecutor executor;
  canopen::SimBus bus(executor);
  auto master_end = bus.attach("master");
  auto drive_end = bus.attach("drive");
  canopen::ServiceDriver driver(executor, *master_end, test_support::null_logger());
  const std::vector<std::uint8_t> nodes{2, 7};
  master::ProcessImage image(nodes, master::ImageOptions{}, test_support::null_logger());
  image.add_to(driver);
  std::vector<master::NodeLostEvent> lost;
  std::vector<master::ImageUpdate> updates;
  image.on_lost([&](const master::NodeLostEvent& e) { lost.push_back(e); });
  image.on_update([&](const master::ImageUpdate& u) { updates.push_back(u); });
  image.set_active(true, executor.now());
  CHECK(image.lost_after() == 300ms);

  // The master's OD holds the drives' default map: node 7 (slot 1) TPDO2 -> RPDO 6.
  const auto layout = master::expected_drive_tpdo(2, 7);
  CHECK(layout.cob_id == 0x287);
  CHECK(layout.mapping == std::array<std::uint32_t, 2>{0x60410010, 0x60640020});
  CHECK(master::expected_drive_tpdo(1, 2).mapping[1] == 0x60610008);
  CHECK(image.dictionary().get<std::uint32_t>(0x1405, 1) == 0x287);
  CHECK(image.dictionary().get<std::uint16_t>(0x1405, 5) == 300);  // deadline: 3 x 100 ms
  CHECK(image.dictionary().get<std::uint16_t>(0x1406, 5) == 0);    // TPDO3 is not monitored

  // Node 7: TPDO1 statusword 0x1637 mode 6; TPDO2 statusword 0x1637 position -123456.
  REQUIRE_FALSE(drive_end->send(canopen::Frame::make(0x187, {0x37, 0x16, 0x06})));
  REQUIRE_FALSE(drive_end->send(canopen::Frame::make(0x287, {0x37, 0x16, 0xC0, 0x1D, 0xFE, 0xFF})));
  executor.run_for(10ms);
  const master::DriveImage* d = image.drive(7);
  REQUIRE(d != nullptr);
  CHECK(d->statusword == 0x1637);
  CHECK(d->mode_display == 6);
  CHECK(d->position_actual == -123456);
  CHECK(d->has_position());
  CHECK(master::statusword_homed(d->statusword, d->mode_display));
  CHECK_FALSE(
      master::statusword_homed(d->statusword, 1));  // bit 12 means something else outside mode 6
  REQUIRE(updates.size() == 2);
  CHECK(updates[1].node == 7);
  CHECK(updates[1].tpdo == 2);
  CHECK_FALSE(image.drive(2)->has_position());
  CHECK(image.drive(3) == nullptr);

  // No more PDOs from node 7: lost 300 ms after the last of its monitored
  // TPDOs (TPDO2); back with the first TPDO that comes again.
  const canopen::TimePoint last = *d->last_received[1];
  executor.run_for(1s);
  REQUIRE(lost.size() == 1);
  CHECK(lost[0].node == 7);
  CHECK(lost[0].lost);
  CHECK(lost[0].time == last + 300ms);
  CHECK(d->lost);
  REQUIRE_FALSE(drive_end->send(canopen::Frame::make(0x287, {0x37, 0x16, 0x00, 0x00, 0x00, 0x00})));
  executor.run_for(10ms);
  REQUIRE(lost.size() == 2);
  CHECK_FALSE(lost[1].lost);
  CHECK_FALSE(d->lost);
  // One monitored TPDO overdue while the other comes (lost frames, each
  // carries the statusword) is not a lost node.
  for (int i = 0; i < 10; ++i) {
    executor.run_for(100ms);
    REQUIRE_FALSE(drive_end->send(canopen::Frame::make(0x287, {0x37, 0x16, 0x00, 0x00, 0x00, 0x00})));
  }
  executor.run_for(10ms);
  CHECK(lost.size() == 2);
  CHECK_FALSE(d->lost);
  CHECK(d->position_actual == 0);
  image.remove_from(driver);

  CHECK_THROWS_AS(master::ProcessImage(std::vector<std::uint8_t>{0}, {}, nullptr),
                  std::invalid_argument);
  CHECK_THROWS_AS(master::ProcessImage(std::vector<std::uint8_t>{4, 4}, {}, nullptr),
                  std::invalid_argument);
}
