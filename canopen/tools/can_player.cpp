#include "can_player.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

#include "canopen/candump_format.hpp"

namespace canopen {

PlayScript make_play_script(std::string_view log, bool ignore_timestamps,
                            std::chrono::nanoseconds gap) {
  PlayScript script;
  std::chrono::nanoseconds first{0};
  std::chrono::nanoseconds previous{0};
  std::size_t number = 0;
  while (!log.empty()) {
    const auto end = log.find('\n');
    std::string_view line = log.substr(0, end);
    log = end == std::string_view::npos ? std::string_view{} : log.substr(end + 1);
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string_view::npos)
      continue;
    CandumpLogLine parsed;
    try {
      parsed = parse_candump_log(line);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("line {}: {}", number, e.what()));
    }
    if (parsed.frame.is_error()) {
      ++script.error_frames_skipped;
      continue;
    }
    std::chrono::nanoseconds at{0};
    if (ignore_timestamps) {
      at = gap * static_cast<std::int64_t>(script.steps.size());
    } else {
      if (script.steps.empty())
        first = parsed.timestamp;
      at = std::max(parsed.timestamp - first, previous);
      previous = at;
    }
    script.steps.push_back({at, parsed.frame});
  }
  return script;
}

}  // namespace canopen
