#pragma once
// The emulated robot: one complete CANopen CiA 402 servo drive per node, each
// bound to an Executor and a Bus endpoint of its own (one CAN controller per
// drive, as on the real robot), usable both by the ds402-drive-emulator
// program (RealTimeExecutor, SocketCAN or ipc:) and by tests and studies
// (SimExecutor, sim: bus, virtual time).
//
// One EmulatedDrive is, in construction order:
//   Axis            the physics (AxisConfig), on physics time
//   ObjectDictionary with the CiA 301 communication objects
//                   (communication_config of the DeviceConfig: 0x1000 = 0x00020192)
//   LocalNode       SDO server, NMT slave, heartbeat, SYNC, EMCY, 4 RPDOs + 4 TPDOs
//   Cia402Device    the 402 objects and behaviour, on the node's EMCY producer
//   ServiceDriver   the node and the device on the executor and the bus
// and the power-on (power_on()) resets the node and sends its boot-up.
// The driver hands a frame first to the device (Cia402Device::before_frame:
// a sleeping device wakes, a cycle due at that instant runs first), then to
// the node; the bus endpoint takes only the frames the node can act on
// (LocalNode::acceptance_filters, kept current as its COB-IDs change).
//
// Stored parameters (CiA 301 0x1010 / 0x1011) are the drive's
// canopen::ParameterStore, one notion: what an NMT reset brings back is the
// drive's defaults, then its parameter file if it has one. The defaults are
// the OD's entry defaults with the factory settings the device writes at
// construction (the default PDO set) taken over (ParameterStore::
// take_defaults), so "load" to 0x1011 gives that PDO set back, not an empty
// one. With EmulatedDriveOptions::store_directory the file is
// <directory>/node-NN.params and "save" to 0x1010 writes it (atomically, with
// a CRC); a corrupt file is logged, sent as EMCY 0x6300 and the defaults are
// used. Without a directory the drive does not save (0x1010 / 0x1011 read 0,
// a write aborts 0x08000020) and every reset gives the defaults. A reset node
// loads every scope, a reset communication 0x1000..0x1FFF; a reset node also
// restarts the application and makes the position unreferenced
// (Cia402Device::reset_application).
//
// Connection loss (CiA 402 0x6007 abort connection option code, default 3
// quick stop): a heartbeat consumer time-out (0x1016, which a master fills
// with its own heartbeat), a life-guarding event (0x100C x 0x100D, both 0
// until a master writes them) and the drive's bus endpoint leaving
// LinkState::Up (looked at every wake-up of the device) each run
// Cia402Device::abort_connection().
//
// Time scale. The physics and the drive's firmware (axis, control cycle,
// homing, profiles) run on physics time
//     physics = origin + (t - origin) * time_scale
// where t is the executor's time and origin the executor's time when the
// drive was made: with time_scale 10 an axis moves ten times as far per
// second of wall time, and control cycles come ten times as often (several
// are run per wake-up if min_wake_interval asks so; each still runs at its
// own physics time, so results do not depend on it). The CiA 301 services
// stay on the executor's time: heartbeats, SDO timeouts, PDO event timers and
// inhibit times, SYNC periods. Quantities in drive units per second (0x6099,
// 0x606C, ...) are per physics second. Caveat: the drive's own EMCYs are
// raised at physics time into the node's EMCY producer, so with time_scale
// other than 1 keep the EMCY inhibit time 0x1015 at 0 (the default).
//
// Logging: per drive a logger "nodeN" with the sinks and level of the one
// given: start-up, NMT state changes (the LocalNode's), CiA 402 state changes
// and homing events.
//
// Truth accessors (truth(), axis()) are for tests and the accuracy study; a
// master sees only the bus, where 0x4000 "Simulation only: axis truth" shows
// the same truth (unless EmulatedDriveOptions::truth_objects is false).

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/executor.hpp"
#include "canopen/local_node.hpp"
#include "canopen/od.hpp"
#include "canopen/service_driver.hpp"
#include "emulator/axis.hpp"
#include "emulator/cia402_device.hpp"
#include "emulator/physics_config.hpp"

namespace spdlog {
class logger;
}

namespace canopen {
class ParameterStore;
}

namespace emulator {

/// physics = origin + (t - origin) * scale, and back.
class TimeScale {
 public:
  /// Throws std::invalid_argument unless 0.001 <= scale <= 1000.
  TimeScale(canopen::TimePoint origin, double scale);
  canopen::TimePoint physics_of(canopen::TimePoint t) const;
  /// The earliest executor time t with physics_of(t) >= physics.
  canopen::TimePoint executor_time_of(canopen::TimePoint physics) const;
  double scale() const { return scale_; }
  canopen::TimePoint origin() const { return origin_; }

 private:
  canopen::TimePoint origin_;
  double scale_;
};

struct EmulatedDriveOptions {
  /// Seed of the switches' repeatability draws; each drive uses a stream
  /// derived from it and its node-ID, so adding a node changes no other.
  std::uint64_t seed = 1;
  double time_scale = 1.0;
  /// Wake the device at most this often (executor time): several control
  /// cycles run per wake-up. 0: every cycle (exact timing of PDOs / EMCYs).
  canopen::Duration min_wake_interval{0};
  /// Skip the control cycles of a drive that stands still with nothing to do
  /// (DeviceConfig::event_driven; overrides the setup's), without a wake
  /// bound only (min_wake_interval 0). false: every cycle runs, the
  /// reference for the equivalence test.
  bool event_driven = true;
  /// Keep the log of true switch and index edges (Axis::truth_edges).
  bool record_truth_edges = false;
  /// Serve 0x4000 "Simulation only: axis truth" (DeviceConfig::truth_objects;
  /// false overrides a setup's true): false makes the drives indistinguishable
  /// from real ones on the bus.
  bool truth_objects = true;
  /// Where the drives keep their stored parameters (0x1010 "save"): one file
  /// per node, canopen::parameter_file_name(node), e.g. node-03.params. The
  /// directory must exist. Empty: the drives do not save.
  std::string store_directory;
};

/// The switch draws' seed of node `node` for a robot seeded with `seed`
/// (splitmix64 of both).
std::uint64_t drive_seed(std::uint64_t seed, std::uint8_t node);

class EmulatedDrive {
 public:
  /// Builds the drive (not yet powered on). `bus` is this drive's endpoint;
  /// `executor` must outlive the drive. Throws std::invalid_argument for an
  /// unusable configuration. A null logger logs nowhere.
  EmulatedDrive(DriveSetup setup, canopen::Executor& executor, std::unique_ptr<canopen::Bus> bus,
                std::shared_ptr<spdlog::logger> logger, EmulatedDriveOptions options = {});
  ~EmulatedDrive();
  EmulatedDrive(const EmulatedDrive&) = delete;
  EmulatedDrive& operator=(const EmulatedDrive&) = delete;

  /// Power-on at the executor's current time: reset node, boot-up frame,
  /// Pre-operational. Call once, on the executor's thread.
  void power_on();

  std::uint8_t node_id() const { return setup_.settings.node; }
  const DriveSetup& setup() const { return setup_; }
  canopen::LocalNode& node();
  canopen::ObjectDictionary& dictionary() { return od_; }
  /// 0x1010 / 0x1011: the drive's defaults and, with a store directory, its file.
  canopen::ParameterStore& parameter_store() { return *store_; }
  Cia402Device& device();
  const Cia402Device& device() const;
  /// A fault of the drive's own (an encoder fault, an overcurrent...) now:
  /// Cia402Device::raise_fault at the executor's time, and the drive's timer
  /// re-armed (ServiceDriver::poke), so an event-driven drive asleep at rest
  /// sends its Fault statusword and EMCY at once. Tests inject faults here;
  /// calling the device directly leaves its frames until its next wake-up.
  void raise_fault(std::uint16_t error_code, canopen::ErrorRegister register_bits);
  canopen::Bus& bus() { return *bus_; }
  canopen::ServiceDriver& driver();
  const TimeScale& time_scale() const { return time_; }

  // ---- truth (tests, accuracy study) --------------------------------------
  Axis& axis() { return axis_; }
  const Axis& axis() const { return axis_; }
  /// The axis's true state, advanced to nothing: as of the last control cycle.
  AxisTruth truth() const { return axis_.truth(); }

 private:
  class DeviceService;
  class FrameArrival;
  void complete_reset(canopen::ResetKind kind);
  void log_start_up() const;

  DriveSetup setup_;
  EmulatedDriveOptions options_;
  std::shared_ptr<spdlog::logger> logger_;
  canopen::Executor& executor_;
  std::unique_ptr<canopen::Bus> bus_;
  TimeScale time_;
  Axis axis_;
  canopen::ObjectDictionary od_;
  std::unique_ptr<canopen::ParameterStore> store_;
  std::unique_ptr<canopen::LocalNode> node_;
  std::unique_ptr<Cia402Device> device_;
  std::unique_ptr<DeviceService> device_service_;
  std::unique_ptr<FrameArrival> frame_arrival_;
  std::unique_ptr<canopen::ServiceDriver> driver_;
  bool powered_ = false;
};

/// The drives of several nodes on one executor.
///
/// Unconfigured start (CiA 305, `ds402-drive-emulator --unconfigured`): each
/// drive powers on without a node-ID (0xFF): silent but for its LSS slave,
/// which answers with the LSS address of the axis it is (0x1018 as the
/// configuration gives it: vendor-ID, product code, revision, serial number,
/// the serial the axis's node-ID unless set). When an LSS master has given it
/// a node-ID and switches it back to waiting, the slave resets communication
/// (CiA 305): the drive of that axis is built then with the node-ID it was
/// given, powers on and sends its boot-up; drive(node) finds it from then on.
/// Its LSS slave stays and answers the inquiries; a second node-ID for a
/// drive that has one is not taken (it is logged): the drive and its state
/// would have to be rebuilt.
class EmulatedRobot {
 public:
  /// Makes the bus endpoint of one node's drive (e.g. open_bus(uri), or
  /// SimBus::attach()).
  using BusFactory = std::function<std::unique_ptr<canopen::Bus>(std::uint8_t node)>;

  /// One drive per node of `nodes` (each 1..127, no duplicates): the setup
  /// of that node from `robot`, or default_drive_setup(node) for a node the
  /// file does not list. Throws std::invalid_argument for a bad node list,
  /// and whatever `make_bus` throws.
  EmulatedRobot(const RobotSetup& robot, const std::vector<std::uint8_t>& nodes, canopen::Executor& executor,
                const BusFactory& make_bus, std::shared_ptr<spdlog::logger> logger,
                EmulatedDriveOptions options = {});
  /// The same drives started unconfigured (see above): the LSS slaves are
  /// listening once the constructor returns; power_on() is not needed.
  struct Unconfigured {};
  EmulatedRobot(Unconfigured, const RobotSetup& robot, const std::vector<std::uint8_t>& nodes,
                canopen::Executor& executor, const BusFactory& make_bus, std::shared_ptr<spdlog::logger> logger,
                EmulatedDriveOptions options = {});
  ~EmulatedRobot();

  /// Powers every drive on, in node order.
  void power_on();
  /// The drives still waiting for a node-ID (unconfigured start).
  std::size_t unconfigured_count() const;
  /// Every bus endpoint: the drives' and the LSS slaves' (for link checks).
  std::vector<const canopen::Bus*> buses() const;

  /// Throws std::out_of_range for a node not emulated.
  EmulatedDrive& drive(std::uint8_t node);
  EmulatedDrive* find(std::uint8_t node);
  const std::vector<std::unique_ptr<EmulatedDrive>>& drives() const { return drives_; }

 private:
  class LssPort;
  void configured(LssPort& port, std::uint8_t node_id);

  canopen::Executor* executor_ = nullptr;
  BusFactory make_bus_;
  std::shared_ptr<spdlog::logger> logger_;
  EmulatedDriveOptions options_;
  std::vector<std::unique_ptr<EmulatedDrive>> drives_;
  std::vector<std::unique_ptr<LssPort>> lss_ports_;
};

/// Parses a node set: "1-5", "1,3,5-7", "12". Sorted, without duplicates.
/// Throws std::invalid_argument saying which part is wrong (each node-ID
/// 1..127, ranges ascending).
std::vector<std::uint8_t> parse_node_set(std::string_view text);

}  // namespace emulator
