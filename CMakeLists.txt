cmake_minimum_required(VERSION 3.25)

project(ds402
  VERSION 0.2.0
  DESCRIPTION "CANopen CiA 402 servo-drive emulator and homing master"
  LANGUAGES C CXX)

# Options default to on only when this is the top-level project (as spdlog does),
# so a parent project that adds us with add_subdirectory gets just the libraries.
option(DS402_BUILD_TESTS "Build the Catch2 tests" ${PROJECT_IS_TOP_LEVEL})
option(DS402_BUILD_BENCHMARKS "Build the benchmarks in test/bench" ${PROJECT_IS_TOP_LEVEL})
option(DS402_BUILD_EXAMPLES "Build the examples" ${PROJECT_IS_TOP_LEVEL})
option(DS402_INSTALL "Generate install rules and the exported CMake package" ${PROJECT_IS_TOP_LEVEL})

if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 20)
endif()
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(Ds402Targets)

# Everything comes from the distribution's packages (cmake/install-deps.sh).
find_package(Threads REQUIRED)
find_package(fmt 9 REQUIRED CONFIG)
find_package(spdlog 1.10 REQUIRED CONFIG)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CLI11 2.1 REQUIRED CONFIG)
find_package(nlohmann_json 3.10 REQUIRED CONFIG)
find_package(tomlplusplus 3 REQUIRED CONFIG)

add_subdirectory(config)
add_subdirectory(cli)
add_subdirectory(cia402)
add_subdirectory(canopen)
add_subdirectory(kinematics)
add_subdirectory(drive_emulator)
add_subdirectory(master)
add_subdirectory(study)

if(DS402_BUILD_TESTS OR DS402_BUILD_BENCHMARKS)
  enable_testing()
  add_subdirectory(test)
endif()

if(DS402_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

# After every target exists: see cmake/Ds402Targets.cmake.
ds402_fmt_instantiations()

if(DS402_INSTALL)
  include(CMakePackageConfigHelpers)
  install(EXPORT ds402Targets
    NAMESPACE ds402::
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ds402)
  configure_package_config_file(cmake/ds402Config.cmake.in
    ${PROJECT_BINARY_DIR}/ds402Config.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ds402)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/ds402ConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES
    ${PROJECT_BINARY_DIR}/ds402Config.cmake
    ${PROJECT_BINARY_DIR}/ds402ConfigVersion.cmake
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ds402)

  # pkg-config: the prefix relative to <libdir>/pkgconfig, so the tree relocates.
  file(RELATIVE_PATH DS402_PC_TO_PREFIX
    /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
  foreach(pc ds402 ds402-getabspos)
    configure_file(cmake/${pc}.pc.in ${PROJECT_BINARY_DIR}/${pc}.pc @ONLY)
    install(FILES ${PROJECT_BINARY_DIR}/${pc}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
  endforeach()

  # The examples beside the robot configuration: the demo, the vcan session,
  # the study script, the C client's source.
  # (USE_SOURCE_PERMISSIONS: the scripts stay executable; the installed demo
  # runs the programs of its own prefix.)
  install(DIRECTORY examples/ DESTINATION ${CMAKE_INSTALL_DATADIR}/ds402/examples
    USE_SOURCE_PERMISSIONS PATTERN CMakeLists.txt EXCLUDE)
endif()
