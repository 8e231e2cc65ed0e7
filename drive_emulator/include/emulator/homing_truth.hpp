#pragma once
// Truth side (simulation only): where a perfect homing would have put home,
// and where the edges the last homing latched truly were. This feeds object
// 0x4000 "Simulation only: axis truth" (cia402/objects.hpp); the firmware
// never sees it (docs/ARCHITECTURE.md "Firmware sees sensors, never truth").
//
// The reference of a homing is the count a perfect homing would have latched:
// one with switches at their nominal edges (no repeatability error; the
// hysteresis as the method approaches the edge), the same method, the same
// start. A count c stands for the quadrature state [c, c + 1), so the
// reference as a position is that state's lower boundary, and a drive homed
// on it reads believed - true = floor(x) - x, in (-1, 0], wherever the axis
// stands: the encoder's own quantisation, nothing of the homing. Which edge
// that is, per method family, is the profile's one algorithm
// (cia402/homing_geometry.hpp, cia402::nominal_home_edge), fed with the axis's
// own switch models and index pulses; the master takes its home offset 0x607C
// from the same algorithm fed with the configuration (cia402::home_offset_for),
// so that with the master's offset the perfect homing's frame is the axis
// frame: 0x4000:3 is the true angle in counts, within the quantisation.
// Methods 35, 37: the count at which homing was done (the home the user
// asked for, so only the quantisation is left).

#include <cstdint>
#include <optional>

#include "emulator/axis.hpp"
#include "emulator/homing_engine.hpp"

namespace emulator {

/// Positions in the encoder's frame (real-valued counts since power-on, as
/// AxisTruth::counts; no injected count jump).
struct HomingReference {
  /// The count a perfect homing latches, as the lower boundary of its state.
  double reference = 0.0;
  /// What 0x6064 reads at the home count (0x607C, with its sign convention).
  std::int64_t home_value = 0;
  /// Where the edge E the homing latched truly was (home input or limit
  /// switch; with the AND-gated input, the index edge that ended it).
  std::optional<double> edge;
  /// Where the index leading edge the homing latched truly was.
  std::optional<double> index;

  /// A true position `x` (encoder frame) in 0x6064's frame as a perfect homing
  /// would have set it.
  double in_position_frame(double x) const { return x - reference + static_cast<double>(home_value); }
};

/// The reference of the homing `measurement` (the last one of `axis`'s
/// firmware; call it when that homing has just ended, so that its edges are
/// still among Axis::truth_edge_at's). `start` is the true position (encoder
/// frame) where the procedure started; only methods 33 / 34 need it. Nothing
/// when the method has no reference on this axis (the switch it needs is not
/// fitted, or is a half-range switch facing the other way).
std::optional<HomingReference> homing_reference(const Axis& axis, const HomeMeasurement& measurement,
                                                std::optional<double> start);

}  // namespace emulator
