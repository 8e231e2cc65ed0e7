#pragma once
// CLI11, for every program. GCC 12 reports a false -Wnull-dereference inside
// CLI11's own string helpers (CLI::detail::split, inlined where it is used);
// the pragma covers that header only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <CLI/CLI.hpp>
#pragma GCC diagnostic pop
