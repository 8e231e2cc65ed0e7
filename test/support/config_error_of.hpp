#pragma once
// The message of the configuration error a call throws, for tests of the
// robot configuration readers (config/, cia402/robot_config, the emulator's
// physics). Fails the test when nothing is thrown.

#include <string>

#include <catch2/catch.hpp>

#include "config/config_error.hpp"

namespace test_support {

template <class Fn>
std::string config_error_of(Fn&& fn) {
  try {
    fn();
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  FAIL("no config::ConfigError thrown");
  return {};
}

}  // namespace test_support
