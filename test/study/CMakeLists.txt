ds402_test(NAME test_study LABEL study
  SOURCES test_study.cpp
  LIBRARIES ds402::study)
target_compile_definitions(test_study PRIVATE DS402_EXAMPLE_ROBOT_TOML="${PROJECT_SOURCE_DIR}/examples/robot.toml")

# ds402-study --shard and merge (issue 18, point 4): three shards merged are
# byte for byte one run; the merge's refusals.
add_test(NAME "study: three shards merged are byte for byte one run, and merge refuses shards that do not belong together"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/shard_merge.sh $<TARGET_FILE:ds402-study>
    ${PROJECT_SOURCE_DIR}/examples/robot.toml)
set_tests_properties("study: three shards merged are byte for byte one run, and merge refuses shards that do not belong together"
  PROPERTIES LABELS study TIMEOUT 300)

# examples/study-parallel.sh (issue 18, point 5): two shards under GNU parallel, merged.
add_test(NAME "study: examples/study-parallel.sh runs two shards under GNU parallel and merges them"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/study_parallel.sh ${PROJECT_SOURCE_DIR}/examples/study-parallel.sh
    $<TARGET_FILE:ds402-study> ${PROJECT_SOURCE_DIR}/examples/robot.toml)
set_tests_properties("study: examples/study-parallel.sh runs two shards under GNU parallel and merges them"
  PROPERTIES LABELS study SKIP_RETURN_CODE 77 TIMEOUT 300)
