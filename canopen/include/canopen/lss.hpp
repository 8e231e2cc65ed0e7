#pragma once
// Layer setting services (CiA 305): the wire format shared by the LSS slave
// (lss_slave.hpp) and the LSS master (lss_master.hpp).
//
// Every LSS frame is a classic data frame of 8 bytes; byte 0 is the command
// specifier (cs), unused bytes are reserved and sent as 0:
//
// | direction        | COB-ID | byte 0 | bytes 1..7                                |
// |------------------|--------|--------|-------------------------------------------|
// | master -> slaves | 0x7E5  | cs     | per service (below)                       |
// | slave -> master  | 0x7E4  | cs     | per service (below)                       |
//
// | service (cs)                        | request bytes 1..7                 | answer (cs: bytes)|
// |-------------------------------------|------------------------------------|-------------------|
// | switch state global (0x04)          | 1: mode, 0 waiting 1 configuration | none              |
// | switch state selective (0x40..0x43) | 1..4: vendor, product, rev, serial | 0x44 (all match)  |
// | configure node-ID (0x11)            | 1: node-ID 1..127 or 0xFF          | 0x11: error, spec.|
// | configure bit timing (0x13)         | 1: table selector, 2: table index  | 0x13: error, spec.|
// | activate bit timing (0x15)          | 1..2: switch delay, ms             | none              |
// | store configuration (0x17)          | -                                  | 0x17: error, spec.|
// | inquire identity (0x5A..0x5D)       | -                                  | same cs: 1..4     |
// | inquire node-ID (0x5E)              | -                                  | 0x5E: 1 node-ID   |
// | identify remote slave (0x46..0x4B)  | 1..4: vendor, product, revision    | 0x4F (in range)   |
// |                                     | low / high, serial low / high      |                   |
// | identify non-configured (0x4C)      | -                                  | 0x50 (ID is 0xFF) |
// | fastscan (0x51)                     | 1..4 IDNumber, 5 BitChecked,       | 0x4F (match)      |
// |                                     | 6 LSSSub, 7 LSSNext                |                   |
//
// Multi-byte values are little-endian, as everywhere in CANopen.

#include <cstdint>
#include <optional>
#include <string_view>

#include "canopen/frame.hpp"

namespace canopen {

inline constexpr std::uint32_t kCobIdLssMasterToSlave = 0x7E5;  ///< CiA 305: LSS master requests
inline constexpr std::uint32_t kCobIdLssSlaveToMaster = 0x7E4;  ///< CiA 305: LSS slave responses
inline constexpr std::uint8_t kLssFrameLength = 8;
/// The node-ID of a device that has none (CiA 305): it stays in NMT
/// initialising and is silent, except for LSS, until it is configured.
inline constexpr std::uint8_t kLssUnconfiguredNodeId = 0xFF;
/// Fastscan BitChecked 0x80: restart the scan; every non-configured slave answers.
inline constexpr std::uint8_t kLssFastscanConfirm = 0x80;

/// The LSS state of a slave (CiA 305). In both it is also in some NMT state.
enum class LssState : std::uint8_t {
  Waiting = 0x00,        ///< only switch state and identification services
  Configuration = 0x01,  ///< configuration and inquiry services too
};

/// Command specifiers (CiA 305, table "LSS command specifiers").
enum class LssCs : std::uint8_t {
  SwitchStateGlobal = 0x04,
  ConfigureNodeId = 0x11,
  ConfigureBitTiming = 0x13,
  ActivateBitTiming = 0x15,
  StoreConfiguration = 0x17,
  SwitchStateSelectiveVendorId = 0x40,
  SwitchStateSelectiveProductCode = 0x41,
  SwitchStateSelectiveRevisionNumber = 0x42,
  SwitchStateSelectiveSerialNumber = 0x43,
  SwitchStateSelectiveResponse = 0x44,
  IdentifyRemoteSlaveVendorId = 0x46,
  IdentifyRemoteSlaveProductCode = 0x47,
  IdentifyRemoteSlaveRevisionLow = 0x48,
  IdentifyRemoteSlaveRevisionHigh = 0x49,
  IdentifyRemoteSlaveSerialLow = 0x4A,
  IdentifyRemoteSlaveSerialHigh = 0x4B,
  IdentifyNonConfiguredRemoteSlave = 0x4C,
  IdentifySlave = 0x4F,
  IdentifyNonConfiguredSlave = 0x50,
  Fastscan = 0x51,
  InquireVendorId = 0x5A,
  InquireProductCode = 0x5B,
  InquireRevisionNumber = 0x5C,
  InquireSerialNumber = 0x5D,
  InquireNodeId = 0x5E,
};

/// The LSS address: the identity object 0x1018 subs 1..4 (od::k1018_vendor_id ...).
/// The order of the parts is the fastscan's LSSSub numbering (0..3).
struct LssAddress {
  std::uint32_t vendor_id = 0;        ///< 0x1018:01
  std::uint32_t product_code = 0;     ///< 0x1018:02
  std::uint32_t revision_number = 0;  ///< 0x1018:03
  std::uint32_t serial_number = 0;    ///< 0x1018:04

  /// Part `sub` (0 vendor-ID, 1 product code, 2 revision number, 3 serial number).
  constexpr std::uint32_t part(std::uint8_t sub) const {
    switch (sub) {
      case 0:
        return vendor_id;
      case 1:
        return product_code;
      case 2:
        return revision_number;
      default:
        return serial_number;
    }
  }
  constexpr void set_part(std::uint8_t sub, std::uint32_t value) {
    switch (sub) {
      case 0:
        vendor_id = value;
        return;
      case 1:
        product_code = value;
        return;
      case 2:
        revision_number = value;
        return;
      default:
        serial_number = value;
        return;
    }
  }
  friend constexpr bool operator==(const LssAddress&, const LssAddress&) = default;
};

/// Fastscan LSSSub / LSSNext values: 0..3 name an LssAddress part.
inline constexpr std::uint8_t kLssAddressParts = 4;

/// What identify remote slave selects: vendor and product exactly, revision
/// and serial number in [low, high] (CiA 305).
struct LssAddressRange {
  std::uint32_t vendor_id = 0;
  std::uint32_t product_code = 0;
  std::uint32_t revision_low = 0;
  std::uint32_t revision_high = 0;
  std::uint32_t serial_low = 0;
  std::uint32_t serial_high = 0;

  constexpr bool contains(const LssAddress& a) const {
    return a.vendor_id == vendor_id && a.product_code == product_code &&
           a.revision_number >= revision_low && a.revision_number <= revision_high &&
           a.serial_number >= serial_low && a.serial_number <= serial_high;
  }
};

/// Table selector 0: the CiA standard bit timing table (CiA 305).
inline constexpr std::uint8_t kLssStandardBitTimingTable = 0x00;

/// Table indices of the CiA standard bit timing table (CiA 305, table 3).
enum class LssBitTiming : std::uint8_t {
  Kbit1000 = 0,
  Kbit800 = 1,
  Kbit500 = 2,
  Kbit250 = 3,
  Kbit125 = 4,
  // 5 is reserved
  Kbit50 = 6,
  Kbit20 = 7,
  Kbit10 = 8,
  Automatic = 9,  ///< automatic bit rate detection
};

/// The bit rate in bit/s of a standard table index; nullopt for automatic
/// detection (9), the reserved index 5 and anything above 9.
constexpr std::optional<std::uint32_t> lss_bit_rate(std::uint8_t table_index) {
  switch (table_index) {
    case 0:
      return 1'000'000;
    case 1:
      return 800'000;
    case 2:
      return 500'000;
    case 3:
      return 250'000;
    case 4:
      return 125'000;
    case 6:
      return 50'000;
    case 7:
      return 20'000;
    case 8:
      return 10'000;
    default:
      return std::nullopt;
  }
}

/// Error codes of configure node-ID (CiA 305).
enum class LssConfigureNodeIdError : std::uint8_t {
  Ok = 0x00,
  NodeIdOutOfRange = 0x01,
  Specific = 0xFF,  ///< byte 2 holds the implementation-specific error
};
/// Error codes of configure bit timing (CiA 305).
enum class LssConfigureBitTimingError : std::uint8_t {
  Ok = 0x00,
  NotSupported = 0x01,
  Specific = 0xFF,
};
/// Error codes of store configuration (CiA 305).
enum class LssStoreError : std::uint8_t {
  Ok = 0x00,
  NotSupported = 0x01,
  StorageMediaAccessError = 0x02,
  Specific = 0xFF,
};

/// An LSS frame: `cs` then `bytes` at byte 1.., the rest 0, always 8 bytes.
Frame make_lss_frame(std::uint32_t cob_id, LssCs cs,
                     std::initializer_list<std::uint8_t> bytes = {});
/// An LSS frame carrying a 32-bit value at bytes 1..4.
Frame make_lss_frame_u32(std::uint32_t cob_id, LssCs cs, std::uint32_t value);
/// Whether `frame` is an 8-byte classic data frame on `cob_id`.
bool is_lss_frame(const Frame& frame, std::uint32_t cob_id);
/// Bytes 1..4 of an LSS frame.
std::uint32_t lss_u32(const Frame& frame);

std::string_view to_string(LssState state);

}  // namespace canopen
