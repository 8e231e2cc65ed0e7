ds402_test(NAME test_canopen LABEL canopen
  SOURCES
    # frames, filters, URIs, text and capture formats
    test_frame.cpp
    test_bus_uri.cpp
    test_cansend_syntax.cpp
    test_candump_format.cpp
    test_pcap_writer.cpp
    test_canopen_decode.cpp
    test_ds402_can_tools.cpp

    # CiA 301: object dictionary and SDO
    test_od.cpp
    test_sdo_server.cpp
    test_sdo_client.cpp

    # CiA 301: NMT, heartbeat, SYNC, EMCY
    test_nmt.cpp
    test_heartbeat.cpp
    test_sync.cpp
    test_emcy.cpp
    test_lss.cpp
    test_guarding.cpp
    test_time_stamp.cpp

    # CiA 301: PDO and the local node
    test_pdo.cpp
    test_local_node.cpp

    # CiA 301/306: EDS and parameter storage
    test_eds.cpp
    test_parameter_store.cpp

    # inputs the fuzzers in test/fuzz found
    test_fuzz_regressions.cpp
  LIBRARIES ds402::canopen ds402_can_tools)

# Transports and executors (the canopen_io side: sockets, the ipc: hub, epoll,
# threads) in an executable of their own: the ThreadSanitizer stage of
# .ci/run builds and runs only this one of the canopen tests.
ds402_test(NAME test_canopen_io LABEL canopen
  SOURCES
    test_bus.cpp
    test_ipc.cpp
    test_ipc_access.cpp
    test_ipc_send_batch.cpp
    test_reconnecting_bus.cpp
    test_socketcan_errors.cpp
    test_sim_bus.cpp
    test_shared_bus.cpp
    test_sim_executor.cpp
    test_realtime_executor.cpp
    test_service_driver.cpp
  LIBRARIES ds402::canopen)

# SocketCAN on vcan0/vcan1, for real: its own executable, because it needs a
# kernel with CAN. .ci/vcan-tests.sh runs it inside the vcan VM; elsewhere its
# main() exits 77 without vcan0 and CTest reports it as skipped, not passed.
# It also carries the error-path tests, so their with-CAN branch runs in the VM.
# The sanitizer presets leave it out (DS402_BUILD_SOCKETCAN_TESTS=OFF): they
# run where there is no vcan0, so it would only be built to be skipped.
option(DS402_BUILD_SOCKETCAN_TESTS "Build test_socketcan (runs on a kernel with vcan0/vcan1)" ON)
if(DS402_BUILD_SOCKETCAN_TESTS)
  add_executable(test_socketcan test_socketcan.cpp test_socketcan_errors.cpp)
  target_link_libraries(test_socketcan PRIVATE ds402::canopen Catch2::Catch2 spdlog::spdlog fmt::fmt)
  target_include_directories(test_socketcan PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  ds402_warnings(test_socketcan)
  add_test(NAME "socketcan: vcan0 tests" COMMAND test_socketcan)
  set_tests_properties("socketcan: vcan0 tests" PROPERTIES SKIP_RETURN_CODE 77 LABELS socketcan)
endif()

# The protocol core links no I/O: its object files need no socket, file,
# clock or thread symbol (check_no_io_symbols.cmake; canopen_io is the
# control that does need them).
add_test(NAME "canopen: the protocol core (canopen_core) needs no socket, file, clock or thread symbol"
  COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM}
    -DLIBRARY=$<TARGET_FILE:canopen_core> -DCONTROL=$<TARGET_FILE:canopen_io>
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_no_io_symbols.cmake)
set_tests_properties("canopen: the protocol core (canopen_core) needs no socket, file, clock or thread symbol"
  PROPERTIES LABELS canopen)
