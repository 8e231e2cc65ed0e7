# cia402: the words of the CiA 402 drive profile (object indices, controlword,
# statusword, drive states), shared by the drive emulator and the master. It
# lives beside the CiA 301 stack as CANopenNode keeps its profiles (304/, 305/)
# beside 301/; the canopen library itself does not depend on it.

ds402_library(NAME cia402)

target_sources(cia402 PRIVATE
  src/drive_state.cpp
  src/config_table.cpp
  src/robot_config.cpp
  src/homing_errors.cpp
)

target_link_libraries(cia402 PUBLIC tomlplusplus::tomlplusplus PRIVATE fmt::fmt)
