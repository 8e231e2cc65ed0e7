# drive_emulator: the CiA 402 device — axis physics, state machine, modes,
# homing methods, touch probe — and the ds402-drive-emulator program.

ds402_library(NAME drive_emulator)

target_sources(drive_emulator PRIVATE
  # axis physics: configuration, trajectory generator, switches, sensors
  src/axis_config.cpp
  src/motion_profile.cpp
  src/switch_model.cpp
  src/axis.cpp

  # firmware: CiA 402 homing procedure, touch probes, control cycle
  src/homing_engine.cpp
  src/touch_probe.cpp
  src/drive_firmware.cpp

  # CiA 402 device: state machine (transitions 0-16), object dictionary, modes
  src/drive_state_machine.cpp
  src/device_objects.cpp
  src/device_modes.cpp
  src/cia402_device.cpp

  # simulation only: the truth behind the sensors (0x4000), never seen by the firmware
  src/homing_truth.cpp
  src/device_truth.cpp

  # the emulated robot: physics configuration, one CANopen drive per node
  src/physics_config.cpp
  src/emulated_robot.cpp
)

target_link_libraries(drive_emulator PUBLIC ds402::canopen ds402::cia402)

# The program; its default --config is examples/robot.toml, installed to
# share/ds402 beside bin/, else the source tree's.
ds402_program(NAME ds402-drive-emulator
  SOURCES tools/ds402_drive_emulator.cpp
  LIBRARIES ds402::drive_emulator ds402_cli)
if(DS402_INSTALL)
  install(FILES ${PROJECT_SOURCE_DIR}/examples/robot.toml DESTINATION ${CMAKE_INSTALL_DATADIR}/ds402)
endif()

# The drive's EDS (CiA 306) as a freshly powered-on drive of node 1 presents
# itself, written by the program at build time: the objects' types for
# `ds402-master sdo` (config::data_file finds it in the build tree's data/ or
# the installed share/ds402/), and the file other CANopen tools import.
set(DS402_DRIVE_EDS ${DS402_BUILD_DATA_DIR}/ds402-drive.eds)
add_custom_command(OUTPUT ${DS402_DRIVE_EDS}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${DS402_BUILD_DATA_DIR}
  COMMAND ds402-drive-emulator --write-eds ${DS402_DRIVE_EDS}
    --config ${PROJECT_SOURCE_DIR}/examples/robot.toml --log-level warn
  DEPENDS ds402-drive-emulator ${PROJECT_SOURCE_DIR}/examples/robot.toml
  COMMENT "Writing the drive's EDS (ds402-drive-emulator --write-eds)"
  VERBATIM)
add_custom_target(ds402_drive_eds ALL DEPENDS ${DS402_DRIVE_EDS})
if(DS402_INSTALL)
  install(FILES ${DS402_DRIVE_EDS} DESTINATION ${CMAKE_INSTALL_DATADIR}/ds402)
endif()
