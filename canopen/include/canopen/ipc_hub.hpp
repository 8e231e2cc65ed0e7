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
// Memory: a client's queue holds only the frames waiting for it (it grows as
// frames arrive, up to queue_limit, and gives its memory back as they are
// written and when the client leaves), so an idle client costs a few hundred
// bytes and the most the queues can hold is max_clients x queue_limit frames of
// 73 bytes.
//
// Who may connect (canopen/ipc_access.hpp): the hub refuses a socket folder that
// another user could change, and every client whose credentials (SO_PEERCRED)
// are not its own user's or, with Options::access.group, its group's. It
// serves at most max_clients at once. A refused client gets one packet that is
// not a frame, the text "ds402-ipc refused (full|peer): why and what to do",
// and the hub hangs up; the hub logs the first refusal of a burst at once and
// then a summary at most every two seconds, never a line per connection.
// Accepting is bounded per round (kAcceptsPerRound), so a flood of connections
// cannot starve the forwarding of frames.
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

#include "canopen/ipc_access.hpp"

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
  std::uint64_t refused_full = 0;   ///< connections refused because max_clients were connected
  std::uint64_t refused_peers = 0;  ///< connections refused for their user (SO_PEERCRED)
  std::vector<IpcHubClientStats> clients;  ///< currently connected, in connect order
};

class IpcHub {
 public:
  /// 256: room for every node-ID of a bus each on a connection of its own,
  /// while the queues stay bounded at 256 x 4096 x 73 bytes (77 MB) even if
  /// no client ever read.
  static constexpr std::size_t kDefaultMaxClients = 256;
  /// Connections accepted per round of events at most: a burst of connects is
  /// taken in steps, with the frames of the round forwarded between them.
  static constexpr std::size_t kAcceptsPerRound = 16;

  struct Options {
    std::string socket_path;         ///< e.g. ipc_directory() + "/ds402.sock"
    std::size_t queue_limit = 4096;  ///< frames queued per client before it drops (1 .. 1Mi)
    /// Clients served at once (1 .. 1Mi); one more is refused (see above).
    /// Each is a file descriptor: the hub raises the process's soft
    /// RLIMIT_NOFILE when it is too low for this many (never above the hard
    /// limit; a warning says what is left when even that is too low).
    std::size_t max_clients = kDefaultMaxClients;
    /// Socket file permissions; with access.group, 0600 becomes 0660 and the
    /// socket's group is set to it.
    unsigned mode = 0600;
    /// Who besides this process's user may connect (ipc:NAME?group=GROUP).
    IpcAccess access{};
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

  /// Binds and listens. Creates the socket's folder (mode 0700) when missing,
  /// and refuses one another user could change (BusErrc::UnsafeFolder, see
  /// canopen/ipc_access.hpp).
  /// A stale socket file of a dead hub (connect gives ECONNREFUSED) is removed
  /// and replaced, with a log line. Throws std::system_error with
  /// errc::address_in_use when another hub serves the path, and with the errno
  /// otherwise (a non-socket file at the path, a folder it cannot create, a
  /// path too long); std::invalid_argument for a queue_limit or max_clients
  /// outside 1..1Mi, or an access.group that does not exist.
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
  static std::unique_ptr<IpcHub> serve_if_absent(Options options,
                                                 std::shared_ptr<spdlog::logger> logger);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace canopen
