#pragma once
// The Master's operations, each a small state machine with one handler per
// step (lely's ssdo.c in spirit): bring-up, homing one axis, home-all. A run
// is owned by the Master while it runs and by the callbacks in flight; it
// reports once, through its `done`, unless the Master detached it (destructor).

#include <memory>
#include <set>

#include "master_internal.hpp"

namespace master {

using Step = std::function<void(Master::FailureDone next)>;

/// Runs `steps` one after the other; the first failure ends the sequence.
void run_steps(std::shared_ptr<std::vector<Step>> steps, std::size_t first,
               Master::FailureDone done);

class Master::BringUpRun : public std::enable_shared_from_this<BringUpRun> {
 public:
  BringUpRun(Master& master, std::vector<std::uint8_t> nodes, Done<BringUpReport> done);
  void start();
  void on_boot_up(std::uint8_t node);
  /// Two devices answer as `node`: the bring-up fails (DuplicateNode).
  void on_duplicate(std::uint8_t node, const std::string& evidence);
  void detach() { detached_ = true; }

 private:
  enum class Phase : std::uint8_t { WaitBootUp, Settle, Configure, WaitPdo, Finished };
  void boot_up_timeout();
  void settled();
  void configure_all();
  std::vector<Step> configuration(std::uint8_t node, NodeBringUp& report);
  void check_tpdo(std::uint8_t node, std::uint8_t tpdo, NodeBringUp& report, FailureDone done);
  void node_configured(std::size_t slot, const Failure& failure);
  void start_nodes();
  void finish(Failure failure);

  Master& m_;
  Done<BringUpReport> done_;
  BringUpReport report_;
  Phase phase_ = Phase::WaitBootUp;
  std::set<std::uint8_t> waiting_;
  std::map<std::uint8_t, std::vector<canopen::TimePoint>> boot_ups_;  // since the node's last reset
  std::set<std::uint8_t> confirming_;  // reset once more after two boot-ups
  canopen::TimerId boot_timer_ = 0;
  canopen::TimePoint started_{};
  std::size_t open_ = 0;
  bool detached_ = false;
};

class Master::HomingRun : public std::enable_shared_from_this<HomingRun> {
 public:
  HomingRun(Master& master, HomeRequest request, Done<AxisHomeReport> done);
  void start();
  /// Stops the homing with halt (controlword bit 8); the report says Halted with `reason`.
  void halt(std::string reason);
  void detach() { detached_ = true; }
  HomingProgress progress() const;
  void observe(const DriveImage& image);

 private:
  enum class Phase : std::uint8_t { Prepare, SetMode, Enable, Start, Running, Measure, Finished };
  void set_mode();
  void wait_standstill();
  void write_method();
  void enable();
  void start_edge();
  void running();
  void ended(WatchEnd end);
  void measure();
  bool check_halt();
  void fail(Failure failure);
  void fail_with_fault(FailureKind kind, std::string message, std::string hint);
  void finish();

  Master& m_;
  HomeRequest request_;
  Done<AxisHomeReport> done_;
  AxisHomeReport report_;
  const cia402::AxisSettings* axis_ = nullptr;
  Phase phase_ = Phase::Prepare;
  canopen::TimePoint started_{};
  canopen::TimePoint edge_at_{};
  std::optional<std::string> halted_;
  bool switch_seen_ = false;
  bool index_seen_ = false;  // bit 12 seen in a TPDO while running
  bool detached_ = false;
};

/// Touch-probe homing (Master::home_by_touch_probe; the sequence is in master.hpp).
class Master::ProbeHomingRun : public std::enable_shared_from_this<ProbeHomingRun> {
 public:
  ProbeHomingRun(Master& master, ProbeHomeRequest request, Done<AxisHomeReport> done);
  void start();
  /// Stops the axis (halt); the report says Halted with `reason`.
  void halt(std::string reason);
  void detach() { detached_ = true; }
  HomingProgress progress() const;
  void observe(const DriveImage& image);

 private:
  enum class Phase : std::uint8_t { Prepare, Search, Approach, Index, Rebase, Finished };
  using Next = std::function<void()>;
  using InputsPredicate = std::function<bool(std::uint32_t digital_inputs)>;

  // steps, in order
  void prepare();
  void search(std::uint32_t digital_inputs);
  void approach();
  void read_edge();
  void arm_index();
  void read_index();
  void rebase(std::int64_t home);
  void set_position(std::int32_t offset);
  void restore();

  // motion primitives (profile velocity)
  void set_mode(std::int8_t mode, Next next);
  void move(int direction, double speed, Next next);
  void stop(Next next);
  void wait_inputs(InputsPredicate until, Next next);
  void wait_travel(std::int64_t from, std::int64_t distance, Next next);
  void write_probe(std::uint16_t function, Next next);
  template <class T>
  void write(std::uint16_t index, std::uint8_t sub, T value, Next next);
  template <class T>
  void read(std::uint16_t index, std::uint8_t sub, std::function<void(T)> next);

  /// Common judgement of a watch's end and of the drive's state; false if the run failed.
  bool judge(WatchEnd end, std::string_view waiting_for, bool require_enabled = true);
  canopen::Duration remaining() const;
  int df() const { return request_.final_direction != 0 ? request_.final_direction : request_.direction; }
  bool home_switch() const;
  void fail(Failure failure);
  void fail_with_fault(FailureKind kind, std::string message, std::string hint);
  void finish();

  Master& m_;
  ProbeHomeRequest request_;
  Done<AxisHomeReport> done_;
  AxisHomeReport report_;
  const cia402::AxisSettings* axis_ = nullptr;
  Phase phase_ = Phase::Prepare;
  double search_speed_ = 0;
  double creep_speed_ = 0;
  double acceleration_ = 0;
  std::int32_t home_offset_ = 0;
  std::int64_t period_ = 0;  // P, counts
  bool entering_ = true;     // E is crossed inactive -> active
  int moving_ = 0;           // direction of the last move command (0: stopped)
  std::int64_t edge_ = 0;    // e, 0x6064 units at the latch
  bool switch_seen_ = false;
  bool index_seen_ = false;
  canopen::TimePoint started_{};
  std::optional<std::string> halted_;
  bool detached_ = false;
};

class Master::HomeAllRun : public std::enable_shared_from_this<HomeAllRun> {
 public:
  HomeAllRun(Master& master, std::vector<std::vector<std::uint8_t>> groups,
             std::optional<std::int8_t> method, bool touch_probe, Done<HomeAllReport> done);
  void start();
  void detach() { detached_ = true; }

 private:
  void start_group();
  ProbeHomeRequest probe_request_for_axis(std::uint8_t node) const;
  void axis_done(const AxisHomeReport& report);
  void finish();

  Master& m_;
  std::optional<std::int8_t> method_;
  bool touch_probe_ = false;
  Done<HomeAllReport> done_;
  HomeAllReport report_;
  std::size_t group_ = 0;
  std::map<std::uint8_t, AxisHomeReport> results_;
  std::set<std::uint8_t> running_;
  canopen::TimePoint started_{};
  bool detached_ = false;
};

}  // namespace master
