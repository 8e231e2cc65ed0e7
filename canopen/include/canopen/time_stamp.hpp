#pragma once
// The TIME protocol (CiA 301 §7.2.6, time stamp object): a producer broadcasts the time of day,
// consumers take it. One object configures both roles:
//
//   0x1012 COB-ID TIME (UNSIGNED32): bit 31 = this device consumes TIME,
//          bit 30 = it produces TIME, bit 29 = 29-bit CAN-ID (not supported),
//          bits 10..0 the CAN-ID (default 0x100).
//
// | COB-ID    | DLC | bytes 0..3                                   | bytes 4..5                  |
// |-----------|-----|----------------------------------------------|-----------------------------|
// | 0x1012 ID | 6   | ms after midnight (bits 27..0; 31..28 are 0) | days since 1984-01-01       |
//
// That is the data type TIME_OF_DAY (a CiA 301 data type). The engine has no
// clock: the application hands the producer the time of day to send, and the
// consumer hands the application what it received with the time of receipt.
// TIME runs in Pre-operational and Operational (set_active).

#include <spdlog/logger.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>

#include "canopen/nmt.hpp"
#include "canopen/service.hpp"

namespace canopen {

inline constexpr std::uint16_t k1012_cob_id_time = 0x1012;
inline constexpr std::uint32_t kCobIdTimeConsumer = 0x8000'0000;  ///< bit 31 of 0x1012
inline constexpr std::uint32_t kCobIdTimeProducer = 0x4000'0000;  ///< bit 30 of 0x1012
inline constexpr std::uint32_t kDefaultCobIdTime = 0x100;         ///< 0x1012 default CAN-ID
inline constexpr std::uint8_t kTimeOfDayLength = 6;
inline constexpr std::uint32_t kMsPerDay = 86'400'000;
/// 1984-01-01T00:00:00Z, the TIME_OF_DAY epoch, in ms since the Unix epoch
/// (5113 days: 14 years, 3 of them leap years).
inline constexpr std::int64_t kTimeOfDayEpochUnixMs = 5113LL * kMsPerDay;

/// TIME_OF_DAY (a CiA 301 data type).
struct TimeOfDay {
  std::uint32_t ms_after_midnight = 0;  ///< 0 .. 86 399 999
  std::uint16_t days_since_1984 = 0;    ///< days since 1984-01-01

  /// From ms since the Unix epoch (UTC, no leap seconds); nullopt before 1984
  /// or after the last day UNSIGNED16 can count (2163-06-05).
  static std::optional<TimeOfDay> from_unix_ms(std::int64_t unix_ms);
  std::int64_t to_unix_ms() const;
  friend constexpr bool operator==(const TimeOfDay&, const TimeOfDay&) = default;
};

/// The 6 data bytes of a TIME frame; nullopt for another length, set reserved
/// bits 31..28, or ms after midnight of a day or more.
std::optional<TimeOfDay> decode_time_of_day(const Frame& frame);
void encode_time_of_day(const TimeOfDay& tod, std::uint8_t* out6);

/// A TIME received by the consumer.
struct TimeStampEvent {
  TimeOfDay time_of_day{};
  TimePoint received{};  ///< the executor's time of receipt
};

class TimeStamp final : public Service {
 public:
  using Handler = std::function<void(const TimeStampEvent& event)>;

  /// `cob_id_time` is 0x1012 as at reset communication; an invalid one is
  /// logged and replaced by the default (0x100, neither role).
  TimeStamp(std::uint32_t cob_id_time, std::shared_ptr<spdlog::logger> logger);

  void on_time_stamp(Handler handler) { on_time_stamp_ = std::move(handler); }

  /// 0x1012 written. InvalidValue for bit 29 (29-bit CAN-IDs are not
  /// supported), bits 28..11 set, or a restricted CAN-ID (CiA 301 §7.3.5).
  ParamStatus set_cob_id(std::uint32_t value);
  std::uint32_t cob_id() const { return cob_id_; }
  std::uint32_t can_id() const { return cob_id_ & 0x7FF; }
  bool produces() const { return (cob_id_ & kCobIdTimeProducer) != 0; }
  bool consumes() const { return (cob_id_ & kCobIdTimeConsumer) != 0; }

  /// Whether the NMT state lets TIME run (Pre-operational, Operational).
  void set_active(bool active) { active_ = active; }

  /// Producer: sends `tod` now. False (nothing sent) when this device is not
  /// a TIME producer, TIME does not run, or `tod` is not a valid time of day.
  bool send(const TimeOfDay& tod, FrameSink& out);

  /// Consumer: takes TIME frames on can_id(); other frames are ignored, a
  /// TIME of the wrong length or with invalid contents is logged and dropped.
  void on_frame(const Frame& frame, TimePoint now, FrameSink& out) override;
  void on_time(TimePoint, FrameSink&) override {}
  std::optional<TimePoint> next_deadline() const override { return std::nullopt; }

 private:
  std::uint32_t cob_id_ = kDefaultCobIdTime;
  bool active_ = false;
  Handler on_time_stamp_;
  std::shared_ptr<spdlog::logger> logger_;
};

}  // namespace canopen
