#include "emulator/homing_truth.hpp"

#include <cmath>

namespace emulator {
namespace {

// The first index leading edge strictly beyond `x` moving `direction` (model
// counts): moving + a pulse begins at its lower end, moving - at its upper end.
std::optional<double> first_index_edge_after(const IndexGeometry& z, double x, int direction) {
  if (!z.present) {
    return std::nullopt;
  }
  if (direction > 0) {
    const double k = std::floor((x - z.first) / z.period) + 1.0;  // first + k P > x
    return z.first + k * z.period;
  }
  const double k = std::ceil((x - z.first - z.width) / z.period) - 1.0;  // first + k P + w < x
  return z.first + k * z.period + z.width;
}

// The nominal threshold of `sw` the method crosses last, model counts: the
// operate edge when entering, the release edge (the edge widened by the
// hysteresis toward the inactive side) when leaving. Leaving moving Df goes
// out through the edge facing Df; entering moving Df comes in through the
// edge facing -Df.
std::optional<double> nominal_threshold(const SwitchModel& sw, const HomingMethodInfo& m) {
  const int df = m.final_direction;
  const bool leaving = m.transition == FinalTransition::Leaving;
  const int side = leaving ? df : -df;  // which edge: + upper, - lower
  const double edge = side > 0 ? sw.nominal_upper() : sw.nominal_lower();
  if (!std::isfinite(edge)) {
    return std::nullopt;  // a half-range switch facing the other way
  }
  return leaving ? edge + side * sw.hysteresis() : edge;
}

// With the home input wired as switch AND index, the input changes only at
// index edges inside the switch: the edge nearest the nominal threshold `t`
// of the pulse on the switch's side of it (leaving: behind, in -Df; entering:
// ahead, in Df). A pulse ahead is entered at (moving +) / left at (moving -)
// its lower end, a pulse behind at its upper end.
std::optional<double> gated_edge(const IndexGeometry& z, double t, const HomingMethodInfo& m) {
  if (!z.present) {
    return std::nullopt;
  }
  const int df = m.final_direction;
  const int inside = m.transition == FinalTransition::Leaving ? -df : df;
  if (inside > 0) {
    const double k = std::ceil((t - z.first) / z.period);  // first + k P >= t
    return z.first + k * z.period;
  }
  const double k = std::floor((t - z.first - z.width) / z.period);  // first + k P + w <= t
  return z.first + k * z.period + z.width;
}

const SwitchModel* reference_switch(const Axis& axis, HomingSignal signal) {
  switch (signal) {
    case HomingSignal::NegativeLimit:
      return axis.truth_negative_limit();
    case HomingSignal::PositiveLimit:
      return axis.truth_positive_limit();
    case HomingSignal::HomeSwitch:
      return axis.truth_home_switch();
    case HomingSignal::None:
      break;
  }
  return nullptr;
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
  const IndexGeometry z = axis.truth_index();
  const std::int64_t jump = axis.truth_count_jump();

  HomingReference r;
  r.home_value = measurement.position_offset + measurement.home_count;
  if (m.family == HomingFamily::CurrentPosition) {
    r.reference = static_cast<double>(measurement.home_count - jump);
    return r;
  }

  std::optional<double> edge;  // the reference edge, model counts
  if (m.family == HomingFamily::IndexOnly) {
    if (!start) {
      return std::nullopt;
    }
    edge = first_index_edge_after(z, *start + origin, df);
  } else {
    const SwitchModel* sw = reference_switch(axis, m.signal);
    if (sw == nullptr) {
      return std::nullopt;
    }
    const std::optional<double> threshold = nominal_threshold(*sw, m);
    if (!threshold) {
      return std::nullopt;
    }
    const bool gated =
        m.signal == HomingSignal::HomeSwitch && axis.config().home_input == HomeInputWiring::SwitchAndIndex;
    edge = gated ? gated_edge(z, *threshold, m) : threshold;
    if (edge && m.uses_index) {
      edge = first_index_edge_after(z, *edge, df);
    }
    r.edge = latched_edge(axis, measurement, m.signal, gated);
  }
  if (!edge || !std::isfinite(*edge)) {
    return std::nullopt;
  }
  r.reference = count_entered(*edge, df) - origin;
  if (m.uses_index) {
    r.index = latched_index(axis, measurement.home_count - jump, df);
  }
  return r;
}

}  // namespace emulator
