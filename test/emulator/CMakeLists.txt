# emulator tests: axis physics, homing procedure, touch probes

ds402_test(NAME test_emulator LABEL emulator
  SOURCES
    test_axis.cpp
    test_homing.cpp
    test_touch_probe.cpp
    test_drive_state_machine.cpp
    test_cia402_device.cpp
    test_cia402_device_homing.cpp
    test_truth_object.cpp
  LIBRARIES ds402::drive_emulator)

# the emulated robot: physics configuration, drives on a sim: bus seen by a plain master
ds402_test(NAME test_emulated_robot LABEL emulator
  SOURCES
    test_physics_config.cpp
    test_emulated_robot.cpp
    test_truth_on_bus.cpp
  LIBRARIES ds402::drive_emulator)
target_compile_definitions(test_emulated_robot PRIVATE
  DS402_EXAMPLE_ROBOT_TOML="${PROJECT_SOURCE_DIR}/examples/robot.toml")
