# The accuracy study (issue 7): library ds402::study and the ds402-study program.

ds402_library(NAME study)

target_sources(study PRIVATE
  src/accuracy_study.cpp
  src/hazard_sweep.cpp
  src/shard.cpp
  src/study_report.cpp
  src/study_rows.cpp
)

target_link_libraries(study
  PUBLIC ds402::drive_emulator ds402::master ds402::kinematics
  PRIVATE fmt::fmt nlohmann_json::nlohmann_json Threads::Threads)

ds402_program(NAME ds402-study
  SOURCES tools/ds402_study.cpp
  LIBRARIES ds402::study ds402_cli fmt::fmt)
