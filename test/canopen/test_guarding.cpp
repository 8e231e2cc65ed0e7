// CiA 301 node guarding and life guarding: the master's NodeGuarding and the
// slave's LifeGuarding, alone and back to back on virtual time.

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <optional>
#include <vector>

#include "canopen/life_guarding.hpp"
#include "canopen/node_guarding.hpp"
#include "support/test_sink.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

constexpr TimePoint t0{};

/// A master and a slave wired back to back: what one sends reaches the other
/// at once (unless the link is cut); time runs from deadline to deadline.
struct Link {
  NodeGuarding master{test_support::null_logger()};
  LifeGuarding slave;
  bool connected = true;
  TimePoint now{};
  std::vector<NodeGuardingEvent> master_events;
  std::vector<LifeGuardingEvent> slave_events;
  std::vector<Frame> responses;

  explicit Link(std::uint8_t node) : slave(node, test_support::null_logger()) {
    master.on_event([this](const NodeGuardingEvent& e) { master_events.push_back(e); });
    slave.on_event([this](const LifeGuardingEvent& e) { slave_events.push_back(e); });
  }
  void run_until(TimePoint end) {
    for (;;) {
      std::optional<TimePoint> next = master.next_deadline();
      const auto s = slave.next_deadline();
      if (s && (!next || *s < *next))
        next = s;
      if (!next || *next > end)
        break;
      now = *next;
      FrameQueue from_slave;
      slave.on_time(now, from_slave);
      FrameQueue rtrs;
      master.on_time(now, rtrs);
      if (!connected)
        continue;
      for (const Frame& f : rtrs.frames) {
        FrameQueue answers;
        slave.on_frame(f, now, answers);
        for (const Frame& a : answers.frames) {
          responses.push_back(a);
          FrameQueue none;
          master.on_frame(a, now, none);
        }
      }
    }
    now = end;
  }
};

}  // namespace

TEST_CASE(
    "CiA 301 §7.2.8.3.2.1: the guarding response carries the NMT state and a toggle bit "
    "that alternates from 0",
    "[guarding]") {
  LifeGuarding slave(5, test_support::null_logger());
  slave.set_state(NmtState::PreOperational);
  FrameQueue out;
  const Frame rtr = make_guarding_request(5);
  CHECK(rtr.id == 0x705);
  CHECK(rtr.is_remote());
  for (int i = 0; i < 3; ++i)
    slave.on_frame(rtr, t0, out);
  slave.set_state(NmtState::Operational);
  slave.on_frame(rtr, t0, out);
  REQUIRE(out.frames.size() == 4);
  CHECK(out.frames[0].id == 0x705);
  CHECK(out.frames[0].len == 1);
  CHECK(out.frames[0].data[0] == 0x7F);
  CHECK(out.frames[1].data[0] == 0xFF);
  CHECK(out.frames[2].data[0] == 0x7F);
  CHECK(out.frames[3].data[0] == 0x85);

  // Reset communication: silent in initialising, the toggle starts at 0 again.
  slave.set_state(NmtState::Initialising);
  out.frames.clear();
  slave.on_frame(rtr, t0, out);
  CHECK(out.frames.empty());
  slave.set_state(NmtState::Stopped);
  slave.on_frame(rtr, t0, out);
  REQUIRE(out.frames.size() == 1);
  CHECK(out.frames[0].data[0] == 0x04);

  // Another node's RTR, and a data frame on 0x705, are not guarding requests.
  out.frames.clear();
  slave.on_frame(make_guarding_request(6), t0, out);
  slave.on_frame(Frame::make(0x705, {0x00}), t0, out);
  CHECK(out.frames.empty());
}

TEST_CASE("CiA 301 0x100C/0x100D: life-guarding event exactly at last RTR + guard time x factor",
          "[guarding]") {
  LifeGuarding slave(3, test_support::null_logger());
  std::vector<LifeGuardingEvent> events;
  slave.on_event([&](const LifeGuardingEvent& e) { events.push_back(e); });
  slave.set_state(NmtState::Operational);
  REQUIRE(slave.set_guard_time(100) == ParamStatus::Ok);
  REQUIRE(slave.set_life_time_factor(3) == ParamStatus::Ok);
  CHECK(slave.node_life_time() == 300ms);
  CHECK_FALSE(slave.next_deadline().has_value());  // starts with the first RTR

  FrameQueue out;
  slave.on_frame(make_guarding_request(3), t0 + 50ms, out);
  CHECK(slave.next_deadline() == t0 + 350ms);
  slave.on_time(t0 + 349ms, out);
  CHECK(events.empty());
  slave.on_time(t0 + 350ms, out);
  REQUIRE(events.size() == 1);
  CHECK(events[0].kind == LifeGuardingEventKind::Timeout);
  CHECK(events[0].time == t0 + 350ms);
  CHECK(slave.timed_out());
  CHECK_FALSE(slave.next_deadline().has_value());

  slave.on_frame(make_guarding_request(3), t0 + 1s, out);
  REQUIRE(events.size() == 2);
  CHECK(events[1].kind == LifeGuardingEventKind::Recovered);
  CHECK(events[1].time == t0 + 1s);
  CHECK_FALSE(slave.timed_out());

  // Factor 0: answers, but no life guarding.
  REQUIRE(slave.set_life_time_factor(0) == ParamStatus::Ok);
  slave.on_frame(make_guarding_request(3), t0 + 2s, out);
  CHECK_FALSE(slave.next_deadline().has_value());
  CHECK(out.frames.size() == 3);
}

TEST_CASE("CiA 301 §7.2.8.3.2: heartbeat producer time != 0 disables guarding on the slave",
          "[guarding]") {
  LifeGuarding slave(3, test_support::null_logger());
  slave.set_state(NmtState::Operational);
  (void)slave.set_guard_time(100);
  (void)slave.set_life_time_factor(2);
  FrameQueue out;
  slave.on_frame(make_guarding_request(3), t0, out);
  REQUIRE(slave.next_deadline().has_value());
  slave.set_heartbeat_producer_time(50);
  CHECK_FALSE(slave.enabled());
  CHECK_FALSE(slave.next_deadline().has_value());  // no life guarding either
  slave.on_frame(make_guarding_request(3), t0 + 10ms, out);
  CHECK(out.frames.size() == 1);
  slave.set_heartbeat_producer_time(0);
  slave.on_frame(make_guarding_request(3), t0 + 20ms, out);
  CHECK(out.frames.size() == 2);
}

TEST_CASE("CiA 301 §7.2.8.3.2.1: the master sends the RTR every guard time and follows the state",
          "[guarding]") {
  Link link(7);
  link.slave.set_state(NmtState::PreOperational);
  REQUIRE(link.master.start({.node = 7, .guard_time_ms = 100, .life_time_factor = 3}, t0) ==
          ParamStatus::Ok);
  link.run_until(t0 + 250ms);
  REQUIRE(link.responses.size() == 3);  // RTRs at 0, 100, 200 ms
  CHECK(link.master.remote_state(7) == NmtState::PreOperational);
  REQUIRE(link.master_events.size() == 1);
  CHECK(link.master_events[0].kind == NodeGuardingEventKind::StateChanged);
  link.slave.set_state(NmtState::Operational);
  link.run_until(t0 + 350ms);
  CHECK(link.master.remote_state(7) == NmtState::Operational);
  CHECK(link.master_events.size() == 2);
  CHECK(link.master.next_deadline() == t0 + 400ms);

  CHECK(link.master.start({.node = 0, .guard_time_ms = 100, .life_time_factor = 3}, t0) ==
        ParamStatus::InvalidValue);
  CHECK(link.master.start({.node = 8, .guard_time_ms = 0, .life_time_factor = 3}, t0) ==
        ParamStatus::InvalidValue);
  CHECK(link.master.start({.node = 8, .guard_time_ms = 100, .life_time_factor = 0}, t0) ==
        ParamStatus::InvalidValue);
}

TEST_CASE(
    "CiA 301: node-guarding event after life time factor unanswered RTRs, life-guarding "
    "event on the slave, both recover",
    "[guarding]") {
  Link link(2);
  link.slave.set_state(NmtState::Operational);
  (void)link.slave.set_guard_time(100);
  (void)link.slave.set_life_time_factor(3);
  REQUIRE(link.master.start({.node = 2, .guard_time_ms = 100, .life_time_factor = 3}, t0) ==
          ParamStatus::Ok);
  link.run_until(t0 + 250ms);  // answered at 0, 100, 200 ms
  link.connected = false;
  link.run_until(t0 + 1s);  // the RTR at 1000 ms is lost too
  // Unanswered: the RTRs at 300, 400, 500 ms; the third one's guard time ends at 600 ms.
  const auto is_timeout = [](const NodeGuardingEvent& e) {
    return e.kind == NodeGuardingEventKind::Timeout;
  };
  REQUIRE(std::count_if(link.master_events.begin(), link.master_events.end(), is_timeout) == 1);
  const auto timeout =
      *std::find_if(link.master_events.begin(), link.master_events.end(), is_timeout);
  CHECK(timeout.node == 2);
  CHECK(timeout.time == t0 + 600ms);
  CHECK(timeout.state == NmtState::Operational);
  CHECK(link.master.timed_out(2));
  // The slave's last RTR was at 200 ms: life time 300 ms.
  REQUIRE(link.slave_events.size() == 1);
  CHECK(link.slave_events[0].kind == LifeGuardingEventKind::Timeout);
  CHECK(link.slave_events[0].time == t0 + 500ms);

  link.connected = true;
  link.run_until(t0 + 1150ms);  // the RTR at 1100 ms is answered
  CHECK_FALSE(link.master.timed_out(2));
  CHECK(link.master_events.back().kind == NodeGuardingEventKind::Recovered);
  CHECK(link.master_events.back().time == t0 + 1100ms);
  REQUIRE(link.slave_events.size() == 2);
  CHECK(link.slave_events[1].kind == LifeGuardingEventKind::Recovered);
}

TEST_CASE(
    "CiA 301 §7.2.8.3.2.1: a wrong toggle bit is a missed answer, a boot-up restarts the "
    "toggle",
    "[guarding]") {
  NodeGuarding master(test_support::null_logger());
  std::vector<NodeGuardingEvent> events;
  master.on_event([&](const NodeGuardingEvent& e) { events.push_back(e); });
  REQUIRE(master.start({.node = 4, .guard_time_ms = 10, .life_time_factor = 2}, t0) ==
          ParamStatus::Ok);
  FrameQueue out;
  master.on_time(t0, out);
  REQUIRE(out.frames.size() == 1);
  master.on_frame(make_guarding_response(4, NmtState::Operational, true), t0, out);  // first: any
  master.on_time(t0 + 10ms, out);
  master.on_frame(make_guarding_response(4, NmtState::Operational, true), t0 + 10ms,
                  out);  // again 1
  CHECK(events.back().kind == NodeGuardingEventKind::ToggleError);
  master.on_time(t0 + 20ms, out);  // miss 1
  master.on_frame(make_guarding_response(4, NmtState::Operational, true), t0 + 20ms, out);
  master.on_time(t0 + 30ms, out);  // miss 2: the node-guarding event
  CHECK(master.timed_out(4));
  CHECK(events.back().kind == NodeGuardingEventKind::Timeout);
  CHECK(events.back().time == t0 + 30ms);

  // The node boots again: its first answer has toggle 0 and is accepted.
  master.on_frame(Frame::make(0x704, {0x00}), t0 + 35ms, out);
  CHECK(events.back().kind == NodeGuardingEventKind::BootUp);
  CHECK(master.remote_state(4) == NmtState::Initialising);
  master.on_frame(make_guarding_response(4, NmtState::PreOperational, false), t0 + 36ms, out);
  CHECK_FALSE(master.timed_out(4));
  CHECK(master.remote_state(4) == NmtState::PreOperational);
  CHECK(master.stop(4));
  CHECK_FALSE(master.stop(4));
  CHECK_FALSE(master.next_deadline().has_value());
}
