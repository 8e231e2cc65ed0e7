#include "canopen/od_communication.hpp"

#include <algorithm>
#include <array>
#include <stdexcept>

#include <fmt/format.h>

namespace canopen::od {

namespace {

/// 0x1010:n / 0x1011:n of a device that saves (restores) on command: bit 0 (CiA 301 §7.5.2.13).
constexpr std::uint32_t kStoresOnCommand = 0x0000'0001;

std::uint32_t u32(std::span<const std::uint8_t> b) { return static_cast<std::uint32_t>(load_le(b.data(), 4)); }

EntrySpec u32_spec(std::string name, Access access, std::uint32_t def = 0, bool mappable = false) {
  return {.name = std::move(name), .type = DataType::Unsigned32, .access = access, .default_value = def,
          .pdo_mappable = mappable};
}

EntrySpec string_spec(std::string name, const std::string& value) {
  return {.name = std::move(name), .type = DataType::VisibleString, .access = Access::Const, .default_value = value};
}

/// A COB-ID that an 11-bit-only device may take: no 29-bit frames, and when
/// valid, no restricted CAN-ID (CiA 301 §7.3.5).
bool acceptable_cob_id(std::uint32_t cob_id, bool valid) {
  if ((cob_id & kCobIdExtended) != 0) return false;
  if ((cob_id & 0x1FFF'F800) != 0) return false;  // bits 28..11 must be 0 for an 11-bit CAN-ID
  return !valid || !is_restricted_can_id(cob_id & 0x7FF);
}

/// 0x14xx:01 / 0x18xx:01 (CiA 301 §7.5.2.35, .37): while the PDO exists (bit
/// 31 = 0) only bit 31 may change.
SdoAbort check_pdo_cob_id(WriteRequest& req) {
  const std::uint32_t old_value = u32(req.entry.bytes());
  const std::uint32_t new_value = u32(req.value);
  const bool new_valid = (new_value & kCobIdInvalid) == 0;
  if (!acceptable_cob_id(new_value, new_valid)) return SdoAbort::InvalidValue;
  const bool old_valid = (old_value & kCobIdInvalid) == 0;
  if (old_valid && new_valid && (old_value & 0x7FFF'FFFF) != (new_value & 0x7FFF'FFFF)) return SdoAbort::InvalidValue;
  return SdoAbort::None;
}

void add_pdo_objects(ObjectDictionary& dict, const CommunicationConfig& c, bool transmit) {
  const std::uint8_t count = transmit ? c.tpdo_count : c.rpdo_count;
  const std::uint8_t valid = transmit ? c.valid_tpdos : c.valid_rpdos;
  for (std::uint8_t n = 0; n < count; ++n) {
    const auto comm = static_cast<std::uint16_t>((transmit ? k1800_tpdo_communication : k1400_rpdo_communication) + n);
    const auto map = static_cast<std::uint16_t>((transmit ? k1A00_tpdo_mapping : k1600_rpdo_mapping) + n);
    // Pre-defined connection set: TPDO n at 0x180 + 0x100 n + node, RPDO n at 0x200 + 0x100 n + node.
    const std::uint32_t id = (transmit ? 0x180u : 0x200u) + 0x100u * n + c.node_id;
    const std::uint32_t cob_id = ((valid >> n) & 1u) != 0 ? id : id | kCobIdInvalid;
    const std::string which = fmt::format("{}PDO{}", transmit ? 'T' : 'R', n + 1);

    std::vector<std::pair<std::uint8_t, EntrySpec>> subs;
    subs.push_back({kPdoCobId, u32_spec(fmt::format("COB-ID used by {}", which), Access::ReadWrite, cob_id)});
    subs.push_back({kPdoTransmissionType, {.name = "Transmission type", .type = DataType::Unsigned8,
                                           .default_value = 0xFF, .storable = true}});
    if (transmit) {
      subs.push_back({kPdoInhibitTime, {.name = "Inhibit time", .type = DataType::Unsigned16, .storable = true}});
    }
    subs.push_back({kPdoEventTimer, {.name = "Event timer", .type = DataType::Unsigned16, .storable = true}});
    if (transmit) {
      subs.push_back({kPdoSyncStartValue, {.name = "SYNC start value", .type = DataType::Unsigned8,
                                           .high_limit = 240, .storable = true}});
    }
    subs.front().second.storable = true;
    dict.add_record(comm, fmt::format("{} communication parameter", which), std::move(subs));

    dict.add_write_hook(comm, kPdoCobId, check_pdo_cob_id);
    dict.add_write_hook(comm, kPdoTransmissionType, [transmit](WriteRequest& req) {
      const std::uint8_t t = req.value[0];
      // 241..251 reserved; 252/253 (RTR-only) exist for TPDOs only.
      const bool reserved = transmit ? (t >= 241 && t <= 251) : (t >= 241 && t <= 253);
      return reserved ? SdoAbort::InvalidValue : SdoAbort::None;
    });
    if (transmit) {
      Entry& cob = dict.at(comm, kPdoCobId);
      const auto only_while_invalid = [&cob](WriteRequest&) {
        return (u32(cob.bytes()) & kCobIdInvalid) == 0 ? SdoAbort::InvalidValue : SdoAbort::None;
      };
      dict.add_write_hook(comm, kPdoInhibitTime, only_while_invalid);
      dict.add_write_hook(comm, kPdoSyncStartValue, only_while_invalid);
    }

    // Sub-index 0 of a mapping record is the number of mapped objects, writable
    // (CiA 301 §7.5.2.36); the mapping procedure itself belongs to the PDO code,
    // which checks entries with ObjectDictionary::check_pdo_mapping().
    std::vector<std::pair<std::uint8_t, EntrySpec>> entries;
    entries.push_back({0, {.name = "Number of mapped application objects in PDO", .type = DataType::Unsigned8,
                           .high_limit = c.max_mapped_objects, .storable = true}});
    for (std::uint8_t k = 1; k <= c.max_mapped_objects; ++k) {
      entries.push_back({k, u32_spec(fmt::format("Application object {}", k), Access::ReadWrite)});
      entries.back().second.storable = true;
    }
    dict.add_record(map, fmt::format("{} mapping parameter", which), std::move(entries));
  }
}

}  // namespace

void push_error_history(ObjectDictionary& dict, std::uint32_t error) {
  std::uint8_t capacity = 0;
  while (dict.find(k1003_pre_defined_error_field, static_cast<std::uint8_t>(capacity + 1)) != nullptr) ++capacity;
  const auto old_count = dict.get<std::uint8_t>(k1003_pre_defined_error_field, 0);
  const auto count = static_cast<std::uint8_t>(std::min<unsigned>(old_count + 1u, capacity));
  for (auto s = count; s > 1; --s) {
    const auto older = dict.get<std::uint32_t>(k1003_pre_defined_error_field, static_cast<std::uint8_t>(s - 1));
    (void)dict.set(k1003_pre_defined_error_field, s, older);
  }
  (void)dict.set(k1003_pre_defined_error_field, 1, error);
  (void)dict.set(k1003_pre_defined_error_field, 0, count);
}

void add_communication_objects(ObjectDictionary& dict, const CommunicationConfig& c) {
  if (!is_valid_node_id(c.node_id)) {
    throw std::invalid_argument(fmt::format("communication objects: node-ID {} is not 1..127", c.node_id));
  }
  if (c.error_history_length == 0 || c.error_history_length == 0xFF || c.consumer_heartbeat_count == 0 ||
      c.consumer_heartbeat_count > 127 || c.rpdo_count > 4 || c.tpdo_count > 4 || c.max_mapped_objects == 0 ||
      c.max_mapped_objects > 64) {
    throw std::invalid_argument(fmt::format(
        "communication objects: error_history_length {} (1..254), consumer_heartbeat_count {} (1..127), "
        "rpdo_count {} / tpdo_count {} (0..4), max_mapped_objects {} (1..64): correct the values out of range",
        c.error_history_length, c.consumer_heartbeat_count, c.rpdo_count, c.tpdo_count, c.max_mapped_objects));
  }

  dict.add_var(k1000_device_type, u32_spec("Device type", Access::ReadOnly, c.device_type));
  dict.add_var(k1001_error_register, {.name = "Error register", .type = DataType::Unsigned8,
                                      .access = Access::ReadOnly, .pdo_mappable = true});

  // 0x1003 (CiA 301 §7.5.2.4): sub-index 0 counts the errors; writing 0 clears.
  dict.add_array(k1003_pre_defined_error_field, "Pre-defined error field", c.error_history_length,
                 u32_spec("Standard error field", Access::ReadOnly),
                 EntrySpec{.name = "Number of errors", .type = DataType::Unsigned8, .access = Access::ReadWrite});
  dict.add_write_hook(k1003_pre_defined_error_field, 0, [&dict, n = c.error_history_length](WriteRequest& req) {
    if (req.value[0] != 0) return SdoAbort::InvalidValue;
    for (std::uint8_t s = 1; s <= n; ++s) (void)dict.set(k1003_pre_defined_error_field, s, std::uint32_t{0});
    return SdoAbort::None;
  });
  for (std::uint8_t s = 1; s <= c.error_history_length; ++s) {
    Entry& field = dict.at(k1003_pre_defined_error_field, s);
    const Entry& count = dict.at(k1003_pre_defined_error_field, 0);
    dict.add_read_hook(k1003_pre_defined_error_field, s, [&count, &field](ReadRequest&) {
      return field.sub_index() > count.bytes()[0] ? SdoAbort::NoData : SdoAbort::None;
    });
  }

  // 0x1005 (CiA 301 §7.5.2.5): bit 30 = this node generates SYNC; the CAN-ID
  // may not change while it does.
  dict.add_var(k1005_cob_id_sync, {.name = "COB-ID SYNC message", .type = DataType::Unsigned32,
                                   .default_value = kCobIdSync, .storable = true});
  dict.add_write_hook(k1005_cob_id_sync, 0, [](WriteRequest& req) {
    const std::uint32_t old_value = u32(req.entry.bytes());
    const std::uint32_t new_value = u32(req.value);
    if (!acceptable_cob_id(new_value & ~kCobIdSyncGenerate, true)) return SdoAbort::InvalidValue;
    if ((old_value & kCobIdSyncGenerate) != 0 && (new_value & kCobIdSyncGenerate) != 0 &&
        (old_value & 0x7FF) != (new_value & 0x7FF)) {
      return SdoAbort::InvalidValue;
    }
    return SdoAbort::None;
  });

  dict.add_var(k1008_manufacturer_device_name, string_spec("Manufacturer device name", c.device_name));
  dict.add_var(k1009_manufacturer_hardware_version, string_spec("Manufacturer hardware version", c.hardware_version));
  dict.add_var(k100A_manufacturer_software_version, string_spec("Manufacturer software version", c.software_version));
  if (c.life_guarding_objects) {
    dict.add_var(k100C_guard_time, {.name = "Guard time", .type = DataType::Unsigned16, .storable = true});
    dict.add_var(k100D_life_time_factor, {.name = "Life time factor", .type = DataType::Unsigned8, .storable = true});
  }

  // 0x1010 / 0x1011 (CiA 301 §7.5.2.13, .14): sub 1 all, 2 communication,
  // 3 application, 4 manufacturer defined parameters. A read gives bit 0 =
  // "saves / restores on command" (1), bit 1 "autonomously" (0); writing the
  // signature does it.
  const auto add_signature_array = [&dict](std::uint16_t index, const std::array<const char*, 5>& names,
                                           std::uint32_t signature,
                                           const std::function<SdoAbort(std::uint8_t)>& action) {
    const std::uint32_t on_command = action ? kStoresOnCommand : 0u;
    std::vector<EntrySpec> subs;
    for (std::size_t s = 1; s < names.size(); ++s) subs.push_back(u32_spec(names[s], Access::ReadWrite, on_command));
    dict.add_array(index, names[0], std::move(subs));
    for (std::uint8_t s = 1; s < names.size(); ++s) {
      dict.add_write_hook(index, s, [signature, action](WriteRequest& req) {
        req.store = false;
        if (u32(req.value) != signature || !action) return SdoAbort::CannotBeStored;
        return action(req.entry.sub_index());
      });
    }
  };
  add_signature_array(k1010_store_parameters,
                      {"Store parameters", "Save all parameters", "Save communication parameters",
                       "Save application parameters", "Save manufacturer defined parameters"},
                      kSignatureSave, c.store_parameters);
  add_signature_array(k1011_restore_default_parameters,
                      {"Restore default parameters", "Restore all default parameters",
                       "Restore communication default parameters", "Restore application default parameters",
                       "Restore manufacturer defined default parameters"},
                      kSignatureLoad, c.restore_defaults);

  // 0x1014 (CiA 301 §7.5.2.18): the CAN-ID may not change while EMCY is valid.
  dict.add_var(k1014_cob_id_emcy, {.name = "COB-ID EMCY", .type = DataType::Unsigned32,
                                   .default_value = cob_id(FunctionCode::SyncOrEmcy, c.node_id), .storable = true});
  dict.add_write_hook(k1014_cob_id_emcy, 0, check_pdo_cob_id);
  dict.add_var(k1015_inhibit_time_emcy, {.name = "Inhibit time EMCY", .type = DataType::Unsigned16, .storable = true});

  // 0x1016 (CiA 301 §7.5.2.20): node-ID in bits 23..16, time in ms in 15..0.
  dict.add_array(k1016_consumer_heartbeat_time, "Consumer heartbeat time", c.consumer_heartbeat_count,
                 {.name = "Consumer heartbeat time", .type = DataType::Unsigned32, .storable = true});
  dict.add_write_hook(k1016_consumer_heartbeat_time, [&dict, n = c.consumer_heartbeat_count](WriteRequest& req) {
    if (req.entry.sub_index() == 0) return SdoAbort::None;
    const std::uint32_t v = u32(req.value);
    const unsigned node = (v >> 16) & 0xFF;
    const unsigned time = v & 0xFFFF;
    if ((v & 0xFF00'0000) != 0) return SdoAbort::InvalidValue;
    if (time == 0 || node == 0) return SdoAbort::None;  // not used
    if (!is_valid_node_id(node)) return SdoAbort::InvalidValue;
    for (std::uint8_t s = 1; s <= n; ++s) {
      if (s == req.entry.sub_index()) continue;
      const std::uint32_t other = dict.get<std::uint32_t>(k1016_consumer_heartbeat_time, s);
      if (((other >> 16) & 0xFF) == node && (other & 0xFFFF) != 0) return SdoAbort::ParameterIncompatibility;
    }
    return SdoAbort::None;
  });

  dict.add_var(k1017_producer_heartbeat_time, {.name = "Producer heartbeat time", .type = DataType::Unsigned16,
                                               .default_value = c.producer_heartbeat_time_ms, .storable = true});

  dict.add_record(k1018_identity, "Identity object",
                  {{k1018_vendor_id, u32_spec("Vendor-ID", Access::ReadOnly, c.identity.vendor_id)},
                   {k1018_product_code, u32_spec("Product code", Access::ReadOnly, c.identity.product_code)},
                   {k1018_revision_number, u32_spec("Revision number", Access::ReadOnly, c.identity.revision_number)},
                   {k1018_serial_number, u32_spec("Serial number", Access::ReadOnly, c.identity.serial_number)}});

  // 0x1200 (CiA 301 §7.5.2.33): the default SDO server's COB-IDs are fixed.
  dict.add_record(k1200_sdo_server_parameter, "SDO server parameter",
                  {{k1200_cob_id_client_to_server,
                    u32_spec("COB-ID client to server", Access::ReadOnly, cob_id(FunctionCode::SdoRx, c.node_id))},
                   {k1200_cob_id_server_to_client,
                    u32_spec("COB-ID server to client", Access::ReadOnly, cob_id(FunctionCode::SdoTx, c.node_id))}});

  add_pdo_objects(dict, c, false);
  add_pdo_objects(dict, c, true);
}

}  // namespace canopen::od
