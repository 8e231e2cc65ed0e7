// The physical axis model: exact trapezoidal motion, encoder quantisation,
// index pulses, switch hysteresis and repeatability, end stops.

#include <algorithm>
#include <iterator>
#include <cmath>
#include <stdexcept>
#include <string>
#include <numeric>
#include <vector>

#include <catch2/catch.hpp>

#include "emulator/axis.hpp"
#include "emulator/motion_profile.hpp"
#include "homing_fixture.hpp"

using namespace emulator;
using namespace test_emulator;

TEST_CASE("A position move is a trapezoid that ends exactly on target", "[axis]") {
  MotionProfile p(0.0);
  REQUIRE(p.position_move(0.0, 100000.0, 40000.0, 100000.0, 50000.0));
  // 0.4 s up (8000 counts), 0.8 s down (16000 counts), cruise 76000 counts = 1.9 s.
  CHECK(p.at(0.4).velocity == Approx(40000.0));
  CHECK(p.at(0.4).position == Approx(8000.0));
  CHECK(p.at(2.3).position == Approx(84000.0));
  CHECK(p.at(2.7).velocity == Approx(20000.0));
  CHECK(p.at(3.1).position == Approx(100000.0));
  CHECK(p.at(3.2).position == 100000.0);
  CHECK(p.at_rest(3.1 + 1e-9));
  CHECK_FALSE(p.at_rest(3.0));

  SECTION("a short move never reaches the speed limit (triangle)") {
    MotionProfile q(0.0);
    REQUIRE(q.position_move(0.0, 1000.0, 40000.0, 100000.0, 100000.0));
    const double t_peak = std::sqrt(1000.0 / 100000.0);
    CHECK(q.at(t_peak).velocity == Approx(100000.0 * t_peak));
    CHECK(q.at(2.0 * t_peak + 1e-9).position == 1000.0);
  }
  SECTION("moving away from the target: brake, come back") {
    MotionProfile q(0.0);
    REQUIRE(q.velocity_move(0.0, 10000.0, 100000.0, 100000.0));
    REQUIRE(q.position_move(1.0, 0.0, 20000.0, 100000.0, 100000.0));
    const auto s = q.at(1.1);  // at rest at the turning point
    CHECK(s.velocity == Approx(0.0).margin(1e-9));
    CHECK(s.position == Approx(10000.0));  // 500 up the ramp + 9000 cruise + 500 braking
    CHECK(q.at(100.0).position == 0.0);
  }
  SECTION("bad rates are refused and change nothing") {
    MotionProfile q(5.0);
    CHECK_FALSE(q.position_move(0.0, 10.0, 0.0, 1.0, 1.0));
    CHECK_FALSE(q.velocity_move(0.0, 10.0, 1.0, -1.0));
    CHECK_FALSE(q.velocity_move(0.0, std::nan(""), 1.0, 1.0));
    CHECK(q.at(10.0).position == 5.0);
  }
}

TEST_CASE("Braking from v with deceleration a takes v^2 / 2a", "[axis]") {
  const double v = GENERATE(4000.0, 40000.0, -123456.0);
  const double a = GENERATE(50000.0, 1e6);
  INFO("v " << v << ", a " << a);
  AxisConfig c;
  c.record_truth_edges = false;
  Axis axis(c);
  REQUIRE(axis.command_velocity(v, a, a));
  axis.advance_to(canopen::TimePoint{5s});  // past the ramp
  REQUIRE(axis.demand().velocity == v);
  const double x0 = axis.truth().counts;
  REQUIRE(axis.command_stop(a));
  axis.advance_to(canopen::TimePoint{20s});
  CHECK(axis.demand().at_rest);
  CHECK(axis.truth().counts - x0 == Approx(v * std::abs(v) / (2.0 * a)).margin(1.0));
}

TEST_CASE("Edges and latches do not depend on the step size", "[axis]") {
  const auto run = [](canopen::Duration step) {
    Axis axis(homing_axis_config(HomeSwitchGeometry::Cam, 0.0, 3));
    std::vector<EdgeEvent> events;
    canopen::TimePoint t{};
    axis.command_velocity(60000.0, 200000.0, 200000.0);
    for (int leg = 0; leg < 4; ++leg) {
      const canopen::TimePoint end = t + 3s;
      while (t < end) {
        t += step;
        axis.advance_to(t, events);
      }
      axis.command_velocity(leg % 2 == 0 ? -60000.0 : 60000.0, 200000.0, 200000.0);
    }
    return events;
  };
  const auto coarse = run(std::chrono::milliseconds(1));
  const auto fine = run(std::chrono::microseconds(40));
  REQUIRE(coarse.size() == fine.size());
  REQUIRE(coarse.size() > 40);
  for (std::size_t i = 0; i < coarse.size(); ++i) {
    INFO("event " << i);
    CHECK(coarse[i].signal == fine[i].signal);
    CHECK(coarse[i].level == fine[i].level);
    CHECK(coarse[i].count == fine[i].count);
    CHECK(std::abs((coarse[i].time - fine[i].time).count()) <= 1);  // ns rounding
  }
}

TEST_CASE("The gated index latches its own count moving + and moving -: every latch is the state entered",
          "[axis]") {
  // count_entered: moving + floor(x); moving - the state below x, which
  // differs from floor(x) only on a count boundary.
  CHECK(count_entered(5.3, +1) == 5.0);
  CHECK(count_entered(5.3, -1) == 5.0);
  CHECK(count_entered(5.0, +1) == 5.0);
  CHECK(count_entered(5.0, -1) == 4.0);
  CHECK(count_entered(-2.0, -1) == -3.0);

  AxisConfig c;  // index angle 0, width 1 count: pulse k is exactly the state 16000 k
  c.initial_position_rad = -100.3 / c.counts_per_output_rad();  // 100.3 counts below the index at 0
  Axis axis(c);
  const double origin = std::floor(-100.3);
  const auto index_count = static_cast<std::int64_t>(0.0 - origin);  // the index's state, encoder frame
  REQUIRE(axis.command_position(static_cast<double>(index_count) + 100.0, 4000.0, 100000.0, 100000.0));
  std::vector<EdgeEvent> events;
  axis.advance_to(canopen::TimePoint{1s}, events);
  REQUIRE(axis.command_position(static_cast<double>(index_count) - 100.0, 4000.0, 100000.0, 100000.0));
  axis.advance_to(canopen::TimePoint{2s}, events);

  std::vector<EdgeEvent> index;
  std::copy_if(events.begin(), events.end(), std::back_inserter(index),
               [](const EdgeEvent& e) { return e.signal == Signal::IndexPulse; });
  REQUIRE(index.size() == 4);
  // Up: on at the pulse's lower end (its own state), off entering the state above.
  CHECK((index[0].level && index[0].direction == +1 && index[0].count == index_count));
  CHECK((!index[1].level && index[1].direction == +1 && index[1].count == index_count + 1));
  // Down: on at its upper end, entering its own state again - the same count
  // as moving up - and off entering the state below.
  CHECK((index[2].level && index[2].direction == -1 && index[2].count == index_count));
  CHECK((!index[3].level && index[3].direction == -1 && index[3].count == index_count - 1));
  CHECK_FALSE(axis.encoder_error());
}

TEST_CASE("The encoder counts floor(true angle) and the index is one count wide per revolution",
          "[axis]") {
  AxisConfig c;
  c.initial_position_rad = 0.001;  // not on a count boundary
  c.encoder.index_angle_rad = 1.0;
  c.record_truth_edges = true;
  Axis axis(c);
  CHECK(axis.sensors().encoder_count == 0);
  REQUIRE(axis.command_position(50000.3, 30000.0, 100000.0, 100000.0));
  std::vector<EdgeEvent> events;
  axis.advance_to(canopen::TimePoint{5s}, events);
  CHECK(axis.truth().counts == Approx(50000.3).margin(1e-6));
  CHECK(axis.sensors().encoder_count == 50000);
  CHECK(static_cast<double>(axis.sensors().encoder_count) == std::floor(axis.truth().counts));

  std::vector<EdgeEvent> rising;
  for (const EdgeEvent& e : events) {
    if (e.signal == Signal::IndexPulse && e.level) {
      rising.push_back(e);
    }
  }
  // 50000 counts = 3.1 motor revolutions: 3 index pulses, 16000 counts apart.
  REQUIRE(rising.size() == 3);
  CHECK(rising[1].count - rising[0].count == 16000);
  CHECK(rising[2].count - rising[1].count == 16000);
  // The latch is the true edge: motor angle 1 rad + k * 2π.
  const double origin = std::floor(c.initial_position_rad * c.counts_per_output_rad());
  const double a0 = 1.0 / (2.0 * std::numbers::pi) * 16000.0;
  const double first = a0 + std::ceil((origin - a0) / 16000.0) * 16000.0 - origin;
  CHECK(static_cast<double>(rising[0].count) == Approx(std::floor(first)).margin(1.0));
  for (const EdgeEvent& e : events) {
    if (e.signal == Signal::IndexPulse && !e.level) {
      CHECK(e.count - rising[0].count >= 0);
    }
  }
}

TEST_CASE("An end stop blocks the axis and a following error builds", "[axis]") {
  AxisConfig c;
  c.hard_stop_positive_rad = 0.01;  // 2546.5 counts
  c.positive_limit.present = false;
  c.following_error_window_counts = 5000.0;
  Axis axis(c);
  REQUIRE(axis.command_velocity(10000.0, 1e6, 1e6));
  std::vector<EdgeEvent> events;
  axis.advance_to(canopen::TimePoint{2s}, events);
  const double stop = 0.01 * c.counts_per_output_rad();
  CHECK(axis.truth().counts == Approx(stop));
  CHECK(axis.truth().output_velocity_rad_s == 0.0);
  CHECK(axis.truth().at_hard_stop);
  CHECK(axis.following_error() == Approx(axis.demand().position - stop));
  const auto fe = std::find_if(events.begin(), events.end(),
                               [](const EdgeEvent& e) { return e.signal == Signal::FollowingError; });
  REQUIRE(fe != events.end());
  CHECK(fe->level);
  // Demand reached stop + window at (stop + 5000 - 5) / 10000 s after start (5 counts of ramp).
  const double t_expected = (stop + 5000.0 + 10000.0 * 10000.0 / (2.0 * 1e6)) / 10000.0;
  CHECK(std::chrono::duration<double>(fe->time.time_since_epoch()).count() ==
        Approx(t_expected).epsilon(1e-9));
  axis.align_demand_to_actual();
  CHECK(axis.following_error() == 0.0);
  CHECK(axis.demand().at_rest);
}

TEST_CASE("Switch repeatability and hysteresis match the switch type", "[axis]") {
  const SwitchType type =
      GENERATE(SwitchType::MicroSwitch, SwitchType::InductiveProximity, SwitchType::Optical);
  const std::uint64_t seed = 42;
  INFO(to_string(type) << ", seed " << seed);
  AxisConfig c = homing_axis_config(HomeSwitchGeometry::Positive, 11.0, seed);
  c.home.sw = SwitchConfig::of_type(type);
  Axis axis(c);
  const double k = c.counts_per_output_rad();
  const double edge = c.home.edge_rad * k - std::floor(c.initial_position_rad * k);
  const double metres_per_count = c.lever_radius_m / k;

  canopen::TimePoint t{};
  for (int i = 0; i < 1200; ++i) {
    const double target = (i % 2 == 0 ? 13.5 : 11.0) * k * std::numbers::pi / 180.0 -
                          std::floor(c.initial_position_rad * k);
    REQUIRE(axis.command_position(target, 400000.0, 4e7, 4e7));
    t += 100ms;
    axis.advance_to(t);
  }
  std::vector<double> operate;
  std::vector<double> release;
  for (const TruthEdge& e : axis.truth_edges()) {
    if (e.signal == TruthSignal::HomeSwitch) {
      (e.active ? operate : release).push_back((e.counts - edge) * metres_per_count);
    }
  }
  REQUIRE(operate.size() == 600);
  REQUIRE(release.size() == 600);
  const auto mean = [](const std::vector<double>& v) {
    return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  };
  const auto stddev = [&](const std::vector<double>& v) {
    const double m = mean(v);
    double s = 0.0;
    for (const double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / static_cast<double>(v.size() - 1));
  };
  const SwitchCharacteristics ch = default_characteristics(type);
  const double sigma = ch.repeatability_m / 3.0;
  // Operate points scatter around the nominal edge, release points around the
  // edge minus the hysteresis; sigma = repeatability / 3, never beyond it.
  CHECK(mean(operate) == Approx(0.0).margin(4.0 * sigma / std::sqrt(600.0)));
  CHECK(mean(release) == Approx(-ch.hysteresis_m).margin(4.0 * sigma / std::sqrt(600.0)));
  CHECK(stddev(operate) == Approx(sigma).epsilon(0.1));
  CHECK(stddev(release) == Approx(sigma).epsilon(0.1));
  for (const double e : operate) {
    CHECK(std::abs(e) <= ch.repeatability_m + metres_per_count);
  }
}

TEST_CASE("The paper's switch types are ordered: micro worst, optical best", "[axis]") {
  const auto micro = default_characteristics(SwitchType::MicroSwitch);
  const auto prox = default_characteristics(SwitchType::InductiveProximity);
  const auto optical = default_characteristics(SwitchType::Optical);
  CHECK(micro.repeatability_m == Approx(200e-6));
  CHECK(optical.repeatability_m == Approx(20e-6));
  CHECK(micro.repeatability_m > prox.repeatability_m);
  CHECK(prox.repeatability_m > optical.repeatability_m);
  CHECK(micro.hysteresis_m > prox.hysteresis_m);
  CHECK(prox.hysteresis_m > optical.hysteresis_m);
}

TEST_CASE("Input polarity: a normally closed switch and an inverted input", "[axis]") {
  const bool nc = GENERATE(false, true);
  const bool inverted = GENERATE(false, true);
  AxisConfig c = homing_axis_config(HomeSwitchGeometry::Cam, 16.0);  // on the cam
  c.home.sw.normally_closed = nc;
  c.home.sw.input_inverted = inverted;
  Axis axis(c);
  CHECK(axis.truth().home_switch_actuated);
  CHECK(axis.sensors().home_input == (true != nc != inverted));
  CHECK(((axis.sensors().digital_inputs() & 0x4U) != 0) == axis.sensors().home_input);
}

TEST_CASE("Bad configurations are refused with what to fix", "[axis]") {
  AxisConfig c;
  CHECK(validate(c).empty());
  c.gear_ratio = 0.0;
  CHECK(validate(c).find("gear ratio") != std::string::npos);
  CHECK_THROWS_AS(Axis(c), std::invalid_argument);
  c = AxisConfig{};
  c.home.lower_rad = 1.0;
  c.home.upper_rad = 0.5;
  CHECK(validate(c).find("L must lie below U") != std::string::npos);
}
