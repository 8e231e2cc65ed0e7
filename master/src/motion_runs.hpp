#pragma once
// The Master's coordinated moves (master/motion.hpp): profile position
// (MoveRun, motion.cpp) and cyclic synchronous position (CyclicMoveRun,
// motion_cyclic.cpp). Like the other runs, owned by the Master while they run
// and by the callbacks in flight; each reports once, unless detached.

#include <algorithm>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include <fmt/format.h>

#include "cia402/drive_state.hpp"

#include "canopen/sync.hpp"
#include "master_runs.hpp"

namespace master {

/// What both moves share: per-axis preparation into a mode, the judgement of
/// a watch's end, the end bookkeeping.
struct MoveAxis {
  AxisMoveTarget request;
  AxisMoveReport report;
  bool arrived = false;
};

/// Latest minus earliest of the axes' `member` that are set (0 if none).
inline canopen::Duration spread(const std::vector<AxisMoveReport>& axes,
                                std::optional<canopen::Duration> AxisMoveReport::*member) {
  std::optional<canopen::Duration> first, last;
  for (const auto& a : axes) {
    const auto& t = a.*member;
    if (!t)
      continue;
    first = first ? std::min(*first, *t) : *t;
    last = last ? std::max(*last, *t) : *t;
  }
  return first && last ? *last - *first : canopen::Duration{0};
}

/// Whether the drive is in Operation enabled, as its last statusword says.
bool enabled(const DriveImage& d);

/// The judgement both moves make when a watch on axis `node` ends: nothing if
/// it ended satisfied (and, with `require_enabled`, the drive is in Operation
/// enabled); else the failure that ends the move. `timeout_hint` is what to
/// check when the move's time-out ran out (it differs by mode). `End` is
/// Master::WatchEnd, private to the Master; its runs pass it on.
template <class End>
std::optional<Failure> move_watch_failure(End end, std::uint8_t node, const std::string& who,
                                          std::string_view waiting_for, canopen::Duration timeout,
                                          const DriveImage& d, bool require_enabled,
                                          std::string_view timeout_hint) {
  switch (end) {
    case End::BootUp:
      return Failure{FailureKind::NodeReset, node,
                     fmt::format("{}: boot-up during the move (waiting for {}): the drive was "
                                 "reset, its position is no longer referenced",
                                 who, waiting_for),
                     "check the drive's power supply, then home again"};
    case End::Lost:
      return Failure{FailureKind::NodeLost, node,
                     fmt::format("{}: lost during the move (waiting for {})", who, waiting_for),
                     "check the drive's power and CAN cabling"};
    case End::Timeout:
      return Failure{FailureKind::StateTimeout, node,
                     fmt::format("{}: waited for {} until the move's time-out ({}); statusword "
                                 "0x{:04X}, 0x6064 = {} counts",
                                 who, waiting_for, seconds_text(timeout), d.statusword,
                                 d.position_actual),
                     std::string(timeout_hint)};
    case End::Satisfied:
      break;
  }
  if (require_enabled && !enabled(d)) {
    const auto s = cia402::decode_state(d.statusword);
    return Failure{FailureKind::DriveFault, node,
                   fmt::format("{}: left Operation enabled during the move (now {}, statusword "
                               "0x{:04X}) while waiting for {}",
                               who, s ? cia402::to_string(*s) : "no valid state", d.statusword,
                               waiting_for),
                   "read the drive's error code (`ds402-master status`), remove the cause and "
                   "home again"};
  }
  return std::nullopt;
}

/// What is left of a move's time-out at `now` (never negative).
inline canopen::Duration time_left(canopen::Duration timeout, canopen::TimePoint started,
                                   canopen::TimePoint now) {
  return std::max(canopen::Duration{0}, timeout - (now - started));
}

class Master::MoveRun : public std::enable_shared_from_this<MoveRun> {
 public:
  MoveRun(Master& master, MoveRequest request, Done<MoveReport> done);
  void start();
  void detach() { detached_ = true; }

 private:
  std::vector<Step> preparation(std::size_t i);
  void axis_ready(const Failure& failure);
  void start_all();
  void acknowledged(std::size_t i);
  void arrived(std::size_t i);
  /// Whether the watch ended satisfied (and, with `require_enabled`, the
  /// drive is in Operation enabled); else the run has failed.
  bool judge(std::size_t i, WatchEnd end, std::string_view waiting_for,
             bool require_enabled = true);
  canopen::Duration remaining() const;
  void fail(Failure failure);
  void finish();

  Master& m_;
  MoveRequest request_;
  Done<MoveReport> done_;
  MoveReport report_;
  std::vector<MoveAxis> axes_;
  std::size_t open_ = 0;
  canopen::TimePoint started_{};
  canopen::TimePoint edge_at_{};
  canopen::Duration timeout_{};
  bool ended_ = false;
  bool detached_ = false;
};

class Master::CyclicMoveRun : public std::enable_shared_from_this<CyclicMoveRun> {
 public:
  CyclicMoveRun(Master& master, CyclicMoveRequest request, Done<MoveReport> done);
  void start();
  void detach();

 private:
  std::vector<Step> preparation(std::size_t i);
  void axis_ready(const Failure& failure);
  void start_sync();
  void on_sync();
  void check_arrival(std::size_t i);
  void restore(std::size_t i);
  /// Whether the watch ended satisfied (and, with `require_enabled`, the
  /// drive is in Operation enabled); else the run has failed.
  bool judge(std::size_t i, WatchEnd end, std::string_view waiting_for,
             bool require_enabled = true);
  canopen::Duration remaining() const;
  void stop_sync();
  void fail(Failure failure);
  void finish();

  Master& m_;
  CyclicMoveRequest request_;
  Done<MoveReport> done_;
  MoveReport report_;
  std::vector<MoveAxis> axes_;
  std::vector<std::uint32_t> window_;  // 0x6067 per axis
  std::unique_ptr<canopen::SyncProducer> sync_;
  std::size_t open_ = 0;
  std::size_t cycles_ = 0;  // SYNCs sent
  std::size_t last_cycle_ = 0;  // the SYNC that actuates the final target
  canopen::TimePoint started_{};
  canopen::TimePoint first_sync_{};
  canopen::Duration timeout_{};
  double duration_s_ = 0.0;
  bool ended_ = false;
  bool detached_ = false;
};

}  // namespace master
