#pragma once
// The configuration reader moved to its own library (config/config_table.hpp,
// ds402::config) so that kinematics shares it. This header keeps the old
// spelling for study/tools/ds402_study.cpp until that file names config::
// itself; new code includes config/config_table.hpp.

#include "config/config_table.hpp"

namespace cia402 {
using config::ConfigError;
using config::ConfigTable;
using config::parse_config_file;
using config::parse_config_string;
}  // namespace cia402
