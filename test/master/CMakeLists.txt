# master tests: the arithmetic and tables (no bus), the master against the
# emulated robot on SimExecutor + SimBus (virtual time), and libgetabspos.so
# loaded with dlopen against the emulated robot on an ipc: hub (real time).

ds402_test(NAME test_master LABEL master
  SOURCES
    test_homing_plan.cpp
    test_master.cpp
    test_faults.cpp
    test_connection_loss.cpp
    test_probe_homing.cpp
    test_progress_display.cpp
    test_sdo_value.cpp
    test_motion.cpp
    test_trajectory.cpp
    test_homing_trace.cpp
    test_event_driven.cpp
    test_lss_configure.cpp
  LIBRARIES master_cli ds402::drive_emulator ${CMAKE_DL_LIBS})
target_compile_definitions(test_master PRIVATE
  DS402_EXAMPLE_ROBOT_TOML="${PROJECT_SOURCE_DIR}/examples/robot.toml")

# libgetabspos.so dlopen'ed against the emulated robot on an ipc: hub (real
# time, its own thread): an executable of its own, which the ThreadSanitizer
# stage of .ci/run builds without the rest of the master's tests.
ds402_test(NAME test_getabspos LABEL master
  SOURCES test_getabspos.cpp
  LIBRARIES ds402::master ds402::drive_emulator ${CMAKE_DL_LIBS})
add_dependencies(test_getabspos getabspos)
target_compile_definitions(test_getabspos PRIVATE
  DS402_EXAMPLE_ROBOT_TOML="${PROJECT_SOURCE_DIR}/examples/robot.toml"
  DS402_GETABSPOS_PATH="$<TARGET_FILE:getabspos>")

# PLCopen homing function blocks (master/include/master/plcopen) on the sim bus.
ds402_test(NAME test_plcopen LABEL master
  SOURCES test_plcopen.cpp
  LIBRARIES ds402::master ds402::drive_emulator)
target_compile_definitions(test_plcopen PRIVATE
  DS402_EXAMPLE_ROBOT_TOML="${PROJECT_SOURCE_DIR}/examples/robot.toml")
