#include "emulator/emulated_robot.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <stdexcept>
#include <string>

#include <fmt/format.h>
#include <spdlog/logger.h>

#include "canopen/lss.hpp"
#include "canopen/lss_slave.hpp"
#include "canopen/od_communication.hpp"
#include "canopen/parameter_store.hpp"

namespace emulator {

namespace {

using canopen::Duration;
using canopen::TimePoint;

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

std::shared_ptr<spdlog::logger> drive_logger(const std::shared_ptr<spdlog::logger>& parent, std::uint8_t node) {
  const std::string name = fmt::format("node{}", node);
  if (!parent) return std::make_shared<spdlog::logger>(name);  // no sinks: logs nowhere
  auto logger = std::make_shared<spdlog::logger>(name, parent->sinks().begin(), parent->sinks().end());
  logger->set_level(parent->level());
  logger->flush_on(parent->flush_level());
  return logger;
}

AxisConfig prepared_axis(const DriveSetup& setup, const EmulatedDriveOptions& options) {
  AxisConfig c = setup.axis;
  c.seed = drive_seed(options.seed, setup.settings.node);
  c.record_truth_edges = c.record_truth_edges || options.record_truth_edges;
  return c;
}

std::string parameter_file(const EmulatedDriveOptions& options, std::uint8_t node) {
  if (options.store_directory.empty()) return {};
  return (std::filesystem::path(options.store_directory) / canopen::parameter_file_name(node)).string();
}

std::string describe_switch(const SwitchConfig& s) {
  return fmt::format("{} (hysteresis {:.0f} um, repeatability {:.0f} um{}{})", to_string(s.type),
                     s.characteristics.hysteresis_m * 1e6, s.characteristics.repeatability_m * 1e6,
                     s.normally_closed ? ", normally closed" : "", s.input_inverted ? ", input inverted" : "");
}

}  // namespace

// ---- TimeScale ------------------------------------------------------------------

TimeScale::TimeScale(TimePoint origin, double scale) : origin_(origin), scale_(scale) {
  if (!std::isfinite(scale) || scale < 0.001 || scale > 1000.0) {
    throw std::invalid_argument(
        fmt::format("time scale {} is out of range: give a factor from 0.001 to 1000 (1 = real time)", scale));
  }
}

TimePoint TimeScale::physics_of(TimePoint t) const {
  if (scale_ == 1.0) return t;
  const double elapsed = static_cast<double>((t - origin_).count());
  return origin_ + Duration(static_cast<Duration::rep>(std::floor(elapsed * scale_)));
}

TimePoint TimeScale::executor_time_of(TimePoint physics) const {
  if (scale_ == 1.0) return physics;
  const double elapsed = static_cast<double>((physics - origin_).count());
  TimePoint t = origin_ + Duration(static_cast<Duration::rep>(std::ceil(elapsed / scale_)));
  // Rounding in both directions: step to the first t that reaches `physics`.
  while (physics_of(t) < physics) t += Duration(1);
  while (t > origin_ && physics_of(t - Duration(1)) >= physics) t -= Duration(1);
  return t;
}

std::uint64_t drive_seed(std::uint64_t seed, std::uint8_t node) {
  // splitmix64 of the pair: well-spread streams for neighbouring node-IDs.
  std::uint64_t z = seed + 0x9E37'79B9'7F4A'7C15ULL * (std::uint64_t{node} + 1);
  z = (z ^ (z >> 30)) * 0xBF58'476D'1CE4'E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D0'49BB'1331'11EBULL;
  return z ^ (z >> 31);
}

// ---- the device on physics time ----------------------------------------------

// The Cia402Device as the ServiceDriver sees it: its deadlines translated from
// physics to executor time (and spaced by min_wake_interval), and its state
// changes logged once per wake-up.
class EmulatedDrive::DeviceService final : public canopen::Service {
 public:
  explicit DeviceService(EmulatedDrive& drive) : drive_(drive) {}

  void on_frame(const canopen::Frame&, TimePoint, canopen::FrameSink&) override {}

  void on_time(TimePoint now, canopen::FrameSink& out) override {
    last_wake_ = now;
    drive_.device_->on_time(drive_.time_.physics_of(now), out);
    observe();
  }

  // The drive's CAN link (a controller's bus-off, the ipc: hub gone) is the
  // third event of 0x6007, acted on when it leaves Up; the executor reports
  // the change at once, asleep or not (Executor::watch's `on_link`).
  void on_link_change(canopen::LinkState state, TimePoint now, canopen::FrameSink&) override {
    const bool up = state == canopen::LinkState::Up;
    if (link_up_ && !up) {
      drive_.logger_->warn("the bus went away ({}: {})", canopen::to_string(state),
                           drive_.bus_->error().message());
      drive_.device_->abort_connection(Cia402Device::ConnectionLoss::Bus, drive_.time_.physics_of(now));
      observe();
    } else if (!link_up_ && up) {
      drive_.logger_->info("the bus is back");
    }
    link_up_ = up;
  }

  std::optional<TimePoint> next_deadline() const override {
    const auto physics = drive_.device_->next_deadline();
    if (!physics) return std::nullopt;
    TimePoint t = drive_.time_.executor_time_of(*physics);
    const Duration interval = drive_.options_.min_wake_interval;
    if (interval > Duration::zero() && last_wake_) t = std::max(t, *last_wake_ + interval);
    return t;
  }

 private:
  void observe() {
    const Cia402Device& device = *drive_.device_;
    auto& log = *drive_.logger_;
    if (device.state() != state_) {
      log.info("CiA 402 state {} -> {} (statusword 0x{:04X})", cia402::to_string(state_),
               cia402::to_string(device.state()), device.statusword());
      state_ = device.state();
    }
    const HomingEngine& homing = device.firmware().homing();
    if (homing.state() != homing_) {
      const auto position = device.firmware().position_actual();
      switch (homing.state()) {
        case HomingState::Completed:
          log.info("homing completed: position actual value {} (0x6064), statusword 0x{:04X}", position,
                   device.statusword());
          break;
        case HomingState::Error:
          log.warn("homing ended with error 0x{:04X} ({}) at position {}", static_cast<unsigned>(homing.error()),
                   to_string(homing.error()), position);
          break;
        default:
          log.info("homing {} -> {} at position {}", to_string(homing_), to_string(homing.state()), position);
          break;
      }
      homing_ = homing.state();
    }
  }

  EmulatedDrive& drive_;
  bool link_up_ = true;
  std::optional<TimePoint> last_wake_;
  cia402::DriveState state_ = cia402::DriveState::NotReadyToSwitchOn;
  HomingState homing_ = HomingState::Idle;
};

// Added to the driver before the node: a frame reaches the device before the
// node acts on it (Cia402Device::before_frame).
class EmulatedDrive::FrameArrival final : public canopen::Service {
 public:
  explicit FrameArrival(EmulatedDrive& drive) : drive_(drive) {}

  void on_frame(const canopen::Frame& frame, TimePoint now, canopen::FrameSink& out) override {
    Cia402Device& device = *drive_.device_;
    // With a wake bound the cycles due run at the next wake-up, as before
    // (and the device does not sleep).
    if (drive_.options_.min_wake_interval > Duration::zero()) return;
    // A sleeping drive stays asleep for an SDO upload: it writes nothing a
    // cycle reads, and what it reads is current (a cycle at rest would
    // publish the same values; read hooks compute theirs).
    if (device.asleep() && sdo_upload(frame)) return;
    device.before_frame(drive_.time_.physics_of(now), out);
  }
  void on_time(TimePoint, canopen::FrameSink&) override {}
  std::optional<TimePoint> next_deadline() const override { return std::nullopt; }

 private:
  // A request to this node's SDO server (CiA 301 §7.2.4.3) whose client
  // command specifier is 2 (initiate upload), 3 (upload segment), 4 (abort)
  // or 5 (block upload): the server only reads.
  bool sdo_upload(const canopen::Frame& frame) const {
    const std::uint32_t cob = drive_.node_->sdo_server().request_cob_id();
    if (frame.is_extended() || frame.is_remote() || frame.len == 0 || frame.id != (cob & canopen::kStandardIdMask)) {
      return false;
    }
    const unsigned ccs = frame.data[0] >> 5U;
    return ccs == 2 || ccs == 3 || ccs == 4 || ccs == 5;
  }

  EmulatedDrive& drive_;
};

// ---- EmulatedDrive ---------------------------------------------------------------

EmulatedDrive::EmulatedDrive(DriveSetup setup, canopen::Executor& executor, std::unique_ptr<canopen::Bus> bus,
                             std::shared_ptr<spdlog::logger> logger, EmulatedDriveOptions options)
    : setup_(std::move(setup)),
      options_(options),
      logger_(drive_logger(logger, setup_.settings.node)),
      executor_(executor),
      bus_(std::move(bus)),
      time_(executor.now(), options.time_scale),
      axis_(prepared_axis(setup_, options_), time_.physics_of(executor.now()), logger_) {
  if (!bus_) throw std::invalid_argument(fmt::format("node {}: no bus endpoint", setup_.settings.node));
  const std::uint8_t node = setup_.settings.node;
  setup_.device.node_id = node;
  setup_.device.truth_objects = setup_.device.truth_objects && options_.truth_objects;
  // With a wake bound the cycles are batched at wake-ups anyway, and the
  // bound's grid follows every wake-up: sleeping would move it. Event-driven
  // cycles are for the exact mode (no bound).
  setup_.device.event_driven = options_.event_driven && options_.min_wake_interval == Duration::zero();

  store_ = std::make_unique<canopen::ParameterStore>(od_, parameter_file(options_, node), logger_);
  canopen::od::CommunicationConfig communication = communication_config(setup_.device);
  communication.life_guarding_objects = true;  // a master may guard instead of consuming heartbeat
  store_->attach(communication);
  canopen::od::add_communication_objects(od_, communication);
  node_ = std::make_unique<canopen::LocalNode>(od_, node, logger_);
  // After the node: the device needs its EMCY producer; the node's PDO
  // engines follow the mapping the device writes.
  device_ = std::make_unique<Cia402Device>(
      od_, axis_, setup_.device, &node_->emcy(), [this] { return time_.physics_of(executor_.now()); }, logger_);
  store_->take_defaults();  // the device's factory settings: what 0x1011 "load" gives back
  store_->report_through(*node_);

  // The controller's acceptance filters: the endpoint (the kernel for
  // SocketCAN) drops what the node would ignore, so the other nodes' PDOs
  // neither wake this drive nor cost it a receive.
  const auto apply_filters = [this] {
    if (const std::error_code ec = bus_->set_filters(node_->acceptance_filters())) {
      logger_->warn("{}: acceptance filters not set ({}); the drive takes every frame", bus_->interface_name(),
                    ec.message());
      (void)bus_->set_filters({});
    }
  };
  apply_filters();
  node_->on_acceptance_change(apply_filters);
  node_->on_reset([this](canopen::ResetKind kind) { complete_reset(kind); });
  node_->on_sync([this](const canopen::SyncEvent& sync) { device_->on_sync(time_.physics_of(sync.time)); });
  // The end of the connection to the master (CiA 402 0x6007): a heartbeat
  // consumer time-out (the master configures 0x1016 with its own heartbeat)
  // or a life-guarding event, after the node's own CiA 301 reaction (EMCY
  // 0x8130, 0x1029).
  node_->on_heartbeat_event([this](const canopen::HeartbeatEvent& e) {
    if (e.kind == canopen::HeartbeatEventKind::Timeout)
      device_->abort_connection(Cia402Device::ConnectionLoss::Heartbeat, time_.physics_of(e.time));
  });
  node_->on_life_guarding_event([this](const canopen::LifeGuardingEvent& e) {
    if (e.kind == canopen::LifeGuardingEventKind::Timeout)
      device_->abort_connection(Cia402Device::ConnectionLoss::LifeGuarding, time_.physics_of(e.time));
  });

  device_service_ = std::make_unique<DeviceService>(*this);
  frame_arrival_ = std::make_unique<FrameArrival>(*this);
  driver_ = std::make_unique<canopen::ServiceDriver>(executor_, *bus_, logger_);
  driver_->add(*frame_arrival_);
  driver_->add(*node_);
  driver_->add(*device_service_);
  log_start_up();
}

EmulatedDrive::~EmulatedDrive() {
  driver_.reset();  // stops the callbacks before the engines go
}

canopen::LocalNode& EmulatedDrive::node() { return *node_; }
Cia402Device& EmulatedDrive::device() { return *device_; }
const Cia402Device& EmulatedDrive::device() const { return *device_; }
canopen::ServiceDriver& EmulatedDrive::driver() { return *driver_; }

void EmulatedDrive::raise_fault(std::uint16_t error_code, canopen::ErrorRegister register_bits) {
  device_->raise_fault(error_code, register_bits, time_.physics_of(executor_.now()));
  driver_->poke();
}

void EmulatedDrive::power_on() {
  if (powered_) return;
  powered_ = true;
  node_->start(executor_.now(), driver_->sink());
  driver_->poke();
}

void EmulatedDrive::complete_reset(canopen::ResetKind kind) {
  // The node has put the reset's area back to the entry defaults; the store
  // puts the drive's defaults and its file over them, before the application
  // restarts on those values (0x6060, ...).
  (void)store_->load(kind);
  if (kind == canopen::ResetKind::Node) device_->reset_application(time_.physics_of(node_->current_time()));
}

void EmulatedDrive::log_start_up() const {
  const DriveSetup& s = setup_;
  const AxisConfig& a = axis_.config();
  const HomeSwitchConfig& h = a.home;
  std::string home = "none";
  if (h.present) {
    home = h.geometry == HomeSwitchGeometry::Cam
               ? fmt::format("cam [{:.3f}, {:.3f}] deg", h.lower_rad * kDegPerRad, h.upper_rad * kDegPerRad)
               : fmt::format("{} edge at {:.3f} deg", to_string(h.geometry), h.edge_rad * kDegPerRad);
    home += ", " + describe_switch(h.sw) + ", input " + std::string(to_string(a.home_input));
  }
  const auto limit = [](const LimitSwitchConfig& l) {
    return l.present ? fmt::format("{:.2f} deg", l.position_rad * kDegPerRad) : std::string("none");
  };
  logger_->info("node {} \"{}\": {}-line encoder x4 ({} counts/rev{}), gear {:g}, index every {:.2f} deg at the "
                "output; travel [{:g}, {:g}] deg, limit switches {} / {}; home switch {}; power-on at {:.2f} deg; "
                "homing method {} (0x6098 default); physics x{:g}",
                s.settings.node, s.settings.name, a.encoder.lines_per_revolution, a.encoder.counts_per_revolution(),
                a.encoder.index_present ? ", index" : ", no index", a.gear_ratio, 360.0 / a.gear_ratio,
                s.settings.travel_min_deg, s.settings.travel_max_deg, limit(a.negative_limit),
                limit(a.positive_limit), home, a.initial_position_rad * kDegPerRad, s.settings.homing.method,
                time_.scale());
  if (store_->has_file()) {
    logger_->info("stored parameters: {} (written by \"save\" to 0x1010, dropped by \"load\" to 0x1011)",
                  store_->file_path());
  }
  const auto expected = geometry_of_method(s.settings.homing.method);
  if (expected && (!h.present || h.geometry != *expected)) {
    logger_->warn("homing method {} expects a {} home switch, but this axis has {}: homing will end in an error",
                  s.settings.homing.method, to_string(*expected),
                  h.present ? fmt::format("a {} one", to_string(h.geometry)) : std::string("none"));
  }
}

// ---- EmulatedRobot ----------------------------------------------------------------

namespace {

void check_node_list(const std::vector<std::uint8_t>& nodes) {
  std::vector<std::uint8_t> seen;
  for (const std::uint8_t node : nodes) {
    if (node < 1 || node > 127) throw std::invalid_argument(fmt::format("node-ID {} is not in 1..127", node));
    if (std::find(seen.begin(), seen.end(), node) != seen.end()) {
      throw std::invalid_argument(fmt::format("node-ID {} is listed twice", node));
    }
    seen.push_back(node);
  }
}

DriveSetup setup_of(const RobotSetup& robot, std::uint8_t node, const std::shared_ptr<spdlog::logger>& logger) {
  const DriveSetup* listed = robot.drive_for(node);
  if (listed == nullptr && logger) {
    logger->info("node {} is not in {}: it gets the default axis", node, robot.settings.source);
  }
  return listed != nullptr ? *listed : default_drive_setup(node);
}

}  // namespace

// One axis's drive before it has a node-ID: an LSS slave (CiA 305) on a bus
// endpoint of its own, with the LSS address of the drive's 0x1018. It takes
// only LSS requests (COB-ID 0x7E5).
class EmulatedRobot::LssPort {
 public:
  LssPort(EmulatedRobot& robot, DriveSetup setup, canopen::Executor& executor, std::unique_ptr<canopen::Bus> bus,
          const std::shared_ptr<spdlog::logger>& logger)
      : robot_(robot),
        setup_(std::move(setup)),
        bus_(std::move(bus)),
        slave_(canopen::LssAddress{setup_.device.identity.vendor_id, setup_.device.identity.product_code,
                                   setup_.device.identity.revision_number, setup_.device.identity.serial_number},
               canopen::kLssUnconfiguredNodeId, logger),
        driver_(executor, *bus_, logger) {
    canopen::Filter lss;
    lss.id = canopen::kCobIdLssMasterToSlave;
    lss.mask = canopen::kStandardIdMask;
    lss.match_extended = true;
    (void)bus_->set_filters(std::span<const canopen::Filter>(&lss, 1));
    // The request comes inside the slave's frame handler: the drive is built
    // after it returns (a new ServiceDriver on the executor, the boot-up).
    slave_.on_reset_request([this, &executor](canopen::TimePoint) {
      const std::uint8_t node = slave_.pending_node_id();
      executor.post([this, node] { robot_.configured(*this, node); });
    });
    slave_.on_node_id_configured([this, logger](std::uint8_t node) {
      if (configured_ && logger) {
        logger->warn("LSS: serial number {} got node-ID {} while it runs as a configured drive: not taken, it "
                     "keeps its node-ID (this emulator re-addresses a drive only before its first node-ID)",
                     setup_.device.identity.serial_number, node);
      }
    });
    driver_.add(slave_);
  }

  const DriveSetup& setup() const { return setup_; }
  const canopen::Bus& bus() const { return *bus_; }
  bool configured() const { return configured_; }
  void set_configured() {
    configured_ = true;
    slave_.reset_communication();  // the pending node-ID is the active one now
  }

 private:
  EmulatedRobot& robot_;
  DriveSetup setup_;
  std::unique_ptr<canopen::Bus> bus_;
  canopen::LssSlave slave_;
  canopen::ServiceDriver driver_;
  bool configured_ = false;
};

EmulatedRobot::EmulatedRobot(const RobotSetup& robot, const std::vector<std::uint8_t>& nodes,
                             canopen::Executor& executor, const BusFactory& make_bus,
                             std::shared_ptr<spdlog::logger> logger, EmulatedDriveOptions options) {
  check_node_list(nodes);
  for (const std::uint8_t node : nodes) {
    drives_.push_back(
        std::make_unique<EmulatedDrive>(setup_of(robot, node, logger), executor, make_bus(node), logger, options));
  }
}

EmulatedRobot::EmulatedRobot(Unconfigured, const RobotSetup& robot, const std::vector<std::uint8_t>& nodes,
                             canopen::Executor& executor, const BusFactory& make_bus,
                             std::shared_ptr<spdlog::logger> logger, EmulatedDriveOptions options)
    : executor_(&executor), make_bus_(make_bus), logger_(logger), options_(std::move(options)) {
  check_node_list(nodes);
  std::vector<std::uint32_t> serials;
  for (const std::uint8_t node : nodes) {
    DriveSetup setup = setup_of(robot, node, logger);
    const canopen::od::Identity& id = setup.device.identity;
    if (std::find(serials.begin(), serials.end(), id.serial_number) != serials.end()) {
      throw std::invalid_argument(fmt::format("two axes have the serial number {}: LSS could not tell them apart; "
                                              "give each its own serial_number",
                                              id.serial_number));
    }
    serials.push_back(id.serial_number);
    if (logger) {
      logger->info("axis {} (node-ID {} in {}) waits unconfigured: LSS address vendor 0x{:08X} product 0x{:08X} "
                   "revision 0x{:08X} serial 0x{:08X}",
                   setup.settings.name, node, robot.settings.source, id.vendor_id, id.product_code,
                   id.revision_number, id.serial_number);
    }
    lss_ports_.push_back(std::make_unique<LssPort>(*this, std::move(setup), executor, make_bus(node), logger));
  }
}

void EmulatedRobot::configured(LssPort& port, std::uint8_t node_id) {
  if (port.configured() || node_id < 1 || node_id > 127) return;
  if (find(node_id) != nullptr) {
    if (logger_) {
      logger_->warn("LSS: node-ID {} given to serial number {} is taken by another drive here; it stays silent",
                    node_id, port.setup().device.identity.serial_number);
    }
    return;
  }
  DriveSetup setup = port.setup();
  if (logger_ && node_id != setup.settings.node) {
    logger_->info("LSS: axis {} gets node-ID {} (the configuration lists it as {})", setup.settings.name, node_id,
                  setup.settings.node);
  }
  setup.settings.node = node_id;
  setup.device.node_id = node_id;
  port.set_configured();
  auto drive = std::make_unique<EmulatedDrive>(std::move(setup), *executor_, make_bus_(node_id), logger_, options_);
  drive->power_on();
  drives_.push_back(std::move(drive));
}

std::size_t EmulatedRobot::unconfigured_count() const {
  return static_cast<std::size_t>(
      std::count_if(lss_ports_.begin(), lss_ports_.end(), [](const auto& p) { return !p->configured(); }));
}

std::vector<const canopen::Bus*> EmulatedRobot::buses() const {
  std::vector<const canopen::Bus*> out;
  for (const auto& d : drives_) out.push_back(&d->bus());
  for (const auto& p : lss_ports_) out.push_back(&p->bus());
  return out;
}

EmulatedRobot::~EmulatedRobot() = default;

void EmulatedRobot::power_on() {
  std::vector<EmulatedDrive*> order;
  for (auto& d : drives_) order.push_back(d.get());
  std::sort(order.begin(), order.end(), [](auto* a, auto* b) { return a->node_id() < b->node_id(); });
  for (auto* d : order) d->power_on();
}

EmulatedDrive* EmulatedRobot::find(std::uint8_t node) {
  for (auto& d : drives_) {
    if (d->node_id() == node) return d.get();
  }
  return nullptr;
}

EmulatedDrive& EmulatedRobot::drive(std::uint8_t node) {
  if (auto* d = find(node)) return *d;
  throw std::out_of_range(fmt::format("node {} is not emulated", node));
}

// ---- node sets ----------------------------------------------------------------------

std::vector<std::uint8_t> parse_node_set(std::string_view text) {
  const auto fail = [&](std::string_view part, std::string_view why) -> std::invalid_argument {
    return std::invalid_argument(
        fmt::format("node set \"{}\": \"{}\" {}; write node-IDs 1..127 and ranges, e.g. 1-5 or 1,3,5-7", text, part,
                    why));
  };
  const auto trim = [](std::string_view s) {
    while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
    while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
    return s;
  };
  const auto number = [&](std::string_view part, std::string_view digits) {
    digits = trim(digits);
    int value = 0;
    const auto* end = digits.data() + digits.size();
    const auto [p, ec] = std::from_chars(digits.data(), end, value);
    if (digits.empty() || ec != std::errc{} || p != end) throw fail(part, "is not a number");
    if (value < 1 || value > 127) throw fail(digits, "is not a node-ID");
    return static_cast<std::uint8_t>(value);
  };

  std::vector<std::uint8_t> nodes;
  if (trim(text).empty()) throw fail(text, "names no node");
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string_view part = trim(text.substr(start, comma - start));
    if (part.empty()) throw fail(part, "is empty");
    if (const auto dash = part.find('-'); dash != std::string_view::npos) {
      const std::uint8_t first = number(part, part.substr(0, dash));
      const std::uint8_t last = number(part, part.substr(dash + 1));
      if (first > last) throw fail(part, "is a descending range");
      for (int n = first; n <= last; ++n) nodes.push_back(static_cast<std::uint8_t>(n));
    } else {
      nodes.push_back(number(part, part));
    }
    start = comma + 1;
  }
  std::sort(nodes.begin(), nodes.end());
  nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
  return nodes;
}

}  // namespace emulator
