// CiA 301 §7.2.4 SDO client: its requests byte by byte, its aborts, its
// timeouts, its queue, and client and server wired back-to-back through
// FrameQueues (no bus), with lost and corrupted frames.

#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "canopen/od.hpp"
#include "canopen/od_communication.hpp"
#include "canopen/sdo_client.hpp"
#include "canopen/sdo_server.hpp"
#include "support/test_sink.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes pattern(std::size_t n, unsigned seed) {
  Bytes b(n);
  for (std::size_t i = 0; i < n; ++i) b[i] = static_cast<std::uint8_t>(i * 31 + seed * 17 + (i >> 9));
  return b;
}

Bytes abort_bytes(std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
  return {0x80, static_cast<std::uint8_t>(index), static_cast<std::uint8_t>(index >> 8), sub,
          static_cast<std::uint8_t>(code), static_cast<std::uint8_t>(code >> 8), static_cast<std::uint8_t>(code >> 16),
          static_cast<std::uint8_t>(code >> 24)};
}

/// A client for node 5 fed by hand: the test plays the server.
struct Client {
  SdoClient client{5, test_support::null_logger()};
  FrameQueue out;
  TimePoint now{};
  std::vector<SdoResult> results;
  std::vector<Bytes> data;  // copies of results' data

  SdoClient::Callback record() {
    return [this](const SdoResult& r) {
      results.push_back(r);
      data.emplace_back(r.data.begin(), r.data.end());
      results.back().data = {};
    };
  }
  std::vector<Bytes> sent() {
    std::vector<Bytes> r;
    for (const Frame& f : out.frames) {
      CHECK(f.id == 0x605);
      CHECK(f.len == 8);
      r.emplace_back(f.data.begin(), f.data.begin() + f.len);
    }
    out.frames.clear();
    return r;
  }
  std::vector<Bytes> reply(const Bytes& bytes) {
    client.on_frame(Frame::make(0x585, bytes), now, out);
    return sent();
  }
};

/// Client (node 3) and server wired back-to-back; `lose` and `corrupt` act on frames in transit.
struct Link {
  ObjectDictionary od;
  SdoServer server;
  SdoClient client;
  FrameQueue to_server;
  FrameQueue to_client;
  TimePoint now{};
  std::function<bool(std::size_t n, const Frame&)> lose_to_server = [](std::size_t, const Frame&) { return false; };
  std::function<bool(std::size_t n, const Frame&)> lose_to_client = [](std::size_t, const Frame&) { return false; };
  std::function<void(std::size_t n, Frame&)> corrupt_to_client = [](std::size_t, Frame&) {};
  std::size_t n_to_server = 0;
  std::size_t n_to_client = 0;

  static ObjectDictionary& setup(ObjectDictionary& od) {
    od::CommunicationConfig c;
    c.node_id = 3;
    od::add_communication_objects(od, c);
    od.add_var(0x2000, {.name = "u32", .type = DataType::Unsigned32});
    od.add_var(0x2001, {.name = "i16", .type = DataType::Integer16, .low_limit = -100, .high_limit = 100});
    od.add_var(0x2011, {.name = "domain", .type = DataType::Domain});
    return od;
  }

  explicit Link(SdoClientConfig cc = {}, SdoServerConfig sc = {})
      : server(setup(od), 3, test_support::null_logger(), sc), client(3, test_support::null_logger(), cc) {}

  /// Delivers frames both ways, and advances virtual time to the next deadline
  /// when nothing is in flight, until both engines are idle.
  void run() {
    for (int guard = 0; guard < 1'000'000; ++guard) {
      if (!to_server.frames.empty() || !to_client.frames.empty()) {
        std::vector<Frame> a;
        a.swap(to_server.frames);
        for (const Frame& f : a) {
          if (!lose_to_server(n_to_server++, f)) server.on_frame(f, now, to_client);
        }
        std::vector<Frame> b;
        b.swap(to_client.frames);
        for (Frame& f : b) {
          corrupt_to_client(n_to_client, f);
          if (!lose_to_client(n_to_client++, f)) client.on_frame(f, now, to_server);
        }
        continue;
      }
      std::optional<TimePoint> t = server.next_deadline();
      if (const auto c = client.next_deadline(); c && (!t || *c < *t)) t = c;
      if (!t) return;
      now = std::max(now, *t);
      server.on_time(now, to_client);
      client.on_time(now, to_server);
    }
    FAIL("the transfer did not finish");
  }

  SdoResult upload(std::uint16_t index, SdoRequestOptions o, Bytes& got) {
    SdoResult result;
    bool called = false;
    client.upload(now, to_server, index, 0, [&](const SdoResult& r) {
      result = r;
      got.assign(r.data.begin(), r.data.end());
      called = true;
    }, o);
    run();
    REQUIRE(called);
    return result;
  }
  SdoResult download(std::uint16_t index, const Bytes& value, SdoRequestOptions o) {
    SdoResult result;
    bool called = false;
    client.download(now, to_server, index, 0, value, [&](const SdoResult& r) {
      result = r;
      called = true;
    }, o);
    run();
    REQUIRE(called);
    return result;
  }
  Bytes value(std::uint16_t index) { return Bytes(od.at(index, 0).bytes().begin(), od.at(index, 0).bytes().end()); }
};

}  // namespace

TEST_CASE("CiA 301 §7.2.4.3.3: the client downloads 1..4 bytes expedited", "[sdo]") {
  Client c;
  c.client.download_value(c.now, c.out, 0x6060, 0, std::int8_t{6}, c.record());
  CHECK(c.sent() == std::vector<Bytes>{{0x2F, 0x60, 0x60, 0x00, 0x06, 0, 0, 0}});
  CHECK(c.reply({0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0}).empty());
  c.client.download_value(c.now, c.out, 0x6040, 0, std::uint16_t{0x000F}, c.record());
  CHECK(c.sent() == std::vector<Bytes>{{0x2B, 0x40, 0x60, 0x00, 0x0F, 0x00, 0, 0}});
  CHECK(c.reply({0x60, 0x40, 0x60, 0x00, 0, 0, 0, 0}).empty());
  c.client.download(c.now, c.out, 0x2003, 1, Bytes{1, 2, 3}, c.record());
  CHECK(c.sent() == std::vector<Bytes>{{0x27, 0x03, 0x20, 0x01, 1, 2, 3, 0}});
  CHECK(c.reply({0x60, 0x03, 0x20, 0x01, 0, 0, 0, 0}).empty());
  c.client.download_value(c.now, c.out, 0x607A, 0, std::int32_t{-2}, c.record());
  CHECK(c.sent() == std::vector<Bytes>{{0x23, 0x7A, 0x60, 0x00, 0xFE, 0xFF, 0xFF, 0xFF}});
  CHECK(c.reply({0x60, 0x7A, 0x60, 0x00, 0, 0, 0, 0}).empty());
  REQUIRE(c.results.size() == 4);
  for (const auto& r : c.results) CHECK(r);
  CHECK(c.results[3].index == 0x607A);
  CHECK(c.results[3].node == 5);
}

TEST_CASE("CiA 301 §7.2.4.3.5: the client downloads 0 and 8 bytes segmented", "[sdo]") {
  Client c;
  c.client.download(c.now, c.out, 0x2011, 0, Bytes{}, c.record());
  CHECK(c.sent() == std::vector<Bytes>{{0x21, 0x11, 0x20, 0x00, 0, 0, 0, 0}});
  CHECK(c.reply({0x60, 0x11, 0x20, 0x00, 0, 0, 0, 0}) == std::vector<Bytes>{{0x0F, 0, 0, 0, 0, 0, 0, 0}});
  CHECK(c.reply({0x20, 0, 0, 0, 0, 0, 0, 0}).empty());
  REQUIRE(c.results.size() == 1);
  CHECK(c.results[0]);
  c.client.download_string(c.now, c.out, 0x2010, 0, "abcdefgh", c.record());
  CHECK(c.sent() == std::vector<Bytes>{{0x21, 0x10, 0x20, 0x00, 8, 0, 0, 0}});
  CHECK(c.reply({0x60, 0x10, 0x20, 0x00, 0, 0, 0, 0}) ==
        std::vector<Bytes>{{0x00, 'a', 'b', 'c', 'd', 'e', 'f', 'g'}});
  CHECK(c.reply({0x20, 0, 0, 0, 0, 0, 0, 0}) == std::vector<Bytes>{{0x1D, 'h', 0, 0, 0, 0, 0, 0}});
  CHECK(c.reply({0x30, 0, 0, 0, 0, 0, 0, 0}).empty());
  REQUIRE(c.results.size() == 2);
  CHECK(c.results[1]);
}

TEST_CASE("CiA 301 §7.2.4.3.6: the client uploads expedited, with and without size", "[sdo]") {
  Client c;
  c.client.upload(c.now, c.out, 0x6041, 0, c.record());
  CHECK(c.sent() == std::vector<Bytes>{{0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0}});
  CHECK(c.reply({0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0xEE, 0xEE}).empty());
  c.client.upload(c.now, c.out, 0x1000, 0, c.record());
  c.sent();
  CHECK(c.reply({0x42, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00}).empty());  // size not indicated: 4 bytes
  REQUIRE(c.results.size() == 2);
  CHECK(c.data[1] == Bytes{0x92, 0x01, 0x02, 0x00});
  SdoResult r = c.results[0];
  r.data = c.data[0];
  CHECK(r.value<std::uint16_t>() == 0x0237);
  std::error_code ec;
  CHECK(r.value<std::uint16_t>(ec) == 0x0237);
  CHECK(!ec);
  CHECK(r.value<std::uint32_t>(ec) == 0);
  CHECK(ec == SdoAbort::LengthMismatch);
  CHECK_THROWS_WITH(r.value<std::uint32_t>(),
                    "node 5 0x6041:00: SDO abort 0x06070010 (data type does not match, length of service "
                    "parameter does not match)");
}

TEST_CASE("CiA 301 §7.2.4.3.17: an abort from the server completes the request with its code", "[sdo]") {
  Client c;
  c.client.upload(c.now, c.out, 0x6098, 0, c.record());
  c.sent();
  CHECK(c.reply(abort_bytes(0x6098, 0, 0x0609'0030)).empty());  // the client answers nothing
  REQUIRE(c.results.size() == 1);
  const SdoResult& r = c.results[0];
  CHECK_FALSE(r);
  CHECK(r.remote);
  CHECK(r.abort_code() == SdoAbort::InvalidValue);
  CHECK_FALSE(r.timed_out());
  CHECK_THROWS_WITH(r.throw_if_error(), "node 5 0x6098:00: SDO abort 0x06090030 (value range of parameter exceeded)");
  try {
    r.throw_if_error();
  } catch (const SdoError& e) {
    CHECK(e.node() == 5);
    CHECK(e.index() == 0x6098);
    CHECK(e.abort_code() == SdoAbort::InvalidValue);
  }
  CHECK_FALSE(c.client.busy());
}

TEST_CASE("CiA 301 §7.2.4.3.17: the client aborts 0x05030000, 0x05040001, 0x06070010", "[sdo]") {
  Client c;
  SECTION("toggle bit not alternated in an upload segment") {
    c.client.upload(c.now, c.out, 0x2010, 0, c.record());
    c.sent();
    CHECK(c.reply({0x41, 0x10, 0x20, 0x00, 20, 0, 0, 0}) == std::vector<Bytes>{{0x60, 0, 0, 0, 0, 0, 0, 0}});
    CHECK(c.reply({0x00, 1, 2, 3, 4, 5, 6, 7}) == std::vector<Bytes>{{0x70, 0, 0, 0, 0, 0, 0, 0}});
    CHECK(c.reply({0x00, 1, 2, 3, 4, 5, 6, 7}) == std::vector<Bytes>{abort_bytes(0x2010, 0, 0x0503'0000)});
    REQUIRE(c.results.size() == 1);
    CHECK(c.results[0].abort_code() == SdoAbort::ToggleBitNotAlternated);
    CHECK_FALSE(c.results[0].remote);
  }
  SECTION("toggle bit not alternated in a download segment response") {
    c.client.download(c.now, c.out, 0x2010, 0, pattern(10, 1), c.record());
    c.sent();
    CHECK(c.reply({0x60, 0x10, 0x20, 0x00, 0, 0, 0, 0}).size() == 1);
    CHECK(c.reply({0x30, 0, 0, 0, 0, 0, 0, 0}) == std::vector<Bytes>{abort_bytes(0x2010, 0, 0x0503'0000)});
  }
  SECTION("an unexpected command specifier") {
    c.client.upload(c.now, c.out, 0x2000, 0, c.record());
    c.sent();
    CHECK(c.reply({0x60, 0x00, 0x20, 0x00, 0, 0, 0, 0}) == std::vector<Bytes>{abort_bytes(0x2000, 0, 0x0504'0001)});
    CHECK(c.results.at(0).abort_code() == SdoAbort::InvalidCommand);
  }
  SECTION("more or fewer bytes than the server announced") {
    c.client.upload(c.now, c.out, 0x2010, 0, c.record());
    c.sent();
    CHECK(c.reply({0x41, 0x10, 0x20, 0x00, 8, 0, 0, 0}).size() == 1);
    CHECK(c.reply({0x0B, 1, 2, 3, 4, 5, 6, 7}) == std::vector<Bytes>{abort_bytes(0x2010, 0, 0x0607'0010)});
  }
  SECTION("a response for another object is a late one: ignored") {
    c.client.upload(c.now, c.out, 0x2000, 0, c.record());
    c.sent();
    CHECK(c.reply({0x43, 0x41, 0x60, 0x00, 1, 2, 3, 4}).empty());
    CHECK(c.client.busy());
    CHECK(c.reply({0x43, 0x00, 0x20, 0x00, 1, 2, 3, 4}).empty());
    CHECK(c.data.at(0) == Bytes{1, 2, 3, 4});
    CHECK(c.results.at(0));
  }
  SECTION("frames of the wrong length are ignored") {
    c.client.upload(c.now, c.out, 0x2000, 0, c.record());
    c.sent();
    c.client.on_frame(Frame::make(0x585, {0x43, 0x00, 0x20, 0x00, 1, 2, 3}), c.now, c.out);
    c.client.on_frame(Frame::make(0x585, {0x80}), c.now, c.out);
    CHECK(c.sent().empty());
    CHECK(c.client.busy());
  }
}

TEST_CASE("CiA 301 §7.2.4.3.17: the client aborts block transfers 0x05040002, 0x05040003, 0x05040004", "[sdo]") {
  Client c;
  const SdoRequestOptions block{.block = true};
  SECTION("invalid block size from the server") {
    c.client.download(c.now, c.out, 0x2011, 0, pattern(20, 1), c.record(), block);
    CHECK(c.sent() == std::vector<Bytes>{{0xC6, 0x11, 0x20, 0x00, 20, 0, 0, 0}});
    CHECK(c.reply({0xA4, 0x11, 0x20, 0x00, 0, 0, 0, 0}) == std::vector<Bytes>{abort_bytes(0x2011, 0, 0x0504'0002)});
  }
  SECTION("an acknowledgement beyond what was sent") {
    c.client.download(c.now, c.out, 0x2011, 0, pattern(20, 1), c.record(), block);
    c.sent();
    CHECK(c.reply({0xA4, 0x11, 0x20, 0x00, 2, 0, 0, 0}).size() == 2);
    CHECK(c.reply({0xA2, 3, 2, 0, 0, 0, 0, 0}) == std::vector<Bytes>{abort_bytes(0x2011, 0, 0x0504'0003)});
  }
  SECTION("a CRC that does not match the data") {
    c.client.upload(c.now, c.out, 0x2011, 0, c.record(), block);
    CHECK(c.sent() == std::vector<Bytes>{{0xA4, 0x11, 0x20, 0x00, 127, 0, 0, 0}});
    CHECK(c.reply({0xC6, 0x11, 0x20, 0x00, 3, 0, 0, 0}) == std::vector<Bytes>{{0xA3, 0, 0, 0, 0, 0, 0, 0}});
    CHECK(c.reply({0x81, 'a', 'b', 'c', 0, 0, 0, 0}) == std::vector<Bytes>{{0xA2, 1, 127, 0, 0, 0, 0, 0}});
    // CRC-16-CCITT of "abc" is 0x9DD6.
    CHECK(c.reply({0xD1, 0xD7, 0x9D, 0, 0, 0, 0, 0}) == std::vector<Bytes>{abort_bytes(0x2011, 0, 0x0504'0004)});
    CHECK(c.results.at(0).abort_code() == SdoAbort::CrcError);
  }
  SECTION("a good CRC") {
    c.client.upload(c.now, c.out, 0x2011, 0, c.record(), block);
    c.sent();
    c.reply({0xC6, 0x11, 0x20, 0x00, 3, 0, 0, 0});
    c.reply({0x81, 'a', 'b', 'c', 0, 0, 0, 0});
    CHECK(c.reply({0xD1, 0xD6, 0x9D, 0, 0, 0, 0, 0}) == std::vector<Bytes>{{0xA1, 0, 0, 0, 0, 0, 0, 0}});
    CHECK(c.data.at(0) == Bytes{'a', 'b', 'c'});
  }
  SECTION("a sequence number of 0") {
    c.client.upload(c.now, c.out, 0x2011, 0, c.record(), block);
    c.sent();
    c.reply({0xC6, 0x11, 0x20, 0x00, 3, 0, 0, 0});
    CHECK(c.reply({0x00, 'a', 'b', 'c', 0, 0, 0, 0}) == std::vector<Bytes>{abort_bytes(0x2011, 0, 0x0504'0003)});
  }
}

TEST_CASE("CiA 301 §7.2.4.3.17: client SDO timeout 0x05040000, to the exact virtual time", "[sdo]") {
  Client c;
  c.now = TimePoint{} + 5ms;
  c.client.upload(c.now, c.out, 0x6041, 0, c.record());
  c.client.upload(c.now, c.out, 0x6064, 0, c.record(), {.timeout = 50ms});
  CHECK(c.client.queued() == 1);
  c.sent();
  REQUIRE(c.client.next_deadline() == TimePoint{} + 1005ms);
  c.client.on_time(TimePoint{} + 1005ms - 1ns, c.out);
  CHECK(c.sent().empty());
  c.client.on_time(TimePoint{} + 1005ms, c.out);
  // The abort, then the queued request starts with its own timeout.
  CHECK(c.sent() == std::vector<Bytes>{abort_bytes(0x6041, 0, 0x0504'0000), {0x40, 0x64, 0x60, 0x00, 0, 0, 0, 0}});
  REQUIRE(c.results.size() == 1);
  CHECK(c.results[0].timed_out());
  CHECK(c.results[0].error.message() == "SDO abort 0x05040000 (SDO protocol timed out)");
  REQUIRE(c.client.next_deadline() == TimePoint{} + 1055ms);
  c.client.on_time(TimePoint{} + 1055ms, c.out);
  CHECK(c.sent() == std::vector<Bytes>{abort_bytes(0x6064, 0, 0x0504'0000)});
  CHECK(c.results.size() == 2);
  CHECK(c.client.counters().timeouts == 2);
  CHECK_FALSE(c.client.next_deadline().has_value());
}

TEST_CASE("SDO client queue: requests run in order - cancel_all fails them all", "[sdo]") {
  Client c;
  std::vector<std::string> order;
  for (std::uint8_t i = 1; i <= 3; ++i) {
    c.client.upload(c.now, c.out, 0x2000, i, [&order, i](const SdoResult& r) {
      order.push_back(std::to_string(i) + (r ? " ok" : " " + to_hex(r.abort_code())));
    });
  }
  CHECK(c.sent() == std::vector<Bytes>{{0x40, 0x00, 0x20, 0x01, 0, 0, 0, 0}});
  CHECK(c.reply({0x4F, 0x00, 0x20, 0x01, 9, 0, 0, 0}) == std::vector<Bytes>{{0x40, 0x00, 0x20, 0x02, 0, 0, 0, 0}});
  c.client.cancel_all(c.now, c.out, SdoAbort::GeneralError);
  CHECK(c.sent() == std::vector<Bytes>{abort_bytes(0x2000, 2, 0x0800'0000)});
  CHECK(order == std::vector<std::string>{"1 ok", "2 0x08000000", "3 0x08000000"});
  CHECK_FALSE(c.client.busy());
  CHECK(c.client.queued() == 0);
}

TEST_CASE("A callback may start the next request", "[sdo]") {
  Link link;
  int done = 0;
  link.client.download_value(link.now, link.to_server, 0x2000, 0, std::uint32_t{7}, [&](const SdoResult& r) {
    CHECK(r);
    link.client.upload(link.now, link.to_server, 0x2000, 0, [&](const SdoResult& u) {
      CHECK(u.value<std::uint32_t>() == 7);
      ++done;
    });
  });
  link.run();
  CHECK(done == 1);
}

TEST_CASE("Client and server back-to-back: segmented transfers of 0, 1, 6, 7, 8, 889 bytes", "[sdo]") {
  for (const std::size_t size : {0u, 1u, 6u, 7u, 8u, 889u}) {
    INFO("size " << size);
    Link link;
    const Bytes data = pattern(size, 4);
    CHECK(link.download(0x2011, data, {}));
    CHECK(link.value(0x2011) == data);
    Bytes got;
    CHECK(link.upload(0x2011, {}, got));
    CHECK(got == data);
    CHECK(link.server.counters().aborts_sent == 0);
  }
}

TEST_CASE("Client and server back-to-back: typed values and remote aborts", "[sdo]") {
  Link link;
  CHECK(link.download(0x2001, {0x32, 0x00}, {}));
  CHECK(link.od.get<std::int16_t>(0x2001, 0) == 50);
  const SdoResult high = link.download(0x2001, {0x65, 0x00}, {});
  CHECK(high.abort_code() == SdoAbort::ValueTooHigh);
  CHECK(high.remote);
  const SdoResult missing = link.download(0x2002, {1}, {});
  CHECK(missing.abort_code() == SdoAbort::ObjectDoesNotExist);
  CHECK_THROWS_AS(missing.throw_if_error(), SdoError);
  Bytes got;
  const SdoResult vendor = link.upload(0x1018, {}, got);  // sub-index 0 of 0x1018: 4
  CHECK(vendor.value<std::uint8_t>() == 4);
}

TEST_CASE("Client and server back-to-back: block transfers of 1, 7, 889, 100000 bytes", "[sdo]") {
  const SdoRequestOptions block{.block = true};
  for (const std::size_t size : {1u, 7u, 889u, 100000u}) {
    for (const bool lossy : {false, true}) {
      const unsigned seed = static_cast<unsigned>(size) + (lossy ? 1u : 0u);
      INFO("size " << size << (lossy ? ", one segment lost each way" : "") << ", seed " << seed);
      Link link;
      const Bytes data = pattern(size, seed);
      // Lose one block segment each way: in the first sub-block, past its middle for
      // the large transfers, the only segment for the small ones (frame 0 is the
      // initiate request / response). Acknowledgements are never lost here: a lost
      // acknowledgement ends in a timeout, as it must.
      const std::size_t lost = size > 7 ? 41 : 1;
      if (lossy) link.lose_to_server = [&](std::size_t n, const Frame&) { return n == lost; };
      const SdoResult down = link.download(0x2011, data, block);
      CHECK(down);
      CHECK(link.value(0x2011) == data);
      CHECK(link.server.counters().retransmit_requests == (lossy ? 1u : 0u));  // acked the gap
      CHECK(link.client.counters().retransmit_requests == (lossy ? 1u : 0u));  // resent after it
      link.lose_to_server = [](std::size_t, const Frame&) { return false; };
      if (lossy) link.lose_to_client = [&](std::size_t n, const Frame&) { return n == lost + 20; };
      if (lossy && size <= 7) link.lose_to_client = [&](std::size_t n, const Frame&) { return n == 1; };
      link.n_to_client = 0;
      Bytes got;
      const SdoResult up = link.upload(0x2011, block, got);
      CHECK(up);
      CHECK(got == data);
      CHECK(link.server.counters().retransmit_requests == (lossy ? 2u : 0u));
      CHECK(link.client.counters().retransmit_requests == (lossy ? 2u : 0u));
      CHECK(link.server.counters().aborts_sent + link.server.counters().aborts_received == 0);
    }
  }
}

TEST_CASE("Client and server back-to-back: a corrupted block segment fails the CRC", "[sdo]") {
  const SdoRequestOptions block{.block = true};
  for (const std::size_t size : {1u, 7u, 889u, 100000u}) {
    INFO("size " << size);
    {
      Link link;
      const Bytes data = pattern(size, 9);
      // Corrupt one data byte of the first segment on its way to the server.
      bool corrupted = false;
      link.lose_to_server = [&](std::size_t n, const Frame& f) {
        if (n == 1 && !corrupted) {
          Frame bad = f;
          bad.data[1] ^= 0x40;
          corrupted = true;
          link.server.on_frame(bad, link.now, link.to_client);
          return true;  // delivered the corrupted copy instead
        }
        return false;
      };
      const SdoResult down = link.download(0x2011, data, block);
      CHECK(down.abort_code() == SdoAbort::CrcError);
      CHECK(down.remote);
      CHECK(link.value(0x2011).empty());
    }
    {
      Link link;
      const Bytes data = pattern(size, 10);
      REQUIRE(link.od.set(link.od.at(0x2011, 0), data) == SdoAbort::None);
      link.corrupt_to_client = [](std::size_t n, Frame& f) {
        if (n == 1) f.data[1] ^= 0x01;  // the first data byte: always covered by the CRC
      };
      Bytes got;
      const SdoResult up = link.upload(0x2011, block, got);
      CHECK(up.abort_code() == SdoAbort::CrcError);
      CHECK_FALSE(up.remote);
      CHECK(link.server.counters().aborts_received == 1);
    }
  }
}

TEST_CASE("Client and server back-to-back: block upload below the protocol switch threshold", "[sdo]") {
  Link link(SdoClientConfig{.protocol_switch_threshold = 16});
  for (const std::size_t size : {2u, 16u, 17u}) {
    INFO("size " << size);
    const Bytes data = pattern(size, 11);
    REQUIRE(link.od.set(link.od.at(0x2011, 0), data) == SdoAbort::None);
    Bytes got;
    CHECK(link.upload(0x2011, {.block = true}, got));
    CHECK(got == data);
  }
}

TEST_CASE("Client and server back-to-back: a lost response times out on both sides", "[sdo]") {
  Link link(SdoClientConfig{.timeout = 300ms}, SdoServerConfig{.timeout = 500ms});
  link.lose_to_client = [](std::size_t n, const Frame&) { return n == 1; };  // the second segment response
  const SdoResult r = link.download(0x2011, pattern(30, 12), {});
  CHECK(r.timed_out());
  CHECK(link.now == TimePoint{} + 300ms);  // the client's timeout, from its last progress at t = 0
  CHECK_FALSE(link.server.busy());         // the client's abort reached the server
  CHECK(link.server.counters().aborts_received == 1);
}

// ---- retries after a time-out (a client policy: CiA 301 has none) -------------

TEST_CASE("SDO client retries: a timed-out transfer is aborted and issued again, up to the count", "[sdo][retry]") {
  SdoClient client(5, test_support::null_logger(), SdoClientConfig{.timeout = 100ms, .retries = 2});
  FrameQueue out;
  std::vector<SdoResult> results;
  const auto sent = [&out] {
    std::vector<Bytes> r;
    for (const Frame& f : out.frames) r.emplace_back(f.data.begin(), f.data.begin() + f.len);
    out.frames.clear();
    return r;
  };
  const Bytes initiate{0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0};
  client.upload(TimePoint{}, out, 0x6041, 0, [&](const SdoResult& r) { results.push_back(r); });
  client.upload(TimePoint{}, out, 0x6064, 0, [&](const SdoResult& r) { results.push_back(r); }, {.retries = 0});
  CHECK(sent() == std::vector<Bytes>{initiate});
  // Each time-out: the abort 0x05040000, then the same initiate again, with a fresh time-out.
  for (const auto t : {100ms, 200ms}) {
    INFO("time-out at " << t.count() << " ms");
    REQUIRE(client.next_deadline() == TimePoint{} + t);
    client.on_time(TimePoint{} + t, out);
    CHECK(sent() == std::vector<Bytes>{abort_bytes(0x6041, 0, 0x0504'0000), initiate});
    CHECK(results.empty());
    CHECK(client.queued() == 1);  // the next request waits behind every attempt
  }
  // The third time-out is the last: the request fails, and the queued one
  // (retries = 0 for it) starts and fails at its first time-out.
  client.on_time(TimePoint{} + 300ms, out);
  CHECK(sent() == std::vector<Bytes>{abort_bytes(0x6041, 0, 0x0504'0000), {0x40, 0x64, 0x60, 0x00, 0, 0, 0, 0}});
  REQUIRE(results.size() == 1);
  CHECK(results[0].timed_out());
  CHECK(results[0].attempts == 3);
  client.on_time(TimePoint{} + 400ms, out);
  CHECK(sent() == std::vector<Bytes>{abort_bytes(0x6064, 0, 0x0504'0000)});
  REQUIRE(results.size() == 2);
  CHECK(results[1].timed_out());
  CHECK(results[1].attempts == 1);
  CHECK(client.counters().retries == 2);
  CHECK(client.counters().timeouts == 2);
  CHECK(client.counters().failed == 2);
}

TEST_CASE("SDO client retries: an answer on a later attempt completes it, an abort is never retried",
          "[sdo][retry]") {
  SdoClient client(5, test_support::null_logger(), SdoClientConfig{.timeout = 100ms, .retries = 3});
  FrameQueue out;
  std::vector<SdoResult> results;
  client.upload(TimePoint{}, out, 0x6041, 0, [&](const SdoResult& r) { results.push_back(r); });
  client.on_time(TimePoint{} + 100ms, out);
  client.on_frame(Frame::make(0x585, {0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0}), TimePoint{} + 150ms, out);
  REQUIRE(results.size() == 1);
  CHECK(results[0].value<std::uint16_t>() == 0x0237);
  CHECK(results[0].attempts == 2);
  out.frames.clear();
  // An abort from the server is an answer: the request ends with it, nothing is sent again.
  client.download_value(TimePoint{} + 200ms, out, 0x6060, 0, std::int8_t{6},
                        [&](const SdoResult& r) { results.push_back(r); });
  out.frames.clear();
  client.on_frame(Frame::make(0x585, abort_bytes(0x6060, 0, 0x0609'0030)), TimePoint{} + 210ms, out);
  REQUIRE(results.size() == 2);
  CHECK(results[1].abort_code() == SdoAbort::InvalidValue);
  CHECK(results[1].remote);
  CHECK(results[1].attempts == 1);
  CHECK(out.frames.empty());
  CHECK_FALSE(client.next_deadline().has_value());
  CHECK(client.counters().retries == 1);
}

TEST_CASE("SDO client retries: expedited, segmented and block transfers through lost frames", "[sdo][retry]") {
  // Each case loses frames of the first attempts on one side; the transfer is
  // issued anew after each time-out and completes with the server holding
  // exactly the value (a repeated download writes the same bytes).
  struct Case {
    const char* name;
    std::size_t size;
    bool block;
    std::vector<std::size_t> lost_to_server;
    std::vector<std::size_t> lost_to_client;
    unsigned attempts;
  };
  const std::vector<Case> cases{
      {"expedited: the request lost", 4, false, {0}, {}, 2},
      {"expedited: the confirmation lost twice", 4, false, {}, {0, 1}, 3},
      {"segmented: the last segment's confirmation lost", 30, false, {}, {5}, 2},
      {"segmented: a middle segment lost", 30, false, {2}, {}, 2},
      {"block: the initiate response lost", 100, true, {}, {0}, 2},
      {"block: the end lost", 100, true, {16}, {}, 2},
  };
  for (const auto& c : cases) {
    INFO(c.name);
    Link link(SdoClientConfig{.timeout = 100ms, .retries = 3}, SdoServerConfig{.timeout = 150ms});
    const auto in = [](const std::vector<std::size_t>& v, std::size_t n) {
      return std::find(v.begin(), v.end(), n) != v.end();
    };
    link.lose_to_server = [&](std::size_t n, const Frame&) { return in(c.lost_to_server, n); };
    link.lose_to_client = [&](std::size_t n, const Frame&) { return in(c.lost_to_client, n); };
    const Bytes data = pattern(c.size, 13);
    const std::uint16_t index = c.size == 4 ? 0x2000 : 0x2011;
    const SdoResult down = link.download(index, data, {.block = c.block});
    INFO("download: " << down.error.message() << (down.remote ? " (from the server)" : ""));
    CHECK(down);
    CHECK(down.attempts == c.attempts);
    CHECK(link.value(index) == data);
    // The upload back, through the same losses (counted anew).
    link.n_to_server = 0;
    link.n_to_client = 0;
    Bytes got;
    const SdoResult up = link.upload(index, {.block = c.block}, got);
    CHECK(up);
    CHECK(got == data);
    CHECK(link.client.counters().retries == (c.attempts - 1) + (up.attempts - 1));
    CHECK_FALSE(link.server.busy());
  }
}

TEST_CASE("SDO client retries: more than the maximum is refused", "[sdo][retry]") {
  CHECK_THROWS_WITH(SdoClient(5, test_support::null_logger(), SdoClientConfig{.retries = 101}),
                    Catch::Contains("101 retries"));
  CHECK_NOTHROW(SdoClient(5, test_support::null_logger(), SdoClientConfig{.retries = 100}));
}

// ---- answers no request asked for (two servers on one node-ID) -----------------

TEST_CASE("SDO client: a second answer to one request is counted as unrequested, a late answer after a retry is not",
          "[sdo][duplicate]") {
  SECTION("two servers answer each request: one unrequested answer per request") {
    Client c;
    const Bytes answer{0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0};
    c.client.upload(c.now, c.out, 0x6041, 0, c.record());
    c.sent();
    c.reply(answer);  // the first server: the request completes
    CHECK(c.client.counters().unrequested_responses == 0);
    c.reply(answer);  // the second server, to the same request
    CHECK(c.client.counters().unrequested_responses == 1);
    // While the next request runs, the second server's answer to it is one too many as well.
    c.client.upload(c.now, c.out, 0x6041, 0, c.record());
    c.sent();
    c.reply(answer);
    c.reply(answer);
    CHECK(c.client.counters().unrequested_responses == 2);
    CHECK(c.results.size() == 2);
  }
  SECTION("one server, its answer late after a time-out and the retry: every answer was asked for") {
    SdoClient client(5, test_support::null_logger(), SdoClientConfig{.timeout = 100ms, .retries = 1});
    FrameQueue out;
    std::vector<SdoResult> results;
    client.upload(TimePoint{}, out, 0x6041, 0, [&](const SdoResult& r) { results.push_back(r); });
    client.on_time(TimePoint{} + 100ms, out);  // abort, initiate again
    const Frame answer = Frame::make(0x585, Bytes{0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0});
    client.on_frame(answer, TimePoint{} + 110ms, out);  // the first attempt's, late: completes the request
    client.on_frame(answer, TimePoint{} + 111ms, out);  // the retry's
    REQUIRE(results.size() == 1);
    CHECK(results[0]);
    CHECK(client.counters().unrequested_responses == 0);
  }
  SECTION("block transfers: the server's segments and acknowledgements are not answers to count") {
    Link link;
    const Bytes big = pattern(889, 2);
    REQUIRE(link.download(0x2011, big, {.block = true}));
    Bytes got;
    const SdoResult r = link.upload(0x2011, {.block = true}, got);
    REQUIRE(r);
    CHECK(got == big);
    CHECK(link.client.counters().unrequested_responses == 0);
  }
}
