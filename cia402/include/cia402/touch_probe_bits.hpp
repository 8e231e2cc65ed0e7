#pragma once
// Bits of the CiA 402 objects a master needs to home with a touch probe
// (reference ../shared/reference/cia402-homing.md, sections 4 and 7):
// 0x60FD digital inputs, 0x60B8 touch probe function, 0x60B9 touch probe
// status. Drive and master use these one definition.
//
// 0x60B8 holds touch probe 1 in bits 0-7 and touch probe 2 in bits 8-15 with
// the same layout; touch_probe_bits(probe, bits) shifts TP1 bits to a probe.

#include <cstdint>

namespace cia402 {

/// 0x60FD digital inputs (bits 0-2; 3 interlock, 4-15 reserved, 16-31 manufacturer).
enum class DigitalInput : std::uint32_t {
  NegativeLimitSwitch = 1U << 0,
  PositiveLimitSwitch = 1U << 1,
  HomeSwitch = 1U << 2,
};

constexpr bool has(std::uint32_t inputs, DigitalInput b) {
  return (inputs & static_cast<std::uint32_t>(b)) != 0;
}

/// 0x60B8 touch probe function, touch probe 1 (bits 0-7).
enum class TouchProbeFunction : std::uint16_t {
  Enable = 1U << 0,
  Continuous = 1U << 1,  ///< 0: latch the first event only (single)
  SourceMask = 3U << 2,
  SourceDigitalInput = 0U << 2,  ///< the probe's own input
  SourceIndex = 1U << 2,         ///< zero impulse (index) of the position encoder
  SourceFrom60D0 = 2U << 2,      ///< 0x60D0:probe selects the source
  SourceReserved = 3U << 2,
  RisingEdge = 1U << 4,
  FallingEdge = 1U << 5,
};

/// 0x60B9 touch probe status, touch probe 1 (bits 0-7).
enum class TouchProbeStatus : std::uint16_t {
  Enabled = 1U << 0,
  RisingEdgeStored = 1U << 1,   ///< 0x60BA (TP2: 0x60BC) holds a new value
  FallingEdgeStored = 1U << 2,  ///< 0x60BB (TP2: 0x60BD)
};

constexpr std::uint16_t bit(TouchProbeFunction f) { return static_cast<std::uint16_t>(f); }
constexpr std::uint16_t bit(TouchProbeStatus s) { return static_cast<std::uint16_t>(s); }

/// TP1-layout `bits` moved to touch probe `probe` (1 or 2) of 0x60B8 / 0x60B9.
constexpr std::uint16_t touch_probe_bits(unsigned probe, std::uint16_t bits) {
  return static_cast<std::uint16_t>((bits & 0xFFU) << (probe == 2 ? 8U : 0U));
}

}  // namespace cia402
