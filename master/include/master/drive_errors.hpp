#pragma once
// Drive error codes in words: what 0x603F (error code) and the EMCY error code
// of a CiA 402 drive mean, so that every fault the master reports reads as a
// sentence ("node 3: 0xFF04 homing error: a limit switch the method does not use
// became active").
//
// Three sources, asked in this order:
//  - the manufacturer-specific homing error codes of the project's drive
//    (0xFF01..0xFF09, cia402/homing_errors.hpp, the table the drive uses too);
//  - the CiA 402 codes a servo drive uses (cia402/device_errors.hpp, the table
//    the drive raises its codes from):
//    0x8611 following error, 0x8612 reference limit, ...;
//  - the generic CiA 301 table (canopen::emcy_code_name), then the code's class.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "canopen/emcy.hpp"

namespace master {

/// The name of a CiA 402 or project-drive code, if this table knows it.
std::optional<std::string_view> drive_error_name(std::uint16_t code);

/// "0x8611 following error"; for an unknown code its class ("0x2310 current,
/// CANopen device output side"); "no error" for 0.
std::string describe_drive_error(std::uint16_t code);

/// A namer for canopen::EmcyConsumer::set_code_namer.
canopen::EmcyCodeNamer drive_error_namer();

/// Whether `code` is one of the drive's homing error codes (0xFF01..0xFF09).
bool is_homing_error_code(std::uint16_t code);

}  // namespace master
