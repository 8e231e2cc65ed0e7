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
  virtual void watch(Bus& bus, FrameHandler handler) = 0;
  virtual void unwatch(Bus& bus) = 0;
};

}  // namespace canopen
