# kinematics: FK / IK / Jacobian / error propagation for the paper's 5-DOF robot, on Eigen.
# Stands alone: of the project it uses only the configuration reader (config/),
# never the CANopen libraries.

ds402_library(NAME kinematics)

target_sources(kinematics PRIVATE
  # the core: Eigen only
  src/robot.cpp
  src/forward.cpp
  src/jacobian.cpp
  src/ik.cpp
  src/closed_form_ik.cpp
  src/iterative_ik.cpp
  src/error_propagation.cpp
  src/trajectory.cpp

  # the [kinematics] section of the robot configuration (toml++)
  src/config.cpp
)

target_link_libraries(kinematics
  PUBLIC Eigen3::Eigen
  PUBLIC ds402::config
  PRIVATE fmt::fmt)

ds402_program(NAME ds402-kinematics
  SOURCES tools/ds402_kinematics.cpp
  LIBRARIES ds402::kinematics ds402_cli nlohmann_json::nlohmann_json fmt::fmt)
