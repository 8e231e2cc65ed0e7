#pragma once
// A receive PDO (CiA 301 §7.2.2, objects 0x1400 + p - 1 and 0x1600 + p - 1),
// a passive engine (canopen/service.hpp) bound to its two records in any
// ObjectDictionary: a slave's RPDO, or a master's RPDO that receives a
// drive's TPDO (the master maps the drive's values into its own OD).
//
// | COB-ID (0x14xx:01)  | DLC                | bytes 0..n-1                                   |
// |---------------------|--------------------|------------------------------------------------|
// | 0x200 + 0x100 k + node (default) | n = mapped length | the mapped objects in mapping order,
// each LE |
//
// Contract:
//  - The engine reads its records at construction and again whenever one of
//    their entries changes (an SDO write, an RPDO, a local write, a reset
//    restoring defaults): it never holds a parameter the OD does not show.
//  - It receives only while active (NMT Operational: set_active), valid (COB-ID
//    bit 31 = 0), with a usable 11-bit CAN-ID and a mapping that resolves
//    (PdoMap); other frames and remote frames are ignored.
//  - Length (CiA 301 §7.2.2 and the EMCY codes 0x8210 / 0x8220): fewer bytes
//    than mapped → the PDO is not processed and RpdoFault::LengthError (EMCY
//    0x8210) becomes active; more bytes → the first `length()` bytes are
//    processed and RpdoFault::LengthExceeded (EMCY 0x8220) becomes active; the
//    right length clears either. Each fault is reported when it appears and when it clears.
//  - Types 254/255: the data is written at once. Types 0..240: the data of the
//    last RPDO received is written at the next SYNC (on_sync); an RPDO received
//    after a SYNC waits for the following one.
//  - Synchronous window length (CiA 301 object 0x1007, µs; 0 = no window):
//    a synchronous RPDO received more than the window after the last SYNC is
//    discarded (counted as outside_window) until the next SYNC opens a new
//    window; before the first SYNC every RPDO is taken.
//  - Writes go through ObjectDictionary::write(entry, bytes, Via::Pdo) in
//    mapping order, so the entries' write hooks run (a controlword acts at
//    once). A write a hook refuses is logged and counted; the others proceed.
//    Dummy entries (0x0001..0x001B) skip their bytes.
//  - Deadline monitoring (event timer 0x14xx:05, ms; 0 = off): armed by each
//    RPDO received; when it passes with no new RPDO, RpdoFault::Timeout
//    (EMCY 0x8250) becomes active, exactly at last reception + event timer; the
//    next RPDO clears it. Monitoring starts with the first RPDO after activation.
//  - Installs the mapping-procedure checks on 0x16xx (pdo_common.hpp).

#include <spdlog/logger.h>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>

#include "canopen/emcy.hpp"
#include "canopen/od.hpp"
#include "canopen/pdo_common.hpp"
#include "canopen/service.hpp"
#include "canopen/sync.hpp"

namespace canopen {

/// RPDO error conditions and the EMCY code CiA 301 gives each.
enum class RpdoFault : std::uint8_t {
  LengthError,     ///< fewer bytes than mapped: not processed (EMCY 0x8210)
  LengthExceeded,  ///< more bytes than mapped: processed (EMCY 0x8220)
  Timeout,         ///< no RPDO within the event timer (EMCY 0x8250)
};

constexpr EmcyCode emcy_code_of(RpdoFault fault) noexcept {
  switch (fault) {
    case RpdoFault::LengthError:
      return EmcyCode::RpdoLengthError;
    case RpdoFault::LengthExceeded:
      return EmcyCode::RpdoLengthExceeded;
    case RpdoFault::Timeout:
      return EmcyCode::RpdoTimeout;
  }
  return EmcyCode::ProtocolError;
}

/// A fault that appeared (active) or went away.
struct RpdoFaultEvent {
  std::uint16_t pdo = 0;  ///< PDO number, 1..512
  RpdoFault fault = RpdoFault::LengthError;
  bool active = true;
  std::uint8_t received_length = 0;  ///< DLC of the frame that caused / cleared it (0 for Timeout)
  std::uint8_t mapped_length = 0;
  TimePoint time{};
};

class Rpdo final : public Service {
 public:
  using FaultHandler = std::function<void(const RpdoFaultEvent& event)>;
  /// Called after the mapped entries were written (at once, or at the SYNC).
  using ReceiveHandler = std::function<void(const Rpdo& rpdo, TimePoint time)>;

  /// RPDO `number` (1..512) on records 0x1400 + number - 1 and 0x1600 + number - 1
  /// of `dict`, which must outlive the engine. Throws std::invalid_argument for a
  /// number outside 1..512 and std::out_of_range if the OD lacks 0x14xx:01 or 0x16xx:00.
  Rpdo(ObjectDictionary& dict, std::uint16_t number, std::shared_ptr<spdlog::logger> logger);
  ~Rpdo() override;
  Rpdo(const Rpdo&) = delete;
  Rpdo& operator=(const Rpdo&) = delete;

  void on_fault(FaultHandler handler) { on_fault_ = std::move(handler); }
  void on_receive(ReceiveHandler handler) { on_receive_ = std::move(handler); }

  /// NMT Operational or not. Deactivation drops data waiting for a SYNC and
  /// stops deadline monitoring (an active Timeout is cleared).
  void set_active(bool active, TimePoint now);
  /// A SYNC was received (or produced by this device): synchronous RPDOs write
  /// the data they hold.
  void on_sync(const SyncEvent& sync);
  /// 0x1007 synchronous window length, µs (0: none). Every UNSIGNED32 is valid.
  ParamStatus set_sync_window_length(std::uint32_t us);
  std::uint32_t sync_window_length() const noexcept { return sync_window_us_; }

  void on_frame(const Frame& frame, TimePoint now, FrameSink& out) override;
  void on_time(TimePoint now, FrameSink& out) override;
  std::optional<TimePoint> next_deadline() const override;

  std::uint16_t number() const noexcept { return number_; }
  std::uint16_t communication_index() const noexcept { return communication_index_; }
  std::uint16_t mapping_index() const noexcept { return mapping_index_; }
  const PdoCommunication& communication() const noexcept { return comm_; }
  const PdoMap& map() const noexcept { return map_; }
  std::size_t length() const noexcept { return map_.length(); }  ///< mapped bytes
  /// Active, valid, usable CAN-ID, a permitted type and a mapping that resolves.
  bool operating() const noexcept;
  bool active() const noexcept { return active_; }
  bool fault_active(RpdoFault fault) const noexcept;

  struct Counters {
    std::uint64_t received = 0;  ///< frames on the COB-ID while operating
    std::uint64_t applied = 0;   ///< PDOs written to the OD
    std::uint64_t length_errors = 0;
    std::uint64_t write_aborts = 0;  ///< entry writes a hook refused
    std::uint64_t timeouts = 0;
    std::uint64_t outside_window = 0;  ///< synchronous RPDOs discarded after the 0x1007 window
  };
  const Counters& counters() const noexcept { return counters_; }

 private:
  void reload();
  void apply(std::span<const std::uint8_t> data, TimePoint now);
  void set_fault(RpdoFault fault, bool active, std::uint8_t received, TimePoint now);

  ObjectDictionary& dict_;
  std::uint16_t number_;
  std::uint16_t communication_index_;
  std::uint16_t mapping_index_;
  PdoCommunication comm_;
  PdoMap map_;
  bool map_ok_ = false;
  bool active_ = false;
  std::uint32_t revision_ = 0;  // bumped by reload(): a write hook may remap mid-apply
  std::optional<std::array<std::uint8_t, kPdoMaxLength>> pending_;  // waits for SYNC
  std::optional<TimePoint> deadline_;                               // deadline monitoring
  std::optional<TimePoint> last_received_;
  std::optional<TimePoint> last_sync_;  // opens the 0x1007 window
  std::uint32_t sync_window_us_ = 0;
  TimePoint now_{};  // the latest time given: parameter changes between calls take effect from it
  std::array<bool, 3> faults_{};
  Counters counters_;
  FaultHandler on_fault_;
  ReceiveHandler on_receive_;
  OdSubscriptions subscriptions_;
  std::shared_ptr<spdlog::logger> logger_;
};

}  // namespace canopen
