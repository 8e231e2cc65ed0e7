// The object dictionary of the CiA 402 device: definitions (standard CiA 402
// ParameterNames, CANopen types, access, PDO mapping), the write hooks that
// give them behaviour, the identity and the default PDO set.

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "device_entries.hpp"
#include "emulator/cia402_device.hpp"

namespace emulator {

using canopen::Access;
using canopen::DataType;
using canopen::EntrySpec;
using canopen::SdoAbort;
using canopen::Value;
using canopen::WriteRequest;
namespace od = cia402::od;
namespace co = canopen::od;

namespace {

EntrySpec spec(std::string name, DataType type, Access access, Value default_value = {},
               bool pdo_mappable = false, bool storable = false) {
  return {.name = std::move(name),
          .type = type,
          .access = access,
          .default_value = std::move(default_value),
          .pdo_mappable = pdo_mappable,
          .storable = storable};
}

/// A read-only process value (TPDO-mappable).
EntrySpec process(std::string name, DataType type) {
  return spec(std::move(name), type, Access::ReadOnly, {}, true);
}

/// A read-write parameter, stored by 0x1010.
EntrySpec parameter(std::string name, DataType type, Value default_value, bool pdo_mappable = false) {
  return spec(std::move(name), type, Access::ReadWrite, std::move(default_value), pdo_mappable, true);
}

EntrySpec option_code(std::string name, std::int16_t default_value, std::int16_t low, std::int16_t high) {
  EntrySpec s = parameter(std::move(name), DataType::Integer16, default_value);
  s.low_limit = low;
  s.high_limit = high;
  return s;
}

template <class T>
T decoded(const WriteRequest& req) {
  return canopen::decode<T>(req.value.data());
}

/// The gear ratio as motor revolutions per shaft revolutions (0x6091), exact
/// for the ratios in thousandths a configuration can name.
std::pair<std::uint32_t, std::uint32_t> gear_ratio_fraction(double ratio) {
  const double rounded = std::round(ratio);
  if (std::abs(ratio - rounded) < 1e-9 && rounded >= 1.0) {
    return {static_cast<std::uint32_t>(rounded), 1U};
  }
  return {static_cast<std::uint32_t>(std::lround(ratio * 1000.0)), 1000U};
}

}  // namespace

canopen::od::CommunicationConfig communication_config(const DeviceConfig& config) {
  canopen::od::CommunicationConfig c;
  c.node_id = config.node_id;
  c.device_type = od::kDeviceTypeServoDrive;
  c.device_name = config.device_name;
  c.hardware_version = config.hardware_version;
  c.software_version = config.software_version;
  c.identity = config.identity;
  return c;
}

void Cia402Device::add_objects() {
  using enum DataType;
  auto& d = od_;
  const DeviceConfig& c = config_;

  // 0x6007: 0..3 are CiA 402's; negative (manufacturer-specific) values this drive does not have.
  d.add_var(od::k6007_abort_connection_option_code,
            option_code("Abort connection option code", static_cast<std::int16_t>(c.abort_connection_option), 0, 3));
  d.add_var(od::k603f_error_code, process("Error code", Unsigned16));
  d.add_var(od::k6040_controlword, spec("Controlword", Unsigned16, Access::ReadWrite, 0, true));
  d.add_var(od::k6041_statusword, process("Statusword", Unsigned16));
  d.add_var(od::k605a_quick_stop_option_code,
            option_code("Quick stop option code", static_cast<std::int16_t>(c.quick_stop_option), 0, 8));
  d.add_var(od::k605b_shutdown_option_code,
            option_code("Shutdown option code", static_cast<std::int16_t>(c.shutdown_option), 0, 1));
  d.add_var(od::k605c_disable_operation_option_code,
            option_code("Disable operation option code",
                        static_cast<std::int16_t>(c.disable_operation_option), 0, 1));
  d.add_var(od::k605d_halt_option_code,
            option_code("Halt option code", static_cast<std::int16_t>(c.halt_option), 1, 4));
  d.add_var(od::k605e_fault_reaction_option_code,
            option_code("Fault reaction option code", static_cast<std::int16_t>(c.fault_reaction_option),
                        0, 4));
  d.add_var(od::k6060_modes_of_operation,
            spec("Modes of operation", Integer8, Access::ReadWrite, c.initial_mode, true, true));
  d.add_var(od::k6061_modes_of_operation_display, process("Modes of operation display", Integer8));
  d.add_var(od::k6062_position_demand_value, process("Position demand value", Integer32));
  d.add_var(od::k6063_position_actual_internal_value, process("Position actual internal value", Integer32));
  d.add_var(od::k6064_position_actual_value, process("Position actual value", Integer32));
  d.add_var(od::k6065_following_error_window,
            parameter("Following error window", Unsigned32, c.following_error_window, true));
  d.add_var(od::k6066_following_error_time_out,
            parameter("Following error time out", Unsigned16, c.following_error_time_out_ms));
  d.add_var(od::k6067_position_window, parameter("Position window", Unsigned32, c.position_window));
  d.add_var(od::k6068_position_window_time,
            parameter("Position window time", Unsigned16, c.position_window_time_ms));
  d.add_var(od::k606c_velocity_actual_value, process("Velocity actual value", Integer32));
  d.add_var(od::k606d_velocity_window, parameter("Velocity window", Unsigned16, c.velocity_window));
  d.add_var(od::k606f_velocity_threshold, parameter("Velocity threshold", Unsigned16, c.velocity_threshold));
  d.add_var(od::k607a_target_position, spec("Target position", Integer32, Access::ReadWrite, 0, true));
  d.add_var(od::k607c_home_offset, parameter("Home offset", Integer32, c.home_offset, true));
  d.add_array(od::k607d_software_position_limit, "Software position limit",
              {parameter("Min position limit", Integer32, c.software_limit_min),
               parameter("Max position limit", Integer32, c.software_limit_max)});
  d.add_var(od::k607f_max_profile_velocity,
            parameter("Max profile velocity", Unsigned32, c.max_profile_velocity, true));
  d.add_var(od::k6081_profile_velocity, parameter("Profile velocity", Unsigned32, c.profile_velocity, true));
  d.add_var(od::k6083_profile_acceleration,
            parameter("Profile acceleration", Unsigned32, c.profile_acceleration, true));
  d.add_var(od::k6084_profile_deceleration,
            parameter("Profile deceleration", Unsigned32, c.profile_deceleration, true));
  d.add_var(od::k6085_quick_stop_deceleration,
            parameter("Quick stop deceleration", Unsigned32, c.quick_stop_deceleration, true));

  // Factor objects: the OD is in encoder counts; these tell a master how
  // counts relate to the motor and the output shaft (informative, read-only).
  const AxisConfig& axis = firmware_.axis().config();
  const auto [motor_revs, shaft_revs] = gear_ratio_fraction(axis.gear_ratio);
  d.add_array(od::k608f_position_encoder_resolution, "Position encoder resolution",
              {spec("Encoder increments", Unsigned32, Access::ReadOnly, axis.encoder.counts_per_revolution()),
               spec("Motor revolutions", Unsigned32, Access::ReadOnly, 1U)});
  d.add_array(od::k6091_gear_ratio, "Gear ratio",
              {spec("Motor revolutions", Unsigned32, Access::ReadOnly, motor_revs),
               spec("Shaft revolutions", Unsigned32, Access::ReadOnly, shaft_revs)});

  d.add_var(od::k6098_homing_method, parameter("Homing method", Integer8, c.homing_method));
  d.add_array(od::k6099_homing_speeds, "Homing speeds",
              {parameter("Speed during search for switch", Unsigned32, c.homing_switch_speed),
               parameter("Speed during search for zero", Unsigned32, c.homing_zero_speed)});
  d.add_var(od::k609a_homing_acceleration,
            parameter("Homing acceleration", Unsigned32, c.homing_acceleration));

  // Touch probes (docs/HOMING.md "Touch probe homing").
  const TouchProbes& probes = firmware_.touch_probes();
  d.add_var(od::k60b8_touch_probe_function,
            spec("Touch probe function", Unsigned16, Access::ReadWrite, probes.function(), true));
  d.add_var(od::k60b9_touch_probe_status, process("Touch probe status", Unsigned16));
  d.add_var(od::k60ba_touch_probe_1_positive_edge, process("Touch probe position 1 positive value", Integer32));
  d.add_var(od::k60bb_touch_probe_1_negative_edge, process("Touch probe position 1 negative value", Integer32));
  d.add_var(od::k60bc_touch_probe_2_positive_edge, process("Touch probe position 2 positive value", Integer32));
  d.add_var(od::k60bd_touch_probe_2_negative_edge, process("Touch probe position 2 negative value", Integer32));
  d.add_array(od::k60d0_touch_probe_source, "Touch probe source",
              {parameter("Touch probe 1 source", Integer16, probes.source(1)),
               parameter("Touch probe 2 source", Integer16, probes.source(2))});
  d.add_var(od::k60d1_touch_probe_1_positive_edge_time_stamp,
            process("Touch probe time stamp 1 positive value", Unsigned32));
  d.add_var(od::k60d2_touch_probe_1_negative_edge_time_stamp,
            process("Touch probe time stamp 1 negative value", Unsigned32));
  d.add_var(od::k60d3_touch_probe_2_positive_edge_time_stamp,
            process("Touch probe time stamp 2 positive value", Unsigned32));
  d.add_var(od::k60d4_touch_probe_2_negative_edge_time_stamp,
            process("Touch probe time stamp 2 negative value", Unsigned32));
  d.add_var(od::k60d5_touch_probe_1_positive_edge_counter,
            process("Touch probe 1 positive edge counter", Unsigned16));
  d.add_var(od::k60d6_touch_probe_1_negative_edge_counter,
            process("Touch probe 1 negative edge counter", Unsigned16));
  d.add_var(od::k60d7_touch_probe_2_positive_edge_counter,
            process("Touch probe 2 positive edge counter", Unsigned16));
  d.add_var(od::k60d8_touch_probe_2_negative_edge_counter,
            process("Touch probe 2 negative edge counter", Unsigned16));

  // 0x60E3 (newer profile editions): sub 0 = count, then the method numbers.
  std::vector<EntrySpec> methods;
  for (const std::int8_t m : firmware_.homing().supported_methods()) {
    methods.push_back(spec(fmt::format("Supported homing method {}", methods.size() + 1), Integer8,
                           Access::Const, m));
  }
  d.add_array(od::k60e3_supported_homing_methods, "Supported homing methods", std::move(methods));

  d.add_var(od::k60f4_following_error_actual_value, process("Following error actual value", Integer32));
  d.add_var(od::k60fd_digital_inputs, process("Digital inputs", Unsigned32));
  d.add_var(od::k60ff_target_velocity, spec("Target velocity", Integer32, Access::ReadWrite, 0, true));

  using cia402::OperationMode;
  const std::uint32_t modes = cia402::supported_drive_mode_bit(OperationMode::ProfilePosition) |
                              cia402::supported_drive_mode_bit(OperationMode::ProfileVelocity) |
                              cia402::supported_drive_mode_bit(OperationMode::Homing) |
                              cia402::supported_drive_mode_bit(OperationMode::CyclicSynchronousPosition) |
                              cia402::supported_drive_mode_bit(OperationMode::CyclicSynchronousVelocity);
  d.add_var(od::k6502_supported_drive_modes, spec("Supported drive modes", Unsigned32, Access::ReadOnly, modes));

  // Manufacturer-specific: what the last switch + index homing measured
  // (docs/HOMING.md "Where the index lies"; Kollmorgen AX2000 IDN 298 "home switch distance").
  const auto period = static_cast<std::uint32_t>(c.firmware.homing.index_period);
  const auto margin = static_cast<std::uint32_t>(c.firmware.homing.index_margin);
  d.add_record(od::k2000_home_switch_distance, "Home switch distance",
               {{od::k2000_sub1_edge_to_index_distance, process("Edge to index distance", Integer32)},
                {od::k2000_sub2_distance_from_optimum, process("Distance from optimum", Integer32)},
                {od::k2000_sub3_index_too_close, process("Index too close", Unsigned8)},
                {od::k2000_sub4_home_position_count, process("Home position count", Integer32)},
                {od::k2000_sub5_edge_position_count, process("Edge position count", Integer32)},
                {od::k2000_sub6_index_period, spec("Index period", Unsigned32, Access::ReadOnly, period)},
                {od::k2000_sub7_index_margin, spec("Index margin", Unsigned32, Access::ReadOnly, margin)},
                {od::k2000_sub8_measurement_valid, process("Measurement valid", Unsigned8)}});

  e_ = std::make_unique<Entries>(Entries::resolve(od_));
  if (c.truth_objects) add_truth_objects();
}

void Cia402Device::attach_hooks() {
  auto& d = od_;

  // Every hook that acts on the drive wakes a sleeping device first
  // (cia402_device.hpp "Event-driven cycles").
  d.add_write_hook(od::k6040_controlword, 0, [this](WriteRequest& req) {
    const canopen::TimePoint now = time_source_();
    wake(now);
    apply_controlword(decoded<std::uint16_t>(req), req.via, now);
    return SdoAbort::None;
  });
  // A read of the statusword sees what an RPDO written before it asked for.
  d.add_read_hook(od::k6041_statusword, 0, [this](canopen::ReadRequest&) {
    flush_deferred(time_source_());
    return SdoAbort::None;
  });
  d.add_write_hook(od::k6060_modes_of_operation, 0, [this](WriteRequest& req) {
    const canopen::TimePoint now = time_source_();
    wake(now);
    return request_mode(decoded<std::int8_t>(req), now);
  });
  d.add_write_hook(od::k605a_quick_stop_option_code, 0, [this](WriteRequest& req) {
    state_machine_.set_quick_stop_option(static_cast<QuickStopOption>(decoded<std::int16_t>(req)));
    return SdoAbort::None;
  });

  // The target velocity acts after the store, so that it sees the new value.
  d.subscribe(od::k60ff_target_velocity, 0, [this](const canopen::Entry&) {
    if (mode_ == cia402::OperationMode::ProfileVelocity && !pending_mode_) {
      const canopen::TimePoint now = time_source_();
      wake(now);
      apply_profile_velocity(now);
      publish();
    }
  });

  // Homing parameters: not while a procedure runs (docs/HOMING.md "Homing status bits", DEFAULT);
  // the method must be one the engine offers (0 = no homing is allowed).
  const auto not_while_homing = [this](WriteRequest&) {
    return firmware_.homing().running() ? SdoAbort::DeviceState : SdoAbort::None;
  };
  d.add_write_hook(od::k6098_homing_method, 0, [this](WriteRequest& req) {
    if (firmware_.homing().running()) return SdoAbort::DeviceState;
    return firmware_.homing().accepts_method(decoded<std::int8_t>(req)) ? SdoAbort::None
                                                                        : SdoAbort::InvalidValue;
  });
  d.add_write_hook(od::k6099_homing_speeds, od::k6099_sub1_speed_during_search_for_switch, not_while_homing);
  d.add_write_hook(od::k6099_homing_speeds, od::k6099_sub2_speed_during_search_for_zero, not_while_homing);
  d.add_write_hook(od::k609a_homing_acceleration, 0, not_while_homing);
  d.add_write_hook(od::k607c_home_offset, 0, not_while_homing);

  d.add_write_hook(od::k60b8_touch_probe_function, 0, [this](WriteRequest& req) {
    if (!firmware_.touch_probes().set_function(decoded<std::uint16_t>(req))) return SdoAbort::InvalidValue;
    wake(time_source_());
    publish();
    return SdoAbort::None;
  });
  for (std::uint8_t probe = 1; probe <= 2; ++probe) {
    d.add_write_hook(od::k60d0_touch_probe_source, probe, [this, probe](WriteRequest& req) {
      return firmware_.touch_probes().set_source(probe, decoded<std::int16_t>(req)) ? SdoAbort::None
                                                                                  : SdoAbort::InvalidValue;
    });
  }
}

void Cia402Device::write_identity_and_pdos() {
  auto& d = od_;
  if (auto* e = d.find(co::k1000_device_type, 0)) (void)d.set(*e, od::kDeviceTypeServoDrive);
  if (d.contains(co::k1018_identity)) {
    (void)d.set(co::k1018_identity, co::k1018_vendor_id, config_.identity.vendor_id);
    (void)d.set(co::k1018_identity, co::k1018_product_code, config_.identity.product_code);
    (void)d.set(co::k1018_identity, co::k1018_revision_number, config_.identity.revision_number);
    (void)d.set(co::k1018_identity, co::k1018_serial_number, config_.identity.serial_number);
  }

  const PdoDefaults& p = config_.pdo;
  if (!p.write_default_mapping) return;
  using canopen::pdo_mapping;
  const std::uint32_t controlword = pdo_mapping(od::k6040_controlword, 0, 16);
  const std::uint32_t statusword = pdo_mapping(od::k6041_statusword, 0, 16);
  const std::vector<std::vector<std::uint32_t>> rpdos{
      {controlword, pdo_mapping(od::k6060_modes_of_operation, 0, 8)},
      {controlword, pdo_mapping(od::k607a_target_position, 0, 32)},
      {controlword, pdo_mapping(od::k60ff_target_velocity, 0, 32)},
      {controlword, pdo_mapping(od::k60b8_touch_probe_function, 0, 16)},
  };
  const std::vector<std::uint32_t> tpdo3 =
      p.tpdo3 == Tpdo3Content::DigitalInputs
          ? std::vector<std::uint32_t>{statusword, pdo_mapping(od::k60fd_digital_inputs, 0, 32)}
          : std::vector<std::uint32_t>{pdo_mapping(od::k60b9_touch_probe_status, 0, 16),
                                       pdo_mapping(od::k60ba_touch_probe_1_positive_edge, 0, 32),
                                       pdo_mapping(od::k60d5_touch_probe_1_positive_edge_counter, 0, 16)};
  const std::vector<std::vector<std::uint32_t>> tpdos{
      {statusword, pdo_mapping(od::k6061_modes_of_operation_display, 0, 8)},
      {statusword, pdo_mapping(od::k6064_position_actual_value, 0, 32)},
      tpdo3,
      {statusword, pdo_mapping(od::k606c_velocity_actual_value, 0, 32)},
  };

  // The mapping procedure of CiA 301 §7.5.2.36: sub 0 = 0, the entries, sub 0 = n.
  const auto map = [&d](std::uint16_t index, const std::vector<std::uint32_t>& entries) {
    if (!d.contains(index)) return;
    (void)d.set(index, 0, std::uint8_t{0});
    std::uint8_t sub = 1;
    for (const std::uint32_t m : entries) {
      if (d.find(index, sub) == nullptr) break;
      (void)d.set(index, sub++, m);
    }
    (void)d.set(index, 0, static_cast<std::uint8_t>(sub - 1));
  };
  for (std::uint16_t n = 0; n < 4; ++n) {
    map(static_cast<std::uint16_t>(co::k1600_rpdo_mapping + n), rpdos[n]);
    map(static_cast<std::uint16_t>(co::k1A00_tpdo_mapping + n), tpdos[n]);
    const auto rpdo = static_cast<std::uint16_t>(co::k1400_rpdo_communication + n);
    if (auto* e = d.find(rpdo, co::kPdoTransmissionType)) (void)d.set(*e, p.transmission_type);
    const auto tpdo = static_cast<std::uint16_t>(co::k1800_tpdo_communication + n);
    if (auto* e = d.find(tpdo, co::kPdoTransmissionType)) (void)d.set(*e, p.transmission_type);
    if (auto* e = d.find(tpdo, co::kPdoInhibitTime)) (void)d.set(*e, p.inhibit_time_100us);
    if (auto* e = d.find(tpdo, co::kPdoEventTimer)) (void)d.set(*e, p.event_timer_ms);
  }
}

}  // namespace emulator
