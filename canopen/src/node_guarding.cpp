#include "canopen/node_guarding.hpp"

#include <algorithm>
#include <utility>

#include "canopen/life_guarding.hpp"

namespace canopen {

namespace {

std::shared_ptr<spdlog::logger> or_silent(std::shared_ptr<spdlog::logger> logger) {
  return logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.guarding");
}

constexpr std::uint8_t kGuardingToggle = 0x80;
constexpr std::uint8_t kGuardingStateMask = 0x7F;

}  // namespace

NodeGuarding::NodeGuarding(std::shared_ptr<spdlog::logger> logger)
    : logger_(or_silent(std::move(logger))) {}

NodeGuarding::Guarded* NodeGuarding::find(std::uint8_t node) {
  const auto it = std::find_if(guarded_.begin(), guarded_.end(),
                               [node](const Guarded& g) { return g.entry.node == node; });
  return it == guarded_.end() ? nullptr : &*it;
}

const NodeGuarding::Guarded* NodeGuarding::find(std::uint8_t node) const {
  return const_cast<NodeGuarding*>(this)->find(node);
}

ParamStatus NodeGuarding::start(const NodeGuardingEntry& entry, TimePoint now) {
  if (!is_valid_node_id(entry.node) || entry.guard_time_ms == 0 || entry.life_time_factor == 0)
    return ParamStatus::InvalidValue;
  (void)stop(entry.node);
  Guarded g;
  g.entry = entry;
  g.next_rtr = now;
  guarded_.push_back(g);
  return ParamStatus::Ok;
}

bool NodeGuarding::stop(std::uint8_t node) {
  const auto before = guarded_.size();
  guarded_.erase(std::remove_if(guarded_.begin(), guarded_.end(),
                                [node](const Guarded& g) { return g.entry.node == node; }),
                 guarded_.end());
  return guarded_.size() != before;
}

std::optional<NmtState> NodeGuarding::remote_state(std::uint8_t node) const {
  const Guarded* g = find(node);
  return g != nullptr ? g->state : std::nullopt;
}

bool NodeGuarding::timed_out(std::uint8_t node) const {
  const Guarded* g = find(node);
  return g != nullptr && g->timed_out;
}

void NodeGuarding::emit(NodeGuardingEventKind kind, const Guarded& g, TimePoint time) {
  if (on_event_)
    on_event_(
        NodeGuardingEvent{kind, g.entry.node, g.state.value_or(NmtState::Initialising), time});
}

void NodeGuarding::on_frame(const Frame& frame, TimePoint now, FrameSink& /*out*/) {
  if (frame.is_remote() || frame.is_extended() || frame.is_fd() || frame.is_error() ||
      frame.len != kHeartbeatLength || function_code_of(frame.id) != FunctionCode::Heartbeat) {
    return;
  }
  Guarded* g = find(node_of(frame.id));
  if (g == nullptr)
    return;
  const std::uint8_t byte = frame.data[0];
  if (byte == static_cast<std::uint8_t>(NmtState::Initialising)) {
    // Boot-up: the node was reset; its first answer starts with toggle 0 again.
    g->expected_toggle.reset();
    g->state = NmtState::Initialising;
    emit(NodeGuardingEventKind::BootUp, *g, now);
    return;
  }
  if (!g->rtr_outstanding)
    return;  // not an answer to our RTR (a heartbeat, or a duplicate)
  const bool toggle = (byte & kGuardingToggle) != 0;
  if (g->expected_toggle && *g->expected_toggle != toggle) {
    logger_->warn("node guarding node {}: toggle bit {} where {} was due", g->entry.node,
                  toggle ? 1 : 0, *g->expected_toggle ? 1 : 0);
    emit(NodeGuardingEventKind::ToggleError, *g, now);
    return;
  }
  const auto state = static_cast<NmtState>(byte & kGuardingStateMask);
  g->rtr_outstanding = false;
  g->expected_toggle = !toggle;
  g->misses = 0;
  const bool changed = !g->state || *g->state != state;
  g->state = state;
  if (g->timed_out) {
    g->timed_out = false;
    emit(NodeGuardingEventKind::Recovered, *g, now);
  }
  if (changed)
    emit(NodeGuardingEventKind::StateChanged, *g, now);
}

void NodeGuarding::on_time(TimePoint now, FrameSink& out) {
  // Events go out after the loop: a handler may start or stop guarding.
  std::vector<NodeGuardingEvent> events;
  for (Guarded& g : guarded_) {
    if (now < g.next_rtr)
      continue;
    const TimePoint due = g.next_rtr;
    if (g.rtr_outstanding && ++g.misses >= g.entry.life_time_factor && !g.timed_out) {
      g.timed_out = true;
      logger_->warn("node guarding node {}: {} guarding requests unanswered", g.entry.node,
                    g.misses);
      events.push_back(NodeGuardingEvent{NodeGuardingEventKind::Timeout, g.entry.node,
                                         g.state.value_or(NmtState::Initialising), due});
    }
    out.send(make_guarding_request(g.entry.node));
    g.rtr_outstanding = true;
    // A fixed cadence: a late wake-up does not drift the schedule.
    g.next_rtr = due + std::chrono::milliseconds(g.entry.guard_time_ms);
    if (g.next_rtr <= now)
      g.next_rtr = now + std::chrono::milliseconds(g.entry.guard_time_ms);
  }
  if (on_event_) {
    for (const NodeGuardingEvent& e : events)
      on_event_(e);
  }
}

std::optional<TimePoint> NodeGuarding::next_deadline() const {
  std::optional<TimePoint> due;
  for (const Guarded& g : guarded_) {
    if (!due || g.next_rtr < *due)
      due = g.next_rtr;
  }
  return due;
}

}  // namespace canopen
