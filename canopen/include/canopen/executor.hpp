#pragma once
// One clock, two executors (docs/ARCHITECTURE.md "How time works"): RealTimeExecutor waits on
// bus file descriptors and one timerfd against the steady clock; SimExecutor
// advances virtual time from event to event over the sim: bus. Programs and
// libraries are written against this interface; tests pick SimExecutor.

#include <cstdint>
#include <functional>

#include "canopen/bus.hpp"
#include "canopen/time.hpp"

namespace canopen {

/// Identifies a scheduled callback; 0 is never a valid id.
using TimerId = std::uint64_t;

class Executor {
 public:
  using Callback = std::function<void()>;
  using FrameHandler = std::function<void(const RxFrame&)>;
  using LinkHandler = std::function<void(LinkState)>;

  virtual ~Executor() = default;

  /// The current time on this executor's timeline.
  virtual TimePoint now() const = 0;

  /// Runs `cb` on the executor's thread once the time reaches `when` (at once,
  /// on the next turn, if `when` has passed). Callbacks due at the same time run
  /// in the order they were scheduled.
  virtual TimerId schedule_at(TimePoint when, Callback cb) = 0;
  TimerId schedule_after(Duration delay, Callback cb) { return schedule_at(now() + delay, std::move(cb)); }

  /// Cancels a callback that has not run yet; false if it already ran or is unknown.
  virtual bool cancel(TimerId id) = 0;

  /// Runs `cb` on the executor's thread as soon as possible. RealTimeExecutor
  /// allows this from any thread; it is the only such call.
  virtual void post(Callback cb) = 0;

  /// Delivers every frame the bus receives to `handler`, on the executor's
  /// thread, in the bus's order. One handler per bus; the bus must outlive the
  /// watch (call unwatch() first).
  ///
  /// `on_link`, if given, is called with the new Bus::link_state() whenever
  /// it differs from the one last seen (at watch(), or the last call): the
  /// executor looks after each time it reads the bus, and a transport makes
  /// itself read when its link changes (an ipc: socket polls readable when
  /// the hub hangs up; an fd-less bus calls its ready handler). So an engine
  /// that sleeps until its next deadline still learns at once that the bus
  /// went away (a drive's 0x6007 reaction, CiA 402 §6.2.1).
  virtual void watch(Bus& bus, FrameHandler handler, LinkHandler on_link) = 0;
  void watch(Bus& bus, FrameHandler handler) { watch(bus, std::move(handler), LinkHandler{}); }
  virtual void unwatch(Bus& bus) = 0;
};

}  // namespace canopen
