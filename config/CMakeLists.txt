# config: reading the robot configuration file (TOML) with errors a user can
# act on (file:line: key: what is wrong, what is allowed). One parser and one
# error type for every reader: cia402's robot settings, the emulator's physics
# and the kinematics section. Depends on toml++ and fmt only, so kinematics can
# use it and stay independent of the CANopen libraries.

ds402_library(NAME config)

target_sources(config PRIVATE
  src/config_error.cpp
  src/config_table.cpp
  src/data_files.cpp
  src/read_file.cpp
)

target_link_libraries(config PUBLIC tomlplusplus::tomlplusplus ${CMAKE_DL_LIBS} PRIVATE fmt::fmt)

# data_files.cpp: where a build tree keeps the data files an installed tree has
# in share/ds402 (the source's examples/, the generated EDS in the build's data/).
set(DS402_BUILD_DATA_DIR ${PROJECT_BINARY_DIR}/data CACHE INTERNAL "")
set_source_files_properties(src/data_files.cpp PROPERTIES COMPILE_DEFINITIONS
  "DS402_SOURCE_EXAMPLES_DIR=\"${PROJECT_SOURCE_DIR}/examples\";DS402_BUILD_DATA_DIR=\"${DS402_BUILD_DATA_DIR}\"")

# config/version.hpp: ds402::kVersion, generated from project(VERSION); public
# through this library, which every program links.
configure_file(version/version.hpp.in
  ${CMAKE_CURRENT_BINARY_DIR}/generated/config/version.hpp @ONLY)
target_include_directories(config PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/generated>)
if(DS402_INSTALL)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/generated/config/version.hpp
    DESTINATION ${DS402_INSTALL_INCLUDEDIR}/config)
endif()
