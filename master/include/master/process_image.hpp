#pragma once
// The master's image of the drives' transmit PDOs: its own object dictionary,
// in which one RPDO engine (canopen::Rpdo) per drive TPDO writes what the drive
// sends. Reading a position or a statusword is then a memory read, never an
// SDO round trip (the project issue "Homing master": positions from the TPDO
// image).
//
// The image mirrors the drives' default PDO map (emulator/cia402_device.hpp,
// CiA 402 pre-defined set, n = node-ID):
//
// | drive TPDO | COB-ID    | mapping                                    | master RPDO number   |
// |------------|-----------|--------------------------------------------|----------------------|
// | TPDO1      | 0x180 + n | 0x6041 statusword, 0x6061 mode display     | 4 (slot) + 1         |
// | TPDO2      | 0x280 + n | 0x6041 statusword, 0x6064 position actual  | 4 (slot) + 2         |
// | TPDO3      | 0x380 + n | 0x6041 statusword, 0x60FD digital inputs   | 4 (slot) + 3         |
// | TPDO4      | 0x480 + n | 0x6041 statusword, 0x606C velocity actual  | 4 (slot) + 4         |
//
// where slot is the node's position in the configured node list (0-based). The
// values land in the master's OD at 0x5000 + n (a RECORD, sub-indices below),
// so the RPDO engines need no knowledge of CiA 402.
//
// Deadline monitoring: each RPDO's event timer (0x14xx:05) is the drive's TPDO
// event timer times ImageOptions::lost_factor (default 100 ms x 3); when it
// has passed for every TPDO of a node (one TPDO overdue is a lost frame, each
// carries the statusword), the node is "lost" (NodeLostEvent) until the next one.
//
// Single-threaded like every engine: all calls on the executor's thread. The
// image is a set of canopen::Service engines; add them to a ServiceDriver with
// add_to().

#include <spdlog/logger.h>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "canopen/od.hpp"
#include "canopen/rpdo.hpp"
#include "canopen/service_driver.hpp"
#include "canopen/time.hpp"
#include "cia402/drive_state.hpp"

namespace master {

/// Whether a drive's statusword shows a referenced position: bit 15, the
/// project drive's manufacturer-specific "position referenced"
/// (cia402::Statusword::PositionReferenced, emulator/cia402_device.hpp), in any
/// mode; or, for a drive without it, mode display 6 and bits 13,12 = 0,1 (CiA
/// 402 shows bits 12/13 as homing bits only in mode 6; the drive keeps them
/// after success until the next start, docs/HOMING.md "Homing status bits").
constexpr bool statusword_homed(std::uint16_t statusword, std::int8_t mode_display) {
  if (cia402::has(statusword, cia402::Statusword::PositionReferenced))
    return true;
  return mode_display == 6 && cia402::has(statusword, cia402::Statusword::HomingAttained) &&
         !cia402::has(statusword, cia402::Statusword::HomingError);
}

/// The master OD's image of node n: RECORD at kImageBase + n.
inline constexpr std::uint16_t kImageBase = 0x5000;
inline constexpr std::uint8_t kImageStatusword = 1;      ///< U16, from 0x6041
inline constexpr std::uint8_t kImageModeDisplay = 2;     ///< I8, from 0x6061
inline constexpr std::uint8_t kImagePositionActual = 3;  ///< I32, from 0x6064
inline constexpr std::uint8_t kImageDigitalInputs = 4;   ///< U32, from 0x60FD
inline constexpr std::uint8_t kImageVelocityActual = 5;  ///< I32, from 0x606C

/// The drive TPDOs the image receives (1..4).
inline constexpr std::uint8_t kImageTpdoCount = 4;

/// The drive's TPDO k (1..4) as the image expects it: COB-ID (valid, 11-bit) and
/// its two mapping entries (0x1A00 + k - 1, sub-indices 1 and 2).
struct DriveTpdoLayout {
  std::uint32_t cob_id = 0;
  std::array<std::uint32_t, 2> mapping{};
};
DriveTpdoLayout expected_drive_tpdo(std::uint8_t tpdo, std::uint8_t node);

struct ImageOptions {
  /// The drives' TPDO event timer (0x18xx:05), ms; 0 = no deadline monitoring.
  std::uint16_t drive_event_timer_ms = 100;
  /// A node is lost when no PDO came within event timer x this factor.
  std::uint16_t lost_factor = 3;
};

/// What the image holds for one drive.
struct DriveImage {
  std::uint8_t node = 0;
  std::uint16_t statusword = 0;
  std::int8_t mode_display = 0;
  std::int32_t position_actual = 0;
  std::uint32_t digital_inputs = 0;
  std::int32_t velocity_actual = 0;
  /// Per drive TPDO 1..4 ([0..3]): PDOs received, and when the last one came.
  std::array<std::uint64_t, kImageTpdoCount> received{};
  std::array<std::optional<canopen::TimePoint>, kImageTpdoCount> last_received{};
  bool lost = false;  ///< every monitored TPDO passed its deadline and none came since

  bool has_statusword() const { return received[0] + received[1] + received[2] + received[3] > 0; }
  bool has_mode() const { return received[0] > 0; }
  bool has_position() const { return received[1] > 0; }
  /// When any TPDO of this drive last came.
  std::optional<canopen::TimePoint> last_update() const;
};

/// A TPDO of `node` was written into the image.
struct ImageUpdate {
  std::uint8_t node = 0;
  std::uint8_t tpdo = 0;  ///< drive TPDO 1..4
  canopen::TimePoint time{};
};

/// A monitored TPDO of `node` missed its deadline (lost = true), or came again (false).
struct NodeLostEvent {
  std::uint8_t node = 0;
  std::uint8_t tpdo = 0;
  bool lost = true;
  canopen::TimePoint time{};
};

class ProcessImage {
 public:
  using UpdateHandler = std::function<void(const ImageUpdate&)>;
  using LostHandler = std::function<void(const NodeLostEvent&)>;

  /// An image of `nodes` (1..127 each, no duplicates; at most 128 nodes).
  /// Throws std::invalid_argument otherwise. The RPDOs start inactive: call
  /// set_active(true, now) (the master is always "operational" for its RPDOs).
  ProcessImage(std::span<const std::uint8_t> nodes, ImageOptions options,
               std::shared_ptr<spdlog::logger> logger);
  ~ProcessImage();
  ProcessImage(const ProcessImage&) = delete;
  ProcessImage& operator=(const ProcessImage&) = delete;

  /// Adds every RPDO engine to `driver` (remove_from() before the image dies
  /// if the driver outlives it).
  void add_to(canopen::ServiceDriver& driver);
  void remove_from(canopen::ServiceDriver& driver);

  /// Starts or stops receiving. Starting forgets what was received and the
  /// lost state (monitoring restarts with each TPDO's next reception).
  void set_active(bool active, canopen::TimePoint now);

  /// Several handlers may be added; they run in the order added.
  void on_update(UpdateHandler handler) { update_handlers_.push_back(std::move(handler)); }
  void on_lost(LostHandler handler) { lost_handlers_.push_back(std::move(handler)); }

  /// The image of `node`, or nullptr if it is not in the image.
  const DriveImage* drive(std::uint8_t node) const;
  std::span<const std::uint8_t> nodes() const { return nodes_; }
  const ImageOptions& options() const { return options_; }
  /// The deadline after which a node counts as lost (event timer x factor).
  canopen::Duration lost_after() const;

  /// The master's OD (for tests and diagnostics).
  const canopen::ObjectDictionary& dictionary() const { return od_; }

 private:
  struct Slot;
  void received(std::size_t slot, std::uint8_t tpdo, canopen::TimePoint time);
  void fault(std::size_t slot, std::uint8_t tpdo, const canopen::RpdoFaultEvent& event);

  std::vector<std::uint8_t> nodes_;
  ImageOptions options_;
  std::shared_ptr<spdlog::logger> logger_;
  canopen::ObjectDictionary od_;
  std::vector<DriveImage> drives_;
  std::vector<std::unique_ptr<canopen::Rpdo>> rpdos_;  // [slot * 4 + tpdo - 1]
  std::vector<std::array<bool, kImageTpdoCount>> timed_out_;
  std::vector<UpdateHandler> update_handlers_;
  std::vector<LostHandler> lost_handlers_;
};

}  // namespace master
