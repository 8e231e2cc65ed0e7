#pragma once
// The entries the CiA 402 device reads and publishes every cycle, resolved
// once (entries never move in the OD), so the control cycle does no lookups.

#include "canopen/od.hpp"
#include "cia402/objects.hpp"
#include "emulator/cia402_device.hpp"

namespace emulator {

struct Cia402Device::Entries {
  canopen::Entry* abort_connection_option;
  canopen::Entry* error_code;
  canopen::Entry* statusword;
  canopen::Entry* quick_stop_option;
  canopen::Entry* shutdown_option;
  canopen::Entry* disable_operation_option;
  canopen::Entry* halt_option;
  canopen::Entry* fault_reaction_option;
  canopen::Entry* mode_display;
  canopen::Entry* position_demand;
  canopen::Entry* position_internal;
  canopen::Entry* position_actual;
  canopen::Entry* following_error_window;
  canopen::Entry* following_error_time_out;
  canopen::Entry* position_window;
  canopen::Entry* velocity_actual;
  canopen::Entry* velocity_window;
  canopen::Entry* velocity_threshold;
  canopen::Entry* target_position;
  canopen::Entry* home_offset;
  canopen::Entry* software_limit_min;
  canopen::Entry* software_limit_max;
  canopen::Entry* max_profile_velocity;
  canopen::Entry* profile_velocity;
  canopen::Entry* profile_acceleration;
  canopen::Entry* profile_deceleration;
  canopen::Entry* quick_stop_deceleration;
  canopen::Entry* homing_method;
  canopen::Entry* homing_switch_speed;
  canopen::Entry* homing_zero_speed;
  canopen::Entry* homing_acceleration;
  canopen::Entry* probe_status;
  canopen::Entry* probe_value[4];       // 0x60BA..0x60BD
  canopen::Entry* probe_time_stamp[4];  // 0x60D1..0x60D4
  canopen::Entry* probe_counter[4];     // 0x60D5..0x60D8
  canopen::Entry* following_error_actual;
  canopen::Entry* digital_inputs;
  canopen::Entry* target_velocity;
  canopen::Entry* home_switch_distance[8];  // 0x2000:1..8

  static Entries resolve(canopen::ObjectDictionary& d) {
    namespace od = cia402::od;
    const auto at = [&d](std::uint16_t index, std::uint8_t sub = 0) { return &d.at(index, sub); };
    Entries e{};
    e.abort_connection_option = at(od::k6007_abort_connection_option_code);
    e.error_code = at(od::k603f_error_code);
    e.statusword = at(od::k6041_statusword);
    e.quick_stop_option = at(od::k605a_quick_stop_option_code);
    e.shutdown_option = at(od::k605b_shutdown_option_code);
    e.disable_operation_option = at(od::k605c_disable_operation_option_code);
    e.halt_option = at(od::k605d_halt_option_code);
    e.fault_reaction_option = at(od::k605e_fault_reaction_option_code);
    e.mode_display = at(od::k6061_modes_of_operation_display);
    e.position_demand = at(od::k6062_position_demand_value);
    e.position_internal = at(od::k6063_position_actual_internal_value);
    e.position_actual = at(od::k6064_position_actual_value);
    e.following_error_window = at(od::k6065_following_error_window);
    e.following_error_time_out = at(od::k6066_following_error_time_out);
    e.position_window = at(od::k6067_position_window);
    e.velocity_actual = at(od::k606c_velocity_actual_value);
    e.velocity_window = at(od::k606d_velocity_window);
    e.velocity_threshold = at(od::k606f_velocity_threshold);
    e.target_position = at(od::k607a_target_position);
    e.home_offset = at(od::k607c_home_offset);
    e.software_limit_min = at(od::k607d_software_position_limit, od::k607d_sub1_min_position_limit);
    e.software_limit_max = at(od::k607d_software_position_limit, od::k607d_sub2_max_position_limit);
    e.max_profile_velocity = at(od::k607f_max_profile_velocity);
    e.profile_velocity = at(od::k6081_profile_velocity);
    e.profile_acceleration = at(od::k6083_profile_acceleration);
    e.profile_deceleration = at(od::k6084_profile_deceleration);
    e.quick_stop_deceleration = at(od::k6085_quick_stop_deceleration);
    e.homing_method = at(od::k6098_homing_method);
    e.homing_switch_speed = at(od::k6099_homing_speeds, od::k6099_sub1_speed_during_search_for_switch);
    e.homing_zero_speed = at(od::k6099_homing_speeds, od::k6099_sub2_speed_during_search_for_zero);
    e.homing_acceleration = at(od::k609a_homing_acceleration);
    e.probe_status = at(od::k60b9_touch_probe_status);
    for (std::uint16_t i = 0; i < 4; ++i) {
      e.probe_value[i] = at(static_cast<std::uint16_t>(od::k60ba_touch_probe_1_positive_edge + i));
      e.probe_time_stamp[i] =
          at(static_cast<std::uint16_t>(od::k60d1_touch_probe_1_positive_edge_time_stamp + i));
      e.probe_counter[i] = at(static_cast<std::uint16_t>(od::k60d5_touch_probe_1_positive_edge_counter + i));
    }
    e.following_error_actual = at(od::k60f4_following_error_actual_value);
    e.digital_inputs = at(od::k60fd_digital_inputs);
    e.target_velocity = at(od::k60ff_target_velocity);
    for (std::uint8_t s = 0; s < 8; ++s) {
      e.home_switch_distance[s] = at(od::k2000_home_switch_distance, static_cast<std::uint8_t>(s + 1));
    }
    return e;
  }
};

}  // namespace emulator
