// The sim: bus: bit counts and timing, arbitration, delivery, faults.
//
// Expected bit counts were worked out by hand from ISO 11898-1's frame layout
// (see can_bit_stream.hpp) and cross-checked with an independent bit-level
// script; the CRC against the published CRC-15/CAN check value.

#include <bitset>
#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "canopen/sim_bus.hpp"
#include "support/virtual_time.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

using test_support::at;

std::vector<std::uint8_t> ascii_bits(std::string_view s) {
  std::vector<std::uint8_t> bits;
  for (const char c : s) {
    for (int i = 7; i >= 0; --i)
      bits.push_back(static_cast<std::uint8_t>((static_cast<unsigned>(c) >> i) & 1u));
  }
  return bits;
}

Frame remote(std::uint32_t id, std::uint8_t len) {
  Frame f = Frame::make(id, {});
  f.len = len;
  f.set(FrameFlag::Remote);
  return f;
}

Frame extended(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  Frame f = Frame::make(id, bytes);
  f.set(FrameFlag::Extended);
  return f;
}

Frame fd_frame(std::uint32_t id, std::uint8_t len, std::uint8_t fill) {
  Frame f;
  f.id = id;
  f.len = len;
  f.set(FrameFlag::Fd);
  std::fill_n(f.data.begin(), len, fill);
  return f;
}

// Records what an endpoint receives, with the virtual time.
struct Recorder {
  std::vector<std::pair<Frame, TimePoint>> got;
  void watch(SimExecutor& ex, Bus& bus) {
    ex.watch(bus, [this, &ex](const RxFrame& rx) { got.emplace_back(rx.frame, ex.now()); });
  }
  std::vector<std::uint32_t> ids() const {
    std::vector<std::uint32_t> v;
    for (const auto& [f, t] : got)
      v.push_back(f.id);
    return v;
  }
};

}  // namespace

TEST_CASE("CRC-15/CAN matches the published check value", "[sim]") {
  const auto bits = ascii_bits("123456789");
  CHECK(can_crc15(bits) == 0x059E);
  CHECK(can_crc15(std::vector<std::uint8_t>(34, 0)) == 0);
}

TEST_CASE("Stuffed bit counts of known frames", "[sim]") {
  SECTION("id 0x000, no data: 34 zero bits SOF..CRC, a stuff bit after every 5") {
    const Frame f = Frame::make(0x000, {});
    CHECK(classic_bit_stream(f, false) == std::string(34, '0'));
    CHECK(classic_bit_stream(f) == "0000010000010000010000010000010000010000");
    const auto c = count_frame_bits(f);
    CHECK(c.header_and_data == 19);
    CHECK(c.crc == 15);
    CHECK(c.stuff_bits == 6);
    CHECK(c.frame() == 50);
    CHECK(SimBus::frame_bits(f) == 53);  // 34 + 6 + 10 trailer + 3 IFS
  }
  SECTION("id 0x7FF, no data: 11 ones need two stuff bits, DLC zeros one more; CRC 0x272F") {
    const Frame f = Frame::make(0x7FF, {});
    // SOF 0 | 11111111111 | RTR IDE r0 000 | DLC 0000 | CRC 010011100101111
    CHECK(classic_bit_stream(f, false) ==
          "0"
          "11111111111"
          "000"
          "0000"
          "010011100101111");
    CHECK(classic_bit_stream(f) ==
          "0"
          "11111"
          "0"
          "11111"
          "0"
          "1"
          "00000"
          "1"
          "00"
          "010011100101111");
    CHECK(count_frame_bits(f).stuff_bits == 3);
    CHECK(SimBus::frame_bits(f) == 50);
  }
  SECTION("CANopen frames") {
    CHECK(SimBus::frame_bits(Frame::make(kCobIdSync, {})) == 51);  // SYNC
    CHECK(SimBus::frame_bits(Frame::make(0x701, {0x05})) == 58);   // heartbeat, operational
    CHECK(SimBus::frame_bits(Frame::make(0x601, {0x40, 0x00, 0x10, 0, 0, 0, 0, 0})) ==
          124);  // SDO upload 1000h
    CHECK(SimBus::frame_bits(Frame::make(0x123, {0x11, 0x22, 0x33})) == 72);
    CHECK(SimBus::frame_bits(remote(0x701, 1)) == 51);  // node guarding RTR
  }
  SECTION("8 bytes of zeros or of ones") {
    CHECK(SimBus::frame_bits(Frame::make(0x000, {0, 0, 0, 0, 0, 0, 0, 0})) == 127);
    CHECK(SimBus::frame_bits(
              Frame::make(0x7FF, {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF})) == 126);
  }
  SECTION("extended frames") {
    CHECK(count_frame_bits(extended(0, {})).header_and_data == 39);
    CHECK(SimBus::frame_bits(extended(0, {})) == 74);
    CHECK(SimBus::frame_bits(extended(0x1ABCDEF0, {0xAA, 0xAA, 0xAA, 0xAA})) == 101);
  }
}

TEST_CASE("Bit counts stay within the unstuffed length and the worst-case stuffing bound",
          "[sim]") {
  // Unstuffed: 47 + 8n (standard) / 67 + 8n (extended) with IFS; at most
  // floor((g + 8n - 1) / 4) stuff bits with g = 34 / 54 stuffed bits besides
  // the data: 135 and 160 bits for 8 bytes (the published worst cases).
  const std::uint64_t seed = 0x5EED'0001;
  INFO("seed " << seed);
  std::mt19937_64 rng(seed);
  for (int i = 0; i < 20000; ++i) {
    const bool ext = (rng() & 1) != 0;
    const auto n = static_cast<std::uint8_t>(rng() % 9);
    Frame f;
    f.id = static_cast<std::uint32_t>(rng() & (ext ? kExtendedIdMask : kStandardIdMask));
    f.len = n;
    if (ext)
      f.set(FrameFlag::Extended);
    // Mostly runs of equal bits, where stuffing is heaviest.
    for (std::size_t b = 0; b < n; ++b)
      f.data[b] = (rng() % 3 == 0) ? static_cast<std::uint8_t>(rng()) : ((rng() & 1) ? 0xFF : 0x00);
    const std::uint32_t g = ext ? 54 : 34;
    const std::uint32_t base = (ext ? 67u : 47u) + 8u * n;
    const std::uint32_t bits = SimBus::frame_bits(f);
    INFO("frame " << i << " id " << f.id << " len " << int(n));
    // The CRC in the stream (byte-table CRC) is the bit-serial CRC of what precedes it.
    const std::string raw = classic_bit_stream(f, false);
    std::vector<std::uint8_t> head;
    for (std::size_t k = 0; k + 15 < raw.size(); ++k)
      head.push_back(raw[k] == '1' ? 1 : 0);
    REQUIRE(raw.substr(raw.size() - 15) == std::bitset<15>(can_crc15(head)).to_string());
    // The counted stuff bits are the ones the bit-by-bit stuffer inserts.
    const auto count = count_frame_bits(f);
    REQUIRE(classic_bit_stream(f).size() == classic_bit_stream(f, false).size() + count.stuff_bits);
    REQUIRE(bits >= base);
    REQUIRE(bits <= base + (g + 8u * n - 1) / 4);
  }
}

TEST_CASE("CAN FD frames: dynamic stuffing to the data, fixed stuff bits in the CRC field",
          "[sim]") {
  // 64 bytes of 0x55 alternate: no dynamic stuff bits in the data.
  // Header: SOF, 11-bit id 0x555 = 10101010101, RRS 0, IDE 0, FDF 1, res 0, BRS 0,
  // ESI 0, DLC 15 = 1111: "0 10101010101 0 0 1 0 0 0 1111": no run of 5.
  const Frame f = fd_frame(0x555, 64, 0x55);
  const auto c = count_frame_bits(f);
  CHECK(c.header_and_data == 1 + 11 + 6 + 4 + 512);
  CHECK(c.stuff_bits == 0);
  CHECK(c.crc == 4 + 21);
  CHECK(c.fixed_stuff_bits == 7);
  CHECK(c.total() == 534 + 25 + 7 + 10 + 3);

  const auto small = count_frame_bits(fd_frame(0x555, 16, 0x55));
  CHECK(small.crc == 4 + 17);
  CHECK(small.fixed_stuff_bits == 6);
  // 12 bytes rounds to DLC 9 (12 bytes); 10 bytes is not an FD length and is not sent.
  CHECK(count_frame_bits(fd_frame(0x555, 12, 0x55)).header_and_data == 22 + 96);
  // The stuff condition at the data/CRC boundary. Header "0 10101010101 0 0 1 0 0 0
  // 1000" and seven bytes 0x55 have no run of 5; a last byte 0xA0 ends "...1 00000":
  // five zeros at the very last data bit, which the fixed stuff bit covers (no
  // dynamic one); 0xC0 ends "...111 000000": a stuff bit after the fifth zero.
  Frame end_a0 = fd_frame(0x555, 8, 0x55);
  end_a0.data[7] = 0xA0;
  Frame end_c0 = end_a0;
  end_c0.data[7] = 0xC0;
  CHECK(count_frame_bits(end_a0).stuff_bits == 0);
  CHECK(count_frame_bits(end_c0).stuff_bits == 1);
  // Zeros stuff: id 0 gives SOF + 11 zero id bits + RRS + IDE = 14 zeros -> 2 stuff bits,
  // then FDF=1 ... and 8 zero data bytes add ~13 more.
  CHECK(count_frame_bits(fd_frame(0, 8, 0x00)).stuff_bits > 10);
}

TEST_CASE("Frame times match the bit count at 125k, 250k, 500k and 1M", "[sim]") {
  const std::uint32_t bitrate = GENERATE(125'000u, 250'000u, 500'000u, 1'000'000u);
  INFO("bitrate " << bitrate);
  const auto bit = Duration(1'000'000'000 / bitrate);
  SimExecutor ex;
  SimBusOptions opt;
  opt.bitrate = bitrate;
  SimBus sim(ex, opt);
  auto a = sim.attach("a");
  auto b = sim.attach("b");
  Recorder rec;
  rec.watch(ex, *b);

  const Frame hb = Frame::make(0x701, {0x05});                              // 58 bits
  const Frame sdo = Frame::make(0x601, {0x40, 0x00, 0x10, 0, 0, 0, 0, 0});  // 124 bits
  CHECK(sim.frame_duration(hb) == 58 * bit);
  CHECK(sim.frame_duration(sdo) == 124 * bit);

  // On an idle bus a frame sent at t is received when its EOF ends: t + (bits - IFS).
  ex.schedule_at(at(1ms), [&] { REQUIRE(!a->send(hb)); });
  ex.run_until(at(100ms));
  REQUIRE(rec.got.size() == 1);
  CHECK(rec.got[0].second == at(1ms) + 55 * bit);
  CHECK(sim.stats().bits == 58);
  CHECK(sim.stats().busy == 58 * bit);

  // Back to back: the next SOF follows the intermission.
  rec.got.clear();
  ex.schedule_at(at(200ms), [&] {
    REQUIRE(!a->send(sdo));
    REQUIRE(!a->send(hb));
  });
  ex.run_until(at(300ms));
  REQUIRE(rec.got.size() == 2);
  CHECK(rec.got[0].second == at(200ms) + 121 * bit);
  CHECK(rec.got[1].second == at(200ms) + 124 * bit + 55 * bit);
  CHECK(rec.got[1].first.id == 0x701);
  CHECK(rec.got[0].first == sdo);
  CHECK(b->counters().rx_frames == 3);
  CHECK(a->counters().tx_frames == 3);
}

TEST_CASE("Arbitration: lowest identifier first, standard before extended, data before remote",
          "[sim]") {
  SimExecutor ex;
  SimBus sim(ex);
  std::vector<std::unique_ptr<Bus>> nodes;
  for (int i = 0; i < 6; ++i)
    nodes.push_back(sim.attach("n" + std::to_string(i)));
  auto listener = sim.attach("listener");
  Recorder rec;
  rec.watch(ex, *listener);

  SECTION("frames sent at the same instant") {
    ex.schedule_at(at(1ms), [&] {
      REQUIRE(!nodes[0]->send(Frame::make(0x701, {0x05})));
      REQUIRE(!nodes[1]->send(Frame::make(0x181, {1})));
      REQUIRE(!nodes[2]->send(Frame::make(0x080, {})));
      REQUIRE(!nodes[3]->send(remote(0x181, 1)));
      REQUIRE(!nodes[4]->send(extended(0x181u << 18, {})));  // same base id, extended
      REQUIRE(!nodes[5]->send(Frame::make(0x000, {0x01, 0x00})));
    });
    ex.run_until(at(10ms));
    CHECK(rec.ids() == std::vector<std::uint32_t>{0x000, 0x080, 0x181, 0x181, 0x181u << 18, 0x701});
    REQUIRE(rec.got.size() == 6);
    CHECK_FALSE(rec.got[2].first.is_remote());
    CHECK(rec.got[3].first.is_remote());
  }
  SECTION("a remote frame beats an extended frame with the same base id (IDE decides)") {
    ex.schedule_at(at(1ms), [&] {
      REQUIRE(!nodes[0]->send(extended(0x181u << 18, {})));
      REQUIRE(!nodes[1]->send(remote(0x181, 0)));
    });
    ex.run_until(at(10ms));
    CHECK(rec.ids() == std::vector<std::uint32_t>{0x181, 0x181u << 18});
  }
  SECTION("frames that become pending while the bus is busy compete when it frees") {
    ex.schedule_at(at(1ms), [&] { REQUIRE(!nodes[0]->send(Frame::make(0x700, {}))); });
    // During that frame (50 us at 1 Mbit/s): a high id first, then a lower one.
    ex.schedule_at(at(1ms) + 10us, [&] { REQUIRE(!nodes[1]->send(Frame::make(0x600, {}))); });
    ex.schedule_at(at(1ms) + 20us, [&] { REQUIRE(!nodes[2]->send(Frame::make(0x200, {}))); });
    ex.run_until(at(10ms));
    CHECK(rec.ids() == std::vector<std::uint32_t>{0x700, 0x200, 0x600});
  }
  SECTION("one node's frames leave in its own order, whatever their ids") {
    ex.schedule_at(at(1ms), [&] {
      REQUIRE(!nodes[0]->send(Frame::make(0x300, {})));
      REQUIRE(!nodes[0]->send(Frame::make(0x100, {})));
      REQUIRE(!nodes[1]->send(Frame::make(0x200, {})));
    });
    ex.run_until(at(10ms));
    // Node 0's head (0x300) loses to 0x200; only then does its 0x100 compete.
    CHECK(rec.ids() == std::vector<std::uint32_t>{0x200, 0x300, 0x100});
  }
}

TEST_CASE("Delivery: to every other endpoint, one global order, no echo, filters", "[sim]") {
  SimExecutor ex;
  SimBus sim(ex);
  auto a = sim.attach("a");
  auto b = sim.attach("b");
  auto c = sim.attach("c");
  Recorder ra;
  Recorder rb;
  Recorder rc;
  ra.watch(ex, *a);
  rb.watch(ex, *b);
  rc.watch(ex, *c);
  const Filter only_heartbeats{.id = 0x700, .mask = 0x780};
  REQUIRE(!c->set_filters(std::span(&only_heartbeats, 1)));

  // a and b keep sending; each reply is triggered by what they received.
  ex.schedule_at(at(1ms), [&] {
    REQUIRE(!a->send(Frame::make(0x701, {0x05})));
    REQUIRE(!b->send(Frame::make(0x182, {0x01})));
  });
  ex.run_until(at(2ms));
  CHECK(ra.ids() == std::vector<std::uint32_t>{0x182});
  CHECK(rb.ids() == std::vector<std::uint32_t>{0x701});
  CHECK(rc.ids() == std::vector<std::uint32_t>{0x701});
  CHECK(c->counters().rx_filtered == 1);
  CHECK(a->counters().rx_frames == 1);
  // Both receivers of 0x701 got it at the same instant.
  CHECK(rb.got[0].second == rc.got[0].second);

  SECTION("receive() without a watch, and RxFrame timestamps") {
    auto d = sim.attach("d");
    ex.schedule_at(at(3ms), [&] { REQUIRE(!a->send(Frame::make(0x181, {0x11}))); });
    ex.run_until(at(4ms));
    const auto rx = d->receive();
    REQUIRE(rx);
    CHECK(rx->frame.id == 0x181);
    CHECK(rx->timestamp == at(3ms).time_since_epoch() + 55us);  // 58 bits, EOF ends 3 before
    CHECK_FALSE(d->receive());
  }
  SECTION("invalid frames and error frames are refused; FD frames are carried") {
    Frame bad = Frame::make(0x800, {});
    bad.flags = 0;  // an 11-bit frame with a 12-bit id
    CHECK(a->send(bad) == make_error_code(BusErrc::InvalidFrame));
    Frame err;
    err.set(FrameFlag::Error);
    CHECK(a->send(err) == make_error_code(BusErrc::InvalidFrame));
    CHECK(a->fd_capable());
    ex.schedule_at(at(5ms), [&] { REQUIRE(!a->send(fd_frame(0x181, 64, 0xA5))); });
    ex.run_until(at(6ms));
    CHECK(rb.got.back().first == fd_frame(0x181, 64, 0xA5));
  }
  SECTION("an endpoint detached before its frame completes does not break the bus") {
    ex.schedule_at(at(7ms), [&] {
      REQUIRE(!a->send(Frame::make(0x185, {})));
      ex.schedule_after(10us, [&] {
        ex.unwatch(*a);  // a watched bus must outlive its watch
        a.reset();
      });
    });
    ex.run_until(at(8ms));
    CHECK(rb.ids().back() == 0x185);
  }
}

TEST_CASE("Bus load statistics", "[sim]") {
  SimExecutor ex;
  SimBus sim(ex);  // 1 Mbit/s
  auto a = sim.attach("a");
  auto b = sim.attach("b");
  const Frame sync = Frame::make(kCobIdSync, {});  // 51 bits
  // A SYNC every millisecond for one second: 51 us busy per ms.
  std::function<void()> tick = [&] {
    REQUIRE(!a->send(sync));
    ex.schedule_after(1ms, tick);
  };
  ex.schedule_at(TimePoint{}, tick);
  ex.run_until(at(1s) - 1ns);
  const auto s = sim.stats();
  CHECK(s.frames == 1000);
  CHECK(s.bits == 51'000);
  CHECK(s.busy == 51ms);
  CHECK(s.load(1s) == Approx(0.051));

  ex.run_until(at(2s) - 1ns);
  const auto window = sim.stats().since(s);
  CHECK(window.frames == 1000);
  CHECK(window.load(1s) == Approx(0.051));
  CHECK(SimBusStats{}.load(0s) == 0.0);
  (void)b;
}

TEST_CASE("Fault injection rates are within statistical bounds for a fixed seed", "[sim]") {
  const std::uint64_t seed = GENERATE(1u, 42u, 0xDEADBEEFu);
  INFO("seed " << seed);
  constexpr int kFrames = 20'000;
  SimExecutor ex;
  SimBusOptions opt;
  opt.seed = seed;
  opt.drop_probability = 0.05;
  opt.corrupt_probability = 0.10;
  opt.delay_probability = 0.20;
  opt.delay_max = 300us;
  SimBus sim(ex, opt);
  auto tx = sim.attach("tx");
  auto rx = sim.attach("rx");
  auto other = sim.attach("other");
  Recorder rec;
  rec.watch(ex, *rx);

  for (int i = 0; i < kFrames; ++i) {
    ex.schedule_at(at(i * 1ms), [&, i] {
      REQUIRE(!tx->send(
          Frame::make(0x181, {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8)})));
    });
  }
  ex.run_until(at(kFrames * 1ms + 1s));
  const auto s = sim.stats();
  // Binomial counts within 5 standard deviations of their expectation.
  auto within = [](double count, double n, double p) {
    return std::abs(count - n * p) <= 5.0 * std::sqrt(n * p * (1.0 - p));
  };
  const double attempts = static_cast<double>(s.frames + s.corrupted);
  CHECK(s.abandoned == 0);
  CHECK(s.frames == kFrames);  // every frame got through in the end (retransmission)
  CHECK(within(static_cast<double>(s.corrupted), attempts, opt.corrupt_probability));
  CHECK(
      within(static_cast<double>(s.dropped), static_cast<double>(s.frames), opt.drop_probability));
  CHECK(within(static_cast<double>(s.delayed), kFrames, opt.delay_probability));
  CHECK(rec.got.size() == kFrames - s.dropped);
  CHECK(rx->counters().rx_dropped == s.dropped);
  CHECK(rx->counters().error_frames == s.corrupted);
  CHECK(other->counters().error_frames == s.corrupted);
  CHECK(tx->counters().tx_frames == kFrames);
  // FIFO per node: what arrives is in send order despite delays and retries.
  for (std::size_t k = 1; k < rec.got.size(); ++k) {
    const auto n = [&](std::size_t j) {
      return rec.got[j].first.data[0] | (rec.got[j].first.data[1] << 8);
    };
    REQUIRE(n(k) > n(k - 1));
  }

  SECTION("the same seed gives the same run") {
    SimExecutor ex2;
    SimBus sim2(ex2, opt);
    auto tx2 = sim2.attach("tx");
    auto rx2 = sim2.attach("rx");
    Recorder rec2;
    rec2.watch(ex2, *rx2);
    for (int i = 0; i < kFrames; ++i) {
      ex2.schedule_at(at(i * 1ms), [&, i] {
        REQUIRE(!tx2->send(
            Frame::make(0x181, {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8)})));
      });
    }
    ex2.run_until(at(kFrames * 1ms + 1s));
    CHECK(sim2.stats().corrupted == s.corrupted);
    CHECK(sim2.stats().dropped == s.dropped);
    CHECK(sim2.stats().busy == s.busy);
    REQUIRE(rec2.got.size() == rec.got.size());
    for (std::size_t k = 0; k < rec.got.size(); ++k)
      REQUIRE(rec2.got[k] == rec.got[k]);
  }
}

TEST_CASE("A corrupted frame costs bus time up to the error frame and is retransmitted", "[sim]") {
  SimExecutor ex;
  SimBusOptions opt;
  opt.corrupt_probability = 1.0;
  SimBus sim(ex, opt);
  auto a = sim.attach("a");
  auto b = sim.attach("b");
  REQUIRE(!b->set_error_frames(true));
  Recorder rec;
  rec.watch(ex, *b);

  const Frame f = Frame::make(0x000, {});  // 40 bits SOF..CRC with stuffing
  ex.schedule_at(TimePoint{}, [&] { REQUIRE(!a->send(f)); });
  ex.run_until(at(1s));
  const auto s = sim.stats();
  // Each attempt: 40 + CRC del + ACK + ACK del (3) + error flag 6 + delimiter 8 + IFS 3 = 60 bits.
  CHECK(s.corrupted == SimBus::kMaxTransmitAttempts);
  CHECK(s.abandoned == 1);
  CHECK(s.frames == 0);
  CHECK(s.bits == 60u * SimBus::kMaxTransmitAttempts);
  CHECK(a->counters().tx_dropped == 1);
  CHECK(b->counters().error_frames == SimBus::kMaxTransmitAttempts);
  // b asked for error frames: it got one CAN_ERR_PROT frame per attempt, nothing else.
  REQUIRE(rec.got.size() == SimBus::kMaxTransmitAttempts);
  CHECK(rec.got[0].first.is_error());
  CHECK(rec.got[0].second == at(57us));
  CHECK(rec.got[1].second == at(57us + 60us));
}

TEST_CASE("Delayed frames compete late - others are not held up by them", "[sim]") {
  SimExecutor ex;
  SimBusOptions opt;
  opt.delay_probability = 1.0;
  opt.delay_max = 500us;
  opt.seed = 7;
  INFO("seed " << opt.seed);
  SimBus sim(ex, opt);
  auto a = sim.attach("a");
  auto b = sim.attach("b");
  Recorder rec;
  rec.watch(ex, *b);
  ex.schedule_at(at(1ms), [&] { REQUIRE(!a->send(Frame::make(0x181, {}))); });
  ex.run_until(at(10ms));
  REQUIRE(rec.got.size() == 1);
  // 0x181 without data is 50 bits: received 47 us after it may compete.
  const Duration held = rec.got[0].second - (at(1ms) + 47us);
  CHECK(held >= 0us);
  CHECK(held <= 500us);
  CHECK(sim.stats().delayed == 1);
}

TEST_CASE("SimBus refuses bad options with a message that says what is wrong", "[sim]") {
  SimExecutor ex;
  SimBusOptions opt;
  opt.bitrate = 0;
  CHECK_THROWS_WITH(SimBus(ex, opt), Catch::Contains("bit rate 0"));
  opt = {};
  opt.drop_probability = 1.5;
  CHECK_THROWS_WITH(SimBus(ex, opt), Catch::Contains("drop probability"));
  opt = {};
  opt.corrupt_probability = std::nan("");
  CHECK_THROWS_AS(SimBus(ex, opt), std::invalid_argument);
}

TEST_CASE("Endpoints outliving their SimBus are cut off, not left dangling", "[sim]") {
  SimExecutor ex;
  std::unique_ptr<Bus> orphan;
  {
    SimBus sim(ex);
    orphan = sim.attach("x");
    auto peer = sim.attach("y");
    REQUIRE(!orphan->send(Frame::make(0x181, {})));
  }
  CHECK(orphan->send(Frame::make(0x181, {})) == make_error_code(BusErrc::Disconnected));
  CHECK(ex.pending() == 0);
}
