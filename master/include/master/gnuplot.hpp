#pragma once
// Running gnuplot (Debian package gnuplot-nox, installed by
// cmake/install-deps.sh) for the pictures the programs write: the trajectory's
// error plot, the homing trace, the study's figures. One place for finding it,
// running a script and saying what to do when that fails.

#include <filesystem>
#include <optional>
#include <string>

namespace master {

/// Whether `gnuplot` is on PATH.
bool gnuplot_available();

/// Runs `gnuplot SCRIPT`, in `directory` when given (a script with relative
/// file names). nullopt on success; else what went wrong and what to do:
/// gnuplot missing (install gnuplot-nox), or the command to run to see why it failed.
std::optional<std::string> run_gnuplot(const std::filesystem::path& script,
                                       const std::optional<std::filesystem::path>& directory = std::nullopt);

/// `text` as a gnuplot single-quoted string ('...'); nothing when it holds a
/// quote, which gnuplot's single quotes cannot carry.
std::optional<std::string> gnuplot_quoted(const std::string& text);

}  // namespace master
