#include "emulator/axis_config.hpp"

#include <cmath>

#include <fmt/format.h>

#include "emulator/sensor_events.hpp"

namespace emulator {

SwitchCharacteristics default_characteristics(SwitchType type) {
  const cia402::SwitchSettings s = cia402::SwitchSettings::of_type(type);
  return {s.hysteresis_um * 1e-6, s.repeatability_um * 1e-6};
}

SwitchConfig SwitchConfig::of_type(SwitchType type) {
  SwitchConfig c;
  c.type = type;
  c.characteristics = default_characteristics(type);
  return c;
}

std::string_view to_string(Signal signal) {
  switch (signal) {
    case Signal::IndexPulse:
      return "index";
    case Signal::HomeInput:
      return "home";
    case Signal::NegativeLimit:
      return "negative_limit";
    case Signal::PositiveLimit:
      return "positive_limit";
    case Signal::FollowingError:
      return "following_error";
  }
  return "unknown";
}

bool SensorView::level(Signal signal) const {
  switch (signal) {
    case Signal::IndexPulse:
      return index_pulse;
    case Signal::HomeInput:
      return home_input;
    case Signal::NegativeLimit:
      return negative_limit;
    case Signal::PositiveLimit:
      return positive_limit;
    case Signal::FollowingError:
      return false;
  }
  return false;
}

double AxisConfig::counts_per_output_rad() const {
  return static_cast<double>(encoder.counts_per_revolution()) * gear_ratio /
         (2.0 * std::numbers::pi);
}

std::string validate(const AxisConfig& c) {
  const auto finite = [](double v) { return std::isfinite(v); };
  if (c.encoder.lines_per_revolution == 0 || c.encoder.lines_per_revolution > 100'000'000U) {
    return fmt::format(
        "encoder lines per revolution is {}: give a positive line count (the paper's is 4000)",
        c.encoder.lines_per_revolution);
  }
  if (!finite(c.gear_ratio) || c.gear_ratio <= 0.0) {
    return fmt::format("gear ratio is {}: give motor revolutions per output revolution, > 0 "
                       "(the paper's reducer is 100)",
                       c.gear_ratio);
  }
  if (!finite(c.lever_radius_m) || c.lever_radius_m <= 0.0) {
    return fmt::format("switch lever radius is {} m: give the radius at which the switches are "
                       "actuated, > 0 (default 0.05 m)",
                       c.lever_radius_m);
  }
  const double cpr = static_cast<double>(c.encoder.counts_per_revolution());
  if (!finite(c.encoder.index_width_counts) || c.encoder.index_width_counts <= 0.0 ||
      c.encoder.index_width_counts >= cpr) {
    return fmt::format("index pulse width is {} counts: give a width in (0, {}) counts "
                       "(a gated index is 1 count)",
                       c.encoder.index_width_counts, cpr);
  }
  if (!finite(c.encoder.index_angle_rad)) {
    return "index pulse angle is not a finite number: give the motor angle in rad";
  }
  if (!finite(c.hard_stop_negative_rad) || !finite(c.hard_stop_positive_rad) ||
      c.hard_stop_negative_rad >= c.hard_stop_positive_rad) {
    return fmt::format("hard stops are at {} rad and {} rad: the negative stop must lie below the "
                       "positive one",
                       c.hard_stop_negative_rad, c.hard_stop_positive_rad);
  }
  if (!finite(c.initial_position_rad) || c.initial_position_rad < c.hard_stop_negative_rad ||
      c.initial_position_rad > c.hard_stop_positive_rad) {
    return fmt::format("initial position {} rad lies outside the hard stops [{}, {}] rad",
                       c.initial_position_rad, c.hard_stop_negative_rad, c.hard_stop_positive_rad);
  }
  if (c.home.present && c.home.geometry == HomeSwitchGeometry::Cam &&
      !(finite(c.home.lower_rad) && finite(c.home.upper_rad) && c.home.lower_rad < c.home.upper_rad)) {
    return fmt::format("home cam edges are L = {} rad, U = {} rad: L must lie below U",
                       c.home.lower_rad, c.home.upper_rad);
  }
  if (c.home.present && c.home.geometry != HomeSwitchGeometry::Cam && !finite(c.home.edge_rad)) {
    return "home switch edge is not a finite number: give it in output rad";
  }
  for (const SwitchCharacteristics* s :
       {&c.home.sw.characteristics, &c.negative_limit.sw.characteristics,
        &c.positive_limit.sw.characteristics}) {
    if (!finite(s->hysteresis_m) || !finite(s->repeatability_m) || s->hysteresis_m < 0.0 ||
        s->repeatability_m < 0.0) {
      return fmt::format("switch hysteresis {} m / repeatability {} m: both must be >= 0",
                         s->hysteresis_m, s->repeatability_m);
    }
  }
  if ((c.negative_limit.present && !finite(c.negative_limit.position_rad)) ||
      (c.positive_limit.present && !finite(c.positive_limit.position_rad))) {
    return "limit switch position is not a finite number: give it in output rad";
  }
  if (!finite(c.following_error_window_counts) || c.following_error_window_counts <= 0.0) {
    return fmt::format("following error window is {} counts: give a window > 0",
                       c.following_error_window_counts);
  }
  return {};
}

}  // namespace emulator
