#pragma once
// The physical description of one axis in the robot configuration file, in the
// file's own units: the sub-tables of an [[axis]] listed in kPhysicsTables.
// Both the emulator, which models these parts (emulator/physics_config.hpp
// turns them into SI), and the master, which needs the nominal switch edges to
// know what a homing finds (cia402/homing_geometry.hpp), read them through the
// one reader here, so a file one program refuses the other refuses too.
//
//   [axis.encoder_model]    index pulse: present, motor angle, width
//   [axis.mechanics]        power-on position, switch lever radius
//   [axis.home_switch]      technology, geometry and edges, imperfections, wiring
//   [axis.limits.negative]  limit switches: position, technology, imperfections
//   [axis.limits.positive]
//   [axis.firmware]         the emulated drive's own parameters (only the emulator acts on them)
//
// Every key is optional; an absent key (or table) takes the paper's default
// (docs/ARCHITECTURE.md, "The physical model"). Angles are output-shaft degrees
// (`_deg`; the index angle is a motor angle), switch imperfections micrometres at
// the actuator (`_um`). examples/robot.toml documents every key with its unit,
// range and source in the paper. This header is free of toml++.

#include <cstdint>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cia402/homing_method.hpp"

namespace config {
class ConfigTable;
}

namespace cia402 {

struct AxisSettings;

/// The three switch technologies the paper compares (section II): the micro
/// switch has the largest hysteresis and the worst repeatability (up to
/// 200 µm), optical switches the best (about 20 µm), inductive proximity
/// switches lie between.
enum class SwitchType : std::uint8_t {
  MicroSwitch,
  InductiveProximity,
  Optical,
};

/// "micro_switch", "inductive_proximity", "optical" (the configuration's words).
std::string_view to_string(SwitchType type);

/// One switch as configured: technology, imperfections (travel at the
/// actuator), wiring. The switch operates at its nominal edge and releases
/// `hysteresis_um` further out, toward its inactive side; each actuation point
/// lies within ±`repeatability_um` of the nominal one.
struct SwitchSettings {
  SwitchType type = SwitchType::MicroSwitch;
  double hysteresis_um = 400.0;
  double repeatability_um = 200.0;
  bool normally_closed = false;  ///< contact type (inverts the electrical level)
  bool input_inverted = false;   ///< the drive's input polarity setting (inverts it again)

  /// A switch of `type` with the paper's imperfections for it: micro switch
  /// 400 / 200 µm, inductive proximity 150 / 80 µm, optical 30 / 20 µm
  /// (hysteresis / repeatability).
  static SwitchSettings of_type(SwitchType type);
};

/// What drives the drive's home input (0x60FD bit 2).
enum class HomeInputWiring : std::uint8_t {
  /// The home switch alone.
  SwitchOnly,
  /// The paper's fix (section V, Fig. 6): an external AND gate of the home
  /// switch and the encoder's index pulse, so the input is active only during
  /// an index pulse while the switch is actuated.
  SwitchAndIndex,
};

/// "switch", "switch_and_index".
std::string_view to_string(HomeInputWiring wiring);

struct EncoderModelSettings {
  bool index = true;                ///< the encoder has the Z pulse, one per motor revolution
  double index_angle_deg = 0.0;     ///< motor angle of the pulse's lower edge, [0, 360)
  double index_width_counts = 1.0;  ///< pulse width, counts (a gated index is one count)
};

struct MechanicsSettings {
  double initial_position_deg = 0.0;  ///< true output angle at power-on
  double lever_radius_mm = 50.0;      ///< where the cam actuates the switches: turns µm into degrees
};

/// The paper's placement of a home switch edge (what read_axis_physics gives
/// without edge_deg for the paper's encoder, gear and micro switch): half an
/// index spacing (1.8 deg) plus the micro switch's 400 um hysteresis at the
/// 50 mm lever (0.458 deg) from the index pulse at 0 deg.
inline constexpr double kPaperHomeSwitchEdgeDeg = 1.8 + 400e-6 / 0.05 * 180.0 / std::numbers::pi;

struct HomeSwitchSettings {
  bool present = true;
  HomeSwitchGeometry geometry = HomeSwitchGeometry::Positive;
  /// The edge of a positive or negative switch, output degrees.
  double edge_deg = kPaperHomeSwitchEdgeDeg;
  /// Edges L < U of a cam switch, output degrees.
  double lower_deg = -kPaperHomeSwitchEdgeDeg;
  double upper_deg = kPaperHomeSwitchEdgeDeg;
  SwitchSettings sw{};
  HomeInputWiring wiring = HomeInputWiring::SwitchOnly;
};

/// A limit switch: active from `position_deg` to the end of travel on its side.
struct LimitSwitchSettings {
  bool present = true;
  double position_deg = 0.0;
  SwitchSettings sw{};
};

/// [axis.firmware]: the emulated drive's parameters and behaviours, in the
/// file's words and units. Only the emulator acts on them
/// (emulator/physics_config.cpp); the master reads them so that a misspelt key
/// or a value out of range fails it with the emulator's message. Each one
/// unset keeps the drive's default (examples/robot.toml lists them).
struct FirmwareSettings {
  std::optional<std::int64_t> cycle_period_us;
  /// The choices, as the configuration's words (checked against the allowed ones here):
  std::optional<std::string> attained_reporting;      ///< "at_standstill" | "at_latch"
  std::optional<std::string> home_offset_convention;  ///< "home_reads_offset" | "home_reads_negated_offset"
  std::optional<std::string> limit_switch_reaction;   ///< "stop_and_block" | "fault"
  std::optional<std::string> csp_trigger;             ///< "sync" | "control_cycle"
  std::optional<std::string> tpdo3;                   ///< "digital_inputs" | "touch_probe_1"
  std::optional<std::int64_t> index_search_distance_counts;
  std::optional<std::int64_t> switch_search_travel_counts;
  std::optional<std::int64_t> index_margin_counts;
  std::optional<double> error_deceleration;
  std::optional<std::vector<std::int8_t>> supported_homing_methods;
  std::optional<std::uint32_t> following_error_window_counts;
  std::optional<std::uint32_t> following_error_time_out_ms;
  std::optional<std::uint32_t> position_window_counts;
  std::optional<std::uint32_t> max_profile_velocity;
  std::optional<std::uint32_t> profile_velocity;
  std::optional<std::uint32_t> profile_acceleration;
  std::optional<std::uint32_t> profile_deceleration;
  std::optional<std::uint32_t> quick_stop_deceleration;
  std::optional<double> coast_deceleration;
};

struct AxisPhysics {
  EncoderModelSettings encoder{};
  MechanicsSettings mechanics{};
  HomeSwitchSettings home_switch{};
  LimitSwitchSettings negative_limit{true, -170.0, {}};
  LimitSwitchSettings positive_limit{true, 170.0, {}};
  FirmwareSettings firmware{};

  /// A switch travel at the lever (µm) as an output angle (degrees).
  double degrees_of_travel(double micrometres) const;
};

/// Reads [axis.encoder_model], [axis.mechanics], [axis.limits],
/// [axis.home_switch] and [axis.firmware] of one [[axis]] table (`axis_table`; its own keys are not
/// touched and its finish() is not called) on top of `settings`'s encoder,
/// gear ratio, travel and configured homing method (the home switch's default
/// geometry). Each sub-table's unknown keys are errors. Absent edges take the
/// paper's placement: the switch *releases* mid-way between two index pulses
/// (docs/HOMING.md "Where the index lies"). Throws config::ConfigError naming
/// file, line, key and the allowed range.
AxisPhysics read_axis_physics(config::ConfigTable& axis_table, const AxisSettings& settings);

/// What read_axis_physics gives for an [[axis]] without physics tables.
AxisPhysics default_axis_physics(const AxisSettings& settings);

}  // namespace cia402
