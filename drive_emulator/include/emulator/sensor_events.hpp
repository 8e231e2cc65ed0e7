#pragma once
// What the drive firmware can know about its axis (docs/ARCHITECTURE.md,
// "Firmware sees sensors, never truth"): the
// encoder count, the index pulse, the home and limit switch inputs after wiring
// and polarity, and the edges of those signals with their hardware latches.
// Nothing here carries the true position.

#include <cstdint>
#include <string_view>

#include "canopen/time.hpp"
#include "cia402/touch_probe_bits.hpp"

namespace emulator {

/// The signals a drive's hardware sees and can latch on.
enum class Signal : std::uint8_t {
  IndexPulse,      ///< encoder index (zero, marker) pulse Z
  HomeInput,       ///< home input, 0x60FD bit 2 (the home switch, or switch AND index)
  NegativeLimit,   ///< 0x60FD bit 0
  PositiveLimit,   ///< 0x60FD bit 1
  FollowingError,  ///< |demand - actual| crossed the following error window (0x6065)
};

std::string_view to_string(Signal signal);

/// One edge of a signal, at the exact instant it happened within a step.
///
/// `count` is the encoder count latched by hardware at the edge (the count
/// since power-on, before any homing rebase: the firmware adds its own
/// offset). `direction` is the direction of motion at the edge (+1 or -1),
/// `velocity` the drive's velocity there (counts/s, signed). Events of one
/// `Axis::advance_to` come in time order; edges at the same instant in the
/// order index, home switch / home input, limits, following error.
struct EdgeEvent {
  canopen::TimePoint time{};
  Signal signal = Signal::IndexPulse;
  bool level = false;  ///< the new logical level (true = active)
  int direction = 0;
  std::int64_t count = 0;
  double velocity = 0.0;
};

/// The current levels the firmware reads.
struct SensorView {
  std::int64_t encoder_count = 0;  ///< counts since power-on (x4 quadrature)
  bool index_pulse = false;
  bool home_input = false;
  bool negative_limit = false;
  bool positive_limit = false;

  /// 0x60FD layout: bit 0 negative limit, bit 1 positive limit, bit 2 home.
  std::uint32_t digital_inputs() const {
    using cia402::DigitalInput;
    return (negative_limit ? cia402::bit(DigitalInput::NegativeLimitSwitch) : 0U) |
           (positive_limit ? cia402::bit(DigitalInput::PositiveLimitSwitch) : 0U) |
           (home_input ? cia402::bit(DigitalInput::HomeSwitch) : 0U);
  }

  bool level(Signal signal) const;
};

}  // namespace emulator
