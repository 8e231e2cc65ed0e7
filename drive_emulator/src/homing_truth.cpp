#include "emulator/homing_truth.hpp"

#include <cmath>

namespace emulator {
namespace {

// The nominal geometry of the axis as the truth knows it (its switch models'
// nominal edges and hysteresis, its index pulses), model counts: the input of
// the one perfect-homing algorithm (cia402/homing_geometry.hpp).
cia402::NominalSwitch nominal(const SwitchModel& sw) {
  return cia402::NominalSwitch{sw.nominal_lower(), sw.nominal_upper(), sw.hysteresis()};
}

cia402::HomingGeometry nominal_geometry(const Axis& axis) {
  cia402::HomingGeometry g;
  if (const SwitchModel* sw = axis.truth_home_switch()) g.home_switch = nominal(*sw);
  if (const SwitchModel* sw = axis.truth_negative_limit()) g.negative_limit = nominal(*sw);
  if (const SwitchModel* sw = axis.truth_positive_limit()) g.positive_limit = nominal(*sw);
  if (const IndexGeometry z = axis.truth_index(); z.present) {
    g.index = cia402::NominalIndex{z.first, z.period, z.width};
  }
  g.home_input_and_index = axis.config().home_input == HomeInputWiring::SwitchAndIndex;
  return g;
}

// The true position (encoder frame) of the edge E the homing latched.
std::optional<double> latched_edge(const Axis& axis, const HomeMeasurement& measurement, HomingSignal signal,
                                   bool gated) {
  if (!measurement.edge_time) {
    return std::nullopt;
  }
  const canopen::TimePoint t = *measurement.edge_time;
  switch (signal) {
    case HomingSignal::NegativeLimit:
      if (auto e = axis.truth_edge_at(t, TruthSignal::NegativeLimit)) return e->counts;
      break;
    case HomingSignal::PositiveLimit:
      if (auto e = axis.truth_edge_at(t, TruthSignal::PositiveLimit)) return e->counts;
      break;
    case HomingSignal::HomeSwitch:
      if (auto e = axis.truth_edge_at(t, TruthSignal::HomeSwitch)) return e->counts;
      if (gated) {
        if (auto e = axis.truth_edge_at(t, TruthSignal::IndexPulse)) return e->counts;
      }
      break;
    case HomingSignal::None:
      break;
  }
  return std::nullopt;
}

// The true position (encoder frame) of the index leading edge that latched
// `physical_count` (encoder count without injected jumps) moving `direction`.
std::optional<double> latched_index(const Axis& axis, std::int64_t physical_count, int direction) {
  const IndexGeometry z = axis.truth_index();
  if (!z.present) {
    return std::nullopt;
  }
  const double origin = axis.truth_origin();
  const double count = static_cast<double>(physical_count) + origin;  // model counts
  const double lead = direction < 0 ? z.width : 0.0;
  const double k = std::round((count + 0.5 - z.first - lead) / z.period);
  const double edge = z.first + k * z.period + lead;
  if (std::abs(count_entered(edge, direction) - count) > 1.0) {
    return std::nullopt;  // not an index count: the latch came from elsewhere
  }
  return edge - origin;
}

}  // namespace

std::optional<HomingReference> homing_reference(const Axis& axis, const HomeMeasurement& measurement,
                                                std::optional<double> start) {
  const auto info = homing_method_info(measurement.method);
  if (!info) {
    return std::nullopt;
  }
  const HomingMethodInfo& m = *info;
  const int df = m.final_direction;
  const double origin = axis.truth_origin();
  const std::int64_t jump = axis.truth_count_jump();

  HomingReference r;
  r.home_value = measurement.position_offset + measurement.home_count;
  if (m.family == HomingFamily::CurrentPosition) {
    r.reference = static_cast<double>(measurement.home_count - jump);
    return r;
  }

  const std::optional<double> edge = cia402::nominal_home_edge(
      nominal_geometry(axis), m, start ? std::optional<double>(*start + origin) : std::nullopt);
  if (!edge) {
    return std::nullopt;
  }
  if (m.family != HomingFamily::IndexOnly) {
    const bool gated =
        m.signal == HomingSignal::HomeSwitch && axis.config().home_input == HomeInputWiring::SwitchAndIndex;
    r.edge = latched_edge(axis, measurement, m.signal, gated);
  }
  r.reference = count_entered(*edge, df) - origin;
  if (m.uses_index) {
    r.index = latched_index(axis, measurement.home_count - jump, df);
  }
  return r;
}

}  // namespace emulator
