#pragma once
// Time as the protocol engines see it.
//
// Nothing under canopen/, drive_emulator/ or kinematics/ reads a clock: time is
// handed in by an executor (docs/ARCHITECTURE.md "How time works"). The real-time executor maps
// std::chrono::steady_clock onto this timeline; the simulation executor starts it
// at zero and advances it from event to event.

#include <chrono>
#include <cstdint>

namespace canopen {

/// The executors' timeline. It has no now(): only an executor knows the time.
struct Clock {
  using rep = std::int64_t;
  using period = std::nano;
  using duration = std::chrono::duration<rep, period>;
  using time_point = std::chrono::time_point<Clock>;
  static constexpr bool is_steady = true;
};

using Duration = Clock::duration;
using TimePoint = Clock::time_point;

}  // namespace canopen
