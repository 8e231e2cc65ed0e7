# config: reading the robot configuration file (TOML) with errors a user can
# act on (file:line: key: what is wrong, what is allowed). One parser and one
# error type for every reader: cia402's robot settings, the emulator's physics
# and the kinematics section. Depends on toml++ and fmt only, so kinematics can
# use it and stay independent of the CANopen libraries.

ds402_library(NAME config)

target_sources(config PRIVATE
  src/config_error.cpp
  src/config_table.cpp
)

target_link_libraries(config PUBLIC tomlplusplus::tomlplusplus PRIVATE fmt::fmt)
