#include "master/defaults.hpp"

#include <net/if.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace master {

std::string default_bus_uri() {
  // /sys/class/net/<if>/flags holds the interface flags in hex ("0xc1").
  std::ifstream flags("/sys/class/net/vcan0/flags");
  std::string text;
  if (flags >> text) {
    try {
      if ((std::stoul(text, nullptr, 16) & IFF_UP) != 0)
        return "vcan0";
    } catch (const std::exception&) {
      // unreadable flags: treat as down
    }
  }
  return "ipc:ds402";
}

std::string choose_bus_uri(const std::optional<std::string>& given,
                           const cia402::RobotSettings& robot) {
  if (given && !given->empty())
    return *given;
  if (!robot.bus_uri.empty())
    return robot.bus_uri;
  return default_bus_uri();
}

}  // namespace master
