#pragma once
// A CANopen slave node (CiA 301) as one passive engine: the SDO server, the
// NMT slave, the heartbeat producer and consumer, SYNC consumer (and producer,
// for a node whose 0x1005 has bit 30 set), the EMCY producer and the RPDOs and
// TPDOs, all bound to one ObjectDictionary that the application owns.
//
// The node reads its parameters from the OD and keeps them in step with it:
//
// | object             | engine parameter                      | remote write checked by the engine
// |
// |--------------------|---------------------------------------|------------------------------------|
// | 0x1001             | error register = EmcyProducer state   | (read-only) | | 0x1003 | EMCY
// history (newest at sub 1)        | sub 0: 0 clears, else 0x06090030   | | 0x1005             |
// SYNC consumer / producer COB-ID       | 0x06090030                         | | 0x1006 (if
// present)| SYNC producer cycle period            |                                    | | 0x1014,
// 0x1015     | EMCY COB-ID, inhibit time             | 0x06090030                         | |
// 0x1016:01..n       | heartbeat consumer entries            | 0x06090030, 0x06040043             |
// | 0x1017             | heartbeat producer time               | | | 0x1019 (if present)| SYNC
// counter overflow                 | 0x06090030, 0x08000022             | | 0x1029:01 (if any) |
// NMT error behaviour                   | 0x06090030                         | | 0x14xx/0x16xx |
// RPDO n+1 (rpdo.hpp)                   | mapping procedure (pdo_common.hpp) | | 0x18xx/0x1Axx |
// TPDO n+1 (tpdo.hpp)                   | mapping procedure                  |
//
// Remote (SDO) writes run the engine's setter in a write hook, so an engine that
// refuses a value aborts the SDO with the code above (ParamStatus → abort:
// sdo_abort_of()); any change of the stored value, local ones included, is
// passed on to the engine (a subscription), so the OD and the engines never disagree.
//
// NMT (CiA 301 §7.3.2.2): Pre-operational and Operational run SDO, SYNC, EMCY
// and heartbeat; PDOs run in Operational only; Stopped runs NMT and heartbeat
// only. start() is the power-on: reset node. A reset node restores every entry
// to its default, a reset communication the entries 0x1000..0x1FFF; then the
// application's on_reset(kind) runs (load saved parameters, a default mapping
// not expressed in EntrySpec defaults: on start() too), then the engines are
// reloaded from the OD, the EMCY history is cleared, and the boot-up is sent.
//
// EMCY raised by the node itself: RPDO length errors (0x8210 / 0x8220), RPDO
// timeout (0x8250), unexpected SYNC length (0x8240), heartbeat consumer timeout
// (0x8130, which also runs 0x1029's error behaviour); each clears (and, as the
// last active error, sends the 0x0000 error reset) when the condition ends:
// the next correct RPDO / SYNC / heartbeat.
//
// | EMCY bytes 3..7 for  | byte 3            | byte 4         | byte 5       |
// |----------------------|-------------------|----------------|--------------|
// | 0x8210/0x8220/0x8250 | RPDO number       | received bytes | mapped bytes |
// | 0x8130               | monitored node-ID | 0              | 0            |
// | 0x8240               | received bytes    | 0              | 0            |
//
// Optional objects, wired when the OD has them:
//   0x1007 synchronous window length: every RPDO's window (rpdo.hpp);
//   0x100C guard time, 0x100D life time factor: life guarding (life_guarding.hpp);
//     the guarding RTR is answered while 0x1017 is 0 (CiA 301 §7.2.8.3.2), and
//     the life-guarding event raises EMCY 0x8130 (bytes 3..7 all 0) and runs
//     0x1029's error behaviour, as a heartbeat consumer timeout does; the next
//     RTR clears it.
//   0x1012 COB-ID TIME: TIME producer / consumer (time_stamp.hpp) in
//     Pre-operational and Operational; what is received goes to on_time_stamp(),
//     send_time() produces.
//
// At a SYNC: synchronous RPDOs write their data, then on_sync() runs, then
// synchronous TPDOs are sampled and sent.
//
// Acceptance filters (a CAN controller's, CiA 301 leaves them to the device):
// acceptance_filters() lists the frames the node can act on, for
// Bus::set_filters, so that the transport (the kernel for SocketCAN, the sim:
// bus) does not hand it the rest: NMT 0x000, the node guarding RTR 0x700 + n,
// the SDO request COB-ID (0x1200:1, default 0x600 + n), SYNC (0x1005), TIME
// (0x1012), the heartbeats of the nodes in 0x1016, every RPDO's COB-ID and
// every TPDO's (its RTR), each whether valid or not, and every 29-bit frame.
// The list follows those entries (and what the engines hold, should one have
// refused a value): after a change, the handler of on_acceptance_change() runs.
//
// Time: current_time() is the time of the frame or timer being processed (the
// last one, between calls), for OD hooks, which get no time. Frames the
// application makes between calls (emcy() through sink(), request_tpdo())
// wait for the next on_time(), which next_deadline() asks for at once: after
// such a call outside the executor's callbacks, poke the ServiceDriver.

#include <spdlog/logger.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/emcy.hpp"
#include "canopen/heartbeat_consumer.hpp"
#include "canopen/heartbeat_producer.hpp"
#include "canopen/life_guarding.hpp"
#include "canopen/nmt.hpp"
#include "canopen/nmt_slave.hpp"
#include "canopen/od.hpp"
#include "canopen/pdo_common.hpp"
#include "canopen/rpdo.hpp"
#include "canopen/sdo_server.hpp"
#include "canopen/service.hpp"
#include "canopen/sync.hpp"
#include "canopen/time_stamp.hpp"
#include "canopen/tpdo.hpp"

namespace canopen {

/// Which reset the application is asked to complete in on_reset().
enum class ResetKind : std::uint8_t {
  Node,           ///< power-on or NMT reset node: every entry is back at its default
  Communication,  ///< NMT reset communication: 0x1000..0x1FFF are back at their defaults
};

/// The SDO abort for an engine's parameter status (nmt.hpp): Ok → None,
/// InvalidValue → 0x06090030, ParameterIncompatible → 0x06040043,
/// WrongDeviceState → 0x08000022, SubindexDoesNotExist → 0x06090011.
SdoAbort sdo_abort_of(ParamStatus status) noexcept;

struct LocalNodeConfig {
  SdoServerConfig sdo{};
  std::size_t emcy_queue_capacity = 16;
  bool heartbeat_on_state_change = false;  ///< see HeartbeatProducer::set_send_on_state_change
  TpdoOptions tpdo{};
};

class LocalNode final : public Service {
 public:
  using ResetHandler = std::function<void(ResetKind kind)>;
  using StateHandler = std::function<void(const NmtStateChange& change)>;

  /// `dict` holds the communication objects (od::add_communication_objects)
  /// and the application's; it must outlive the node. The hooks the node adds
  /// stay in the OD after the node is gone, and then do nothing. RPDOs and
  /// TPDOs are made for every 0x1400+n / 0x1800+n record present (n = 0, 1, ...
  /// without gaps).
  /// Throws std::invalid_argument for a node-ID outside 1..127.
  LocalNode(ObjectDictionary& dict, std::uint8_t node_id, std::shared_ptr<spdlog::logger> logger,
            LocalNodeConfig config = {});
  ~LocalNode() override;
  LocalNode(const LocalNode&) = delete;
  LocalNode& operator=(const LocalNode&) = delete;

  /// Power-on: reset node (see the top of this file), boot-up, Pre-operational.
  /// Before it, the node is in Initialising and ignores every frame.
  void start(TimePoint now, FrameSink& out);

  void on_frame(const Frame& frame, TimePoint now, FrameSink& out) override;
  void on_time(TimePoint now, FrameSink& out) override;
  std::optional<TimePoint> next_deadline() const override;

  // --- application callbacks (one each; setting one replaces it) ----------
  /// After the OD was restored for a reset, before the boot-up.
  void on_reset(ResetHandler handler) { on_reset_ = std::move(handler); }
  /// After each NMT state change took effect on the engines.
  void on_nmt_state_change(StateHandler handler) { on_state_change_ = std::move(handler); }
  /// Every SYNC received (or produced) while SYNC runs.
  void on_sync(SyncHandler handler) { on_sync_ = std::move(handler); }
  /// Every heartbeat consumer event, after the node's own reaction.
  void on_heartbeat_event(HeartbeatConsumer::EventHandler handler) {
    on_heartbeat_ = std::move(handler);
  }
  /// Every life-guarding event, after the node's own reaction.
  void on_life_guarding_event(LifeGuarding::EventHandler handler) {
    on_life_guarding_ = std::move(handler);
  }
  /// Every TIME received while this node consumes TIME (0x1012 bit 31).
  void on_time_stamp(TimeStamp::Handler handler) { time_stamp_.on_time_stamp(std::move(handler)); }
  /// After acceptance_filters() changed (a COB-ID in the list was written).
  void on_acceptance_change(std::function<void()> handler) { on_acceptance_change_ = std::move(handler); }
  /// The frames this node can act on (see the top of this file): one filter
  /// per 11-bit CAN-ID, and one for every 29-bit frame.
  const std::vector<Filter>& acceptance_filters() const noexcept { return acceptance_; }

  // --- the application's side -----------------------------------------------
  NmtState nmt_state() const noexcept { return nmt_.state(); }
  /// The time of the frame or timer being processed (the latest one between calls).
  TimePoint current_time() const noexcept { return now_; }
  /// During a call: the call's FrameSink. Between calls: a queue sent at the next on_time().
  FrameSink& sink() noexcept { return sink_; }
  /// TPDO `n` (1..tpdo_count()): Tpdo::request_transmission(). False for no such TPDO.
  bool request_tpdo(std::size_t n);
  /// emcy().raise / clear at current_time() through sink(); 0x1001/0x1003 follow at once.
  bool raise_error(const EmcyError& error);
  bool clear_error(EmcyCode code);
  /// TimeStamp::send() through sink(): false unless 0x1012 makes this node a
  /// TIME producer and TIME runs.
  bool send_time(const TimeOfDay& time_of_day);

  // --- the engines ----------------------------------------------------------
  std::uint8_t node_id() const noexcept { return node_id_; }
  ObjectDictionary& dictionary() noexcept { return dict_; }
  EmcyProducer& emcy() noexcept { return emcy_; }
  NmtSlave& nmt() noexcept { return nmt_; }
  SdoServer& sdo_server() noexcept { return sdo_; }
  HeartbeatProducer& heartbeat_producer() noexcept { return heartbeat_producer_; }
  HeartbeatConsumer& heartbeat_consumer() noexcept { return heartbeat_consumer_; }
  SyncConsumer& sync_consumer() noexcept { return sync_consumer_; }
  SyncProducer& sync_producer() noexcept { return sync_producer_; }
  LifeGuarding& life_guarding() noexcept { return life_guarding_; }
  TimeStamp& time_stamp() noexcept { return time_stamp_; }
  std::size_t rpdo_count() const noexcept { return rpdos_.size(); }
  std::size_t tpdo_count() const noexcept { return tpdos_.size(); }
  /// RPDO / TPDO `n`, 1-based; throws std::out_of_range.
  Rpdo& rpdo(std::size_t n);
  Tpdo& tpdo(std::size_t n);

 private:
  class NodeSink final : public FrameSink {
   public:
    void send(const Frame& frame) override {
      if (current != nullptr) {
        current->send(frame);
      } else {
        deferred.send(frame);
      }
    }
    FrameSink* current = nullptr;
    FrameQueue deferred;
  };
  class CallScope;

  template <ScalarValue T>
  void wire(std::uint16_t index, std::uint8_t sub, std::function<ParamStatus(T, ParamWrite)> set);
  void wire_parameters();
  void load_parameters();
  void handle_reset(NmtReset reset, TimePoint now);
  void handle_state(const NmtStateChange& change);
  void handle_sync(const SyncEvent& sync);
  void handle_rpdo_fault(const RpdoFaultEvent& event);
  void handle_heartbeat(const HeartbeatEvent& event);
  void handle_life_guarding(const LifeGuardingEvent& event);
  bool error_control_failing() const;
  void restore(bool communication_area);
  void mirror_emcy();
  void update_acceptance();

  // What mirror_emcy() last wrote into 0x1001 / 0x1003: while the EMCY producer
  // still shows it and no one changed those entries since (a subscription
  // clears `valid`), the OD is in step and mirror_emcy() has nothing to do.
  struct EmcyMirror {
    bool valid = false;
    std::uint8_t error_register = 0;
    std::vector<std::uint32_t> history;  // sub 1 (newest) first
  };
  bool emcy_mirrored() const;
  void mirror_emcy_entries();

  ObjectDictionary& dict_;
  std::uint8_t node_id_;
  LocalNodeConfig config_;
  std::shared_ptr<spdlog::logger> logger_;
  TimePoint now_{};
  NodeSink sink_;
  bool reset_node_ = false;  // between the Application and Communication steps of a reset node

  NmtSlave nmt_;
  SdoServer sdo_;
  HeartbeatProducer heartbeat_producer_;
  HeartbeatConsumer heartbeat_consumer_;
  SyncConsumer sync_consumer_;
  SyncProducer sync_producer_;
  EmcyProducer emcy_;
  LifeGuarding life_guarding_;
  TimeStamp time_stamp_;
  std::vector<std::unique_ptr<Rpdo>> rpdos_;
  std::vector<std::unique_ptr<Tpdo>> tpdos_;
  std::vector<Entry*> communication_entries_;  // 0x1000..0x1FFF
  std::vector<Entry*> application_entries_;    // everything else
  OdSubscriptions subscriptions_;
  EmcyMirror emcy_mirror_;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);  // the OD's hooks outlive the node

  ResetHandler on_reset_;
  StateHandler on_state_change_;
  SyncHandler on_sync_;
  HeartbeatConsumer::EventHandler on_heartbeat_;
  LifeGuarding::EventHandler on_life_guarding_;
  std::function<void()> on_acceptance_change_;
  std::vector<Filter> acceptance_;
};

}  // namespace canopen
