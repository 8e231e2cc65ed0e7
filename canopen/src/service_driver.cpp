#include "canopen/service_driver.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace canopen {

namespace {

// on_time() rounds at one instant before an engine that stays due counts as
// stalled (see the header).
constexpr int kMaxRoundsPerInstant = 8;

bool is_power_of_two(std::uint64_t n) {
  return n != 0 && (n & (n - 1)) == 0;
}

}  // namespace

struct ServiceDriver::Impl final : FrameSink {
  Impl(ServiceDriver& d, std::shared_ptr<spdlog::logger> l)
      : driver(d), logger(l ? std::move(l) : std::make_shared<spdlog::logger>("canopen.driver")) {}

  ServiceDriver& driver;
  std::shared_ptr<spdlog::logger> logger;
  std::vector<Service*> services;  // null: removed during a dispatch, erased after it
  int dispatching = 0;
  bool has_removed = false;
  TimerId timer = 0;
  std::optional<TimePoint> armed_at;
  std::uint64_t failed_sends = 0;

  void send(const Frame& frame) override {
    const std::error_code ec = driver.bus_.send(frame);
    if (!ec)
      return;
    ++failed_sends;
    const auto level = is_power_of_two(failed_sends) ? spdlog::level::warn : spdlog::level::debug;
    logger->log(level, "{}: could not send frame {:0{}X} [{}]: {} ({} failed send{} so far)",
                driver.bus_.interface_name(), frame.id, frame.is_extended() ? 8 : 3, frame.len,
                ec.message(), failed_sends, failed_sends == 1 ? "" : "s");
  }

  // Runs `fn` on every engine, tolerating add()/remove() from inside it.
  template <typename Fn>
  void for_each_service(Fn&& fn) {
    ++dispatching;
    struct Done {
      Impl& impl;
      ~Done() {
        if (--impl.dispatching == 0 && impl.has_removed) {
          std::erase(impl.services, nullptr);
          impl.has_removed = false;
        }
      }
    } done{*this};
    for (std::size_t i = 0; i < services.size(); ++i) {
      if (Service* s = services[i])
        fn(*s);
    }
  }

  std::optional<TimePoint> earliest() const {
    std::optional<TimePoint> e;
    for (const Service* s : services) {
      if (s == nullptr)
        continue;
      if (const auto d = s->next_deadline(); d && (!e || *d < *e))
        e = d;
    }
    return e;
  }

  void arm(std::optional<TimePoint> when) {
    if (when == armed_at && (timer != 0 || !when))
      return;
    if (timer != 0)
      driver.executor_.cancel(timer);
    timer = 0;
    armed_at = when;
    if (when)
      timer = driver.executor_.schedule_at(*when, [this] { on_timer(); });
  }

  void rearm() { arm(earliest()); }

  void on_frame(const RxFrame& rx) {
    if (rx.frame.is_error())
      return;
    const TimePoint now = driver.executor_.now();
    for_each_service([&](Service& s) { s.on_frame(rx.frame, now, *this); });
    rearm();
  }

  void on_link(LinkState state) {
    const TimePoint now = driver.executor_.now();
    for_each_service([&](Service& s) { s.on_link_change(state, now, *this); });
    rearm();
  }

  void on_timer() {
    timer = 0;
    armed_at.reset();
    const TimePoint now = driver.executor_.now();
    for (int round = 0; round < kMaxRoundsPerInstant; ++round) {
      for_each_service([&](Service& s) {
        if (const auto d = s.next_deadline(); d && *d <= now)
          s.on_time(now, *this);
      });
      const auto next = earliest();
      if (!next || *next > now) {
        arm(next);
        return;
      }
    }
    logger->error(
        "{}: an engine still asks to be woken at or before t = {} ns after {} on_time() rounds at "
        "that time (it must move its next_deadline() past the time it handled); retrying in {} ms",
        driver.bus_.interface_name(), now.time_since_epoch().count(), kMaxRoundsPerInstant,
        std::chrono::duration_cast<std::chrono::milliseconds>(kStalledRetry).count());
    arm(now + kStalledRetry);
  }
};

ServiceDriver::ServiceDriver(Executor& executor, Bus& bus, std::shared_ptr<spdlog::logger> logger)
    : executor_(executor), bus_(bus), impl_(std::make_unique<Impl>(*this, std::move(logger))) {
  Impl* impl = impl_.get();
  executor_.watch(
      bus_, [impl](const RxFrame& rx) { impl->on_frame(rx); },
      [impl](LinkState state) { impl->on_link(state); });
}

ServiceDriver::~ServiceDriver() {
  executor_.unwatch(bus_);
  if (impl_->timer != 0)
    executor_.cancel(impl_->timer);
}

void ServiceDriver::add(Service& service) {
  if (std::find(impl_->services.begin(), impl_->services.end(), &service) ==
      impl_->services.end()) {
    impl_->services.push_back(&service);
  }
  impl_->rearm();
}

void ServiceDriver::remove(Service& service) {
  auto it = std::find(impl_->services.begin(), impl_->services.end(), &service);
  if (it != impl_->services.end()) {
    if (impl_->dispatching > 0) {
      *it = nullptr;
      impl_->has_removed = true;
    } else {
      impl_->services.erase(it);
    }
  }
  impl_->rearm();
}

FrameSink& ServiceDriver::sink() {
  return *impl_;
}

void ServiceDriver::poke() {
  impl_->rearm();
}

std::optional<TimePoint> ServiceDriver::armed_deadline() const {
  return impl_->armed_at;
}

std::uint64_t ServiceDriver::failed_sends() const {
  return impl_->failed_sends;
}

}  // namespace canopen
