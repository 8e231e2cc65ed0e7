# cli: the command-line conventions every program shares (cli/conventions.hpp:
# --version, --log-level / SPDLOG_LEVEL / NO_COLOR, exit code 2 for usage
# errors, JSON failure documents, global options after the subcommand) and the
# bash completion and man page generated from a program's CLI11 definition
# (cli/reference.hpp). A static library of the programs; not installed.

add_library(ds402_cli STATIC
  src/conventions.cpp
  src/reference.cpp)
target_include_directories(ds402_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ds402_cli
  PUBLIC CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json ds402::config
  PRIVATE fmt::fmt)
ds402_warnings(ds402_cli)
