#pragma once
// The slave side of node guarding (CiA 301 §7.2.8.3.2.1): it answers the
// master's guarding RTR and watches the master by life guarding.
//
// | frame                   | COB-ID         | DLC | byte 0                                  |
// |-------------------------|----------------|-----|-----------------------------------------|
// | guarding request (RTR)  | 0x700 + nodeID | 1   | (remote frame, no data)                 |
// | guarding response       | 0x700 + nodeID | 1   | bit 7: toggle, bits 6..0: NMT state     |
// |                         |                |     | (0x04 stopped, 0x05 operational, 0x7F   |
// |                         |                |     | pre-operational)                        |
//
// The toggle bit is 0 in the first response after reset communication and
// alternates with every response. Life guarding: with guard time 0x100C and
// life time factor 0x100D both non-zero, node life time = guard time x factor;
// it starts with the first RTR, and when no RTR comes within the node life
// time the slave has a life-guarding event (for the node to report as EMCY
// 0x8130 and to act on as 0x1029 says); the next RTR ends it.
//
// CiA 301 §7.2.8.3.2: a node whose heartbeat producer time 0x1017 is not 0
// uses heartbeat only; it then neither answers guarding requests nor life
// guards. The slave is silent in Initialising.

#include <spdlog/logger.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>

#include "canopen/nmt.hpp"
#include "canopen/service.hpp"

namespace canopen {

enum class LifeGuardingEventKind : std::uint8_t {
  Timeout,    ///< no guarding RTR within the node life time (the life-guarding event)
  Recovered,  ///< a guarding RTR after a Timeout
};

struct LifeGuardingEvent {
  LifeGuardingEventKind kind = LifeGuardingEventKind::Timeout;
  /// Timeout: exactly last RTR + node life time; Recovered: the RTR's time.
  TimePoint time{};
};

class LifeGuarding final : public Service {
 public:
  using EventHandler = std::function<void(const LifeGuardingEvent& event)>;

  LifeGuarding(std::uint8_t node_id, std::shared_ptr<spdlog::logger> logger);

  void on_event(EventHandler handler) { on_event_ = std::move(handler); }

  /// 0x100C guard time, ms (0: no life guarding). Any UNSIGNED16 is valid; a
  /// change restarts life guarding (it waits for the next RTR).
  ParamStatus set_guard_time(std::uint16_t ms);
  /// 0x100D life time factor (0: no life guarding); as set_guard_time.
  ParamStatus set_life_time_factor(std::uint8_t factor);
  /// 0x1017: non-zero switches node guarding off on this node.
  void set_heartbeat_producer_time(std::uint16_t ms);
  std::uint16_t guard_time() const { return guard_time_ms_; }
  std::uint8_t life_time_factor() const { return life_time_factor_; }
  /// guard time x life time factor; zero when life guarding is off.
  Duration node_life_time() const;
  /// Whether guarding requests are answered (heartbeat producer time is 0).
  bool enabled() const { return heartbeat_producer_time_ms_ == 0; }

  /// The node's NMT state: the one reported, and Initialising (silent) after
  /// a reset: the toggle bit starts again at 0 and life guarding stops.
  void set_state(NmtState state);
  void set_node_id(std::uint8_t node_id) { node_id_ = node_id; }

  /// Whether a life-guarding event is in progress.
  bool timed_out() const { return timed_out_; }

  /// Answers a guarding RTR (0x700 + node-ID) and restarts the life time.
  void on_frame(const Frame& frame, TimePoint now, FrameSink& out) override;
  /// Fires the life-guarding event at the end of the node life time.
  void on_time(TimePoint now, FrameSink& out) override;
  std::optional<TimePoint> next_deadline() const override { return deadline_; }

 private:
  void restart();

  std::uint8_t node_id_;
  std::uint16_t guard_time_ms_ = 0;
  std::uint8_t life_time_factor_ = 0;
  std::uint16_t heartbeat_producer_time_ms_ = 0;
  NmtState state_ = NmtState::Initialising;
  bool toggle_ = false;
  bool timed_out_ = false;
  std::optional<TimePoint> deadline_;
  EventHandler on_event_;
  std::shared_ptr<spdlog::logger> logger_;
};

/// A guarding response: COB-ID 0x700 + node-ID, one byte, toggle bit 7 and the state.
Frame make_guarding_response(std::uint8_t node_id, NmtState state, bool toggle);
/// A guarding request: the remote frame 0x700 + node-ID with DLC 1.
Frame make_guarding_request(std::uint8_t node_id);

}  // namespace canopen
