#include "canopen/time_stamp.hpp"

#include <utility>

#include "canopen/od_communication.hpp"
#include "canopen/od_types.hpp"

namespace canopen {

namespace {

std::shared_ptr<spdlog::logger> or_silent(std::shared_ptr<spdlog::logger> logger) {
  return logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.time");
}

constexpr std::uint32_t kMsAfterMidnightMask = 0x0FFF'FFFF;  // UNSIGNED28 in bytes 0..3
constexpr std::uint32_t kTimeCanIdMask = 0x7FF;
constexpr std::uint32_t kTimeReservedBits = 0x1FFF'F800;  // bits 28..11 (with an 11-bit CAN-ID)
constexpr std::int64_t kMaxDays = 0xFFFF;

bool valid(const TimeOfDay& tod) {
  return tod.ms_after_midnight < kMsPerDay;
}

}  // namespace

std::optional<TimeOfDay> TimeOfDay::from_unix_ms(std::int64_t unix_ms) {
  const std::int64_t since = unix_ms - kTimeOfDayEpochUnixMs;
  if (since < 0)
    return std::nullopt;
  const std::int64_t days = since / kMsPerDay;
  if (days > kMaxDays)
    return std::nullopt;
  return TimeOfDay{static_cast<std::uint32_t>(since % kMsPerDay), static_cast<std::uint16_t>(days)};
}

std::int64_t TimeOfDay::to_unix_ms() const {
  return kTimeOfDayEpochUnixMs + static_cast<std::int64_t>(days_since_1984) * kMsPerDay +
         ms_after_midnight;
}

void encode_time_of_day(const TimeOfDay& tod, std::uint8_t* out6) {
  encode(static_cast<std::uint32_t>(tod.ms_after_midnight & kMsAfterMidnightMask), out6);
  encode(tod.days_since_1984, out6 + 4);
}

std::optional<TimeOfDay> decode_time_of_day(const Frame& frame) {
  if (frame.is_remote() || frame.len != kTimeOfDayLength)
    return std::nullopt;
  const auto ms = static_cast<std::uint32_t>(load_le(&frame.data[0], 4));
  if ((ms & ~kMsAfterMidnightMask) != 0)
    return std::nullopt;
  const TimeOfDay tod{ms, static_cast<std::uint16_t>(load_le(&frame.data[4], 2))};
  if (!valid(tod))
    return std::nullopt;
  return tod;
}

TimeStamp::TimeStamp(std::uint32_t cob_id_time, std::shared_ptr<spdlog::logger> logger)
    : logger_(or_silent(std::move(logger))) {
  if (set_cob_id(cob_id_time) != ParamStatus::Ok) {
    logger_->error("TIME: 0x1012 = 0x{:08X} is not a valid COB-ID TIME; using 0x{:03X}",
                   cob_id_time, kDefaultCobIdTime);
  }
}

ParamStatus TimeStamp::set_cob_id(std::uint32_t value) {
  if ((value & od::kCobIdExtended) != 0 || (value & kTimeReservedBits) != 0 ||
      od::is_restricted_can_id(value & kTimeCanIdMask)) {
    return ParamStatus::InvalidValue;
  }
  cob_id_ = value;
  return ParamStatus::Ok;
}

bool TimeStamp::send(const TimeOfDay& tod, FrameSink& out) {
  if (!produces() || !active_ || !valid(tod))
    return false;
  Frame f;
  f.id = can_id();
  f.len = kTimeOfDayLength;
  encode_time_of_day(tod, f.data.data());
  out.send(f);
  return true;
}

void TimeStamp::on_frame(const Frame& frame, TimePoint now, FrameSink& /*out*/) {
  if (!consumes() || !active_ || frame.id != can_id() || frame.is_extended() || frame.is_error() ||
      frame.is_fd()) {
    return;
  }
  const auto tod = decode_time_of_day(frame);
  if (!tod) {
    logger_->warn("TIME: ignored a TIME frame of {} bytes that is not a valid TIME_OF_DAY",
                  frame.len);
    return;
  }
  if (on_time_stamp_)
    on_time_stamp_(TimeStampEvent{*tod, now});
}

}  // namespace canopen
