# End-to-end tests: real processes talking over the ipc: bus, driven by shell
# scripts that wait on conditions (never fixed sleeps) and bound every wait.
# Label e2e; `ctest -L e2e` runs them.

find_program(DS402_BASH bash REQUIRED)

# ds402-can: hub, two senders, a -L/pcap dump ending after -n frames and a
# --decode dump ending on SIGTERM; checks text, pcap bytes, log2asc, tshark.
add_test(NAME "e2e: ds402-can hub, send and dump over ipc:"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/ipc_dump_send.sh $<TARGET_FILE:ds402-can>)
set_tests_properties("e2e: ds402-can hub, send and dump over ipc:" PROPERTIES
  LABELS e2e
  TIMEOUT 120)

# ds402-drive-emulator serving the ipc: hub; a plain master (ds402-can send /
# dump) sees the boot-ups of nodes 1-5, reads 0x1000 and homes node 1 by SDO.
add_test(NAME "e2e: ds402-drive-emulator boots, answers SDO and homes over ipc:"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/drive_emulator_ipc.sh
    $<TARGET_FILE:ds402-drive-emulator> $<TARGET_FILE:ds402-can> ${PROJECT_SOURCE_DIR}/examples/robot.toml)
set_tests_properties("e2e: ds402-drive-emulator boots, answers SDO and homes over ipc:" PROPERTIES
  LABELS e2e
  TIMEOUT 180)

# An independent CiA 402 master (a POSIX sh script that knows only the
# standards, see independent_master.sh) homes all five drives together.
add_test(NAME "e2e: an independent CiA 402 master homes all five drives over ipc:"
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/independent_master_ipc.sh
    $<TARGET_FILE:ds402-drive-emulator> $<TARGET_FILE:ds402-can> ${PROJECT_SOURCE_DIR}/examples/robot.toml)
set_tests_properties("e2e: an independent CiA 402 master homes all five drives over ipc:" PROPERTIES
  LABELS e2e
  TIMEOUT 180)

# ds402-drive-emulator + ds402-master: home-all (F8), positions, status, accuracy,
# sdo, GetAbsolutePosition through the C client; exit codes 2, 3, 4.
add_test(NAME "e2e: ds402-master home-all against ds402-drive-emulator over ipc:"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/master_home_all.sh $<TARGET_FILE:ds402-master>
    $<TARGET_FILE:ds402-drive-emulator> ${PROJECT_SOURCE_DIR}/examples/robot.toml
    "$<$<TARGET_EXISTS:getabspos_client>:$<TARGET_FILE:getabspos_client>>" $<TARGET_FILE:getabspos>)
set_tests_properties("e2e: ds402-master home-all against ds402-drive-emulator over ipc:" PROPERTIES
  LABELS e2e
  TIMEOUT 300)

# The master's connection to the drives: SIGKILL of ds402-master during
# home-all stops every drive (heartbeat consumer, 0x6007); a master that ends
# on purpose leaves them enabled; two emulators serving node 1 give exit 6.
add_test(NAME "e2e: a killed master stops the drives, two devices on node-ID 1 are named"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/connection_loss.sh $<TARGET_FILE:ds402-master>
    $<TARGET_FILE:ds402-drive-emulator> ${PROJECT_SOURCE_DIR}/examples/robot.toml)
set_tests_properties("e2e: a killed master stops the drives, two devices on node-ID 1 are named" PROPERTIES
  LABELS e2e
  TIMEOUT 180)

# The ipc: hub restarted (ds402-can hub) while all five drives home: the
# emulator and ds402-master reconnect; home-all completes with 0x6007 = 0 and
# fails with exit 3 naming the outage with the default quick stop.
add_test(NAME "e2e: the ipc: hub restarts during home-all, emulator and master reconnect"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/hub_restart.sh $<TARGET_FILE:ds402-master>
    $<TARGET_FILE:ds402-drive-emulator> $<TARGET_FILE:ds402-can> ${PROJECT_SOURCE_DIR}/examples/robot.toml)
set_tests_properties("e2e: the ipc: hub restarts during home-all, emulator and master reconnect" PROPERTIES
  LABELS e2e
  TIMEOUT 240)

# The tools CAN engineers already use, on a machine without vcan. Each needs
# Debian's python3-can (cmake/install-deps.sh); without it CTest reports skipped.
find_program(DS402_DEBIAN_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT DS402_DEBIAN_PYTHON)
  find_program(DS402_DEBIAN_PYTHON python3)
endif()

# candump filters, -l, -f, -T; ds402-can play's timing and loops; --pcap - into
# tshark on a pipe, decoding CANopen while the dump runs.
add_test(NAME "e2e: ds402-can filters, -l, -T, play and --pcap - into tshark over ipc:"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/ipc_dump_tools.sh $<TARGET_FILE:ds402-can>)
set_tests_properties("e2e: ds402-can filters, -l, -T, play and --pcap - into tshark over ipc:" PROPERTIES
  LABELS e2e
  TIMEOUT 120)

# python/ installed with pip from the checkout: python-can's interface ds402ipc
# against a hub (send/receive, Notifier), can.logger's log played back by ds402-can.
add_test(NAME "e2e: python-can interface ds402ipc against the ipc: hub"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/python_can_ipc.sh $<TARGET_FILE:ds402-can>
    ${PROJECT_SOURCE_DIR}/python ${DS402_DEBIAN_PYTHON})
set_tests_properties("e2e: python-can interface ds402ipc against the ipc: hub" PROPERTIES
  LABELS e2e
  SKIP_RETURN_CODE 77
  TIMEOUT 120)

# ds402-can socketcand in front of the emulator: python-can's socketcand
# interface reads 0x1000 of node 1 by SDO; two clients and a raw one.
add_test(NAME "e2e: python-can socketcand reads 0x1000 through ds402-can socketcand"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/socketcand_bridge.sh $<TARGET_FILE:ds402-can>
    $<TARGET_FILE:ds402-drive-emulator> ${PROJECT_SOURCE_DIR}/examples/robot.toml ${DS402_DEBIAN_PYTHON})
set_tests_properties("e2e: python-can socketcand reads 0x1000 through ds402-can socketcand" PROPERTIES
  LABELS e2e
  SKIP_RETURN_CODE 77
  TIMEOUT 120)

# ds402-drive-emulator --write-eds --node 3: every const/rw entry's DefaultValue
# equals what node 3 answers by SDO after NMT reset node.
add_test(NAME "e2e: the emulator's EDS DefaultValues equal a reset drive's SDO answers"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/eds_matches_drive.sh $<TARGET_FILE:ds402-drive-emulator>
    ${PROJECT_SOURCE_DIR}/examples/robot.toml ${PROJECT_SOURCE_DIR}/python ${DS402_DEBIAN_PYTHON})
set_tests_properties("e2e: the emulator's EDS DefaultValues equal a reset drive's SDO answers" PROPERTIES
  LABELS e2e
  SKIP_RETURN_CODE 77
  TIMEOUT 180)

# The paper's experiment: ds402-master trajectory --home against the drive
# emulator (HOME..P10, nominal / believed / true per point; csp; switch-only;
# not homed; --no-truth).
add_test(NAME "e2e: ds402-master trajectory against ds402-drive-emulator over ipc:"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/master_trajectory.sh $<TARGET_FILE:ds402-master>
    $<TARGET_FILE:ds402-drive-emulator> ${PROJECT_SOURCE_DIR}/examples/robot.toml)
set_tests_properties("e2e: ds402-master trajectory against ds402-drive-emulator over ipc:" PROPERTIES
  LABELS e2e
  TIMEOUT 400)

# ds402-master move: one axis jogged in pp and csp; targets beyond the travel refused.
add_test(NAME "e2e: ds402-master move jogs one axis against ds402-drive-emulator over ipc:"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/master_move.sh $<TARGET_FILE:ds402-master>
    $<TARGET_FILE:ds402-drive-emulator> ${PROJECT_SOURCE_DIR}/examples/robot.toml)
set_tests_properties("e2e: ds402-master move jogs one axis against ds402-drive-emulator over ipc:" PROPERTIES
  LABELS e2e
  TIMEOUT 200)

# CiA 305: five drives started without a node-ID, found by ds402-master lss scan and homed.
add_test(NAME "e2e: LSS gives five unconfigured drives their node-IDs, then home-all homes them"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/lss_unconfigured.sh $<TARGET_FILE:ds402-master>
    $<TARGET_FILE:ds402-drive-emulator> ${PROJECT_SOURCE_DIR}/examples/robot.toml)
set_tests_properties("e2e: LSS gives five unconfigured drives their node-IDs, then home-all homes them" PROPERTIES
  LABELS e2e
  TIMEOUT 300)

# A sanitizer build (the asan / tsan presets): the hub's load tests skip there
# (the scripts say why).
set(ds402_sanitized "")
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=([a-z,]+)")
  set(ds402_sanitized "${CMAKE_MATCH_1}")
endif()

# Issue 20, the ipc: hub under load (python3, standard library only): home-all
# while a process opens and closes 200 connections at a time (the hub limited
# to 64 clients, so most are refused); the hub's memory with 1000 idle clients.
add_test(NAME "e2e: ipc: home-all succeeds while a process churns connections to the hub"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/ipc_hub_churn.sh $<TARGET_FILE:ds402-can>
    $<TARGET_FILE:ds402-drive-emulator> $<TARGET_FILE:ds402-master> ${PROJECT_SOURCE_DIR}/examples/robot.toml
    ${DS402_DEBIAN_PYTHON})
# RUN_SERIAL: the churn keeps a core busy by itself; next to another test on a
# 2-core machine the emulator or the master can be starved past the master's
# 0.3 s TPDO watch, which is not what this test is about.
set_tests_properties("e2e: ipc: home-all succeeds while a process churns connections to the hub" PROPERTIES
  LABELS e2e
  ENVIRONMENT "DS402_SANITIZED=${ds402_sanitized}"
  SKIP_RETURN_CODE 77
  RUN_SERIAL TRUE
  TIMEOUT 180)
add_test(NAME "e2e: ipc: the hub's memory with 1000 idle clients stays under 64 MB"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/ipc_hub_idle.sh $<TARGET_FILE:ds402-can> ${DS402_DEBIAN_PYTHON})
set_tests_properties("e2e: ipc: the hub's memory with 1000 idle clients stays under 64 MB" PROPERTIES
  LABELS e2e
  ENVIRONMENT "DS402_SANITIZED=${ds402_sanitized}"
  SKIP_RETURN_CODE 77
  RUN_SERIAL TRUE
  TIMEOUT 120)

# Who may use an ipc: bus: unsafe folders and an impostor hub, exit 3 from
# the hub, the emulator and the master (the impostor and foreign-owner parts as root).
add_test(NAME "e2e: ipc: unsafe socket folders and an impostor hub are refused with exit 3"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/ipc_access.sh $<TARGET_FILE:ds402-can>
    $<TARGET_FILE:ds402-drive-emulator> $<TARGET_FILE:ds402-master> ${PROJECT_SOURCE_DIR}/examples/robot.toml
    ${DS402_DEBIAN_PYTHON})
set_tests_properties("e2e: ipc: unsafe socket folders and an impostor hub are refused with exit 3" PROPERTIES
  LABELS e2e
  TIMEOUT 120)

# 127 axes (every node-ID) homed over ipc:, the emulator's nodes on one shared
# connection to the hub, in groups of 16 (see the script). ~42 s wall time on
# the 2-core development machine, quiet or with six busy processes beside it
# (the drives at rest sleep between inputs, issue 18). Skipped in the
# sanitizer builds: 127 instrumented drives are a throughput test of the
# sanitizer, not of the bus.
add_test(NAME "e2e: ds402-master homes 127 axes over ipc:, the emulator's nodes on one connection"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/master_127_axes.sh $<TARGET_FILE:ds402-master>
    $<TARGET_FILE:ds402-drive-emulator>)
set_tests_properties("e2e: ds402-master homes 127 axes over ipc:, the emulator's nodes on one connection" PROPERTIES
  LABELS e2e
  ENVIRONMENT "DS402_SANITIZED=${ds402_sanitized}"
  SKIP_RETURN_CODE 77
  TIMEOUT 400)

# The command-line conventions of every program (cli/conventions.hpp): --version,
# exit code 2 for usage errors, global options after the subcommand, JSON
# failure documents, --log-level / SPDLOG_LEVEL, bad paths, the generated bash
# completion and man page.
add_test(NAME "e2e: every program follows the command-line conventions"
  COMMAND ${DS402_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/cli_conventions.sh ${PROJECT_VERSION}
    ${PROJECT_SOURCE_DIR}/examples/robot.toml $<TARGET_FILE:ds402-master>
    $<TARGET_FILE:ds402-drive-emulator> $<TARGET_FILE:ds402-can> $<TARGET_FILE:ds402-kinematics>
    $<TARGET_FILE:ds402-study>)
set_tests_properties("e2e: every program follows the command-line conventions" PROPERTIES
  LABELS e2e
  TIMEOUT 180)

# The end-to-end tests run real processes on the wall clock: CTest runs them one
# at a time (RUN_SERIAL), while the virtual-time tests share the cores
# (CMakePresets.json: "jobs"). Set here for every test of this folder, so a new
# one cannot forget it.
get_property(ds402_e2e_tests DIRECTORY PROPERTY TESTS)
set_tests_properties(${ds402_e2e_tests} PROPERTIES RUN_SERIAL TRUE)
