// LocalNode: a CiA 301 slave as one passive engine. First driven frame by
// frame on virtual time (byte-exact EMCY, NMT gating, SYNC order, parameter
// wiring), then on a sim: bus against a small master (SDO client, NMT master).

#include <catch2/catch.hpp>
#include <algorithm>
#include <chrono>
#include <optional>
#include <vector>

#include "canopen/local_node.hpp"
#include "canopen/nmt_master.hpp"
#include "canopen/od_communication.hpp"
#include "canopen/sdo_client.hpp"
#include "canopen/service_driver.hpp"
#include "canopen/sim_bus.hpp"
#include "canopen/sim_executor.hpp"
#include "support/test_sink.hpp"
#include "support/virtual_time.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

constexpr std::uint8_t kNode = 5;
constexpr std::uint32_t kDeviceType = 0x0002'0192;  // CiA 402 servo drive
constexpr TimePoint t0{};

using test_support::at;
std::int64_t us(Duration d) {
  return std::chrono::duration_cast<std::chrono::microseconds>(d).count();
}

/// The slave's OD: communication objects for node 5, and three application values.
void fill(ObjectDictionary& od) {
  od::CommunicationConfig c;
  c.node_id = kNode;
  c.device_type = kDeviceType;
  od::add_communication_objects(od, c);
  od.add_var(0x2000, {.name = "setpoint", .type = DataType::Unsigned16, .pdo_mappable = true});
  od.add_var(0x2001, {.name = "actual",
                      .type = DataType::Unsigned16,
                      .access = Access::ReadOnly,
                      .pdo_mappable = true});
  od.add_var(0x2002, {.name = "parameter", .type = DataType::Unsigned32, .default_value = 7u});
}

/// The application's default mapping, applied on every reset node (start()
/// included): RPDO1 <- 0x2000, TPDO1 -> 0x2001, both event-driven.
void default_mapping(ObjectDictionary& od) {
  od.set(0x1600, 1, pdo_mapping(0x2000, 0, 16));
  od.set(0x1600, 0, std::uint8_t{1});
  od.set(0x1A00, 1, pdo_mapping(0x2001, 0, 16));
  od.set(0x1A00, 0, std::uint8_t{1});
}

template <ScalarValue T>
SdoAbort sdo_write(ObjectDictionary& od, std::uint16_t index, std::uint8_t sub, T value) {
  std::array<std::uint8_t, 8> b{};
  encode(value, b.data());
  Entry* e = nullptr;
  if (const SdoAbort a = od.lookup(index, sub, e); a != SdoAbort::None)
    return a;
  return od.write(*e, std::span<const std::uint8_t>(b.data(), encoded_size<T>()), Via::Sdo);
}

/// A node driven by hand: frames in, frames out into `out`.
struct Bench {
  ObjectDictionary od;
  std::optional<LocalNode> node;
  FrameQueue out;
  std::vector<ResetKind> resets;

  explicit Bench(bool map = true) {
    fill(od);
    node.emplace(od, kNode, test_support::null_logger());
    node->on_reset([this, map](ResetKind kind) {
      resets.push_back(kind);
      if (map)
        default_mapping(od);
    });
  }
  void frame(const Frame& f, TimePoint t) { node->on_frame(f, t, out); }
  void nmt(NmtCommand c, TimePoint t) { frame(make_nmt_command_frame(c, kNode), t); }
  /// on_time at each deadline up to `end`, then at `end`.
  void run_until(TimePoint end) {
    while (auto d = node->next_deadline()) {
      if (*d > end)
        break;
      node->on_time(*d, out);
    }
    node->on_time(end, out);
  }
  std::vector<Frame> take() { return std::exchange(out.frames, {}); }
};

}  // namespace

TEST_CASE("LocalNode boots into pre-operational with a boot-up and ignores frames before",
          "[node]") {
  Bench b;
  b.nmt(NmtCommand::Start, t0);
  CHECK(b.node->nmt_state() == NmtState::Initialising);
  CHECK(b.out.frames.empty());
  b.node->start(at(1ms), b.out);
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x705, {0x00})});
  CHECK(b.node->nmt_state() == NmtState::PreOperational);
  CHECK(b.resets == std::vector<ResetKind>{ResetKind::Node});
  CHECK(b.node->rpdo_count() == 4);
  CHECK(b.node->tpdo_count() == 4);
  CHECK(b.node->current_time() == at(1ms));
}

TEST_CASE("LocalNode: RPDO length errors raise EMCY 0x8210 / 0x8220, byte-exact, and clear",
          "[node][pdo]") {
  Bench b;
  b.node->start(t0, b.out);
  b.nmt(NmtCommand::Start, at(1ms));
  b.run_until(at(1ms));
  (void)b.take();  // boot-up, and TPDO1's initial value

  b.frame(Frame::make(0x205, {0x11}), at(2ms));  // 1 byte, 2 mapped: not processed
  CHECK(b.od.get<std::uint16_t>(0x2000, 0) == 0);
  // code 0x8210 LE, error register 0x11 (generic, communication), RPDO 1, received 1, mapped 2
  CHECK(b.take() ==
        std::vector<Frame>{Frame::make(0x085, {0x10, 0x82, 0x11, 0x01, 0x01, 0x02, 0x00, 0x00})});
  CHECK(b.od.get<std::uint8_t>(0x1001, 0) == 0x11);

  b.frame(Frame::make(0x205, {0x22, 0x11}), at(3ms));  // correct: the error resets
  CHECK(b.od.get<std::uint16_t>(0x2000, 0) == 0x1122);
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x085, {0, 0, 0, 0, 0, 0, 0, 0})});

  b.frame(Frame::make(0x205, {0x44, 0x33, 0x99}), at(4ms));  // 3 bytes: processed, 0x8220
  CHECK(b.od.get<std::uint16_t>(0x2000, 0) == 0x3344);
  CHECK(b.take() ==
        std::vector<Frame>{Frame::make(0x085, {0x20, 0x82, 0x11, 0x01, 0x03, 0x02, 0x00, 0x00})});

  // 0x1003 holds the history, newest first.
  CHECK(b.od.get<std::uint8_t>(0x1003, 0) == 2);
  CHECK(b.od.get<std::uint32_t>(0x1003, 1) == 0x8220);
  CHECK(b.od.get<std::uint32_t>(0x1003, 2) == 0x8210);
  CHECK(sdo_write(b.od, 0x1003, 0, std::uint8_t{1}) == SdoAbort::InvalidValue);
  CHECK(sdo_write(b.od, 0x1003, 0, std::uint8_t{0}) == SdoAbort::None);
  CHECK(b.node->emcy().history_count() == 0);
  CHECK(b.od.get<std::uint32_t>(0x1003, 1) == 0);
}

TEST_CASE("LocalNode: PDOs run in operational only - stopped runs NMT and heartbeat only",
          "[node][pdo][nmt]") {
  Bench b;
  b.node->start(t0, b.out);
  REQUIRE(sdo_write(b.od, 0x1017, 0, std::uint16_t{10}) ==
          SdoAbort::None);  // first heartbeat at 10 ms
  (void)b.take();
  const Frame sdo_read_1000 = Frame::make(0x605, {0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0});

  // Pre-operational: SDO yes, PDO no.
  b.frame(Frame::make(0x205, {0x01, 0x00}), at(1ms));
  b.od.set(0x2001, 0, std::uint16_t{0xAAAA});
  CHECK_FALSE(b.node->request_tpdo(1));
  b.frame(sdo_read_1000, at(2ms));
  CHECK(b.od.get<std::uint16_t>(0x2000, 0) == 0);
  CHECK(b.take() ==
        std::vector<Frame>{Frame::make(0x585, {0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00})});

  // Operational: the RPDO is written, TPDO1 sends its value at once and on change.
  b.nmt(NmtCommand::Start, at(3ms));
  CHECK(b.node->nmt_state() == NmtState::Operational);
  b.run_until(at(3ms));
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x185, {0xAA, 0xAA})});
  b.frame(Frame::make(0x205, {0x01, 0x00}), at(4ms));
  CHECK(b.od.get<std::uint16_t>(0x2000, 0) == 1);
  b.od.set(0x2001, 0, std::uint16_t{0x0102});
  CHECK(b.node->next_deadline() == at(4ms));
  b.run_until(at(4ms));
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x185, {0x02, 0x01})});

  // Stopped: no SDO, no PDO; the heartbeat says 0x04.
  b.nmt(NmtCommand::Stop, at(5ms));
  b.frame(sdo_read_1000, at(6ms));
  b.frame(Frame::make(0x205, {0x02, 0x00}), at(6ms));
  b.od.set(0x2001, 0, std::uint16_t{0x0304});
  b.run_until(at(10ms));
  CHECK(b.od.get<std::uint16_t>(0x2000, 0) == 1);
  CHECK(b.take() ==
        std::vector<Frame>{Frame::make(0x705, {0x04})});  // due at 10 ms (period from boot-up)
}

TEST_CASE("LocalNode: at a SYNC, RPDOs are written, then on_sync runs, then TPDOs are sampled",
          "[node][pdo]") {
  Bench b;
  b.node->start(t0, b.out);
  // Both synchronous (type 1); the application doubles the setpoint in on_sync.
  REQUIRE(sdo_write(b.od, 0x1400, 2, std::uint8_t{1}) == SdoAbort::None);
  REQUIRE(sdo_write(b.od, 0x1800, 2, std::uint8_t{1}) == SdoAbort::None);
  std::vector<TimePoint> hook_times;
  b.od.add_write_hook(0x2000, 0, [&](WriteRequest&) {
    hook_times.push_back(b.node->current_time());  // hooks get no time: the node tells it
    return SdoAbort::None;
  });
  b.node->on_sync([&](const SyncEvent& s) {
    CHECK(s.time == at(20ms));
    b.od.set(0x2001, 0, static_cast<std::uint16_t>(2 * b.od.get<std::uint16_t>(0x2000, 0)));
  });
  b.nmt(NmtCommand::Start, at(1ms));
  (void)b.take();
  b.frame(Frame::make(0x205, {0x21, 0x00}), at(10ms));
  CHECK(b.od.get<std::uint16_t>(0x2000, 0) == 0);  // waits for the SYNC
  b.frame(Frame::make(0x080, {}), at(20ms));
  CHECK(hook_times == std::vector<TimePoint>{at(20ms)});
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x185, {0x42, 0x00})});
}

TEST_CASE("LocalNode: a heartbeat consumer timeout sends EMCY 0x8130 and leaves operational",
          "[node][nmt]") {
  Bench b(false);
  b.node->start(t0, b.out);
  REQUIRE(sdo_write(b.od, 0x1016, 1, std::uint32_t{0x0007'0032}) ==
          SdoAbort::None);  // node 7, 50 ms
  CHECK(sdo_write(b.od, 0x1016, 2, std::uint32_t{0x0007'0064}) ==
        SdoAbort::ParameterIncompatibility);
  b.nmt(NmtCommand::Start, at(1ms));
  (void)b.take();
  b.frame(Frame::make(0x707, {0x05}), at(10ms));
  CHECK(b.node->next_deadline() == at(60ms));
  b.run_until(at(60ms) - 1ns);
  CHECK(b.out.frames.empty());
  b.run_until(at(60ms));
  CHECK(b.take() ==
        std::vector<Frame>{Frame::make(0x085, {0x30, 0x81, 0x11, 0x07, 0x00, 0x00, 0x00, 0x00})});
  CHECK(b.node->nmt_state() == NmtState::PreOperational);  // 0x1029 default: communication error
  b.frame(Frame::make(0x707, {0x05}), at(70ms));
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x085, {0, 0, 0, 0, 0, 0, 0, 0})});
}

TEST_CASE("LocalNode: reset node restores every entry, reset communication 0x1000..0x1FFF only",
          "[node][nmt]") {
  Bench b;
  b.node->start(t0, b.out);
  REQUIRE(sdo_write(b.od, 0x2002, 0, std::uint32_t{99}) == SdoAbort::None);
  REQUIRE(sdo_write(b.od, 0x1017, 0, std::uint16_t{100}) == SdoAbort::None);
  REQUIRE(sdo_write(b.od, 0x1014, 0, std::uint32_t{0x8000'0085}) == SdoAbort::None);
  CHECK(b.node->heartbeat_producer().producer_time() == 100);
  CHECK(b.node->emcy().cob_id() == 0x8000'0085);
  (void)b.take();

  b.nmt(NmtCommand::ResetCommunication, at(1ms));
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x705, {0x00})});
  CHECK(b.resets.back() == ResetKind::Communication);
  CHECK(b.od.get<std::uint16_t>(0x1017, 0) == 0);
  CHECK(b.node->heartbeat_producer().producer_time() == 0);
  CHECK(b.node->emcy().cob_id() == 0x85);
  CHECK(b.od.get<std::uint32_t>(0x2002, 0) == 99);
  CHECK(b.node->tpdo(1).length() == 2);  // the application's mapping again

  b.nmt(NmtCommand::ResetNode, at(2ms));
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x705, {0x00})});
  CHECK(b.resets.back() == ResetKind::Node);
  CHECK(b.od.get<std::uint32_t>(0x2002, 0) == 7);
}

TEST_CASE("LocalNode: EMCY raised between calls waits for the next on_time", "[node]") {
  Bench b(false);
  b.node->start(t0, b.out);
  (void)b.take();
  CHECK(b.node->raise_error(
      {.code = EmcyCode::DeviceTemperature, .register_bits = ErrorRegister::Temperature}));
  CHECK(b.out.frames.empty());
  CHECK(b.node->next_deadline() == t0);
  b.run_until(at(1ms));
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x085, {0x00, 0x42, 0x09, 0, 0, 0, 0, 0})});
  CHECK(b.od.get<std::uint8_t>(0x1001, 0) == 0x09);
}

TEST_CASE("LocalNode: RPDO deadline monitoring raises EMCY 0x8250 exactly at the deadline",
          "[node][pdo]") {
  Bench b;
  b.node->start(t0, b.out);
  REQUIRE(sdo_write(b.od, 0x1400, 5, std::uint16_t{25}) == SdoAbort::None);  // 25 ms
  b.nmt(NmtCommand::Start, at(1ms));
  b.run_until(at(1ms));  // TPDO1's initial value
  (void)b.take();
  b.frame(Frame::make(0x205, {0x01, 0x00}), at(10ms));
  CHECK(b.node->next_deadline() == at(35ms));
  b.run_until(at(35ms) - 1ns);
  CHECK(b.out.frames.empty());
  b.run_until(at(35ms));
  CHECK(b.take() ==
        std::vector<Frame>{Frame::make(0x085, {0x50, 0x82, 0x11, 0x01, 0x00, 0x02, 0, 0})});
  b.frame(Frame::make(0x205, {0x02, 0x00}), at(50ms));
  CHECK(b.take() == std::vector<Frame>{Frame::make(0x085, {0, 0, 0, 0, 0, 0, 0, 0})});
}

TEST_CASE("LocalNode: a node producing SYNC (0x1005 bit 30, 0x1006) runs its own synchronous TPDOs",
          "[node][pdo]") {
  ObjectDictionary od;
  fill(od);
  od.add_var(0x1006, {.name = "Communication cycle period", .type = DataType::Unsigned32});
  LocalNode node(od, kNode, test_support::null_logger());
  node.on_reset([&](ResetKind) { default_mapping(od); });
  FrameQueue out;
  node.start(t0, out);
  REQUIRE(sdo_write(od, 0x1800, 2, std::uint8_t{1}) == SdoAbort::None);
  REQUIRE(sdo_write(od, 0x1006, 0, std::uint32_t{10'000}) == SdoAbort::None);  // 10 ms
  REQUIRE(sdo_write(od, 0x1005, 0, std::uint32_t{0x4000'0080}) == SdoAbort::None);
  node.on_frame(make_nmt_command_frame(NmtCommand::Start, kNode), at(1ms), out);
  out.frames.clear();
  od.set(0x2001, 0, std::uint16_t{0x0A0B});
  while (auto d = node.next_deadline()) {
    if (*d > at(25ms))
      break;
    node.on_time(*d, out);
  }
  CHECK(out.frames == std::vector<Frame>{Frame::make(0x080, {}), Frame::make(0x185, {0x0B, 0x0A}),
                                         Frame::make(0x080, {}), Frame::make(0x185, {0x0B, 0x0A})});
}

TEST_CASE("LocalNode: the OD outlives the node - its hooks then do nothing", "[node]") {
  ObjectDictionary od;
  fill(od);
  {
    LocalNode node(od, kNode, test_support::null_logger());
    FrameQueue out;
    node.start(t0, out);
  }
  CHECK(sdo_write(od, 0x1017, 0, std::uint16_t{100}) == SdoAbort::None);
  Entry& e = od.at(0x1001, 0);
  CHECK(od.read(e, Via::Sdo) == SdoAbort::None);
}

// ---- on a bus, against a master ---------------------------------------------------

namespace {

/// Records every frame the master's endpoint receives, with the time.
class Recorder final : public Service {
 public:
  void on_frame(const Frame& frame, TimePoint now, FrameSink&) override {
    frames.emplace_back(frame, now);
  }
  void on_time(TimePoint, FrameSink&) override {}
  std::optional<TimePoint> next_deadline() const override { return std::nullopt; }
  std::vector<TimePoint> times_of(const Frame& f) const {
    std::vector<TimePoint> t;
    for (const auto& [frame, time] : frames) {
      if (frame == f)
        t.push_back(time);
    }
    return t;
  }
  std::vector<std::pair<Frame, TimePoint>> frames;
};

struct BusRig {
  SimExecutor ex;
  SimBus bus{ex};
  std::unique_ptr<Bus> node_end = bus.attach("node");
  std::unique_ptr<Bus> master_end = bus.attach("master");
  ObjectDictionary od;
  std::optional<LocalNode> node;
  std::vector<ResetKind> resets;
  ServiceDriver node_driver{ex, *node_end, test_support::null_logger()};
  SdoClient sdo{kNode, test_support::null_logger()};
  NmtMaster nmt{test_support::null_logger()};
  Recorder seen;
  ServiceDriver master_driver{ex, *master_end, test_support::null_logger()};

  BusRig() {
    fill(od);
    node.emplace(od, kNode, test_support::null_logger());
    node->on_reset([this](ResetKind kind) {
      resets.push_back(kind);
      default_mapping(od);
    });
    node_driver.add(*node);
    master_driver.add(sdo);
    master_driver.add(nmt);
    master_driver.add(seen);
  }
  ~BusRig() {
    master_driver.remove(seen);
    master_driver.remove(nmt);
    master_driver.remove(sdo);
    node_driver.remove(*node);
  }

  SdoResult read(std::uint16_t index, std::uint8_t sub, std::vector<std::uint8_t>& data) {
    std::optional<SdoResult> result;
    sdo.upload(ex.now(), master_driver.sink(), index, sub, [&](const SdoResult& r) {
      result = r;
      data.assign(r.data.begin(), r.data.end());
    });
    master_driver.poke();
    REQUIRE(ex.run_until([&] { return result.has_value(); }, ex.now() + 1s));
    return *result;
  }
  template <ScalarValue T>
  SdoResult write(std::uint16_t index, std::uint8_t sub, T value) {
    std::optional<SdoResult> result;
    sdo.download_value(ex.now(), master_driver.sink(), index, sub, value,
                       [&](const SdoResult& r) { result = r; });
    master_driver.poke();
    REQUIRE(ex.run_until([&] { return result.has_value(); }, ex.now() + 1s));
    return *result;
  }
  void command(NmtCommand c) {
    nmt.command(c, kNode, master_driver.sink());
    ex.run_for(5ms);
  }
};

}  // namespace

TEST_CASE("LocalNode on a sim: bus: SDO, heartbeat, NMT start with TPDO, reset communication",
          "[node][e2e]") {
  BusRig rig;
  rig.node->start(rig.ex.now(), rig.node_driver.sink());
  rig.node_driver.poke();
  rig.ex.run_for(5ms);
  REQUIRE(rig.seen.times_of(Frame::make(0x705, {0x00})).size() == 1);

  // Expedited upload of 0x1000.
  std::vector<std::uint8_t> data;
  const SdoResult r = rig.read(0x1000, 0, data);
  REQUIRE(r);
  REQUIRE(data.size() == 4);
  CHECK(decode<std::uint32_t>(data.data()) == kDeviceType);

  // 0x1017 = 100 ms: heartbeats every 100 ms exactly, first one period after the write.
  REQUIRE(rig.write(0x1017, 0, std::uint16_t{100}));
  const TimePoint written = rig.ex.now();
  rig.ex.run_for(350ms);
  const auto beats = rig.seen.times_of(Frame::make(0x705, {0x7F}));
  REQUIRE(beats.size() == 3);
  CHECK(us(beats[1] - beats[0]) == 100'000);
  CHECK(us(beats[2] - beats[1]) == 100'000);
  CHECK(beats[0] - written > 99ms);
  CHECK(beats[0] - written < 101ms);

  // The mapping procedure's abort reaches the wire.
  const SdoResult refused = rig.write(0x1A00, 1, pdo_mapping(0x2000, 0, 16));
  CHECK(refused.abort_code() == SdoAbort::UnsupportedAccess);
  CHECK(refused.remote);

  // NMT start: TPDO1 sends the current value, then each change.
  rig.command(NmtCommand::Start);
  CHECK(rig.node->nmt_state() == NmtState::Operational);
  CHECK(rig.seen.times_of(Frame::make(0x185, {0x00, 0x00})).size() == 1);
  rig.od.set(0x2001, 0, std::uint16_t{0x1234});
  rig.node_driver.poke();  // the application wrote between the executor's calls
  rig.ex.run_for(5ms);
  CHECK(rig.seen.times_of(Frame::make(0x185, {0x34, 0x12})).size() == 1);

  // Reset communication: boot-up, 0x1017 back to its default (no more heartbeats).
  rig.command(NmtCommand::ResetCommunication);
  CHECK(rig.seen.times_of(Frame::make(0x705, {0x00})).size() == 2);
  CHECK(rig.resets == std::vector<ResetKind>{ResetKind::Node, ResetKind::Communication});
  const SdoResult hb = rig.read(0x1017, 0, data);
  REQUIRE(hb);
  REQUIRE(data.size() == 2);
  CHECK(decode<std::uint16_t>(data.data()) == 0);
  const auto before = rig.seen.frames.size();
  rig.ex.run_for(500ms);
  CHECK(rig.seen.frames.size() == before);
  CHECK(rig.node->nmt_state() == NmtState::PreOperational);
}

TEST_CASE(
    "LocalNode: life guarding answers the RTR with the toggle bit, the life-guarding event "
    "sends EMCY 0x8130 and leaves operational",
    "[node][guarding]") {
  ObjectDictionary od;
  fill(od);
  od.add_var(0x100C, {.name = "Guard time", .type = DataType::Unsigned16, .default_value = 100u});
  od.add_var(0x100D,
             {.name = "Life time factor", .type = DataType::Unsigned8, .default_value = 3u});
  LocalNode node(od, kNode, test_support::null_logger());
  FrameQueue out;
  node.start(t0, out);
  node.on_frame(make_nmt_command_frame(NmtCommand::Start, kNode), at(1ms), out);
  out.frames.clear();
  CHECK(node.life_guarding().node_life_time() == 300ms);

  node.on_frame(make_guarding_request(kNode), at(10ms), out);
  node.on_frame(make_guarding_request(kNode), at(110ms), out);
  CHECK(out.frames == std::vector<Frame>{Frame::make(0x705, {0x05}), Frame::make(0x705, {0x85})});
  out.frames.clear();
  CHECK(node.next_deadline() == at(410ms));
  node.on_time(at(410ms), out);
  CHECK(out.frames ==
        std::vector<Frame>{Frame::make(0x085, {0x30, 0x81, 0x11, 0x00, 0x00, 0x00, 0x00, 0x00})});
  CHECK(node.nmt_state() == NmtState::PreOperational);  // 0x1029 default: communication error
  out.frames.clear();
  node.on_frame(make_guarding_request(kNode), at(500ms), out);
  CHECK(out.frames == std::vector<Frame>{Frame::make(0x705, {0x7F}),
                                         Frame::make(0x085, {0, 0, 0, 0, 0, 0, 0, 0})});

  // CiA 301: with a heartbeat producer time the node does not answer guarding.
  out.frames.clear();
  REQUIRE(sdo_write(od, 0x1017, 0, std::uint16_t{1000}) == SdoAbort::None);
  node.on_frame(make_guarding_request(kNode), at(600ms), out);
  CHECK(out.frames.empty());
  CHECK_FALSE(node.life_guarding().enabled());
}

TEST_CASE("LocalNode: 0x1012 makes the node a TIME consumer / producer while TIME runs",
          "[node][time]") {
  ObjectDictionary od;
  fill(od);
  od.add_var(0x1012, {.name = "COB-ID TIME",
                      .type = DataType::Unsigned32,
                      .default_value = std::uint32_t{kCobIdTimeConsumer | kDefaultCobIdTime}});
  LocalNode node(od, kNode, test_support::null_logger());
  std::vector<TimeStampEvent> got;
  node.on_time_stamp([&](const TimeStampEvent& e) { got.push_back(e); });
  FrameQueue out;
  Frame time;
  time.id = 0x100;
  time.len = 6;
  encode_time_of_day(TimeOfDay{49'500'250, 15695}, time.data.data());
  node.on_frame(time, t0, out);  // initialising: ignored
  CHECK(got.empty());
  node.start(t0, out);
  node.on_frame(time, at(2ms), out);
  REQUIRE(got.size() == 1);
  CHECK(got[0].time_of_day == TimeOfDay{49'500'250, 15695});
  CHECK(got[0].received == at(2ms));
  CHECK_FALSE(node.send_time(TimeOfDay{1, 1}));  // not a producer

  REQUIRE(sdo_write(od, 0x1012, 0, std::uint32_t{kCobIdTimeProducer | 0x100}) == SdoAbort::None);
  CHECK(sdo_write(od, 0x1012, 0, std::uint32_t{0x2000'0100}) == SdoAbort::InvalidValue);
  out.frames.clear();
  node.on_time(at(3ms), out);
  CHECK(node.send_time(TimeOfDay{1, 1}));
  node.on_time(at(3ms), out);
  REQUIRE(out.frames.size() == 1);
  CHECK(out.frames[0] == Frame::make(0x100, {0x01, 0, 0, 0, 0x01, 0x00}));
  node.on_frame(make_nmt_command_frame(NmtCommand::Stop, kNode), at(4ms), out);
  CHECK_FALSE(node.send_time(TimeOfDay{1, 1}));  // stopped: TIME does not run
}

TEST_CASE("LocalNode: 0x1007 reaches every RPDO, from the OD and from an SDO write",
          "[node][pdo][sync]") {
  ObjectDictionary od;
  fill(od);
  od.add_var(
      0x1007,
      {.name = "Synchronous window length", .type = DataType::Unsigned32, .default_value = 800u});
  LocalNode node(od, kNode, test_support::null_logger());
  FrameQueue out;
  node.start(t0, out);
  REQUIRE(node.rpdo_count() >= 1);
  for (std::size_t n = 1; n <= node.rpdo_count(); ++n)
    CHECK(node.rpdo(n).sync_window_length() == 800);
  REQUIRE(sdo_write(od, 0x1007, 0, std::uint32_t{250}) == SdoAbort::None);
  for (std::size_t n = 1; n <= node.rpdo_count(); ++n)
    CHECK(node.rpdo(n).sync_window_length() == 250);
}

TEST_CASE("LocalNode: acceptance filters name every COB-ID the node acts on and follow a change",
          "[node][filter]") {
  Bench b;
  b.node->start(at(1ms), b.out);
  int changes = 0;
  b.node->on_acceptance_change([&] { ++changes; });
  const auto accepts = [&](std::uint32_t id, bool remote = false) {
    Frame f;
    f.id = id;
    if (remote)
      f.set(FrameFlag::Remote);
    const auto& filters = b.node->acceptance_filters();
    return std::any_of(filters.begin(), filters.end(), [&](const Filter& flt) { return flt.matches(f); });
  };
  // NMT, SYNC, TIME, SDO request, node guarding, the four RPDOs and the TPDOs' RTR.
  for (const std::uint32_t id : {0x000U, 0x080U, 0x100U, 0x605U, 0x705U, 0x205U, 0x305U, 0x405U, 0x505U})
    CHECK(accepts(id));
  for (const std::uint32_t id : {0x185U, 0x285U, 0x385U, 0x485U})
    CHECK(accepts(id, true));
  // Other nodes' traffic and this node's own answers are not for it.
  for (const std::uint32_t id : {0x085U, 0x186U, 0x206U, 0x585U, 0x606U, 0x706U, 0x7E4U})
    CHECK_FALSE(accepts(id));
  Frame extended;
  extended.id = 0x1234'5678;
  extended.set(FrameFlag::Extended);
  CHECK(std::any_of(b.node->acceptance_filters().begin(), b.node->acceptance_filters().end(),
                    [&](const Filter& f) { return f.matches(extended); }));

  // RPDO1 moved to 0x2A5 by SDO (invalid first, as the mapping procedure asks).
  REQUIRE(sdo_write(b.od, 0x1400, 1, std::uint32_t{0x8000'02A5}) == SdoAbort::None);
  REQUIRE(sdo_write(b.od, 0x1400, 1, std::uint32_t{0x0000'02A5}) == SdoAbort::None);
  CHECK(accepts(0x2A5));
  CHECK_FALSE(accepts(0x205));
  CHECK(changes >= 1);

  // A heartbeat consumer entry for node 9 (0x1016:1 = node 9, 500 ms), if the node has one.
  if (b.od.find(od::k1016_consumer_heartbeat_time, 1) != nullptr) {
    REQUIRE(sdo_write(b.od, od::k1016_consumer_heartbeat_time, 1, std::uint32_t{0x0009'01F4}) == SdoAbort::None);
    CHECK(accepts(0x709));
  }
}
