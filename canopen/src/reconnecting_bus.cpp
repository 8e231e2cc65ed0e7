#include "canopen/reconnecting_bus.hpp"

#include <fmt/format.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <stdexcept>
#include <system_error>

namespace canopen {

namespace {

std::system_error errno_error(const char* what) {
  return std::system_error(errno, std::generic_category(), what);
}

double seconds(std::chrono::steady_clock::duration d) {
  return std::chrono::duration<double>(d).count();
}

}  // namespace

ReconnectingBus::ReconnectingBus(Connect connect, Backoff backoff,
                                 std::shared_ptr<spdlog::logger> logger)
    : connect_(std::move(connect)),
      backoff_(backoff),
      logger_(logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.reconnect")) {
  if (!connect_)
    throw std::invalid_argument("ReconnectingBus: no connect function");
  if (backoff_.first.count() <= 0 || backoff_.max < backoff_.first)
    throw std::invalid_argument("ReconnectingBus: the back-off needs 0 < first <= max");
  epoll_fd_ = ::epoll_create1(EPOLL_CLOEXEC);
  if (epoll_fd_ < 0)
    throw errno_error("ReconnectingBus: epoll_create1");
  timer_fd_ = ::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
  if (timer_fd_ < 0) {
    const auto e = errno_error("ReconnectingBus: timerfd_create");
    ::close(epoll_fd_);
    throw e;
  }
  lost_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (lost_fd_ < 0) {
    const auto e = errno_error("ReconnectingBus: eventfd");
    ::close(timer_fd_);
    ::close(epoll_fd_);
    throw e;
  }
  try {
    for (const int fd : {timer_fd_, lost_fd_}) {
      epoll_event ev{};
      ev.events = EPOLLIN;
      ev.data.fd = fd;
      if (::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, fd, &ev) != 0)
        throw errno_error("ReconnectingBus: epoll_ctl");
    }
    adopt(connect_());
  } catch (...) {
    bus_.reset();
    ::close(lost_fd_);
    ::close(timer_fd_);
    ::close(epoll_fd_);
    throw;
  }
}

ReconnectingBus::~ReconnectingBus() {
  bus_.reset();
  ::close(lost_fd_);
  ::close(timer_fd_);
  ::close(epoll_fd_);
}

void ReconnectingBus::adopt(std::unique_ptr<Bus> bus) {
  if (!bus)
    throw std::invalid_argument("ReconnectingBus: the connect function gave no endpoint");
  if (bus->fd() < 0)
    throw std::invalid_argument(
        "ReconnectingBus: an endpoint without a file descriptor (sim:) needs no reconnecting");
  if (!filters_.empty())
    (void)bus->set_filters(filters_);
  if (error_frames_)
    (void)bus->set_error_frames(true);
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.fd = bus->fd();
  if (::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, bus->fd(), &ev) != 0)
    throw errno_error("ReconnectingBus: epoll_ctl");
  if (held_)
    bus->hold();
  interface_name_ = bus->interface_name();
  fd_capable_ = bus->fd_capable();
  bus_ = std::move(bus);
}

void ReconnectingBus::lose() {
  error_ = bus_->error() ? bus_->error() : make_error_code(BusErrc::Disconnected);
  past_ += bus_->counters();
  (void)::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, bus_->fd(), nullptr);
  bus_.reset();
  lost_at_ = std::chrono::steady_clock::now();
  const std::uint64_t one = 1;
  [[maybe_unused]] const auto written = ::write(lost_fd_, &one, sizeof one);
  wait_ = backoff_.first;
  logger_->warn(
      "{}: the bus went away ({}); reconnecting, first attempt in {} ms, then doubling up to {} ms",
      interface_name_, error_.message(), backoff_.first.count(), backoff_.max.count());
  arm(wait_);
}

void ReconnectingBus::arm(std::chrono::milliseconds wait) {
  itimerspec spec{};
  spec.it_value.tv_sec = static_cast<time_t>(wait.count() / 1000);
  spec.it_value.tv_nsec = static_cast<long>((wait.count() % 1000) * 1'000'000);
  if (::timerfd_settime(timer_fd_, 0, &spec, nullptr) != 0) {
    logger_->error("{}: cannot arm the reconnect timer: {}", interface_name_,
                   std::error_code(errno, std::generic_category()).message());
    return;
  }
  next_attempt_ = std::chrono::steady_clock::now() + wait;
}

void ReconnectingBus::attempt_if_due() {
  std::uint64_t losses = 0;
  [[maybe_unused]] const auto taken = ::read(lost_fd_, &losses, sizeof losses);  // EAGAIN: none
  if (!next_attempt_)
    return;
  std::uint64_t expirations = 0;
  if (::read(timer_fd_, &expirations, sizeof expirations) !=
      static_cast<ssize_t>(sizeof expirations))
    return;  // EAGAIN: not due yet
  next_attempt_.reset();
  try {
    adopt(connect_());
  } catch (const std::system_error& e) {
    error_ = e.code();
  } catch (const std::exception&) {
    error_ = make_error_code(BusErrc::Disconnected);
  }
  if (!bus_) {
    wait_ = std::min(wait_ * 2, backoff_.max);
    logger_->debug("{}: reconnecting failed ({}); next attempt in {} ms", interface_name_,
                   error_.message(), wait_.count());
    arm(wait_);
    return;
  }
  ++reconnects_;
  logger_->info("{}: reconnected after {:.3f} s", interface_name_,
                seconds(std::chrono::steady_clock::now() -
                        lost_at_.value_or(std::chrono::steady_clock::now())));
  error_.clear();
  lost_at_.reset();
}

void ReconnectingBus::check_link() {
  if (bus_ && bus_->link_state() == LinkState::Disconnected)
    lose();
}

std::error_code ReconnectingBus::send(const Frame& frame) {
  if (!bus_) {
    ++refused_;
    return make_error_code(BusErrc::Disconnected);
  }
  const std::error_code ec = bus_->send(frame);
  if (ec)
    check_link();
  return ec;
}

std::optional<RxFrame> ReconnectingBus::receive() {
  attempt_if_due();
  if (!bus_)
    return std::nullopt;
  auto rx = bus_->receive();
  check_link();
  return rx;
}

std::size_t ReconnectingBus::receive_many(std::span<RxFrame> out) {
  attempt_if_due();
  if (!bus_)
    return 0;
  const std::size_t n = bus_->receive_many(out);
  check_link();
  return n;
}

void ReconnectingBus::hold() noexcept {
  held_ = true;
  if (bus_)
    bus_->hold();
}

void ReconnectingBus::flush() {
  held_ = false;
  if (!bus_)
    return;
  bus_->flush();
  check_link();
}

LinkState ReconnectingBus::link_state() const noexcept {
  return bus_ ? bus_->link_state() : LinkState::Down;
}

std::error_code ReconnectingBus::error() const noexcept {
  if (bus_)
    return bus_->error();
  return error_ ? error_ : make_error_code(BusErrc::Disconnected);
}

std::error_code ReconnectingBus::set_filters(std::span<const Filter> filters) {
  filters_.assign(filters.begin(), filters.end());
  return bus_ ? bus_->set_filters(filters) : std::error_code{};
}

std::error_code ReconnectingBus::set_error_frames(bool on) {
  error_frames_ = on;
  return bus_ ? bus_->set_error_frames(on) : std::error_code{};
}

BusCounters ReconnectingBus::counters() const {
  BusCounters c = past_;
  c.tx_dropped += refused_;
  if (bus_)
    c += bus_->counters();
  return c;
}

std::unique_ptr<Bus> open_reconnecting(const BusUri& uri, std::shared_ptr<spdlog::logger> logger) {
  if (uri.kind != BusUri::Kind::Ipc)
    return open_bus(uri);
  return std::make_unique<ReconnectingBus>([uri] { return open_bus(uri); },
                                           ReconnectingBus::Backoff{}, std::move(logger));
}

}  // namespace canopen
