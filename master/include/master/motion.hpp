#pragma once
// Moving several axes together, so that they start together and arrive
// together (a coordinated joint-space move of the robot).
//
// Profile position (Master::move, CiA 402 mode 1, IEC 61800-7-201 §6.3):
//   per axis, in parallel: 0x6060 = 1 and 0x6061 = 1 seen in TPDO1; 0x607A
//   target, 0x6081 profile velocity, 0x6083 / 0x6084 profile acceleration /
//   deceleration by SDO; Operation enabled with controlword 0x0F. Once every
//   axis is ready, the new set-point edge (controlword 0x0F -> 0x3F: bit 4 new
//   set-point with bit 5 change set immediately, absolute) goes to every axis
//   at once, in one burst of the drives' RPDO1 (default map: 0x6040, 0x6060 =
//   1; COB-ID 0x200 + n), which a drive acts on at its next control cycle;
//   on set-point acknowledge (statusword bit 12, TPDO) bit 4 is cleared again
//   by SDO (0x0F), and the axis has arrived when a TPDO shows bit 12 = 0 and
//   bit 10 target reached = 1 (|0x607A - 0x6064| <= 0x6067 at rest).
//
//   Synchronisation: with distances D_i, the common normalised profile has
//   velocity v = min_i(V_i / D_i) and acceleration a = min_i(A_i / D_i) (V_i,
//   A_i each axis's limits); axis i gets v D_i and a D_i for 0x6081 and
//   0x6083 = 0x6084. All trapezoids then have the same time shape (T = 1/v +
//   v/a), so the axes arrive together, the slowest at its limits. An axis
//   already at its target gets no set-point (it has arrived; its bit 10
//   would not change) and no arrival time.
//
// Cyclic synchronous position (Master::move_cyclic, mode 8, §6.6): see
// CyclicMoveRequest.
//
// Both end exactly once through their callback; the drives are left in
// Operation enabled, in the move's mode, standing at the target.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "canopen/time.hpp"
#include "master/failure.hpp"

namespace master {

struct AxisMoveTarget {
  std::uint8_t node = 0;
  std::int32_t target = 0;  ///< 0x607A, counts (absolute, 0x6064's frame)
  /// Limits of this axis (counts/s, counts/s²); 0: the configuration's
  /// homing speeds (0x6099:1, 0x609A) stand in.
  double max_velocity = 0.0;
  double max_acceleration = 0.0;
};

struct MoveRequest {
  std::vector<AxisMoveTarget> axes;
  /// Whole move, from the first SDO to the last arrival; default: twice the
  /// profile's duration plus 2 s.
  std::optional<canopen::Duration> timeout;
};

/// Cyclic synchronous position: the master produces SYNC every `cycle`
/// (COB-ID 0x080, CiA 301 §7.2.5) and, before each SYNC, sends every drive its
/// next interpolated 0x607A in the drive's RPDO2 (0x300 + n: 0x6040
/// controlword, 0x607A target position). The run sets RPDO2's transmission
/// type (0x1401:02) to 1, synchronous (CiA 301 §7.2.2.2: the data received
/// acts at the next SYNC), and TPDO2 (0x1801:02, position) to 1 and TPDO4
/// (0x1803:02, velocity) to 2 (every second SYNC), so that five moving axes
/// fit the bus; all three go back to 255 (event driven) at the end. SYNC runs
/// until every axis stands within 0x6067 of its target. Interpolation
/// in joint space: every axis follows s(t) = 10 t^3 - 15 t^4 + 6 t^5 of the
/// same duration (zero velocity and acceleration at both ends), the duration
/// chosen so that no axis exceeds its velocity or acceleration limit.
struct CyclicMoveRequest {
  std::vector<AxisMoveTarget> axes;
  canopen::Duration cycle = std::chrono::milliseconds(2);
  std::optional<canopen::Duration> timeout;
};

struct AxisMoveReport {
  std::uint8_t node = 0;
  std::string axis;
  std::int32_t start = 0;   ///< 0x6064 before the move
  std::int32_t target = 0;  ///< 0x607A
  double velocity = 0.0;     ///< 0x6081 written (pp), counts/s
  double acceleration = 0.0;  ///< 0x6083 = 0x6084 written (pp), counts/s²
  /// pp: from the set-point edges sent to the TPDO that showed this axis's
  /// set-point acknowledge; csp: 0 (every axis follows the same SYNCs).
  std::optional<canopen::Duration> started;
  /// From the first set-point edge sent (pp) or the first SYNC (csp) to the
  /// TPDO that showed arrival (bit 10 in pp; in csp 0x6064 within 0x6067 of
  /// the final target and 0x606C = 0).
  std::optional<canopen::Duration> arrival;
  std::int32_t position = 0;  ///< 0x6064 at arrival (TPDO image)
};

struct MoveReport {
  std::vector<AxisMoveReport> axes;
  Failure failure;
  canopen::Duration duration{};  ///< whole run
  /// Latest minus earliest start and arrival (of the axes that moved), as
  /// seen in TPDOs (control cycle, TPDO inhibit time and bus load).
  canopen::Duration start_spread{};
  canopen::Duration arrival_spread{};
  /// The profile's planned duration (the same for every axis).
  canopen::Duration planned{};
  bool complete() const { return !failure; }
};

/// The common time shape of a profile-position move (see the header comment):
/// per axis 0x6081 and 0x6083 for the distances `distances` (counts, any sign)
/// and the limits `max_velocity`, `max_acceleration` (> 0 each).
struct SynchronizedProfile {
  std::vector<double> velocity;
  std::vector<double> acceleration;
  double duration_s = 0.0;  ///< trapezoid (or triangle) duration, the same for every axis
};
SynchronizedProfile synchronized_profile(const std::vector<double>& distances,
                                         const std::vector<double>& max_velocity,
                                         const std::vector<double>& max_acceleration);

/// The quintic blend s(u) = 10 u^3 - 15 u^4 + 6 u^5, u = t / T in [0, 1]
/// (clamped); s(0) = 0, s(1) = 1, s' and s'' zero at both ends.
double quintic_blend(double u);
/// The shortest T for which the blend of `distances` respects the limits:
/// max |s'| = 1.875 / T, max |s''| = 10 / sqrt(3) / T^2 (in units of D).
double quintic_duration(const std::vector<double>& distances,
                        const std::vector<double>& max_velocity,
                        const std::vector<double>& max_acceleration);

}  // namespace master
