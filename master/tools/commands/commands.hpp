#pragma once
// The subcommands of ds402-master, one file each in this folder. Each add_*()
// defines its subcommand on `app` (its options bound to storage the returned
// Command owns) and appends what runs when it was given.

#include <functional>
#include <vector>

#include "context.hpp"

namespace CLI {
class App;
}

namespace ds402_master {

struct Command {
  CLI::App* app = nullptr;
  /// Runs the command; the global options are parsed and the robot loaded.
  std::function<int(const Context&)> run;
};

void add_scan(CLI::App& app, std::vector<Command>& out);
void add_status(CLI::App& app, std::vector<Command>& out);
void add_home(CLI::App& app, std::vector<Command>& out);
void add_home_all(CLI::App& app, std::vector<Command>& out);
void add_positions(CLI::App& app, std::vector<Command>& out);
void add_sdo(CLI::App& app, std::vector<Command>& out);
void add_nmt(CLI::App& app, std::vector<Command>& out);
void add_accuracy(CLI::App& app, std::vector<Command>& out);
void add_trajectory(CLI::App& app, std::vector<Command>& out);
void add_move(CLI::App& app, std::vector<Command>& out);
void add_lss(CLI::App& app, std::vector<Command>& out);

}  // namespace ds402_master
