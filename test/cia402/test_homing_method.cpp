// The CiA 402 homing method table (cia402/homing_method.hpp): every decoder
// of the project reads it, so its rows are checked here against the methods'
// definitions written out by hand (docs/HOMING.md draws them).

#include <catch2/catch.hpp>

#include <algorithm>
#include <set>

#include "cia402/homing_method.hpp"

using cia402::FinalTransition;
using cia402::HomeSwitchGeometry;
using cia402::HomingFamily;
using cia402::HomingSignal;

TEST_CASE("homing methods: the implemented numbers and their ranges", "[402][homing]") {
  const auto numbers = cia402::implemented_homing_methods();
  CHECK(std::set<int>(numbers.begin(), numbers.end()).size() == 32);
  CHECK(std::is_sorted(numbers.begin(), numbers.end()));
  CHECK(cia402::homing_method_ranges() == "1-14, 17-30, 33-35, 37");
  for (const int reserved : {15, 16, 31, 32, 36}) {
    CHECK(cia402::is_reserved_homing_method(static_cast<std::int8_t>(reserved)));
    CHECK_FALSE(cia402::is_standard_homing_method(reserved));
    CHECK_FALSE(cia402::homing_method_info(static_cast<std::int8_t>(reserved)));
  }
  CHECK(cia402::is_standard_homing_method(0));  // "no method" is a valid 0x6098 value
  CHECK_FALSE(cia402::is_standard_homing_method(38));
  CHECK_FALSE(cia402::is_standard_homing_method(-1));
  CHECK_FALSE(cia402::homing_method_info(0));
  CHECK_FALSE(cia402::homing_method_info(-3));
}

TEST_CASE("homing methods: n + 16 is method n without the index", "[402][homing]") {
  for (int n = 1; n <= 14; ++n) {
    const auto with = *cia402::homing_method_info(static_cast<std::int8_t>(n));
    const auto without = *cia402::homing_method_info(static_cast<std::int8_t>(n + 16));
    CHECK(with.uses_index);
    CHECK_FALSE(without.uses_index);
    CHECK(with.family == without.family);
    CHECK(with.signal == without.signal);
    CHECK(with.initial_direction == without.initial_direction);
    CHECK(with.final_direction == without.final_direction);
    CHECK(with.transition == without.transition);
  }
}

TEST_CASE("homing methods: the rows of the switch methods", "[402][homing]") {
  struct Expected {
    int method;
    HomingSignal signal;
    HomeSwitchGeometry geometry;
    int d0, df;
    FinalTransition transition;
    bool edge_rises_moving_d0;
  };
  using enum FinalTransition;
  const Expected rows[] = {
      {1, HomingSignal::NegativeLimit, HomeSwitchGeometry::Cam, -1, +1, Leaving, false},
      {2, HomingSignal::PositiveLimit, HomeSwitchGeometry::Cam, +1, -1, Leaving, false},
      {3, HomingSignal::HomeSwitch, HomeSwitchGeometry::Positive, +1, -1, Leaving, true},
      {4, HomingSignal::HomeSwitch, HomeSwitchGeometry::Positive, +1, +1, Entering, true},
      {5, HomingSignal::HomeSwitch, HomeSwitchGeometry::Negative, -1, +1, Leaving, true},
      {6, HomingSignal::HomeSwitch, HomeSwitchGeometry::Negative, -1, -1, Entering, true},
      {7, HomingSignal::HomeSwitch, HomeSwitchGeometry::Cam, +1, -1, Leaving, true},     // L
      {8, HomingSignal::HomeSwitch, HomeSwitchGeometry::Cam, +1, +1, Entering, true},    // L
      {9, HomingSignal::HomeSwitch, HomeSwitchGeometry::Cam, +1, -1, Entering, false},   // U
      {10, HomingSignal::HomeSwitch, HomeSwitchGeometry::Cam, +1, +1, Leaving, false},   // U
      {11, HomingSignal::HomeSwitch, HomeSwitchGeometry::Cam, -1, +1, Leaving, true},    // U
      {12, HomingSignal::HomeSwitch, HomeSwitchGeometry::Cam, -1, -1, Entering, true},   // U
      {13, HomingSignal::HomeSwitch, HomeSwitchGeometry::Cam, -1, +1, Entering, false},  // L
      {14, HomingSignal::HomeSwitch, HomeSwitchGeometry::Cam, -1, -1, Leaving, false},   // L
  };
  for (const auto& e : rows) {
    INFO("method " << e.method);
    const auto m = *cia402::homing_method_info(static_cast<std::int8_t>(e.method));
    CHECK(m.signal == e.signal);
    CHECK(m.initial_direction == e.d0);
    CHECK(m.final_direction == e.df);
    CHECK(m.transition == e.transition);
    if (m.homes_on_home_switch()) {
      CHECK(m.geometry == e.geometry);
      CHECK(cia402::geometry_of_method(e.method) == e.geometry);
      CHECK(cia402::geometry_of_method(e.method + 16) == e.geometry);
      CHECK(m.edge_rises_in_search_direction() == e.edge_rises_moving_d0);
    } else {
      CHECK_FALSE(cia402::geometry_of_method(e.method));
    }
    CHECK(m.may_reverse_at_limit() == (e.method >= 7));
  }
}

TEST_CASE("homing methods: index only and current position", "[402][homing]") {
  const auto m33 = *cia402::homing_method_info(33);
  const auto m34 = *cia402::homing_method_info(34);
  CHECK(m33.family == HomingFamily::IndexOnly);
  CHECK(m33.signal == HomingSignal::None);
  CHECK(m33.final_direction == -1);
  CHECK(m34.final_direction == +1);
  CHECK(m33.uses_index);
  for (const std::int8_t n : {std::int8_t{35}, std::int8_t{37}}) {
    const auto m = *cia402::homing_method_info(n);
    CHECK(m.family == HomingFamily::CurrentPosition);
    CHECK_FALSE(m.uses_index);
    CHECK(m.final_direction == 0);
    CHECK_FALSE(cia402::geometry_of_method(n));
  }
}

TEST_CASE("home switch geometry names", "[402][homing]") {
  for (const auto g : cia402::kHomeSwitchGeometries)
    CHECK(cia402::parse_home_switch_geometry(cia402::to_string(g)) == g);
  CHECK_FALSE(cia402::parse_home_switch_geometry("unknown"));
}
