#include "emulator/touch_probe.hpp"

namespace emulator {
namespace {

constexpr auto fn_bit(TouchProbeFunction f) { return static_cast<std::uint8_t>(f); }

}  // namespace

TouchProbes::TouchProbes(TouchProbeConfig config) : config_(config) {}

std::uint8_t TouchProbes::bits(unsigned probe) const {
  return static_cast<std::uint8_t>((function_ >> (8U * (probe - 1U))) & 0xFFU);
}

const TouchProbes::Probe* TouchProbes::probe(unsigned n) const {
  return n == 1 || n == 2 ? &probes_[n - 1] : nullptr;
}

bool TouchProbes::set_function(std::uint16_t value) {
  for (unsigned n = 1; n <= 2; ++n) {
    const auto b = static_cast<std::uint8_t>((unsigned{value} >> (8U * (n - 1U))) & 0xFFU);
    if ((b & fn_bit(TouchProbeFunction::SourceMask)) == fn_bit(TouchProbeFunction::SourceReserved)) {
      return false;
    }
  }
  for (unsigned n = 1; n <= 2; ++n) {
    const std::uint8_t old_bits = bits(n);
    const auto new_bits = static_cast<std::uint8_t>((unsigned{value} >> (8U * (n - 1U))) & 0xFFU);
    Probe& p = probes_[n - 1];
    const auto rose = [&](TouchProbeFunction f) {
      return (new_bits & fn_bit(f)) != 0 && (old_bits & fn_bit(f)) == 0;
    };
    const bool enabled = (new_bits & fn_bit(TouchProbeFunction::Enable)) != 0;
    if (!enabled) {
      p.rising_armed = p.falling_armed = false;
      p.rising_stored = p.falling_stored = false;
      continue;
    }
    if (rose(TouchProbeFunction::Enable)) {
      p.rising_armed = p.falling_armed = true;
      p.rising_stored = p.falling_stored = false;
      continue;
    }
    if (rose(TouchProbeFunction::RisingEdge)) {
      p.rising_armed = true;
      p.rising_stored = false;
    }
    if (rose(TouchProbeFunction::FallingEdge)) {
      p.falling_armed = true;
      p.falling_stored = false;
    }
  }
  function_ = value;
  return true;
}

bool TouchProbes::set_source(unsigned n, std::int16_t value) {
  if (n != 1 && n != 2) {
    return false;
  }
  if (value < static_cast<std::int16_t>(TouchProbeSource::Input1) ||
      value > static_cast<std::int16_t>(TouchProbeSource::EncoderIndex)) {
    return false;
  }
  probes_[n - 1].source_60d0 = value;
  return true;
}

std::int16_t TouchProbes::source(unsigned n) const {
  const Probe* p = probe(n);
  return p ? p->source_60d0 : std::int16_t{0};
}

bool TouchProbes::source_matches(unsigned n, Signal signal) const {
  const std::uint8_t b = bits(n);
  const auto source = static_cast<std::uint8_t>(b & fn_bit(TouchProbeFunction::SourceMask));
  if (source == fn_bit(TouchProbeFunction::SourceDigitalInput)) {
    return config_.inputs[n - 1] == signal;
  }
  if (source == fn_bit(TouchProbeFunction::SourceIndex)) {
    return signal == Signal::IndexPulse;
  }
  if (source == fn_bit(TouchProbeFunction::SourceFrom60D0)) {
    const std::int16_t v = probes_[n - 1].source_60d0;
    if (v == static_cast<std::int16_t>(TouchProbeSource::EncoderIndex)) {
      return signal == Signal::IndexPulse;
    }
    return v >= 1 && v <= 4 && config_.inputs[static_cast<std::size_t>(v - 1)] == signal;
  }
  return false;
}

void TouchProbes::on_event(const EdgeEvent& event, std::int64_t position_offset) {
  if (event.signal == Signal::FollowingError) {
    return;
  }
  const auto time_ns = static_cast<std::uint32_t>(
      static_cast<std::uint64_t>(event.time.time_since_epoch().count()) & 0xFFFF'FFFFU);
  for (unsigned n = 1; n <= 2; ++n) {
    const std::uint8_t b = bits(n);
    if ((b & fn_bit(TouchProbeFunction::Enable)) == 0 || !source_matches(n, event.signal)) {
      continue;
    }
    Probe& p = probes_[n - 1];
    const bool continuous = (b & fn_bit(TouchProbeFunction::Continuous)) != 0;
    const std::int64_t position = event.count + position_offset;
    if (event.level && (b & fn_bit(TouchProbeFunction::RisingEdge)) != 0 &&
        (continuous || p.rising_armed)) {
      p.rising_position = position;
      p.rising_time = time_ns;
      p.rising_stored = true;
      p.rising_armed = continuous;
      ++p.rising_count;
    } else if (!event.level && (b & fn_bit(TouchProbeFunction::FallingEdge)) != 0 &&
               (continuous || p.falling_armed)) {
      p.falling_position = position;
      p.falling_time = time_ns;
      p.falling_stored = true;
      p.falling_armed = continuous;
      ++p.falling_count;
    }
  }
}

std::uint16_t TouchProbes::status() const {
  std::uint16_t s = 0;
  for (unsigned n = 1; n <= 2; ++n) {
    const Probe& p = probes_[n - 1];
    std::uint16_t b = 0;
    if ((bits(n) & fn_bit(TouchProbeFunction::Enable)) != 0) {
      b |= static_cast<std::uint16_t>(TouchProbeStatus::Enabled);
    }
    if (p.rising_stored) {
      b |= static_cast<std::uint16_t>(TouchProbeStatus::RisingEdgeStored);
    }
    if (p.falling_stored) {
      b |= static_cast<std::uint16_t>(TouchProbeStatus::FallingEdgeStored);
    }
    s = static_cast<std::uint16_t>(s | (b << (8U * (n - 1U))));
  }
  return s;
}

std::int64_t TouchProbes::rising_position(unsigned n) const {
  const Probe* p = probe(n);
  return p ? p->rising_position : 0;
}
std::int64_t TouchProbes::falling_position(unsigned n) const {
  const Probe* p = probe(n);
  return p ? p->falling_position : 0;
}
std::uint16_t TouchProbes::rising_count(unsigned n) const {
  const Probe* p = probe(n);
  return p ? p->rising_count : std::uint16_t{0};
}
std::uint16_t TouchProbes::falling_count(unsigned n) const {
  const Probe* p = probe(n);
  return p ? p->falling_count : std::uint16_t{0};
}
std::uint32_t TouchProbes::rising_time_ns(unsigned n) const {
  const Probe* p = probe(n);
  return p ? p->rising_time : 0U;
}
std::uint32_t TouchProbes::falling_time_ns(unsigned n) const {
  const Probe* p = probe(n);
  return p ? p->falling_time : 0U;
}

}  // namespace emulator
