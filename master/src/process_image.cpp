#include "master/process_image.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <set>
#include <stdexcept>

#include "canopen/pdo_common.hpp"
#include "cia402/objects.hpp"

namespace master {

namespace {

using canopen::DataType;
using canopen::EntrySpec;

struct TpdoLayout {
  std::uint32_t cob_base;
  std::uint8_t image_sub;     // where the second object goes
  std::uint16_t drive_index;  // the drive object it carries besides the statusword
  DataType type;
  std::uint8_t bits;
  bool monitored;  // deadline monitoring (the drive's TPDO1 and TPDO2 always run)
};

// The drives' default TPDO map (cia402_device.hpp), one row per TPDO 1..4.
constexpr std::array<TpdoLayout, kImageTpdoCount> kLayout = {{
    {0x180, kImageModeDisplay, cia402::od::k6061_modes_of_operation_display, DataType::Integer8, 8,
     true},
    {0x280, kImagePositionActual, cia402::od::k6064_position_actual_value, DataType::Integer32, 32,
     true},
    {0x380, kImageDigitalInputs, cia402::od::k60fd_digital_inputs, DataType::Unsigned32, 32, false},
    {0x480, kImageVelocityActual, cia402::od::k606c_velocity_actual_value, DataType::Integer32, 32,
     false},
}};

std::vector<std::uint8_t> checked_nodes(std::span<const std::uint8_t> nodes) {
  std::set<std::uint8_t> seen;
  for (const std::uint8_t n : nodes) {
    if (!canopen::is_valid_node_id(n)) {
      throw std::invalid_argument(fmt::format("process image: node-ID {} is not 1..127", n));
    }
    if (!seen.insert(n).second)
      throw std::invalid_argument(fmt::format("process image: node {} given twice", n));
  }
  return {nodes.begin(), nodes.end()};
}

EntrySpec image_entry(std::string name, DataType type) {
  EntrySpec s;
  s.name = std::move(name);
  s.type = type;
  s.access = canopen::Access::ReadWrite;
  s.pdo_mappable = true;
  return s;
}

}  // namespace

DriveTpdoLayout expected_drive_tpdo(std::uint8_t tpdo, std::uint8_t node) {
  if (tpdo < 1 || tpdo > kImageTpdoCount)
    throw std::invalid_argument(fmt::format("drive TPDO {} is not 1..4", tpdo));
  const TpdoLayout& l = kLayout[tpdo - 1U];
  return {l.cob_base + node,
          {canopen::pdo_mapping(cia402::od::k6041_statusword, 0, 16),
           canopen::pdo_mapping(l.drive_index, 0, l.bits)}};
}

std::optional<canopen::TimePoint> DriveImage::last_update() const {
  std::optional<canopen::TimePoint> latest;
  for (const auto& t : last_received) {
    if (t && (!latest || *t > *latest))
      latest = t;
  }
  return latest;
}

ProcessImage::ProcessImage(std::span<const std::uint8_t> nodes, ImageOptions options,
                           std::shared_ptr<spdlog::logger> logger)
    : nodes_(checked_nodes(nodes)),
      options_(options),
      logger_(logger ? std::move(logger) : std::make_shared<spdlog::logger>("master.image")) {
  const std::uint32_t deadline_ms =
      std::uint32_t{options_.drive_event_timer_ms} * options_.lost_factor;
  if (deadline_ms > 0xFFFF) {
    throw std::invalid_argument(
        fmt::format("process image: event timer {} ms x {} exceeds 65535 ms",
                    options_.drive_event_timer_ms, options_.lost_factor));
  }
  drives_.resize(nodes_.size());
  timed_out_.resize(nodes_.size());
  for (std::size_t slot = 0; slot < nodes_.size(); ++slot) {
    const std::uint8_t n = nodes_[slot];
    drives_[slot].node = n;
    const auto image_index = static_cast<std::uint16_t>(kImageBase + n);
    od_.add_record(
        image_index, fmt::format("image of node {}", n),
        {{kImageStatusword, image_entry("statusword", DataType::Unsigned16)},
         {kImageModeDisplay, image_entry("modes of operation display", DataType::Integer8)},
         {kImagePositionActual, image_entry("position actual value", DataType::Integer32)},
         {kImageDigitalInputs, image_entry("digital inputs", DataType::Unsigned32)},
         {kImageVelocityActual, image_entry("velocity actual value", DataType::Integer32)}});
    for (std::uint8_t k = 1; k <= kImageTpdoCount; ++k) {
      const TpdoLayout& l = kLayout[k - 1];
      const auto number = static_cast<std::uint16_t>(slot * kImageTpdoCount + k);
      const auto comm = static_cast<std::uint16_t>(canopen::kRpdoCommunicationBase + number - 1);
      const auto map = static_cast<std::uint16_t>(canopen::kRpdoMappingBase + number - 1);
      EntrySpec cob{.name = "COB-ID used by RPDO",
                    .type = DataType::Unsigned32,
                    .default_value = l.cob_base + n};
      EntrySpec type{
          .name = "transmission type", .type = DataType::Unsigned8, .default_value = 255u};
      EntrySpec timer{.name = "event timer",
                      .type = DataType::Unsigned16,
                      .default_value = static_cast<std::uint16_t>(l.monitored ? deadline_ms : 0)};
      od_.add_record(comm,
                     fmt::format("RPDO{} communication parameter (node {} TPDO{})", number, n, k),
                     {{1, cob}, {2, type}, {5, timer}});
      EntrySpec count{
          .name = "number of mapped objects", .type = DataType::Unsigned8, .default_value = 2u};
      EntrySpec first{.name = "mapped object 1",
                      .type = DataType::Unsigned32,
                      .default_value = canopen::pdo_mapping(image_index, kImageStatusword, 16)};
      EntrySpec second{.name = "mapped object 2",
                       .type = DataType::Unsigned32,
                       .default_value = canopen::pdo_mapping(image_index, l.image_sub, l.bits)};
      od_.add_record(map, fmt::format("RPDO{} mapping parameter", number),
                     {{0, count}, {1, first}, {2, second}});
      auto rpdo = std::make_unique<canopen::Rpdo>(od_, number, logger_);
      rpdo->on_receive(
          [this, slot, k](const canopen::Rpdo&, canopen::TimePoint t) { received(slot, k, t); });
      rpdo->on_fault([this, slot, k](const canopen::RpdoFaultEvent& e) { fault(slot, k, e); });
      rpdos_.push_back(std::move(rpdo));
    }
  }
}

ProcessImage::~ProcessImage() = default;

void ProcessImage::add_to(canopen::ServiceDriver& driver) {
  for (auto& r : rpdos_)
    driver.add(*r);
}

void ProcessImage::remove_from(canopen::ServiceDriver& driver) {
  for (auto& r : rpdos_)
    driver.remove(*r);
}

void ProcessImage::set_active(bool active, canopen::TimePoint now) {
  for (auto& r : rpdos_)
    r->set_active(active, now);
  for (std::size_t slot = 0; slot < drives_.size(); ++slot) {
    drives_[slot].lost = false;
    timed_out_[slot] = {};
    if (active) {
      drives_[slot].received = {};
      drives_[slot].last_received = {};
    }
  }
}

const DriveImage* ProcessImage::drive(std::uint8_t node) const {
  const auto it = std::find(nodes_.begin(), nodes_.end(), node);
  return it == nodes_.end() ? nullptr : &drives_[static_cast<std::size_t>(it - nodes_.begin())];
}

canopen::Duration ProcessImage::lost_after() const {
  return std::chrono::milliseconds(std::uint32_t{options_.drive_event_timer_ms} *
                                   options_.lost_factor);
}

void ProcessImage::received(std::size_t slot, std::uint8_t tpdo, canopen::TimePoint time) {
  DriveImage& d = drives_[slot];
  const auto index = static_cast<std::uint16_t>(kImageBase + d.node);
  d.statusword = od_.get<std::uint16_t>(index, kImageStatusword);
  switch (tpdo) {
    case 1:
      d.mode_display = od_.get<std::int8_t>(index, kImageModeDisplay);
      break;
    case 2:
      d.position_actual = od_.get<std::int32_t>(index, kImagePositionActual);
      break;
    case 3:
      d.digital_inputs = od_.get<std::uint32_t>(index, kImageDigitalInputs);
      break;
    default:
      d.velocity_actual = od_.get<std::int32_t>(index, kImageVelocityActual);
      break;
  }
  ++d.received[tpdo - 1U];
  d.last_received[tpdo - 1U] = time;
  for (const auto& h : update_handlers_)
    h(ImageUpdate{d.node, tpdo, time});
}

void ProcessImage::fault(std::size_t slot, std::uint8_t tpdo,
                         const canopen::RpdoFaultEvent& event) {
  if (event.fault != canopen::RpdoFault::Timeout) {
    if (event.active) {
      logger_->warn(
          "node {} TPDO{}: {} bytes received, {} mapped: the drive's PDO map differs from the "
          "master's; run the master's bring-up to configure it",
          drives_[slot].node, tpdo, event.received_length, event.mapped_length);
    }
    return;
  }
  DriveImage& d = drives_[slot];
  timed_out_[slot][tpdo - 1U] = event.active;
  // Lost only when every TPDO of the node is overdue: each carries the
  // statusword, so any one of them shows the node alive; one TPDO missing
  // its deadline is a lost frame or two (event timer refresh), not a lost node.
  bool lost = true;
  for (std::size_t k = 0; k < kImageTpdoCount; ++k) {
    if (kLayout[k].monitored && !timed_out_[slot][k])
      lost = false;
  }
  if (lost == d.lost)
    return;
  d.lost = lost;
  for (const auto& h : lost_handlers_)
    h(NodeLostEvent{d.node, tpdo, lost, event.time});
}

}  // namespace master
