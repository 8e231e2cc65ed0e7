#pragma once
// A bus without a file descriptor that the test feeds by hand, the way sim:
// announces frames: inject() queues a frame and calls the ready handler when
// the queue was empty; send() accepts and forgets.

#include <deque>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <system_error>
#include <utility>

#include "canopen/bus.hpp"

namespace test_support {

class HandFedBus final : public canopen::Bus {
 public:
  explicit HandFedBus(std::string name = "hand0") : name_(std::move(name)) {}

  void inject(const canopen::Frame& f) {
    rx_.push_back(f);
    if (rx_.size() == 1 && ready_)
      ready_();
  }
  std::error_code send(const canopen::Frame&) override { return {}; }
  std::optional<canopen::RxFrame> receive() override {
    if (rx_.empty())
      return std::nullopt;
    canopen::RxFrame r{rx_.front(), {}};
    rx_.pop_front();
    return r;
  }
  void set_ready_handler(std::function<void()> h) override { ready_ = std::move(h); }
  std::error_code set_filters(std::span<const canopen::Filter>) override { return {}; }
  bool fd_capable() const noexcept override { return false; }
  std::string interface_name() const override { return name_; }
  canopen::BusCounters counters() const override { return {}; }

  std::size_t queued() const { return rx_.size(); }
  bool has_handler() const { return static_cast<bool>(ready_); }

 private:
  std::string name_;
  std::deque<canopen::Frame> rx_;
  std::function<void()> ready_;
};

}  // namespace test_support
