#pragma once
// The homing master: brings the drives of a robot up (CiA 301 NMT, SDO
// configuration, heartbeat, PDO), moves each through the CiA 402 state machine,
// homes one axis or all of them (the paper's F8), and reads the positions from
// the TPDO image.
//
// Everything runs on one canopen::Executor (a RealTimeExecutor in the
// programs, a SimExecutor in tests): every call is made on the executor's
// thread, every callback comes on it, and no call blocks. Operations end
// exactly once through their callback, with a report that carries a Failure
// (FailureKind::None on success). The Master must outlive the operations it
// runs (its destructor drops the ones still running, without callbacks).
//
// Bring-up (per requested node, the nodes in parallel):
//   1. NMT reset communication; wait for the boot-up (MasterOptions::boot_up_timeout;
//      the failure names every node that stayed silent), then kBootUpSettle for
//      a second one: a node that sent two is reset once more (a boot-up of its
//      power-on may have crossed the reset), and two boot-ups again are two
//      devices answering as that node-ID (DuplicateNode);
//   2. SDO: 0x1000 must be 0x00020192 (CiA 402 servo drive); 0x1018:1..4 read and,
//      if MasterOptions::expected_identity has the node, compared;
//   3. SDO: the drive TPDO1..4 (0x1800.., 0x1A00..) checked against the map the
//      process image expects, and re-mapped by the CiA 301 procedure if they differ;
//   4. SDO: 0x1017 producer heartbeat time; 0x1016:1 the master's heartbeat (below);
//      homing parameters 0x6098, 0x6099:1/2, 0x609A from the configuration,
//      0x607C = cia402::home_offset_for the configured method (the configured
//      home_offset, else the method's nominal home);
//   5. heartbeat consumer entry for the node; NMT start; wait for its first
//      TPDO1 and TPDO2 (MasterOptions::first_pdo_timeout).
//
// Homing one axis (docs/HOMING.md "Homing status bits"):
//   fault reset if the drive is in Fault (0x603F and the last EMCY are reported);
//   0x6060 = 6 and wait for 0x6061 = 6 in TPDO1; 0x607C = the home offset of
//   the method (HomeRequest::home_offset; written when the master's last write
//   of 0x607C to the node was another value); 0x6098 = method; Shutdown,
//   Switch on, Enable operation (0x06, 0x07, 0x0F), each confirmed by the
//   statusword in a TPDO; controlword 0x1F (rising edge of bit 4). From the SDO
//   confirmation on, every TPDO is judged: bits 13,12,10 = 0,1,1 complete;
//   bit 13 homing error; 0,0,1 interrupted (not started); Fault; a boot-up of
//   the node (reset / power loss); TPDO or heartbeat lost; the time-out of
//   homing_plan.hpp. On success bit 4 is cleared (0x0F), 0x6064, 0x607C and the
//   drive's switch-to-index measurement 0x2000 are read; the drive stays in
//   Operation enabled, mode 6. On a time-out the homing is interrupted (0x0F).
//
// Touch-probe homing (home_by_touch_probe, docs/HOMING.md "Touch probe homing"), all in
// profile velocity (0x6060 = 3; 0x60FF; stops with halt, controlword bit 8,
// standstill = statusword bit 10 with halt), the home switch watched in 0x60FD
// (TPDO3):
//   1. if the switch is inactive, search at `search_velocity` in `direction`
//      until it is active, stop (and creep back onto it if the stop overran a
//      narrow cam); a limit switch on the way is a failure;
//   2. at `creep_velocity`: if E is entered moving Df, first leave the switch
//      through E moving -Df and stop; touch probe 1 (its digital input = the
//      home switch) armed on E's transition (single); cross E moving Df;
//      0x60BA / 0x60BB = e, the exact position of E;
//   3. touch probe 1 re-armed on the index (source 01, rising edge, single),
//      still moving Df; once the axis is one index period past the arming
//      point, 0x60B9 bit 1 and 0x60BA = z. The master arms the index probe a
//      PDO + SDO latency after E, so an index between E and the arming is
//      missed: the home h is the first of z, z - P Df, ... after e (P = the
//      index period of the configuration), which the drive's own method would
//      latch (the equivalence is tested for every switch geometry);
//   4. stop; at standstill C = 0x6064, and the drive sets the position
//      without moving: 0x607C = C - h + home_offset, homing method 37
//      (current position, docs/HOMING.md "Methods 35, 37") in mode 6, so that h reads
//      home_offset; 0x607C and 0x6098 are then written back to the
//      configuration's values and touch probe 1 is switched off.
// The drive ends in Operation enabled, mode 6, homed.
//
// The master's heartbeat (MasterOptions::master_heartbeat_ms): produced
// from the first bring-up until release(); each drive brought up consumes it
// (step 4 writes 0x1016:1). release() writes 0x1016:1 = 0 to those drives so
// that a master that ends on purpose leaves them as they are; one that is
// killed leaves them to their 0x6007 reaction.
//
// Home-all: the groups of homing_plan.hpp's home_groups(), one after the
// other, the axes of a group together. When one axis fails, the others of its
// group are halted (controlword bit 8) and later groups are not started.

#include <spdlog/logger.h>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/emcy.hpp"
#include "canopen/executor.hpp"
#include "canopen/heartbeat_consumer.hpp"
#include "canopen/heartbeat_producer.hpp"
#include "canopen/nmt_master.hpp"
#include "canopen/od_communication.hpp"
#include "canopen/sdo_client.hpp"
#include "canopen/service_driver.hpp"
#include "cia402/drive_state.hpp"
#include "cia402/robot_config.hpp"
#include "master/failure.hpp"
#include "master/homing_plan.hpp"
#include "master/motion.hpp"
#include "master/process_image.hpp"

namespace master {

struct MasterOptions {
  canopen::Duration boot_up_timeout = std::chrono::seconds(5);
  canopen::Duration sdo_timeout = std::chrono::milliseconds(500);
  /// An SDO transfer that times out is issued again this many times (after its
  /// abort) before the operation fails; every transfer the master makes is safe
  /// to repeat (canopen/sdo_client.hpp says which are). 4: at 5 % frame loss
  /// an attempt fails (request or answer lost) one time in ten, five in a row
  /// once in 100 000 transfers; bring-up makes about 25 per drive.
  unsigned sdo_retries = 4;
  /// Each CiA 402 state transition (and the mode change) must show in a TPDO within this.
  canopen::Duration state_timeout = std::chrono::seconds(1);
  /// After NMT start, the first TPDO1 and TPDO2 of each node must come within this.
  canopen::Duration first_pdo_timeout = std::chrono::seconds(1);
  /// Written to each drive's 0x1017; the master consumes it with heartbeat_consumer_ms.
  std::uint16_t heartbeat_producer_ms = 100;
  std::uint16_t heartbeat_consumer_ms = 350;
  /// The master's own heartbeat (CiA 301 §7.2.8.3.2.2: what its 0x1017 would
  /// be), produced from the first bring-up on as node `node_id`. Bring-up
  /// makes every drive consume it (0x1016:1 = node-ID << 16 | the consumer
  /// time, CiA 301 §7.5.2.20), so that a master that dies or hangs stops the
  /// drives: each reacts to the loss per its 0x6007 abort connection option
  /// code (CiA 402, default quick stop). 0: no heartbeat, no consumer.
  std::uint16_t master_heartbeat_ms = 100;
  /// The drives' consumer time of the master's heartbeat: 5 periods, so a few
  /// heartbeats lost on the bus are not a lost master (at 5 % frame loss three
  /// in a row go about once in 8000 periods, which 3 periods made a drive
  /// stop during a homing now and then; five in a row once in 3 million).
  std::uint16_t drive_heartbeat_consumer_ms = 500;
  /// While the master's bus is away (Bus::link_state() not Up: an ipc: hub
  /// restarting) the running operations wait for it; once it has been away
  /// this long they fail (BusError, "the bus went away").
  canopen::Duration bus_away_limit = std::chrono::seconds(10);
  /// The node-ID of the master's heartbeat (COB-ID 0x700 + ID); default: the
  /// highest 1..127 that no configured axis uses (none left: no heartbeat).
  std::optional<std::uint8_t> node_id;
  ImageOptions image{};
  /// Re-map a drive's TPDOs whose map differs from the image's (else: a failure).
  bool configure_pdos = true;
  /// Identities to check in bring-up (each part of 0x1018; 0 = not checked).
  std::map<std::uint8_t, canopen::od::Identity> expected_identity{};
};

/// MasterOptions::expected_identity from the axes' vendor_id, product_code,
/// revision_number and serial_number keys (robot_config.hpp); an axis with
/// none of them is not in the map.
std::map<std::uint8_t, canopen::od::Identity> expected_identities(
    const cia402::RobotSettings& robot);

/// What bring-up learned about one node.
struct NodeBringUp {
  std::uint8_t node = 0;
  std::string axis;
  bool booted = false;
  std::uint32_t device_type = 0;
  canopen::od::Identity identity{};
  std::vector<std::uint8_t> remapped_tpdos;  ///< drive TPDOs the master had to re-map
  Failure failure;
};

struct BringUpReport {
  std::vector<NodeBringUp> nodes;
  Failure failure;  ///< the first failure (the per-node ones are in `nodes`)
  canopen::Duration duration{};
};

struct HomeRequest {
  std::uint8_t node = 0;
  std::optional<std::int8_t> method;         ///< instead of the configured one
  std::optional<canopen::Duration> timeout;  ///< instead of homing_timeout()
  /// 0x607C written before the homing, instead of cia402::home_offset_for(axis,
  /// method): the configured home_offset, else the method's nominal home
  /// (cia402/homing_geometry.hpp), so that 0x6064 reads the angle from the axis zero.
  std::optional<std::int32_t> home_offset;
  /// Leave 0x607C as the drive holds it (the PLCopen blocks write their own).
  bool keep_home_offset = false;
};

/// Master-driven homing on the home switch gated by the index pulse, with
/// touch probe 1 (0x60B8..0x60BB) instead of the drive's homing mode; see
/// Master::home_by_touch_probe(). probe_request_for_method() (homing_plan.hpp)
/// gives the request that homes where CiA 402 method 3..14 does.
///
/// The home switch region lies ahead when the axis moves in `direction`. Seen
/// moving that way, the switch has a near edge (where it becomes active: the
/// rising edge) and, for a cam, a far edge (where it releases: the falling
/// edge). E is the edge `switch_rising_edge` selects, crossed moving
/// `final_direction` (Df); the home is the first index pulse after E in Df.
/// Method 3 (positive switch, Df = -) is {+1, rising, -1}; method 10 (cam,
/// upper edge, Df = +) is {+1, falling, +1}.
struct ProbeHomeRequest {
  std::uint8_t node = 0;
  /// Search direction toward the home switch: +1 (positive) or -1 (negative).
  int direction = +1;
  /// Drive units/s (counts/s); default: the configuration's 0x6099:1.
  std::optional<double> search_velocity;
  /// Speed of the final crossing of E and the index search; default 0x6099:2.
  std::optional<double> creep_velocity;
  /// Which home-switch edge, as seen moving in `direction`, gates the index:
  /// true = the near edge (the switch becomes active), false = the far edge
  /// of a cam (it releases).
  bool switch_rising_edge = true;
  /// Df, the direction of the final crossing and of the index search
  /// (+1 / -1); 0 = `direction`.
  int final_direction = 0;
  /// Profile acceleration and deceleration (0x6083, 0x6084, written and left
  /// so); default: the configuration's 0x609A.
  std::optional<double> acceleration;
  /// What the home (the latched index) reads after homing; default: the configuration's 0x607C.
  std::optional<std::int32_t> home_offset;
  std::optional<canopen::Duration> timeout;  ///< instead of homing_timeout() of the equivalent method
};

/// The outcome of homing one axis.
struct AxisHomeReport {
  std::uint8_t node = 0;
  std::string axis;
  /// "CiA 402 method N" (the drive's homing mode) or "touch probe" (home_by_touch_probe()).
  std::string procedure;
  std::int8_t method = 0;  ///< the CiA 402 method; for "touch probe": the one that set the position
  bool complete = false;  ///< "Home complete"
  Failure failure;
  canopen::Duration duration{};
  canopen::Duration timeout{};
  /// The home point reads 0x607C (docs/HOMING.md "The rebase: what the home reads"): counts and output degrees.
  std::int32_t home_offset_counts = 0;
  double home_offset_deg = 0.0;
  /// Where the axis stands after homing (it stops beyond the home point).
  std::int32_t position_counts = 0;
  double position_deg = 0.0;
  /// The drive's 0x2000 switch-to-index measurement (switch + index methods).
  std::optional<IndexDistanceVerdict> index_distance;
  std::string fault_text;  ///< 0x603F and the EMCY in words, when the drive reported one

  /// "Home complete" or the failure's text.
  std::string summary() const;
};

struct HomeAllReport {
  std::vector<std::vector<std::uint8_t>> groups;
  std::vector<AxisHomeReport> axes;  ///< in the order of the groups
  Failure failure;                   ///< the first axis that failed
  canopen::Duration duration{};
  bool complete() const { return !failure; }
};

/// Where a running homing stands (for a progress display): Master::homing_progress().
struct HomingProgress {
  std::uint8_t node = 0;
  std::string procedure;  ///< as AxisHomeReport::procedure
  /// "mode 6", "enable", "homing", "measure" (drive method); "prepare", "search",
  /// "approach", "index", "set home" (touch probe); "complete" or "failed" once ended.
  std::string phase;
  bool switch_seen = false;  ///< 0x60FD home switch seen active since the start
  bool index_seen = false;   ///< the home (index) latched: bit 12, or touch probe 1's index latch
  canopen::Duration elapsed{};
};

/// A node's state as `status` reports it (SDO reads, no NMT command).
struct NodeStatus {
  std::uint8_t node = 0;
  std::string axis;
  bool answered = false;
  std::uint16_t statusword = 0;
  std::optional<cia402::DriveState> state;
  std::int8_t mode_display = 0;
  std::int32_t position_counts = 0;
  double position_deg = 0.0;
  std::uint16_t error_code = 0;
  std::string error_text;
  /// statusword_homed(): bit 15 "position referenced" (any mode), or mode 6 with bits 13,12 = 0,1
  bool homed = false;
  std::optional<canopen::NmtState> nmt_state;  ///< from its heartbeat, if one was heard
  Failure failure;
};

/// One node found by a scan.
struct ScanEntry {
  std::uint8_t node = 0;
  std::uint32_t device_type = 0;
  std::optional<canopen::od::Identity> identity;
  std::string device_name;
  /// Why two devices seem to answer as this node-ID ("two SDO answers to one
  /// request"); empty when nothing showed it.
  std::string duplicate;
};

class Master {
 public:
  template <class Report>
  using Done = std::function<void(const Report&)>;
  using FailureDone = std::function<void(const Failure&)>;

  /// `executor` and `bus` must outlive the master. Throws std::invalid_argument
  /// for a configuration without axes.
  Master(canopen::Executor& executor, canopen::Bus& bus, cia402::RobotSettings robot,
         MasterOptions options, std::shared_ptr<spdlog::logger> logger);
  ~Master();
  Master(const Master&) = delete;
  Master& operator=(const Master&) = delete;

  // ---- operations --------------------------------------------------------
  /// Brings up `nodes` (empty: every configured axis).
  void bring_up(std::vector<std::uint8_t> nodes, Done<BringUpReport> done);
  /// Homes one configured axis (the node must be brought up, or at least
  /// operational with the default PDO map).
  void home(const HomeRequest& request, Done<AxisHomeReport> done);
  /// Homes one axis by the master (see "Touch-probe homing" in the header
  /// comment). The report's procedure is "touch probe", its method 37 (the
  /// method that set the position). Requires the default PDO map (0x60FD in
  /// TPDO3) and touch probe 1's digital input wired to the home switch.
  void home_by_touch_probe(const ProbeHomeRequest& request, Done<AxisHomeReport> done);
  /// home_all() with home_by_touch_probe() for each axis, the request from
  /// its configured method (probe_request_for_method()).
  void home_all_by_touch_probe(std::vector<std::vector<std::uint8_t>> groups,
                               Done<HomeAllReport> done);
  /// Homes every axis by `groups` (see home_groups()); `method` overrides each axis's.
  void home_all(std::vector<std::vector<std::uint8_t>> groups, std::optional<std::int8_t> method,
                Done<HomeAllReport> done);
  /// Moves the axes of `request` together in profile position mode so that
  /// they arrive together (motion.hpp). The drives must be brought up.
  void move(const MoveRequest& request, Done<MoveReport> done);
  /// The same move in cyclic synchronous position mode on the master's SYNC (motion.hpp).
  void move_cyclic(const CyclicMoveRequest& request, Done<MoveReport> done);
  /// Halts a homing in progress (controlword bit 8); its report says Halted with `reason`.
  void halt(std::uint8_t node, std::string reason);
  /// Moves the drive through the CiA 402 state machine to `target` (Fault is
  /// reset on the way; each step confirmed by a TPDO).
  void drive_to(std::uint8_t node, cia402::DriveState target, FailureDone done);
  /// Reads 0x6041, 0x6061, 0x6064, 0x603F of every configured node by SDO.
  void status(Done<std::vector<NodeStatus>> done);
  /// Reads 0x1000 (and 0x1018, 0x1008) of nodes 1..127 (or `nodes`), each with `timeout`.
  void scan(std::vector<std::uint8_t> nodes, canopen::Duration timeout,
            Done<std::vector<ScanEntry>> done);
  /// Receives TPDOs and heartbeats without sending anything (positions and
  /// status of a bus that another master brought up).
  void listen();
  /// Hands the drives back before the master ends on purpose: each drive a
  /// bring-up made consume the master's heartbeat gets 0x1016:1 = 0, then the
  /// heartbeat stops. `done` with the first failure (the others are still tried).
  void release(FailureDone done);
  /// The node-ID of the master's heartbeat; 0 when it produces none.
  std::uint8_t heartbeat_node_id() const { return heartbeat_node_; }

  // ---- SDO and NMT -------------------------------------------------------
  void sdo_read(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                canopen::SdoClient::Callback done);
  void sdo_write(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                 std::vector<std::uint8_t> data, canopen::SdoClient::Callback done);
  void nmt(canopen::NmtCommand command, std::uint8_t node);

  /// Bring-up waits this long after the last boot-up for a second one of the
  /// same node-ID (two devices answering one reset).
  static constexpr canopen::Duration kBootUpSettle = std::chrono::milliseconds(50);
  /// How often the master looks at its bus's link state (Bus::link_state()).
  static constexpr canopen::Duration kLinkPoll = std::chrono::milliseconds(50);

  // ---- observers ---------------------------------------------------------
  const ProcessImage& image() const { return *image_; }
  /// The bus's link as the master last saw it (it looks every kLinkPoll).
  /// After an outage it turns true when the master has noticed the bus back
  /// and sent NMT start again to the nodes it had started.
  bool bus_up() const { return link_up_; }
  /// `handler` runs for every TPDO the image receives, once the image holds
  /// it (homing_trace.hpp records them). It cannot be removed: a handler that
  /// may outlive what it feeds checks that (a weak_ptr).
  void add_image_listener(ProcessImage::UpdateHandler handler) { image_->on_update(std::move(handler)); }
  const cia402::RobotSettings& robot() const { return robot_; }
  const MasterOptions& options() const { return options_; }
  /// The axis's position from the TPDO image, output degrees; nullopt before its first TPDO2.
  std::optional<double> position_deg(std::uint8_t node) const;
  std::optional<canopen::EmcyMessage> last_emcy(std::uint8_t node) const;
  /// The homings running now and, for the other nodes, how the last one
  /// ended (phase "complete" or "failed"), in node order.
  std::vector<HomingProgress> homing_progress() const;
  std::string describe(const canopen::EmcyMessage& message) const;
  canopen::ServiceDriver& driver() { return driver_; }
  const std::shared_ptr<spdlog::logger>& logger() const { return logger_; }
  canopen::Executor& executor() { return executor_; }

 private:
  struct Watch;
  struct NodeState;
  class HeartbeatRate;
  class LinkWatch;
  class HomingRun;
  class BringUpRun;
  class HomeAllRun;
  class ProbeHomingRun;
  class MoveRun;
  class CyclicMoveRun;
  friend class HomingRun;
  friend class MoveRun;
  friend class CyclicMoveRun;
  friend class ProbeHomingRun;
  friend class BringUpRun;
  friend class HomeAllRun;

  enum class WatchEnd : std::uint8_t { Satisfied, Timeout, BootUp, Lost };
  using Predicate = std::function<bool(const DriveImage&)>;
  using WatchDone = std::function<void(WatchEnd)>;

  /// Calls `done` when `predicate` holds for a TPDO of `node` (or at once, on
  /// the next turn, when `check_now` and it holds already), on a boot-up or loss
  /// of the node, or after `timeout`.
  std::uint64_t watch(std::uint8_t node, Predicate predicate, canopen::Duration timeout,
                      bool check_now, WatchDone done);
  void end_watches(std::uint8_t node, WatchEnd reason);
  /// Starts the master's own heartbeat (MasterOptions::master_heartbeat_ms), if not yet.
  void start_heartbeat();
  /// Why two devices seem to answer as `node`: two boot-ups for one NMT reset,
  /// twice in a row (bring-up), heartbeats at twice the rate of one producer
  /// (HeartbeatRate), or more SDO answers than requests
  /// (SdoClient::Counters::unrequested_responses); empty when nothing shows it.
  std::string duplicate_evidence(std::uint8_t node);
  Failure duplicate_failure(std::uint8_t node, const std::string& evidence) const;
  /// HeartbeatRate found two producers of `node`'s heartbeat: noted, and
  /// what waits on the node ends.
  void duplicate_heartbeats(std::uint8_t node, std::string evidence);
  void on_image_update(const ImageUpdate& update);

  NodeState& node_state(std::uint8_t node);
  canopen::SdoClient& sdo(std::uint8_t node);
  void write_controlword(std::uint8_t node, std::uint16_t controlword, FailureDone done);
  void write_homing_method(std::uint8_t node, std::int8_t method, FailureDone done);
  void drive_step(std::uint8_t node, cia402::DriveState target, int steps_left, FailureDone done);
  void read_fault(std::uint8_t node, std::function<void(std::uint16_t, std::string)> done);
  template <class T>
  void read_value(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                  std::function<void(const Failure&, T)> done);
  template <class T>
  void write_value(std::uint8_t node, std::uint16_t index, std::uint8_t sub, T value,
                   FailureDone done);
  void post(std::function<void()> fn);
  Failure sdo_failure(const canopen::SdoResult& result, std::string_view what) const;
  /// `failure` as it ends an operation that began at `since`: while the
  /// master's own bus endpoint is not Up (Bus::link_state(): the ipc: hub
  /// gone, the interface down), or after it was away since `since`, a node
  /// lost, silent or stopped is the bus that went away, not the drive: BusError.
  Failure bus_judged(Failure failure, canopen::TimePoint since = canopen::TimePoint::min()) const;
  /// Every kLinkPoll: look_at_link(), and the bus_away_limit judged.
  void watch_link();
  /// Notices the bus going away and coming back: at once when the executor
  /// reports a change of the link (LinkWatch), else at the next poll.
  void look_at_link();
  /// While the bus is away, and for a grace period after it is back, a node
  /// without TPDOs or heartbeat is not lost: the bus was.
  bool bus_was_away() const;
  /// Whether `node`'s heartbeat came within heartbeat_consumer_ms, saying Operational.
  bool heartbeat_alive(std::uint8_t node) const;
  /// After the bus came back: NMT start to the nodes the master had started
  /// (their 0x1029 reaction may have put them in Pre-operational); after the
  /// grace period, the nodes still silent are lost.
  void after_outage();
  std::string axis_label(std::uint8_t node) const;
  /// The bookkeeping both homing runs share when they end: the node's last
  /// progress (for status), and the log line of the result.
  void homing_ended(HomingProgress last, const AxisHomeReport& report);
  void log_home_result(const AxisHomeReport& report) const;
  const cia402::AxisSettings* axis(std::uint8_t node) const { return robot_.axis_by_node(node); }

  canopen::Executor& executor_;
  canopen::Bus& bus_;
  cia402::RobotSettings robot_;
  MasterOptions options_;
  std::shared_ptr<spdlog::logger> logger_;
  canopen::ServiceDriver driver_;
  canopen::NmtMaster nmt_;
  canopen::HeartbeatConsumer heartbeat_;
  std::uint8_t heartbeat_node_ = 0;  // 0: no heartbeat of the master's own
  canopen::HeartbeatProducer own_heartbeat_;
  std::set<std::uint8_t> consuming_;    // drives told to consume own_heartbeat_ (0x1016:1)
  std::set<std::uint8_t> nmt_started_;  // drives a bring-up started (NMT start)
  bool link_up_ = true;
  bool link_given_up_ = false;  // away longer than bus_away_limit: the operations were ended
  canopen::TimePoint link_lost_at_{};
  std::optional<canopen::TimePoint> link_back_at_;
  canopen::Duration last_outage_{};
  canopen::EmcyConsumer emcy_;
  std::unique_ptr<HeartbeatRate> heartbeat_rate_;  // two producers of one node-ID's heartbeat
  std::unique_ptr<LinkWatch> link_watch_;          // the executor's report of a link change
  std::unique_ptr<ProcessImage> image_;
  std::map<std::uint8_t, std::unique_ptr<NodeState>> nodes_;
  std::map<std::uint64_t, std::unique_ptr<Watch>> watches_;
  std::uint64_t next_watch_ = 1;
  std::map<std::uint8_t, std::shared_ptr<HomingRun>> homings_;
  std::map<std::uint8_t, std::shared_ptr<ProbeHomingRun>> probe_homings_;
  std::map<std::uint8_t, HomingProgress> ended_homings_;  // the last one per node
  std::vector<std::shared_ptr<BringUpRun>> bring_ups_;
  std::vector<std::shared_ptr<HomeAllRun>> home_alls_;
  std::vector<std::shared_ptr<MoveRun>> moves_;
  std::vector<std::shared_ptr<CyclicMoveRun>> cyclic_moves_;
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);  // posted callbacks check it
  bool listening_ = false;
};

}  // namespace master
