#include "sdo_value.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <stdexcept>
#include <utility>

#include "arguments.hpp"

namespace ds402_master {

namespace {

using canopen::DataType;

constexpr std::array<std::pair<std::string_view, DataType>, 12> kTypeNames = {{
    {"u8", DataType::Unsigned8},
    {"u16", DataType::Unsigned16},
    {"u32", DataType::Unsigned32},
    {"u64", DataType::Unsigned64},
    {"i8", DataType::Integer8},
    {"i16", DataType::Integer16},
    {"i32", DataType::Integer32},
    {"i64", DataType::Integer64},
    {"f32", DataType::Real32},
    {"f64", DataType::Real64},
    {"str", DataType::VisibleString},
    {"bytes", DataType::OctetString},
}};

/// The unsigned type of `size` bytes (1, 2, 4, 8), or the signed one.
std::optional<DataType> integer_type_of_size(std::size_t size, bool is_signed) {
  switch (size) {
    case 1: return is_signed ? DataType::Integer8 : DataType::Unsigned8;
    case 2: return is_signed ? DataType::Integer16 : DataType::Unsigned16;
    case 4: return is_signed ? DataType::Integer32 : DataType::Unsigned32;
    case 8: return is_signed ? DataType::Integer64 : DataType::Unsigned64;
    default: return std::nullopt;
  }
}

bool printable(std::span<const std::uint8_t> data) {
  return !data.empty() &&
         std::all_of(data.begin(), data.end(), [](std::uint8_t c) { return c >= 0x20 && c < 0x7F; });
}

/// The text of a value as canopen::Value (numbers range-checked later by encode_as).
std::optional<canopen::Value> value_of_text(const std::string& text, DataType type, std::string& error) {
  if (type == DataType::VisibleString)
    return canopen::Value(text);
  if (canopen::is_variable_size(type)) {
    std::vector<std::uint8_t> bytes;
    std::string digits;
    for (const char c : text) {
      if (c != ' ' && c != ':')
        digits.push_back(c);
    }
    const auto bad = [&] {
      error = fmt::format("\"{}\" is not a byte string; write hex bytes, e.g. \"01 02 0A\"", text);
      return std::nullopt;
    };
    if (digits.size() % 2 != 0)
      return bad();
    for (std::size_t i = 0; i < digits.size(); i += 2) {
      const auto b = parse_unsigned(digits.substr(i, 2), 16);
      if (!b)
        return bad();
      bytes.push_back(static_cast<std::uint8_t>(*b));
    }
    return canopen::Value(std::move(bytes));
  }
  if (canopen::is_real(type)) {
    double v = 0;
    const char* begin = text.data() + (text.starts_with('+') ? 1 : 0);
    const auto [p, ec] = std::from_chars(begin, text.data() + text.size(), v);
    if (text.empty() || ec != std::errc{} || p != text.data() + text.size()) {
      error = fmt::format("\"{}\" is not a number", text);
      return std::nullopt;
    }
    return canopen::Value(v);
  }
  const bool negative = text.starts_with('-');
  const auto magnitude = parse_unsigned(negative ? text.substr(1) : text, 10);
  if (!magnitude || (negative && *magnitude > std::uint64_t{1} << 63)) {
    error = fmt::format("\"{}\" is not an integer (decimal, or hex with 0x)", text);
    return std::nullopt;
  }
  if (!negative)
    return canopen::Value(*magnitude);
  return canopen::Value(*magnitude == std::uint64_t{1} << 63
                            ? std::numeric_limits<std::int64_t>::min()
                            : -static_cast<std::int64_t>(*magnitude));
}

}  // namespace

std::optional<DataType> parse_type_name(std::string_view name) {
  for (const auto& [n, t] : kTypeNames) {
    if (n == name)
      return t;
  }
  return std::nullopt;
}

std::string type_names() {
  std::string s;
  for (const auto& entry : kTypeNames)
    s += fmt::format("{}{}", s.empty() ? "" : ", ", entry.first);
  return s;
}

std::string hex_bytes(std::span<const std::uint8_t> data) {
  std::string s;
  for (const auto b : data)
    s += fmt::format("{}{:02X}", s.empty() ? "" : " ", b);
  return s;
}

DecodedValue decode_value(std::span<const std::uint8_t> data, std::optional<DataType> type) {
  if (type == DataType::VisibleString)
    return {std::string(data.begin(), data.end()), std::string(data.begin(), data.end())};
  if (type && canopen::is_variable_size(*type))
    return {hex_bytes(data), hex_bytes(data)};
  if (type && canopen::data_type_size(*type) != data.size()) {
    return {hex_bytes(data), fmt::format("{} ({} bytes received, {} is {} bytes)", hex_bytes(data),
                                         data.size(), canopen::data_type_name(*type),
                                         canopen::data_type_size(*type))};
  }
  if (!type) {
    type = integer_type_of_size(data.size(), false);
    if (!type) {
      if (printable(data)) {
        const std::string s(data.begin(), data.end());
        return {s, fmt::format("\"{}\"", s)};
      }
      return {hex_bytes(data), hex_bytes(data)};
    }
  }
  const std::string text = canopen::format_encoded(*type, data);
  if (canopen::is_real(*type)) {
    return {*type == DataType::Real32 ? static_cast<double>(canopen::decode<float>(data.data()))
                                      : canopen::decode<double>(data.data()),
            text};
  }
  if (canopen::is_signed_integer(*type))
    return {canopen::load_le_signed(data.data(), data.size()), text};
  return {canopen::load_le(data.data(), data.size()), text};
}

std::optional<std::vector<std::uint8_t>> encode_value(const std::string& text,
                                                      std::optional<DataType> type, std::size_t size,
                                                      std::string& error) {
  if (!type) {
    type = integer_type_of_size(size, text.starts_with('-'));
    if (!type) {
      error = fmt::format("the object is {} bytes long; give its type with --type", size);
      return std::nullopt;
    }
  }
  const auto value = value_of_text(text, *type, error);
  if (!value)
    return std::nullopt;
  try {
    return value->encode_as(*type);
  } catch (const std::invalid_argument& e) {
    error = e.what();
    return std::nullopt;
  }
}

}  // namespace ds402_master
