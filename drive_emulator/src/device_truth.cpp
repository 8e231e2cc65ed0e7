// 0x4000 "Simulation only: axis truth" (cia402/objects.hpp): the truth side
// of the emulated drive on the bus. Values come from the axis model and from
// homing_reference() (emulator/homing_truth.hpp); nothing here feeds back
// into the firmware, which homes from its sensors alone.

#include <string>

#include "device_truth.hpp"

namespace emulator {

namespace od = cia402::od;
using canopen::Access;
using canopen::DataType;
using canopen::EntrySpec;
using canopen::SdoAbort;

namespace {

EntrySpec truth_value(std::string name, DataType type) {
  EntrySpec s;
  s.name = "Simulation only: " + std::move(name);
  s.type = type;
  s.access = Access::ReadOnly;
  s.pdo_mappable = true;
  return s;
}

// Bits of 0x4000:7.
constexpr std::uint8_t kHomedValid = 1U << 0U;  // subs 3, 4
constexpr std::uint8_t kEdgeValid = 1U << 1U;   // sub 5
constexpr std::uint8_t kIndexValid = 1U << 2U;  // sub 6

}  // namespace

void Cia402Device::add_truth_objects() {
  using enum DataType;
  od_.add_record(od::k4000_truth, "Simulation only: axis truth",
                 {{od::k4000_sub1_true_output_angle, truth_value("true output angle (rad)", Real64)},
                  {od::k4000_sub2_true_encoder_position, truth_value("true encoder position (counts)", Real64)},
                  {od::k4000_sub3_true_position, truth_value("true position (counts)", Real64)},
                  {od::k4000_sub4_homing_error, truth_value("homing error (counts)", Real64)},
                  {od::k4000_sub5_true_switch_edge, truth_value("true switch edge (counts)", Real64)},
                  {od::k4000_sub6_true_index_position, truth_value("true index position (counts)", Real64)},
                  {od::k4000_sub7_truth_valid, truth_value("truth valid", Unsigned8)}});
  truth_ = std::make_unique<Truth>();
  for (std::uint8_t sub = 1; sub <= truth_->entries.size(); ++sub) {
    truth_->entries[sub - 1U] = &od_.at(od::k4000_truth, sub);
    // Computed at the read from the axis as it is now (an SDO upload or a TPDO sampling).
    od_.add_read_hook(od::k4000_truth, sub, [this](canopen::ReadRequest&) {
      publish_truth(false);
      return SdoAbort::None;
    });
  }
}

void Cia402Device::publish_truth(bool notify) {
  if (!truth_) return;
  Truth& t = *truth_;
  const AxisTruth now = axis_.truth();

  // A homing start is seen here in the same step (every path that starts one
  // publishes before the axis moves on): where the axis truly stood.
  if (firmware_.homing_starts() != t.starts_seen) {
    t.starts_seen = firmware_.homing_starts();
    t.start = now.counts;
    t.reference_taken = false;
    t.reference.reset();
  }
  const HomingEngine& homing = firmware_.homing();
  if (homing.homed() && homing.measurement() && !t.reference_taken) {
    // At the homing's end, while its edges are still in the axis's recent history.
    t.reference = homing_reference(axis_, *homing.measurement(), t.start);
    t.reference_taken = true;
  }

  std::array<double, 6> v{now.output_position_rad, now.counts, 0.0, 0.0, 0.0, 0.0};
  std::uint8_t valid = 0;
  if (homing.homed() && t.reference) {
    const HomingReference& r = *t.reference;
    v[2] = r.in_position_frame(now.counts);
    v[3] = static_cast<double>(firmware_.position_actual()) - v[2];
    valid |= kHomedValid;
    if (r.edge) {
      v[4] = r.in_position_frame(*r.edge);
      valid |= kEdgeValid;
    }
    if (r.index) {
      v[5] = r.in_position_frame(*r.index);
      valid |= kIndexValid;
    }
  }
  const auto put = [&](canopen::Entry& e, auto value) {
    if (e.get<decltype(value)>() == value) return;
    if (notify) {
      (void)od_.set(e, value);
    } else {
      e.assign(value);
    }
  };
  for (std::size_t i = 0; i < v.size(); ++i) put(*t.entries[i], v[i]);
  put(*t.entries[6], valid);
}

}  // namespace emulator
