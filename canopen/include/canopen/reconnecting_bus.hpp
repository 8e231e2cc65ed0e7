#pragma once
// A bus endpoint that outlives its connection: it wraps the endpoint a
// `connect` function opens (an IpcBus, a SocketCanBus) and, when that one's
// link is Disconnected for good (the ipc: hub hung up, the interface was
// removed), drops it and opens a new one with bounded back-off: the first
// attempt `Backoff::first` after the loss, each failed attempt doubling the
// wait up to `Backoff::max`, for as long as the object lives. A connection
// that succeeds starts the next loss at `first` again.
//
// To its executor it is one Bus with one file descriptor for its whole life:
// fd() is an epoll descriptor holding the current endpoint's descriptor and
// a timerfd for the back-off, so it polls readable when frames wait or when
// an attempt is due; receive_many() (or receive()) makes the attempt. No
// thread, no sleep: the attempts run on the executor's thread, inside
// receive calls.
//
// While it reconnects, link_state() is Down (CiA-wise a bus that carries
// nothing now and will again, Bus's "the endpoint stays usable"), error() says
// why (BusErrc::Disconnected, or the last attempt's error), send() refuses
// with BusErrc::Disconnected (counted in tx_dropped) and nothing is received.
// Filters and the error-frame setting are applied again to each new endpoint.
// counters() add up every endpoint's; reconnects() counts the new ones.
//
// Threading: as every Bus, one thread (the executor's).

#include <spdlog/logger.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/bus_uri.hpp"

namespace canopen {

class ReconnectingBus final : public Bus {
 public:
  using Connect = std::function<std::unique_ptr<Bus>()>;
  struct Backoff {
    std::chrono::milliseconds first{50};  ///< the first attempt after a loss
    std::chrono::milliseconds max{2000};  ///< the longest wait between two attempts
  };

  /// Opens the first endpoint at once: what `connect` throws, this throws
  /// (a program that cannot reach its bus at start says so and exits). Also
  /// throws std::system_error if the kernel refuses the epoll or timerfd.
  ReconnectingBus(Connect connect, Backoff backoff, std::shared_ptr<spdlog::logger> logger);
  ~ReconnectingBus() override;

  std::error_code send(const Frame& frame) override;
  std::optional<RxFrame> receive() override;
  std::size_t receive_many(std::span<RxFrame> out) override;
  void hold() noexcept override;
  void flush() override;

  /// The endpoint's while connected; Down while reconnecting.
  LinkState link_state() const noexcept override;
  std::error_code error() const noexcept override;

  int fd() const noexcept override { return epoll_fd_; }
  std::error_code set_filters(std::span<const Filter> filters) override;
  std::error_code set_error_frames(bool on) override;
  bool fd_capable() const noexcept override { return fd_capable_; }
  std::string interface_name() const override { return interface_name_; }
  BusCounters counters() const override;

  /// New endpoints opened after a loss.
  std::uint64_t reconnects() const noexcept { return reconnects_; }
  /// The wait before the next attempt (Backoff::first after a loss, doubled
  /// after each failed attempt up to Backoff::max); 0 while connected.
  std::chrono::milliseconds backoff() const noexcept {
    return bus_ ? std::chrono::milliseconds{0} : wait_;
  }
  /// When the next attempt is due (steady clock), while reconnecting.
  std::optional<std::chrono::steady_clock::time_point> next_attempt() const noexcept {
    return next_attempt_;
  }

 private:
  void adopt(std::unique_ptr<Bus> bus);
  void lose();
  void arm(std::chrono::milliseconds wait);
  void attempt_if_due();
  void check_link();

  Connect connect_;
  Backoff backoff_;
  std::shared_ptr<spdlog::logger> logger_;
  int epoll_fd_ = -1;
  int timer_fd_ = -1;
  // Readable from a loss until the next receive: a loss found by send() makes
  // fd() readable, so the executor reads this bus and sees its link change
  // (else it would look only when the reconnect timer fires, after the link
  // is back, and never report the outage).
  int lost_fd_ = -1;
  std::unique_ptr<Bus> bus_;
  std::error_code error_;
  std::chrono::milliseconds wait_{0};
  std::optional<std::chrono::steady_clock::time_point> next_attempt_;
  std::optional<std::chrono::steady_clock::time_point> lost_at_;
  std::vector<Filter> filters_;
  bool error_frames_ = false;
  bool held_ = false;
  bool fd_capable_ = false;
  std::string interface_name_;
  BusCounters past_;  // the counters of the endpoints already dropped
  std::uint64_t refused_ = 0;
  std::uint64_t reconnects_ = 0;
};

/// open_bus() (bus_uri.hpp) for a program that should outlive a restart of
/// its bus: an ipc: endpoint inside a ReconnectingBus (default Backoff: 50 ms
/// doubling to 2 s); SocketCAN as open_bus() gives it (an interface that goes
/// down keeps its socket, LinkState::Down, and carries frames again once up).
/// Throws what open_bus() throws when the bus cannot be reached at once.
std::unique_ptr<Bus> open_reconnecting(const BusUri& uri, std::shared_ptr<spdlog::logger> logger);

}  // namespace canopen
