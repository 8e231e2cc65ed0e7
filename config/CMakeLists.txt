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

# config/version.hpp: ds402::kVersion, generated from project(VERSION); public
# through this library, which every program links.
configure_file(version/version.hpp.in
  ${CMAKE_CURRENT_BINARY_DIR}/generated/config/version.hpp @ONLY)
target_include_directories(config PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/generated>)
if(DS402_INSTALL)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/generated/config/version.hpp
    DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/config)
endif()
