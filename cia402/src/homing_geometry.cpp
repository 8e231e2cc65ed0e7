#include "cia402/homing_geometry.hpp"

#include <limits>

#include "cia402/robot_config.hpp"

namespace cia402 {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The first index leading edge strictly beyond `x` moving `direction`: moving
// + a pulse begins at its lower end, moving - at its upper end.
double first_index_edge_after(const NominalIndex& z, double x, int direction) {
  if (direction > 0) {
    const double k = std::floor((x - z.first) / z.period) + 1.0;  // first + k P > x
    return z.first + k * z.period;
  }
  const double k = std::ceil((x - z.first - z.width) / z.period) - 1.0;  // first + k P + w < x
  return z.first + k * z.period + z.width;
}

// The nominal threshold of `sw` the method crosses last: the operate edge when
// entering, the release edge (the edge widened by the hysteresis toward the
// inactive side) when leaving. Leaving moving Df goes out through the edge
// facing Df; entering moving Df comes in through the edge facing -Df.
std::optional<double> nominal_threshold(const NominalSwitch& sw, const HomingMethodInfo& m) {
  const int df = m.final_direction;
  const bool leaving = m.transition == FinalTransition::Leaving;
  const int side = leaving ? df : -df;  // which edge: + upper, - lower
  const double edge = side > 0 ? sw.upper : sw.lower;
  if (!std::isfinite(edge)) {
    return std::nullopt;  // a half-range switch facing the other way
  }
  return leaving ? edge + side * sw.hysteresis : edge;
}

// With the home input wired as switch AND index, the input changes only at
// index edges inside the switch: the edge nearest the nominal threshold `t`
// of the pulse on the switch's side of it (leaving: behind, in -Df; entering:
// ahead, in Df). A pulse ahead is entered at (moving +) / left at (moving -)
// its lower end, a pulse behind at its upper end.
double gated_edge(const NominalIndex& z, double t, const HomingMethodInfo& m) {
  const int df = m.final_direction;
  const int inside = m.transition == FinalTransition::Leaving ? -df : df;
  if (inside > 0) {
    const double k = std::ceil((t - z.first) / z.period);  // first + k P >= t
    return z.first + k * z.period;
  }
  const double k = std::floor((t - z.first - z.width) / z.period);  // first + k P + w <= t
  return z.first + k * z.period + z.width;
}

const std::optional<NominalSwitch>& reference_switch(const HomingGeometry& g, HomingSignal signal) {
  static const std::optional<NominalSwitch> kNone;
  switch (signal) {
    case HomingSignal::NegativeLimit:
      return g.negative_limit;
    case HomingSignal::PositiveLimit:
      return g.positive_limit;
    case HomingSignal::HomeSwitch:
      return g.home_switch;
    case HomingSignal::None:
      break;
  }
  return kNone;
}

NominalSwitch nominal_switch(double lower_deg, double upper_deg, const SwitchSettings& sw, const AxisPhysics& p,
                             double counts_per_degree) {
  return NominalSwitch{lower_deg * counts_per_degree, upper_deg * counts_per_degree,
                       p.degrees_of_travel(sw.hysteresis_um) * counts_per_degree};
}

}  // namespace

HomingGeometry homing_geometry(const AxisSettings& axis) {
  const AxisPhysics& p = axis.physics;
  const double c = axis.counts_per_output_degree();
  HomingGeometry g;
  if (p.home_switch.present) {
    const HomeSwitchSettings& h = p.home_switch;
    switch (h.geometry) {
      case HomeSwitchGeometry::Positive:
        g.home_switch = nominal_switch(h.edge_deg, kInf, h.sw, p, c);
        break;
      case HomeSwitchGeometry::Negative:
        g.home_switch = nominal_switch(-kInf, h.edge_deg, h.sw, p, c);
        break;
      case HomeSwitchGeometry::Cam:
        g.home_switch = nominal_switch(h.lower_deg, h.upper_deg, h.sw, p, c);
        break;
    }
  }
  if (p.negative_limit.present)
    g.negative_limit = nominal_switch(-kInf, p.negative_limit.position_deg, p.negative_limit.sw, p, c);
  if (p.positive_limit.present)
    g.positive_limit = nominal_switch(p.positive_limit.position_deg, kInf, p.positive_limit.sw, p, c);
  if (p.encoder.index) {
    const auto cpr = static_cast<double>(axis.counts_per_motor_revolution());
    g.index = NominalIndex{p.encoder.index_angle_deg / 360.0 * cpr, cpr, p.encoder.index_width_counts};
  }
  g.home_input_and_index = p.home_switch.wiring == HomeInputWiring::SwitchAndIndex;
  return g;
}

std::optional<double> nominal_home_edge(const HomingGeometry& geometry, const HomingMethodInfo& m,
                                        std::optional<double> start) {
  const int df = m.final_direction;
  std::optional<double> edge;
  if (m.family == HomingFamily::CurrentPosition) {
    return std::nullopt;
  }
  if (m.family == HomingFamily::IndexOnly) {
    if (!start || !geometry.index)
      return std::nullopt;
    edge = first_index_edge_after(*geometry.index, *start, df);
  } else {
    const std::optional<NominalSwitch>& sw = reference_switch(geometry, m.signal);
    if (!sw)
      return std::nullopt;
    edge = nominal_threshold(*sw, m);
    if (!edge)
      return std::nullopt;
    const bool gated = m.signal == HomingSignal::HomeSwitch && geometry.home_input_and_index;
    if (gated || m.uses_index) {
      if (!geometry.index)
        return std::nullopt;
      if (gated)
        edge = gated_edge(*geometry.index, *edge, m);
      if (m.uses_index)
        edge = first_index_edge_after(*geometry.index, *edge, df);
    }
  }
  if (!edge || !std::isfinite(*edge))
    return std::nullopt;
  return edge;
}

std::optional<std::int64_t> nominal_home_count(const AxisSettings& axis, std::int8_t method) {
  const auto info = homing_method_info(method);
  if (!info || info->family == HomingFamily::IndexOnly)
    return std::nullopt;
  const auto edge = nominal_home_edge(homing_geometry(axis), *info);
  if (!edge)
    return std::nullopt;
  const double count = count_entered(*edge, info->final_direction);
  if (!(std::abs(count) < 9e18))
    return std::nullopt;
  return static_cast<std::int64_t>(count);
}

std::int32_t home_offset_for(const AxisSettings& axis, std::int8_t method) {
  if (axis.homing.home_offset)
    return *axis.homing.home_offset;
  const auto count = nominal_home_count(axis, method);
  if (!count || *count < std::numeric_limits<std::int32_t>::min() || *count > std::numeric_limits<std::int32_t>::max())
    return 0;
  return static_cast<std::int32_t>(*count);
}

}  // namespace cia402
