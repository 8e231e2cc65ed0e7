#pragma once
// Bus URIs, parsed in one place (docs/ARCHITECTURE.md "How a frame travels"):
//
//   vcan0, can0, socketcan:vcan0   Linux SocketCAN raw socket on that interface
//   ipc:NAME                       userspace hub at NAME.sock in ipc_directory()
//                                  ($DS402_IPC_DIR, else $XDG_RUNTIME_DIR/ds402-ipc,
//                                  else /tmp/ds402-ipc-<uid>)
//   ipc:/absolute/path.sock        userspace hub at that path
//   ipc:...?group=GROUP            either, shared with the members of GROUP
//                                  (canopen/ipc_access.hpp)
//   sim:[?bitrate=N&drop=P&corrupt=P&delay=P&delay_max_us=N&seed=N]
//                                  in-memory bus on virtual time (in-process only)

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "canopen/bus.hpp"
#include "canopen/ipc_access.hpp"
#include "canopen/sim_bus.hpp"

namespace canopen {

struct BusUri {
  enum class Kind { SocketCan, Ipc, Sim };

  Kind kind = Kind::Ipc;
  std::string interface;   ///< SocketCan: the interface name
  std::string ipc_path;    ///< Ipc: the resolved socket path
  std::string ipc_name;    ///< Ipc: NAME of ipc:NAME as written; empty for ipc:/absolute/path.sock
  IpcAccess ipc_access;    ///< Ipc: who shares the bus (?group=GROUP); default the user alone
  SimBusOptions sim;       ///< Sim: bus settings

  /// Parses a URI. Throws std::invalid_argument whose what() names the bad
  /// part and lists the valid forms above. `ipc:NAME` is resolved against
  /// DS402_IPC_DIR at parse time. Rules:
  ///  - an interface name is 1..15 characters of [A-Za-z0-9_.-] (IFNAMSIZ - 1);
  ///  - NAME is 1..64 characters of [A-Za-z0-9_.-], not starting with '.', so it
  ///    can never leave the ipc directory;
  ///  - an ipc: path is absolute and fits sockaddr_un (at most 107 bytes);
  ///  - an ipc: URI may end in ?group=GROUP, GROUP 1..32 characters of
  ///    [A-Za-z0-9_.-] not starting with '-' (whether it exists is checked
  ///    when the bus is opened or served);
  ///  - sim: options are the keys above, each at most once; probabilities in
  ///    [0, 1], bitrate 1..8000000 bit/s.
  static BusUri parse(std::string_view text);

  /// The canonical spelling ("socketcan:vcan0", "ipc:/tmp/ds402-ipc-0/ds402.sock",
  /// "sim:?bitrate=500000&seed=7" listing only non-default options).
  /// parse(u.to_string()) == u except for ipc_name (the path is spelled out).
  std::string to_string() const;

  /// For messages: "ipc:NAME" as written, else to_string().
  std::string display() const;

  bool operator==(const BusUri&) const = default;
};

/// The help text listing the valid forms, used by every program's --help and errors.
std::string_view bus_uri_forms();

/// Opens a SocketCAN or ipc: endpoint. For sim:, pass the in-process SimBus to
/// attach to (std::invalid_argument without one: a sim: bus exists only inside
/// one process). Failures throw std::system_error whose message says what to do
/// (for a missing CAN kernel or interface it names the ipc: alternative).
std::unique_ptr<Bus> open_bus(const BusUri& uri, SimBus* sim = nullptr);

}  // namespace canopen
