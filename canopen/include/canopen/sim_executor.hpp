#pragma once
// Virtual time, event to event. Nothing here reads a clock: time moves only
// when run_*() reaches the next scheduled event, so tests are exact and a
// simulated hour of homing takes milliseconds.
//
// Order: events run by (due time, scheduling order). schedule_at() a time that
// has passed, and post(), run at the current time after everything already
// scheduled for it. Time never goes backwards.
//
// Cost: an event is a slot in a reused pool plus an entry in a binary heap
// (future events) or a FIFO (events due now: posts, bus deliveries), so a
// schedule/run pair is O(log n) with no allocation once the pool has grown, as
// long as the callback fits std::function's small buffer (a lambda capturing up
// to two pointers). cancel() is O(1); cancelled entries are dropped lazily and
// compacted when they outnumber the live ones.
//
// Single-threaded: every call, callbacks included, is made on one thread. The
// run_*() calls are not reentrant (calling one from a callback throws
// std::logic_error). An exception thrown by a callback propagates out of the
// run_*() call; the event that threw is gone, everything else stays scheduled.

#include <cstddef>
#include <functional>
#include <memory>

#include "canopen/executor.hpp"

namespace canopen {

class SimExecutor final : public Executor {
 public:
  explicit SimExecutor(TimePoint start = TimePoint{});
  ~SimExecutor() override;

  TimePoint now() const override;
  TimerId schedule_at(TimePoint when, Callback cb) override;
  bool cancel(TimerId id) override;
  void post(Callback cb) override;  ///< runs at the current virtual time, after what is already due
  /// Watches an fd-less bus (sim:) through Bus::set_ready_handler. When the
  /// bus reports frames from inside an event (a sim: bus at the end of a
  /// frame), `handler` gets them at once, in that event: no extra event per
  /// receiver. When it reports them from outside a run, one drain event is
  /// posted, so `handler` never runs inside watch() or between runs. A handler
  /// that throws leaves the bus's remaining frames to a posted drain. Throws
  /// std::invalid_argument for a bus with a file descriptor (those need the
  /// RealTimeExecutor) or a bus already watched.
  using Executor::watch;
  void watch(Bus& bus, FrameHandler handler, LinkHandler on_link) override;
  void unwatch(Bus& bus) override;

  /// Runs the earliest pending event (advancing time to it); false if none.
  bool step();
  /// Runs every event due up to `until`, then sets the time to `until` (never
  /// backwards: an `until` in the past runs what is due now and leaves the time).
  void run_until(TimePoint until);
  void run_for(Duration d) { run_until(now() + d); }
  /// Runs events until `done()` holds (checked before the first event and after
  /// each one) or time would pass `limit`; returns whether `done()` held. Time
  /// stops at the event that made it true, or at `limit`.
  bool run_until(const std::function<bool()>& done, TimePoint limit);
  /// Runs until nothing is pending or `limit`; returns the number of events run.
  /// Time stays at the last event run when the queue empties, and is set to
  /// `limit` when events remain after it.
  std::size_t run_all(TimePoint limit);

  /// Events scheduled and not yet run or cancelled (bus and drain events included).
  std::size_t pending() const;
  /// Events run since construction.
  std::uint64_t events_run() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace canopen
