#pragma once
// PLCopen Part 1 administrative blocks, as far as homing needs them:
// MC_Power (Disabled <-> Standstill), MC_Reset (ErrorStop -> Standstill),
// MC_Stop (aborts the homing block that controls the axis, Stopping while
// Execute is held, then Standstill).

#include "master/plcopen/block.hpp"

namespace master::plcopen {

/// MC_Power: Enable (level) switches the drive to Operation enabled (the
/// axis Standstill) or to Switch on disabled (Disabled). Status = powered.
class McPower {
 public:
  explicit McPower(Axis& axis) : axis_(axis) {}
  bool enable = false;
  void update();
  bool status() const { return status_; }
  bool valid() const { return valid_; }
  bool error() const { return error_; }
  ErrorId error_id() const { return error_id_; }

 private:
  Axis& axis_;
  bool previous_ = false;
  bool status_ = false;
  bool valid_ = false;
  bool error_ = false;
  ErrorId error_id_ = ErrorId::None;
  AsyncHandle pending_;
  bool pending_enable_ = false;
};

/// MC_Reset: from ErrorStop, resets a drive fault and enables the drive again.
class McReset final : public Block {
 public:
  explicit McReset(Axis& axis) : Block(axis) {}
  std::string_view name() const override { return "MC_Reset"; }

 protected:
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;

 private:
  AsyncHandle pending_;
};

/// MC_Stop: stops the axis (target velocity 0, halt) and aborts the block that
/// controls it; Done at rest; the axis stays Stopping while Execute is high.
class McStop final : public Block {
 public:
  explicit McStop(Axis& axis) : Block(axis) {}
  std::string_view name() const override { return "MC_Stop"; }
 protected:
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;
  void on_idle() override;

 private:
  canopen::TimePoint sent_{};
  bool holding_ = false;
};

}  // namespace master::plcopen
