#pragma once
// The LSS slave (CiA 305): a device's node-ID and bit timing set over the bus,
// found by its LSS address (0x1018) or by fastscan.
//
//   power-on ──▶ Waiting ◀── switch state global (0) ──┐
//                   │                                  │
//                   │ switch state global (1),         │
//                   │ switch state selective (all 4),  │
//                   ▼ fastscan's last match            │
//               Configuration ─────────────────────────┘
//
// Waiting serves: switch state global / selective, identify remote slave,
// identify non-configured remote slave, fastscan (a slave whose active and
// pending node-ID are both 0xFF only). Configuration serves everything:
// configure node-ID and bit timing, activate bit timing, store configuration,
// the inquiries, and identify remote / non-configured slave.
//
// Node-ID (CiA 305): a configured node-ID is *pending*; it becomes the active
// one at the next NMT reset communication (the application calls
// reset_communication() when it does one, and passes the value it gets from
// on_node_id_configured on to NmtSlave::set_pending_node_id, which takes
// 1..127; 0xFF, "no node-ID", it does not take yet). A slave that had no
// node-ID (active 0xFF) and got one resets communication by itself when it
// leaves the configuration state by switch state global (on_reset_request):
// that is how an unconfigured device joins the network.
//
// Bit timing: activate bit timing makes the application switch to the pending
// bit timing after the switch delay (on_bit_timing at exactly that time); the
// slave sends nothing from the request until a second switch delay has passed.
//
// Store configuration hands the pending node-ID and bit timing to the
// application's store handler; without one the answer is "not supported".

#include <spdlog/logger.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>

#include "canopen/lss.hpp"
#include "canopen/service.hpp"

namespace canopen {

/// What store configuration asks the application to keep in non-volatile memory.
struct LssStoredConfiguration {
  std::uint8_t node_id = kLssUnconfiguredNodeId;  ///< the pending node-ID (0xFF: none)
  /// The pending bit timing index (standard table), if one was configured.
  std::optional<std::uint8_t> bit_timing;
};

struct LssSlaveConfig {
  /// Bit i set: standard table index i may be configured (default: every bit
  /// rate of the table, not automatic detection, not the reserved index 5).
  std::uint16_t supported_bit_timings = 0x01DF;
};

class LssSlave final : public Service {
 public:
  using NodeIdHandler = std::function<void(std::uint8_t pending_node_id)>;
  using ResetRequestHandler = std::function<void(TimePoint now)>;
  using BitTimingHandler = std::function<void(std::uint8_t table_index, TimePoint now)>;
  using StoreHandler = std::function<LssStoreError(const LssStoredConfiguration& config)>;

  /// `node_id` is the active (and pending) node-ID at power-on: 1..127, or
  /// kLssUnconfiguredNodeId for a device that has none. Another value is
  /// taken as 0xFF and logged.
  LssSlave(const LssAddress& address, std::uint8_t node_id, std::shared_ptr<spdlog::logger> logger,
           LssSlaveConfig config = {});

  /// Configure node-ID accepted a new pending node-ID.
  void on_node_id_configured(NodeIdHandler handler) { on_node_id_ = std::move(handler); }
  /// An unconfigured slave with a pending node-ID left the configuration
  /// state: the application performs an NMT reset communication now.
  void on_reset_request(ResetRequestHandler handler) { on_reset_request_ = std::move(handler); }
  /// The switch delay of activate bit timing has passed: switch the bit rate now.
  void on_bit_timing(BitTimingHandler handler) { on_bit_timing_ = std::move(handler); }
  /// Store configuration; the handler's result is the answer's error code.
  void on_store(StoreHandler handler) { on_store_ = std::move(handler); }

  /// NMT reset communication happened: the pending node-ID becomes the active one.
  void reset_communication();

  LssState state() const { return state_; }
  const LssAddress& address() const { return address_; }
  std::uint8_t active_node_id() const { return active_node_id_; }
  std::uint8_t pending_node_id() const { return pending_node_id_; }
  std::optional<std::uint8_t> pending_bit_timing() const { return pending_bit_timing_; }
  /// Whether the slave has no node-ID, active nor pending (fastscan and
  /// identify non-configured remote slave address only such slaves).
  bool non_configured() const {
    return active_node_id_ == kLssUnconfiguredNodeId && pending_node_id_ == kLssUnconfiguredNodeId;
  }

  /// Takes LSS requests (COB-ID 0x7E5, 8 bytes); ignores every other frame.
  void on_frame(const Frame& frame, TimePoint now, FrameSink& out) override;
  /// Calls on_bit_timing at the switch time of an activate bit timing.
  void on_time(TimePoint now, FrameSink& out) override;
  std::optional<TimePoint> next_deadline() const override { return bit_timing_switch_at_; }

 private:
  void reply(const Frame& frame, TimePoint now, FrameSink& out);
  void switch_state_global(const Frame& frame, TimePoint now);
  void switch_state_selective(LssCs cs, std::uint32_t value, TimePoint now, FrameSink& out);
  void identify_remote_slave(LssCs cs, std::uint32_t value, TimePoint now, FrameSink& out);
  void fastscan(const Frame& frame, TimePoint now, FrameSink& out);
  void configure_node_id(std::uint8_t node_id, TimePoint now, FrameSink& out);
  void configure_bit_timing(std::uint8_t table, std::uint8_t index, TimePoint now, FrameSink& out);
  void activate_bit_timing(std::uint16_t delay_ms, TimePoint now);
  void store_configuration(TimePoint now, FrameSink& out);
  void inquire(LssCs cs, TimePoint now, FrameSink& out);
  void enter(LssState state);

  LssAddress address_;
  LssSlaveConfig config_;
  std::shared_ptr<spdlog::logger> logger_;
  LssState state_ = LssState::Waiting;
  std::uint8_t active_node_id_;
  std::uint8_t pending_node_id_;
  std::optional<std::uint8_t> pending_bit_timing_;
  std::optional<TimePoint> bit_timing_switch_at_;
  std::uint8_t bit_timing_switching_to_ = 0;
  std::optional<TimePoint> silent_until_;
  // switch state selective: the parts received since the last switch (bit i: cs 0x40 + i)
  LssAddress selective_{};
  std::uint8_t selective_seen_ = 0;
  // identify remote slave: the range received so far (bit i: cs 0x46 + i)
  LssAddressRange identify_{};
  std::uint8_t identify_seen_ = 0;
  // fastscan: the LSSSub this slave takes part in next
  std::uint8_t fastscan_sub_ = 0;

  NodeIdHandler on_node_id_;
  ResetRequestHandler on_reset_request_;
  BitTimingHandler on_bit_timing_;
  StoreHandler on_store_;
};

}  // namespace canopen
