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
  LIBRARIES ds402::drive_emulator CLI11::CLI11)
target_compile_definitions(ds402-drive-emulator PRIVATE
  DS402_SOURCE_ROBOT_TOML="${PROJECT_SOURCE_DIR}/examples/robot.toml")
if(DS402_INSTALL)
  install(FILES ${PROJECT_SOURCE_DIR}/examples/robot.toml DESTINATION ${CMAKE_INSTALL_DATADIR}/ds402)
endif()
