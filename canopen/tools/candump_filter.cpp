#include "candump_filter.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <stdexcept>

namespace canopen {

namespace {

constexpr std::string_view kForms =
    "filters are <can_id>:<can_mask> (pass matching), <can_id>~<can_mask> (pass the others), "
    "#<error_mask> (error frames) or j (join: all must pass), hex, e.g. ipc:demo,580:780,#FFFFFFFF";

std::optional<std::uint32_t> hex32(std::string_view text) {
  std::uint32_t value = 0;
  if (text.empty() || text.size() > 8)
    return std::nullopt;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), value, 16);
  if (ec != std::errc{} || p != text.data() + text.size())
    return std::nullopt;
  return value;
}

Filter parse_filter(std::string_view text, std::size_t separator) {
  const auto bad = [&](std::string_view what) {
    return std::invalid_argument(fmt::format("bad filter '{}': {}; {}", text, what, kForms));
  };
  const auto id = hex32(text.substr(0, separator));
  const auto mask = hex32(text.substr(separator + 1));
  if (!id)
    throw bad("the can_id is not 1-8 hex digits");
  if (!mask)
    throw bad("the can_mask is not 1-8 hex digits");
  Filter f;
  // candump.c: an id of 8 digits is extended (it sets CAN_EFF_FLAG in can_id).
  const std::uint32_t can_id = *id | (separator == 8 ? kCanEffFlag : 0);
  const std::uint32_t can_mask = *mask & ~kCanErrFlag;
  f.id = can_id & kExtendedIdMask;
  f.mask = can_mask & kExtendedIdMask;
  f.match_extended = (can_mask & kCanEffFlag) != 0;
  f.extended = (can_id & kCanEffFlag) != 0;
  f.match_remote = (can_mask & kCanRtrFlag) != 0;
  f.remote = (can_id & kCanRtrFlag) != 0;
  f.inverted = text[separator] == '~';
  return f;
}

}  // namespace

bool CandumpArgument::passes(const Frame& frame) const {
  if (frame.is_error())
    return error_mask && (frame.id & *error_mask) != 0;
  if (filters.empty())
    return true;
  const auto hit = [&](const Filter& f) { return f.matches(frame); };
  return join ? std::all_of(filters.begin(), filters.end(), hit)
              : std::any_of(filters.begin(), filters.end(), hit);
}

CandumpArgument parse_candump_argument(std::string_view text) {
  CandumpArgument out;
  const auto comma = text.find(',');
  out.uri = std::string(text.substr(0, comma));
  if (comma == std::string_view::npos)
    return out;
  std::string_view rest = text.substr(comma + 1);
  for (;;) {
    const auto next = rest.find(',');
    const std::string_view item = rest.substr(0, next);
    if (item.empty()) {
      throw std::invalid_argument(
          fmt::format("empty filter in '{}' (two ',' in a row, or a trailing ','); {}", text, kForms));
    }
    if (item == "j" || item == "J") {
      out.join = true;
    } else if (item.front() == '#') {
      const auto mask = hex32(item.substr(1));
      if (!mask) {
        throw std::invalid_argument(
            fmt::format("bad error filter '{}': the error_mask is not 1-8 hex digits; {}", item, kForms));
      }
      out.error_mask = *mask & ~kCanErrFlag;
    } else if (const auto sep = item.find_first_of(":~"); sep != std::string_view::npos) {
      out.filters.push_back(parse_filter(item, sep));
    } else {
      throw std::invalid_argument(fmt::format("bad filter '{}': no ':' or '~'; {}", item, kForms));
    }
    if (next == std::string_view::npos)
      break;
    rest = rest.substr(next + 1);
  }
  return out;
}

}  // namespace canopen
