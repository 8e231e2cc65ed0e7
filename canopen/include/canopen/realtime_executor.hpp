#pragma once
// The real-time executor: one thread waits in epoll on the watched buses' file
// descriptors, one timerfd armed for the earliest callback on the steady clock,
// and an eventfd for post() from other threads.
//
// Threading: run(), run_for(), schedule_at(), cancel(), watch() and unwatch()
// are called on one thread (the executor's; before run() starts, that is the
// thread that will call it). post() and stop() may be called from any thread,
// stop() also from a signal handler. now() may be called from any thread.
//
// Timing: now() is std::chrono::steady_clock (CLOCK_MONOTONIC on Linux) as a
// TimePoint, so a TimePoint is directly the timerfd's absolute expiry. Callbacks
// due at the same time run in the order they were scheduled. Nothing is
// promised about how late a callback runs, only that it never runs early.

#include <memory>

#include "canopen/executor.hpp"

namespace canopen {

class RealTimeExecutor final : public Executor {
 public:
  /// Creates the epoll, timerfd and eventfd; throws std::system_error if the
  /// kernel refuses one of them (e.g. out of file descriptors).
  RealTimeExecutor();
  ~RealTimeExecutor() override;

  TimePoint now() const override;  ///< std::chrono::steady_clock, as a TimePoint
  TimerId schedule_at(TimePoint when, Callback cb) override;
  bool cancel(TimerId id) override;
  void post(Callback cb) override;  ///< thread-safe
  /// Registers bus.fd() with epoll (level-triggered) and drains it with
  /// Bus::receive_many() (up to 64 frames per wakeup) when it polls readable.
  /// The bus is held (Bus::hold) for each turn of the loop: what the callbacks
  /// of one turn send on it leaves in order, batched, at Bus::flush() before
  /// the loop waits again or run() returns. A bus without an fd (fd() == -1)
  /// is drained through Bus::set_ready_handler instead. A handler that
  /// unwatches its bus gets no more frames: those of the same receive_many()
  /// batch not yet delivered are discarded, as closing the bus would; a
  /// handler that throws loses none (the rest of the batch comes next turn). Throws std::system_error if epoll refuses
  /// the fd, std::invalid_argument if the bus is already watched.
  using Executor::watch;
  void watch(Bus& bus, FrameHandler handler, LinkHandler on_link) override;
  void unwatch(Bus& bus) override;

  /// Runs until stop(). Exceptions thrown by callbacks propagate out of run();
  /// the executor stays usable (the callback that threw is gone, the rest are
  /// kept) and run() may be called again.
  void run();
  /// Runs for at most `d` (or until stop()).
  void run_for(Duration d);
  /// Makes run() return; thread-safe and async-signal-safe (writes an eventfd).
  /// A stop() that arrives while run() is not running makes the next run()
  /// return at once, so a stop from another thread can never be lost to a race
  /// with the start of run(). Each run() consumes at most one stop().
  void stop() noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace canopen
