#include "canopen/life_guarding.hpp"

#include <utility>

namespace canopen {

namespace {

std::shared_ptr<spdlog::logger> or_silent(std::shared_ptr<spdlog::logger> logger) {
  return logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.guarding");
}

constexpr std::uint8_t kGuardingToggle = 0x80;  // bit 7 of the guarding response

}  // namespace

Frame make_guarding_response(std::uint8_t node_id, NmtState state, bool toggle) {
  Frame f;
  f.id = cob_id(FunctionCode::Heartbeat, node_id);
  f.len = kHeartbeatLength;
  f.data[0] =
      static_cast<std::uint8_t>(static_cast<std::uint8_t>(state) | (toggle ? kGuardingToggle : 0));
  return f;
}

Frame make_guarding_request(std::uint8_t node_id) {
  Frame f;
  f.id = cob_id(FunctionCode::Heartbeat, node_id);
  f.len = kHeartbeatLength;
  f.set(FrameFlag::Remote);
  return f;
}

LifeGuarding::LifeGuarding(std::uint8_t node_id, std::shared_ptr<spdlog::logger> logger)
    : node_id_(node_id), logger_(or_silent(std::move(logger))) {}

Duration LifeGuarding::node_life_time() const {
  return std::chrono::milliseconds(static_cast<std::int64_t>(guard_time_ms_) * life_time_factor_);
}

void LifeGuarding::restart() {
  deadline_.reset();
  timed_out_ = false;
}

ParamStatus LifeGuarding::set_guard_time(std::uint16_t ms) {
  if (ms != guard_time_ms_)
    restart();
  guard_time_ms_ = ms;
  return ParamStatus::Ok;
}

ParamStatus LifeGuarding::set_life_time_factor(std::uint8_t factor) {
  if (factor != life_time_factor_)
    restart();
  life_time_factor_ = factor;
  return ParamStatus::Ok;
}

void LifeGuarding::set_heartbeat_producer_time(std::uint16_t ms) {
  heartbeat_producer_time_ms_ = ms;
  if (!enabled())
    restart();
}

void LifeGuarding::set_state(NmtState state) {
  if (state == NmtState::Initialising) {
    toggle_ = false;
    restart();
  }
  state_ = state;
}

void LifeGuarding::on_frame(const Frame& frame, TimePoint now, FrameSink& out) {
  if (!frame.is_remote() || frame.is_extended() || frame.is_fd() || frame.is_error() ||
      frame.id != cob_id(FunctionCode::Heartbeat, node_id_)) {
    return;
  }
  if (!enabled() || state_ == NmtState::Initialising)
    return;
  out.send(make_guarding_response(node_id_, state_, toggle_));
  toggle_ = !toggle_;
  if (node_life_time() == Duration::zero())
    return;
  deadline_ = now + node_life_time();
  if (timed_out_) {
    timed_out_ = false;
    logger_->info("life guarding node {}: guarding request again", node_id_);
    if (on_event_)
      on_event_(LifeGuardingEvent{LifeGuardingEventKind::Recovered, now});
  }
}

void LifeGuarding::on_time(TimePoint now, FrameSink& /*out*/) {
  if (!deadline_ || now < *deadline_)
    return;
  const TimePoint at = *deadline_;
  deadline_.reset();  // until the next RTR
  timed_out_ = true;
  logger_->warn("life guarding node {}: no guarding request within {} ms x {}", node_id_,
                guard_time_ms_, life_time_factor_);
  if (on_event_)
    on_event_(LifeGuardingEvent{LifeGuardingEventKind::Timeout, at});
}

}  // namespace canopen
