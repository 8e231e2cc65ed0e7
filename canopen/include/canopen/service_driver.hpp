#pragma once
// Binds passive engines (Service) to a Bus and an Executor: received frames go
// to every engine, the frames they emit go on the bus, and one timer is kept
// armed for the earliest next_deadline(). The lely io2 can_net adapter in spirit.
//
// Contract:
// - Every received frame is handed to every engine, in the order they were
//   added, with the executor's time of receipt. Error message frames
//   (FrameFlag::Error, only delivered if someone enabled them on the bus) are
//   not CANopen messages and are not handed on.
// - When the bus's link state changes (Executor::watch's `on_link`), every
//   engine's on_link_change() is called, in the order they were added.
// - When the timer fires at time t, on_time(t) is called on each engine whose
//   next_deadline() is at or before t, in the order they were added.
// - After every on_frame()/on_time() round and every poke(), add() and
//   remove(), the deadlines are read again and exactly one timer is armed at
//   the earliest (none if no engine has a deadline).
// - Frames go to bus.send() at once, in the order the engines emit them, so
//   frames emitted at the same virtual time keep their order on the bus (one
//   endpoint's frames leave in order). A failed send is counted and logged
//   (warning on the 1st, 2nd, 4th, 8th... failure, debug otherwise), never thrown.
// - An engine that still reports a deadline at or before t after several
//   on_time(t) rounds breaks the Service contract; rather than spin at one
//   instant the driver logs an error and tries again kStalledRetry later.
// - Exceptions thrown by engines propagate out of the executor's run call.
// - All calls on the executor's thread. The executor and the bus must outlive
//   the driver.

#include <spdlog/logger.h>

#include <memory>
#include <optional>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/executor.hpp"
#include "canopen/service.hpp"

namespace canopen {

class ServiceDriver {
 public:
  static constexpr Duration kStalledRetry = std::chrono::milliseconds(1);

  /// Watches `bus` on `executor`. A null logger logs nowhere.
  ServiceDriver(Executor& executor, Bus& bus, std::shared_ptr<spdlog::logger> logger);
  ~ServiceDriver();  ///< unwatches the bus and cancels the timer

  ServiceDriver(const ServiceDriver&) = delete;
  ServiceDriver& operator=(const ServiceDriver&) = delete;

  /// Adds an engine; it must outlive the driver or be removed first. Adding
  /// one that is already there changes nothing.
  void add(Service& service);
  /// Removes an engine; safe from inside an engine's callback (it is not
  /// called again, not even later in the same round).
  void remove(Service& service);

  /// The sink that sends on the bus; a failed send is counted and logged, never thrown.
  FrameSink& sink();

  /// Call after the application called into an engine directly (e.g. started
  /// an SDO transfer): re-reads the deadlines and re-arms the timer.
  void poke();

  /// The time the timer is armed for, if it is.
  std::optional<TimePoint> armed_deadline() const;
  /// Frames the bus refused (send() returned an error) since construction.
  std::uint64_t failed_sends() const;

  Executor& executor() { return executor_; }
  Bus& bus() { return bus_; }

 private:
  struct Impl;
  Executor& executor_;
  Bus& bus_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace canopen
