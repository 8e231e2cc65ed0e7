#pragma once
// ds402-can play: canplayer's replay of a candump -L log (can-utils canplayer.c),
// the timing part without I/O so that it is tested on its own.
//
// With timestamps (the default) frame i leaves at the log's time of frame i
// minus the log's time of the first frame, counted from the start of each pass
// (canplayer restarts its reference at every loop); a time earlier than the
// previous frame's (an unsorted or merged log) sends at once, never early.
// With -t (ignore timestamps) frame i leaves i * gap after the start, canplayer's
// -g (default 1 ms). Error frames are in logs but no transport sends them; they
// are left out and counted. Every frame goes to the one bus given, whatever
// interface its line names.

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "canopen/frame.hpp"

namespace canopen {

struct PlayStep {
  std::chrono::nanoseconds at{0};  ///< since the start of the pass
  Frame frame;
};

struct PlayScript {
  std::vector<PlayStep> steps;
  std::uint64_t error_frames_skipped = 0;
};

/// Reads a whole candump log (one frame a line; blank lines skipped) into its
/// schedule. Throws std::invalid_argument naming the line number and what is
/// wrong: nothing is sent from a log with one bad line.
PlayScript make_play_script(std::string_view log, bool ignore_timestamps,
                            std::chrono::nanoseconds gap);

}  // namespace canopen
