// Names of the PLCopen words, and the procedure -> CiA 402 method mapping
// (read off the profile's method table).

#include "master/plcopen/types.hpp"

#include <array>
#include <utility>

namespace master::plcopen {

namespace {

template <class E, std::size_t N>
std::optional<E> parse(const std::array<std::pair<std::string_view, E>, N>& names, std::string_view text) {
  for (const auto& [n, v] : names) {
    if (n == text)
      return v;
  }
  return std::nullopt;
}

constexpr std::array<std::pair<std::string_view, Direction>, 4> kDirections{{
    {"positive", Direction::Positive},
    {"negative", Direction::Negative},
    {"switch-positive", Direction::SwitchPositive},
    {"switch-negative", Direction::SwitchNegative},
}};

constexpr std::array<std::pair<std::string_view, SwitchMode>, 10> kSwitchModes{{
    {"on", SwitchMode::On},
    {"off", SwitchMode::Off},
    {"edge-on", SwitchMode::EdgeOn},
    {"rising-edge", SwitchMode::EdgeOn},
    {"edge-off", SwitchMode::EdgeOff},
    {"falling-edge", SwitchMode::EdgeOff},
    {"edge-switch-positive", SwitchMode::EdgeSwitchPositive},
    {"edge-switch-negative", SwitchMode::EdgeSwitchNegative},
    {"edge-on-inverse", SwitchMode::EdgeOnInverse},
    {"edge-off-inverse", SwitchMode::EdgeOffInverse},
}};

}  // namespace

std::string_view to_string(AxisState state) {
  switch (state) {
    case AxisState::Disabled: return "Disabled";
    case AxisState::Standstill: return "Standstill";
    case AxisState::Homing: return "Homing";
    case AxisState::Stopping: return "Stopping";
    case AxisState::ErrorStop: return "ErrorStop";
  }
  return "?";
}

std::string_view to_string(ErrorId id) {
  switch (id) {
    case ErrorId::None: return "None";
    case ErrorId::AxisDisabled: return "AxisDisabled";
    case ErrorId::AxisInErrorStop: return "AxisInErrorStop";
    case ErrorId::AxisBusy: return "AxisBusy";
    case ErrorId::NotInHomingSequence: return "NotInHomingSequence";
    case ErrorId::InvalidParameter: return "InvalidParameter";
    case ErrorId::ImpossibleSwitchMode: return "ImpossibleSwitchMode";
    case ErrorId::LimitSwitchHit: return "LimitSwitchHit";
    case ErrorId::SwitchNotFound: return "SwitchNotFound";
    case ErrorId::ReferencePulseNotFound: return "ReferencePulseNotFound";
    case ErrorId::TimeLimitExceeded: return "TimeLimitExceeded";
    case ErrorId::DistanceLimitExceeded: return "DistanceLimitExceeded";
    case ErrorId::SwitchNarrowerThanStop: return "SwitchNarrowerThanStop";
    case ErrorId::DriveHomingError: return "DriveHomingError";
    case ErrorId::DriveFault: return "DriveFault";
    case ErrorId::DriveStateTimeout: return "DriveStateTimeout";
    case ErrorId::CommunicationError: return "CommunicationError";
    case ErrorId::NodeLost: return "NodeLost";
    case ErrorId::NotReferenced: return "NotReferenced";
  }
  return "?";
}

std::string_view describe(ErrorId id) {
  switch (id) {
    case ErrorId::None: return "no error";
    case ErrorId::AxisDisabled: return "the axis is not powered: enable MC_Power first";
    case ErrorId::AxisInErrorStop: return "the axis is in ErrorStop: run MC_Reset first";
    case ErrorId::AxisBusy: return "MC_Stop holds the axis: release its Execute first";
    case ErrorId::NotInHomingSequence:
      return "a later step or FinishHoming without a homing sequence: start with a search step";
    case ErrorId::InvalidParameter: return "a parameter is out of range";
    case ErrorId::ImpossibleSwitchMode:
      return "this switch geometry has no such crossing: change Direction or SwitchMode";
    case ErrorId::LimitSwitchHit: return "a limit switch became active that the procedure may not use";
    case ErrorId::SwitchNotFound: return "the switch was not found between the limit switches";
    case ErrorId::ReferencePulseNotFound: return "no index pulse within the distance searched";
    case ErrorId::TimeLimitExceeded: return "the homing did not finish within TimeLimit";
    case ErrorId::DistanceLimitExceeded: return "the axis travelled DistanceLimit without finishing";
    case ErrorId::SwitchNarrowerThanStop:
      return "the axis stopped beyond the cam switch: lower Velocity or raise Acceleration";
    case ErrorId::DriveHomingError: return "the drive reported a homing error (statusword bit 13)";
    case ErrorId::DriveFault: return "the drive is in Fault";
    case ErrorId::DriveStateTimeout: return "the drive did not reach the CiA 402 state in time";
    case ErrorId::CommunicationError: return "an SDO transfer failed or the bus refused a frame";
    case ErrorId::NodeLost: return "the node stopped sending (lost or rebooted)";
    case ErrorId::NotReferenced: return "the drive holds no reference position";
  }
  return "?";
}

std::string_view to_string(Direction d) {
  for (const auto& [n, v] : kDirections) {
    if (v == d)
      return n;
  }
  return "?";
}
std::optional<Direction> parse_direction(std::string_view text) { return parse(kDirections, text); }

std::string_view to_string(SwitchMode m) {
  for (const auto& [n, v] : kSwitchModes) {
    if (v == m)
      return n;
  }
  return "?";
}
std::optional<SwitchMode> parse_switch_mode(std::string_view text) { return parse(kSwitchModes, text); }

std::string_view to_string(Execution e) {
  switch (e) {
    case Execution::DriveMethod: return "drive method";
    case Execution::MasterDriven: return "master-driven";
    case Execution::NoMotion: return "no motion";
  }
  return "?";
}

Crossing crossing_of(Direction direction, SwitchMode mode) {
  Crossing c;
  c.search_direction = (direction == Direction::Positive || direction == Direction::SwitchPositive) ? +1 : -1;
  const int s = c.search_direction;
  switch (mode) {
    case SwitchMode::On: c = {s, s, true, true}; break;
    case SwitchMode::Off: c = {s, s, false, true}; break;
    case SwitchMode::EdgeOn: c = {s, s, true, false}; break;
    case SwitchMode::EdgeOff: c = {s, s, false, false}; break;
    case SwitchMode::EdgeOnInverse: c = {s, -s, true, false}; break;
    case SwitchMode::EdgeOffInverse: c = {s, -s, false, false}; break;
    // Rising moving +, falling moving -: the edge with the ON side positive,
    // crossed the way the search direction goes.
    case SwitchMode::EdgeSwitchPositive: c = {s, s, s > 0, false}; break;
    case SwitchMode::EdgeSwitchNegative: c = {s, s, s < 0, false}; break;
  }
  return c;
}

std::optional<std::int8_t> cia402_method_for(cia402::HomingSignal signal, const Crossing& c,
                                             std::optional<cia402::HomeSwitchGeometry> geometry, bool index) {
  using cia402::HomingFamily;
  if (c.fast)
    return std::nullopt;  // every CiA 402 method creeps over the edge
  if (signal == cia402::HomingSignal::HomeSwitch && !geometry)
    return std::nullopt;
  const auto transition = c.entering ? cia402::FinalTransition::Entering : cia402::FinalTransition::Leaving;
  for (const cia402::HomingMethodInfo& m : cia402::homing_methods()) {
    if (m.signal != signal || m.uses_index != index || m.family == HomingFamily::CurrentPosition)
      continue;
    if (m.family == HomingFamily::IndexOnly) {  // the next index pulse moving Df
      if (m.final_direction == c.final_direction)
        return m.number;
      continue;
    }
    if (m.homes_on_home_switch() && m.geometry != *geometry)
      continue;
    if (m.initial_direction == c.search_direction && m.final_direction == c.final_direction &&
        m.transition == transition)
      return m.number;
  }
  return std::nullopt;
}

bool crossing_possible(cia402::HomeSwitchGeometry geometry, const Crossing& c) {
  const auto transition = c.entering ? cia402::FinalTransition::Entering : cia402::FinalTransition::Leaving;
  for (const cia402::HomingMethodInfo& m : cia402::homing_methods()) {
    if (m.homes_on_home_switch() && m.geometry == geometry && m.final_direction == c.final_direction &&
        m.transition == transition)
      return true;
  }
  return false;
}

}  // namespace master::plcopen
