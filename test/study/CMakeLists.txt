ds402_test(NAME test_study LABEL study
  SOURCES test_study.cpp
  LIBRARIES ds402::study)
target_compile_definitions(test_study PRIVATE DS402_EXAMPLE_ROBOT_TOML="${PROJECT_SOURCE_DIR}/examples/robot.toml")
