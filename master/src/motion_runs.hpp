#pragma once
// The Master's coordinated moves (master/motion.hpp): profile position
// (MoveRun, motion.cpp) and cyclic synchronous position (CyclicMoveRun,
// motion_cyclic.cpp). Like the other runs, owned by the Master while they run
// and by the callbacks in flight; each reports once, unless detached.

#include <algorithm>
#include <memory>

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
