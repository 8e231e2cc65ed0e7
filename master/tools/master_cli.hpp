#pragma once
// The ds402-master program as a library (master_cli), so that tests run it and
// its parts (sdo_value.hpp, arguments.hpp, ...) without a process: the
// subcommands are in commands/, one file each; main() only calls run().

namespace ds402_master {

/// Parses the command line, loads the robot configuration and runs the
/// subcommand; returns the exit code (context.hpp).
int run(int argc, char** argv);

}  // namespace ds402_master
