# Helpers that give every target of the project the same shape: a namespaced
# alias, the project's warnings, its public include folder, install rules.

# Warnings for our own code. Errors are turned on by CMAKE_COMPILE_WARNING_AS_ERROR
# (the presets set it when CI is set), not here, so a user's build never breaks on
# a new compiler's new warning.
function(ds402_warnings target)
  target_compile_options(${target} PRIVATE
    $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion
      -Wsign-conversion -Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual
      -Wnull-dereference -Wimplicit-fallthrough>)
endfunction()

# ds402_library(NAME <target> [SHARED] [NO_HEADERS]) — a library with include/
# as its public headers, aliased as ds402::<target>, exported with the package.
# NO_HEADERS: another library of the same folder shares that include/ and
# installs it (canopen's three layers).
function(ds402_library)
  cmake_parse_arguments(arg "SHARED;NO_HEADERS" "NAME" "" ${ARGN})
  if(arg_SHARED)
    add_library(${arg_NAME} SHARED)
  else()
    add_library(${arg_NAME})
  endif()
  add_library(ds402::${arg_NAME} ALIAS ${arg_NAME})
  target_include_directories(${arg_NAME} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(${arg_NAME} PUBLIC cxx_std_20)
  ds402_warnings(${arg_NAME})
  if(DS402_INSTALL)
    install(TARGETS ${arg_NAME} EXPORT ds402Targets
      LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
      ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
      RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
    if(NOT arg_NO_HEADERS)
      install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
    endif()
  endif()
endfunction()

# ds402_program(NAME <target> SOURCES ...) — a command-line program.
function(ds402_program)
  cmake_parse_arguments(arg "" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  add_executable(${arg_NAME} ${arg_SOURCES})
  target_link_libraries(${arg_NAME} PRIVATE ${arg_LIBRARIES})
  ds402_warnings(${arg_NAME})
  if(DS402_INSTALL)
    install(TARGETS ${arg_NAME} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
endfunction()
