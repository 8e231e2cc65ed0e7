#pragma once
// PLCopen homing function blocks on a CiA 402 drive (PLCopen Part 1 MC_Home,
// Part 5 step blocks and homing procedures). See master/include/master/plcopen/README.md
// for the correspondence table PLCopen procedure -> CiA 402 method.
//
// Step blocks (master-driven: profile velocity, mode 3, plus the touch probe):
//   StepAbsSwitch   search the home switch (0x60FD bit 2) for the crossing that
//                   Direction + SwitchMode define (types.hpp crossing_of);
//                   limit switches reverse the search once (Part 5 "plus limit
//                   switches"); the edge is latched by touch probe 1
//                   (0x60B8 bits 0-5, 0x60BA/0x60BB), RecordedPosition is it.
//   StepLimitSwitch the same on the limit switch in the search direction
//                   (touch probe 1 source 0x60D0:1 = 3 / 4); no reversal.
//   StepRefPulse    the first index pulse (touch probe 2, source 01) moving in
//                   Direction; after a switch step, the first index beyond the
//                   latched edge (probe 2 armed as soon as the edge is seen;
//                   docs/HOMING.md "Touch probe homing" on why that needs edge-to-index
//                   distance > speed x latency).
//   StepDirect      the present position (at rest) is the reference.
//   FinishHoming    applies the sequence's SetPosition at the last recorded
//                   reference: at rest, 0x6064 is read (s), 0x607C = SetPosition
//                   + s - recorded, method 37 (home = current position), then
//                   0x607C is restored; the axis leaves Homing -> Standstill.
//   StepAbort       ends the sequence without a reference -> Standstill.
// The steps of one sequence leave the axis in Homing; the first one needs
// Standstill, later ones Homing (else NotInHomingSequence).
//
// Procedures run either the drive's own CiA 402 method (when
// types.hpp cia402_method_for() finds one that matches exactly, and
// `preference` allows it) or their step blocks in the order Part 5 composes
// them; `execution()` / `method()` say which, once Busy.
//
// TimeLimit (0 = none) and DistanceLimit (counts, 0 = none) are watched by the
// master on both paths (the drive path gives the time limit to the homing
// time-out and halts the drive when the distance is exceeded).

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "master/plcopen/block.hpp"

namespace master::plcopen {

/// The inputs the search steps share (drive units: counts, counts/s, counts/s²;
/// 0 = the axis's configured 0x6099:1, 0x6099:2, 0x609A).
struct SearchInputs {
  Direction direction = Direction::Positive;
  SwitchMode switch_mode = SwitchMode::EdgeOn;
  std::uint32_t velocity = 0;        ///< search (fast) velocity
  std::uint32_t creep_velocity = 0;  ///< final approach velocity
  std::uint32_t acceleration = 0;    ///< acceleration and deceleration
  /// The value RecordedPosition is to read after FinishHoming (nullopt: 0x607C of the configuration).
  std::optional<std::int32_t> set_position;
  canopen::Duration time_limit{0};
  std::int64_t distance_limit = 0;
};

/// HomeLimitSwitch's default inputs: Direction Negative, SwitchMode EdgeOffInverse.
inline SearchInputs limit_defaults() {
  SearchInputs in;
  in.direction = Direction::Negative;
  in.switch_mode = SwitchMode::EdgeOffInverse;
  return in;
}

/// The master-driven switch search (StepAbsSwitch, StepLimitSwitch).
class StepSwitch : public Block {
 public:
  SearchInputs in;
  /// Output: the latched edge, 0x6064 units (valid with Done).
  std::int32_t recorded_position() const { return recorded_; }

 protected:
  StepSwitch(Axis& axis, bool limit_switch) : Block(axis), limit_switch_(limit_switch) {}
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;
  void on_abort() override;

 private:
  enum class Phase : std::uint8_t { Prepare, Decide, Locate, Stop, Settle, ArmFinal, Final, Latch, Read };
  bool signal_on(const DriveImage& d) const;
  bool check_limits(const DriveImage& d);
  void move(int direction, std::uint32_t velocity);
  void stop_then(Phase next);
  bool at_rest(const DriveImage& d) const;

  bool limit_switch_;
  cia402::HomingSignal signal_ = cia402::HomingSignal::HomeSwitch;
  Crossing crossing_{};
  std::uint32_t vsw_ = 0, vz_ = 0, acc_ = 0;
  Phase phase_ = Phase::Prepare;
  Phase after_stop_ = Phase::Decide;
  Sequence seq_;
  int moving_ = 0;  ///< direction of the commanded motion (0: standing)
  bool reversed_ = false;
  bool arming_ = false;
  canopen::TimePoint started_{}, stop_sent_{};
  std::int32_t start_position_ = 0;
  std::int32_t recorded_ = 0;
};

class StepAbsSwitch final : public StepSwitch {
 public:
  explicit StepAbsSwitch(Axis& axis) : StepSwitch(axis, false) {}
  std::string_view name() const override { return "StepAbsSwitch"; }
};

class StepLimitSwitch final : public StepSwitch {
 public:
  explicit StepLimitSwitch(Axis& axis) : StepSwitch(axis, true) {}
  std::string_view name() const override { return "StepLimitSwitch"; }
};

class StepRefPulse final : public Block {
 public:
  explicit StepRefPulse(Axis& axis) : Block(axis) {}
  /// Positive or Negative (the Switch* values use the switch step's final direction).
  Direction direction = Direction::Positive;
  std::uint32_t velocity = 0;  ///< 0: 0x6099:2
  std::uint32_t acceleration = 0;
  std::optional<std::int32_t> set_position;
  canopen::Duration time_limit{0};
  std::int64_t distance_limit = 0;  ///< 0: two index periods
  std::int32_t recorded_position() const { return recorded_; }
  std::string_view name() const override { return "StepRefPulse"; }

 protected:
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;
  void on_abort() override;

 private:
  enum class Phase : std::uint8_t { Prepare, CheckLatched, Move, Poll, Stop, Read };
  Phase phase_ = Phase::Prepare;
  Sequence seq_;
  AsyncHandle poll_;
  int dir_ = +1;
  std::uint32_t vz_ = 0;
  std::optional<std::int32_t> edge_;
  canopen::TimePoint started_{}, stop_sent_{};
  std::int32_t start_position_ = 0;
  std::int32_t recorded_ = 0;
};

class StepDirect final : public Block {
 public:
  explicit StepDirect(Axis& axis) : Block(axis) {}
  std::optional<std::int32_t> set_position;
  std::string_view name() const override { return "StepDirect"; }

 protected:
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;

 private:
  Sequence seq_;
};

class FinishHoming final : public Block {
 public:
  explicit FinishHoming(Axis& axis) : Block(axis) {}
  std::string_view name() const override { return "FinishHoming"; }
  /// The drive's report of the method-37 position set (valid with Done).
  const AxisHomeReport& report() const { return report_; }

 protected:
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;

 private:
  Sequence seq_;
  std::int32_t rest_ = 0;
  AxisHomeReport report_;
};

class StepAbort final : public Block {
 public:
  explicit StepAbort(Axis& axis) : Block(axis) {}
  std::string_view name() const override { return "StepAbort"; }

 protected:
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;
};

/// PLCopen Part 1 MC_Home: the drive's configured CiA 402 method (or `method`);
/// Position is the value the reference point reads (0x607C; docs/HOMING.md, "The rebase").
class McHome final : public Block {
 public:
  explicit McHome(Axis& axis) : Block(axis) {}
  std::optional<std::int32_t> position;
  std::optional<std::int8_t> method;
  canopen::Duration time_limit{0};
  std::int64_t distance_limit = 0;
  const AxisHomeReport& report() const { return report_; }
  std::string_view name() const override { return "MC_Home"; }

  /// For the procedures: what to write before the method and restore after.
  std::uint32_t velocity = 0, creep_velocity = 0, acceleration = 0;

 protected:
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;
  void on_abort() override;

 private:
  Sequence seq_;
  AsyncHandle home_;
  bool homing_ = false;
  std::int32_t start_position_ = 0;
  AxisHomeReport report_;
};

/// A Part 5 procedure: the drive's method, or its steps one after the other.
class Procedure : public Block {
 public:
  ExecutionPreference preference = ExecutionPreference::Auto;
  /// Valid once Busy: how it runs, and the CiA 402 method when DriveMethod.
  Execution execution() const { return execution_; }
  std::optional<std::int8_t> method() const { return method_; }
  /// The recorded reference of the last step (master-driven) or the drive's report.
  const AxisHomeReport& report() const { return report_; }

 protected:
  explicit Procedure(Axis& axis) : Block(axis) {}
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;
  void on_abort() override;
  /// The method that matches, with the inputs in `home` filled; nullopt: none.
  virtual std::optional<std::int8_t> match() const = 0;
  /// The steps, set up from the procedure's inputs (master-driven path).
  virtual std::vector<std::unique_ptr<Block>> steps() = 0;
  virtual ErrorId check(std::string& why) const = 0;
  /// Parameters of the drive path (McHome's velocity etc.).
  virtual void setup_drive_path(McHome& home) const = 0;

 private:
  Execution execution_ = Execution::MasterDriven;
  std::optional<std::int8_t> method_;
  std::unique_ptr<McHome> home_;
  std::vector<std::unique_ptr<Block>> steps_;
  std::size_t current_ = 0;
  AxisHomeReport report_;
};

/// HomeAbsSwitch: StepAbsSwitch + FinishHoming; CiA 402 19-30 (or 3-14 with
/// `reference_pulse`, which is HomeRefPulse's switch variant).
class HomeAbsSwitch : public Procedure {
 public:
  explicit HomeAbsSwitch(Axis& axis) : Procedure(axis) {}
  SearchInputs in;
  std::optional<cia402::HomeSwitchGeometry> geometry;  ///< nullopt: not told, master-driven
  std::string_view name() const override { return "HomeAbsSwitch"; }

 protected:
  std::optional<std::int8_t> match() const override;
  std::vector<std::unique_ptr<Block>> steps() override;
  ErrorId check(std::string& why) const override;
  void setup_drive_path(McHome& home) const override;
  bool reference_pulse_ = false;
};

/// HomeLimitSwitch: StepLimitSwitch + FinishHoming; 17/18 (1/2 with reference pulse).
class HomeLimitSwitch : public Procedure {
 public:
  explicit HomeLimitSwitch(Axis& axis) : Procedure(axis) {}
  /// Default: the negative limit, left moving + (CiA 402 method 17).
  SearchInputs in = limit_defaults();
  std::string_view name() const override { return "HomeLimitSwitch"; }

 protected:
  std::optional<std::int8_t> match() const override;
  std::vector<std::unique_ptr<Block>> steps() override;
  ErrorId check(std::string& why) const override;
  void setup_drive_path(McHome& home) const override;
  bool reference_pulse_ = false;
};

/// HomeRefPulse: [StepAbsSwitch | StepLimitSwitch] + StepRefPulse + FinishHoming;
/// 33/34 alone, 3-14 after the home switch, 1/2 after a limit switch.
class HomeRefPulse final : public Procedure {
 public:
  enum class Reference : std::uint8_t { None, HomeSwitch, LimitSwitch };
  explicit HomeRefPulse(Axis& axis) : Procedure(axis) {}
  Reference reference = Reference::None;
  /// The switch search before the pulse (Reference HomeSwitch / LimitSwitch);
  /// with Reference None only direction, creep_velocity, set_position and the limits count.
  SearchInputs in;
  std::optional<cia402::HomeSwitchGeometry> geometry;  ///< nullopt: not told, master-driven
  std::string_view name() const override { return "HomeRefPulse"; }

 protected:
  std::optional<std::int8_t> match() const override;
  std::vector<std::unique_ptr<Block>> steps() override;
  ErrorId check(std::string& why) const override;
  void setup_drive_path(McHome& home) const override;

};

/// HomeDirect: the present position reads `position`; CiA 402 method 37.
class HomeDirect final : public Procedure {
 public:
  explicit HomeDirect(Axis& axis) : Procedure(axis) {}
  std::optional<std::int32_t> position;
  std::string_view name() const override { return "HomeDirect"; }

 protected:
  std::optional<std::int8_t> match() const override { return 37; }
  std::vector<std::unique_ptr<Block>> steps() override;
  ErrorId check(std::string&) const override { return ErrorId::None; }
  void setup_drive_path(McHome& home) const override;
};

/// HomeAbsolute: the position comes from an absolute encoder, nothing moves.
/// Done when the drive holds a reference (statusword bit 12 in mode 6, or a
/// homing of this library), else Error NotReferenced.
class HomeAbsolute final : public Block {
 public:
  explicit HomeAbsolute(Axis& axis) : Block(axis) {}
  Execution execution() const { return Execution::NoMotion; }
  std::string_view name() const override { return "HomeAbsolute"; }

 protected:
  ErrorId on_start(std::string& why) override;
  void on_cycle() override;
};

}  // namespace master::plcopen
