#pragma once
// Bits of the CiA 402 objects a master needs to home with a touch probe
// (CiA 402 part 2, IEC 61800-7-201, objects 0x60FD, 0x60B8, 0x60B9; docs/HOMING.md,
// "Touch probe homing"):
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

constexpr std::uint32_t bit(DigitalInput b) { return static_cast<std::uint32_t>(b); }
constexpr bool has(std::uint32_t inputs, DigitalInput b) { return (inputs & bit(b)) != 0; }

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

/// Values of 0x60D0:1/2 "touch probe source" (selected by source bits 10 of
/// 0x60B8). The list is manufacturer-defined; the project's drive numbers
/// them as Beckhoff AX8000 does and wires its touch probe inputs 1-4 to the
/// home input, the home input, the negative and the positive limit switch
/// (emulator/touch_probe.hpp). 6 (software zero impulse) is not offered.
enum class TouchProbeSource : std::int16_t {
  Input1 = 1,  ///< the home input
  Input2 = 2,  ///< the home input (TP2's own)
  Input3 = 3,  ///< the negative limit switch
  Input4 = 4,  ///< the positive limit switch
  EncoderIndex = 5,
};

constexpr std::int16_t value(TouchProbeSource s) { return static_cast<std::int16_t>(s); }

constexpr std::uint16_t bit(TouchProbeFunction f) { return static_cast<std::uint16_t>(f); }
constexpr std::uint16_t bit(TouchProbeStatus s) { return static_cast<std::uint16_t>(s); }

/// TP1-layout `bits` moved to touch probe `probe` (1 or 2) of 0x60B8 / 0x60B9.
constexpr std::uint16_t touch_probe_bits(unsigned probe, std::uint16_t bits) {
  return static_cast<std::uint16_t>((bits & 0xFFU) << (probe == 2 ? 8U : 0U));
}

}  // namespace cia402
