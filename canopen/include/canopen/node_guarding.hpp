#pragma once
// The master side of node guarding (CiA 301 §7.2.8.3.2.1): every guard time
// the master sends the guarding RTR (0x700 + node-ID, DLC 1) to each guarded
// node and checks the answer (life_guarding.hpp has the frame layout).
//
// An RTR counts as answered when a response with the expected toggle bit
// arrives before the next RTR is due; the first response after start() (or
// after a boot-up of the node) may carry either toggle, later ones must
// alternate. A response with the wrong toggle is not an answer (CiA 301: the
// master treats it as a missed response). When `life_time_factor`
// consecutive RTRs went unanswered the master has the node-guarding event
// (Timeout), at the end of the last one's guard time; with the RTRs at
// t, t+g, t+2g... and the last answer to the one at t, that is t + (F+1) g.
// The next good answer brings Recovered. A boot-up (0x700 + node-ID, data
// 0x00) is reported and restarts the toggle check.
//
// The master uses guarding for nodes without heartbeat: CiA 301 does not
// allow both on one node, so guard a node only when its 0x1017 is 0.

#include <spdlog/logger.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "canopen/nmt.hpp"
#include "canopen/service.hpp"

namespace canopen {

enum class NodeGuardingEventKind : std::uint8_t {
  StateChanged,  ///< an answer reports another NMT state than the last one (or the first)
  BootUp,        ///< the node sent its boot-up message
  Timeout,       ///< life_time_factor RTRs in a row unanswered: the node-guarding event
  Recovered,     ///< a good answer after a Timeout
  ToggleError,   ///< an answer with the wrong toggle bit (counted as a miss)
};

struct NodeGuardingEvent {
  NodeGuardingEventKind kind = NodeGuardingEventKind::Timeout;
  std::uint8_t node = 0;
  NmtState state = NmtState::Initialising;  ///< as last answered
  TimePoint time{};
};

/// One guarded node: its 0x100C guard time and 0x100D life time factor.
struct NodeGuardingEntry {
  std::uint8_t node = 0;
  std::uint16_t guard_time_ms = 0;
  std::uint8_t life_time_factor = 0;
};

class NodeGuarding final : public Service {
 public:
  using EventHandler = std::function<void(const NodeGuardingEvent& event)>;

  explicit NodeGuarding(std::shared_ptr<spdlog::logger> logger);

  void on_event(EventHandler handler) { on_event_ = std::move(handler); }

  /// Starts guarding `entry.node` at `now` (the first RTR goes at now),
  /// replacing any entry for it. InvalidValue for a node-ID outside 1..127,
  /// a guard time or life time factor of 0.
  ParamStatus start(const NodeGuardingEntry& entry, TimePoint now);
  /// Stops guarding `node`; false if it was not guarded.
  bool stop(std::uint8_t node);

  /// The NMT state last answered by `node`, if any.
  std::optional<NmtState> remote_state(std::uint8_t node) const;
  /// Whether the node-guarding event of `node` is in progress.
  bool timed_out(std::uint8_t node) const;

  /// Takes guarding responses and boot-ups of guarded nodes.
  void on_frame(const Frame& frame, TimePoint now, FrameSink& out) override;
  /// Checks the RTR whose guard time ended, and sends the next one.
  void on_time(TimePoint now, FrameSink& out) override;
  std::optional<TimePoint> next_deadline() const override;

 private:
  struct Guarded {
    NodeGuardingEntry entry;
    TimePoint next_rtr{};
    bool rtr_outstanding = false;  // an RTR was sent and not answered yet
    std::optional<bool> expected_toggle;
    std::optional<NmtState> state;
    std::uint8_t misses = 0;
    bool timed_out = false;
  };
  Guarded* find(std::uint8_t node);
  const Guarded* find(std::uint8_t node) const;
  void emit(NodeGuardingEventKind kind, const Guarded& g, TimePoint time);

  std::vector<Guarded> guarded_;
  EventHandler on_event_;
  std::shared_ptr<spdlog::logger> logger_;
};

}  // namespace canopen
