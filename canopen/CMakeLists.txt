# canopen: CAN frames, transports, executors, and the CiA 301 protocol engines.
# Nothing here knows about CiA 402 or robots.
#
# Three libraries, as the stack's layers are (the headers stay together in
# include/canopen/; each header's library is the one its .cpp is built into):
#   canopen_core  the passive protocol core: frames and the Bus interface, the
#                 object dictionary, the CiA 301 engines, LocalNode, EDS text.
#                 It opens no socket or file and reads no clock: frames and
#                 the time are pushed in, frames to send and timers come out
#                 (the CTest test "canopen: the protocol core links no I/O"
#                 checks its undefined symbols). It logs only through the
#                 spdlog::logger it is given.
#   canopen_io    what moves frames and time: the SocketCAN, ipc: and sim:
#                 transports, the real-time and simulation executors, the
#                 ServiceDriver that runs engines on them, bus URIs, parameter
#                 files, EDS files.
#   canopen_text  the text and capture formats: candump, cansend, pcap, the
#                 CANopen decoder.
#   canopen       all three (an interface target): what programs link.

ds402_library(NAME canopen_core)
target_sources(canopen_core PRIVATE
  # frames, the Bus interface, the Linux can_frame layout, one connection shared by nodes
  src/frame.cpp
  src/bus.cpp
  src/linux_can.cpp
  src/shared_bus.cpp

  # CiA 301: object dictionary and SDO
  src/sdo_abort.cpp
  src/od.cpp
  src/od_communication.cpp
  src/sdo_server.cpp
  src/sdo_client.cpp

  # CiA 301: NMT, heartbeat, SYNC, EMCY
  src/nmt_slave.cpp
  src/nmt_master.cpp
  src/heartbeat_producer.cpp
  src/heartbeat_consumer.cpp
  src/sync.cpp
  src/emcy.cpp
  src/lss.cpp
  src/lss_slave.cpp
  src/lss_master.cpp
  src/life_guarding.cpp
  src/node_guarding.cpp
  src/time_stamp.cpp

  # CiA 301: PDO and the local node
  src/pdo_common.cpp
  src/rpdo.cpp
  src/tpdo.cpp
  src/local_node.cpp

  # CiA 306: EDS, as text
  src/eds_writer.cpp
  src/eds_reader.cpp
)
target_link_libraries(canopen_core PUBLIC spdlog::spdlog fmt::fmt)

ds402_library(NAME canopen_io NO_HEADERS)
target_sources(canopen_io PRIVATE
  # transports and bus URIs
  src/socketcan_bus.cpp
  src/ipc_bus.cpp
  src/ipc_hub.cpp
  src/ipc_socket.cpp
  src/sim_bus.cpp
  src/bus_uri.cpp
  src/reconnecting_bus.cpp

  # executors, and the driver that runs the engines on one
  src/sim_executor.cpp
  src/realtime_executor.cpp
  src/service_driver.cpp

  # files: stored parameters (CiA 301 0x1010/0x1011), EDS files
  src/parameter_store.cpp
  src/eds_file.cpp
)
target_link_libraries(canopen_io PUBLIC canopen_core PRIVATE Threads::Threads)

ds402_library(NAME canopen_text NO_HEADERS)
target_sources(canopen_text PRIVATE
  src/cansend_syntax.cpp
  src/candump_format.cpp
  src/pcap_writer.cpp
  src/canopen_decode.cpp
)
target_link_libraries(canopen_text PUBLIC canopen_core)

add_library(canopen INTERFACE)
add_library(ds402::canopen ALIAS canopen)
target_link_libraries(canopen INTERFACE canopen_core canopen_io canopen_text)
if(DS402_INSTALL)
  install(TARGETS canopen EXPORT ds402Targets)
endif()

# The pieces of ds402-can that are tested on their own (test/canopen): candump's
# filters, canplayer's timing, the socketcand protocol and bridge.
add_library(ds402_can_tools STATIC
  tools/candump_filter.cpp
  tools/can_player.cpp
  tools/socketcand_protocol.cpp
  tools/socketcand_bridge.cpp)
target_include_directories(ds402_can_tools PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools)
target_link_libraries(ds402_can_tools PUBLIC ds402::canopen)
ds402_warnings(ds402_can_tools)

ds402_program(NAME ds402-can
  SOURCES tools/ds402_can.cpp
  LIBRARIES ds402::canopen ds402_can_tools ds402_cli)
