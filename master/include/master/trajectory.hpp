#pragma once
// The paper's experiment (Tables IV/V, errors in VI/VII): the homed robot is
// commanded to the points of its trajectory and, at each point, where the
// drives believe the tool is is compared with where it should be and, on the
// emulator, with where it really is.
//
// For each requested point of kinematics::paper_trajectory(), in order:
//   1. joint targets: IK (closed form, position + tool pitch, the branch
//      nearest the seed) of the point's tool point FK(q_table); it must give
//      the table's joints back (within 1e-9 rad), else the run fails
//      (BadArgument). The seed is the table's joints, which supply what the
//      tool point cannot fix: wrist roll q5, and q1 at P10, whose tool point
//      lies on the base axis (x = y = 0). Joint i is the i-th [[axis]] of the configuration; its target
//      is round(degrees(q_i) * counts per output degree) in 0x6064's frame
//      (the inverse of AxisSettings::degrees_of, which GetAbsolutePosition uses);
//   2. one coordinated move of all axes (Master::move, profile position, or
//      Master::move_cyclic, cyclic synchronous position on SYNC), which ends
//      when every axis reports target reached;
//   3. the joints read: 0x6064 by SDO once every axis has arrived (the TPDO
//      image may lag a frame behind on a loaded bus), in radians by
//      degrees_of (what GetAbsolutePosition returns from the same object);
//   4. the truth, by SDO, where the drive has it: 0x4000:1 the true output
//      angle (rad; its origin is the configured axis zero, which is the
//      kinematic joint zero of the paper's robot), 0x4000:4 the homing error
//      (counts, believed - true) and 0x4000:7 (bit 0: sub 4 meaningful).
//      A drive without 0x4000 (SDO abort 0x0602'0000, a real drive or the
//      emulator's --no-truth) makes the truth unavailable for the run: the
//      report then has nominal and believed only, and says so.
// Per point: nominal = FK(q_nominal), believed = FK(q_read), true =
// FK(q_true); error = true - nominal (what the paper measures); positioning =
// believed - nominal (how far the drives stand from the commanded point by
// their own encoders: target rounding and the 0x6067 window).
//
// Before the first move every axis must be homed (statusword bit 15, or mode
// 6 with bits 13,12 = 0,1; statusword_homed()), else the run fails at once.
// The run uses only Master's public operations, so it runs on any executor
// (the programs' real time, the tests' and the study's virtual time).

#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "kinematics/robot.hpp"
#include "kinematics/types.hpp"
#include "master/failure.hpp"
#include "master/master.hpp"
#include "master/motion.hpp"

namespace master {

enum class MotionMode : std::uint8_t {
  ProfilePosition,            ///< CiA 402 mode 1, one synchronized set-point per point
  CyclicSynchronousPosition,  ///< CiA 402 mode 8, targets on SYNC (motion.hpp)
};
std::string_view to_string(MotionMode mode);

struct TrajectoryOptions {
  /// Names of kinematics::paper_trajectory() points, in the order to visit; empty: HOME..P10.
  std::vector<std::string> points;
  MotionMode mode = MotionMode::ProfilePosition;
  canopen::Duration cycle = std::chrono::milliseconds(2);  ///< SYNC period (cyclic mode)
  /// Read 0x4000 (false: behave as for a drive without it).
  bool read_truth = true;
};

/// "HOME,P1-P5,P10" -> {"HOME", "P1", ..., "P5", "P10"}: names and ranges of
/// the paper's points. Throws std::invalid_argument naming the bad part.
std::vector<std::string> parse_point_list(std::string_view text);

struct TrajectoryAxis {
  std::uint8_t node = 0;
  std::string axis;
  std::int32_t target_counts = 0;    ///< 0x607A commanded
  std::int32_t position_counts = 0;  ///< 0x6064 after arrival
  double nominal_rad = 0.0;
  double believed_rad = 0.0;
  std::optional<double> true_rad;             ///< 0x4000:1
  std::optional<double> homing_error_counts;  ///< 0x4000:4 when 0x4000:7 bit 0
};

struct TrajectoryPointReport {
  std::string name;
  std::vector<TrajectoryAxis> axes;
  kinematics::Position nominal = kinematics::Position::Zero();
  kinematics::Position believed = kinematics::Position::Zero();
  std::optional<kinematics::Position> truth;
  /// true - nominal (robot unit); set with truth.
  std::optional<kinematics::Position> error;
  kinematics::Position positioning = kinematics::Position::Zero();  ///< believed - nominal
  /// Bound of |positioning| from each drive's 0x6067 window plus half a count
  /// of target rounding, through the Jacobian's columns (robot unit).
  double tolerance = 0.0;
  MoveReport move;
};

struct TrajectoryReport {
  MotionMode mode = MotionMode::ProfilePosition;
  kinematics::LengthUnit unit = kinematics::LengthUnit::Inch;
  std::vector<TrajectoryPointReport> points;
  bool truth_available = false;
  std::string truth_note;  ///< why the truth is unavailable
  Failure failure;
  canopen::Duration duration{};

  bool complete() const { return !failure; }
  double millimetres_per_unit() const { return kinematics::millimetres_per(unit); }
  /// Largest |error| (mm) and its point; 0 / "" without truth.
  double worst_error_mm() const;
  std::string worst_error_point() const;
  double worst_positioning_mm() const;
  double worst_tolerance_mm() const;
};

/// Runs the trajectory on `master` (brought up, homed). `done` comes once, on
/// the executor's thread. `master` must outlive the run.
void run_trajectory(Master& master, const kinematics::Robot& robot, TrajectoryOptions options,
                    std::function<void(const TrajectoryReport&)> done);

}  // namespace master
