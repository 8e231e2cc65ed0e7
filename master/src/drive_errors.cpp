#include "master/drive_errors.hpp"

#include <fmt/format.h>

#include <array>
#include <string>
#include <utility>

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

struct Named {
  std::uint16_t code;
  std::string_view name;
};

// CiA 402 error codes (IEC 61800-7-201, error code table) a servo drive reports.
constexpr std::array<Named, 24> kCia402Errors = {{
    {0x2310, "continuous over-current"},
    {0x2320, "short circuit or earth leakage"},
    {0x3110, "mains over-voltage"},
    {0x3120, "mains under-voltage"},
    {0x3210, "DC link over-voltage"},
    {0x3220, "DC link under-voltage"},
    {0x4210, "excess temperature device"},
    {0x4310, "excess temperature drive"},
    {0x5112, "supply voltage low"},
    {0x5530, "EEPROM / data storage failure"},
    {0x6010, "software reset (watchdog)"},
    {0x6320, "parameter error"},
    {0x7121, "motor blocked"},
    {0x7300, "sensor error"},
    {0x7305, "incremental sensor 1 fault (encoder)"},
    {0x7500, "communication error"},
    {0x8110, "CAN overrun (objects lost)"},
    {0x8130, "life guard error or heartbeat error"},
    {0x8400, "velocity speed controller error"},
    {0x8611, "following error (|0x60F4| above 0x6065 for longer than 0x6066)"},
    {0x8612, "reference limit (a limit switch was reached)"},
    {0x8613, "homing error"},
    {0xFF00, "device specific"},
    {0x0000, "no error"},
}};

}  // namespace

std::optional<std::string_view> drive_error_name(std::uint16_t code) {
  if (homing_error_of_code(code))
    return homing_error_text(code);
  for (const auto& e : kCia402Errors) {
    if (e.code == code)
      return e.name;
  }
  return std::nullopt;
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
