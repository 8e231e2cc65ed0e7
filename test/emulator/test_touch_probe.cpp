// Touch probes 1 and 2 (0x60B8-0x60BD, 0x60D0-0x60D8), docs/HOMING.md "Touch probe homing".

#include <algorithm>
#include <cmath>
#include <vector>

#include <catch2/catch.hpp>

#include "emulator/axis.hpp"
#include "emulator/drive_firmware.hpp"
#include "emulator/touch_probe.hpp"
#include "homing_fixture.hpp"

using namespace emulator;
using namespace test_emulator;

namespace {

EdgeEvent edge(Signal s, bool level, std::int64_t count) {
  EdgeEvent e;
  e.signal = s;
  e.level = level;
  e.count = count;
  e.direction = 1;
  e.time = canopen::TimePoint{std::chrono::nanoseconds(count)};
  return e;
}

// TP1: enable, home input (source 00), rising edge. TP2: enable, continuous,
// index (source 01), rising and falling.
constexpr std::uint16_t kTp1SingleHomeRising = 0x0011;
constexpr std::uint16_t kTp2ContinuousIndex = 0x3700;

}  // namespace

TEST_CASE("Touch probe single mode latches the first edge until re-armed", "[probe]") {
  TouchProbes tp;
  REQUIRE(tp.set_function(kTp1SingleHomeRising));
  CHECK(tp.status() == 0x0001);
  tp.on_event(edge(Signal::IndexPulse, true, 5), 0);  // not the source
  CHECK(tp.status() == 0x0001);
  tp.on_event(edge(Signal::HomeInput, true, 100), 1000);
  CHECK(tp.status() == 0x0003);
  CHECK(tp.rising_position(1) == 1100);  // 0x60BA in 0x6064 units
  CHECK(tp.rising_count(1) == 1);        // 0x60D5
  CHECK(tp.rising_time_ns(1) == 100U);   // 0x60D1
  tp.on_event(edge(Signal::HomeInput, false, 150), 1000);  // falling edge not enabled
  tp.on_event(edge(Signal::HomeInput, true, 200), 1000);   // single: ignored
  CHECK(tp.rising_position(1) == 1100);
  CHECK(tp.rising_count(1) == 1);

  SECTION("re-arm by clearing and setting the edge bit") {
    REQUIRE(tp.set_function(0x0001));
    CHECK(tp.status() == 0x0003);  // value kept while the polarity is off
    REQUIRE(tp.set_function(kTp1SingleHomeRising));
    CHECK(tp.status() == 0x0001);
    tp.on_event(edge(Signal::HomeInput, true, 300), 0);
    CHECK(tp.rising_position(1) == 300);
    CHECK(tp.rising_count(1) == 2);
  }
  SECTION("disabling clears bits 0-2; enabling again re-arms") {
    REQUIRE(tp.set_function(0x0000));
    CHECK(tp.status() == 0x0000);
    tp.on_event(edge(Signal::HomeInput, true, 400), 0);
    CHECK(tp.rising_count(1) == 1);
    REQUIRE(tp.set_function(kTp1SingleHomeRising));
    tp.on_event(edge(Signal::HomeInput, true, 500), 0);
    CHECK(tp.rising_position(1) == 500);
  }
}

TEST_CASE("Touch probe continuous mode overwrites and counts every edge", "[probe]") {
  TouchProbes tp;
  REQUIRE(tp.set_function(kTp2ContinuousIndex));
  for (std::int64_t k = 0; k < 5; ++k) {
    tp.on_event(edge(Signal::IndexPulse, true, k * 16000), 0);
    tp.on_event(edge(Signal::IndexPulse, false, k * 16000 + 1), 0);
  }
  CHECK(tp.status() == 0x0700);
  CHECK(tp.rising_position(2) == 64000);   // 0x60BC
  CHECK(tp.falling_position(2) == 64001);  // 0x60BD
  CHECK(tp.rising_count(2) == 5);          // 0x60D7
  CHECK(tp.falling_count(2) == 5);         // 0x60D8
  CHECK(tp.rising_count(1) == 0);
}

TEST_CASE("Touch probe source from 0x60D0 and refused values", "[probe]") {
  TouchProbes tp;
  CHECK_FALSE(tp.set_function(0x000D));  // bits 2-3 = 11 reserved
  CHECK(tp.function() == 0);
  CHECK_FALSE(tp.set_source(1, 6));  // software zero impulse: not offered
  CHECK_FALSE(tp.set_source(3, 1));
  REQUIRE(tp.set_source(1, static_cast<std::int16_t>(TouchProbeSource::Input4)));
  REQUIRE(tp.set_function(0x0019));  // enable, source 10 (0x60D0), rising
  tp.on_event(edge(Signal::HomeInput, true, 10), 0);
  CHECK(tp.rising_count(1) == 0);
  tp.on_event(edge(Signal::PositiveLimit, true, 20), 0);  // input 4 = positive limit
  CHECK(tp.rising_position(1) == 20);
  REQUIRE(tp.set_function(0x0000));
  REQUIRE(tp.set_source(1, static_cast<std::int16_t>(TouchProbeSource::EncoderIndex)));
  REQUIRE(tp.set_function(0x0019));
  tp.on_event(edge(Signal::IndexPulse, true, 30), 0);
  CHECK(tp.rising_position(1) == 30);
}

TEST_CASE("Touch probe latches on the axis equal the true edges within one count",
          "[probe][axis]") {
  // The master's probe-based homing recipe: TP1 on the home switch, TP2 on
  // the index, continuous; the axis sweeps across the cam at speed.
  Axis axis(homing_axis_config(HomeSwitchGeometry::Cam, 0.0, 11));
  DriveFirmware fw(axis);
  REQUIRE(fw.touch_probes().set_function(kTp2ContinuousIndex | 0x0011));
  REQUIRE(fw.move_velocity(60000.0, 200000.0, 200000.0, canopen::TimePoint{}));
  canopen::TimePoint t{};
  std::vector<std::int64_t> index_latches;
  std::uint16_t last_count = 0;
  while (t < canopen::TimePoint{4s}) {
    t += 1ms;
    fw.cycle(t);
    if (fw.touch_probes().rising_count(2) != last_count) {
      last_count = fw.touch_probes().rising_count(2);
      index_latches.push_back(fw.touch_probes().rising_position(2));
    }
  }
  const auto& log = axis.truth_edges();
  const auto home_on = std::find_if(log.begin(), log.end(), [](const TruthEdge& e) {
    return e.signal == TruthSignal::HomeSwitch && e.active;
  });
  REQUIRE(home_on != log.end());
  CHECK(fw.touch_probes().status() == 0x0703);
  CHECK(std::abs(static_cast<double>(fw.touch_probes().rising_position(1)) - home_on->counts) <=
        1.0);

  std::vector<double> true_index;
  for (const TruthEdge& e : log) {
    if (e.signal == TruthSignal::IndexPulse && e.active) {
      true_index.push_back(e.counts);
    }
  }
  // One index per 16000 counts at 60000 counts/s: about 3.75 per second; at
  // most one per millisecond cycle, so each cycle's latest latch is each edge.
  REQUIRE(index_latches.size() == true_index.size());
  REQUIRE(index_latches.size() >= 10);
  for (std::size_t i = 0; i < true_index.size(); ++i) {
    INFO("index " << i);
    CHECK(std::abs(static_cast<double>(index_latches[i]) - true_index[i]) <= 1.0);
  }
}
