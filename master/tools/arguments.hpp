#pragma once
// The ds402-master arguments that CLI11's checks cannot read by themselves:
// numbers in decimal or 0x hex, object addresses INDEX[:SUB], node-IDs or axis
// names, node sets, directions.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "cia402/robot_config.hpp"

namespace ds402_master {

/// `text` in `base` (10 also takes 0x hex; 16 takes an optional 0x); nullopt if not a number.
std::optional<std::uint64_t> parse_unsigned(std::string text, int base);

struct ObjectAddress {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
};

/// "6060", "0x6060", "6099:1", "0x6099:0x02": the index in hex, the sub-index decimal (or 0x hex).
std::optional<ObjectAddress> parse_address(const std::string& text);

/// An axis name of `robot` or a node-ID 1..127.
std::optional<std::uint8_t> parse_node(const cia402::RobotSettings& robot, const std::string& text);

/// "1-5" or "1,3,7" (the emulator's --nodes syntax); nullopt if malformed or outside 1..127.
std::optional<std::vector<std::uint8_t>> parse_node_set(const std::string& text);

/// --direction: +1, -1, positive, negative (or + / -).
std::optional<int> parse_direction(const std::string& text);

}  // namespace ds402_master
