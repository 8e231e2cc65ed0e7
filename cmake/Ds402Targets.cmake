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

# Where the headers of every library are installed: one project folder,
# <prefix>/include/ds402/<lib>/..., so `#include "master/master.hpp"` reads the
# same in the source tree and in an installed one.
set(DS402_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/ds402)

# ds402_library(NAME <target> [SHARED] [NO_HEADERS]) — a library with include/
# as its public headers, aliased as ds402::<target>, exported with the package,
# its file named with the project's prefix (libds402_<target>.a).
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
  set_target_properties(${arg_NAME} PROPERTIES OUTPUT_NAME ds402_${arg_NAME})
  target_include_directories(${arg_NAME} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${DS402_INSTALL_INCLUDEDIR}>)
  target_compile_features(${arg_NAME} PUBLIC cxx_std_20)
  ds402_warnings(${arg_NAME})
  if(DS402_INSTALL)
    install(TARGETS ${arg_NAME} EXPORT ds402Targets
      LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
      ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
      RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
    if(NOT arg_NO_HEADERS)
      install(DIRECTORY include/ DESTINATION ${DS402_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.hpp" PATTERN "*.h")
    endif()
  endif()
endfunction()

# ds402_program(NAME <target> SOURCES ...) — a command-line program. Every
# program follows cli/conventions.hpp; its bash completion and man page are
# generated from its CLI11 definition by running it (--generate-completion,
# --generate-man) and installed beside it.
function(ds402_program)
  cmake_parse_arguments(arg "" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  add_executable(${arg_NAME} ${arg_SOURCES})
  target_link_libraries(${arg_NAME} PRIVATE ${arg_LIBRARIES})
  ds402_warnings(${arg_NAME})
  set(completion ${PROJECT_BINARY_DIR}/completions/${arg_NAME})
  set(man ${PROJECT_BINARY_DIR}/man/${arg_NAME}.1)
  add_custom_command(OUTPUT ${completion} ${man}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/completions ${PROJECT_BINARY_DIR}/man
    COMMAND ${arg_NAME} --generate-completion > ${completion}
    COMMAND ${arg_NAME} --generate-man > ${man}
    DEPENDS ${arg_NAME}
    COMMENT "Generating the bash completion and man page of ${arg_NAME}")
  add_custom_target(${arg_NAME}_reference ALL DEPENDS ${completion} ${man})
  if(DS402_INSTALL)
    install(TARGETS ${arg_NAME} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
    install(FILES ${completion} DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions)
    install(FILES ${man} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
  endif()
endfunction()
