#include "canopen/shared_bus.hpp"

#include <algorithm>
#include <deque>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>

namespace canopen {

class SharedBus::Endpoint final : public Bus {
 public:
  explicit Endpoint(SharedBus& shared) : shared_(shared) { shared_.endpoints_.push_back(this); }
  ~Endpoint() override { std::erase(shared_.endpoints_, this); }

  std::error_code send(const Frame& frame) override {
    if (!frame.valid()) return BusErrc::InvalidFrame;
    Bus& up = *shared_.upstream_;
    if (frame.is_fd() && !up.fd_capable()) return BusErrc::FdNotSupported;
    if (const auto ec = up.send(frame)) {
      ++counters_.tx_dropped;
      return ec;
    }
    ++counters_.tx_frames;
    shared_.deliver(RxFrame{frame, shared_.executor_.now().time_since_epoch()}, this);
    return {};
  }

  std::optional<RxFrame> receive() override {
    if (queue_.empty()) return std::nullopt;
    RxFrame rx = queue_.front();
    queue_.pop_front();
    return rx;
  }

  std::size_t receive_many(std::span<RxFrame> out) override {
    const std::size_t n = std::min(out.size(), queue_.size());
    std::copy_n(queue_.begin(), n, out.begin());
    queue_.erase(queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(n));
    return n;
  }

  LinkState link_state() const noexcept override { return shared_.upstream_->link_state(); }
  std::error_code error() const noexcept override { return shared_.upstream_->error(); }

  void set_ready_handler(std::function<void()> handler) override {
    ready_ = std::move(handler);
    if (ready_ && !queue_.empty()) ready_();  // frames that came before the watch
  }

  std::error_code set_filters(std::span<const Filter> filters) override {
    filters_.assign(filters.begin(), filters.end());
    return {};
  }
  std::error_code set_error_frames(bool on) override {
    error_frames_ = on;
    return {};
  }
  bool fd_capable() const noexcept override { return shared_.upstream_->fd_capable(); }
  std::string interface_name() const override { return shared_.upstream_->interface_name(); }
  BusCounters counters() const override { return counters_; }

  /// Queues `rx` if the filters pass it; true when the queue was empty before
  /// (the ready handler is due once everyone has the frame).
  bool offer(const RxFrame& rx) {
    const Frame& f = rx.frame;
    if (f.is_error()) {
      ++counters_.error_frames;
      if (!error_frames_) return false;
    } else if (!filters_.empty() && std::none_of(filters_.begin(), filters_.end(),
                                                 [&](const Filter& x) { return x.matches(f); })) {
      ++counters_.rx_filtered;
      return false;
    }
    if (queue_.size() >= kQueueLimit) {
      ++counters_.rx_dropped;
      return false;
    }
    ++counters_.rx_frames;
    queue_.push_back(rx);
    return queue_.size() == 1;
  }

  void signal() {
    if (ready_) ready_();
  }

 private:
  SharedBus& shared_;
  std::deque<RxFrame> queue_;
  std::vector<Filter> filters_;
  bool error_frames_ = false;
  BusCounters counters_;
  std::function<void()> ready_;
};

SharedBus::SharedBus(Executor& executor, std::unique_ptr<Bus> upstream)
    : executor_(executor), upstream_(std::move(upstream)) {
  if (!upstream_) throw std::invalid_argument("SharedBus: no upstream bus to share");
  watch_upstream();
}

SharedBus::~SharedBus() { executor_.unwatch(*upstream_); }

std::unique_ptr<Bus> SharedBus::attach() { return std::make_unique<Endpoint>(*this); }

void SharedBus::replace_upstream(std::unique_ptr<Bus> upstream) {
  if (!upstream) throw std::invalid_argument("SharedBus: no upstream bus to share");
  executor_.unwatch(*upstream_);
  upstream_ = std::move(upstream);
  watch_upstream();
  signal_all();  // the endpoints' link state is the new upstream's
}

void SharedBus::signal_all() {
  const std::vector<Endpoint*> all = endpoints_;  // a handler may attach or destroy endpoints
  for (Endpoint* e : all) {
    if (std::find(endpoints_.begin(), endpoints_.end(), e) != endpoints_.end()) e->signal();
  }
}

void SharedBus::watch_upstream() {
  // A change of the upstream's link is every endpoint's: each is made to be
  // read (its ready handler), and its executor sees the new link_state().
  executor_.watch(
      *upstream_, [this](const RxFrame& rx) { deliver(rx, nullptr); },
      [this](LinkState) { signal_all(); });
}

void SharedBus::deliver(const RxFrame& rx, const Endpoint* sender) {
  // Everyone gets the frame first, then the handlers run (see the contract:
  // one order at every endpoint). A handler may attach or destroy endpoints,
  // so the ones to signal are collected, and looked up again before each call.
  std::vector<Endpoint*> ready;
  for (Endpoint* e : endpoints_) {
    if (e != sender && e->offer(rx)) ready.push_back(e);
  }
  for (Endpoint* e : ready) {
    if (std::find(endpoints_.begin(), endpoints_.end(), e) != endpoints_.end()) e->signal();
  }
}

}  // namespace canopen
