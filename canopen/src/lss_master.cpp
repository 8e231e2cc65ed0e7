#include "canopen/lss_master.hpp"

#include <utility>

namespace canopen {

namespace {

std::shared_ptr<spdlog::logger> or_silent(std::shared_ptr<spdlog::logger> logger) {
  return logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.lss");
}

constexpr int kFirstFastscanBit = 31;
constexpr int kFastscanConfirmation = -1;  // Scan::bit after bit 0: confirm the part

}  // namespace

LssMaster::LssMaster(std::shared_ptr<spdlog::logger> logger, LssMasterConfig config)
    : config_(config), logger_(or_silent(std::move(logger))) {}

void LssMaster::cancel() {
  pending_.reset();
  scan_.reset();
}

bool LssMaster::switch_state_global(LssState state, FrameSink& out) {
  if (busy())
    return false;
  out.send(make_lss_frame(kCobIdLssMasterToSlave, LssCs::SwitchStateGlobal,
                          {static_cast<std::uint8_t>(state)}));
  return true;
}

bool LssMaster::activate_bit_timing(std::uint16_t switch_delay_ms, FrameSink& out) {
  if (busy())
    return false;
  out.send(make_lss_frame(kCobIdLssMasterToSlave, LssCs::ActivateBitTiming,
                          {static_cast<std::uint8_t>(switch_delay_ms & 0xFF),
                           static_cast<std::uint8_t>(switch_delay_ms >> 8)}));
  return true;
}

bool LssMaster::start(LssCs service, LssCs answer, bool wait_all, const Frame& request,
                      TimePoint now, FrameSink& out, Handler done) {
  if (busy())
    return false;
  pending_ = Pending{.service = service,
                     .answer = answer,
                     .wait_all = wait_all,
                     .answered = false,
                     .deadline = now + config_.timeout,
                     .done = std::move(done),
                     .result = LssMasterResult{.service = service, .address = std::nullopt}};
  out.send(request);
  return true;
}

bool LssMaster::switch_state_selective(const LssAddress& address, TimePoint now, FrameSink& out,
                                       Handler done) {
  if (busy())
    return false;
  // The first three parts are unconfirmed; the serial number's frame is the request.
  out.send(make_lss_frame_u32(kCobIdLssMasterToSlave, LssCs::SwitchStateSelectiveVendorId,
                              address.vendor_id));
  out.send(make_lss_frame_u32(kCobIdLssMasterToSlave, LssCs::SwitchStateSelectiveProductCode,
                              address.product_code));
  out.send(make_lss_frame_u32(kCobIdLssMasterToSlave, LssCs::SwitchStateSelectiveRevisionNumber,
                              address.revision_number));
  return start(LssCs::SwitchStateSelectiveSerialNumber, LssCs::SwitchStateSelectiveResponse, false,
               make_lss_frame_u32(kCobIdLssMasterToSlave, LssCs::SwitchStateSelectiveSerialNumber,
                                  address.serial_number),
               now, out, std::move(done));
}

bool LssMaster::configure_node_id(std::uint8_t node_id, TimePoint now, FrameSink& out,
                                  Handler done) {
  if (!is_valid_node_id(node_id) && node_id != kLssUnconfiguredNodeId)
    return false;
  return start(LssCs::ConfigureNodeId, LssCs::ConfigureNodeId, false,
               make_lss_frame(kCobIdLssMasterToSlave, LssCs::ConfigureNodeId, {node_id}), now, out,
               std::move(done));
}

bool LssMaster::configure_bit_timing(std::uint8_t table_index, TimePoint now, FrameSink& out,
                                     Handler done, std::uint8_t table_selector) {
  return start(LssCs::ConfigureBitTiming, LssCs::ConfigureBitTiming, false,
               make_lss_frame(kCobIdLssMasterToSlave, LssCs::ConfigureBitTiming,
                              {table_selector, table_index}),
               now, out, std::move(done));
}

bool LssMaster::store_configuration(TimePoint now, FrameSink& out, Handler done) {
  return start(LssCs::StoreConfiguration, LssCs::StoreConfiguration, false,
               make_lss_frame(kCobIdLssMasterToSlave, LssCs::StoreConfiguration), now, out,
               std::move(done));
}

bool LssMaster::inquire(LssCs what, TimePoint now, FrameSink& out, Handler done) {
  const auto cs = static_cast<std::uint8_t>(what);
  if (cs < static_cast<std::uint8_t>(LssCs::InquireVendorId) ||
      cs > static_cast<std::uint8_t>(LssCs::InquireNodeId)) {
    return false;
  }
  return start(what, what, false, make_lss_frame(kCobIdLssMasterToSlave, what), now, out,
               std::move(done));
}

bool LssMaster::identify_remote_slaves(const LssAddressRange& range, TimePoint now, FrameSink& out,
                                       Handler done) {
  if (busy())
    return false;
  const auto part = [&out](LssCs cs, std::uint32_t value) {
    out.send(make_lss_frame_u32(kCobIdLssMasterToSlave, cs, value));
  };
  part(LssCs::IdentifyRemoteSlaveVendorId, range.vendor_id);
  part(LssCs::IdentifyRemoteSlaveProductCode, range.product_code);
  part(LssCs::IdentifyRemoteSlaveRevisionLow, range.revision_low);
  part(LssCs::IdentifyRemoteSlaveRevisionHigh, range.revision_high);
  part(LssCs::IdentifyRemoteSlaveSerialLow, range.serial_low);
  return start(LssCs::IdentifyRemoteSlaveSerialHigh, LssCs::IdentifySlave, true,
               make_lss_frame_u32(kCobIdLssMasterToSlave, LssCs::IdentifyRemoteSlaveSerialHigh,
                                  range.serial_high),
               now, out, std::move(done));
}

bool LssMaster::identify_non_configured(TimePoint now, FrameSink& out, Handler done) {
  return start(LssCs::IdentifyNonConfiguredRemoteSlave, LssCs::IdentifyNonConfiguredSlave, true,
               make_lss_frame(kCobIdLssMasterToSlave, LssCs::IdentifyNonConfiguredRemoteSlave), now,
               out, std::move(done));
}

// ---- fastscan ------------------------------------------------------------------------

void LssMaster::send_fastscan(std::uint32_t id_number, std::uint8_t bit_checked, std::uint8_t sub,
                              std::uint8_t next, TimePoint now, FrameSink& out) {
  Frame f = make_lss_frame_u32(kCobIdLssMasterToSlave, LssCs::Fastscan, id_number);
  f.data[5] = bit_checked;
  f.data[6] = sub;
  f.data[7] = next;
  pending_->answered = false;
  pending_->deadline = now + config_.timeout;
  out.send(f);
}

bool LssMaster::fastscan(TimePoint now, FrameSink& out, Handler done) {
  if (busy())
    return false;
  scan_ = Scan{};
  Frame restart = make_lss_frame(kCobIdLssMasterToSlave, LssCs::Fastscan);
  restart.data[5] = kLssFastscanConfirm;
  return start(LssCs::Fastscan, LssCs::IdentifySlave, true, restart, now, out, std::move(done));
}

void LssMaster::fastscan_step(bool answered, TimePoint now, FrameSink& out) {
  Scan& s = *scan_;
  if (!s.restarted) {
    if (!answered) {
      logger_->debug("LSS master: fastscan found no non-configured slave");
      finish(now);
      return;
    }
    s.restarted = true;
    send_fastscan(0, kFirstFastscanBit, 0, 0, now, out);
    return;
  }
  if (s.bit != kFastscanConfirmation) {
    // Bits 31..bit+1 are known; bit was asked as 0: no slave agrees, so it is 1.
    if (!answered)
      s.address.set_part(s.sub, s.address.part(s.sub) | (1U << s.bit));
    --s.bit;
    if (s.bit != kFastscanConfirmation) {
      send_fastscan(s.address.part(s.sub), static_cast<std::uint8_t>(s.bit), s.sub, s.sub, now,
                    out);
    } else {
      const auto next = static_cast<std::uint8_t>((s.sub + 1) % kLssAddressParts);
      send_fastscan(s.address.part(s.sub), 0, s.sub, next, now, out);
    }
    return;
  }
  if (!answered) {
    // A slave that answered every bit no longer does: it left, or was reset.
    logger_->warn("LSS master: fastscan lost the slave at the confirmation of part {} (0x{:08X})",
                  s.sub, s.address.part(s.sub));
    finish(now);
    return;
  }
  if (s.sub + 1 == kLssAddressParts) {
    pending_->result.status = LssMasterStatus::Ok;
    pending_->result.address = s.address;
    logger_->info(
        "LSS master: fastscan selected vendor 0x{:08X} product 0x{:08X} revision "
        "0x{:08X} serial 0x{:08X}",
        s.address.vendor_id, s.address.product_code, s.address.revision_number,
        s.address.serial_number);
    finish(now);
    return;
  }
  ++s.sub;
  s.bit = kFirstFastscanBit;
  send_fastscan(0, kFirstFastscanBit, s.sub, s.sub, now, out);
}

// ---- Service -------------------------------------------------------------------------

void LssMaster::finish(TimePoint now) {
  Pending p = std::move(*pending_);
  pending_.reset();
  scan_.reset();
  p.result.time = now;
  if (p.done)
    p.done(p.result);
}

void LssMaster::on_frame(const Frame& frame, TimePoint now, FrameSink& /*out*/) {
  if (!pending_ || !is_lss_frame(frame, kCobIdLssSlaveToMaster))
    return;
  if (frame.data[0] != static_cast<std::uint8_t>(pending_->answer))
    return;
  Pending& p = *pending_;
  p.answered = true;
  if (p.wait_all) {
    if (!scan_)
      p.result.status = LssMasterStatus::Ok;  // a fastscan is Ok only at its end
    return;
  }
  switch (p.service) {
    case LssCs::ConfigureNodeId:
    case LssCs::ConfigureBitTiming:
    case LssCs::StoreConfiguration:
      p.result.error_code = frame.data[1];
      p.result.specific_error = frame.data[2];
      p.result.status = frame.data[1] == 0 ? LssMasterStatus::Ok : LssMasterStatus::Refused;
      break;
    case LssCs::InquireNodeId:
      p.result.value = frame.data[1];
      p.result.status = LssMasterStatus::Ok;
      break;
    case LssCs::InquireVendorId:
    case LssCs::InquireProductCode:
    case LssCs::InquireRevisionNumber:
    case LssCs::InquireSerialNumber:
      p.result.value = lss_u32(frame);
      p.result.status = LssMasterStatus::Ok;
      break;
    default:
      p.result.status = LssMasterStatus::Ok;
      break;
  }
  finish(now);
}

void LssMaster::on_time(TimePoint now, FrameSink& out) {
  if (!pending_ || now < pending_->deadline)
    return;
  if (scan_) {
    fastscan_step(pending_->answered, now, out);
    return;
  }
  if (!pending_->answered)
    pending_->result.status = LssMasterStatus::NoResponse;
  finish(now);
}

std::optional<TimePoint> LssMaster::next_deadline() const {
  if (!pending_)
    return std::nullopt;
  return pending_->deadline;
}

}  // namespace canopen
