// ds402-master: bring up, home and read the drives of the robot.
//
//   ds402-master [--bus URI] [--config FILE] [--json] [--log-level L] COMMAND
//     scan [--nodes SET] [--timeout MS]      which nodes answer (0x1000, 0x1018, 0x1008)
//     status                                 CiA 402 state, mode, position, error of each axis
//     home AXIS | --node N [--method M] [--timeout S] [--touch-probe [--direction D]]
//     home-all [--order ORDER] [--method M] [--touch-probe]  the paper's F8
//     positions                              from the TPDOs, no SDO
//     sdo read NODE INDEX[:SUB] [--type T]
//     sdo write NODE INDEX[:SUB] VALUE [--type T]
//     nmt start|stop|preop|reset|reset-comm NODE|all
//     accuracy [--reference POINT]           homing error (truth) -> tool error along the trajectory
//     trajectory [--home] [--points LIST] [--repeat N] [--mode pp|csp] [--csv F] [--plot F.png]
//
// The program is the master_cli library (master_cli.hpp; one file per
// subcommand in commands/); exit codes in context.hpp.

#include "master_cli.hpp"

int main(int argc, char** argv) { return ds402_master::run(argc, argv); }
