// CiA 402 homing methods on the physical axis model: every method from every
// starting condition ends at the home the method defines (docs/HOMING.md, one
// section per method family); errors, interruptions and the status bits as its
// "Homing status bits", the rebase as "The rebase", the index distance as
// "Where the index lies".

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "emulator/axis.hpp"
#include "emulator/drive_firmware.hpp"
#include "emulator/homing_engine.hpp"
#include "homing_fixture.hpp"

using namespace emulator;
using namespace test_emulator;

namespace {

constexpr std::uint16_t kInProgress = 0x0000;
constexpr std::uint16_t kInterrupted = 0x0400;
constexpr std::uint16_t kAttained = 0x1000;
constexpr std::uint16_t kCompleted = 0x1400;
constexpr std::uint16_t kErrorMoving = 0x2000;
constexpr std::uint16_t kErrorAtRest = 0x2400;

struct StartCase {
  std::int8_t method;
  const char* name;
  double start_deg;
};

HomeSwitchGeometry geometry_for(const HomingMethodInfo& m) {
  return m.family == HomingFamily::HalfRangeSwitch || m.family == HomingFamily::CamSwitch
             ? m.geometry
             : HomeSwitchGeometry::Cam;
}

// Starting conditions per method family (degrees on the fixture axis).
std::vector<StartCase> all_cases() {
  std::vector<StartCase> cases;
  for (const std::int8_t n : implemented_homing_methods()) {
    const HomingMethodInfo m = *homing_method_info(n);
    const auto add = [&](const char* name, double deg) { cases.push_back({n, name, deg}); };
    switch (m.family) {
      case HomingFamily::LimitSwitch: {
        const double side = m.signal == HomingSignal::NegativeLimit ? -1.0 : 1.0;
        add("limit inactive, mid travel", 0.0);
        add("limit inactive, near the limit", side * 57.0);
        add("on the limit", side * 61.5);
        break;
      }
      case HomingFamily::HalfRangeSwitch: {
        const bool positive = m.geometry == HomeSwitchGeometry::Positive;
        add("switch inactive, far", positive ? -30.0 : 45.0);
        add("switch inactive, near the edge", positive ? 11.0 : 14.2);
        add("on the switch, deep", positive ? 45.0 : -30.0);
        add("on the switch, near the edge", positive ? 14.2 : 11.0);
        break;
      }
      case HomingFamily::CamSwitch: {
        const bool d0_positive = m.initial_direction > 0;
        add("A: switch in direction D0", d0_positive ? 0.0 : 40.0);
        add("A: from the far limit", d0_positive ? -61.5 : 61.5);
        add("B: on the cam, middle", 16.2);
        add("B: on the cam, near L", 13.5);
        add("B: on the cam, near U", 18.9);
        add("C: switch in direction -D0", d0_positive ? 40.0 : 0.0);
        add("C: on limit(D0) at start", d0_positive ? 61.5 : -61.5);
        break;
      }
      case HomingFamily::IndexOnly:
        add("mid travel", 1.0);
        add("elsewhere", -30.1);
        break;
      case HomingFamily::CurrentPosition:
        add("anywhere", 5.3);
        break;
    }
  }
  return cases;
}

// Reference section 2, transcribed independently of the library's table:
// the edge E ("NL", "PL", "HS" half-range, "L"/"U" cam), whether the final
// crossing enters the active region, Df and D0.
struct Definition {
  std::int8_t method;
  const char* edge;
  bool entering;
  int df;
  int d0;
};
constexpr Definition kReference[] = {
    {1, "NL", false, +1, -1}, {2, "PL", false, -1, +1}, {3, "HS", false, -1, +1},
    {4, "HS", true, +1, +1},  {5, "HS", false, +1, -1}, {6, "HS", true, -1, -1},
    {7, "L", false, -1, +1},  {8, "L", true, +1, +1},   {9, "U", true, -1, +1},
    {10, "U", false, +1, +1}, {11, "U", false, +1, -1}, {12, "U", true, -1, -1},
    {13, "L", true, +1, -1},  {14, "L", false, -1, -1},
};

Definition reference_definition(std::int8_t method) {
  const std::int8_t base = method > 16 ? static_cast<std::int8_t>(method - 16) : method;
  for (const Definition& d : kReference) {
    if (d.method == base) {
      return d;
    }
  }
  FAIL("no reference definition for method " << int{method});
  return {};
}

struct Expected {
  double edge_abs = 0.0;  // nominal E, absolute counts
  double band = 0.0;      // repeatability band of E, counts
  int df = 0;
};

// The nominal crossing of E for a method on the fixture axis: operate points
// on entering, release points (widened by the hysteresis) on leaving.
Expected expected_edge(std::int8_t method, const AxisConfig& c) {
  const Definition d = reference_definition(method);
  const double k = c.counts_per_output_rad();
  const auto travel = [&](double metres) { return c.travel_to_rad(metres) * k; };
  const std::string edge = d.edge;
  Expected e;
  e.df = d.df;
  const SwitchConfig* sw = &c.home.sw;
  double nominal = 0.0;
  int inactive_side = 0;  // direction from the edge toward the inactive side
  if (edge == "NL") {
    sw = &c.negative_limit.sw;
    nominal = c.negative_limit.position_rad * k;
    inactive_side = +1;
  } else if (edge == "PL") {
    sw = &c.positive_limit.sw;
    nominal = c.positive_limit.position_rad * k;
    inactive_side = -1;
  } else if (edge == "HS") {
    // Methods 3, 4 assume a positive switch, 5, 6 a negative one.
    nominal = c.home.edge_rad * k;
    inactive_side = (method % 16 == 3 || method % 16 == 4) ? -1 : +1;
  } else {
    nominal = (edge == "U" ? c.home.upper_rad : c.home.lower_rad) * k;
    inactive_side = edge == "U" ? +1 : -1;
  }
  const double h = travel(sw->characteristics.hysteresis_m);
  e.edge_abs = d.entering ? nominal : nominal + inactive_side * h;
  e.band = travel(sw->characteristics.repeatability_m);
  return e;
}

// The first index leading edge strictly beyond `x` (absolute counts) in `df`.
double first_index_after(double x, int df, const AxisConfig& c) {
  const double p = c.index_period_counts();
  const double a0 = c.encoder.index_angle_rad / (2.0 * std::numbers::pi) * p;
  const double w = c.encoder.index_width_counts;
  if (df > 0) {
    return a0 + std::floor((x - a0) / p + 1.0) * p;
  }
  return a0 + w + std::ceil((x - a0 - w) / p - 1.0) * p;
}

}  // namespace

TEST_CASE("Every homing method from every starting condition ends at its home",
          "[homing][402]") {
  const StartCase sc = GENERATE(from_range(all_cases()));
  const std::uint64_t seed = GENERATE(1U, 7U);
  const auto cycle = GENERATE(canopen::Duration{1ms}, canopen::Duration{250us});
  const HomingMethodInfo m = *homing_method_info(sc.method);
  INFO("method " << int{sc.method} << ", start: " << sc.name << " (" << sc.start_deg << " deg)");
  INFO("seed " << seed << ", cycle " << cycle.count() << " ns");

  Axis axis(homing_axis_config(geometry_for(m), sc.start_deg, seed));
  FirmwareConfig fc;
  fc.cycle_period = cycle;
  DriveFirmware fw(axis, fc);
  constexpr std::int32_t kOffset = 12345;

  fw.start_homing(homing_parameters(sc.method, kOffset), canopen::TimePoint{});
  const std::uint16_t at_start = fw.homing().statusword_bits();
  run_homing(fw, canopen::TimePoint{});

  INFO("state " << to_string(fw.homing().state()) << ", error "
                << to_string(fw.homing().error()));
  REQUIRE(fw.homing().state() == HomingState::Completed);
  REQUIRE(fw.homing().statusword_bits() == kCompleted);
  REQUIRE(fw.homing().homed());
  REQUIRE(fw.homing().measurement().has_value());
  const HomeMeasurement& r = *fw.homing().measurement();

  // Rebase: the home point reads 0x607C; position actual = count + offset.
  CHECK(r.home_count + fw.position_offset() == kOffset);
  CHECK(fw.position_actual() == axis.sensors().encoder_count + fw.position_offset());

  const AxisConfig& c = axis.config();
  const double origin = std::floor(c.initial_position_rad * c.counts_per_output_rad());
  if (m.family == HomingFamily::CurrentPosition) {
    CHECK(at_start == kCompleted);  // one step (section 5.3)
    CHECK(r.home_count == 0);
    CHECK(fw.position_actual() == kOffset);
    return;
  }
  CHECK(at_start == kInProgress);  // bits cleared in the start step

  if (m.family == HomingFamily::IndexOnly) {
    const double start_abs = c.initial_position_rad * c.counts_per_output_rad();
    const double z = first_index_after(start_abs, m.final_direction, c) - origin;
    INFO("expected index at " << z);
    CHECK(std::abs(static_cast<double>(r.home_count) - z) <= 1.0);
    return;
  }

  const Definition def = reference_definition(sc.method);
  CHECK(m.final_direction == def.df);
  CHECK(m.initial_direction == def.d0);
  CHECK((m.transition == FinalTransition::Entering) == def.entering);
  CHECK(m.uses_index == (sc.method <= 14));
  const Expected e = expected_edge(sc.method, c);
  const double edge_raw = e.edge_abs - origin;
  REQUIRE(r.edge_count.has_value());
  INFO("nominal E at " << edge_raw << " ± " << e.band << ", latched " << *r.edge_count);
  // The latched E is the true crossing (hardware latch, within a count) ...
  const auto& log = axis.truth_edges();
  const auto truth = std::find_if(log.begin(), log.end(), [&](const TruthEdge& t) {
    return t.time == *r.edge_time && t.signal != TruthSignal::IndexPulse;
  });
  REQUIRE(truth != log.end());
  CHECK(truth->direction == e.df);
  CHECK(std::abs(static_cast<double>(*r.edge_count) - truth->counts) <= 1.0);
  // ... and that crossing lies within the switch's modelled error of the nominal edge.
  CHECK(std::abs(truth->counts - edge_raw) <= e.band + 1.0);

  if (m.uses_index) {
    const double z = first_index_after(e.edge_abs, e.df, c) - origin;
    INFO("expected index at " << z << ", home " << r.home_count);
    CHECK(std::abs(static_cast<double>(r.home_count) - z) <= 1.0);
    REQUIRE(r.edge_to_index_distance.has_value());
    CHECK(*r.edge_to_index_distance > 0);
    CHECK(*r.edge_to_index_distance <= 16000);
    CHECK_FALSE(r.index_too_close);
  } else {
    CHECK(r.home_count == *r.edge_count);
  }
}

TEST_CASE("Status bits: 0,0,0 in progress, 0,1,0 attained while braking, then 0,1,1",
          "[homing][402]") {
  const auto reporting = GENERATE(AttainedReporting::AtLatch, AttainedReporting::AtStandstill);
  Axis axis(homing_axis_config(HomeSwitchGeometry::Cam, 0.0));
  FirmwareConfig fc;
  fc.homing.attained_reporting = reporting;
  DriveFirmware fw(axis, fc);
  CHECK(fw.homing().statusword_bits() == kInterrupted);  // idle in mode 6: 0,0,1

  canopen::TimePoint t{};
  fw.start_homing(homing_parameters(10), t);
  std::vector<std::uint16_t> seen{fw.homing().statusword_bits()};
  while (fw.homing().running() && t < canopen::TimePoint{300s}) {
    t += fw.cycle_period();
    fw.cycle(t);
    if (seen.back() != fw.homing().statusword_bits()) {
      seen.push_back(fw.homing().statusword_bits());
    }
  }
  if (reporting == AttainedReporting::AtLatch) {
    CHECK(seen == std::vector<std::uint16_t>{kInProgress, kAttained, kCompleted});
  } else {
    CHECK(seen == std::vector<std::uint16_t>{kInProgress, kCompleted});
  }
  // A later falling edge of bit 4 changes nothing (ros2_canopen clears it).
  fw.interrupt_homing(t);
  CHECK(fw.homing().statusword_bits() == kCompleted);
  CHECK(fw.homing().homed());
}

TEST_CASE("The home offset convention: the home point reads 0x607C or its negation",
          "[homing]") {
  const auto convention =
      GENERATE(HomeOffsetConvention::HomeReadsOffset, HomeOffsetConvention::HomeReadsNegatedOffset);
  Axis axis(homing_axis_config(HomeSwitchGeometry::Cam, 0.0));
  FirmwareConfig fc;
  fc.homing.offset_convention = convention;
  DriveFirmware fw(axis, fc);
  fw.start_homing(homing_parameters(23, -5000), canopen::TimePoint{});
  run_homing(fw, canopen::TimePoint{});
  REQUIRE(fw.homing().state() == HomingState::Completed);
  const std::int64_t home = fw.homing().measurement()->home_count + fw.position_offset();
  CHECK(home == (convention == HomeOffsetConvention::HomeReadsOffset ? -5000 : 5000));
  // The truth was not touched: the axis stands a braking distance past home.
  CHECK(fw.position_actual() != home);
}

TEST_CASE("Bit 4 falling and halt stop the axis with A and leave it not homed",
          "[homing][402]") {
  const bool use_halt = GENERATE(false, true);
  INFO((use_halt ? "halt" : "bit 4 falls"));
  Axis axis(homing_axis_config(HomeSwitchGeometry::Cam, -40.0));
  DriveFirmware fw(axis);
  canopen::TimePoint t{};
  fw.start_homing(homing_parameters(10), t);
  for (int i = 0; i < 2000; ++i) {
    t += 1ms;
    fw.cycle(t);
  }
  REQUIRE(fw.homing().state() == HomingState::InProgress);
  const double v_before = axis.demand().velocity;
  REQUIRE(v_before == Approx(kVsw));
  const double x_before = axis.truth().counts;
  if (use_halt) {
    fw.halt_homing(t);
  } else {
    fw.interrupt_homing(t);
  }
  CHECK(fw.homing().statusword_bits() == kInProgress);  // braking: 0,0,0
  t += 1ms;
  fw.cycle(t);
  CHECK(fw.homing().statusword_bits() == kInProgress);
  run_homing(fw, t);
  CHECK(fw.homing().state() == HomingState::Interrupted);
  CHECK(fw.homing().statusword_bits() == kInterrupted);
  CHECK_FALSE(fw.homing().homed());
  CHECK(axis.demand().at_rest);
  // Decelerated with the homing acceleration: braking distance v² / 2A.
  CHECK(axis.truth().counts - x_before == Approx(kVsw * kVsw / (2.0 * kAccel)).margin(1.0));
}

TEST_CASE("Method 0 and unsupported methods end in an error without motion", "[homing][402]") {
  const std::int8_t method = GENERATE(std::int8_t{0}, std::int8_t{15}, std::int8_t{16},
                                      std::int8_t{31}, std::int8_t{32}, std::int8_t{36},
                                      std::int8_t{-1}, std::int8_t{38});
  INFO("method " << int{method});
  Axis axis(homing_axis_config(HomeSwitchGeometry::Cam, 0.0));
  DriveFirmware fw(axis);
  CHECK(fw.homing().accepts_method(method) == (method == 0));
  fw.start_homing(homing_parameters(method), canopen::TimePoint{});
  CHECK(fw.homing().statusword_bits() == kErrorAtRest);
  CHECK(fw.homing().error() ==
        (method == 0 ? HomingError::NoHomingMethod : HomingError::MethodNotSupported));
  fw.cycle(canopen::TimePoint{10ms});
  CHECK(axis.demand().at_rest);
  CHECK(axis.truth().counts == 0.0);
}

TEST_CASE("Methods offered can be restricted (0x60E3)", "[homing]") {
  HomingConfig hc;
  hc.supported_methods = {1, 17, 35};
  HomingEngine engine(hc);
  CHECK(engine.supported_methods() == std::vector<std::int8_t>{1, 17, 35});
  CHECK(engine.accepts_method(17));
  CHECK_FALSE(engine.accepts_method(7));
  CHECK(HomingEngine{}.supported_methods().size() == 32);
  for (const int reserved : {15, 16, 31, 32, 36}) {
    CHECK(is_reserved_homing_method(static_cast<std::int8_t>(reserved)));
    CHECK_FALSE(homing_method_info(static_cast<std::int8_t>(reserved)).has_value());
  }
}

namespace {

struct ErrorCase {
  const char* what;
  std::int8_t method;
  HomingError error;
  bool moves;  // the error is found in motion (1,0,0 first)
};

AxisConfig error_axis(const ErrorCase& e) {
  AxisConfig c = homing_axis_config(HomeSwitchGeometry::Cam, 0.0);
  const std::string what = e.what;
  if (what == "limit not used by the method") {
    c.home.present = false;  // method 3 runs + into PL
  } else if (what == "cam not found after reversal") {
    c.home.present = false;
  } else if (what == "switch not found within travel") {
    c.home.present = false;
    c.negative_limit.present = c.positive_limit.present = false;
    c.hard_stop_negative_rad = degrees_to_rad(-170.0);
    c.hard_stop_positive_rad = degrees_to_rad(170.0);
  } else if (what == "no index after E") {
    c.encoder.index_present = false;
  } else if (what == "blocked at an end stop") {
    c.negative_limit.present = false;
  } else if (what == "both limits active") {
    c.negative_limit.position_rad = degrees_to_rad(10.0);
    c.positive_limit.position_rad = degrees_to_rad(-10.0);
  } else if (what == "unused limit active at start") {
    c.initial_position_rad = degrees_to_rad(61.5);
  } else if (what == "limit during index-only search") {
    c.initial_position_rad = degrees_to_rad(59.9);
    c.encoder.index_present = false;
    c.positive_limit.position_rad = degrees_to_rad(60.0);
  }
  return c;
}

}  // namespace

TEST_CASE("Homing errors of section 5.4, each with its own code", "[homing][402]") {
  const ErrorCase e = GENERATE(
      ErrorCase{"limit not used by the method", 3, HomingError::LimitSwitchNotUsedByMethod, true},
      ErrorCase{"cam not found after reversal", 7, HomingError::SwitchNotFoundAfterReversal, true},
      ErrorCase{"switch not found within travel", 19, HomingError::SwitchNotFoundWithinTravel,
                true},
      ErrorCase{"no index after E", 3, HomingError::IndexNotFound, true},
      ErrorCase{"blocked at an end stop", 17, HomingError::FollowingError, true},
      ErrorCase{"both limits active", 7, HomingError::BothLimitSwitchesActive, false},
      ErrorCase{"unused limit active at start", 1, HomingError::LimitSwitchNotUsedByMethod, false},
      ErrorCase{"limit during index-only search", 34, HomingError::LimitSwitchNotUsedByMethod,
                true});
  INFO(e.what << ", method " << int{e.method});
  Axis axis(error_axis(e));
  FirmwareConfig fc;
  if (std::string(e.what) == "switch not found within travel") {
    fc.homing.switch_search_travel = 200'000;
  }
  DriveFirmware fw(axis, fc);
  canopen::TimePoint t{};
  fw.start_homing(homing_parameters(e.method), t);
  std::vector<std::uint16_t> seen{fw.homing().statusword_bits()};
  while (fw.homing().running() && t < canopen::TimePoint{300s}) {
    t += 1ms;
    fw.cycle(t);
    if (seen.back() != fw.homing().statusword_bits()) {
      seen.push_back(fw.homing().statusword_bits());
    }
  }
  CHECK(fw.homing().error() == e.error);
  CHECK(static_cast<std::uint16_t>(e.error) >= 0xFF00);
  CHECK(fw.homing().state() == HomingState::Error);
  CHECK_FALSE(fw.homing().homed());
  CHECK(axis.demand().at_rest);
  if (e.moves) {
    CHECK(seen == std::vector<std::uint16_t>{kInProgress, kErrorMoving, kErrorAtRest});
  } else {
    CHECK(seen == std::vector<std::uint16_t>{kErrorAtRest});
    CHECK(axis.truth().counts == Approx(axis.truth_counts_of(axis.config().initial_position_rad)));
  }
}

TEST_CASE("A new start after an error or interruption homes normally", "[homing]") {
  Axis axis(homing_axis_config(HomeSwitchGeometry::Cam, 0.0));
  DriveFirmware fw(axis);
  fw.start_homing(homing_parameters(0), canopen::TimePoint{});
  REQUIRE(fw.homing().state() == HomingState::Error);
  fw.start_homing(homing_parameters(24), canopen::TimePoint{});
  CHECK(fw.homing().statusword_bits() == kInProgress);
  CHECK(fw.homing().error() == HomingError::None);
  run_homing(fw, canopen::TimePoint{});
  CHECK(fw.homing().state() == HomingState::Completed);
}

TEST_CASE("The AND-wired home input makes switch-only methods home on an index pulse",
          "[homing][axis]") {
  // Paper, section V: home switch AND index into the home input. Whatever the
  // switch's error, the home lands on the same index pulse every time; the
  // switch alone scatters by its repeatability.
  const std::int8_t method = GENERATE(range(std::int8_t{19}, std::int8_t{31}));
  const HomingMethodInfo m = *homing_method_info(method);
  // Case A: off the switch, the switch in the search direction.
  const bool search_positive = m.initial_direction > 0;
  const double start = m.family == HomingFamily::CamSwitch ? (search_positive ? 0.0 : 40.0)
                       : m.geometry == HomeSwitchGeometry::Positive ? -30.0
                                                                    : 45.0;
  INFO("method " << int{method} << " from " << start << " deg");

  const auto home_true = [&](HomeInputWiring wiring, std::uint64_t seed) {
    AxisConfig c = homing_axis_config(m.geometry, start, seed);
    c.home_input = wiring;
    Axis axis(c);
    DriveFirmware fw(axis);
    fw.start_homing(homing_parameters(method), canopen::TimePoint{});
    run_homing(fw, canopen::TimePoint{});
    INFO("seed " << seed << ", " << to_string(wiring) << ": " << to_string(fw.homing().error()));
    REQUIRE(fw.homing().state() == HomingState::Completed);
    return fw.homing().measurement()->home_count;
  };

  // The first index pulse inside the switch along the search. The gated input
  // rises and falls at its ends, on count boundaries; the latch holds the
  // count the encoder enters there (count_entered): entering, the pulse's own
  // count in both directions; leaving, the count beyond its far end in Df.
  AxisConfig c = homing_axis_config(m.geometry, start);
  const double k = c.counts_per_output_rad();
  const double origin = std::floor(c.initial_position_rad * k);
  const double entry = m.family == HomingFamily::CamSwitch
                           ? (search_positive ? c.home.lower_rad : c.home.upper_rad) * k
                           : c.home.edge_rad * k;
  const double window = search_positive ? std::ceil(entry / 16000.0) * 16000.0
                                        : std::floor(entry / 16000.0) * 16000.0;
  const bool leaving = m.transition == FinalTransition::Leaving;
  const double expected = window + (leaving ? m.final_direction : 0) - origin;

  std::vector<std::int64_t> gated;
  std::vector<std::int64_t> plain;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    gated.push_back(home_true(HomeInputWiring::SwitchAndIndex, seed));
    plain.push_back(home_true(HomeInputWiring::SwitchOnly, seed));
  }
  for (const std::int64_t h : gated) {
    INFO("expected " << expected << ", got " << h);
    CHECK(static_cast<double>(h) == expected);
  }
  const auto [gmin, gmax] = std::minmax_element(gated.begin(), gated.end());
  const auto [pmin, pmax] = std::minmax_element(plain.begin(), plain.end());
  CHECK(*gmax - *gmin <= 1);
  CHECK(*pmax - *pmin > 100);  // a micro switch: hundreds of counts of scatter
}

TEST_CASE("Edge-to-index distance d and the too-close warning (section 8)", "[homing]") {
  // Method 4: E = the operate edge of a positive switch, crossed moving +; the
  // home is the first index above it. No repeatability error here, so d is known.
  const double gap_counts = GENERATE(200.0, 8000.0, 15900.0);
  INFO("index " << gap_counts << " counts after the edge");
  AxisConfig c = homing_axis_config(HomeSwitchGeometry::Positive, -30.0);
  c.home.sw.characteristics = {400e-6, 0.0};
  c.home.edge_rad = (4.0 * 16000.0 - gap_counts) / c.counts_per_output_rad();
  Axis axis(c);
  DriveFirmware fw(axis);
  fw.start_homing(homing_parameters(4), canopen::TimePoint{});
  run_homing(fw, canopen::TimePoint{});
  REQUIRE(fw.homing().state() == HomingState::Completed);
  const HomeMeasurement& r = *fw.homing().measurement();
  REQUIRE(r.edge_to_index_distance.has_value());
  CHECK(static_cast<double>(*r.edge_to_index_distance) == Approx(gap_counts).margin(1.0));
  CHECK(*r.edge_to_index_from_optimum ==
        Approx(static_cast<double>(*r.edge_to_index_distance) - 8000.0));
  const bool too_close = gap_counts < 1600.0 || gap_counts > 16000.0 - 1600.0;
  CHECK(r.index_too_close == too_close);
  CHECK(fw.homing().index_warning() == too_close);
}

TEST_CASE("A stop after the switch is touched overshoots by delay x v plus v^2 / 2A",
          "[homing][axis]") {
  // The firmware sees the edge at its next control cycle and stops then: the
  // standstill lies past the latched edge by the reaction distance plus the
  // braking distance (the paper's "stopping with inertia").
  const auto cycle = GENERATE(canopen::Duration{1ms}, canopen::Duration{250us});
  Axis axis(homing_axis_config(HomeSwitchGeometry::Positive, -5.0));
  REQUIRE(axis.command_velocity(kVsw, kAccel, kAccel));
  canopen::TimePoint t{};
  std::optional<EdgeEvent> edge;
  while (!edge) {
    t += cycle;
    for (const EdgeEvent& e : axis.advance_to(t)) {
      if (e.signal == Signal::HomeInput && e.level) {
        edge = e;
      }
    }
  }
  const canopen::TimePoint reacted = t;
  REQUIRE(axis.command_stop(kAccel));
  while (!axis.demand().at_rest) {
    t += cycle;
    axis.advance_to(t);
  }
  const double delay_s = std::chrono::duration<double>(reacted - edge->time).count();
  const double expected = kVsw * delay_s + kVsw * kVsw / (2.0 * kAccel);
  const double actual = axis.truth().counts - static_cast<double>(edge->count);
  INFO("reaction delay " << delay_s << " s");
  CHECK(actual == Approx(expected).margin(1.0));
  CHECK(axis.truth().output_velocity_rad_s == 0.0);
}
