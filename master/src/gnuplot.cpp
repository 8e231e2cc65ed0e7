#include "master/gnuplot.hpp"

#include <fmt/format.h>

#include <cstdlib>

namespace master {

namespace {

// For a path put into a shell command: single quotes; a path holding one is refused earlier.
std::string shell_quoted(const std::string& text) { return "'" + text + "'"; }

}  // namespace

bool gnuplot_available() {
  return std::system("command -v gnuplot >/dev/null 2>&1") == 0;  // NOLINT(cert-env33-c): a fixed command
}

std::optional<std::string> run_gnuplot(const std::filesystem::path& script,
                                       const std::optional<std::filesystem::path>& directory) {
  if (!gnuplot_available()) {
    return fmt::format("gnuplot not found: wrote {}; install gnuplot-nox (cmake/install-deps.sh does) and run "
                       "`gnuplot {}`{}",
                       script.string(), script.filename().string(),
                       directory ? fmt::format(" in {}", directory->string()) : std::string());
  }
  const std::string where = directory ? directory->string() : std::string();
  if (script.string().find('\'') != std::string::npos || where.find('\'') != std::string::npos)
    return fmt::format("{}: a path with a quote cannot be handed to gnuplot; rename it", script.string());
  const std::string command = directory ? fmt::format("cd {} && gnuplot {}", shell_quoted(where),
                                                      shell_quoted(script.string()))
                                        : fmt::format("gnuplot {}", shell_quoted(script.string()));
  if (std::system(command.c_str()) != 0)  // NOLINT(cert-env33-c): our own script, quoted paths
    return fmt::format("gnuplot failed on {}; run `{}` to see why", script.string(), command);
  return std::nullopt;
}

std::optional<std::string> gnuplot_quoted(const std::string& text) {
  if (text.find('\'') != std::string::npos)
    return std::nullopt;
  return "'" + text + "'";
}

}  // namespace master
