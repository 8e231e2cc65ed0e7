// CiA 301 TIME: the TIME_OF_DAY encoding and the 0x1012 producer / consumer.

#include <catch2/catch.hpp>
#include <chrono>
#include <vector>

#include "canopen/od_types.hpp"
#include "canopen/time_stamp.hpp"
#include "support/test_sink.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

constexpr TimePoint t0{};

}  // namespace

TEST_CASE("CiA 301 TIME_OF_DAY counts ms after midnight and days since 1984-01-01", "[time]") {
  // 1984-01-01T00:00:00Z is Unix 441763200 s.
  CHECK(kTimeOfDayEpochUnixMs == 441'763'200'000LL);
  CHECK(TimeOfDay::from_unix_ms(441'763'200'000LL) == TimeOfDay{0, 0});
  CHECK_FALSE(TimeOfDay::from_unix_ms(441'763'199'999LL).has_value());
  // 2026-12-21T13:45:00.250Z: 15695 days after 1984-01-01, 49 500 250 ms into the day.
  const std::int64_t unix_ms = 1'797'860'700'250LL;
  const auto tod = TimeOfDay::from_unix_ms(unix_ms);
  REQUIRE(tod.has_value());
  CHECK(tod->days_since_1984 == 15695);
  CHECK(tod->ms_after_midnight == 49'500'250U);
  CHECK(tod->to_unix_ms() == unix_ms);
  // The last day UNSIGNED16 can count.
  CHECK(TimeOfDay::from_unix_ms(kTimeOfDayEpochUnixMs + 0xFFFFLL * kMsPerDay).has_value());
  CHECK_FALSE(TimeOfDay::from_unix_ms(kTimeOfDayEpochUnixMs + 0x10000LL * kMsPerDay).has_value());

  Frame f;
  f.id = 0x100;
  f.len = 6;
  encode_time_of_day(*tod, f.data.data());
  // 49 500 250 = 0x02F3'505A little-endian, then 15695 = 0x3D4F.
  CHECK(f.data[0] == 0x5A);
  CHECK(f.data[1] == 0x50);
  CHECK(f.data[2] == 0xF3);
  CHECK(f.data[3] == 0x02);
  CHECK(f.data[4] == 0x4F);
  CHECK(f.data[5] == 0x3D);
  CHECK(decode_time_of_day(f) == tod);

  Frame reserved = f;
  reserved.data[3] = 0x12;  // bit 28 set
  CHECK_FALSE(decode_time_of_day(reserved).has_value());
  Frame too_late = f;
  encode(kMsPerDay, too_late.data.data());
  CHECK_FALSE(decode_time_of_day(too_late).has_value());
  Frame short_frame = f;
  short_frame.len = 5;
  CHECK_FALSE(decode_time_of_day(short_frame).has_value());
}

TEST_CASE("CiA 301 0x1012: the producer sends only with bit 30 set and TIME running", "[time]") {
  TimeStamp time(kDefaultCobIdTime, test_support::null_logger());
  const TimeOfDay tod{1000, 2};
  FrameQueue out;
  time.set_active(true);
  CHECK_FALSE(time.send(tod, out));  // not a producer
  REQUIRE(time.set_cob_id(kCobIdTimeProducer | 0x100) == ParamStatus::Ok);
  CHECK(time.produces());
  CHECK_FALSE(time.consumes());
  time.set_active(false);
  CHECK_FALSE(time.send(tod, out));  // stopped
  time.set_active(true);
  CHECK_FALSE(time.send(TimeOfDay{kMsPerDay, 0}, out));  // not a time of day
  REQUIRE(time.send(tod, out));
  REQUIRE(out.frames.size() == 1);
  CHECK(out.frames[0].id == 0x100);
  CHECK(out.frames[0].len == 6);
  CHECK(decode_time_of_day(out.frames[0]) == tod);
}

TEST_CASE("CiA 301 0x1012: the consumer takes TIME on its CAN-ID with bit 31 set", "[time]") {
  TimeStamp time(kCobIdTimeConsumer | 0x100, test_support::null_logger());
  std::vector<TimeStampEvent> got;
  time.on_time_stamp([&](const TimeStampEvent& e) { got.push_back(e); });
  Frame f;
  f.id = 0x100;
  f.len = 6;
  encode_time_of_day(TimeOfDay{123, 4}, f.data.data());
  FrameQueue out;
  time.on_frame(f, t0, out);
  CHECK(got.empty());  // TIME does not run (initialising / stopped)
  time.set_active(true);
  time.on_frame(f, t0 + 5ms, out);
  REQUIRE(got.size() == 1);
  CHECK(got[0].time_of_day == TimeOfDay{123, 4});
  CHECK(got[0].received == t0 + 5ms);

  Frame other = f;
  other.id = 0x101;
  time.on_frame(other, t0, out);
  Frame wrong_length = f;
  wrong_length.len = 8;
  time.on_frame(wrong_length, t0, out);
  CHECK(got.size() == 1);
  CHECK(out.frames.empty());

  // Bit 31 off: no longer a consumer.
  REQUIRE(time.set_cob_id(0x100) == ParamStatus::Ok);
  time.on_frame(f, t0, out);
  CHECK(got.size() == 1);
}

TEST_CASE("CiA 301 0x1012: 29-bit, reserved bits and restricted CAN-IDs are refused", "[time]") {
  TimeStamp time(kDefaultCobIdTime, test_support::null_logger());
  CHECK(time.set_cob_id(0x2000'0100) == ParamStatus::InvalidValue);  // bit 29
  CHECK(time.set_cob_id(0x0000'0900) == ParamStatus::InvalidValue);  // bit 11
  CHECK(time.set_cob_id(0x0000'0605) == ParamStatus::InvalidValue);  // an SDO CAN-ID
  CHECK(time.set_cob_id(0x0000'0000) == ParamStatus::InvalidValue);  // NMT
  CHECK(time.cob_id() == kDefaultCobIdTime);
  CHECK(time.set_cob_id(kCobIdTimeConsumer | kCobIdTimeProducer | 0x1A0) == ParamStatus::Ok);
  CHECK(time.can_id() == 0x1A0);

  const TimeStamp bad(0x2000'0100, test_support::null_logger());
  CHECK(bad.cob_id() == kDefaultCobIdTime);
}
