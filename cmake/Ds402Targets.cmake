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

# _ds402_links(<target> <wanted> <out>): TRUE in <out> if <target> links
# <wanted>, directly or through our own (non-imported) targets.
function(_ds402_links target wanted out)
  set(${out} FALSE PARENT_SCOPE)
  set(queue ${target})
  set(seen "")
  while(queue)
    list(POP_FRONT queue t)
    # Compared by name first: an imported target (fmt::fmt) is visible only
    # in the folder that found it, which may not be this one.
    if(t STREQUAL wanted)
      set(${out} TRUE PARENT_SCOPE)
      return()
    endif()
    if(t IN_LIST seen OR NOT TARGET ${t})
      continue()
    endif()
    list(APPEND seen ${t})
    get_target_property(aliased ${t} ALIASED_TARGET)
    if(aliased)
      list(APPEND queue ${aliased})
      continue()
    endif()
    get_target_property(imported ${t} IMPORTED)
    if(imported)
      continue()
    endif()
    get_target_property(type ${t} TYPE)
    set(libs "")
    if(NOT type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(direct ${t} LINK_LIBRARIES)
      if(direct)
        list(APPEND libs ${direct})
      endif()
    endif()
    get_target_property(iface ${t} INTERFACE_LINK_LIBRARIES)
    if(iface)
      list(APPEND libs ${iface})
    endif()
    foreach(l IN LISTS libs)
      string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" l "${l}")
      if(NOT l MATCHES "^\\$<")
        list(APPEND queue ${l})
      endif()
    endforeach()
  endwhile()
endfunction()

function(_ds402_targets_in dir out)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub IN LISTS subdirs)
    _ds402_targets_in(${sub} sub_targets)
    list(APPEND targets ${sub_targets})
  endforeach()
  set(${out} ${targets} PARENT_SCOPE)
endfunction()

# ds402_fmt_instantiations(): run once, after every target is defined. Each
# C++ target of ours that links fmt (directly, through spdlog or through our
# libraries) force-includes cmake/include/ds402_fmt_instantiations.hpp, which
# declares fmt 9's formatting engine extern: libfmt.so has it compiled, so no
# file compiles it again. Halves the build (the header says why); the result
# is the same code, calling libfmt's copy.
function(ds402_fmt_instantiations)
  _ds402_targets_in(${PROJECT_SOURCE_DIR} targets)
  set(header ${PROJECT_SOURCE_DIR}/cmake/include/ds402_fmt_instantiations.hpp)
  foreach(t IN LISTS targets)
    get_target_property(type ${t} TYPE)
    if(NOT type MATCHES "^(STATIC_LIBRARY|SHARED_LIBRARY|OBJECT_LIBRARY|MODULE_LIBRARY|EXECUTABLE)$")
      continue()
    endif()
    _ds402_links(${t} fmt::fmt has_fmt)
    if(NOT has_fmt)
      _ds402_links(${t} spdlog::spdlog has_fmt)
    endif()
    if(has_fmt)
      target_compile_options(${t} PRIVATE
        "$<$<COMPILE_LANGUAGE:CXX>:SHELL:-include ${header}>")
    endif()
  endforeach()
endfunction()
