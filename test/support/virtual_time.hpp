#pragma once
// Virtual time for tests: instants as offsets from the executor's epoch, so a
// test reads "at(5ms)" where the protocol is told the time (the sim executor
// starts at TimePoint{}).

#include "canopen/time.hpp"

namespace test_support {

/// The instant `d` after the epoch (TimePoint{}).
constexpr canopen::TimePoint at(canopen::Duration d) { return canopen::TimePoint{} + d; }

}  // namespace test_support
