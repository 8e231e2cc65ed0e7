#pragma once
// Where a homing ends when every switch operates at its nominal edge: the
// "perfect homing" of a method on an axis. One algorithm for both sides of the
// bus: the master takes its home offset 0x607C from it, so that after a homing
// 0x6064 reads the axis's angle from its configured zero (the kinematic joint
// zero), and the emulator's truth object 0x4000 (emulator/homing_truth.hpp)
// takes its reference from it, so that "believed - true" is what the switches'
// repeatability and the encoder's quantisation leave, nothing else.
//
// Positions are counts of the axis frame: output angle from the axis zero
// times counts per output degree (AxisSettings::counts_per_output_degree), real
// valued. A count c stands for the quadrature state [c, c + 1). Per method
// family (docs/HOMING.md "How the drive moves"; Df the final direction):
//
//   17-30 (switch only)  E = the nominal edge the method crosses last: the
//                        operate edge when entering, the release edge (edge
//                        widened by the hysteresis toward the inactive side)
//                        when leaving; limit switches for 17 / 18, the home
//                        switch otherwise.
//   1-14 (with index)    the first index leading edge in Df strictly beyond
//                        that E (moving +, a pulse's lower end; moving -, its
//                        upper end).
//   AND-gated home input (HomeInputWiring::SwitchAndIndex, home switch
//                        methods) the gated input changes only at index edges:
//                        E is the edge nearest the nominal switch edge of the
//                        index pulse, inside the switch, that the method
//                        crosses last (leaving moving +: its upper end;
//                        leaving moving -: its lower end; entering: its
//                        leading end). Then as above.
//   33, 34 (index only)  the first index leading edge in Df strictly beyond
//                        where the procedure started.
//   35, 37               none: home is wherever the axis stands.
// The home count is count_entered(that edge, Df).

#include <cmath>
#include <cstdint>
#include <optional>

#include "cia402/homing_method.hpp"

namespace cia402 {

struct AxisSettings;

/// The count whose state is entered at `x` moving `direction`: moving + it is
/// floor(x), moving - it is ceil(x) - 1. The two differ only for an edge
/// exactly on a count boundary (floor(x) there is the state just left), which
/// is where a gated index pulse's edges lie.
inline double count_entered(double x, int direction) {
  return direction < 0 ? std::ceil(x) - 1.0 : std::floor(x);
}

/// A switch at its nominal edges: active on [lower, upper] (either may be
/// infinite: a half-range switch), releasing `hysteresis` further out toward
/// its inactive side.
struct NominalSwitch {
  double lower = 0.0;
  double upper = 0.0;
  double hysteresis = 0.0;
};

/// The index pulses: pulse k is active on [first + k period, first + k period + width).
struct NominalIndex {
  double first = 0.0;
  double period = 0.0;
  double width = 0.0;
};

/// What a homing can find on one axis, nominally, in axis-frame counts.
struct HomingGeometry {
  std::optional<NominalSwitch> home_switch;
  std::optional<NominalSwitch> negative_limit;
  std::optional<NominalSwitch> positive_limit;
  std::optional<NominalIndex> index;
  bool home_input_and_index = false;  ///< the home input is wired as switch AND index
};

/// The geometry of a configured axis (AxisSettings::physics).
HomingGeometry homing_geometry(const AxisSettings& axis);

/// The edge at which a perfect homing with `method` latches (see the table
/// above), axis-frame counts; `start` is where the procedure starts (only 33 /
/// 34 need it). Nothing for 35 / 37, when the switch the method needs is
/// absent or is a half-range switch facing the other way, or when the method
/// needs the index and there is none.
std::optional<double> nominal_home_edge(const HomingGeometry& geometry, const HomingMethodInfo& method,
                                        std::optional<double> start = std::nullopt);

/// The count a perfect homing with `method` latches on `axis`, in the axis
/// frame: count_entered(nominal_home_edge, Df). Nothing where
/// nominal_home_edge has nothing, and for 33 / 34 (which index they find
/// depends on where they start).
std::optional<std::int64_t> nominal_home_count(const AxisSettings& axis, std::int8_t method);

/// The home offset 0x607C the master writes before homing `axis` with
/// `method` (CiA 402 homing mode: the home position is the position found
/// plus the home offset; here, with the drive's "home reads offset"
/// convention, what 0x6064 reads at the home point): the explicit
/// [axis.homing] home_offset when the configuration has one, else
/// nominal_home_count (so 0x6064 reads the axis's angle from its zero after
/// the homing), else 0. A nominal home beyond INT32 gives 0 (the
/// configuration's travel keeps real axes far inside it).
std::int32_t home_offset_for(const AxisSettings& axis, std::int8_t method);

}  // namespace cia402
