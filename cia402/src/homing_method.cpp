#include "cia402/homing_method.hpp"

#include <algorithm>

#include <fmt/format.h>

namespace cia402 {
namespace {

using F = HomingFamily;
using S = HomingSignal;
using G = HomeSwitchGeometry;
using T = FinalTransition;

// CiA 402 homing mode: methods 1-14 end on an index pulse; n + 16 is the same
// motion ending on the edge itself. 33/34 home on the next index, 35/37 where
// the axis stands. docs/HOMING.md draws every row.
// Columns: number, family, signal, geometry, D0, Df, final transition.
struct Row {
  std::int8_t number;
  F family;
  S signal;
  G geometry;
  int d0;
  int df;
  T transition;
};

constexpr std::array<Row, 14> kIndexMethods{{
    {1, F::LimitSwitch, S::NegativeLimit, G::Cam, -1, +1, T::Leaving},
    {2, F::LimitSwitch, S::PositiveLimit, G::Cam, +1, -1, T::Leaving},
    {3, F::HalfRangeSwitch, S::HomeSwitch, G::Positive, +1, -1, T::Leaving},
    {4, F::HalfRangeSwitch, S::HomeSwitch, G::Positive, +1, +1, T::Entering},
    {5, F::HalfRangeSwitch, S::HomeSwitch, G::Negative, -1, +1, T::Leaving},
    {6, F::HalfRangeSwitch, S::HomeSwitch, G::Negative, -1, -1, T::Entering},
    // Cam methods: 7-10 search + first, 11-14 search - first.
    {7, F::CamSwitch, S::HomeSwitch, G::Cam, +1, -1, T::Leaving},    // E = L
    {8, F::CamSwitch, S::HomeSwitch, G::Cam, +1, +1, T::Entering},   // E = L
    {9, F::CamSwitch, S::HomeSwitch, G::Cam, +1, -1, T::Entering},   // E = U
    {10, F::CamSwitch, S::HomeSwitch, G::Cam, +1, +1, T::Leaving},   // E = U
    {11, F::CamSwitch, S::HomeSwitch, G::Cam, -1, +1, T::Leaving},   // E = U
    {12, F::CamSwitch, S::HomeSwitch, G::Cam, -1, -1, T::Entering},  // E = U
    {13, F::CamSwitch, S::HomeSwitch, G::Cam, -1, +1, T::Entering},  // E = L
    {14, F::CamSwitch, S::HomeSwitch, G::Cam, -1, -1, T::Leaving},   // E = L
}};

constexpr HomingMethodInfo info_of(const Row& row, std::int8_t number, bool index) {
  HomingMethodInfo info;
  info.number = number;
  info.family = row.family;
  info.signal = row.signal;
  info.geometry = row.geometry;
  info.initial_direction = row.d0;
  info.final_direction = row.df;
  info.transition = row.transition;
  info.uses_index = index;
  return info;
}

constexpr std::array<HomingMethodInfo, 32> kMethods = [] {
  std::array<HomingMethodInfo, 32> t{};
  std::size_t n = 0;
  for (const Row& row : kIndexMethods) t[n++] = info_of(row, row.number, true);
  for (const Row& row : kIndexMethods) t[n++] = info_of(row, static_cast<std::int8_t>(row.number + 16), false);
  for (const std::int8_t m : {std::int8_t{33}, std::int8_t{34}}) {
    HomingMethodInfo info;
    info.number = m;
    info.family = F::IndexOnly;
    info.initial_direction = info.final_direction = m == 33 ? -1 : +1;
    info.uses_index = true;
    t[n++] = info;
  }
  for (const std::int8_t m : {std::int8_t{35}, std::int8_t{37}}) {
    HomingMethodInfo info;
    info.number = m;
    info.family = F::CurrentPosition;
    t[n++] = info;
  }
  return t;
}();

constexpr std::array<std::int8_t, kMethods.size()> kNumbers = [] {
  std::array<std::int8_t, kMethods.size()> numbers{};
  for (std::size_t i = 0; i < kMethods.size(); ++i) numbers[i] = kMethods[i].number;
  // Number order (the 0x60E3 list is sorted).
  std::sort(numbers.begin(), numbers.end());
  return numbers;
}();

}  // namespace

std::string_view to_string(HomingSignal signal) {
  switch (signal) {
    case HomingSignal::None: return "none";
    case HomingSignal::NegativeLimit: return "negative limit switch";
    case HomingSignal::PositiveLimit: return "positive limit switch";
    case HomingSignal::HomeSwitch: return "home switch";
  }
  return "?";
}

std::string_view to_string(HomeSwitchGeometry geometry) {
  switch (geometry) {
    case HomeSwitchGeometry::Positive: return "positive";
    case HomeSwitchGeometry::Negative: return "negative";
    case HomeSwitchGeometry::Cam: return "cam";
  }
  return "unknown";
}

std::optional<HomeSwitchGeometry> parse_home_switch_geometry(std::string_view text) {
  for (const HomeSwitchGeometry g : kHomeSwitchGeometries) {
    if (text == to_string(g)) return g;
  }
  return std::nullopt;
}

bool HomingMethodInfo::edge_rises_in_search_direction() const {
  // Moving Df, the signal rises on an entering crossing; moving D0 the same
  // edge rises exactly when D0 = Df (a half-range switch's only edge, the
  // cam's L approached + or U approached -).
  const bool rises_in_df = transition == FinalTransition::Entering;
  return (initial_direction == final_direction) == rises_in_df;
}

std::span<const HomingMethodInfo> homing_methods() {
  static const auto sorted = [] {
    auto t = kMethods;
    std::sort(t.begin(), t.end(), [](const auto& a, const auto& b) { return a.number < b.number; });
    return t;
  }();
  return sorted;
}

std::span<const std::int8_t> implemented_homing_methods() { return kNumbers; }

std::optional<HomingMethodInfo> homing_method_info(std::int8_t method) {
  for (const HomingMethodInfo& m : kMethods) {
    if (m.number == method) return m;
  }
  return std::nullopt;
}

bool is_reserved_homing_method(std::int8_t method) {
  return method == 15 || method == 16 || method == 31 || method == 32 || method == 36;
}

bool is_standard_homing_method(int method) {
  return method == 0 || (method >= 1 && method <= 127 && homing_method_info(static_cast<std::int8_t>(method)));
}

std::string homing_method_ranges() {
  std::string text;
  const auto numbers = implemented_homing_methods();
  for (std::size_t i = 0; i < numbers.size();) {
    std::size_t j = i;
    while (j + 1 < numbers.size() && numbers[j + 1] == numbers[j] + 1) ++j;
    if (!text.empty()) text += ", ";
    text += j == i ? fmt::format("{}", int{numbers[i]}) : fmt::format("{}-{}", int{numbers[i]}, int{numbers[j]});
    i = j + 1;
  }
  return text;
}

std::optional<HomeSwitchGeometry> geometry_of_method(int method) {
  if (method < 1 || method > 127) return std::nullopt;
  const auto m = homing_method_info(static_cast<std::int8_t>(method));
  if (!m || !m->homes_on_home_switch()) return std::nullopt;
  return m->geometry;
}

std::optional<std::int8_t> switch_only_method(std::int8_t method) {
  constexpr std::int8_t kIndexStep = 16;  // methods n and n + 16 differ only in the index step
  if (method >= 1 && method <= 14) return static_cast<std::int8_t>(method + kIndexStep);
  if (method >= 17 && method <= 30) return method;
  return std::nullopt;
}

}  // namespace cia402
