#pragma once
// The bash completion and the man page of a program, generated from its CLI11
// definition (its options, positionals and subcommands, recursively), so that
// they cannot drift from what the program accepts. conventions.hpp's hidden
// --generate-completion / --generate-man print them; the build installs them
// (cmake/Ds402Targets.cmake, ds402_program).

#include <string>
#include <string_view>

#include "cli/cli11.hpp"

namespace ds402::cli {

/// A bash script: `complete -F` for `program`, completing the subcommands and
/// each one's options after its name, and the global options everywhere.
std::string bash_completion(const CLI::App& app, std::string_view program);

/// A man(7) page, section 1: NAME, SYNOPSIS, DESCRIPTION, OPTIONS, one
/// subsection per subcommand, and the footer (exit codes, bus URIs) as NOTES.
std::string man_page(const CLI::App& app, std::string_view program, std::string_view version);

}  // namespace ds402::cli
