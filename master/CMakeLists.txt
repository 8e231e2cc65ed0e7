# master: bring-up, homing sequencer, position read-out, the ds402-master
# program, and the GetAbsolutePosition shared library (C ABI).

ds402_library(NAME master)

target_sources(master PRIVATE
  src/process_image.cpp
  src/drive_errors.cpp
  src/homing_plan.cpp
  src/master.cpp
  src/bring_up.cpp
  src/homing.cpp
  src/probe_homing.cpp
  src/motion.cpp
  src/motion_cyclic.cpp
  src/trajectory.cpp
  src/gnuplot.cpp
  src/homing_trace.cpp
  src/lss_configure.cpp
)

# PLCopen homing function blocks (Part 1 MC_Home, Part 5 procedures): plcopen/README.md.
target_sources(master PRIVATE
  src/plcopen/types.cpp
  src/plcopen/axis.cpp
  src/plcopen/steps.cpp
  src/plcopen/procedures.cpp
  src/plcopen/admin.cpp
)

target_link_libraries(master
  PUBLIC ds402::canopen ds402::cia402 ds402::kinematics
  PRIVATE fmt::fmt)

target_sources(master PRIVATE src/defaults.cpp)

# The ds402-master program as a library that the tests link too: one file per
# subcommand (tools/commands/), what they share (context, arguments, the SDO
# value's text), and the thin main of tools/ds402_master.cpp. Not installed.
add_library(master_cli STATIC
  tools/master_cli.cpp
  tools/context.cpp
  tools/arguments.cpp
  tools/sdo_value.cpp
  tools/progress_display.cpp
  tools/plcopen_command.cpp
  tools/trajectory_command.cpp
  tools/commands/readings.cpp
  tools/commands/homing_run.cpp
  tools/commands/scan.cpp
  tools/commands/status.cpp
  tools/commands/home.cpp
  tools/commands/home_all.cpp
  tools/commands/positions.cpp
  tools/commands/sdo.cpp
  tools/commands/nmt.cpp
  tools/commands/accuracy.cpp
  tools/commands/trajectory.cpp
  tools/commands/move.cpp
  tools/commands/lss.cpp)
target_include_directories(master_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools)
target_link_libraries(master_cli
  PUBLIC ds402::master ds402_cli CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt spdlog::spdlog)
ds402_warnings(master_cli)

ds402_program(NAME ds402-master
  SOURCES tools/ds402_master.cpp
  LIBRARIES master_cli)

# libgetabspos.so: the paper's GetAbsolutePosition DLL for Linux. C ABI; only
# GetAbsolutePosition is exported (hidden visibility for our code, and a
# version script for everything linked in statically).
add_library(getabspos SHARED src/getabspos.cpp)
add_library(ds402::getabspos ALIAS getabspos)
target_include_directories(getabspos PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${DS402_INSTALL_INCLUDEDIR}>)
target_link_libraries(getabspos PRIVATE ds402::master Threads::Threads)
target_compile_definitions(getabspos PRIVATE GETABSPOSITION_EXPORTS)
set_target_properties(getabspos PROPERTIES
  C_VISIBILITY_PRESET hidden
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR})
target_link_options(getabspos PRIVATE
  "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/src/getabspos.map"
  "LINKER:--no-undefined")
set_property(TARGET getabspos APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/getabspos.map)
ds402_warnings(getabspos)
# The library keeps the paper's name, libgetabspos.so (a CNC controller loads
# it by that name, Fig. 8), not the ds402_ prefix of the others.
if(DS402_INSTALL)
  install(TARGETS getabspos EXPORT ds402Targets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
