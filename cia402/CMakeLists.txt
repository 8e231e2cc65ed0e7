# cia402: the words of the CiA 402 drive profile (IEC 61800-7-201/-301) that the
# drive emulator and the master both derive from: object indices, controlword
# commands and statusword bits, drive states, the homing method table, touch
# probe and digital input bits, device and homing error codes; and the robot
# configuration's shared part (axes, node-IDs, homing settings). It does not
# depend on the CiA 301 stack (canopen/), nor canopen on it.

ds402_library(NAME cia402)

target_sources(cia402 PRIVATE
  src/axis_physics.cpp
  src/drive_state.cpp
  src/homing_geometry.cpp
  src/robot_config.cpp
  src/homing_errors.cpp
  src/homing_method.cpp
)

target_link_libraries(cia402 PUBLIC ds402::config PRIVATE fmt::fmt)
