# Benchmarks (Google Benchmark): throughput, measured and reported, never
# asserted (performance does not belong in the tests).
#
#   cmake --build <build> --target bench
#
# runs every benchmark registered with ds402_benchmark(), prints one table, and
# writes <build>/bench-results/: one Google Benchmark JSON per program,
# summary.txt (the table, with the machine and its load) and summary.md (the
# same as Markdown). Extra arguments for every run:
#   -DDS402_BENCH_ARGS="--benchmark_min_time=0.1;--benchmark_filter=Ik"
#
# A benchmark reports its rate with state.SetItemsProcessed(), and may add the
# counters the table knows: "success_rate" (0..1) and "target_rate" (items/s
# the issue asks for; the table then says whether it is met), and
# "<figure>_target_max" for a figure that must stay at or below a bound (a
# latency, a memory size, a ratio). Any other counters are listed as they are.

# Not a Google Benchmark (it needs SocketCAN): the trivial SDO responder, the
# SDO client and the CPU meter of test/bench/vcan-sdo-ratio.sh (run in the vcan VM).
add_executable(vcan_sdo_bench vcan_sdo_bench.cpp)
ds402_warnings(vcan_sdo_bench)

find_package(benchmark 1.6 CONFIG)
if(NOT benchmark_FOUND)
  message(WARNING "Google Benchmark not found: the benchmarks are not built "
                  "(install libbenchmark-dev, or configure with -DDS402_BUILD_BENCHMARKS=OFF)")
  return()
endif()

set(DS402_BENCH_ARGS "" CACHE STRING "Extra arguments for every benchmark the bench target runs")

# ds402_benchmark(NAME <exe> SOURCES ... LIBRARIES ...): a Google Benchmark
# program (main from benchmark::benchmark_main) that the bench target runs.
function(ds402_benchmark)
  cmake_parse_arguments(arg "" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  add_executable(${arg_NAME} ${arg_SOURCES})
  target_link_libraries(${arg_NAME} PRIVATE benchmark::benchmark_main ${arg_LIBRARIES})
  ds402_warnings(${arg_NAME})
  set_property(GLOBAL APPEND PROPERTY DS402_BENCHMARKS ${arg_NAME})
endfunction()

# Prints the merged table of the JSON results.
add_executable(ds402_bench_report bench_report.cpp)
target_link_libraries(ds402_bench_report PRIVATE nlohmann_json::nlohmann_json fmt::fmt)
ds402_warnings(ds402_bench_report)

# The bench target is made once every directory has registered its benchmarks.
function(ds402_add_bench_target)
  get_property(benchmarks GLOBAL PROPERTY DS402_BENCHMARKS)
  set(programs "")
  foreach(benchmark IN LISTS benchmarks)
    list(APPEND programs "$<TARGET_FILE:${benchmark}>")
  endforeach()
  # '|' separates the lists, so they pass through the command line as one argument.
  list(JOIN programs "|" programs)
  list(JOIN DS402_BENCH_ARGS "|" extra_args)
  add_custom_target(bench
    COMMAND ${CMAKE_COMMAND}
      "-DPROGRAMS=${programs}"
      "-DEXTRA_ARGS=${extra_args}"
      "-DREPORT=$<TARGET_FILE:ds402_bench_report>"
      "-DOUTPUT_DIR=${PROJECT_BINARY_DIR}/bench-results"
      "-DBUILD_TYPE=${CMAKE_BUILD_TYPE}"
      -P "${DS402_BENCH_DIR}/run_benchmarks.cmake"
    DEPENDS ${benchmarks} ds402_bench_report
    USES_TERMINAL
    VERBATIM
    COMMENT "Running the benchmarks")
endfunction()
set(DS402_BENCH_DIR "${CMAKE_CURRENT_SOURCE_DIR}" CACHE INTERNAL "")
cmake_language(DEFER DIRECTORY "${PROJECT_SOURCE_DIR}" CALL ds402_add_bench_target)

# ---- one line per area --------------------------------------------------------
ds402_benchmark(NAME bench_kinematics SOURCES bench_kinematics.cpp LIBRARIES ds402::kinematics)
# bus, protocol, simulation: each figure beside the CAN limit at 1 Mbit/s (bench_can.hpp)
ds402_benchmark(NAME bench_transport SOURCES bench_transport.cpp LIBRARIES ds402::canopen)
ds402_benchmark(NAME bench_sdo SOURCES bench_sdo.cpp LIBRARIES ds402::canopen Threads::Threads)
ds402_benchmark(NAME bench_sync SOURCES bench_sync.cpp LIBRARIES ds402::canopen Threads::Threads)
ds402_benchmark(NAME bench_sim SOURCES bench_sim.cpp LIBRARIES ds402::drive_emulator ds402::master)
target_compile_definitions(bench_sim PRIVATE DS402_ROBOT_TOML="${PROJECT_SOURCE_DIR}/examples/robot.toml")
# the real programs as child processes: emulator memory, GetAbsolutePosition latency (bench_process.hpp)
ds402_benchmark(NAME bench_processes SOURCES bench_processes.cpp LIBRARIES ds402::canopen ds402::getabspos)
target_compile_definitions(bench_processes PRIVATE
  DS402_ROBOT_TOML="${PROJECT_SOURCE_DIR}/examples/robot.toml"
  DS402_EMULATOR_PATH="$<TARGET_FILE:ds402-drive-emulator>"
  DS402_MASTER_PATH="$<TARGET_FILE:ds402-master>")
add_dependencies(bench_processes ds402-drive-emulator ds402-master)
