#include "progress_display.hpp"

#include <fmt/format.h>
#include <spdlog/details/log_msg.h>
#include <spdlog/sinks/base_sink.h>

#include <algorithm>
#include <mutex>
#include <utility>

namespace ds402_master {

std::string progress_line(const ProgressRow& r) {
  const std::string position =
      r.position_deg ? fmt::format("{:10.4f} deg", *r.position_deg) : std::string(14, ' ');
  const std::string elapsed =
      r.procedure.empty() ? std::string() : fmt::format("{:7.1f} s", r.elapsed.count());
  return fmt::format("{:6} node {:3}  {:16} {:10} {}  switch {:3}  index {:3}  {}", r.axis, r.node,
                     r.procedure.empty() ? "-" : r.procedure, r.phase, position,
                     r.switch_seen ? "yes" : "-", r.index_seen ? "yes" : "-", elapsed);
}

// Keeps the formatted lines until the next redraw prints them above the table.
class ProgressDisplay::LogSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::vector<std::string> take() {
    std::lock_guard<std::mutex> lock(mutex_);
    return std::exchange(lines_, {});
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t formatted;
    formatter_->format(msg, formatted);
    std::string line(formatted.data(), formatted.size());
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r'))
      line.pop_back();
    lines_.push_back(std::move(line));
  }
  void flush_() override {}

 private:
  std::vector<std::string> lines_;
};

ProgressDisplay::ProgressDisplay(master::Master& master, std::vector<std::uint8_t> nodes,
                                 std::FILE* out)
    : master_(master), out_(out), sink_(std::make_shared<LogSink>()) {
  sink_->set_pattern("%H:%M:%S.%e %l %v");
  for (const auto n : nodes) {
    ProgressRow row;
    row.node = n;
    if (const auto* a = master_.robot().axis_by_node(n))
      row.axis = a->name;
    row.phase = "waiting";
    rows_.push_back(row);
  }
}

ProgressDisplay::~ProgressDisplay() { stop(); }

std::shared_ptr<spdlog::sinks::sink> ProgressDisplay::log_sink() { return sink_; }

void ProgressDisplay::start(canopen::Duration period) {
  if (running_)
    return;
  running_ = true;
  period_ = period;
  std::fputs("\x1b[?25l", out_);  // hide the cursor while redrawing
  tick();
}

void ProgressDisplay::stop() {
  if (!running_)
    return;
  running_ = false;
  if (timer_ != 0)
    master_.executor().cancel(timer_);
  timer_ = 0;
  redraw();
  std::fputs("\x1b[?25h", out_);
  std::fflush(out_);
}

void ProgressDisplay::tick() {
  redraw();
  timer_ = master_.executor().schedule_after(period_, [this] {
    timer_ = 0;
    if (running_)
      tick();
  });
}

void ProgressDisplay::redraw() {
  const auto progress = master_.homing_progress();
  for (auto& row : rows_) {
    row.position_deg = master_.position_deg(row.node);
    const auto it = std::find_if(progress.begin(), progress.end(),
                                 [&](const master::HomingProgress& p) { return p.node == row.node; });
    if (it != progress.end()) {
      row.procedure = it->procedure;
      row.phase = it->phase;
      row.switch_seen = row.switch_seen || it->switch_seen;
      row.index_seen = row.index_seen || it->index_seen;
      row.elapsed = it->elapsed;
    }
  }
  std::string text;
  if (drawn_ > 0)
    text += fmt::format("\x1b[{}A", drawn_);  // back to the table's first line
  for (const auto& line : sink_->take())
    text += "\r\x1b[2K" + line + "\n";
  for (const auto& row : rows_)
    text += "\r\x1b[2K" + progress_line(row) + "\n";
  drawn_ = rows_.size();
  std::fwrite(text.data(), 1, text.size(), out_);
  std::fflush(out_);
}

}  // namespace ds402_master
