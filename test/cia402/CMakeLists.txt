ds402_test(NAME test_cia402 LABEL cia402
  SOURCES
    test_config_table.cpp
    test_drive_state.cpp
    test_homing_geometry.cpp
    test_homing_method.cpp
    test_robot_config.cpp
  LIBRARIES ds402::cia402)
