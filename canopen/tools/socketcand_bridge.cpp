#include "socketcand_bridge.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fmt/format.h>

#include <cerrno>
#include <charconv>
#include <chrono>
#include <stdexcept>
#include <system_error>

#include "socketcand_protocol.hpp"

namespace canopen::socketcand {

namespace {

std::system_error os_error(const std::string& what) {
  return std::system_error(errno, std::generic_category(), what);
}

std::chrono::nanoseconds wall_clock_now() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::system_clock::now().time_since_epoch());
}

}  // namespace

ListenAddress ListenAddress::parse(std::string_view text) {
  const auto colon = text.rfind(':');
  if (colon == std::string_view::npos || colon == 0 || colon + 1 == text.size()) {
    throw std::invalid_argument(fmt::format(
        "--listen '{}' is not HOST:PORT (e.g. 127.0.0.1:29536; port 0 picks a free one)", text));
  }
  ListenAddress out;
  out.host = std::string(text.substr(0, colon));
  in_addr addr{};
  if (::inet_pton(AF_INET, out.host.c_str(), &addr) != 1) {
    throw std::invalid_argument(
        fmt::format("--listen host '{}' is not an IPv4 address (e.g. 127.0.0.1, 0.0.0.0)", out.host));
  }
  const auto port_text = text.substr(colon + 1);
  unsigned port = 0;
  const auto [p, ec] = std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (ec != std::errc{} || p != port_text.data() + port_text.size() || port > 65535) {
    throw std::invalid_argument(fmt::format("--listen port '{}' is not 0-65535", port_text));
  }
  out.port = static_cast<std::uint16_t>(port);
  return out;
}

bool ListenAddress::loopback() const {
  in_addr addr{};
  return ::inet_pton(AF_INET, host.c_str(), &addr) == 1 && (ntohl(addr.s_addr) >> 24) == 127;
}

struct SocketcandBridge::Client {
  int fd = -1;
  std::string peer;
  SocketcandSession session;
  std::string out;  // bytes not yet written
  std::uint64_t dropped = 0;
  bool closing = false;  // write what is queued, then close
  Client(int f, std::string p, std::string bus) : fd(f), peer(std::move(p)), session(std::move(bus)) {}
};

SocketcandBridge::SocketcandBridge(Bus& bus, std::string bus_name, const ListenAddress& listen,
                                   std::shared_ptr<spdlog::logger> logger)
    : bus_(bus), bus_name_(std::move(bus_name)), logger_(std::move(logger)) {
  const std::string where = fmt::format("{}:{}", listen.host, listen.port);
  listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0)
    throw os_error("socket for " + where);
  const int one = 1;
  ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(listen.port);
  ::inet_pton(AF_INET, listen.host.c_str(), &addr.sin_addr);
  if (::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 ||
      ::listen(listen_fd_, 16) != 0) {
    const auto e = os_error("cannot listen on " + where);
    ::close(listen_fd_);
    throw e;
  }
  socklen_t len = sizeof addr;
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
  stop_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (stop_fd_ < 0) {
    const auto e = os_error("eventfd");
    ::close(listen_fd_);
    throw e;
  }
}

SocketcandBridge::~SocketcandBridge() {
  for (auto& c : clients_) ::close(c->fd);
  ::close(listen_fd_);
  ::close(stop_fd_);
}

void SocketcandBridge::stop() noexcept {
  const std::uint64_t one = 1;
  [[maybe_unused]] const auto n = ::write(stop_fd_, &one, sizeof one);
}

void SocketcandBridge::queue(Client& client, std::string message) {
  if (client.out.size() + message.size() > kMaxQueuedBytes) {
    ++client.dropped;
    ++stats_.dropped;
    return;
  }
  client.out += message;
}

void SocketcandBridge::accept_client() {
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  const int fd = ::accept4(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len,
                           SOCK_NONBLOCK | SOCK_CLOEXEC);
  if (fd < 0)
    return;  // the peer gave up already (ECONNABORTED) or EAGAIN: nothing to do
  char host[INET_ADDRSTRLEN] = "?";
  ::inet_ntop(AF_INET, &addr.sin_addr, host, sizeof host);
  const std::string peer = fmt::format("{}:{}", host, ntohs(addr.sin_port));
  const int one = 1;
  // Each message its own segment at once: python-can's client reads "< hi >"
  // and each "< ok >" with one recv() and compares it whole.
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  if (clients_.size() >= kMaxClients) {
    const std::string refusal = fmt::format("< error this bridge serves at most {} clients >", kMaxClients);
    [[maybe_unused]] const auto n = ::send(fd, refusal.data(), refusal.size(), MSG_NOSIGNAL);
    ::close(fd);
    logger_->warn("refused {}: already {} clients", peer, kMaxClients);
    return;
  }
  ++stats_.clients;
  auto client = std::make_unique<Client>(fd, peer, bus_name_);
  queue(*client, std::string(kGreeting));
  logger_->info("client {} connected", peer);
  clients_.push_back(std::move(client));
  flush_client(*clients_.back());
}

void SocketcandBridge::read_client(Client& client) {
  char buffer[4096];
  const auto n = ::recv(client.fd, buffer, sizeof buffer, 0);
  if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR)) {
    client.closing = true;
    client.out.clear();
    return;
  }
  if (n < 0)
    return;
  auto out = client.session.feed(std::string_view(buffer, static_cast<std::size_t>(n)));
  for (auto& reply : out.replies) queue(client, std::move(reply));
  for (const Frame& frame : out.frames) {
    if (const auto ec = bus_.send(frame)) {
      ++stats_.bus_send_failed;
      queue(client, fmt::format("< error the bus refused the frame: {} >", ec.message()));
      continue;
    }
    ++stats_.to_bus;
    relay(RxFrame{frame, wall_clock_now()}, &client);  // the other clients see it, as on a bus
  }
  if (out.close) {
    logger_->warn("dropping client {}: {}", client.peer, out.close_reason);
    client.closing = true;
  }
}

void SocketcandBridge::flush_client(Client& client) {
  while (!client.out.empty()) {
    const auto n = ::send(client.fd, client.out.data(), client.out.size(), MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EAGAIN || errno == EINTR)
        return;
      client.closing = true;
      client.out.clear();
      return;
    }
    client.out.erase(0, static_cast<std::size_t>(n));
  }
}

void SocketcandBridge::relay(const RxFrame& rx, const Client* from) {
  const auto message = frame_message(rx);
  if (!message) {
    ++stats_.not_carried;
    return;
  }
  for (auto& c : clients_) {
    if (c.get() != from && !c->closing && c->session.raw())
      queue(*c, *message);
  }
}

void SocketcandBridge::drain_bus() {
  while (auto rx = bus_.receive()) {
    ++stats_.from_bus;
    relay(*rx, nullptr);
  }
}

void SocketcandBridge::run() {
  std::vector<pollfd> fds;
  for (;;) {
    fds.clear();
    fds.push_back({stop_fd_, POLLIN, 0});
    fds.push_back({listen_fd_, POLLIN, 0});
    fds.push_back({bus_.fd(), POLLIN, 0});
    for (auto& c : clients_) {
      short events = c->closing ? 0 : POLLIN;
      if (!c->out.empty())
        events = static_cast<short>(events | POLLOUT);
      fds.push_back({c->fd, events, 0});
    }
    if (::poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR)
        continue;
      throw os_error("poll");
    }
    if (fds[0].revents != 0)
      return;
    // Clients first, then the bus: a turn's frames keep the order they were read in.
    for (std::size_t i = 0; i < clients_.size(); ++i) {
      const short re = fds[3 + i].revents;
      if ((re & (POLLIN | POLLHUP | POLLERR)) != 0 && !clients_[i]->closing)
        read_client(*clients_[i]);
    }
    if ((fds[2].revents & POLLIN) != 0)
      drain_bus();
    if ((fds[2].revents & (POLLERR | POLLHUP)) != 0) {
      for (auto& c : clients_) flush_client(*c);  // what was read before the end still goes out
      throw std::system_error(make_error_code(BusErrc::Disconnected), "the bus went away");
    }
    if ((fds[1].revents & POLLIN) != 0)
      accept_client();
    for (auto& c : clients_) flush_client(*c);
    std::erase_if(clients_, [&](const std::unique_ptr<Client>& c) {
      if (!c->closing || !c->out.empty())
        return false;
      logger_->info("client {} gone{}", c->peer,
                    c->dropped != 0 ? fmt::format(" ({} messages dropped: it read too slowly)", c->dropped) : "");
      ::close(c->fd);
      return true;
    });
  }
}

}  // namespace canopen::socketcand
