#pragma once
// The CiA 301 communication profile area (0x1000..0x1FFF) of a slave node:
// the entries with their CiA 301 types, access, defaults and value checks.
//
// This creates the entries only. The services that act on them (NMT,
// heartbeat, EMCY, SYNC, PDO) subscribe to them or add hooks of their own; the
// checks installed here run first. Each constant carries its index in its name,
// so a search for "1017" finds it.

#include <cstdint>
#include <functional>
#include <string>

#include "canopen/frame.hpp"
#include "canopen/od.hpp"

namespace canopen::od {

// Object indices (CiA 301 §7.5.2).
inline constexpr std::uint16_t k1000_device_type = 0x1000;
inline constexpr std::uint16_t k1001_error_register = 0x1001;
inline constexpr std::uint16_t k1003_pre_defined_error_field = 0x1003;
inline constexpr std::uint16_t k1005_cob_id_sync = 0x1005;
inline constexpr std::uint16_t k1008_manufacturer_device_name = 0x1008;
inline constexpr std::uint16_t k1009_manufacturer_hardware_version = 0x1009;
inline constexpr std::uint16_t k100A_manufacturer_software_version = 0x100A;
inline constexpr std::uint16_t k100C_guard_time = 0x100C;        ///< UNSIGNED16, ms (CiA 301 §7.5.2.10)
inline constexpr std::uint16_t k100D_life_time_factor = 0x100D;  ///< UNSIGNED8 (CiA 301 §7.5.2.11)
inline constexpr std::uint16_t k1010_store_parameters = 0x1010;
inline constexpr std::uint16_t k1011_restore_default_parameters = 0x1011;
inline constexpr std::uint16_t k1014_cob_id_emcy = 0x1014;
inline constexpr std::uint16_t k1015_inhibit_time_emcy = 0x1015;
inline constexpr std::uint16_t k1016_consumer_heartbeat_time = 0x1016;
inline constexpr std::uint16_t k1017_producer_heartbeat_time = 0x1017;
inline constexpr std::uint16_t k1018_identity = 0x1018;
inline constexpr std::uint16_t k1200_sdo_server_parameter = 0x1200;
inline constexpr std::uint16_t k1400_rpdo_communication = 0x1400;  ///< + n for RPDO n+1
inline constexpr std::uint16_t k1600_rpdo_mapping = 0x1600;
inline constexpr std::uint16_t k1800_tpdo_communication = 0x1800;
inline constexpr std::uint16_t k1A00_tpdo_mapping = 0x1A00;

// Sub-indices of the records.
inline constexpr std::uint8_t k1018_vendor_id = 1, k1018_product_code = 2, k1018_revision_number = 3,
                              k1018_serial_number = 4;
inline constexpr std::uint8_t k1200_cob_id_client_to_server = 1, k1200_cob_id_server_to_client = 2;
inline constexpr std::uint8_t kPdoCobId = 1, kPdoTransmissionType = 2, kPdoInhibitTime = 3, kPdoEventTimer = 5,
                              kPdoSyncStartValue = 6;

// COB-ID bits (CiA 301 §7.5.2.5, .18, .35, .37).
inline constexpr std::uint32_t kCobIdInvalid = 0x8000'0000;   ///< bit 31: PDO/EMCY does not exist / is not valid
inline constexpr std::uint32_t kCobIdNoRtr = 0x4000'0000;     ///< bit 30 of a TPDO: no RTR allowed
inline constexpr std::uint32_t kCobIdSyncGenerate = 0x4000'0000;  ///< bit 30 of 0x1005: this node produces SYNC
inline constexpr std::uint32_t kCobIdExtended = 0x2000'0000;  ///< bit 29: 29-bit CAN-ID (not supported here)

/// The signatures written to 0x1010 and 0x1011 (CiA 301 §7.5.2.13, .14): "save" and "load", little-endian.
inline constexpr std::uint32_t kSignatureSave = 0x6576'6173;
inline constexpr std::uint32_t kSignatureLoad = 0x6461'6F6C;

/// Restricted CAN-IDs (CiA 301 §7.3.5, table 74) that no configurable COB-ID may use.
constexpr bool is_restricted_can_id(std::uint32_t id) noexcept {
  return id == 0x000 || (id >= 0x001 && id <= 0x07F) || (id >= 0x101 && id <= 0x180) ||
         (id >= 0x581 && id <= 0x5FF) || (id >= 0x601 && id <= 0x67F) || (id >= 0x6E0 && id <= 0x6FF) ||
         (id >= 0x701 && id <= 0x77F) || (id >= 0x780 && id <= 0x7FF);
}

struct Identity {
  std::uint32_t vendor_id = 0;
  std::uint32_t product_code = 0;
  std::uint32_t revision_number = 0;
  std::uint32_t serial_number = 0;
};

/// What the communication objects of one slave are made from.
struct CommunicationConfig {
  std::uint8_t node_id = 1;          ///< 1..127
  std::uint32_t device_type = 0;     ///< 0x1000 (a CiA 402 servo drive: 0x00020192)
  std::string device_name;           ///< 0x1008
  std::string hardware_version;      ///< 0x1009
  std::string software_version;      ///< 0x100A
  Identity identity;                 ///< 0x1018
  std::uint8_t error_history_length = 8;      ///< 0x1003 sub-indices 1..n (1..254)
  std::uint8_t consumer_heartbeat_count = 4;  ///< 0x1016 sub-indices 1..n (1..127)
  std::uint16_t producer_heartbeat_time_ms = 0;  ///< 0x1017 default
  /// Add 0x100C guard time and 0x100D life time factor (both 0: no life
  /// guarding until a master writes them): the node guarding a master may
  /// use instead of heartbeat (LocalNode wires them, life_guarding.hpp).
  bool life_guarding_objects = false;
  std::uint8_t rpdo_count = 4;       ///< 0x1400.. / 0x1600.. (0..4; the pre-defined connection set has 4)
  std::uint8_t tpdo_count = 4;       ///< 0x1800.. / 0x1A00..
  /// Bit n set: PDO n+1 starts valid (COB-ID bit 31 clear) at its pre-defined COB-ID.
  std::uint8_t valid_rpdos = 0x0F;
  std::uint8_t valid_tpdos = 0x0F;
  std::uint8_t max_mapped_objects = 8;  ///< sub-indices 1..n of the mapping records (1..64)
  /// 0x1010 / 0x1011 sub-indices 1 all, 2 communication, 3 application,
  /// 4 manufacturer defined parameters (StoreScope in parameter_store.hpp):
  /// called with the sub-index when the signature is written; unset means the
  /// device does not store (each sub-index reads 0, a write aborts 0x08000020).
  std::function<SdoAbort(std::uint8_t sub)> store_parameters;
  std::function<SdoAbort(std::uint8_t sub)> restore_defaults;
};

/// Adds 0x1000, 0x1001, 0x1003, 0x1005, 0x1008, 0x1009, 0x100A, (0x100C, 0x100D), 0x1010, 0x1011,
/// 0x1014, 0x1015, 0x1016, 0x1017, 0x1018, 0x1200, 0x1400.. 0x1600.., 0x1800..,
/// 0x1A00.. with CiA 301 types, access, defaults (the pre-defined connection set
/// of §7.3.5 for `node_id`) and these checks, each aborting as CiA 301 says:
///  - 0x1003:00 write 0 clears the history; any other value: 0x06090030.
///  - 0x1005, 0x1014, 0x14xx:01, 0x18xx:01: 29-bit CAN-ID, a restricted CAN-ID,
///    or a change of the CAN-ID while the object is valid / generating: 0x06090030.
///  - 0x1010, 0x1011 (sub-indices 1..4): a wrong signature: 0x08000020.
///  - 0x1016: reserved bits set or invalid node-ID: 0x06090030; two entries
///    monitoring the same node: 0x06040043.
///  - 0x14xx:02 / 0x18xx:02 reserved transmission types: 0x06090030;
///    0x18xx:03 inhibit time and 0x18xx:06 SYNC start value while valid: 0x06090030.
/// Throws std::invalid_argument for a bad config (node-ID, counts).
void add_communication_objects(ObjectDictionary& dict, const CommunicationConfig& config);

/// Records an error code in 0x1003: the newest at sub-index 1, older ones moved
/// up, sub-index 0 counting up to the history length (CiA 301 §7.5.2.4).
void push_error_history(ObjectDictionary& dict, std::uint32_t error);

}  // namespace canopen::od
