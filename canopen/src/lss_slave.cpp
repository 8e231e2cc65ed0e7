#include "canopen/lss_slave.hpp"

#include <utility>

#include "canopen/od_types.hpp"

namespace canopen {

namespace {

std::shared_ptr<spdlog::logger> or_silent(std::shared_ptr<spdlog::logger> logger) {
  return logger ? std::move(logger) : std::make_shared<spdlog::logger>("canopen.lss");
}

constexpr std::uint8_t kAllSelectiveParts = 0x0F;  // cs 0x40..0x43
constexpr std::uint8_t kAllIdentifyParts = 0x3F;   // cs 0x46..0x4B
constexpr std::uint8_t kLastFastscanBit = 31;

bool valid_lss_node_id(std::uint8_t node_id) {
  return is_valid_node_id(node_id) || node_id == kLssUnconfiguredNodeId;
}

}  // namespace

// ---- the slave -----------------------------------------------------------------------

LssSlave::LssSlave(const LssAddress& address, std::uint8_t node_id,
                   std::shared_ptr<spdlog::logger> logger, LssSlaveConfig config)
    : address_(address),
      config_(config),
      logger_(or_silent(std::move(logger))),
      active_node_id_(valid_lss_node_id(node_id) ? node_id : kLssUnconfiguredNodeId),
      pending_node_id_(active_node_id_) {
  if (!valid_lss_node_id(node_id)) {
    logger_->error("LSS slave: node-ID {} is neither 1..127 nor 0xFF; taken as 0xFF (none)",
                   node_id);
  }
}

void LssSlave::reset_communication() {
  active_node_id_ = pending_node_id_;
}

void LssSlave::enter(LssState state) {
  if (state != state_)
    logger_->debug("LSS slave {:08X}: {} -> {}", address_.serial_number, to_string(state_),
                   to_string(state));
  state_ = state;
  selective_seen_ = 0;
}

void LssSlave::reply(const Frame& frame, TimePoint now, FrameSink& out) {
  // After activate bit timing the slave is silent for two switch delays.
  if (silent_until_ && now < *silent_until_) {
    logger_->debug("LSS slave: answer 0x{:02X} not sent while switching bit timing", frame.data[0]);
    return;
  }
  out.send(frame);
}

void LssSlave::on_frame(const Frame& frame, TimePoint now, FrameSink& out) {
  if (!is_lss_frame(frame, kCobIdLssMasterToSlave))
    return;
  const auto cs = static_cast<LssCs>(frame.data[0]);
  const std::uint32_t value = lss_u32(frame);
  const bool configuration = state_ == LssState::Configuration;
  switch (cs) {
    case LssCs::SwitchStateGlobal:
      switch_state_global(frame, now);
      return;
    case LssCs::SwitchStateSelectiveVendorId:
    case LssCs::SwitchStateSelectiveProductCode:
    case LssCs::SwitchStateSelectiveRevisionNumber:
    case LssCs::SwitchStateSelectiveSerialNumber:
      if (!configuration)
        switch_state_selective(cs, value, now, out);
      return;
    case LssCs::IdentifyRemoteSlaveVendorId:
    case LssCs::IdentifyRemoteSlaveProductCode:
    case LssCs::IdentifyRemoteSlaveRevisionLow:
    case LssCs::IdentifyRemoteSlaveRevisionHigh:
    case LssCs::IdentifyRemoteSlaveSerialLow:
    case LssCs::IdentifyRemoteSlaveSerialHigh:
      identify_remote_slave(cs, value, now, out);
      return;
    case LssCs::IdentifyNonConfiguredRemoteSlave:
      if (non_configured())
        reply(make_lss_frame(kCobIdLssSlaveToMaster, LssCs::IdentifyNonConfiguredSlave), now, out);
      return;
    case LssCs::Fastscan:
      if (!configuration)
        fastscan(frame, now, out);
      return;
    case LssCs::ConfigureNodeId:
      if (configuration)
        configure_node_id(frame.data[1], now, out);
      return;
    case LssCs::ConfigureBitTiming:
      if (configuration)
        configure_bit_timing(frame.data[1], frame.data[2], now, out);
      return;
    case LssCs::ActivateBitTiming:
      if (configuration)
        activate_bit_timing(static_cast<std::uint16_t>(load_le(&frame.data[1], 2)), now);
      return;
    case LssCs::StoreConfiguration:
      if (configuration)
        store_configuration(now, out);
      return;
    case LssCs::InquireVendorId:
    case LssCs::InquireProductCode:
    case LssCs::InquireRevisionNumber:
    case LssCs::InquireSerialNumber:
    case LssCs::InquireNodeId:
      if (configuration)
        inquire(cs, now, out);
      return;
    case LssCs::SwitchStateSelectiveResponse:
    case LssCs::IdentifySlave:
    case LssCs::IdentifyNonConfiguredSlave:
      return;  // slave responses, not requests
  }
  logger_->debug("LSS slave: ignored unknown command specifier 0x{:02X}", frame.data[0]);
}

void LssSlave::on_time(TimePoint now, FrameSink& /*out*/) {
  if (!bit_timing_switch_at_ || now < *bit_timing_switch_at_)
    return;
  const TimePoint at = *bit_timing_switch_at_;
  bit_timing_switch_at_.reset();
  logger_->info("LSS slave: switching to bit timing index {}", bit_timing_switching_to_);
  if (on_bit_timing_)
    on_bit_timing_(bit_timing_switching_to_, at);
}

void LssSlave::switch_state_global(const Frame& frame, TimePoint now) {
  const std::uint8_t mode = frame.data[1];
  if (mode == static_cast<std::uint8_t>(LssState::Configuration)) {
    enter(LssState::Configuration);
    return;
  }
  if (mode != static_cast<std::uint8_t>(LssState::Waiting)) {
    logger_->warn(
        "LSS slave: switch state global with mode {} ignored (0 waiting, 1 configuration)", mode);
    return;
  }
  const bool joins = state_ == LssState::Configuration &&
                     active_node_id_ == kLssUnconfiguredNodeId &&
                     pending_node_id_ != kLssUnconfiguredNodeId;
  enter(LssState::Waiting);
  // CiA 305: a device without a node-ID that was given one resets
  // communication by itself on leaving the configuration state.
  if (joins && on_reset_request_)
    on_reset_request_(now);
}

void LssSlave::switch_state_selective(LssCs cs, std::uint32_t value, TimePoint now,
                                      FrameSink& out) {
  const auto part =
      static_cast<std::uint8_t>(static_cast<std::uint8_t>(cs) -
                                static_cast<std::uint8_t>(LssCs::SwitchStateSelectiveVendorId));
  selective_.set_part(part, value);
  selective_seen_ = static_cast<std::uint8_t>(selective_seen_ | (1U << part));
  if (cs != LssCs::SwitchStateSelectiveSerialNumber)
    return;
  const bool all = selective_seen_ == kAllSelectiveParts;
  const bool match = all && selective_ == address_;
  selective_seen_ = 0;
  if (!match)
    return;
  enter(LssState::Configuration);
  reply(make_lss_frame(kCobIdLssSlaveToMaster, LssCs::SwitchStateSelectiveResponse), now, out);
}

void LssSlave::identify_remote_slave(LssCs cs, std::uint32_t value, TimePoint now, FrameSink& out) {
  const auto part =
      static_cast<std::uint8_t>(static_cast<std::uint8_t>(cs) -
                                static_cast<std::uint8_t>(LssCs::IdentifyRemoteSlaveVendorId));
  switch (cs) {
    case LssCs::IdentifyRemoteSlaveVendorId:
      identify_.vendor_id = value;
      break;
    case LssCs::IdentifyRemoteSlaveProductCode:
      identify_.product_code = value;
      break;
    case LssCs::IdentifyRemoteSlaveRevisionLow:
      identify_.revision_low = value;
      break;
    case LssCs::IdentifyRemoteSlaveRevisionHigh:
      identify_.revision_high = value;
      break;
    case LssCs::IdentifyRemoteSlaveSerialLow:
      identify_.serial_low = value;
      break;
    default:
      identify_.serial_high = value;
      break;
  }
  identify_seen_ = static_cast<std::uint8_t>(identify_seen_ | (1U << part));
  if (cs != LssCs::IdentifyRemoteSlaveSerialHigh)
    return;
  const bool match = identify_seen_ == kAllIdentifyParts && identify_.contains(address_);
  identify_seen_ = 0;
  if (match)
    reply(make_lss_frame(kCobIdLssSlaveToMaster, LssCs::IdentifySlave), now, out);
}

void LssSlave::fastscan(const Frame& frame, TimePoint now, FrameSink& out) {
  // Only a slave without any node-ID takes part (CiA 305 fastscan).
  if (!non_configured())
    return;
  const std::uint32_t id_number = lss_u32(frame);
  const std::uint8_t bit_checked = frame.data[5];
  const std::uint8_t sub = frame.data[6];
  const std::uint8_t next = frame.data[7];
  if (bit_checked == kLssFastscanConfirm) {
    fastscan_sub_ = 0;
    reply(make_lss_frame(kCobIdLssSlaveToMaster, LssCs::IdentifySlave), now, out);
    return;
  }
  if (bit_checked > kLastFastscanBit || sub >= kLssAddressParts || next >= kLssAddressParts) {
    logger_->debug("LSS slave: fastscan with BitChecked {} LSSSub {} LSSNext {} ignored",
                   bit_checked, sub, next);
    return;
  }
  if (sub != fastscan_sub_)
    return;  // it lost an earlier comparison of this scan, or is past this part
  // The bits from 31 down to BitChecked must match; the lower ones are unknown yet.
  const std::uint32_t mask = 0xFFFF'FFFFU << bit_checked;
  if ((id_number & mask) != (address_.part(sub) & mask))
    return;
  fastscan_sub_ = next;
  // The whole address matched when the master moves on from the serial number
  // (LSSNext wraps to a lower part): the slave is selected.
  if (bit_checked == 0 && next < sub)
    enter(LssState::Configuration);
  reply(make_lss_frame(kCobIdLssSlaveToMaster, LssCs::IdentifySlave), now, out);
}

void LssSlave::configure_node_id(std::uint8_t node_id, TimePoint now, FrameSink& out) {
  LssConfigureNodeIdError error = LssConfigureNodeIdError::Ok;
  if (valid_lss_node_id(node_id)) {
    pending_node_id_ = node_id;
    logger_->info("LSS slave: pending node-ID {} (active at the next reset communication)",
                  node_id);
    if (on_node_id_)
      on_node_id_(node_id);
  } else {
    error = LssConfigureNodeIdError::NodeIdOutOfRange;
    logger_->warn("LSS slave: configure node-ID {} refused (1..127 or 0xFF)", node_id);
  }
  reply(make_lss_frame(kCobIdLssSlaveToMaster, LssCs::ConfigureNodeId,
                       {static_cast<std::uint8_t>(error), 0}),
        now, out);
}

void LssSlave::configure_bit_timing(std::uint8_t table, std::uint8_t index, TimePoint now,
                                    FrameSink& out) {
  const bool supported = table == kLssStandardBitTimingTable && index < 16 &&
                         (config_.supported_bit_timings & (1U << index)) != 0;
  if (supported)
    pending_bit_timing_ = index;
  else
    logger_->warn("LSS slave: bit timing table {} index {} not supported", table, index);
  const auto error =
      supported ? LssConfigureBitTimingError::Ok : LssConfigureBitTimingError::NotSupported;
  reply(make_lss_frame(kCobIdLssSlaveToMaster, LssCs::ConfigureBitTiming,
                       {static_cast<std::uint8_t>(error), 0}),
        now, out);
}

void LssSlave::activate_bit_timing(std::uint16_t delay_ms, TimePoint now) {
  if (!pending_bit_timing_) {
    logger_->warn("LSS slave: activate bit timing without a configured bit timing; ignored");
    return;
  }
  const Duration delay = std::chrono::milliseconds(delay_ms);
  bit_timing_switching_to_ = *pending_bit_timing_;
  bit_timing_switch_at_ = now + delay;
  silent_until_ = now + 2 * delay;
}

void LssSlave::store_configuration(TimePoint now, FrameSink& out) {
  LssStoreError error = LssStoreError::NotSupported;
  if (on_store_) {
    error = on_store_(
        LssStoredConfiguration{.node_id = pending_node_id_, .bit_timing = pending_bit_timing_});
  }
  reply(make_lss_frame(kCobIdLssSlaveToMaster, LssCs::StoreConfiguration,
                       {static_cast<std::uint8_t>(error), 0}),
        now, out);
}

void LssSlave::inquire(LssCs cs, TimePoint now, FrameSink& out) {
  if (cs == LssCs::InquireNodeId) {
    reply(make_lss_frame(kCobIdLssSlaveToMaster, cs, {active_node_id_}), now, out);
    return;
  }
  const auto part = static_cast<std::uint8_t>(static_cast<std::uint8_t>(cs) -
                                              static_cast<std::uint8_t>(LssCs::InquireVendorId));
  reply(make_lss_frame_u32(kCobIdLssSlaveToMaster, cs, address_.part(part)), now, out);
}

}  // namespace canopen
