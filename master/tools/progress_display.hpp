#pragma once
// The live per-axis homing display of `ds402-master home` and `home-all` on a
// terminal: one line per axis (phase, position at the output, home switch
// seen, index seen, elapsed), redrawn a few times a second in place with ANSI
// escapes (cursor up, erase line). Log lines that come in while it runs are
// printed above the table instead of through it (log_sink()).
//
// Runs on the master's executor thread: start() schedules the redraws on it,
// stop() draws the last state and leaves the cursor below the table. Only the
// program uses it, and only when stdout is a terminal (isatty); otherwise the
// program prints plain log lines, and with --json one document.

#include <spdlog/sinks/sink.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "canopen/executor.hpp"
#include "master/master.hpp"

namespace ds402_master {

/// One line of the table, as progress_line() writes it.
struct ProgressRow {
  std::string axis;
  std::uint8_t node = 0;
  std::string procedure;  ///< empty: not started yet
  std::string phase;      ///< "waiting", or HomingProgress::phase
  std::optional<double> position_deg;
  bool switch_seen = false;
  bool index_seen = false;
  std::chrono::duration<double> elapsed{};
};

/// "x      node   1  touch probe     approach    -12.3456 deg  switch yes  index  -    3.2 s"
std::string progress_line(const ProgressRow& row);

class ProgressDisplay {
 public:
  /// `master` must outlive the display; `out` is the terminal.
  ProgressDisplay(master::Master& master, std::vector<std::uint8_t> nodes, std::FILE* out);
  ~ProgressDisplay();
  ProgressDisplay(const ProgressDisplay&) = delete;
  ProgressDisplay& operator=(const ProgressDisplay&) = delete;

  void start(canopen::Duration period = std::chrono::milliseconds(200));
  void stop();
  /// Add to the logger while the display runs (and silence the terminal's own sink).
  std::shared_ptr<spdlog::sinks::sink> log_sink();

 private:
  class LogSink;
  void tick();
  void redraw();

  master::Master& master_;
  std::FILE* out_;
  std::vector<ProgressRow> rows_;
  std::shared_ptr<LogSink> sink_;
  canopen::Duration period_{};
  canopen::TimerId timer_ = 0;
  std::size_t drawn_ = 0;  // lines of the table on screen
  bool running_ = false;
};

}  // namespace ds402_master
