#pragma once
// PLCopen AXIS_REF for one CiA 402 drive of a master::Master: the axis state
// diagram (types.hpp AxisState), which block controls the axis, and the small
// asynchronous helpers (SDO transfers, drive_to, drive homing) the blocks poll
// from their update().
//
// Threading: like the Master, everything runs on the executor's thread. The
// application calls each block's update() cyclically (a PLC task cycle; in
// tests, every few ms of virtual time); no block owns a thread or a timer.
// Master callbacks only set results that the next update() reads.
//
// The Axis must outlive its blocks; the Master must outlive the Axis.

#include <spdlog/logger.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "master/master.hpp"
#include "master/plcopen/types.hpp"

namespace master::plcopen {

class Block;

/// The result of one asynchronous master operation, filled in by its callback.
struct AsyncResult {
  bool finished = false;
  Failure failure;
  std::vector<std::uint8_t> data;  ///< an SDO upload's value
  AxisHomeReport home;             ///< a drive homing's report

  bool ok() const { return finished && !failure; }
};
using AsyncHandle = std::shared_ptr<AsyncResult>;

/// The position set the homing sequence will apply at FinishHoming: the
/// position `recorded` (0x6064 units of the drive's present coordinate) is to
/// read `set_position`.
struct PendingReference {
  std::int32_t recorded = 0;
  std::int32_t set_position = 0;
};

class Axis {
 public:
  /// `node` must be an axis of master's configuration (else std::invalid_argument).
  Axis(Master& master, std::uint8_t node, std::shared_ptr<spdlog::logger> logger);

  std::uint8_t node() const { return node_; }
  Master& master() { return master_; }
  const cia402::AxisSettings& settings() const { return *settings_; }
  const DriveImage* image() const { return master_.image().drive(node_); }
  canopen::TimePoint now() const;
  const std::shared_ptr<spdlog::logger>& logger() const { return logger_; }

  AxisState state() const { return state_; }
  /// The block that controls the axis (Active), or nullptr.
  const Block* owner() const { return owner_; }

  // ---- for the blocks -----------------------------------------------------
  /// `block` takes the axis: the previous owner (another block) is aborted
  /// (its CommandAborted is set).
  void take(Block& block);
  /// `block` gives the axis up (no-op if it is not the owner).
  void release(const Block& block);
  void set_state(AxisState state);
  /// An error of the controlling block: ErrorStop, the axis stopped (target
  /// velocity 0 in profile velocity, halt in homing).
  void error_stop(const Block& block, ErrorId id, const std::string& text);

  AsyncHandle write_u8(std::uint16_t index, std::uint8_t sub, std::uint8_t v);
  AsyncHandle write_i8(std::uint16_t index, std::uint8_t sub, std::int8_t v);
  AsyncHandle write_u16(std::uint16_t index, std::uint8_t sub, std::uint16_t v);
  AsyncHandle write_i16(std::uint16_t index, std::uint8_t sub, std::int16_t v);
  AsyncHandle write_u32(std::uint16_t index, std::uint8_t sub, std::uint32_t v);
  AsyncHandle write_i32(std::uint16_t index, std::uint8_t sub, std::int32_t v);
  AsyncHandle read(std::uint16_t index, std::uint8_t sub);
  AsyncHandle drive_to(cia402::DriveState target);
  AsyncHandle home(const HomeRequest& request);
  /// Stops the axis by the master: target velocity 0 (profile velocity) and
  /// halt (drive homing). Fire and forget.
  void stop_motion();

  /// The homing sequence's position set (the last step's; FinishHoming applies it).
  std::optional<PendingReference> pending_reference;
  /// Set by a switch step that armed touch probe 2 on the index when it saw
  /// its edge: the latched edge and the direction it was crossed in; a
  /// StepRefPulse that follows homes on the first index beyond it.
  std::optional<std::int32_t> armed_edge;
  int armed_direction = 0;
  /// Whether the drive holds a reference set by a completed homing (this
  /// library's, or found in the drive's statusword by HomeAbsolute).
  bool referenced = false;

 private:
  AsyncHandle write(std::uint16_t index, std::uint8_t sub, std::vector<std::uint8_t> bytes);

  Master& master_;
  std::uint8_t node_;
  const cia402::AxisSettings* settings_;
  std::shared_ptr<spdlog::logger> logger_;
  AxisState state_ = AxisState::Disabled;
  Block* owner_ = nullptr;
};

/// Decodes a little-endian SDO upload of `result` (0 when short).
std::int64_t decode_signed(const AsyncResult& result);
std::uint64_t decode_unsigned(const AsyncResult& result);

/// The PLCopen error ID for a master failure.
ErrorId error_id_of(const Failure& failure);

}  // namespace master::plcopen
