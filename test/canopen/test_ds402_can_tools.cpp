// The parts of ds402-can that have no I/O: the socketcand protocol
// (linux-can/socketcand doc/protocol.md), candump's filter syntax (can-utils
// candump.c) and canplayer's timing (can-utils canplayer.c).

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <string>

#include "can_player.hpp"
#include "candump_filter.hpp"
#include "socketcand_bridge.hpp"
#include "socketcand_protocol.hpp"

using namespace canopen;
using namespace canopen::socketcand;
using namespace std::chrono_literals;

namespace {

Frame extended(std::uint32_t id) {
  Frame f = Frame::make(id, {0x01});
  f.set(FrameFlag::Extended);
  return f;
}

}  // namespace

TEST_CASE("socketcand: open, rawmode and send, as python-can's client speaks them", "[socketcand]") {
  SocketcandSession s("ipcdemo");
  auto out = s.feed("< open ipcdemo >");
  REQUIRE(out.replies == std::vector<std::string>{"< ok >"});
  CHECK_FALSE(s.raw());
  out = s.feed("< rawmode >");
  REQUIRE(out.replies == std::vector<std::string>{"< ok >"});
  CHECK(s.raw());
  // python-can: f"< send {can_id:X} {length:X} {bytes_string} >", bytes as "{:x}"
  out = s.feed("< send 601 8 40 0 10 0 0 0 0 0 >");
  CHECK(out.replies.empty());
  REQUIRE(out.frames.size() == 1);
  CHECK(out.frames[0] == Frame::make(0x601, {0x40, 0x00, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00}));
  CHECK(s.errors() == 0);
}

TEST_CASE("socketcand: messages split and joined anywhere in the byte stream", "[socketcand]") {
  SocketcandSession s("ipcdemo");
  CHECK(s.feed("< op").replies.empty());
  CHECK(s.feed("en ipcdemo >< raw").replies == std::vector<std::string>{"< ok >"});
  auto out = s.feed("mode >\n< send 12345678 2 a bb >< send 7FF 0 >");
  CHECK(out.replies == std::vector<std::string>{"< ok >"});
  REQUIRE(out.frames.size() == 2);
  CHECK(out.frames[0].is_extended());
  CHECK(out.frames[0].id == 0x12345678);
  CHECK(out.frames[0].len == 2);
  CHECK(out.frames[0].data[0] == 0x0A);
  CHECK(out.frames[0].data[1] == 0xBB);
  CHECK(out.frames[1] == Frame::make(0x7FF, std::span<const std::uint8_t>{}));
}

TEST_CASE("socketcand: bad messages are answered < error ... > and the session goes on", "[socketcand]") {
  SocketcandSession s("ipcdemo");
  // Every reply is one message: a client splits at the first '>' (python-can does).
  auto first = [](const SocketcandSession::Output& o) {
    for (const auto& r : o.replies) {
      CHECK(std::count(r.begin(), r.end(), '<') == 1);
      CHECK(std::count(r.begin(), r.end(), '>') == 1);
    }
    return o.replies.empty() ? std::string() : o.replies[0];
  };
  CHECK(first(s.feed("< rawmode >")) == "< error open the bus first: open ipcdemo >");
  CHECK(first(s.feed("< open can0 >")) == "< error no bus 'can0': this bridge serves 'ipcdemo' >");
  CHECK(first(s.feed("< open ipcdemo >")) == "< ok >");
  CHECK(first(s.feed("< open ipcdemo >")) == "< error a bus is already open on this connection >");
  CHECK(first(s.feed("< send 601 3 1 2 >")) == "< error send length 3 but 2 data bytes follow >");
  CHECK(first(s.feed("< send 601 9 1 2 3 4 5 6 7 8 9 >")).find("is not 0-8") != std::string::npos);
  CHECK(first(s.feed("< send 2FFFFFFF 0 >")).find("at most 1FFFFFFF") != std::string::npos);
  CHECK(first(s.feed("< send 601 1 1FF >")).find("data byte 0 '1FF'") != std::string::npos);
  CHECK(first(s.feed("< add 1 0 123 8 >")).find("'add' is not supported") != std::string::npos);
  CHECK(first(s.feed("garbage")) == "< error expected a message in angle brackets >");
  CHECK(first(s.feed("< echo >")) == "< echo >");
  CHECK(s.errors() == 9);
  CHECK(s.feed("< send 123 1 ff >").frames.size() == 1);
  // An error text never carries '<' or '>' of the client's: they would cut the message.
  SocketcandSession t("ipcdemo");
  CHECK(first(t.feed("< open a<b >")) == "< error no bus 'a?b': this bridge serves 'ipcdemo' >");
}

TEST_CASE("socketcand: a message too long or too many errors drops the client", "[socketcand]") {
  SocketcandSession s("ipcdemo");
  auto out = s.feed("<" + std::string(SocketcandSession::kMaxMessage + 1, 'x'));
  CHECK(out.close);
  CHECK(out.close_reason.find("longer than 256") != std::string::npos);

  SocketcandSession t("ipcdemo");
  bool closed = false;
  for (std::uint32_t i = 0; i < SocketcandSession::kMaxErrors && !closed; ++i)
    closed = t.feed("< nonsense >").close;
  CHECK(closed);
  CHECK(t.errors() == SocketcandSession::kMaxErrors);
}

TEST_CASE("socketcand: the frame message, byte for byte", "[socketcand]") {
  RxFrame rx{Frame::make(0x581, {0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00}),
             1'700'000'000'123'456'789ns};
  CHECK(frame_message(rx) == "< frame 581 1700000000.123456 4300100092010200 >");
  CHECK(frame_message(RxFrame{extended(0x1234), 5'000'001'000ns}) == "< frame 00001234 5.000001 01 >");
  CHECK(frame_message(RxFrame{Frame::make(0x080, std::span<const std::uint8_t>{}), 0ns}) ==
        "< frame 080 0.000000  >");
  Frame remote = Frame::make(0x123, std::span<const std::uint8_t>{});
  remote.set(FrameFlag::Remote);
  remote.len = 4;
  CHECK_FALSE(frame_message(RxFrame{remote, 0ns}));
  Frame fd = Frame::make(0x123, {1, 2});
  fd.set(FrameFlag::Fd);
  CHECK_FALSE(frame_message(RxFrame{fd, 0ns}));
}

TEST_CASE("candump filters: <id>:<mask>, <id>~<mask>, #<err>, j", "[candump]") {
  const auto a = parse_candump_argument("ipc:demo,580:780,0~700");
  CHECK(a.uri == "ipc:demo");
  REQUIRE(a.filters.size() == 2);
  CHECK(a.passes(Frame::make(0x581, {0})));   // first filter
  CHECK(a.passes(Frame::make(0x701, {0})));   // second: not 0x000-0x0FF
  CHECK_FALSE(a.passes(Frame::make(0x080, {})));  // neither
  CHECK_FALSE(a.passes(Frame::make(0x000, {1, 5})));

  // The kernel's rule: a mask without CAN_EFF_FLAG lets 0x123 pass in both formats.
  const auto b = parse_candump_argument("vcan0,123:7FF");
  CHECK(b.passes(Frame::make(0x123, {})));
  CHECK(b.passes(extended(0x123)));
  CHECK_FALSE(b.passes(Frame::make(0x124, {})));
  // 8 digits: an extended id; C00007FF compares format and remote flag too.
  const auto c = parse_candump_argument("vcan0,00000123:C00007FF");
  CHECK(c.passes(extended(0x123)));
  CHECK_FALSE(c.passes(Frame::make(0x123, {})));

  // j: all must pass.
  const auto j = parse_candump_argument("ipc:x,500:700,00F~00F,j");
  CHECK(j.join);
  CHECK(j.passes(Frame::make(0x581, {})));
  CHECK_FALSE(j.passes(Frame::make(0x58F, {})));  // low nibble F: the second drops it
  CHECK_FALSE(j.passes(Frame::make(0x481, {})));  // not 0x5xx: the first drops it
  const auto any = parse_candump_argument("ipc:x,500:700,00F~00F");
  CHECK(any.passes(Frame::make(0x481, {})));      // without j, one is enough

  // Error frames pass by class only, and only with #mask.
  Frame err = Frame::make(0x004, {0, 4, 0, 0, 0, 0, 0, 0});  // CAN_ERR_CRTL
  err.set(FrameFlag::Error);
  CHECK_FALSE(parse_candump_argument("ipc:x").passes(err));
  CHECK(parse_candump_argument("ipc:x,#4").passes(err));
  CHECK_FALSE(parse_candump_argument("ipc:x,#FFFFFFFB").passes(err));
  CHECK(parse_candump_argument("ipc:x").passes(Frame::make(0x123, {})));
}

TEST_CASE("candump filters: bad filters say which and what the forms are", "[candump]") {
  auto message = [](const char* text) -> std::string {
    try {
      (void)parse_candump_argument(text);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(no error)";
  };
  CHECK(message("ipc:x,123").find("bad filter '123': no ':' or '~'") != std::string::npos);
  CHECK(message("ipc:x,12G:7FF").find("can_id is not 1-8 hex digits") != std::string::npos);
  CHECK(message("ipc:x,123:").find("can_mask is not 1-8 hex digits") != std::string::npos);
  CHECK(message("ipc:x,,123:7FF").find("empty filter") != std::string::npos);
  CHECK(message("ipc:x,#zz").find("bad error filter '#zz'") != std::string::npos);
  CHECK(message("ipc:x,123:7FF").find("<can_id>~<can_mask>") == std::string::npos);  // valid
}

TEST_CASE("play: the log's timing from the first frame, never early, each pass afresh", "[play]") {
  const std::string log =
      "(1700000000.000000) vcan0 181#01\n"
      "\n"
      "(1700000000.250000) vcan0 20000004#0004000000000000\n"
      "(1700000000.500000) can1 12345678#AABB R\n"
      "(1700000000.400000) vcan0 123#R\n";  // earlier than the one before: at once
  const auto script = make_play_script(log, false, 1ms);
  REQUIRE(script.steps.size() == 3);
  CHECK(script.error_frames_skipped == 1);
  CHECK(script.steps[0].at == 0ns);
  CHECK(script.steps[1].at == 500ms);
  CHECK(script.steps[1].frame.id == 0x12345678);
  CHECK(script.steps[2].at == 500ms);
  CHECK(script.steps[2].frame.is_remote());

  const auto fixed = make_play_script(log, true, 10ms);
  REQUIRE(fixed.steps.size() == 3);
  CHECK(fixed.steps[1].at == 10ms);
  CHECK(fixed.steps[2].at == 20ms);
}

TEST_CASE("play: a bad line names its number and nothing is scheduled", "[play]") {
  try {
    (void)make_play_script("(1.000000) vcan0 181#01\n(2.000000) vcan0 181#0\n", false, 1ms);
    FAIL("a bad line was accepted");
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("line 2:") == 0);
  }
}

TEST_CASE("socketcand: --listen HOST:PORT, loopback or not", "[socketcand]") {
  const auto a = ListenAddress::parse("127.0.0.1:29536");
  CHECK(a.host == "127.0.0.1");
  CHECK(a.port == 29536);
  CHECK(a.loopback());
  CHECK(ListenAddress::parse("127.1.2.3:0").port == 0);
  CHECK_FALSE(ListenAddress::parse("0.0.0.0:29536").loopback());
  auto message = [](const char* text) -> std::string {
    try {
      (void)ListenAddress::parse(text);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(no error)";
  };
  CHECK(message("127.0.0.1").find("is not HOST:PORT") != std::string::npos);
  CHECK(message(":29536").find("is not HOST:PORT") != std::string::npos);
  CHECK(message("localhost:29536").find("not an IPv4 address") != std::string::npos);
  CHECK(message("127.0.0.1:65536").find("is not 0-65535") != std::string::npos);
  CHECK(message("127.0.0.1:-1").find("is not 0-65535") != std::string::npos);
}
