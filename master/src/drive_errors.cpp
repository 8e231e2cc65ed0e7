#include "master/drive_errors.hpp"

#include <fmt/format.h>

#include <array>
#include <string>
#include <utility>

#include "cia402/device_errors.hpp"
#include "cia402/homing_errors.hpp"

namespace master {

namespace {

using cia402::homing_error_of_code;

// "homing error: <cause>" for the drive's homing error codes, built once.
std::string_view homing_error_text(std::uint16_t code) {
  static const auto texts = [] {
    std::array<std::string, cia402::kHomingErrors.size()> t;
    for (std::size_t i = 0; i < t.size(); ++i)
      t[i] = fmt::format("homing error: {}", cia402::to_string(cia402::kHomingErrors[i]));
    return t;
  }();
  for (std::size_t i = 0; i < texts.size(); ++i) {
    if (static_cast<std::uint16_t>(cia402::kHomingErrors[i]) == code)
      return texts[i];
  }
  return "homing error";
}

}  // namespace

std::optional<std::string_view> drive_error_name(std::uint16_t code) {
  if (homing_error_of_code(code))
    return homing_error_text(code);
  return cia402::device_error_name(code);
}

bool is_homing_error_code(std::uint16_t code) {
  return cia402::homing_error_of_code(code).has_value();
}

std::string describe_drive_error(std::uint16_t code) {
  if (code == 0)
    return "no error";
  if (auto n = drive_error_name(code))
    return fmt::format("0x{:04X} {}", code, *n);
  if (auto n = canopen::emcy_code_name(code))
    return fmt::format("0x{:04X} {}", code, *n);
  return fmt::format("0x{:04X} {}", code, canopen::emcy_code_class(code));
}

canopen::EmcyCodeNamer drive_error_namer() {
  return [](std::uint16_t code) { return drive_error_name(code); };
}

}  // namespace master
