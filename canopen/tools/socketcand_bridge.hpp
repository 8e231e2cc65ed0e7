#pragma once
// A socketcand server in front of one bus (ds402-can socketcand URI): each TCP
// client speaks the protocol of socketcand_protocol.hpp; in raw mode it gets
// every frame of the bus, and what it sends goes onto the bus.
//
// Ordering, as on the bus itself: the bridge is one client of the bus; frames
// leave for the bus in the order the bridge reads them from its clients, and
// every frame, from the bus or from a client, reaches each raw-mode client in
// the one order the bridge handles them, never echoed to the client that sent
// it (as the ipc: hub does not echo).
//
// Bounds: a client's unsent output is capped (kMaxQueuedBytes); what does not
// fit is dropped for that client and counted, so a slow reader never stalls
// the bus or the others. A malformed message is answered < error ... >; a
// message over SocketcandSession::kMaxMessage bytes or too many errors drops
// the client. At most kMaxClients at once; one more is greeted with an error
// and closed.

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include <spdlog/logger.h>

#include "canopen/bus.hpp"

namespace canopen::socketcand {

/// "HOST:PORT" (IPv4, PORT 0 for any free port) as --listen takes it.
struct ListenAddress {
  std::string host = "127.0.0.1";
  std::uint16_t port = 29536;
  /// Throws std::invalid_argument saying what is wrong and what to write.
  static ListenAddress parse(std::string_view text);
  bool loopback() const;
};

struct BridgeStats {
  std::uint64_t clients = 0;         ///< connections accepted
  std::uint64_t to_bus = 0;          ///< frames clients sent onto the bus
  std::uint64_t from_bus = 0;        ///< frames read from the bus
  std::uint64_t not_carried = 0;     ///< bus frames the frame message cannot carry (RTR, error, FD)
  std::uint64_t dropped = 0;         ///< messages dropped for slow clients
  std::uint64_t bus_send_failed = 0; ///< client frames the bus refused
};

class SocketcandBridge {
 public:
  static constexpr std::size_t kMaxClients = 32;
  static constexpr std::size_t kMaxQueuedBytes = 1 << 20;

  /// Binds and listens; throws std::system_error naming the address on failure.
  /// `bus_name` is the name clients open (the bus's interface name).
  SocketcandBridge(Bus& bus, std::string bus_name, const ListenAddress& listen,
                   std::shared_ptr<spdlog::logger> logger);
  ~SocketcandBridge();
  SocketcandBridge(const SocketcandBridge&) = delete;
  SocketcandBridge& operator=(const SocketcandBridge&) = delete;

  /// The port listened on (the one chosen when --listen gave port 0).
  std::uint16_t port() const { return port_; }

  /// Serves until stop() or until the bus fails (then throws std::system_error).
  void run();
  /// Async-signal-safe: makes run() return.
  void stop() noexcept;

  BridgeStats stats() const { return stats_; }

 private:
  struct Client;
  void accept_client();
  void read_client(Client& client);
  void flush_client(Client& client);
  void queue(Client& client, std::string message);
  void drain_bus();
  void relay(const RxFrame& rx, const Client* from);

  Bus& bus_;
  std::string bus_name_;
  std::shared_ptr<spdlog::logger> logger_;
  int listen_fd_ = -1;
  int stop_fd_ = -1;
  std::uint16_t port_ = 0;
  std::vector<std::unique_ptr<Client>> clients_;
  BridgeStats stats_;
};

}  // namespace canopen::socketcand
