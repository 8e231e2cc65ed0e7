#pragma once
// CiA 402 (IEC 61800-7-201/-301) object indices used by the drive emulator and
// the master. The names carry the index, so a search for `6098` finds the
// constant, its handler and its test.

#include <cstdint>

namespace cia402::od {

/// CiA 402 §6.2.1 (IEC 61800-7-201): what the drive does when its connection
/// to the master ends (heartbeat or life guarding lost, the bus gone).
inline constexpr std::uint16_t k6007_abort_connection_option_code = 0x6007;
inline constexpr std::uint16_t k603f_error_code = 0x603F;
inline constexpr std::uint16_t k6040_controlword = 0x6040;
inline constexpr std::uint16_t k6041_statusword = 0x6041;
inline constexpr std::uint16_t k605a_quick_stop_option_code = 0x605A;
inline constexpr std::uint16_t k605b_shutdown_option_code = 0x605B;
inline constexpr std::uint16_t k605c_disable_operation_option_code = 0x605C;
inline constexpr std::uint16_t k605d_halt_option_code = 0x605D;
inline constexpr std::uint16_t k605e_fault_reaction_option_code = 0x605E;
inline constexpr std::uint16_t k6060_modes_of_operation = 0x6060;
inline constexpr std::uint16_t k6061_modes_of_operation_display = 0x6061;
inline constexpr std::uint16_t k6062_position_demand_value = 0x6062;
inline constexpr std::uint16_t k6063_position_actual_internal_value = 0x6063;
inline constexpr std::uint16_t k6064_position_actual_value = 0x6064;
inline constexpr std::uint16_t k6065_following_error_window = 0x6065;
inline constexpr std::uint16_t k6066_following_error_time_out = 0x6066;
inline constexpr std::uint16_t k6067_position_window = 0x6067;
inline constexpr std::uint16_t k6068_position_window_time = 0x6068;
inline constexpr std::uint16_t k606c_velocity_actual_value = 0x606C;
inline constexpr std::uint16_t k606d_velocity_window = 0x606D;
inline constexpr std::uint16_t k606f_velocity_threshold = 0x606F;
inline constexpr std::uint16_t k607a_target_position = 0x607A;
inline constexpr std::uint16_t k607c_home_offset = 0x607C;
inline constexpr std::uint16_t k607d_software_position_limit = 0x607D;
inline constexpr std::uint8_t k607d_sub1_min_position_limit = 1;
inline constexpr std::uint8_t k607d_sub2_max_position_limit = 2;
inline constexpr std::uint16_t k607f_max_profile_velocity = 0x607F;
inline constexpr std::uint16_t k6081_profile_velocity = 0x6081;
inline constexpr std::uint16_t k6083_profile_acceleration = 0x6083;
inline constexpr std::uint16_t k6084_profile_deceleration = 0x6084;
inline constexpr std::uint16_t k6085_quick_stop_deceleration = 0x6085;
inline constexpr std::uint16_t k608f_position_encoder_resolution = 0x608F;
inline constexpr std::uint16_t k6091_gear_ratio = 0x6091;
inline constexpr std::uint16_t k6098_homing_method = 0x6098;
inline constexpr std::uint16_t k6099_homing_speeds = 0x6099;
inline constexpr std::uint8_t k6099_sub1_speed_during_search_for_switch = 1;
inline constexpr std::uint8_t k6099_sub2_speed_during_search_for_zero = 2;
inline constexpr std::uint16_t k609a_homing_acceleration = 0x609A;
inline constexpr std::uint16_t k60b8_touch_probe_function = 0x60B8;
inline constexpr std::uint16_t k60b9_touch_probe_status = 0x60B9;
inline constexpr std::uint16_t k60ba_touch_probe_1_positive_edge = 0x60BA;
inline constexpr std::uint16_t k60bb_touch_probe_1_negative_edge = 0x60BB;
inline constexpr std::uint16_t k60bc_touch_probe_2_positive_edge = 0x60BC;
inline constexpr std::uint16_t k60bd_touch_probe_2_negative_edge = 0x60BD;
inline constexpr std::uint16_t k60d0_touch_probe_source = 0x60D0;
inline constexpr std::uint16_t k60d1_touch_probe_1_positive_edge_time_stamp = 0x60D1;
inline constexpr std::uint16_t k60d2_touch_probe_1_negative_edge_time_stamp = 0x60D2;
inline constexpr std::uint16_t k60d3_touch_probe_2_positive_edge_time_stamp = 0x60D3;
inline constexpr std::uint16_t k60d4_touch_probe_2_negative_edge_time_stamp = 0x60D4;
inline constexpr std::uint16_t k60d5_touch_probe_1_positive_edge_counter = 0x60D5;
inline constexpr std::uint16_t k60d6_touch_probe_1_negative_edge_counter = 0x60D6;
inline constexpr std::uint16_t k60d7_touch_probe_2_positive_edge_counter = 0x60D7;
inline constexpr std::uint16_t k60d8_touch_probe_2_negative_edge_counter = 0x60D8;
inline constexpr std::uint16_t k60e3_supported_homing_methods = 0x60E3;
inline constexpr std::uint16_t k60f4_following_error_actual_value = 0x60F4;
inline constexpr std::uint16_t k60fd_digital_inputs = 0x60FD;
inline constexpr std::uint16_t k60ff_target_velocity = 0x60FF;
inline constexpr std::uint16_t k6502_supported_drive_modes = 0x6502;

/// Manufacturer-specific objects of the project's emulated drive (0x2000..0x5FFF).
/// 0x2000 "Home switch distance" (RECORD, after Kollmorgen AX2000 IDN 298; see
/// docs/HOMING.md, "Where the index lies"): what the last switch + index homing measured.
inline constexpr std::uint16_t k2000_home_switch_distance = 0x2000;
inline constexpr std::uint8_t k2000_sub1_edge_to_index_distance = 1;  ///< I32 d, counts, 0 < d <= P
inline constexpr std::uint8_t k2000_sub2_distance_from_optimum = 2;   ///< I32 d - P/2, counts
inline constexpr std::uint8_t k2000_sub3_index_too_close = 3;         ///< U8 1: d < m or d > P - m
inline constexpr std::uint8_t k2000_sub4_home_position_count = 4;     ///< I32 latched home, raw encoder count
inline constexpr std::uint8_t k2000_sub5_edge_position_count = 5;     ///< I32 latched edge E, raw encoder count
inline constexpr std::uint8_t k2000_sub6_index_period = 6;            ///< U32 P, counts
inline constexpr std::uint8_t k2000_sub7_index_margin = 7;            ///< U32 m, counts
inline constexpr std::uint8_t k2000_sub8_measurement_valid = 8;       ///< U8 1: subs 1-5 hold a measurement

/// 0x4000 "Simulation only: axis truth" (RECORD, read-only, each sub TPDO-mappable):
/// what only the emulator knows, the physical state behind the sensors. A real
/// drive has no such object; `ds402-drive-emulator --no-truth` leaves it out
/// (an SDO read then aborts 0x06020000). Masters may report it, never decide on it.
///
/// The reference of subs 3-6 is the *intended* home of the last homing: the
/// nominal place (no repeatability error, hysteresis as the method approaches
/// it) of the switch edge the method homes on (the limit switch for 17/18;
/// with the home input wired as switch AND index, the index edge nearest it
/// inside the switch), for index methods the first index pulse after that
/// nominal edge (33/34: after the start), for methods 35/37 the position where
/// homing was done; precisely, the count a perfect homing latches there (the
/// quadrature state entered at that edge), taken at its lower boundary, so a
/// perfectly homed drive shows sub 4 = floor(x) - x, in (-1, 0]: only the
/// encoder's quantisation (the drive emulator's homing_truth.hpp, per method
/// family). Subs 3-6 are in the frame of 0x6064 as a perfect homing would have
/// set it; they hold 0 while sub 7 bit 0 is clear.
inline constexpr std::uint16_t k4000_truth = 0x4000;
inline constexpr std::uint8_t k4000_sub1_true_output_angle = 1;       ///< REAL64 rad, output shaft, origin = the configured axis zero
inline constexpr std::uint8_t k4000_sub2_true_encoder_position = 2;   ///< REAL64 counts, the encoder's frame (floor = the raw count 0x6063, unless a count jump was injected)
inline constexpr std::uint8_t k4000_sub3_true_position = 3;           ///< REAL64 counts, 0x6064's frame, perfect homing
inline constexpr std::uint8_t k4000_sub4_homing_error = 4;            ///< REAL64 counts, 0x6064 - sub 3 (believed - true), now
inline constexpr std::uint8_t k4000_sub5_true_switch_edge = 5;        ///< REAL64 counts, 0x6064's frame: the edge E the homing latched (switch, or the index edge ending the AND-gated input), truly
inline constexpr std::uint8_t k4000_sub6_true_index_position = 6;     ///< REAL64 counts, 0x6064's frame: the index edge the homing latched, truly (moving +: the pulse's lower end, -: its upper end)
inline constexpr std::uint8_t k4000_sub7_truth_valid = 7;             ///< U8 bit 0 homed (subs 3, 4), bit 1 sub 5, bit 2 sub 6

/// 0x1000 device type of a CiA 402 servo drive: profile 402 (0x0192) in the low
/// word, "servo drive" type (0x0002) in the high word.
inline constexpr std::uint32_t kDeviceTypeServoDrive = 0x0002'0192;

}  // namespace cia402::od

namespace cia402 {

/// Modes of operation 0x6060 / 0x6061 (IEC 61800-7-201 §6.2.4; I8).
enum class OperationMode : std::int8_t {
  NoMode = 0,
  ProfilePosition = 1,
  Velocity = 2,
  ProfileVelocity = 3,
  ProfileTorque = 4,
  Homing = 6,
  InterpolatedPosition = 7,
  CyclicSynchronousPosition = 8,
  CyclicSynchronousVelocity = 9,
  CyclicSynchronousTorque = 10,
};

/// The 0x6502 "supported drive modes" bit of a standard mode: mode n (1..10) is bit n - 1
/// (bit 0 pp, bit 2 pv, bit 5 homing, bit 7 csp); 0 for other values.
constexpr std::uint32_t supported_drive_mode_bit(OperationMode mode) {
  const int n = static_cast<int>(mode);
  return n >= 1 && n <= 10 ? std::uint32_t{1} << (n - 1) : 0;
}

}  // namespace cia402
