// CiA 305 layer setting services: the LSS slave and master, one test per
// service on virtual time, and a fastscan that finds five slaves on a sim: bus.

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <memory>
#include <optional>
#include <vector>

#include "canopen/lss_master.hpp"
#include "canopen/lss_slave.hpp"
#include "canopen/service_driver.hpp"
#include "canopen/sim_bus.hpp"
#include "canopen/sim_executor.hpp"
#include "support/test_sink.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

constexpr TimePoint t0{};

constexpr LssAddress kDrive{.vendor_id = 0x0000'0195,
                            .product_code = 0x0040'2001,
                            .revision_number = 0x0001'0003,
                            .serial_number = 0x1234'5678};

LssAddress with_serial(std::uint32_t serial) {
  LssAddress a = kDrive;
  a.serial_number = serial;
  return a;
}

/// Engines on one virtual bus: a frame reaches every other engine at the
/// instant it is sent; time advances from deadline to deadline.
struct Network {
  std::vector<Service*> nodes;
  TimePoint now{};
  std::vector<Frame> wire;  // every frame sent, in order

  void deliver(const std::vector<Frame>& frames, const Service* from) {
    for (const Frame& f : frames) {
      wire.push_back(f);
      for (Service* s : nodes) {
        if (s == from)
          continue;
        FrameQueue replies;
        s->on_frame(f, now, replies);
        deliver(replies.frames, s);
      }
    }
  }
  /// Sends what an application call put in `q` as if `from` had sent it.
  void send(FrameQueue& q, const Service* from) {
    std::vector<Frame> frames = std::move(q.frames);
    q.frames.clear();
    deliver(frames, from);
  }
  void run_until(TimePoint end) {
    for (;;) {
      std::optional<TimePoint> next;
      for (const Service* s : nodes) {
        const auto d = s->next_deadline();
        if (d && (!next || *d < *next))
          next = d;
      }
      if (!next || *next > end)
        break;
      now = std::max(now, *next);
      for (Service* s : nodes) {
        const auto d = s->next_deadline();
        if (!d || *d > now)
          continue;
        FrameQueue out;
        s->on_time(now, out);
        deliver(out.frames, s);
      }
    }
    now = end;
  }
  std::size_t count(std::uint32_t id, LssCs cs) const {
    return static_cast<std::size_t>(std::count_if(wire.begin(), wire.end(), [&](const Frame& f) {
      return f.id == id && f.data[0] == static_cast<std::uint8_t>(cs);
    }));
  }
};

/// A master, its queue and the results it gave, on a Network with slaves.
struct Rig {
  LssMaster master{test_support::null_logger()};
  std::vector<std::unique_ptr<LssSlave>> slaves;
  Network net;
  FrameQueue q;
  std::vector<LssMasterResult> results;

  explicit Rig(std::vector<std::pair<LssAddress, std::uint8_t>> devices) {
    net.nodes.push_back(&master);
    for (const auto& [address, node] : devices) {
      slaves.push_back(std::make_unique<LssSlave>(address, node, test_support::null_logger()));
      net.nodes.push_back(slaves.back().get());
    }
  }
  LssMaster::Handler record() {
    return [this](const LssMasterResult& r) { results.push_back(r); };
  }
  /// Sends what the last request queued, then runs `for_` of virtual time.
  void run(Duration for_ = 20ms) {
    net.send(q, &master);
    net.run_until(net.now + for_);
  }
  LssSlave& slave(std::size_t i) { return *slaves.at(i); }
};

Frame request(LssCs cs, std::initializer_list<std::uint8_t> bytes = {}) {
  return make_lss_frame(kCobIdLssMasterToSlave, cs, bytes);
}

}  // namespace

// --- wire format ------------------------------------------------------------

TEST_CASE("CiA 305: LSS frames are 8 bytes on 0x7E5 / 0x7E4, values little-endian", "[lss]") {
  const Frame f =
      make_lss_frame_u32(kCobIdLssMasterToSlave, LssCs::SwitchStateSelectiveVendorId, 0x0102'0304);
  CHECK(f.id == 0x7E5);
  CHECK(f.len == 8);
  CHECK(f.data[0] == 0x40);
  CHECK(f.data[1] == 0x04);
  CHECK(f.data[4] == 0x01);
  CHECK(f.data[5] == 0x00);
  CHECK(lss_u32(f) == 0x0102'0304);
  CHECK(is_lss_frame(f, kCobIdLssMasterToSlave));
  CHECK_FALSE(is_lss_frame(f, kCobIdLssSlaveToMaster));
  Frame short_frame = f;
  short_frame.len = 7;
  CHECK_FALSE(is_lss_frame(short_frame, kCobIdLssMasterToSlave));
  CHECK(lss_bit_rate(0) == 1'000'000U);
  CHECK(lss_bit_rate(4) == 125'000U);
  CHECK(lss_bit_rate(8) == 10'000U);
  CHECK_FALSE(lss_bit_rate(5).has_value());  // reserved
  CHECK_FALSE(lss_bit_rate(9).has_value());  // automatic detection
}

// --- switch state -------------------------------------------------------------

TEST_CASE(
    "CiA 305 switch state global: configuration, then waiting, inquiries only in configuration",
    "[lss]") {
  LssSlave slave(kDrive, 5, test_support::null_logger());
  FrameQueue out;
  REQUIRE(slave.state() == LssState::Waiting);
  slave.on_frame(request(LssCs::InquireNodeId), t0, out);
  CHECK(out.frames.empty());  // waiting: not served

  slave.on_frame(request(LssCs::SwitchStateGlobal, {0x01}), t0, out);
  CHECK(slave.state() == LssState::Configuration);
  CHECK(out.frames.empty());  // unconfirmed service
  slave.on_frame(request(LssCs::InquireNodeId), t0, out);
  REQUIRE(out.frames.size() == 1);
  CHECK(out.frames[0].id == 0x7E4);
  CHECK(out.frames[0].data[0] == 0x5E);
  CHECK(out.frames[0].data[1] == 5);

  slave.on_frame(request(LssCs::SwitchStateGlobal, {0x07}), t0, out);  // no such mode
  CHECK(slave.state() == LssState::Configuration);
  slave.on_frame(request(LssCs::SwitchStateGlobal, {0x00}), t0, out);
  CHECK(slave.state() == LssState::Waiting);
}

TEST_CASE("CiA 305 switch state selective: only the slave with all four parts answers 0x44",
          "[lss]") {
  Rig rig({{kDrive, 1}, {with_serial(0x1234'5679), 2}});
  REQUIRE(rig.master.switch_state_selective(kDrive, rig.net.now, rig.q, rig.record()));
  CHECK(rig.master.busy());
  CHECK_FALSE(rig.master.inquire(LssCs::InquireNodeId, rig.net.now, rig.q, rig.record()));
  rig.run();
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::Ok);
  CHECK(rig.results[0].time == t0);  // the answer came at once on this network
  CHECK(rig.slave(0).state() == LssState::Configuration);
  CHECK(rig.slave(1).state() == LssState::Waiting);
  CHECK(rig.net.count(0x7E4, LssCs::SwitchStateSelectiveResponse) == 1);

  SECTION("an address no slave has: NoResponse exactly at the timeout") {
    rig.master.switch_state_global(LssState::Waiting, rig.q);
    const TimePoint asked = rig.net.now;
    REQUIRE(rig.master.switch_state_selective(with_serial(7), asked, rig.q, rig.record()));
    rig.run();
    REQUIRE(rig.results.size() == 2);
    CHECK(rig.results[1].status == LssMasterStatus::NoResponse);
    CHECK(rig.results[1].time == asked + LssMasterConfig{}.timeout);
    CHECK(rig.slave(0).state() == LssState::Waiting);
  }
  SECTION("a serial number alone, without the other parts since the last switch, selects nothing") {
    LssSlave& s = rig.slave(1);
    FrameQueue out;
    s.on_frame(make_lss_frame_u32(kCobIdLssMasterToSlave, LssCs::SwitchStateSelectiveSerialNumber,
                                  0x1234'5679),
               rig.net.now, out);
    CHECK(out.frames.empty());
    CHECK(s.state() == LssState::Waiting);
  }
}

// --- configuration services ------------------------------------------------------

TEST_CASE("CiA 305 configure node-ID: pending until reset communication, 0 and 128 refused",
          "[lss]") {
  Rig rig({{kDrive, 5}});
  std::vector<std::uint8_t> told;
  rig.slave(0).on_node_id_configured([&](std::uint8_t id) { told.push_back(id); });
  rig.master.switch_state_global(LssState::Configuration, rig.q);

  REQUIRE(rig.master.configure_node_id(17, rig.net.now, rig.q, rig.record()));
  rig.run();
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::Ok);
  CHECK(rig.results[0].error_code == 0);
  CHECK(rig.slave(0).pending_node_id() == 17);
  CHECK(rig.slave(0).active_node_id() == 5);
  CHECK(told == std::vector<std::uint8_t>{17});

  // The master refuses values it cannot send; the slave refuses them on the wire.
  CHECK_FALSE(rig.master.configure_node_id(0, rig.net.now, rig.q, rig.record()));
  FrameQueue out;
  for (const std::uint8_t bad : {std::uint8_t{0}, std::uint8_t{128}, std::uint8_t{0xFE}}) {
    out.frames.clear();
    rig.slave(0).on_frame(request(LssCs::ConfigureNodeId, {bad}), rig.net.now, out);
    REQUIRE(out.frames.size() == 1);
    CHECK(out.frames[0].data[0] == 0x11);
    CHECK(out.frames[0].data[1] ==
          static_cast<std::uint8_t>(LssConfigureNodeIdError::NodeIdOutOfRange));
  }
  CHECK(rig.slave(0).pending_node_id() == 17);

  rig.slave(0).reset_communication();
  CHECK(rig.slave(0).active_node_id() == 17);

  // 0xFF takes the node-ID away (again at reset communication).
  REQUIRE(rig.master.configure_node_id(kLssUnconfiguredNodeId, rig.net.now, rig.q, rig.record()));
  rig.run();
  CHECK(rig.results.back().status == LssMasterStatus::Ok);
  CHECK(rig.slave(0).pending_node_id() == 0xFF);
}

TEST_CASE("CiA 305 configure node-ID in waiting is not served: the master times out", "[lss]") {
  Rig rig({{kDrive, 5}});
  REQUIRE(rig.master.configure_node_id(9, rig.net.now, rig.q, rig.record()));
  rig.run();
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::NoResponse);
  CHECK(rig.slave(0).pending_node_id() == 5);
}

TEST_CASE("CiA 305 configure bit timing: standard table indices, reserved and other tables refused",
          "[lss]") {
  Rig rig({{kDrive, 5}});
  rig.master.switch_state_global(LssState::Configuration, rig.q);
  REQUIRE(rig.master.configure_bit_timing(static_cast<std::uint8_t>(LssBitTiming::Kbit250),
                                          rig.net.now, rig.q, rig.record()));
  rig.run();
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::Ok);
  CHECK(rig.slave(0).pending_bit_timing() == std::uint8_t{3});

  REQUIRE(rig.master.configure_bit_timing(5, rig.net.now, rig.q, rig.record()));  // reserved
  rig.run();
  CHECK(rig.results[1].status == LssMasterStatus::Refused);
  CHECK(rig.results[1].error_code ==
        static_cast<std::uint8_t>(LssConfigureBitTimingError::NotSupported));

  REQUIRE(rig.master.configure_bit_timing(0, rig.net.now, rig.q, rig.record(), 0x01));  // table 1
  rig.run();
  CHECK(rig.results[2].status == LssMasterStatus::Refused);
  CHECK(rig.slave(0).pending_bit_timing() == std::uint8_t{3});  // unchanged
}

TEST_CASE("CiA 305 activate bit timing: the switch at exactly the delay, silence for twice it",
          "[lss]") {
  Rig rig({{kDrive, 5}});
  std::vector<std::pair<std::uint8_t, TimePoint>> switched;
  rig.slave(0).on_bit_timing(
      [&](std::uint8_t index, TimePoint at) { switched.emplace_back(index, at); });
  rig.master.switch_state_global(LssState::Configuration, rig.q);
  REQUIRE(rig.master.configure_bit_timing(static_cast<std::uint8_t>(LssBitTiming::Kbit125),
                                          rig.net.now, rig.q, rig.record()));
  rig.run();
  const TimePoint activated = rig.net.now;
  REQUIRE(rig.master.activate_bit_timing(100, rig.q));
  CHECK_FALSE(rig.master.busy());
  rig.net.send(rig.q, &rig.master);
  CHECK(rig.slave(0).next_deadline() == activated + 100ms);
  rig.net.run_until(activated + 150ms);
  REQUIRE(switched.size() == 1);
  CHECK(switched[0].first == 4);
  CHECK(switched[0].second == activated + 100ms);

  // 150 ms after the request: still inside the second delay, no answer.
  REQUIRE(rig.master.inquire(LssCs::InquireNodeId, rig.net.now, rig.q, rig.record()));
  rig.run(10ms);
  CHECK(rig.results.back().status == LssMasterStatus::NoResponse);
  rig.net.run_until(activated + 200ms);
  REQUIRE(rig.master.inquire(LssCs::InquireNodeId, rig.net.now, rig.q, rig.record()));
  rig.run();
  CHECK(rig.results.back().status == LssMasterStatus::Ok);
  CHECK(rig.results.back().value == 5);
}

TEST_CASE("CiA 305 store configuration: the application's handler, or 'not supported'", "[lss]") {
  Rig rig({{kDrive, kLssUnconfiguredNodeId}});
  rig.master.switch_state_global(LssState::Configuration, rig.q);
  REQUIRE(rig.master.store_configuration(rig.net.now, rig.q, rig.record()));
  rig.run();
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::Refused);
  CHECK(rig.results[0].error_code == static_cast<std::uint8_t>(LssStoreError::NotSupported));

  std::vector<LssStoredConfiguration> stored;
  LssStoreError answer = LssStoreError::Ok;
  rig.slave(0).on_store([&](const LssStoredConfiguration& c) {
    stored.push_back(c);
    return answer;
  });
  REQUIRE(rig.master.configure_node_id(3, rig.net.now, rig.q, rig.record()));
  rig.run();
  REQUIRE(rig.master.store_configuration(rig.net.now, rig.q, rig.record()));
  rig.run();
  CHECK(rig.results.back().status == LssMasterStatus::Ok);
  REQUIRE(stored.size() == 1);
  CHECK(stored[0].node_id == 3);
  CHECK_FALSE(stored[0].bit_timing.has_value());

  answer = LssStoreError::StorageMediaAccessError;
  REQUIRE(rig.master.store_configuration(rig.net.now, rig.q, rig.record()));
  rig.run();
  CHECK(rig.results.back().status == LssMasterStatus::Refused);
  CHECK(rig.results.back().error_code == 0x02);
}

// --- inquiry ----------------------------------------------------------------------

TEST_CASE("CiA 305 inquire identity and node-ID: each part of the LSS address, the active node-ID",
          "[lss]") {
  Rig rig({{kDrive, 42}});
  REQUIRE(rig.master.switch_state_selective(kDrive, rig.net.now, rig.q, rig.record()));
  rig.run();
  const std::vector<std::pair<LssCs, std::uint32_t>> asked{
      {LssCs::InquireVendorId, kDrive.vendor_id},
      {LssCs::InquireProductCode, kDrive.product_code},
      {LssCs::InquireRevisionNumber, kDrive.revision_number},
      {LssCs::InquireSerialNumber, kDrive.serial_number},
      {LssCs::InquireNodeId, 42}};
  for (const auto& [cs, expected] : asked) {
    REQUIRE(rig.master.inquire(cs, rig.net.now, rig.q, rig.record()));
    rig.run();
    CHECK(rig.results.back().service == cs);
    CHECK(rig.results.back().status == LssMasterStatus::Ok);
    CHECK(rig.results.back().value == expected);
  }
  CHECK_FALSE(rig.master.inquire(LssCs::Fastscan, rig.net.now, rig.q, rig.record()));
  // Inquire node-ID answers the active node-ID, not a pending one.
  REQUIRE(rig.master.configure_node_id(43, rig.net.now, rig.q, rig.record()));
  rig.run();
  REQUIRE(rig.master.inquire(LssCs::InquireNodeId, rig.net.now, rig.q, rig.record()));
  rig.run();
  CHECK(rig.results.back().value == 42);
}

// --- identification ----------------------------------------------------------------

TEST_CASE("CiA 305 identify remote slave: the slaves in the revision and serial ranges answer",
          "[lss]") {
  Rig rig({{with_serial(10), 1}, {with_serial(20), 2}, {with_serial(30), 3}});
  LssAddressRange range{.vendor_id = kDrive.vendor_id,
                        .product_code = kDrive.product_code,
                        .revision_low = 0,
                        .revision_high = 0xFFFF'FFFF,
                        .serial_low = 15,
                        .serial_high = 30};
  const TimePoint asked = rig.net.now;
  REQUIRE(rig.master.identify_remote_slaves(range, asked, rig.q, rig.record()));
  rig.run();
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::Ok);
  CHECK(rig.results[0].time == asked + LssMasterConfig{}.timeout);  // waits for every answer
  CHECK(rig.net.count(0x7E4, LssCs::IdentifySlave) == 2);

  range.product_code += 1;
  REQUIRE(rig.master.identify_remote_slaves(range, rig.net.now, rig.q, rig.record()));
  rig.run();
  CHECK(rig.results[1].status == LssMasterStatus::NoResponse);
  CHECK(rig.net.count(0x7E4, LssCs::IdentifySlave) == 2);
}

TEST_CASE("CiA 305 identify non-configured remote slave: only slaves without a node-ID answer",
          "[lss]") {
  Rig rig({{with_serial(1), 4}, {with_serial(2), kLssUnconfiguredNodeId}});
  REQUIRE(rig.master.identify_non_configured(rig.net.now, rig.q, rig.record()));
  rig.run();
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::Ok);
  CHECK(rig.net.count(0x7E4, LssCs::IdentifyNonConfiguredSlave) == 1);

  Rig configured({{with_serial(1), 4}});
  REQUIRE(configured.master.identify_non_configured(configured.net.now, configured.q,
                                                    configured.record()));
  configured.run();
  CHECK(configured.results.at(0).status == LssMasterStatus::NoResponse);
}

// --- fastscan ----------------------------------------------------------------------

TEST_CASE("CiA 305 fastscan: finds the one non-configured slave bit by bit and selects it",
          "[lss]") {
  const LssAddress odd{.vendor_id = 0x8000'0001,
                       .product_code = 0xFFFF'FFFF,
                       .revision_number = 0,
                       .serial_number = 0xA5A5'5A5A};
  Rig rig({{odd, kLssUnconfiguredNodeId}, {kDrive, 7}});  // the configured one takes no part
  REQUIRE(rig.master.fastscan(rig.net.now, rig.q, rig.record()));
  rig.run(10s);
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::Ok);
  REQUIRE(rig.results[0].address.has_value());
  CHECK(*rig.results[0].address == odd);
  CHECK(rig.slave(0).state() == LssState::Configuration);
  CHECK(rig.slave(1).state() == LssState::Waiting);
  // 1 restart + 4 parts x (32 bits + 1 confirmation), each waiting the timeout.
  CHECK(rig.net.count(0x7E5, LssCs::Fastscan) == 1 + 4 * 33);
  CHECK(rig.results[0].time == t0 + (1 + 4 * 33) * LssMasterConfig{}.timeout);
}

TEST_CASE("CiA 305 fastscan: no non-configured slave answers the restart", "[lss]") {
  Rig rig({{kDrive, 7}});
  REQUIRE(rig.master.fastscan(rig.net.now, rig.q, rig.record()));
  rig.run(1s);
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::NoResponse);
  CHECK_FALSE(rig.results[0].address.has_value());
  CHECK(rig.results[0].time == t0 + LssMasterConfig{}.timeout);
  CHECK(rig.net.count(0x7E5, LssCs::Fastscan) == 1);
}

TEST_CASE("CiA 305 fastscan: a slave lost in the middle of the scan gives NoResponse", "[lss]") {
  Rig rig({{kDrive, kLssUnconfiguredNodeId}});
  REQUIRE(rig.master.fastscan(rig.net.now, rig.q, rig.record()));
  rig.net.send(rig.q, &rig.master);
  rig.net.run_until(t0 + 300ms);  // inside the product code
  rig.net.nodes.pop_back();       // the slave is gone
  rig.net.run_until(t0 + 5s);
  REQUIRE(rig.results.size() == 1);
  CHECK(rig.results[0].status == LssMasterStatus::NoResponse);
  CHECK_FALSE(rig.results[0].address.has_value());
  CHECK_FALSE(rig.master.busy());
}

TEST_CASE(
    "CiA 305: an unconfigured slave given a node-ID resets communication on leaving "
    "configuration",
    "[lss]") {
  Rig rig({{kDrive, kLssUnconfiguredNodeId}, {with_serial(99), 8}});
  std::vector<std::pair<std::size_t, TimePoint>> resets;
  for (std::size_t i = 0; i < 2; ++i)
    rig.slave(i).on_reset_request([&resets, i](TimePoint at) { resets.emplace_back(i, at); });
  rig.master.switch_state_global(LssState::Configuration, rig.q);
  REQUIRE(rig.master.configure_node_id(12, rig.net.now, rig.q, rig.record()));
  rig.run();
  CHECK(resets.empty());  // not yet: still in configuration
  rig.net.run_until(t0 + 1s);
  rig.master.switch_state_global(LssState::Waiting, rig.q);
  rig.run();
  // Slave 1 had a node-ID (8) and was given 12 too: it waits for an NMT reset
  // communication; slave 0 had none and resets by itself.
  REQUIRE(resets.size() == 1);
  CHECK(resets[0].first == 0);
  CHECK(resets[0].second == t0 + 1s);
  rig.slave(0).reset_communication();
  CHECK(rig.slave(0).active_node_id() == 12);
  CHECK_FALSE(rig.slave(0).non_configured());
}

TEST_CASE("LSS slave ignores frames that are not LSS requests, and slave answers", "[lss]") {
  LssSlave slave(kDrive, kLssUnconfiguredNodeId, test_support::null_logger());
  FrameQueue out;
  Frame wrong_id = request(LssCs::SwitchStateGlobal, {0x01});
  wrong_id.id = 0x7E4;
  slave.on_frame(wrong_id, t0, out);
  Frame rtr = request(LssCs::SwitchStateGlobal, {0x01});
  rtr.set(FrameFlag::Remote);
  slave.on_frame(rtr, t0, out);
  Frame short_frame = request(LssCs::SwitchStateGlobal, {0x01});
  short_frame.len = 2;
  slave.on_frame(short_frame, t0, out);
  slave.on_frame(request(static_cast<LssCs>(0x99)), t0, out);
  slave.on_frame(request(LssCs::IdentifySlave), t0, out);
  CHECK(slave.state() == LssState::Waiting);
  CHECK(out.frames.empty());

  // A node-ID outside 1..127 and 0xFF at construction is taken as none.
  const LssSlave bad(kDrive, 0, test_support::null_logger());
  CHECK(bad.active_node_id() == kLssUnconfiguredNodeId);
}

// --- five slaves on a sim: bus ------------------------------------------------------

TEST_CASE(
    "CiA 305 fastscan on a sim: bus finds five slaves with different identities and "
    "assigns node-IDs 1..5",
    "[lss][sim]") {
  SimExecutor ex;
  SimBus bus(ex);
  const std::vector<LssAddress> identities{
      {0x0000'0195, 0x0040'2001, 0x0001'0003, 0x0000'1001},
      {0x0000'0195, 0x0040'2001, 0x0001'0003, 0x0000'1002},
      {0x0000'0195, 0x0040'2001, 0x0001'0004, 0x0000'1001},
      {0x0000'0195, 0x0040'2002, 0x0001'0003, 0xFFFF'FFFF},
      {0x0000'02A0, 0x0000'0001, 0x0000'0000, 0x0000'0000},
  };
  struct Device {
    std::unique_ptr<Bus> bus;
    LssSlave lss;
    std::unique_ptr<ServiceDriver> driver;
    std::vector<TimePoint> resets;
  };
  std::vector<std::unique_ptr<Device>> devices;
  for (const LssAddress& a : identities) {
    auto d = std::unique_ptr<Device>(
        new Device{bus.attach("drive"),
                   LssSlave(a, kLssUnconfiguredNodeId, test_support::null_logger()),
                   nullptr,
                   {}});
    d->driver = std::make_unique<ServiceDriver>(ex, *d->bus, test_support::null_logger());
    d->driver->add(d->lss);
    Device* raw = d.get();
    d->lss.on_reset_request([raw](TimePoint at) {
      raw->resets.push_back(at);
      raw->lss.reset_communication();  // what LocalNode's NMT reset communication does
    });
    devices.push_back(std::move(d));
  }
  auto master_bus = bus.attach("master");
  LssMaster master(test_support::null_logger());
  ServiceDriver driver(ex, *master_bus, test_support::null_logger());
  driver.add(master);

  // The master's loop: fastscan, configure node-ID, back to waiting, again.
  std::vector<LssAddress> found;
  bool done = false;
  std::uint8_t next_id = 1;
  std::function<void()> scan;
  scan = [&]() {
    REQUIRE(master.fastscan(ex.now(), driver.sink(), [&](const LssMasterResult& r) {
      if (r.status != LssMasterStatus::Ok) {
        done = true;
        return;
      }
      found.push_back(*r.address);
      REQUIRE(master.configure_node_id(
          next_id++, ex.now(), driver.sink(), [&](const LssMasterResult& c) {
            REQUIRE(c.status == LssMasterStatus::Ok);
            master.switch_state_global(LssState::Waiting, driver.sink());
            scan();
          }));
    }));
  };
  scan();
  driver.poke();
  REQUIRE(ex.run_until([&] { return done; }, TimePoint{} + 60s));

  REQUIRE(found.size() == 5);
  std::vector<LssAddress> sorted_found = found;
  const auto by_value = [](const LssAddress& a, const LssAddress& b) {
    return std::tie(a.vendor_id, a.product_code, a.revision_number, a.serial_number) <
           std::tie(b.vendor_id, b.product_code, b.revision_number, b.serial_number);
  };
  std::vector<LssAddress> expected = identities;
  std::sort(sorted_found.begin(), sorted_found.end(), by_value);
  std::sort(expected.begin(), expected.end(), by_value);
  CHECK(sorted_found == expected);
  // Fastscan finds the lowest address first: bit by bit, 0 is asked first.
  CHECK(found.front() == expected.front());
  for (std::size_t i = 0; i < found.size(); ++i) {
    const auto it = std::find(identities.begin(), identities.end(), found[i]);
    const Device& d = *devices[static_cast<std::size_t>(it - identities.begin())];
    INFO("device " << i);
    CHECK(d.lss.active_node_id() == i + 1);
    CHECK(d.resets.size() == 1);
    CHECK(d.lss.state() == LssState::Waiting);
  }
}
