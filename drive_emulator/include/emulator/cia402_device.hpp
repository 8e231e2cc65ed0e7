#pragma once
// The CiA 402 device of the drive emulator: the drive profile objects of a
// servo drive (IEC 61800-7-201/-301, CiA 402) in a CANopen object dictionary,
// and the behaviour behind them, on top of DriveFirmware (axis, homing engine,
// touch probes) and DriveStateMachine (transitions 0-16).
//
// Wiring. The constructor adds the 402 objects to `od` (and the CiA 301 ones
// from `communication_config(config)` if `od` has no 0x1000 yet), writes the
// device type, identity and the default PDO set, and attaches write hooks.
// The device is a passive canopen::Service: the node's driver calls on_time at
// next_deadline() (the next control cycle, every FirmwareConfig::cycle_period,
// 1 ms by default); each cycle runs DriveFirmware::cycle and publishes the
// real-time objects into `od` with local writes, so a TPDO engine's change
// detection sees them. SDO and RPDO writes go through the OD's hooks; a hook
// has no `now`, so `time_source()` must give the time of the access being
// processed (the executor's current time). EMCY frames are sent through
// `emcy` in on_time (to its FrameSink); errors found in a hook are sent at
// the next on_time, which next_deadline() asks for at once. The node calls
// on_sync(now) on every SYNC after the RPDOs of that SYNC (csp).
//
// Immediate effect. An SDO write of 0x6040 applies the command and updates
// 0x6041 within the same write: a master reading the statusword right after
// sees the new state; the same holds for the homing start edge (bits 10, 12,
// 13 = 0 at once), a profile position set-point (bit 12 = 1 at once) and
// 0x6060 (0x6061 at once, except when homing must stop first). An RPDO
// applies the state machine command at once too, but the mode-specific bits
// (4-6, 8: homing start, new set-point, halt) act once the whole RPDO is
// written, as a drive processes RPDO data as one set: at the next control
// cycle or SYNC, after a 0x6060 of the same RPDO (so the edge acts in the new
// mode and a set-point sees the 0x607A that came with it), or at a read of
// 0x6041, whichever comes first.
//
// Event-driven cycles (DeviceConfig::event_driven). A control cycle that
// finds the drive standing still and settled changes nothing: demand at rest
// and velocity actual 0 (the count did not move over the last cycle), no
// homing running, no stop ramp awaited, no mode change waiting, no RPDO
// command deferred, no following-error time-out running, no pp set-point
// buffered, no csp demand taken per cycle (CspTrigger::ControlCycle), no
// encoder fault, no EMCY waiting. After such a cycle the device sleeps:
// next_deadline() asks for no cycle. Any input wakes it first: before_frame()
// (its driver calls it before the node handles a frame for the node), the
// object dictionary hooks, on_sync, raise_fault, invalidate_home,
// reset_application, wake(). Waking puts the device back on its cycle grid
// as if every cycle had run: the skipped cycles count as run (the firmware's
// velocity window starts at the last of them), and the next cycle is the next
// grid point. Ties, the same in both modes: a cycle due at the very time of a
// frame runs before the frame (before_frame); one due at the time of another
// input (a SYNC the node produces, an application call) runs after it, as the
// node's timers come before the device in the driver's round.
//
// Statusword 0x6041 (IEC 61800-7-201 §6.2.2): bits 0-6 from the state machine
// (bit 4 voltage enabled, bit 5 quick stop = 1 unless Quick stop active),
// bit 7 warning (the last homing's index pulse lay too close to the switch
// edge, docs/HOMING.md "Where the index lies"), bit 9 remote = 1, bit 11 internal limit active
// (a limit switch input active, or a software position limit 0x607D acting),
// bit 15 (manufacturer-specific) position referenced: the homing engine's
// homed flag (Statusword::PositionReferenced), in every mode and state; set
// when a homing references the position, cleared by the next homing start, an
// interrupted or failed homing, NMT reset node and invalidate_home() (encoder
// fault), and per 0x6061:
//   homing 6: bits 13, 12, 10 of the homing engine (docs/HOMING.md "Homing status bits"); the
//     homed flag survives leaving mode 6 and Operation enabled; bits 12/13 are
//     shown only while 0x6061 = 6.
//   pp 1: bit 10 target reached (|0x607A target - 0x6064| <= 0x6067 at rest;
//     with halt: at rest), bit 12 set-point acknowledge, bit 13 following error.
//   pv 3: bit 10 target reached (|v - 0x60FF| <= 0x606D; with halt: v = 0),
//     bit 12 speed (|v| <= 0x606F), bit 13 max slippage (never).
//   csp 8: bit 12 drive follows the command value, bit 13 following error.
//   csv 9: bit 12 drive follows the command value (bits 10 and 13 reserved, 0).
// Velocities in these bits are the trajectory generator's, which the ideal
// servo of the axis model follows exactly (0x606C, differenced from the
// encoder, is quantised to one count per cycle).
//
// Modes (0x6060, I8; 0x6502 = bits 0, 2, 5, 7, 8 = 0x000001A5):
//   1 pp: new set-point = rising edge of 0x6040 bit 4; bit 5 change set
//     immediately (else one set-point is buffered until the current one is
//     reached); bit 6 relative (to the previous target); speeds 0x6081 (at
//     most 0x607F), 0x6083, 0x6084. Targets are clamped to 0x607D once homed.
//   3 pv: 0x60FF target velocity (at most 0x607F) with 0x6083 / 0x6084.
//   6 homing: 0x6098 method, 0x6099:1/2 speeds, 0x609A acceleration, 0x607C
//     home offset (the home point reads 0x607C). Start = rising edge of bit 4
//     in Operation enabled with halt = 0; bit 4 falling or halt stops with
//     0x609A. 0x6060 changed during homing: STOP with 0x609A, then switch
//     (reference DEFAULT). A homing error (limit switch, index not found,
//     switch not found, ...) gives bit 13, 0x603F = the HomingError code
//     (0xFF01..0xFF09) and EMCY with that code, error register 0x81 (generic +
//     manufacturer-specific), manufacturer byte 0 = the method; the error is
//     cleared (EMCY 0x0000) by the next start.
//   8 csp: 0x607A is the demand, taken on each SYNC (or control cycle, see
//     CspTrigger) and interpolated linearly up to the next one.
//   9 csv: 0x60FF (at most 0x607F) is the velocity demand, taken on each SYNC
//     (or control cycle, as csp) and reached at the csp corner acceleration.
//     A moving axis whose SYNCs stop (none for 3 periods of the last ones,
//     CspTrigger::Sync) quick-stops (0x6085) and logs it: a master that died
//     must not leave it running at its last velocity. Torque (10) and
//     interpolated position (7) need a model with torque and are not offered.
// Halt (bit 8) in pp/pv/csp/csv stops per 0x605D and resumes when released.
//
// Faults. |0x60F4| > 0x6065 for longer than 0x6066 ms in pp/pv/csp: fault
// 0x8611 (EMCY 0x8611, error register 0x21 generic + device profile). A limit
// switch toward which the axis moves outside homing: DeviceConfig::
// limit_switch_reaction (DEFAULT stop and block, bit 11; or fault 0x8612).
// Software limits (0x607D, enforced only once homed and min < max) always stop
// and block. Fault reaction per 0x605E, then Fault; a fault reset (bit 7 edge,
// transition 15) clears 0x603F and the fault's EMCY. Quick stop per 0x605A.
//
// Default PDO set (CiA 402 pre-defined, COB-IDs of CiA 301 §7.3.5, n = node):
// | PDO   | COB-ID      | mapping                                               | bits |
// |-------|-------------|-------------------------------------------------------|------|
// | RPDO1 | 0x200 + n   | 0x6040 controlword, 0x6060 modes of operation         | 24   |
// | RPDO2 | 0x300 + n   | 0x6040 controlword, 0x607A target position            | 48   |
// | RPDO3 | 0x400 + n   | 0x6040 controlword, 0x60FF target velocity            | 48   |
// | RPDO4 | 0x500 + n   | 0x6040 controlword, 0x60B8 touch probe function       | 32   |
// | TPDO1 | 0x180 + n   | 0x6041 statusword, 0x6061 modes of operation display  | 24   |
// | TPDO2 | 0x280 + n   | 0x6041 statusword, 0x6064 position actual value       | 48   |
// | TPDO3 | 0x380 + n   | 0x6041 statusword, 0x60FD digital inputs              | 48   |
// |       |  (option)   | 0x60B9 touch probe status, 0x60BA, 0x60D5 (Tpdo3Content)| 64 |
// | TPDO4 | 0x480 + n   | 0x6041 statusword, 0x606C velocity actual value       | 48   |
// Transmission type 255 (event driven: on change), TPDO event timer 100 ms,
// TPDO inhibit time 1 ms (PdoDefaults). Construct the device before the PDO
// engines resolve their mappings, or let them follow mapping changes.
//
// Simulation only: 0x4000 "Simulation only: axis truth" (cia402/objects.hpp,
// emulator/homing_truth.hpp for the reference of subs 3-6) tells what the
// physics knows and no real drive could: the true angle, and the homing error
// against the home a perfect homing would have found. Each sub is computed
// from the axis at every read and kept current every control cycle (for a
// TPDO). Nothing in the firmware reads it. DeviceConfig::truth_objects = false
// leaves it out.
//
// The object list with types and access is in device_objects.cpp and in the
// EDS exported from the OD; names are the standard CiA 402 ParameterNames.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "canopen/emcy.hpp"
#include "canopen/od.hpp"
#include "canopen/service.hpp"
#include "cia402/drive_state.hpp"
#include "cia402/objects.hpp"
#include "emulator/device_config.hpp"
#include "emulator/drive_firmware.hpp"
#include "emulator/drive_state_machine.hpp"

namespace spdlog {
class logger;
}

namespace emulator {

class Cia402Device final : public canopen::Service {
 public:
  using TimeSource = std::function<canopen::TimePoint()>;

  /// `od` and `axis` (and `emcy`, if given) must outlive the device; `emcy`
  /// may be null (then the device keeps 0x1001 / 0x1003 itself, without
  /// frames). Throws std::invalid_argument if an object the device adds
  /// already exists in `od`, or if the firmware configuration is unusable;
  /// std::invalid_argument also for a null time source.
  Cia402Device(canopen::ObjectDictionary& od, Axis& axis, DeviceConfig config,
               canopen::EmcyProducer* emcy, TimeSource time_source,
               std::shared_ptr<spdlog::logger> logger);
  ~Cia402Device() override;
  Cia402Device(const Cia402Device&) = delete;
  Cia402Device& operator=(const Cia402Device&) = delete;

  // ---- canopen::Service ------------------------------------------------------
  /// Frames reach the device through the OD (SDO server, RPDOs): ignored here.
  void on_frame(const canopen::Frame&, canopen::TimePoint, canopen::FrameSink&) override {}
  /// Runs every control cycle due up to `now` (at its own time), publishes,
  /// and sends pending EMCYs through `emcy` to `out`.
  void on_time(canopen::TimePoint now, canopen::FrameSink& out) override;
  /// The next control cycle (none while asleep), or earlier if an EMCY is
  /// waiting to be sent.
  std::optional<canopen::TimePoint> next_deadline() const override;

  /// A frame for this node arrives at `now`: call before the node handles it.
  /// A sleeping device wakes; an awake one first runs the control cycles due
  /// at or before `now` (and sends their EMCYs to `out`), so that a cycle and
  /// a frame at the same instant always meet in that order.
  void before_frame(canopen::TimePoint now, canopen::FrameSink& out);
  /// An input at `now` that did not come in a frame (an application call; a
  /// test changing the axis directly): a sleeping device wakes; a cycle due
  /// at `now` runs after the input.
  void wake(canopen::TimePoint now);
  /// Whether the device skips its cycles now (event-driven, standing still).
  bool asleep() const { return asleep_; }

  /// A SYNC at `now` (after its RPDOs were written): csp takes 0x607A.
  void on_sync(canopen::TimePoint now);

  /// An application or simulated fault (e.g. an encoder fault): transition 13,
  /// 0x603F = `error_code`, EMCY `error_code` with `register_bits` (+ generic).
  void raise_fault(std::uint16_t error_code, canopen::ErrorRegister register_bits,
                   canopen::TimePoint now);
  /// What ended the connection to the master: the events 0x6007 reacts to.
  enum class ConnectionLoss : std::uint8_t {
    Heartbeat,     ///< a 0x1016 heartbeat consumer timed out (the master stopped producing)
    LifeGuarding,  ///< no node guarding RTR within 0x100C x 0x100D
    Bus,           ///< the drive's own link went away (bus-off, the ipc: hub gone)
  };
  /// The connection to the master ended: the reaction of 0x6007 abort
  /// connection option code (CiA 402 §6.2.1): 0 none (logged); 1 Fault
  /// (transition 13 with the 0x605E reaction, 0x603F = 0x8130 heartbeat or
  /// life guard error, 0x7500 communication error for the bus, EMCY with
  /// error register bit 4); 2 the disable voltage command (the motor coasts
  /// on DeviceConfig::coast_deceleration); 3 the quick stop command (0x605A).
  /// The commands act as if the master had written them to 0x6040; in a state
  /// they do not leave (Switch on disabled, Fault) nothing changes. `now` is
  /// physics time.
  void abort_connection(ConnectionLoss cause, canopen::TimePoint now);
  /// The position is no longer referenced (NMT reset node, encoder fault).
  void invalidate_home();

  /// NMT reset node (CiA 301 §7.2.8.3.2.1): the application restarts as after
  /// power-on. Call it after the node has restored the OD defaults. The power
  /// stage goes off (the axis coasts to a stop), the state machine returns to
  /// Switch on disabled, a fault is cleared, and the position is no longer
  /// referenced.
  void reset_application(canopen::TimePoint now);

  // ---- observers -----------------------------------------------------------
  cia402::DriveState state() const { return state_machine_.state(); }
  std::uint16_t statusword() const { return statusword_; }
  std::uint16_t controlword() const { return controlword_; }
  cia402::OperationMode mode_display() const { return mode_; }
  std::uint16_t error_code() const { return error_code_; }
  DriveFirmware& firmware() { return firmware_; }
  const DriveFirmware& firmware() const { return firmware_; }
  const DeviceConfig& config() const { return config_; }

 private:
  struct Entries;
  struct SetPoint {
    std::int64_t target = 0;
  };
  struct EmcyAction {
    bool raise = true;
    canopen::EmcyError error{};
  };

  // device_objects.cpp
  void add_objects();
  void attach_hooks();
  void write_identity_and_pdos();

  // cia402_device.cpp
  void control_cycle(canopen::TimePoint t);
  /// Whether the next cycle would change nothing (see "Event-driven cycles").
  bool settled() const;
  /// Back on the cycle grid after sleeping: the cycles before `now` (and the
  /// one at `now` if `through_now`) count as run.
  void fast_forward(canopen::TimePoint now, bool through_now);
  void apply_controlword(std::uint16_t controlword, canopen::Via via, canopen::TimePoint now);
  void flush_deferred(canopen::TimePoint now);
  void apply_transition(const Transition& transition, canopen::TimePoint now);
  void leave_operation(canopen::TimePoint now);
  void enter_fault(std::uint16_t error_code, canopen::ErrorRegister bits, canopen::TimePoint now);
  void supervise(canopen::TimePoint t);
  void queue_emcy(bool raise, canopen::EmcyError error, canopen::TimePoint now);
  void flush_emcy(canopen::TimePoint now, canopen::FrameSink& out);
  void mirror_error_objects();
  void record_error_locally(bool raise, const canopen::EmcyError& error);
  void publish();
  std::uint16_t compute_statusword() const;
  std::uint16_t mode_bits() const;
  bool halted() const;

  // device_truth.cpp: 0x4000 "Simulation only: axis truth"
  struct Truth;
  void add_truth_objects();
  /// Refreshes 0x4000 from the axis's truth; `notify`: as a local write (a
  /// TPDO sees the change), else assigned (from a read hook).
  void publish_truth(bool notify);

  // device_modes.cpp
  bool mode_supported(std::int8_t mode) const;
  canopen::SdoAbort request_mode(std::int8_t mode, canopen::TimePoint now);
  void switch_mode(cia402::OperationMode mode, canopen::TimePoint now);
  void enter_mode(canopen::TimePoint now);
  void mode_controlword(std::uint16_t previous, std::uint16_t controlword, canopen::TimePoint now);
  void homing_controlword(std::uint16_t previous, std::uint16_t controlword, canopen::TimePoint now);
  void start_homing(canopen::TimePoint now);
  void check_homing_result(canopen::TimePoint now);
  void profile_position_controlword(std::uint16_t previous, std::uint16_t controlword,
                                    canopen::TimePoint now);
  std::int64_t set_point_target(std::int32_t value, bool relative);
  void start_set_point(const SetPoint& set_point, canopen::TimePoint now);
  bool set_point_reached() const;
  void profile_position_cycle(canopen::TimePoint now);
  void apply_profile_velocity(canopen::TimePoint now);
  void cyclic_position_demand(canopen::TimePoint now, canopen::Duration period);
  void cyclic_velocity_demand(canopen::TimePoint now);
  void supervise_sync(canopen::TimePoint now);
  double halt_deceleration() const;
  double slow_down_deceleration() const;
  double quick_stop_deceleration() const;
  std::int64_t clamp_to_software_limits(std::int64_t position);
  bool software_limits_enabled() const;
  bool blocked_toward(int direction) const { return direction != 0 && direction == blocked_direction_; }

  canopen::ObjectDictionary& od_;
  DeviceConfig config_;
  canopen::EmcyProducer* emcy_;
  TimeSource time_source_;
  std::shared_ptr<spdlog::logger> logger_;
  Axis& axis_;
  DriveFirmware firmware_;
  DriveStateMachine state_machine_;
  std::unique_ptr<Entries> e_;
  std::unique_ptr<Truth> truth_;  // null without DeviceConfig::truth_objects

  std::uint16_t controlword_ = 0;
  std::uint16_t statusword_ = 0;
  std::optional<std::uint16_t> deferred_previous_;  // RPDO: mode bits not yet acted on
  cia402::OperationMode mode_ = cia402::OperationMode::NoMode;
  std::optional<cia402::OperationMode> pending_mode_;  // waits for homing to stop
  bool awaiting_stop_ = false;  // quick stop / fault reaction ramp in progress
  std::uint16_t error_code_ = 0;
  std::optional<std::uint16_t> fault_emcy_;
  std::optional<std::uint16_t> homing_emcy_;
  bool homing_error_reported_ = true;
  std::vector<EmcyAction> emcy_queue_;
  std::optional<canopen::TimePoint> emcy_queued_at_;
  std::vector<canopen::EmcyError> local_errors_;  // without an EmcyProducer: 0x1001 source

  // profile position
  std::optional<SetPoint> current_;     // executing (or reached) set-point
  std::optional<SetPoint> buffered_;    // waits for the current one
  std::int64_t previous_target_ = 0;    // base of a relative set-point
  bool set_point_acknowledge_ = false;
  bool target_clamped_ = false;         // pp / csp target limited by 0x607D
  // profile velocity
  double commanded_velocity_ = 0.0;

  // supervision
  std::optional<canopen::TimePoint> following_error_since_;
  bool following_error_ = false;
  int blocked_direction_ = 0;  // +1 / -1: no motion that way (limit switch / software limit)
  bool software_limit_active_ = false;

  canopen::TimePoint next_cycle_{};
  bool asleep_ = false;  // event-driven: no cycle until an input
  std::optional<canopen::TimePoint> last_sync_;
  std::optional<canopen::Duration> sync_period_;  // between the last two SYNCs (at most 1 s)
  bool sync_lost_ = false;                        // csv stopped for want of SYNC; the next SYNC resumes
};

}  // namespace emulator
