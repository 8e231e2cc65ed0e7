#pragma once
// A homing trace (`ds402-master home AXIS --trace FILE`, `home-all --trace
// FILE`): what the drives tell the master on the bus while they home, sample by
// sample, written as CSV and drawn like the CiA 402 homing diagrams (position
// over time with the homing phases shaded, the home switch and the latch in a
// strip below).
//
// Source: the bus only, no SDO polling while the axes move. One sample per
// TPDO of a traced drive that the master's process image receives
// (process_image.hpp: TPDO1-4 as bring-up configures them, 0x6041 statusword
// in each, with 0x6061, 0x6064, 0x60FD, 0x606C; event driven on change with a
// 1 ms inhibit time, and every 100 ms), stamped with the executor's time at
// reception; each sample holds the image's latest value of every object.
// After the homing, by SDO: 0x607C, and 0x2000:8 / :4 / :5 (the drive's
// latched home and switch edge E, raw encoder counts) where the drive has them.
//
// The latch. The drive sets its home where it latches (CiA 402 homing mode:
// the home position is the position found plus the home offset 0x607C), so
// 0x6064 steps there from the frame it had to the homed one. The trace finds
// that step as the one sample, after the homing started, where 0x6064 moved by
// more than the velocity explains: |dp - v dt| > kRebaseThreshold, v the mean
// of 0x606C at both samples, the largest such step of the homing. Positions
// before it are also given in the homed frame (shifted by the step less v dt),
// so the curve is continuous. A homing that starts in its own homed frame
// within the threshold (an axis homed already, re-homed on the same index)
// shows no step, needs no shift and has no latch row; the CSV's event column
// says so. The touch-probe status 0x60B9/0x60BA is not in this PDO map (TPDO3
// carries 0x60FD, which the master's touch-probe homing watches), so a
// touch-probe homing shows its latch only as the re-base of its method 37.
//
// Phases from the statusword in homing mode (0x6061 = 6; CiA 402 homing mode,
// bits 13 homing error, 12 homing attained, 10 target reached; docs/HOMING.md
// "Homing status bits"): 0,0,0 "in progress"; 0,0,1 "not started"
// (or interrupted); 0,1,0 "attained (moving)"; 0,1,1 "attained"; 1,x,0 "error
// (moving)"; 1,x,1 "error". In another mode: "mode N".

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "canopen/time.hpp"
#include "master/master.hpp"

namespace master {

/// A step of 0x6064 this much larger than the motion the velocity explains is
/// the drive's re-base at the latch (counts; a quarter of the paper's index
/// period): far above what the velocity misses between two samples (all of
/// the motion at full search speed over the 1 ms inhibit time is 80 counts),
/// below the step of a first homing after power-on (0x6064 counts from where
/// the drive powered up, degrees from home).
inline constexpr double kRebaseThreshold = 4000.0;

struct HomingTraceSample {
  double time_ms = 0.0;              ///< since the trace started (the homing's start)
  std::uint8_t node = 0;
  std::uint8_t tpdo = 0;             ///< the drive TPDO (1..4) that brought it
  std::uint16_t statusword = 0;      ///< 0x6041
  std::int8_t mode_display = 0;      ///< 0x6061
  std::int32_t position = 0;         ///< 0x6064 as received, counts
  std::int32_t velocity = 0;         ///< 0x606C, counts/s
  std::uint32_t digital_inputs = 0;  ///< 0x60FD
  double position_homed = 0.0;       ///< 0x6064 in the homed frame (see the header), counts
  std::string events;                ///< what changed at this sample, "; "-separated
};

struct HomingTraceAxis {
  std::uint8_t node = 0;
  std::string axis;
  double counts_per_degree = 1.0;
  std::int32_t home_offset = 0;  ///< 0x607C after the homing: what the home reads
  /// 0x2000:5 - :4 + 0x607C: the latched switch edge E in the homed frame,
  /// where the drive has it (for a switch-only method E is the home itself).
  std::optional<std::int32_t> edge_homed;
  std::optional<double> latch_ms;  ///< the re-base (see the header)
  double rebase_counts = 0.0;      ///< its step, dp - v dt
};

struct HomingTrace {
  std::vector<HomingTraceSample> samples;  ///< in time order, all traced axes
  std::vector<HomingTraceAxis> axes;
};

/// The phase words of the header for a statusword and mode display.
std::string homing_phase(std::uint16_t statusword, std::int8_t mode_display);

/// Finds each axis's latch and the homed-frame positions, and fills the
/// samples' events (switch on / off, limit switches, latch, bits 10, 12, 13
/// rising and falling). `trace.axes` must list the traced nodes.
void analyse_homing_trace(HomingTrace& trace);

/// Records from construction on; all calls on the executor's thread.
class HomingTraceRecorder {
 public:
  HomingTraceRecorder(Master& master, std::vector<std::uint8_t> nodes);
  ~HomingTraceRecorder();
  HomingTraceRecorder(const HomingTraceRecorder&) = delete;
  HomingTraceRecorder& operator=(const HomingTraceRecorder&) = delete;

  /// Stops recording, reads 0x607C and 0x2000 by SDO (see the header),
  /// analyses (analyse_homing_trace) and gives the trace. A failed read leaves
  /// that value out; it never fails the trace.
  void finish(std::function<void(HomingTrace)> done);

 private:
  struct State;
  std::shared_ptr<State> state_;
};

/// One row per sample; the header names each column with its unit.
std::string homing_trace_csv(const HomingTrace& trace);

/// The gnuplot script that draws `trace` into `png_path`: one panel pair per
/// axis, its data inline (the CSV's values; `csv_path` is named in its first line).
std::string homing_trace_gnuplot(const HomingTrace& trace, const std::string& csv_path,
                                 const std::string& png_path);

/// Writes FILE (the CSV), FILE's .png (FILE with the extension .png) and the
/// script FILE's .gp, and runs gnuplot; nullopt on success, else what went
/// wrong and what to do (the CSV is written even without gnuplot).
std::optional<std::string> write_homing_trace(const HomingTrace& trace, const std::string& csv_path);

/// FILE's .png for --trace FILE.
std::string homing_trace_png_path(const std::string& csv_path);

/// What is wrong with --trace FILE before anything moves (FILE names the .png
/// itself, or its folder does not exist), else "" (a CLI11 validator's answer).
std::string homing_trace_path_problem(const std::string& csv_path);

}  // namespace master
