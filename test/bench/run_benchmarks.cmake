# Runs the benchmark programs quietly, each writing its JSON into OUTPUT_DIR,
# then prints the merged table (ds402_bench_report), also kept as summary.txt
# and, as a Markdown table, summary.md.
# Called by the bench target (test/bench/CMakeLists.txt) with:
#   PROGRAMS    benchmark executables, '|'-separated
#   EXTRA_ARGS  arguments for every program, '|'-separated (may be empty)
#   REPORT      the ds402_bench_report executable
#   OUTPUT_DIR  where the results go
#   BUILD_TYPE  CMAKE_BUILD_TYPE, to warn about unoptimized numbers

string(REPLACE "|" ";" programs "${PROGRAMS}")
string(REPLACE "|" ";" extra_args "${EXTRA_ARGS}")
file(MAKE_DIRECTORY "${OUTPUT_DIR}")

if(NOT BUILD_TYPE MATCHES "^(Release|RelWithDebInfo|MinSizeRel)$")
  message(WARNING "CMAKE_BUILD_TYPE is '${BUILD_TYPE}': benchmark numbers of an unoptimized build mean little")
endif()

# The machine's load before the run: the table prints it beside the load at the end.
set(note "")
if(EXISTS /proc/loadavg)
  file(READ /proc/loadavg loadavg)
  string(REGEX MATCH "^[^ ]+ [^ ]+ [^ ]+" loadavg "${loadavg}")
  set(note "load average ${loadavg} (1, 5, 15 min) at the start")
endif()

set(results "")
set(failed "")
foreach(program IN LISTS programs)
  get_filename_component(name "${program}" NAME_WE)
  set(json "${OUTPUT_DIR}/${name}.json")
  message(STATUS "running ${name}")
  execute_process(
    COMMAND "${program}" "--benchmark_out=${json}" "--benchmark_out_format=json" ${extra_args}
    RESULT_VARIABLE status
    OUTPUT_VARIABLE console
    ERROR_VARIABLE console)
  if(NOT status EQUAL 0)
    list(APPEND failed "${name}")
    message(WARNING "${name} failed (${status}):\n${console}")
  else()
    list(APPEND results "${json}")
  endif()
endforeach()

# Rows measured elsewhere: the vcan VM's SDO ratio and idle CPU
# (test/bench/vcan-sdo-ratio.sh writes them here when it has run).
if(EXISTS "${OUTPUT_DIR}/vcan_sdo_ratio.json")
  list(APPEND results "${OUTPUT_DIR}/vcan_sdo_ratio.json")
endif()

if(results)
  execute_process(COMMAND "${REPORT}" "--summary" "${OUTPUT_DIR}/summary.txt" "--markdown" "${OUTPUT_DIR}/summary.md"
      "--note" "${note}" ${results}
    RESULT_VARIABLE status)
  if(NOT status EQUAL 0)
    message(FATAL_ERROR "ds402_bench_report failed (${status})")
  endif()
endif()
if(failed)
  message(FATAL_ERROR "benchmarks that failed: ${failed}")
endif()
