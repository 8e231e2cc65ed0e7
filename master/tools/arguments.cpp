#include "arguments.hpp"

#include <charconv>

#include "master/homing_plan.hpp"

namespace ds402_master {

std::optional<std::uint64_t> parse_unsigned(std::string text, int base) {
  if (base == 16 && (text.rfind("0x", 0) == 0 || text.rfind("0X", 0) == 0))
    text = text.substr(2);
  if (base == 10 && (text.rfind("0x", 0) == 0 || text.rfind("0X", 0) == 0)) {
    text = text.substr(2);
    base = 16;
  }
  std::uint64_t v = 0;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), v, base);
  if (text.empty() || ec != std::errc{} || p != text.data() + text.size())
    return std::nullopt;
  return v;
}

std::optional<ObjectAddress> parse_address(const std::string& text) {
  const auto colon = text.find(':');
  const auto index = parse_unsigned(text.substr(0, colon), 16);
  if (!index || *index > 0xFFFF)
    return std::nullopt;
  std::uint64_t sub = 0;
  if (colon != std::string::npos) {
    const auto s = parse_unsigned(text.substr(colon + 1), 10);
    if (!s || *s > 0xFF)
      return std::nullopt;
    sub = *s;
  }
  return ObjectAddress{static_cast<std::uint16_t>(*index), static_cast<std::uint8_t>(sub)};
}

std::optional<std::uint8_t> parse_node(const cia402::RobotSettings& robot,
                                       const std::string& text) {
  if (const auto* a = master::find_axis(robot, text))
    return a->node;
  const auto v = parse_unsigned(text, 10);
  if (!v || *v < 1 || *v > 127)
    return std::nullopt;
  return static_cast<std::uint8_t>(*v);
}

std::optional<std::vector<std::uint8_t>> parse_node_set(const std::string& text) {
  std::vector<std::uint8_t> nodes;
  std::string part;
  const auto flush = [&]() -> bool {
    if (part.empty())
      return false;
    const auto dash = part.find('-');
    const auto lo = parse_unsigned(part.substr(0, dash), 10);
    const auto hi = dash == std::string::npos ? lo : parse_unsigned(part.substr(dash + 1), 10);
    if (!lo || !hi || *lo < 1 || *hi > 127 || *lo > *hi)
      return false;
    for (auto n = *lo; n <= *hi; ++n)
      nodes.push_back(static_cast<std::uint8_t>(n));
    part.clear();
    return true;
  };
  for (const char ch : text + ",") {
    if (ch == ',') {
      if (!flush())
        return std::nullopt;
    } else {
      part.push_back(ch);
    }
  }
  return nodes;
}

std::optional<int> parse_direction(const std::string& text) {
  if (text == "+1" || text == "1" || text == "+" || text == "positive")
    return 1;
  if (text == "-1" || text == "-" || text == "negative")
    return -1;
  return std::nullopt;
}

}  // namespace ds402_master
