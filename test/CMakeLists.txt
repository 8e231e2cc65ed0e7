# Catch2 tests (Debian 12 ships Catch2 2.13) registered with CTest, one CTest
# test per TEST_CASE, labelled by area; and the benchmarks in bench/.

if(DS402_BUILD_TESTS)
  find_package(Catch2 2.13 REQUIRED CONFIG)
  include(Catch)

  # The Catch2 runner, compiled once (support/catch_main.cpp says why it is ours
  # and not Catch2::Catch2WithMain).
  add_library(ds402_catch_main STATIC support/catch_main.cpp)
  target_link_libraries(ds402_catch_main PUBLIC Catch2::Catch2)
  # Catch2's runner is not ours to check and takes 36 CPU-s under ASan +
  # UBSan at -O1 (10 s without): the sanitizer builds compile it plain, -O0.
  # (Single-threaded code, called by the instrumented tests: nothing is hidden
  # from ASan's interceptors or TSan's view of the tests' threads.)
  if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=")
    target_compile_options(ds402_catch_main PRIVATE -fno-sanitize=all -O0)
  endif()

  # Helpers every test may use (support/): the capturing log sink, virtual time
  # (at), the hand-fed bus, frame matchers, and config_error_of for the
  # configuration readers.
  add_library(ds402_test_support INTERFACE)
  target_include_directories(ds402_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(ds402_test_support INTERFACE ds402_catch_main spdlog::spdlog)

  # ds402_test(NAME <exe> LABEL <label> SOURCES ... LIBRARIES ...)
  function(ds402_test)
    cmake_parse_arguments(arg "" "NAME;LABEL" "SOURCES;LIBRARIES" ${ARGN})
    add_executable(${arg_NAME} ${arg_SOURCES})
    target_link_libraries(${arg_NAME} PRIVATE ds402_test_support ${arg_LIBRARIES})
    ds402_warnings(${arg_NAME})
    # --warn NoTests: a CTest entry whose name stops matching its TEST_CASE
    # fails instead of passing with nothing run.
    catch_discover_tests(${arg_NAME}
      TEST_PREFIX "${arg_LABEL}: "
      EXTRA_ARGS --warn NoTests
      PROPERTIES LABELS ${arg_LABEL})
  endfunction()

  add_subdirectory(canopen)
  add_subdirectory(cia402)
  add_subdirectory(cli)
  add_subdirectory(kinematics)
  add_subdirectory(emulator)
  add_subdirectory(master)
  add_subdirectory(e2e)
  add_subdirectory(study)
endif()

if(DS402_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# libFuzzer targets (clang only); .ci/fuzz.sh builds and runs them.
option(DS402_BUILD_FUZZERS "Build the libFuzzer targets in test/fuzz (clang; see .ci/fuzz.sh)" OFF)
if(DS402_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
