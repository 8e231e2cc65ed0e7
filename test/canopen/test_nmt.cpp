// CiA 301 network management: the NMT slave state machine, the NMT master's
// commands and its boot-up detection.

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <string>
#include <vector>

#include "canopen/nmt.hpp"
#include "canopen/nmt_master.hpp"
#include "canopen/nmt_slave.hpp"
#include "support/frame_matchers.hpp"
#include "support/test_sink.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

std::vector<std::uint8_t> bytes_of(const Frame& f) {
  return {f.data.begin(), f.data.begin() + f.len};
}

Frame nmt_frame(std::uint8_t cs, std::uint8_t node) {
  Frame f;
  f.id = 0x000;
  f.len = 2;
  f.data[0] = cs;
  f.data[1] = node;
  return f;
}

/// Everything the slave did, in order: callbacks and frames, as text.
struct Recorder final : FrameSink {
  std::vector<std::string> log;
  std::vector<Frame> frames;
  void send(const Frame& f) override {
    frames.push_back(f);
    log.push_back(fmt::format("send {:03X}#{:02X}", f.id, fmt::join(bytes_of(f), "")));
  }
  void attach(NmtSlave& slave) {
    slave.on_reset([this](NmtReset r, TimePoint) {
      log.push_back(r == NmtReset::Application ? "reset application" : "reset communication");
    });
    slave.on_state_change([this](const NmtStateChange& c) {
      log.push_back(fmt::format("{} -> {}", to_string(c.from), to_string(c.to)));
    });
  }
};

NmtSlave booted_slave(std::uint8_t node, NmtState state, TimePoint t) {
  NmtSlave slave(node, test_support::null_logger());
  FrameQueue q;
  slave.boot(t, q);
  if (state == NmtState::Operational)
    slave.apply(NmtCommand::Start, t, q);
  if (state == NmtState::Stopped)
    slave.apply(NmtCommand::Stop, t, q);
  return slave;
}

}  // namespace

TEST_CASE("CiA 301 §7.2.8.3: NMT state and command specifier wire values", "[nmt]") {
  CHECK(static_cast<int>(NmtState::Initialising) == 0x00);
  CHECK(static_cast<int>(NmtState::Stopped) == 0x04);
  CHECK(static_cast<int>(NmtState::Operational) == 0x05);
  CHECK(static_cast<int>(NmtState::PreOperational) == 0x7F);
  CHECK(static_cast<int>(NmtCommand::Start) == 0x01);
  CHECK(static_cast<int>(NmtCommand::Stop) == 0x02);
  CHECK(static_cast<int>(NmtCommand::EnterPreOperational) == 0x80);
  CHECK(static_cast<int>(NmtCommand::ResetNode) == 0x81);
  CHECK(static_cast<int>(NmtCommand::ResetCommunication) == 0x82);
  for (int b = 0; b < 256; ++b) {
    const auto byte = static_cast<std::uint8_t>(b);
    INFO("byte " << b);
    CHECK(is_nmt_state(byte) == (b == 0x00 || b == 0x04 || b == 0x05 || b == 0x7F));
    CHECK(is_nmt_command(byte) == (b == 0x01 || b == 0x02 || b == 0x80 || b == 0x81 || b == 0x82));
  }
}

TEST_CASE("CiA 301 §7.3.2.2: services that run in each NMT state", "[nmt]") {
  using S = NmtService;
  struct Row {
    NmtState state;
    std::vector<S> running;
  };
  const std::vector<S> all{S::BootUp, S::NodeControl, S::ErrorControl, S::Sdo,
                           S::Sync,   S::Time,        S::Emcy,         S::Pdo};
  const std::vector<Row> table{
      {NmtState::Initialising, {S::BootUp}},
      {NmtState::PreOperational,
       {S::NodeControl, S::ErrorControl, S::Sdo, S::Sync, S::Time, S::Emcy}},
      {NmtState::Operational,
       {S::NodeControl, S::ErrorControl, S::Sdo, S::Sync, S::Time, S::Emcy, S::Pdo}},
      {NmtState::Stopped, {S::NodeControl, S::ErrorControl}},
  };
  for (const auto& row : table) {
    for (S s : all) {
      const bool expected =
          std::find(row.running.begin(), row.running.end(), s) != row.running.end();
      INFO(to_string(row.state) << " service " << static_cast<int>(s));
      CHECK(nmt_service_runs(row.state, s) == expected);
    }
  }
  const NmtSlave op = booted_slave(3, NmtState::Operational, TimePoint{});
  CHECK(op.runs(S::Pdo));
  const NmtSlave stopped = booted_slave(3, NmtState::Stopped, TimePoint{});
  CHECK_FALSE(stopped.runs(S::Sdo));
  CHECK_FALSE(stopped.runs(S::Emcy));
  CHECK_FALSE(stopped.runs(S::Sync));
  CHECK(stopped.runs(S::ErrorControl));
}

TEST_CASE("CiA 301 §7.2.8.3.3: boot-up message is 0x700 + node-ID with one byte 0x00", "[nmt]") {
  NmtSlave slave(0x2A, test_support::null_logger());
  FrameQueue q;
  CHECK(slave.state() == NmtState::Initialising);
  slave.boot(TimePoint{} + 5ms, q);
  REQUIRE(q.frames.size() == 1);
  const Frame& f = q.frames[0];
  CHECK(f.id == 0x72A);
  CHECK(f.len == 1);
  CHECK(f.flags == 0);
  CHECK(bytes_of(f) == std::vector<std::uint8_t>{0x00});
  CHECK(slave.state() == NmtState::PreOperational);

  const Frame made = make_boot_up_frame(1);
  CHECK(made.id == 0x701);
  CHECK(bytes_of(made) == std::vector<std::uint8_t>{0x00});
}

TEST_CASE(
    "CiA 301 §7.3.2: power-on runs reset application, reset communication, boot-up, "
    "pre-operational",
    "[nmt]") {
  NmtSlave slave(5, test_support::null_logger());
  Recorder rec;
  rec.attach(slave);
  slave.boot(TimePoint{}, rec);
  CHECK(rec.log == std::vector<std::string>{"reset application", "reset communication",
                                            "send 705#00", "initialising -> pre-operational"});
}

TEST_CASE("CiA 301 §7.3.2.1: every module-control command from every state", "[nmt]") {
  using C = NmtCommand;
  using N = NmtState;
  struct Row {
    N from;
    C command;
    N to;
    std::vector<std::string> log;  // what the slave reports and sends
  };
  const std::vector<std::string> reset_node{"pre-operational -> initialising", "reset application",
                                            "reset communication", "send 705#00",
                                            "initialising -> pre-operational"};
  auto from = [](std::vector<std::string> v, const char* state) {
    v[0] = fmt::format("{} -> initialising", state);
    return v;
  };
  auto comm_only = [](std::vector<std::string> v) {
    v.erase(v.begin() + 1);
    return v;
  };
  const std::vector<Row> table{
      {N::PreOperational, C::Start, N::Operational, {"pre-operational -> operational"}},
      {N::PreOperational, C::Stop, N::Stopped, {"pre-operational -> stopped"}},
      {N::PreOperational, C::EnterPreOperational, N::PreOperational, {}},
      {N::PreOperational, C::ResetNode, N::PreOperational, reset_node},
      {N::PreOperational, C::ResetCommunication, N::PreOperational, comm_only(reset_node)},
      {N::Operational, C::Start, N::Operational, {}},
      {N::Operational, C::Stop, N::Stopped, {"operational -> stopped"}},
      {N::Operational,
       C::EnterPreOperational,
       N::PreOperational,
       {"operational -> pre-operational"}},
      {N::Operational, C::ResetNode, N::PreOperational, from(reset_node, "operational")},
      {N::Operational, C::ResetCommunication, N::PreOperational,
       comm_only(from(reset_node, "operational"))},
      {N::Stopped, C::Start, N::Operational, {"stopped -> operational"}},
      {N::Stopped, C::Stop, N::Stopped, {}},
      {N::Stopped, C::EnterPreOperational, N::PreOperational, {"stopped -> pre-operational"}},
      {N::Stopped, C::ResetNode, N::PreOperational, from(reset_node, "stopped")},
      {N::Stopped, C::ResetCommunication, N::PreOperational,
       comm_only(from(reset_node, "stopped"))},
  };
  for (const auto& row : table) {
    INFO("from " << to_string(row.from) << ", command '" << to_string(row.command) << "'");
    NmtSlave slave = booted_slave(5, row.from, TimePoint{});
    REQUIRE(slave.state() == row.from);
    Recorder rec;
    rec.attach(slave);
    slave.on_frame(nmt_frame(static_cast<std::uint8_t>(row.command), 5), TimePoint{} + 1s, rec);
    CHECK(slave.state() == row.to);
    CHECK(rec.log == row.log);
  }
}

TEST_CASE(
    "CiA 301 §7.2.8.3.1: commands addressed to node 0 reach every node, others only their node",
    "[nmt]") {
  NmtSlave a = booted_slave(1, NmtState::PreOperational, TimePoint{});
  NmtSlave b = booted_slave(2, NmtState::PreOperational, TimePoint{});
  FrameQueue q;
  auto deliver = [&](const Frame& f) {
    a.on_frame(f, TimePoint{}, q);
    b.on_frame(f, TimePoint{}, q);
  };
  deliver(nmt_frame(0x01, 2));
  CHECK(a.state() == NmtState::PreOperational);
  CHECK(b.state() == NmtState::Operational);
  deliver(nmt_frame(0x02, 0));
  CHECK(a.state() == NmtState::Stopped);
  CHECK(b.state() == NmtState::Stopped);
  deliver(nmt_frame(0x01, 3));  // a node that is not here
  CHECK(a.state() == NmtState::Stopped);
  CHECK(b.state() == NmtState::Stopped);
  deliver(nmt_frame(0x82, 0));
  REQUIRE(q.frames.size() == 2);
  CHECK(q.frames[0].id == 0x701);
  CHECK(q.frames[1].id == 0x702);
}

TEST_CASE("CiA 301 §7.2.8.3.1: malformed NMT frames change nothing", "[nmt]") {
  auto [logger, sink] = test_support::capturing_logger();
  NmtSlave slave(4, logger);
  FrameQueue q;
  slave.boot(TimePoint{}, q);
  q.frames.clear();

  Frame short_frame = nmt_frame(0x01, 4);
  short_frame.len = 1;
  Frame long_frame = nmt_frame(0x01, 4);
  long_frame.len = 3;
  Frame unknown_cs = nmt_frame(0x03, 4);
  Frame remote = nmt_frame(0x01, 4);
  remote.set(FrameFlag::Remote);
  Frame extended = nmt_frame(0x01, 4);
  extended.set(FrameFlag::Extended);
  Frame other_id = nmt_frame(0x01, 4);
  other_id.id = 0x001;
  for (const Frame& f : {short_frame, long_frame, unknown_cs, remote, extended, other_id}) {
    slave.on_frame(f, TimePoint{}, q);
  }
  CHECK(slave.state() == NmtState::PreOperational);
  CHECK(q.frames.empty());
  CHECK(sink->contains("unknown command specifier 0x03", spdlog::level::warn));
  CHECK(sink->contains("NMT frame of 1 bytes", spdlog::level::warn));
}

TEST_CASE("CiA 301 §7.3.2.2.1: no module control before the boot-up", "[nmt]") {
  NmtSlave slave(4, test_support::null_logger());
  FrameQueue q;
  slave.on_frame(nmt_frame(0x01, 4), TimePoint{}, q);
  slave.apply(NmtCommand::Stop, TimePoint{}, q);
  CHECK(slave.state() == NmtState::Initialising);
  CHECK(q.frames.empty());
}

TEST_CASE("CiA 301 §7.3.2: the reset callbacks see the time of the command", "[nmt]") {
  NmtSlave slave = booted_slave(9, NmtState::Operational, TimePoint{});
  std::vector<TimePoint> times;
  slave.on_reset([&](NmtReset, TimePoint t) { times.push_back(t); });
  std::vector<NmtStateChange> changes;
  slave.on_state_change([&](const NmtStateChange& c) { changes.push_back(c); });
  FrameQueue q;
  const TimePoint t = TimePoint{} + 1234567ns;
  slave.on_frame(nmt_frame(0x81, 9), t, q);
  REQUIRE(times.size() == 2);
  CHECK(times[0] == t);
  CHECK(times[1] == t);
  REQUIRE(changes.size() == 2);
  CHECK(changes[0].from == NmtState::Operational);
  CHECK(changes[0].to == NmtState::Initialising);
  CHECK(changes[1].to == NmtState::PreOperational);
  CHECK(changes[1].time == t);
}

TEST_CASE("CiA 305: a pending node-ID takes effect at reset communication", "[nmt]") {
  NmtSlave slave = booted_slave(9, NmtState::Operational, TimePoint{});
  CHECK(slave.set_pending_node_id(0) == ParamStatus::InvalidValue);
  CHECK(slave.set_pending_node_id(128) == ParamStatus::InvalidValue);
  REQUIRE(slave.set_pending_node_id(17) == ParamStatus::Ok);
  CHECK(slave.node_id() == 9);
  std::uint8_t id_seen_in_reset = 0;
  slave.on_reset([&](NmtReset r, TimePoint) {
    if (r == NmtReset::Communication)
      id_seen_in_reset = slave.node_id();
  });
  FrameQueue q;
  slave.on_frame(nmt_frame(0x82, 9), TimePoint{}, q);
  CHECK(slave.node_id() == 17);
  CHECK(id_seen_in_reset == 17);
  REQUIRE(q.frames.size() == 1);
  CHECK(q.frames[0].id == 0x711);
  // The old node-ID no longer addresses it.
  slave.on_frame(nmt_frame(0x01, 9), TimePoint{}, q);
  CHECK(slave.state() == NmtState::PreOperational);
  slave.on_frame(nmt_frame(0x01, 17), TimePoint{}, q);
  CHECK(slave.state() == NmtState::Operational);
}

TEST_CASE("CiA 305: a node without a valid node-ID stays in initialising and sends nothing",
          "[nmt]") {
  auto [logger, sink] = test_support::capturing_logger();
  NmtSlave slave(0, logger);
  FrameQueue q;
  slave.boot(TimePoint{}, q);
  CHECK(slave.state() == NmtState::Initialising);
  CHECK(q.frames.empty());
  CHECK(sink->contains("node-ID 0 is not in 1..127", spdlog::level::err));
}

TEST_CASE("CiA 301 0x1029: communication error behaviour", "[nmt]") {
  FrameQueue q;
  SECTION("0x00 (default): operational goes to pre-operational, other states stay") {
    NmtSlave slave = booted_slave(3, NmtState::Operational, TimePoint{});
    CHECK(slave.error_behaviour() == NmtErrorBehaviour::PreOperational);
    slave.communication_error(TimePoint{}, q);
    CHECK(slave.state() == NmtState::PreOperational);
    NmtSlave stopped = booted_slave(3, NmtState::Stopped, TimePoint{});
    stopped.communication_error(TimePoint{}, q);
    CHECK(stopped.state() == NmtState::Stopped);
  }
  SECTION("0x01: no state change") {
    NmtSlave slave = booted_slave(3, NmtState::Operational, TimePoint{});
    REQUIRE(slave.set_error_behaviour(0x01) == ParamStatus::Ok);
    slave.communication_error(TimePoint{}, q);
    CHECK(slave.state() == NmtState::Operational);
  }
  SECTION("0x02: stopped, from pre-operational too") {
    NmtSlave slave = booted_slave(3, NmtState::PreOperational, TimePoint{});
    REQUIRE(slave.set_error_behaviour(0x02) == ParamStatus::Ok);
    slave.communication_error(TimePoint{}, q);
    CHECK(slave.state() == NmtState::Stopped);
  }
  SECTION("reserved values are rejected and change nothing") {
    NmtSlave slave = booted_slave(3, NmtState::Operational, TimePoint{});
    CHECK(slave.set_error_behaviour(0x03) == ParamStatus::InvalidValue);
    CHECK(slave.set_error_behaviour(0x80) == ParamStatus::InvalidValue);
    CHECK(slave.error_behaviour() == NmtErrorBehaviour::PreOperational);
  }
  CHECK(q.frames.empty());
}

TEST_CASE("CiA 301 §7.2.8.3.1: NMT master command frames are byte-exact", "[nmt]") {
  NmtMaster master(test_support::null_logger());
  FrameQueue q;
  CHECK(master.start(5, q));
  CHECK(master.stop(5, q));
  CHECK(master.enter_pre_operational(0, q));
  CHECK(master.reset_node(127, q));
  CHECK(master.reset_communication(1, q));
  CHECK(master.command(NmtCommand::Start, kNmtAllNodes, q));
  // CiA 301 §7.2.8.3.1: COB-ID 0x000, byte 0 the command specifier, byte 1 the node-ID.
  using test_support::IsFrame;
  REQUIRE(q.frames.size() == 6);
  CHECK_THAT(q.frames[0], IsFrame(0x000, {0x01, 0x05}));
  CHECK_THAT(q.frames[1], IsFrame(0x000, {0x02, 0x05}));
  CHECK_THAT(q.frames[2], IsFrame(0x000, {0x80, 0x00}));
  CHECK_THAT(q.frames[3], IsFrame(0x000, {0x81, 0x7F}));
  CHECK_THAT(q.frames[4], IsFrame(0x000, {0x82, 0x01}));
  CHECK_THAT(q.frames[5], IsFrame(0x000, {0x01, 0x00}));
}

TEST_CASE("NMT master refuses a node-ID above 127 and says why", "[nmt]") {
  auto [logger, sink] = test_support::capturing_logger();
  NmtMaster master(logger);
  FrameQueue q;
  CHECK_FALSE(master.start(128, q));
  CHECK_FALSE(master.reset_node(255, q));
  CHECK(q.frames.empty());
  CHECK(sink->contains("node 128", spdlog::level::err));
}

TEST_CASE("CiA 301 §7.2.8.3.3: NMT master reports each boot-up per node", "[nmt]") {
  NmtMaster master(test_support::null_logger());
  std::vector<BootUpEvent> events;
  master.on_boot_up([&](const BootUpEvent& e) { events.push_back(e); });
  FrameQueue q;
  const TimePoint t1 = TimePoint{} + 10ms;
  const TimePoint t2 = TimePoint{} + 20ms;
  master.on_frame(make_boot_up_frame(3), t1, q);
  Frame heartbeat = make_boot_up_frame(3);
  heartbeat.data[0] = 0x05;
  master.on_frame(heartbeat, t1 + 1ms, q);  // a heartbeat is not a boot-up
  Frame two_bytes = make_boot_up_frame(4);
  two_bytes.len = 2;
  master.on_frame(two_bytes, t1 + 1ms, q);
  Frame remote = make_boot_up_frame(4);  // node guarding request
  remote.set(FrameFlag::Remote);
  master.on_frame(remote, t1 + 1ms, q);
  master.on_frame(make_boot_up_frame(3), t2, q);
  master.on_frame(make_boot_up_frame(4), t2, q);

  REQUIRE(events.size() == 3);
  CHECK(events[0].node == 3);
  CHECK(events[0].count == 1);
  CHECK(events[0].time == t1);
  CHECK(events[1].node == 3);
  CHECK(events[1].count == 2);
  CHECK(events[2].node == 4);
  CHECK(events[2].count == 1);
  CHECK(master.boot_up_count(3) == 2);
  CHECK(master.last_boot_up(3) == t2);
  CHECK(master.boot_up_count(5) == 0);
  CHECK_FALSE(master.last_boot_up(5).has_value());
  CHECK(master.boot_up_count(0) == 0);
  CHECK(q.frames.empty());
}

TEST_CASE("NMT master resets a slave and sees it boot up again", "[nmt]") {
  NmtMaster master(test_support::null_logger());
  NmtSlave slave = booted_slave(6, NmtState::Operational, TimePoint{});
  std::vector<std::uint8_t> booted;
  master.on_boot_up([&](const BootUpEvent& e) { booted.push_back(e.node); });
  FrameQueue to_slave;
  FrameQueue to_master;
  master.reset_node(0, to_slave);
  for (const Frame& f : to_slave.frames)
    slave.on_frame(f, TimePoint{} + 1ms, to_master);
  for (const Frame& f : to_master.frames)
    master.on_frame(f, TimePoint{} + 1ms, to_slave);
  CHECK(slave.state() == NmtState::PreOperational);
  CHECK(booted == std::vector<std::uint8_t>{6});
}
