#pragma once
// `ds402-master sdo read/write`: a value typed on the command line, to and
// from its wire form. The types are canopen's (CiA 301 table 44,
// canopen/od_types.hpp); the encoding, range checks and formatting are
// canopen::Value::encode_as and canopen::format_encoded. What is here is only
// the command line's part: the short --type names and reading the text.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "canopen/od_types.hpp"

namespace ds402_master {

/// --type NAME: u8 u16 u32 u64 i8 i16 i32 i64 f32 f64 str bytes; nullopt if unknown.
std::optional<canopen::DataType> parse_type_name(std::string_view name);
/// "u8, u16, ..." for messages.
std::string type_names();

/// "01 02 0A".
std::string hex_bytes(std::span<const std::uint8_t> data);

/// A value read, as JSON and as text.
struct DecodedValue {
  nlohmann::ordered_json value;
  std::string text;
};

/// The value in words: by `type` when known (the object's type from the EDS,
/// or --type) as canopen::format_encoded writes it ("-24", "0x0237 (567)",
/// "1.5"), else by its size (1/2/4/8 bytes: unsigned, with hex; other sizes:
/// text if printable, else bytes).
DecodedValue decode_value(std::span<const std::uint8_t> data, std::optional<canopen::DataType> type);

/// Encodes `text` as `type`, or without one as `size` bytes (signed if it
/// starts with '-'). nullopt with `error` saying what was wrong.
std::optional<std::vector<std::uint8_t>> encode_value(const std::string& text,
                                                      std::optional<canopen::DataType> type,
                                                      std::size_t size, std::string& error);

}  // namespace ds402_master
