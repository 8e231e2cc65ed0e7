#pragma once
// The hub of the ipc: userspace bus (docs/ARCHITECTURE.md "How a frame travels", README "Bus URIs"). It listens
// on an AF_UNIX SOCK_SEQPACKET socket (owner-only permissions by default), and
// delivers every frame a client writes to every other client, in one global
// order, never back to its sender. Each client has a bounded queue; a client
// that does not read loses frames (counted, logged), it never stalls the others.
// What it loses are the newest frames: its queue keeps the oldest, as a CAN
// controller's full receive FIFO does. The first drop is logged at once, then a
// summary at most every two seconds while it keeps dropping, and a line when it
// has caught up.
//
// Wire contract (fixed, other tools speak it): each packet is exactly one Linux
// struct can_frame (16 bytes) or struct canfd_frame (72 bytes) as laid out in
// <linux/can.h>. A client that writes anything else (another size, a length
// field out of range) is disconnected with a log line and counted.
//
// Ordering: the hub is one thread; the order in which it reads frames is the
// bus order, and each client's queue is appended in that order. A client
// therefore sees a subsequence of the bus order: all of it minus its own
// frames and minus what its full queue dropped.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <spdlog/logger.h>

namespace canopen {

struct IpcHubClientStats {
  int id = 0;   ///< the hub's number for the connection (1, 2, ... in connect order)
  int pid = 0;  ///< the client's process (SO_PEERCRED), 0 if unknown
  std::uint64_t frames_in = 0;   ///< frames this client wrote
  std::uint64_t frames_out = 0;  ///< frames delivered to it (written to its socket)
  std::uint64_t dropped = 0;     ///< frames it lost because its queue was full
  std::size_t queued = 0;        ///< frames waiting in its queue now
};

struct IpcHubStats {
  std::uint64_t frames = 0;       ///< frames accepted from clients
  std::uint64_t dropped = 0;      ///< sum over clients, including those gone
  std::uint64_t bad_packets = 0;  ///< packets of the wrong size (their sender is disconnected)
  std::uint64_t connects = 0;
  std::vector<IpcHubClientStats> clients;  ///< currently connected, in connect order
};

class IpcHub {
 public:
  struct Options {
    std::string socket_path;         ///< e.g. ipc_directory() + "/ds402.sock"
    std::size_t queue_limit = 4096;  ///< frames queued per client before it drops (1 .. 1Mi)
    unsigned mode = 0600;            ///< socket file permissions
    /// After a round of events that carried frames, the hub keeps polling its
    /// sockets without sleeping for this long (yielding the CPU between
    /// polls), so that an answer arriving within it is forwarded without a
    /// thread wakeup: up to two wakeups less per SDO round trip. Costs up to
    /// this much CPU time per burst of traffic (2.5 % of a core at a 2 ms
    /// SYNC cycle with 50 us), and on a machine whose cores are all busy the
    /// polling competes with the threads it waits for. Off (0) by default:
    /// the hub sleeps whenever nothing is waiting. test/bench/bench_sdo.cpp
    /// measures both.
    std::chrono::microseconds busy_poll{0};
  };

  /// Binds and listens. Creates the socket's folder (mode 0700) when missing.
  /// A stale socket file of a dead hub (connect gives ECONNREFUSED) is removed
  /// and replaced, with a log line. Throws std::system_error with
  /// errc::address_in_use when another hub serves the path, and with the errno
  /// otherwise (a non-socket file at the path, a folder it cannot create, a
  /// path too long); std::invalid_argument for a queue_limit outside 1..1Mi.
  /// A null logger logs nothing.
  IpcHub(Options options, std::shared_ptr<spdlog::logger> logger);
  /// Stops (joining the thread of start()), disconnects the clients, and removes
  /// the socket file if it is still this hub's. Call it only once run() has
  /// returned when run() serves on a thread of the caller's.
  ~IpcHub();

  IpcHub(const IpcHub&) = delete;
  IpcHub& operator=(const IpcHub&) = delete;

  /// Serves on the calling thread until stop(). Throws std::logic_error when the
  /// hub is already serving (run() twice, or after start()).
  void run();
  /// Serves on a thread of its own until stop() or destruction.
  void start();
  /// Ends run() / the thread; callable from any thread and from a signal
  /// handler (an atomic flag and one write() to an eventfd). A stopped hub stays
  /// stopped: run() returns at once; clients stay connected until destruction.
  void stop() noexcept;

  /// A consistent snapshot, safe from any thread while the hub serves. The hub
  /// updates its counters once per round of events, so after a frame has gone
  /// through the hub, stats() reflects every event the hub saw with it.
  IpcHubStats stats() const;
  const std::string& socket_path() const;

  /// True when a hub accepts connections at `socket_path` (it connects and
  /// hangs up at once; that hub logs the short visit). Never throws.
  static bool is_serving(const std::string& socket_path);

  /// The library call the emulator uses: a started hub when none serves the
  /// path yet, or nullptr when one already does (also when another process wins
  /// the race to bind it). Other failures throw as the constructor does.
  static std::unique_ptr<IpcHub> serve_if_absent(const std::string& socket_path,
                                                 std::shared_ptr<spdlog::logger> logger);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// ${DS402_IPC_DIR:-/tmp/ds402-ipc} (without a trailing slash): the folder of
/// the ipc:NAME sockets, NAME.sock each.
std::string ipc_directory();

}  // namespace canopen
