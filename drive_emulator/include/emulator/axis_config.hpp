#pragma once
// Per-axis settings of the physical model: encoder, gearbox, switches, travel.
//
// Every field has the default of the paper's robot (docs/ARCHITECTURE.md,
// "The physical model"): a 4000-line encoder with x4 quadrature (16000 counts per motor
// revolution) and one index pulse per revolution, a 1:100 harmonic reducer
// without backlash, and a micro switch as home switch. Geometry is given in SI
// on the output shaft (rad) and, for switch imperfections, as travel at the
// switch actuator (m), turned into an angle by the lever radius.

#include <cstdint>
#include <numbers>
#include <string>
#include <string_view>

#include "cia402/axis_physics.hpp"
#include "cia402/homing_method.hpp"

namespace emulator {

/// The three switch technologies the paper compares (section II), and the
/// wiring of the home input: the configuration's words (cia402/axis_physics.hpp).
using cia402::HomeInputWiring;
using cia402::SwitchType;
using cia402::to_string;

/// Imperfections of one switch, as travel at the actuator.
///
/// * `hysteresis_m`: differential travel. The switch *operates* at its nominal
///   edge and *releases* this much further out, toward its inactive side.
/// * `repeatability_m`: half-width of the band holding every actuation point.
///   Each time the switch changes state, the next threshold is redrawn as the
///   nominal one plus a normal error with sigma = repeatability / 3, redrawn
///   (truncated) until it lies within ±repeatability.
struct SwitchCharacteristics {
  double hysteresis_m = 400e-6;
  double repeatability_m = 200e-6;
};

/// The paper's values per technology (cia402::SwitchSettings::of_type): micro
/// switch 400 µm / 200 µm, inductive proximity 150 µm / 80 µm, optical 30 µm /
/// 20 µm (hysteresis / repeatability), in metres.
SwitchCharacteristics default_characteristics(SwitchType type);

/// One switch: technology, imperfections, wiring.
///
/// Logical input level (what 0x60FD shows) = actuated XOR normally_closed XOR
/// input_inverted: `normally_closed` is the switch's contact (electrical level
/// inverted), `input_inverted` the drive's input polarity setting.
struct SwitchConfig {
  SwitchType type = SwitchType::MicroSwitch;
  SwitchCharacteristics characteristics = default_characteristics(SwitchType::MicroSwitch);
  bool normally_closed = false;
  bool input_inverted = false;

  /// A switch of `type` with the paper's characteristics for it.
  static SwitchConfig of_type(SwitchType type);
};

/// Geometry of the home switch: the profile's one definition
/// (cia402/homing_method.hpp), which the method table also uses.
using cia402::HomeSwitchGeometry;

struct HomeSwitchConfig {
  bool present = true;
  HomeSwitchGeometry geometry = HomeSwitchGeometry::Cam;
  /// The edge of a positive or negative switch (output rad).
  double edge_rad = 0.0;
  /// Edges L and U of a cam switch (output rad), lower < upper.
  double lower_rad = -2.0 * std::numbers::pi / 180.0;
  double upper_rad = 2.0 * std::numbers::pi / 180.0;
  SwitchConfig sw{};
};

/// A limit switch: active from `position_rad` to the end of travel on its side.
struct LimitSwitchConfig {
  bool present = true;
  double position_rad = 0.0;
  SwitchConfig sw{};
};


struct EncoderConfig {
  /// Lines per motor revolution on A/B; the drive counts x4 (quadrature).
  std::uint32_t lines_per_revolution = 4000;
  bool index_present = true;
  /// Motor angle (rad, in [0, 2π)) of the index pulse's lower edge.
  double index_angle_rad = 0.0;
  /// Width of the index pulse in counts (a gated index is one count wide).
  double index_width_counts = 1.0;

  std::uint32_t counts_per_revolution() const { return 4U * lines_per_revolution; }
};

/// Everything the model needs for one axis.
///
/// Preconditions (checked by `validate`): lines_per_revolution > 0,
/// gear_ratio > 0, lever_radius_m > 0, 0 < index_width_counts <
/// counts_per_revolution, hard stops ordered and around the initial position,
/// cam lower < upper, characteristics >= 0.
struct AxisConfig {
  EncoderConfig encoder{};
  /// Motor revolutions per output revolution (harmonic reducer, no backlash).
  double gear_ratio = 100.0;
  /// Radius at which the switches are actuated: turns the switches' µm into rad.
  double lever_radius_m = 0.05;
  /// True output angle at power-on; the encoder counts from 0 there.
  double initial_position_rad = 0.0;

  /// Mechanical end stops: the axis cannot pass them.
  double hard_stop_negative_rad = -175.0 * std::numbers::pi / 180.0;
  double hard_stop_positive_rad = 175.0 * std::numbers::pi / 180.0;

  LimitSwitchConfig negative_limit{true, -170.0 * std::numbers::pi / 180.0, {}};
  LimitSwitchConfig positive_limit{true, 170.0 * std::numbers::pi / 180.0, {}};
  HomeSwitchConfig home{};
  HomeInputWiring home_input = HomeInputWiring::SwitchOnly;

  /// Following error window (0x6065-like), counts: |demand - actual| above it
  /// is reported as a FollowingError event.
  double following_error_window_counts = 16000.0;

  /// Seed of the switches' repeatability draws (std::mt19937_64, one stream per switch).
  std::uint64_t seed = 1;

  /// Keep a log of true edge positions (for tests and the accuracy study).
  bool record_truth_edges = false;

  double counts_per_output_rad() const;
  /// Index period P in counts (one motor revolution).
  double index_period_counts() const { return encoder.counts_per_revolution(); }
  /// Switch travel (m at the lever) as output angle (rad).
  double travel_to_rad(double metres) const { return metres / lever_radius_m; }
};

/// Empty when the configuration is usable, otherwise what is wrong, with the
/// value and what to do.
std::string validate(const AxisConfig& config);

constexpr double degrees_to_rad(double degrees) { return degrees * std::numbers::pi / 180.0; }

}  // namespace emulator
