# canopen: CAN frames, transports, executors, and the CiA 301 protocol engines.
# Nothing here knows about CiA 402 or robots.

ds402_library(NAME canopen)

target_sources(canopen PRIVATE
  # frames, filters, URIs, text and capture formats
  src/frame.cpp
  src/bus.cpp
  src/linux_can.cpp
  src/bus_uri.cpp
  src/cansend_syntax.cpp
  src/candump_format.cpp
  src/pcap_writer.cpp
  src/canopen_decode.cpp

  # transports
  src/socketcan_bus.cpp
  src/ipc_bus.cpp
  src/ipc_hub.cpp
  src/ipc_socket.cpp
  src/sim_bus.cpp

  # executors
  src/sim_executor.cpp
  src/realtime_executor.cpp
  src/service_driver.cpp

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

  # CiA 301/306: EDS and parameter storage
  src/eds_writer.cpp
  src/eds_reader.cpp
  src/parameter_store.cpp
)

target_link_libraries(canopen
  PUBLIC spdlog::spdlog fmt::fmt
  PRIVATE Threads::Threads)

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
  LIBRARIES ds402::canopen ds402_can_tools CLI11::CLI11)
add_subdirectory(cia402)
