#pragma once
// The CiA 402 device's simulation-only truth object 0x4000 (private to the
// device): its entries and what the truth side remembers of the last homing.

#include <array>
#include <cstdint>
#include <optional>

#include "canopen/od.hpp"
#include "emulator/cia402_device.hpp"
#include "emulator/homing_truth.hpp"

namespace emulator {

struct Cia402Device::Truth {
  std::array<canopen::Entry*, 7> entries{};  // 0x4000:1..7
  std::uint32_t starts_seen = 0;             // DriveFirmware::homing_starts() last seen
  std::optional<double> start;               // true position where that procedure started
  bool reference_taken = false;              // computed for the homing that referenced the position
  std::optional<HomingReference> reference;
};

}  // namespace emulator
