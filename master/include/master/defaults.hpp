#pragma once
// Where the master's programs and the GetAbsolutePosition library look for the
// bus when they are told nothing (the robot configuration: config/data_files.hpp).

#include <optional>
#include <string>

#include "cia402/robot_config.hpp"

namespace master {

/// "vcan0" when that SocketCAN interface exists and is up, else "ipc:ds402"
/// (containers and CI have no kernel CAN: README "Bus URIs").
std::string default_bus_uri();

/// The bus to use: `given` (a --bus option or DS402_BUS) if set, else the
/// configuration's [bus] uri, else default_bus_uri().
std::string choose_bus_uri(const std::optional<std::string>& given,
                           const cia402::RobotSettings& robot);

}  // namespace master
