#pragma once
// Touch probe 1 and 2 (CiA 402 objects 0x60B8-0x60BD, 0x60D0-0x60D8), fed by
// the axis's edge events so that every latch is the exact hardware latch.
// Behaviour as Beckhoff AX8000 / EP7211 and the CiA descriptions give it;
// docs/HOMING.md, "Touch probe homing", shows how the master uses them.
//
// Function 0x60B8 (TP1 in bits 0-7, TP2 the same in bits 8-15):
//   bit 0 enable, bit 1 continuous (0 = first event only), bits 2-3 source
//   (00 the probe's digital input, 01 the encoder index, 10 per 0x60D0,
//   11 reserved), bit 4 latch rising edges, bit 5 latch falling edges.
// Status 0x60B9: bit 0 enabled, bit 1 rising-edge value stored, bit 2
//   falling-edge value stored (TP2: +8).
// Enabling (bit 0: 0 -> 1) arms both polarities and clears bits 1-2;
// setting bit 4 or 5 again (0 -> 1) re-arms that polarity only; disabling
// clears bits 0-2. In single mode the first qualifying edge of each polarity
// latches; in continuous mode every one does. Each latch increments its
// counter (0x60D5-0x60D8) and stores a time stamp in ns (0x60D1-0x60D4).

#include <array>
#include <cstdint>

#include "cia402/touch_probe_bits.hpp"
#include "emulator/sensor_events.hpp"

namespace emulator {

/// The 0x60B8 / 0x60B9 bits (TP1 layout), shared with the master.
using TouchProbeFunction = cia402::TouchProbeFunction;
using TouchProbeStatus = cia402::TouchProbeStatus;

/// Values of 0x60D0:1/2 this drive accepts (cia402/touch_probe_bits.hpp,
/// shared with the master that writes them).
using TouchProbeSource = cia402::TouchProbeSource;

struct TouchProbeConfig {
  /// What the drive's touch probe inputs 1-4 are wired to. Input 1 is TP1's
  /// digital input (source 00), input 2 TP2's.
  std::array<Signal, 4> inputs{Signal::HomeInput, Signal::HomeInput, Signal::NegativeLimit,
                               Signal::PositiveLimit};
};

class TouchProbes {
 public:
  explicit TouchProbes(TouchProbeConfig config = {});

  /// 0x60B8. Returns false (nothing changed) if a probe asks for the reserved
  /// source 11: the device refuses the write (SDO abort 0x06090030).
  bool set_function(std::uint16_t value);
  std::uint16_t function() const { return function_; }

  /// 0x60D0:probe (probe 1 or 2). Returns false (unchanged) for a value not
  /// in TouchProbeSource or a probe other than 1 and 2.
  bool set_source(unsigned probe, std::int16_t value);
  std::int16_t source(unsigned probe) const;

  /// Feed one edge; `position_offset` turns the latched encoder count into
  /// 0x6064 units (the value in force at the edge).
  void on_event(const EdgeEvent& event, std::int64_t position_offset);

  std::uint16_t status() const;  ///< 0x60B9
  /// 0x60BA/0x60BC (rising) and 0x60BB/0x60BD (falling), 0x6064 units.
  std::int64_t rising_position(unsigned probe) const;
  std::int64_t falling_position(unsigned probe) const;
  /// 0x60D5/0x60D7 (rising) and 0x60D6/0x60D8 (falling).
  std::uint16_t rising_count(unsigned probe) const;
  std::uint16_t falling_count(unsigned probe) const;
  /// 0x60D1-0x60D4: latch times, ns on the executor's timeline (mod 2^32).
  std::uint32_t rising_time_ns(unsigned probe) const;
  std::uint32_t falling_time_ns(unsigned probe) const;

 private:
  struct Probe {
    bool rising_armed = false;
    bool falling_armed = false;
    bool rising_stored = false;
    bool falling_stored = false;
    std::int64_t rising_position = 0;
    std::int64_t falling_position = 0;
    std::uint16_t rising_count = 0;
    std::uint16_t falling_count = 0;
    std::uint32_t rising_time = 0;
    std::uint32_t falling_time = 0;
    std::int16_t source_60d0 = static_cast<std::int16_t>(TouchProbeSource::EncoderIndex);
  };

  std::uint8_t bits(unsigned probe) const;
  bool source_matches(unsigned probe, Signal signal) const;
  const Probe* probe(unsigned n) const;

  TouchProbeConfig config_;
  std::uint16_t function_ = 0;
  std::array<Probe, 2> probes_{};
};

}  // namespace emulator
