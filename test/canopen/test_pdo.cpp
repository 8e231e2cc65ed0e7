// CiA 301 PDO: the mapping procedure (§7.5.2.36) with its aborts, TPDO
// transmission types (§7.5.2.37), RPDO processing, length errors and deadline
// monitoring (§7.2.2, §7.5.2.35). The engines run on a slave's OD here; any OD
// with the records works the same way.

#include <catch2/catch.hpp>
#include <chrono>
#include <vector>

#include "canopen/od_communication.hpp"
#include "canopen/rpdo.hpp"
#include "canopen/tpdo.hpp"
#include "support/test_sink.hpp"
#include "support/virtual_time.hpp"

using namespace canopen;
using namespace std::chrono_literals;

namespace {

constexpr std::uint8_t kNode = 5;
constexpr TimePoint t0{};

using test_support::at;

/// A slave's communication objects plus a few application objects.
struct Dictionary {
  ObjectDictionary od;
  Dictionary() {
    od::CommunicationConfig c;
    c.node_id = kNode;
    od::add_communication_objects(od, c);
    od.add_var(0x2000, {.name = "u16", .type = DataType::Unsigned16, .pdo_mappable = true});
    od.add_var(0x2001, {.name = "u32", .type = DataType::Unsigned32, .pdo_mappable = true});
    od.add_var(0x2002, {.name = "u8", .type = DataType::Unsigned8, .pdo_mappable = true});
    od.add_var(0x2003, {.name = "not mappable", .type = DataType::Unsigned32});
    od.add_var(0x2004, {.name = "u64", .type = DataType::Unsigned64, .pdo_mappable = true});
    od.add_var(0x2005, {.name = "read-only",
                        .type = DataType::Unsigned16,
                        .access = Access::ReadOnly,
                        .pdo_mappable = true});
    od.add_var(0x2006, {.name = "text", .type = DataType::VisibleString, .pdo_mappable = true});
  }

  /// What the SDO server does for a download.
  template <ScalarValue T>
  SdoAbort sdo_write(std::uint16_t index, std::uint8_t sub, T value) {
    std::array<std::uint8_t, 8> b{};
    encode(value, b.data());
    Entry* e = nullptr;
    if (const SdoAbort a = od.lookup(index, sub, e); a != SdoAbort::None)
      return a;
    return od.write(*e, std::span<const std::uint8_t>(b.data(), encoded_size<T>()), Via::Sdo);
  }

  /// Steps 1..5 of the mapping procedure; REQUIREs each write to succeed.
  void map(std::uint16_t comm, std::uint16_t mapping, std::uint32_t cob_id,
           std::vector<std::uint32_t> entries, std::uint8_t type) {
    REQUIRE(sdo_write(comm, 1, cob_id | od::kCobIdInvalid) == SdoAbort::None);
    REQUIRE(sdo_write(mapping, 0, std::uint8_t{0}) == SdoAbort::None);
    for (std::size_t k = 0; k < entries.size(); ++k) {
      REQUIRE(sdo_write(mapping, static_cast<std::uint8_t>(k + 1), entries[k]) == SdoAbort::None);
    }
    REQUIRE(sdo_write(mapping, 0, static_cast<std::uint8_t>(entries.size())) == SdoAbort::None);
    REQUIRE(sdo_write(comm, 2, type) == SdoAbort::None);
    REQUIRE(sdo_write(comm, 1, cob_id) == SdoAbort::None);
  }
};

Frame data_frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  return Frame::make(id, bytes);
}

Frame remote_frame(std::uint32_t id, std::uint8_t len) {
  Frame f;
  f.id = id;
  f.len = len;
  f.set(FrameFlag::Remote);
  return f;
}

SyncEvent sync_at(TimePoint t, std::optional<std::uint8_t> counter = std::nullopt) {
  return SyncEvent{counter, t};
}

/// Calls on_time at each deadline up to `end` (virtual time, event to event).
void run_until(Service& s, TimePoint end, FrameQueue& out) {
  while (auto d = s.next_deadline()) {
    if (*d > end)
      break;
    s.on_time(*d, out);
    const auto again = s.next_deadline();
    if (again && *again <= *d)
      FAIL("deadline not consumed at " << d->time_since_epoch().count() << " ns");
  }
  s.on_time(end, out);
}

std::int64_t us(TimePoint t) {
  return std::chrono::duration_cast<std::chrono::microseconds>(t - t0).count();
}

}  // namespace

// ---- the mapping procedure ------------------------------------------------------

TEST_CASE("CiA 301 §7.5.2.36: the TPDO mapping procedure and each of its aborts", "[pdo]") {
  Dictionary d;
  Tpdo tpdo(d.od, 1, test_support::null_logger());
  const std::uint32_t cob = 0x180 + kNode;

  SECTION("mapping while the PDO is valid: 0x06010000") {
    CHECK(d.sdo_write(0x1A00, 0, std::uint8_t{0}) == SdoAbort::UnsupportedAccess);
    CHECK(d.sdo_write(0x1A00, 1, pdo_mapping(0x2000, 0, 16)) == SdoAbort::UnsupportedAccess);
    CHECK(d.od.get<std::uint32_t>(0x1A00, 1) == 0);
  }
  SECTION("entry while the number of mapped objects is not 0: 0x06010000") {
    d.map(0x1800, 0x1A00, cob, {pdo_mapping(0x2000, 0, 16)}, 254);
    REQUIRE(d.sdo_write(0x1800, 1, cob | od::kCobIdInvalid) == SdoAbort::None);
    CHECK(d.sdo_write(0x1A00, 1, pdo_mapping(0x2001, 0, 32)) == SdoAbort::UnsupportedAccess);
    CHECK(d.od.get<std::uint32_t>(0x1A00, 1) == pdo_mapping(0x2000, 0, 16));
  }
  SECTION("entries checked against the OD in step 3") {
    REQUIRE(d.sdo_write(0x1800, 1, cob | od::kCobIdInvalid) == SdoAbort::None);
    REQUIRE(d.sdo_write(0x1A00, 0, std::uint8_t{0}) == SdoAbort::None);
    CHECK(d.sdo_write(0x1A00, 1, pdo_mapping(0x3000, 0, 16)) == SdoAbort::ObjectDoesNotExist);
    CHECK(d.sdo_write(0x1A00, 1, pdo_mapping(0x2000, 1, 16)) == SdoAbort::SubIndexDoesNotExist);
    CHECK(d.sdo_write(0x1A00, 1, pdo_mapping(0x2003, 0, 32)) == SdoAbort::CannotBeMapped);
    CHECK(d.sdo_write(0x1A00, 1, pdo_mapping(0x2006, 0, 8)) ==
          SdoAbort::CannotBeMapped);  // variable size
    CHECK(d.sdo_write(0x1A00, 1, pdo_mapping(0x0006, 0, 16)) ==
          SdoAbort::CannotBeMapped);  // dummy: RPDO only
    CHECK(d.sdo_write(0x1A00, 1, pdo_mapping(0x2000, 0, 8)) == SdoAbort::ParameterIncompatibility);
    CHECK(d.sdo_write(0x1A00, 1, pdo_mapping(0x2005, 0, 16)) ==
          SdoAbort::None);  // read-only: fine for a TPDO
    CHECK(d.sdo_write(0x1A00, 1, std::uint32_t{0}) == SdoAbort::None);  // clearing an entry
  }
  SECTION("step 4: more than 64 bits, or a count over empty entries") {
    REQUIRE(d.sdo_write(0x1800, 1, cob | od::kCobIdInvalid) == SdoAbort::None);
    REQUIRE(d.sdo_write(0x1A00, 0, std::uint8_t{0}) == SdoAbort::None);
    REQUIRE(d.sdo_write(0x1A00, 1, pdo_mapping(0x2004, 0, 64)) == SdoAbort::None);
    REQUIRE(d.sdo_write(0x1A00, 2, pdo_mapping(0x2002, 0, 8)) == SdoAbort::None);
    CHECK(d.sdo_write(0x1A00, 0, std::uint8_t{2}) == SdoAbort::PdoLengthExceeded);
    CHECK(d.sdo_write(0x1A00, 0, std::uint8_t{3}) == SdoAbort::ObjectDoesNotExist);  // entry 3 is 0
    CHECK(d.od.get<std::uint8_t>(0x1A00, 0) == 0);
    CHECK(d.sdo_write(0x1A00, 0, std::uint8_t{1}) == SdoAbort::None);
    CHECK(tpdo.length() == 8);
  }
  SECTION("a completed procedure remaps the engine") {
    d.map(0x1800, 0x1A00, cob, {pdo_mapping(0x2001, 0, 32), pdo_mapping(0x2000, 0, 16)}, 254);
    REQUIRE(tpdo.length() == 6);
    REQUIRE(tpdo.map().objects().size() == 2);
    CHECK(tpdo.map().objects()[1].offset == 4);
    d.od.set(0x2001, 0, std::uint32_t{0x11223344});
    d.od.set(0x2000, 0, std::uint16_t{0xBEEF});
    tpdo.set_active(true, t0);
    FrameQueue q;
    tpdo.on_time(t0, q);
    REQUIRE(q.frames.size() == 1);
    CHECK(q.frames[0] == data_frame(cob, {0x44, 0x33, 0x22, 0x11, 0xEF, 0xBE}));
  }
}

TEST_CASE("CiA 301 §7.5.2.36: RPDO mapping accepts dummies and refuses read-only entries",
          "[pdo]") {
  Dictionary d;
  Rpdo rpdo(d.od, 2, test_support::null_logger());
  const std::uint32_t cob = 0x300 + kNode;
  REQUIRE(d.sdo_write(0x1401, 1, cob | od::kCobIdInvalid) == SdoAbort::None);
  REQUIRE(d.sdo_write(0x1601, 0, std::uint8_t{0}) == SdoAbort::None);
  CHECK(d.sdo_write(0x1601, 1, pdo_mapping(0x2005, 0, 16)) == SdoAbort::CannotBeMapped);
  CHECK(d.sdo_write(0x1601, 1, pdo_mapping(0x0006, 0, 16)) == SdoAbort::None);  // UNSIGNED16 dummy
  CHECK(d.sdo_write(0x1601, 2, pdo_mapping(0x2002, 0, 8)) == SdoAbort::None);
  CHECK(d.sdo_write(0x1601, 0, std::uint8_t{2}) == SdoAbort::None);
  CHECK(d.sdo_write(0x1401, 1, cob) == SdoAbort::None);
  rpdo.set_active(true, t0);
  FrameQueue q;
  rpdo.on_frame(data_frame(cob, {0xAA, 0xBB, 0x42}), at(1ms), q);
  CHECK(d.od.get<std::uint8_t>(0x2002, 0) == 0x42);  // the dummy's two bytes were skipped
}

TEST_CASE("CiA 301 §7.5.2.35/.37: COB-ID and transmission type checks", "[pdo]") {
  Dictionary d;
  Tpdo tpdo(d.od, 1, test_support::null_logger());
  Rpdo rpdo(d.od, 1, test_support::null_logger());
  SECTION("the CAN-ID changes only while the PDO is not valid") {
    CHECK(d.sdo_write(0x1800, 1, std::uint32_t{0x190}) == SdoAbort::InvalidValue);
    CHECK(d.sdo_write(0x1800, 1, std::uint32_t{0x185 | od::kCobIdNoRtr}) ==
          SdoAbort::InvalidValue);  // RTR bit too
    CHECK(d.sdo_write(0x1800, 1, std::uint32_t{0x185 | od::kCobIdInvalid}) == SdoAbort::None);
    CHECK(d.sdo_write(0x1800, 1, std::uint32_t{0x190 | od::kCobIdInvalid}) == SdoAbort::None);
    CHECK(d.sdo_write(0x1800, 1, std::uint32_t{0x190 | od::kCobIdNoRtr}) == SdoAbort::None);
    CHECK(tpdo.communication().can_id() == 0x190);
    CHECK_FALSE(tpdo.communication().rtr_allowed());
  }
  SECTION("reserved transmission types: 0x06090030") {
    for (unsigned t = 241; t <= 251; ++t) {
      INFO("type " << t);
      CHECK(d.sdo_write(0x1800, 2, static_cast<std::uint8_t>(t)) == SdoAbort::InvalidValue);
      CHECK(d.sdo_write(0x1400, 2, static_cast<std::uint8_t>(t)) == SdoAbort::InvalidValue);
    }
    CHECK(d.sdo_write(0x1400, 2, std::uint8_t{252}) ==
          SdoAbort::InvalidValue);  // RTR types: TPDO only
    CHECK(d.sdo_write(0x1400, 2, std::uint8_t{253}) == SdoAbort::InvalidValue);
    CHECK(d.sdo_write(0x1800, 2, std::uint8_t{252}) == SdoAbort::None);
    CHECK(d.sdo_write(0x1800, 2, std::uint8_t{240}) == SdoAbort::None);
    CHECK(d.sdo_write(0x1400, 2, std::uint8_t{0}) == SdoAbort::None);
    CHECK(tpdo.communication().transmission_type == 240);
    CHECK(rpdo.communication().transmission_type == 0);
  }
}

TEST_CASE(
    "A mapping written locally without hooks is resolved by the engine, a bad one stops the PDO",
    "[pdo]") {
  auto [logger, sink] = test_support::capturing_logger();
  Dictionary d;
  Tpdo tpdo(d.od, 1, logger);
  tpdo.set_active(true, t0);
  d.od.set(0x1A00, 1, pdo_mapping(0x2000, 0, 16));
  d.od.set(0x1A00, 0, std::uint8_t{1});  // the application's default mapping: no procedure
  CHECK(tpdo.operating());
  CHECK(tpdo.length() == 2);
  d.od.set(0x1A00, 1, pdo_mapping(0x2003, 0, 32));  // not mappable
  CHECK_FALSE(tpdo.operating());
  CHECK(sink->contains("0x06040041", spdlog::level::err));
}

// ---- TPDO transmission types ------------------------------------------------------

TEST_CASE("CiA 301 §7.5.2.37: TPDO type 254 with inhibit time and event timer", "[pdo]") {
  Dictionary d;
  Tpdo tpdo(d.od, 1, test_support::null_logger());
  const std::uint32_t cob = 0x180 + kNode;
  d.map(0x1800, 0x1A00, cob, {pdo_mapping(0x2000, 0, 16)}, 254);
  REQUIRE(d.sdo_write(0x1800, 1, cob | od::kCobIdInvalid) == SdoAbort::None);
  REQUIRE(d.sdo_write(0x1800, 3, std::uint16_t{50}) == SdoAbort::None);   // 5 ms
  REQUIRE(d.sdo_write(0x1800, 5, std::uint16_t{100}) == SdoAbort::None);  // 100 ms
  REQUIRE(d.sdo_write(0x1800, 1, cob) == SdoAbort::None);
  CHECK(d.sdo_write(0x1800, 3, std::uint16_t{10}) ==
        SdoAbort::InvalidValue);  // inhibit only while not valid

  FrameQueue q;
  CHECK_FALSE(tpdo.next_deadline().has_value());  // not active (NMT)
  tpdo.set_active(true, t0);
  CHECK(tpdo.next_deadline() == t0);  // the initial value, at once
  tpdo.on_time(t0, q);
  REQUIRE(q.frames.size() == 1);
  CHECK(q.frames[0] == data_frame(cob, {0x00, 0x00}));

  // A change 1 ms after waits for the inhibit time: sent at exactly 5 ms.
  run_until(tpdo, at(1ms), q);
  d.od.set(0x2000, 0, std::uint16_t{0x0102});
  CHECK(us(*tpdo.next_deadline()) == 5000);
  run_until(tpdo, at(5ms) - 1ns, q);
  CHECK(q.frames.size() == 1);
  run_until(tpdo, at(5ms), q);
  REQUIRE(q.frames.size() == 2);
  CHECK(q.frames[1] == data_frame(cob, {0x02, 0x01}));
  CHECK(us(*tpdo.last_transmission()) == 5000);

  // After the inhibit time a change goes out at once.
  run_until(tpdo, at(20ms), q);
  d.od.set(0x2000, 0, std::uint16_t{0x0203});
  CHECK(us(*tpdo.next_deadline()) == 20000);
  run_until(tpdo, at(20ms), q);
  REQUIRE(q.frames.size() == 3);

  // Changed and changed back within the inhibit time: nothing new to send.
  run_until(tpdo, at(21ms), q);
  d.od.set(0x2000, 0, std::uint16_t{0x0999});
  d.od.set(0x2000, 0, std::uint16_t{0x0203});
  run_until(tpdo, at(30ms), q);
  CHECK(q.frames.size() == 3);
  CHECK(tpdo.counters().unchanged == 1);

  // Quiet: the event timer resends 100 ms after each transmission.
  run_until(tpdo, at(120ms) - 1ns, q);
  CHECK(q.frames.size() == 3);
  run_until(tpdo, at(120ms), q);
  REQUIRE(q.frames.size() == 4);
  CHECK(q.frames[3] == data_frame(cob, {0x03, 0x02}));
  run_until(tpdo, at(220ms), q);
  CHECK(q.frames.size() == 5);
  CHECK(us(*tpdo.last_transmission()) == 220000);

  // An application request within the inhibit time waits for it, then sends the same data.
  run_until(tpdo, at(221ms), q);
  CHECK(tpdo.request_transmission());
  CHECK(us(*tpdo.next_deadline()) == 225000);
  run_until(tpdo, at(225ms), q);
  REQUIRE(q.frames.size() == 6);
  CHECK(q.frames[5] == q.frames[4]);

  // Not operational: silent.
  tpdo.set_active(false, at(230ms));
  d.od.set(0x2000, 0, std::uint16_t{0x7777});
  CHECK_FALSE(tpdo.next_deadline().has_value());
  run_until(tpdo, at(1s), q);
  CHECK(q.frames.size() == 6);
}

TEST_CASE(
    "CiA 301 §7.5.2.37: TPDO type 255 (event driven, device profile) - change, inhibit, event "
    "timer, never SYNC",
    "[pdo]") {
  // CiA 301 tells 254 (the event is manufacturer-specific) from 255 (the event
  // is the device profile's); both are event driven. Here the event is the
  // same for both: a change of a mapped value, request_transmission(), or the
  // event timer. 255 is the default of every 0x18xx:02.
  Dictionary d;
  CHECK(d.od.get<std::uint8_t>(0x1800, 2) == 255);
  Tpdo tpdo(d.od, 1, test_support::null_logger());
  Tpdo synchronous(d.od, 2, test_support::null_logger());  // type 1: the SYNCs below are real
  const std::uint32_t cob = 0x180 + kNode;
  d.map(0x1800, 0x1A00, cob, {pdo_mapping(0x2000, 0, 16)}, 255);
  d.map(0x1801, 0x1A01, 0x285, {pdo_mapping(0x2002, 0, 8)}, 1);
  REQUIRE(d.sdo_write(0x1800, 1, cob | od::kCobIdInvalid) == SdoAbort::None);
  REQUIRE(d.sdo_write(0x1800, 3, std::uint16_t{30}) == SdoAbort::None);  // 3 ms
  REQUIRE(d.sdo_write(0x1800, 5, std::uint16_t{50}) == SdoAbort::None);  // 50 ms
  REQUIRE(d.sdo_write(0x1800, 1, cob) == SdoAbort::None);
  REQUIRE(d.od.get<std::uint8_t>(0x1800, 2) == 255);

  FrameQueue q;
  tpdo.set_active(true, t0);
  synchronous.set_active(true, t0);
  tpdo.on_time(t0, q);  // the initial value, at once
  REQUIRE(q.frames.size() == 1);
  CHECK(q.frames[0] == data_frame(cob, {0x00, 0x00}));

  // A change within the inhibit time goes out when it ends, to the nanosecond.
  run_until(tpdo, at(1ms), q);
  d.od.set(0x2000, 0, std::uint16_t{0x0A0B});
  CHECK(us(*tpdo.next_deadline()) == 3000);
  run_until(tpdo, at(3ms) - 1ns, q);
  CHECK(q.frames.size() == 1);
  run_until(tpdo, at(3ms), q);
  REQUIRE(q.frames.size() == 2);
  CHECK(q.frames[1] == data_frame(cob, {0x0B, 0x0A}));

  // SYNCs: the type 1 TPDO sends at each, the type 255 one at none, changed or not.
  for (int n = 1; n <= 3; ++n) {
    run_until(tpdo, at(n * 10ms), q);
    tpdo.on_sync(sync_at(at(n * 10ms)), q);
    synchronous.on_sync(sync_at(at(n * 10ms)), q);
  }
  REQUIRE(q.frames.size() == 5);
  for (std::size_t k = 2; k < 5; ++k)
    CHECK(q.frames[k].id == 0x285);

  // Quiet: the event timer resends 50 ms after the last transmission (3 ms).
  run_until(tpdo, at(53ms) - 1ns, q);
  CHECK(q.frames.size() == 5);
  run_until(tpdo, at(53ms), q);
  REQUIRE(q.frames.size() == 6);
  CHECK(q.frames[5] == data_frame(cob, {0x0B, 0x0A}));

  // An application request sends at once (the inhibit time has passed).
  run_until(tpdo, at(60ms), q);
  CHECK(tpdo.request_transmission());
  run_until(tpdo, at(60ms), q);
  REQUIRE(q.frames.size() == 7);
  CHECK(us(*tpdo.last_transmission()) == 60000);

  // 254 and 255 are interchangeable here: switching keeps the PDO event driven.
  REQUIRE(d.sdo_write(0x1800, 1, cob | od::kCobIdInvalid) == SdoAbort::None);
  REQUIRE(d.sdo_write(0x1800, 2, std::uint8_t{254}) == SdoAbort::None);
  REQUIRE(d.sdo_write(0x1800, 1, cob) == SdoAbort::None);
  run_until(tpdo, at(70ms), q);
  const std::size_t before = q.frames.size();
  d.od.set(0x2000, 0, std::uint16_t{0x0C0D});
  run_until(tpdo, at(80ms), q);
  REQUIRE(q.frames.size() == before + 1);
  CHECK(q.frames.back() == data_frame(cob, {0x0D, 0x0C}));
}

TEST_CASE("CiA 301 §7.5.2.37: TPDO type 0 is sent at the SYNC after a change or request", "[pdo]") {
  Dictionary d;
  Tpdo tpdo(d.od, 1, test_support::null_logger(), TpdoOptions{.send_on_activation = false});
  const std::uint32_t cob = 0x180 + kNode;
  d.map(0x1800, 0x1A00, cob, {pdo_mapping(0x2002, 0, 8)}, 0);
  tpdo.set_active(true, t0);
  FrameQueue q;
  tpdo.on_sync(sync_at(at(1ms)), q);
  CHECK(q.frames.empty());  // no event yet
  d.od.set(0x2002, 0, std::uint8_t{7});
  CHECK_FALSE(tpdo.next_deadline().has_value());  // waits for the SYNC, not for time
  tpdo.on_sync(sync_at(at(2ms)), q);
  REQUIRE(q.frames.size() == 1);
  CHECK(q.frames[0] == data_frame(cob, {7}));
  tpdo.on_sync(sync_at(at(3ms)), q);
  CHECK(q.frames.size() == 1);
  CHECK(tpdo.request_transmission());
  tpdo.on_sync(sync_at(at(4ms)), q);
  CHECK(q.frames.size() == 2);
}

TEST_CASE("CiA 301 §7.5.2.37: TPDO types 1 and 3 are sent every n-th SYNC, sampled at it",
          "[pdo]") {
  Dictionary d;
  Tpdo every(d.od, 1, test_support::null_logger());
  Tpdo third(d.od, 2, test_support::null_logger());
  d.map(0x1800, 0x1A00, 0x185, {pdo_mapping(0x2002, 0, 8)}, 1);
  d.map(0x1801, 0x1A01, 0x285, {pdo_mapping(0x2002, 0, 8)}, 3);
  every.set_active(true, t0);
  third.set_active(true, t0);
  CHECK_FALSE(every.next_deadline().has_value());
  FrameQueue q;
  for (std::uint8_t n = 1; n <= 7; ++n) {
    d.od.set(0x2002, 0, n);
    every.on_sync(sync_at(at(n * 1ms)), q);
    third.on_sync(sync_at(at(n * 1ms)), q);
  }
  std::vector<Frame> expected;
  for (std::uint8_t n = 1; n <= 7; ++n) {
    expected.push_back(data_frame(0x185, {n}));
    if (n % 3 == 0)
      expected.push_back(data_frame(0x285, {n}));
  }
  CHECK(q.frames == expected);
}

TEST_CASE("CiA 301 §7.5.2.37 sub 6: a SYNC start value delays the first transmission", "[pdo]") {
  Dictionary d;
  Tpdo tpdo(d.od, 1, test_support::null_logger());
  REQUIRE(d.sdo_write(0x1800, 1, std::uint32_t{0x185 | od::kCobIdInvalid}) == SdoAbort::None);
  REQUIRE(d.sdo_write(0x1800, 6, std::uint8_t{3}) == SdoAbort::None);
  d.map(0x1800, 0x1A00, 0x185, {pdo_mapping(0x2002, 0, 8)}, 2);
  tpdo.set_active(true, t0);
  FrameQueue q;
  std::vector<std::uint8_t> sent_at;
  for (std::uint8_t counter = 1; counter <= 9; ++counter) {
    const auto before = q.frames.size();
    tpdo.on_sync(sync_at(at(counter * 1ms), counter), q);
    if (q.frames.size() != before)
      sent_at.push_back(counter);
  }
  CHECK(sent_at == std::vector<std::uint8_t>{3, 5, 7, 9});
}

TEST_CASE("CiA 301 §7.5.2.37: RTR-only types 252 and 253, and COB-ID bit 30", "[pdo]") {
  Dictionary d;
  Tpdo tpdo(d.od, 1, test_support::null_logger());
  FrameQueue q;
  SECTION("253: sampled and sent on RTR") {
    d.map(0x1800, 0x1A00, 0x185, {pdo_mapping(0x2002, 0, 8)}, 253);
    tpdo.set_active(true, t0);
    CHECK_FALSE(tpdo.next_deadline().has_value());
    d.od.set(0x2002, 0, std::uint8_t{9});
    tpdo.on_frame(remote_frame(0x185, 1), at(1ms), q);
    REQUIRE(q.frames.size() == 1);
    CHECK(q.frames[0] == data_frame(0x185, {9}));
  }
  SECTION("252: sampled at SYNC, sent on RTR") {
    d.map(0x1800, 0x1A00, 0x185, {pdo_mapping(0x2002, 0, 8)}, 252);
    tpdo.set_active(true, t0);
    d.od.set(0x2002, 0, std::uint8_t{1});
    tpdo.on_sync(sync_at(at(1ms)), q);
    CHECK(q.frames.empty());
    d.od.set(0x2002, 0, std::uint8_t{2});
    tpdo.on_frame(remote_frame(0x185, 1), at(2ms), q);
    REQUIRE(q.frames.size() == 1);
    CHECK(q.frames[0] == data_frame(0x185, {1}));
  }
  SECTION("bit 30 set: no RTR answered") {
    d.map(0x1800, 0x1A00, 0x185 | od::kCobIdNoRtr, {pdo_mapping(0x2002, 0, 8)}, 253);
    tpdo.set_active(true, t0);
    tpdo.on_frame(remote_frame(0x185, 1), at(1ms), q);
    CHECK(q.frames.empty());
    CHECK(tpdo.counters().rtr_refused == 1);
  }
}

// ---- RPDO ---------------------------------------------------------------------------

TEST_CASE("CiA 301 §7.2.2: an event-driven RPDO writes at once through the hooks (Via::Pdo)",
          "[pdo]") {
  Dictionary d;
  std::vector<std::pair<std::uint16_t, Via>> seen;
  d.od.add_write_hook(0x2000, 0, [&](WriteRequest& req) {
    seen.emplace_back(static_cast<std::uint16_t>(load_le(req.value.data(), 2)), req.via);
    return req.value[1] == 0xFF ? SdoAbort::InvalidValue
                                : SdoAbort::None;  // a profile refusing a value
  });
  Rpdo rpdo(d.od, 1, test_support::null_logger());
  d.map(0x1400, 0x1600, 0x205, {pdo_mapping(0x2000, 0, 16), pdo_mapping(0x2002, 0, 8)}, 255);
  FrameQueue q;
  rpdo.on_frame(data_frame(0x205, {0x34, 0x12, 0x01}), at(1ms), q);
  CHECK(seen.empty());  // not operational
  rpdo.set_active(true, at(1ms));
  rpdo.on_frame(data_frame(0x205, {0x34, 0x12, 0x01}), at(2ms), q);
  CHECK(d.od.get<std::uint16_t>(0x2000, 0) == 0x1234);
  CHECK(d.od.get<std::uint8_t>(0x2002, 0) == 0x01);
  REQUIRE(seen.size() == 1);
  CHECK(seen[0].second == Via::Pdo);
  rpdo.on_frame(data_frame(0x205, {0x00, 0xFF, 0x02}), at(3ms), q);
  CHECK(d.od.get<std::uint16_t>(0x2000, 0) == 0x1234);  // refused by the hook
  CHECK(d.od.get<std::uint8_t>(0x2002, 0) == 0x02);     // the rest still written
  CHECK(rpdo.counters().write_aborts == 1);
  CHECK(q.frames.empty());
}

TEST_CASE("CiA 301 §7.2.2: a synchronous RPDO takes effect at the next SYNC", "[pdo]") {
  Dictionary d;
  Rpdo rpdo(d.od, 1, test_support::null_logger());
  d.map(0x1400, 0x1600, 0x205, {pdo_mapping(0x2001, 0, 32)}, 1);
  rpdo.set_active(true, t0);
  int received = 0;
  rpdo.on_receive([&](const Rpdo&, TimePoint t) {
    ++received;
    CHECK(us(t) == 2000);
  });
  FrameQueue q;
  rpdo.on_frame(data_frame(0x205, {1, 0, 0, 0}), at(1ms), q);
  rpdo.on_frame(data_frame(0x205, {2, 0, 0, 0}), at(1500us),
                q);  // the last one before the SYNC counts
  CHECK(d.od.get<std::uint32_t>(0x2001, 0) == 0);
  rpdo.on_sync(sync_at(at(2ms)));
  CHECK(d.od.get<std::uint32_t>(0x2001, 0) == 2);
  rpdo.on_sync(sync_at(at(3ms)));
  CHECK(received == 1);
}

TEST_CASE("CiA 301 0x1007: a synchronous RPDO after the window is discarded until the next SYNC",
          "[pdo][sync]") {
  Dictionary d;
  Rpdo rpdo(d.od, 1, test_support::null_logger());
  d.map(0x1400, 0x1600, 0x205, {pdo_mapping(0x2001, 0, 32)}, 1);
  rpdo.set_active(true, t0);
  REQUIRE(rpdo.set_sync_window_length(500) == ParamStatus::Ok);  // 500 µs
  FrameQueue q;
  rpdo.on_frame(data_frame(0x205, {1, 0, 0, 0}), at(100us), q);  // before any SYNC: taken
  rpdo.on_sync(sync_at(at(1ms)));
  CHECK(d.od.get<std::uint32_t>(0x2001, 0) == 1);
  rpdo.on_frame(data_frame(0x205, {2, 0, 0, 0}), at(1500us), q);  // the window's last instant
  rpdo.on_frame(data_frame(0x205, {3, 0, 0, 0}), at(1501us), q);  // after it: discarded
  CHECK(rpdo.counters().outside_window == 1);
  rpdo.on_sync(sync_at(at(2ms)));
  CHECK(d.od.get<std::uint32_t>(0x2001, 0) == 2);                 // what came inside the window
  rpdo.on_frame(data_frame(0x205, {4, 0, 0, 0}), at(2200us), q);  // the next SYNC opened a window
  rpdo.on_sync(sync_at(at(3ms)));
  CHECK(d.od.get<std::uint32_t>(0x2001, 0) == 4);
  CHECK(rpdo.counters().outside_window == 1);

  // 0 switches the window off.
  REQUIRE(rpdo.set_sync_window_length(0) == ParamStatus::Ok);
  rpdo.on_frame(data_frame(0x205, {5, 0, 0, 0}), at(3900us), q);
  rpdo.on_sync(sync_at(at(4ms)));
  CHECK(d.od.get<std::uint32_t>(0x2001, 0) == 5);
  CHECK(q.frames.empty());
}

TEST_CASE("CiA 301 §7.2.2: RPDO length errors: too short is not processed, too long is", "[pdo]") {
  Dictionary d;
  Rpdo rpdo(d.od, 1, test_support::null_logger());
  d.map(0x1400, 0x1600, 0x205, {pdo_mapping(0x2000, 0, 16)}, 255);
  rpdo.set_active(true, t0);
  std::vector<RpdoFaultEvent> events;
  rpdo.on_fault([&](const RpdoFaultEvent& e) { events.push_back(e); });
  FrameQueue q;

  rpdo.on_frame(data_frame(0x205, {0x11}), at(1ms), q);
  CHECK(d.od.get<std::uint16_t>(0x2000, 0) == 0);
  REQUIRE(events.size() == 1);
  CHECK(events[0].fault == RpdoFault::LengthError);
  CHECK(events[0].active);
  CHECK(events[0].received_length == 1);
  CHECK(events[0].mapped_length == 2);
  CHECK(emcy_code_of(events[0].fault) == EmcyCode::RpdoLengthError);

  rpdo.on_frame(data_frame(0x205, {0x11}), at(2ms), q);
  CHECK(events.size() == 1);  // reported once while it lasts

  rpdo.on_frame(data_frame(0x205, {0x22, 0x11, 0x99}), at(3ms), q);
  CHECK(d.od.get<std::uint16_t>(0x2000, 0) == 0x1122);
  REQUIRE(events.size() == 3);
  CHECK((events[1].fault == RpdoFault::LengthError && !events[1].active));
  CHECK((events[2].fault == RpdoFault::LengthExceeded && events[2].active));
  CHECK(emcy_code_of(events[2].fault) == EmcyCode::RpdoLengthExceeded);

  rpdo.on_frame(data_frame(0x205, {0x33, 0x11}), at(4ms), q);
  REQUIRE(events.size() == 4);
  CHECK((events[3].fault == RpdoFault::LengthExceeded && !events[3].active));
  CHECK(rpdo.counters().length_errors == 2);
}

TEST_CASE("CiA 301 §7.5.2.35 sub 5: RPDO deadline monitoring times out exactly", "[pdo]") {
  Dictionary d;
  Rpdo rpdo(d.od, 1, test_support::null_logger());
  REQUIRE(d.sdo_write(0x1400, 1, std::uint32_t{0x205 | od::kCobIdInvalid}) == SdoAbort::None);
  REQUIRE(d.sdo_write(0x1400, 5, std::uint16_t{20}) == SdoAbort::None);
  d.map(0x1400, 0x1600, 0x205, {pdo_mapping(0x2002, 0, 8)}, 255);
  rpdo.set_active(true, t0);
  std::vector<RpdoFaultEvent> events;
  rpdo.on_fault([&](const RpdoFaultEvent& e) { events.push_back(e); });
  FrameQueue q;
  CHECK_FALSE(rpdo.next_deadline().has_value());  // starts with the first RPDO
  rpdo.on_frame(data_frame(0x205, {1}), at(5ms), q);
  CHECK(us(*rpdo.next_deadline()) == 25000);
  rpdo.on_frame(data_frame(0x205, {2}), at(15ms), q);
  CHECK(us(*rpdo.next_deadline()) == 35000);
  run_until(rpdo, at(35ms) - 1ns, q);
  CHECK(events.empty());
  run_until(rpdo, at(50ms), q);
  REQUIRE(events.size() == 1);
  CHECK(events[0].fault == RpdoFault::Timeout);
  CHECK(events[0].active);
  CHECK(us(events[0].time) == 35000);
  CHECK(emcy_code_of(events[0].fault) == EmcyCode::RpdoTimeout);
  CHECK_FALSE(rpdo.next_deadline().has_value());
  rpdo.on_frame(data_frame(0x205, {3}), at(60ms), q);
  REQUIRE(events.size() == 2);
  CHECK_FALSE(events[1].active);
  CHECK(us(*rpdo.next_deadline()) == 80000);
}

TEST_CASE(
    "PDO engines work on a master's OD with any COB-ID (a drive's TPDO received by the master)",
    "[pdo]") {
  // The master's own OD: only the RPDO records it needs, no slave communication objects.
  ObjectDictionary od;
  add_pdo_records(od, PdoDirection::Receive, 5, 0x8000'0183u);
  od.add_var(
      0x2100,
      {.name = "drive 3 position actual", .type = DataType::Integer32, .pdo_mappable = true});
  Rpdo rpdo(od, 5, test_support::null_logger());
  CHECK_THROWS_AS(add_pdo_records(od, PdoDirection::Receive, 5, 0x183), std::invalid_argument);
  od.set(0x1604, 1, pdo_mapping(0x2100, 0, 32));
  od.set(0x1604, 0, std::uint8_t{1});
  od.set(0x1404, 1, std::uint32_t{0x183});
  rpdo.set_active(true, t0);
  FrameQueue q;
  rpdo.on_frame(data_frame(0x183, {0xFE, 0xFF, 0xFF, 0xFF}), at(1ms), q);
  CHECK(od.get<std::int32_t>(0x2100, 0) == -2);

  // The records' own checks, as a configuration tool would meet them over SDO.
  const auto write = [&](std::uint16_t index, std::uint8_t sub, auto value) {
    std::array<std::uint8_t, 8> b{};
    encode(value, b.data());
    return od.write(od.at(index, sub), std::span<const std::uint8_t>(b.data(), sizeof(value)),
                    Via::Sdo);
  };
  CHECK(write(0x1404, 1, std::uint32_t{0x184}) == SdoAbort::InvalidValue);   // valid: no change
  CHECK(write(0x1404, 2, std::uint8_t{245}) == SdoAbort::InvalidValue);      // reserved
  CHECK(write(0x1604, 1, std::uint32_t{0}) == SdoAbort::UnsupportedAccess);  // PDO valid
  CHECK(write(0x1404, 1, std::uint32_t{0x8000'0184u}) == SdoAbort::None);
  CHECK(write(0x1404, 1, std::uint32_t{0x0000'0704u}) == SdoAbort::InvalidValue);  // restricted
  CHECK(write(0x1404, 1, std::uint32_t{0x0000'0184u}) == SdoAbort::None);
  rpdo.on_frame(data_frame(0x184, {0x05, 0x00, 0x00, 0x00}), at(2ms), q);
  CHECK(od.get<std::int32_t>(0x2100, 0) == 5);
}
