// EDS import (CiA 306 v1.3). Two passes: the text becomes sections of keys,
// each remembering its line, so every later error can say where; then the
// sections become object descriptions, each value checked against its type.

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <limits>
#include <map>
#include <set>

#include "canopen/eds.hpp"
#include "canopen/frame.hpp"

namespace canopen {

EdsError::EdsError(const std::string& source, std::size_t line, const std::string& message)
    : std::runtime_error(line != 0 ? fmt::format("{}:{}: {}", source, line, message)
                                   : fmt::format("{}: {}", source, message)),
      line_(line) {}

namespace {

// ---- Pass 1: sections and keys ------------------------------------------------

struct KeyValue {
  std::string key;  ///< as written
  std::string value;
  std::size_t line;
};

struct Section {
  std::string name;  ///< as written
  std::size_t line;
  std::map<std::string, KeyValue> keys;  ///< by lower-case key
};

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view trim(std::string_view s) {
  const auto space = [](char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
  };
  while (!s.empty() && space(s.front()))
    s.remove_prefix(1);
  while (!s.empty() && space(s.back()))
    s.remove_suffix(1);
  return s;
}

/// A printable excerpt of a line for messages (no control characters, bounded).
std::string excerpt(std::string_view s) {
  std::string out;
  for (const char c : s.substr(0, 60)) {
    const auto u = static_cast<unsigned char>(c);
    out += (u < 0x20 || u == 0x7F) ? '?' : c;
  }
  if (s.size() > 60)
    out += "...";
  return out;
}

class Sections {
 public:
  Sections(std::string_view text, const std::string& source) : source_(source) {
    std::size_t line_no = 0;
    Section* current = nullptr;
    while (!text.empty()) {
      ++line_no;
      const std::size_t nl = text.find('\n');
      std::string_view raw = text.substr(0, nl);
      text = nl == std::string_view::npos ? std::string_view{} : text.substr(nl + 1);
      if (line_no == 1 && raw.starts_with("\xEF\xBB\xBF"))
        raw.remove_prefix(3);  // UTF-8 BOM
      const std::string_view line = trim(raw);
      if (line.empty() || line.front() == ';')
        continue;
      if (line.front() == '[') {
        const std::size_t close = line.find(']');
        if (close == std::string_view::npos) {
          throw EdsError(source_, line_no,
                         fmt::format("section header \"{}\" has no closing ']'", excerpt(line)));
        }
        const std::string_view rest = trim(line.substr(close + 1));
        if (!rest.empty() && rest.front() != ';') {
          throw EdsError(source_, line_no,
                         fmt::format("text \"{}\" after the section header", excerpt(rest)));
        }
        const std::string_view name = trim(line.substr(1, close - 1));
        if (name.empty())
          throw EdsError(source_, line_no, "empty section name \"[]\"");
        const std::string id = lower(name);
        if (const auto it = by_name_.find(id); it != by_name_.end()) {
          throw EdsError(
              source_, line_no,
              fmt::format("section [{}] appears a second time (first at line {}); each section is "
                          "written once",
                          excerpt(name), it->second.line));
        }
        current = &by_name_.emplace(id, Section{std::string(name), line_no, {}}).first->second;
        order_.push_back(current);
        continue;
      }
      const std::size_t eq = line.find('=');
      if (eq == std::string_view::npos) {
        throw EdsError(
            source_, line_no,
            fmt::format("expected \"Key=Value\", a [Section] or a ';' comment, not \"{}\"",
                        excerpt(line)));
      }
      const std::string_view key = trim(line.substr(0, eq));
      if (key.empty())
        throw EdsError(source_, line_no, fmt::format("no key before '=' in \"{}\"", excerpt(line)));
      if (current == nullptr) {
        throw EdsError(source_, line_no,
                       fmt::format("key \"{}\" before the first [Section]", excerpt(key)));
      }
      const std::string id = lower(key);
      if (const auto it = current->keys.find(id); it != current->keys.end()) {
        throw EdsError(source_, line_no,
                       fmt::format("[{}] {}= is given a second time (first at line {})",
                                   current->name, excerpt(key), it->second.line));
      }
      current->keys.emplace(
          id, KeyValue{std::string(key), std::string(trim(line.substr(eq + 1))), line_no});
    }
  }

  const Section* find(std::string_view name) const {
    const auto it = by_name_.find(lower(name));
    return it == by_name_.end() ? nullptr : &it->second;
  }
  const std::vector<const Section*>& in_order() const { return order_; }

 private:
  const std::string& source_;
  std::map<std::string, Section> by_name_;
  std::vector<const Section*> order_;
};

const KeyValue* get(const Section& s, std::string_view key) {
  const auto it = s.keys.find(lower(key));
  return it == s.keys.end() ? nullptr : &it->second;
}

// ---- Numbers ---------------------------------------------------------------------

/// A value that does not parse; the caller adds where.
struct BadValue {
  std::string message;
};

struct Number {
  bool negative = false;
  std::uint64_t magnitude = 0;
  bool hex = false;        ///< a single hex literal (for two's complement of signed types)
  bool uses_node = false;  ///< $NODEID appeared
};

bool is_digit_in(char c, unsigned base) {
  const auto u = static_cast<unsigned char>(c);
  if (base == 16)
    return std::isxdigit(u) != 0;
  if (base == 8)
    return c >= '0' && c <= '7';
  return std::isdigit(u) != 0;
}

/// One literal: 0x1A (hex), 017 (octal, CiA 306 §4.4), 26 (decimal).
std::uint64_t parse_literal(std::string_view s, bool& hex) {
  unsigned base = 10;
  std::string_view digits = s;
  hex = false;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    base = 16;
    digits = s.substr(2);
    hex = true;
  } else if (s.size() > 1 && s[0] == '0') {
    base = 8;
    digits = s.substr(1);
  }
  if (digits.empty() ||
      !std::all_of(digits.begin(), digits.end(), [&](char c) { return is_digit_in(c, base); })) {
    throw BadValue{fmt::format("\"{}\" is not a number (decimal, 0x hex or 0 octal)", excerpt(s))};
  }
  std::uint64_t v = 0;
  const auto [ptr, ec] =
      std::from_chars(digits.data(), digits.data() + digits.size(), v, static_cast<int>(base));
  if (ec != std::errc() || ptr != digits.data() + digits.size()) {
    throw BadValue{fmt::format("\"{}\" does not fit in 64 bits", excerpt(s))};
  }
  return v;
}

/// The value part of a key: up to an inline ';' comment, without spaces.
std::string numeric_text(std::string_view value) {
  std::string out;
  for (const char c : value.substr(0, value.find(';'))) {
    if (c != ' ' && c != '\t')
      out += c;
  }
  return out;
}

/// A number, or a sum / difference of numbers and $NODEID (CiA 306 §4.6.3.2).
Number parse_number(std::string_view value, std::uint8_t node_id) {
  const std::string text = numeric_text(value);
  if (text.empty())
    throw BadValue{"no value"};
  std::vector<std::pair<bool, std::string_view>> terms;  // (negative, term)
  std::string_view rest = text;
  bool negative = false;
  if (rest.front() == '+' || rest.front() == '-') {
    negative = rest.front() == '-';
    rest.remove_prefix(1);
  }
  while (true) {
    const std::size_t op = rest.find_first_of("+-");
    terms.emplace_back(negative, rest.substr(0, op));
    if (terms.back().second.empty())
      throw BadValue{fmt::format("\"{}\": a term is missing", excerpt(text))};
    if (op == std::string_view::npos)
      break;
    negative = rest[op] == '-';
    rest = rest.substr(op + 1);
  }
  Number result;
  const auto term_value = [&](std::string_view term, bool& hex) -> std::uint64_t {
    if (lower(term) == "$nodeid") {
      if (node_id == 0) {
        throw BadValue{
            "$NODEID needs the node-ID: pass it to parse_eds() or add [DeviceComissioning] "
            "NodeID="};
      }
      result.uses_node = true;
      hex = false;
      return node_id;
    }
    return parse_literal(term, hex);
  };
  if (terms.size() == 1) {
    result.negative = terms[0].first;
    result.magnitude = term_value(terms[0].second, result.hex);
    if (result.magnitude == 0)
      result.negative = false;
    return result;
  }
  std::int64_t sum = 0;
  for (const auto& [neg, term] : terms) {
    bool hex = false;
    const std::uint64_t m = term_value(term, hex);
    if (m > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
      throw BadValue{fmt::format("\"{}\": a term of a sum is too large", excerpt(text))};
    }
    const auto v = static_cast<std::int64_t>(m);
    if (neg ? __builtin_sub_overflow(sum, v, &sum) : __builtin_add_overflow(sum, v, &sum)) {
      throw BadValue{fmt::format("\"{}\" overflows 64 bits", excerpt(text))};
    }
  }
  result.negative = sum < 0;
  result.magnitude =
      sum < 0 ? static_cast<std::uint64_t>(-(sum + 1)) + 1 : static_cast<std::uint64_t>(sum);
  return result;
}

std::vector<std::uint8_t> parse_octets(std::string_view value) {
  std::vector<std::uint8_t> out;
  int high = -1;
  for (const char c : value) {
    if (c == ' ' || c == '\t')
      continue;
    const auto u = static_cast<unsigned char>(c);
    if (std::isxdigit(u) == 0) {
      throw BadValue{fmt::format("\"{}\" is not hex octets (e.g. 0A1B2C)", excerpt(value))};
    }
    const int nibble = std::isdigit(u) != 0 ? c - '0' : std::tolower(u) - 'a' + 10;
    if (high < 0) {
      high = nibble;
    } else {
      out.push_back(static_cast<std::uint8_t>(high << 4 | nibble));
      high = -1;
    }
  }
  if (high >= 0)
    throw BadValue{fmt::format("\"{}\" has an odd number of hex digits", excerpt(value))};
  return out;
}

/// A value of type `t` as a Value, checked by encoding it.
Value parse_value(DataType t, std::string_view text, std::uint8_t node_id) {
  Value v;
  switch (t) {
    case DataType::VisibleString:
      return Value(std::string(text));
    case DataType::OctetString:
    case DataType::UnicodeString:
    case DataType::Domain:
      return Value(parse_octets(text));
    case DataType::Real32:
    case DataType::Real64: {
      const std::string s = numeric_text(text);
      const std::string_view body =
          s.starts_with('-') || s.starts_with('+') ? std::string_view(s).substr(1) : s;
      if (body.starts_with("0x") || body.starts_with("0X")) {
        // A hex value of a REAL is its IEEE 754 bit pattern.
        bool hex = false;
        const std::uint64_t bits = parse_literal(body, hex);
        if (s.front() == '-')
          throw BadValue{"a negative bit pattern"};
        if (t == DataType::Real32) {
          if (bits > 0xFFFF'FFFFu)
            throw BadValue{fmt::format("\"{}\" is longer than 32 bits", excerpt(s))};
          return Value(static_cast<double>(std::bit_cast<float>(static_cast<std::uint32_t>(bits))));
        }
        return Value(std::bit_cast<double>(bits));
      }
      double d = 0;
      const std::string_view parse =
          s.starts_with('+') ? std::string_view(s).substr(1) : std::string_view(s);
      const auto [ptr, ec] = std::from_chars(parse.data(), parse.data() + parse.size(), d);
      if (parse.empty() || ec != std::errc() || ptr != parse.data() + parse.size()) {
        throw BadValue{fmt::format("\"{}\" is not a real number", excerpt(s))};
      }
      return Value(d);
    }
    default:
      break;
  }
  if (t == DataType::Boolean) {
    const std::string s = lower(numeric_text(text));
    if (s == "true")
      return Value(true);
    if (s == "false")
      return Value(false);
  }
  const Number n = parse_number(text, node_id);
  if (n.negative) {
    if (n.magnitude > std::uint64_t{1} << 63)
      throw BadValue{fmt::format("\"{}\" is below -2^63", excerpt(text))};
    v = Value(n.magnitude == std::uint64_t{1} << 63 ? std::numeric_limits<std::int64_t>::min()
                                                    : -static_cast<std::int64_t>(n.magnitude));
  } else if (is_signed_integer(t) && n.hex) {
    // 0xFFFF for an INTEGER16 is its two's complement, -1 (as tools write it).
    const auto bits = static_cast<unsigned>(8 * data_type_size(t));
    const std::uint64_t max_unsigned =
        bits == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1;
    if (n.magnitude <= max_unsigned) {
      std::array<std::uint8_t, 8> b{};
      store_le(n.magnitude, b.data(), 8);
      v = Value(load_le_signed(b.data(), bits / 8));
    } else {
      v = Value(n.magnitude);
    }
  } else {
    v = Value(n.magnitude);
  }
  return v;
}

// ---- Pass 2: objects ---------------------------------------------------------------

/// "1018" -> 0x1018, "1018sub2" -> (0x1018, 2); anything else: nullopt.
struct SectionId {
  std::uint16_t index;
  std::optional<unsigned> sub;
  bool name_section = false;   ///< [XXXXName] of a CompactSubObj array
  bool value_section = false;  ///< [XXXXValue]
};

std::optional<SectionId> section_id(std::string_view name) {
  if (name.size() < 4)
    return std::nullopt;
  for (std::size_t i = 0; i < 4; ++i) {
    if (std::isxdigit(static_cast<unsigned char>(name[i])) == 0)
      return std::nullopt;
  }
  SectionId id{};
  id.index = static_cast<std::uint16_t>(std::stoul(std::string(name.substr(0, 4)), nullptr, 16));
  const std::string rest = lower(name.substr(4));
  if (rest.empty())
    return id;
  if (rest == "name") {
    id.name_section = true;
    return id;
  }
  if (rest == "value") {
    id.value_section = true;
    return id;
  }
  if (!rest.starts_with("sub"))
    return std::nullopt;
  // A malformed sub-index ("sub", "subXY", "sub100") becomes one out of range, which is reported.
  const std::string digits = rest.substr(3);
  const bool hex = !digits.empty() && digits.size() <= 2 &&
                   std::all_of(digits.begin(), digits.end(), [](char c) {
                     return std::isxdigit(static_cast<unsigned char>(c)) != 0;
                   });
  id.sub = hex ? static_cast<unsigned>(std::stoul(digits, nullptr, 16)) : 0x100u;
  return id;
}

class Reader {
 public:
  Reader(std::string_view text, std::optional<std::uint8_t> node_id, std::string source)
      : source_(std::move(source)), sections_(text, source_) {
    eds_.source = source_;
    if (node_id)
      eds_.node_id = *node_id;
  }

  Eds run() {
    commissioning();
    file_info();
    device_info();
    comments();
    objects();
    object_lists();
    return std::move(eds_);
  }

 private:
  [[noreturn]] void fail(std::size_t line, const std::string& message) const {
    throw EdsError(source_, line, message);
  }

  std::uint64_t unsigned_key(const Section& s, const KeyValue& kv, std::uint64_t max) const {
    try {
      const Number n = parse_number(kv.value, eds_.node_id);
      if (n.negative || n.magnitude > max) {
        fail(kv.line,
             fmt::format("[{}] {}={}: must be 0..{}", s.name, kv.key, excerpt(kv.value), max));
      }
      return n.magnitude;
    } catch (const BadValue& e) {
      fail(kv.line, fmt::format("[{}] {}={}: {}", s.name, kv.key, excerpt(kv.value), e.message));
    }
  }
  template <class T>
  void optional_unsigned(const Section& s, std::string_view key, T& out) const {
    if (const KeyValue* kv = get(s, key))
      out = static_cast<T>(unsigned_key(s, *kv, std::numeric_limits<T>::max()));
  }
  void optional_bool(const Section& s, std::string_view key, bool& out) const {
    if (const KeyValue* kv = get(s, key))
      out = unsigned_key(s, *kv, 1) != 0;
  }
  static void optional_text(const Section& s, std::string_view key, std::string& out) {
    if (const KeyValue* kv = get(s, key))
      out = kv->value;
  }
  const KeyValue& required(const Section& s, std::string_view key) const {
    if (const KeyValue* kv = get(s, key))
      return *kv;
    fail(s.line, fmt::format("[{}] has no {}=, which it needs", s.name, key));
  }

  void commissioning() {
    const Section* s = sections_.find("DeviceComissioning");
    if (s == nullptr || eds_.node_id != 0)
      return;
    if (const KeyValue* kv = get(*s, "NodeID")) {
      const auto node = unsigned_key(*s, *kv, 127);
      if (node == 0)
        fail(kv->line, "[DeviceComissioning] NodeID=0: a node-ID is 1..127");
      eds_.node_id = static_cast<std::uint8_t>(node);
    }
  }

  void file_info() {
    const Section* s = sections_.find("FileInfo");
    if (s == nullptr) {
      eds_.warnings.push_back(fmt::format("{}: no [FileInfo] section", source_));
      return;
    }
    EdsFileInfo& f = eds_.file_info;
    optional_text(*s, "FileName", f.file_name);
    optional_unsigned(*s, "FileVersion", f.file_version);
    optional_unsigned(*s, "FileRevision", f.file_revision);
    optional_text(*s, "EDSVersion", f.eds_version);
    optional_text(*s, "Description", f.description);
    optional_text(*s, "CreationTime", f.creation_time);
    optional_text(*s, "CreationDate", f.creation_date);
    optional_text(*s, "CreatedBy", f.created_by);
    optional_text(*s, "ModificationTime", f.modification_time);
    optional_text(*s, "ModificationDate", f.modification_date);
    optional_text(*s, "ModifiedBy", f.modified_by);
  }

  void device_info() {
    const Section* s = sections_.find("DeviceInfo");
    if (s == nullptr) {
      eds_.warnings.push_back(
          fmt::format("{}: no [DeviceInfo] section (CiA 306 makes it mandatory)", source_));
      return;
    }
    EdsDeviceInfo& d = eds_.device_info;
    optional_text(*s, "VendorName", d.vendor_name);
    optional_unsigned(*s, "VendorNumber", d.vendor_number);
    optional_text(*s, "ProductName", d.product_name);
    optional_unsigned(*s, "ProductNumber", d.product_number);
    optional_unsigned(*s, "RevisionNumber", d.revision_number);
    optional_text(*s, "OrderCode", d.order_code);
    for (std::size_t i = 0; i < kEdsBaudRates.size(); ++i) {
      d.baud_rates[i] = false;
      optional_bool(*s, fmt::format("BaudRate_{}", kEdsBaudRates[i]), d.baud_rates[i]);
    }
    optional_bool(*s, "SimpleBootUpMaster", d.simple_boot_up_master);
    optional_bool(*s, "SimpleBootUpSlave", d.simple_boot_up_slave);
    optional_unsigned(*s, "Granularity", d.granularity);
    optional_bool(*s, "DynamicChannelsSupported", d.dynamic_channels_supported);
    optional_bool(*s, "GroupMessaging", d.group_messaging);
    optional_unsigned(*s, "NrOfRXPDO", d.nr_of_rxpdo);
    optional_unsigned(*s, "NrOfTXPDO", d.nr_of_txpdo);
    optional_bool(*s, "LSS_Supported", d.lss_supported);
  }

  void comments() {
    const Section* s = sections_.find("Comments");
    if (s == nullptr)
      return;
    std::size_t lines = 0;
    optional_unsigned(*s, "Lines", lines);
    for (std::size_t i = 1; i <= lines; ++i) {
      const KeyValue* kv = get(*s, fmt::format("Line{}", i));
      if (kv == nullptr)
        fail(s->line, fmt::format("[Comments] says Lines={} but has no Line{}=", lines, i));
      eds_.comments.push_back(kv->value);
    }
  }

  EdsEntry entry(const Section& s, std::uint8_t sub) const {
    EdsEntry e;
    e.sub_index = sub;
    e.line = s.line;
    EntrySpec& spec = e.spec;
    spec.name = required(s, "ParameterName").value;
    const KeyValue& type_kv = required(s, "DataType");
    const auto type = unsigned_key(s, type_kv, 0xFFFF);
    if (!is_static_data_type(static_cast<std::uint16_t>(type))) {
      fail(type_kv.line,
           fmt::format(
               "[{}] DataType={}: not a static data type (0x0001..0x001B, CiA 301 table 44); "
               "complex and defined types are not supported",
               s.name, excerpt(type_kv.value)));
    }
    spec.type = static_cast<DataType>(type);
    const KeyValue& access_kv = required(s, "AccessType");
    const std::string access = lower(numeric_text(access_kv.value));
    if (access == "ro")
      spec.access = Access::ReadOnly;
    else if (access == "wo")
      spec.access = Access::WriteOnly;
    else if (access == "rw" || access == "rww" || access == "rwr")
      spec.access = Access::ReadWrite;
    else if (access == "const")
      spec.access = Access::Const;
    else
      fail(access_kv.line, fmt::format("[{}] AccessType={}: use ro, wo, rw, rww, rwr or const",
                                       s.name, excerpt(access_kv.value)));
    if (const KeyValue* kv = get(s, "PDOMapping"))
      spec.pdo_mappable = unsigned_key(s, *kv, 1) != 0;
    if (const KeyValue* kv = get(s, "StorageLocation")) {
      const std::string where = lower(trim(kv->value));
      spec.storable = !where.empty() && where != "ram";
    }
    const auto value_of = [&](const KeyValue& kv) {
      try {
        Value v = parse_value(spec.type, kv.value, eds_.node_id);
        (void)v.encode_as(spec.type);  // range check, here where the line is known
        return v;
      } catch (const BadValue& err) {
        fail(kv.line,
             fmt::format("[{}] {}={}: {}", s.name, kv.key, excerpt(kv.value), err.message));
      } catch (const std::invalid_argument& err) {
        fail(kv.line, fmt::format("[{}] {}={}: {}", s.name, kv.key, excerpt(kv.value), err.what()));
      }
    };
    // An empty value of a numeric type is no value (tools write "DefaultValue=" for "not given").
    const auto given = [&](const KeyValue* kv) {
      return kv != nullptr && (!kv->value.empty() || is_variable_size(spec.type));
    };
    if (const KeyValue* kv = get(s, "DefaultValue"); given(kv))
      spec.default_value = value_of(*kv);
    const bool numeric = !is_variable_size(spec.type) && spec.type != DataType::Boolean;
    for (const char* key : {"LowLimit", "HighLimit"}) {
      const KeyValue* kv = get(s, key);
      if (kv == nullptr || kv->value.empty())
        continue;
      if (!numeric) {
        fail(kv->line, fmt::format("[{}] {}=: limits apply to numeric types, not to {}", s.name,
                                   kv->key, data_type_name(spec.type)));
      }
      (key[0] == 'L' ? spec.low_limit : spec.high_limit) = value_of(*kv);
    }
    if (const KeyValue* kv = get(s, "ParameterValue"); given(kv)) {
      e.parameter_value = value_of(*kv).encode_as(spec.type);
    }
    return e;
  }

  std::optional<ObjectCode> object_code(const Section& s) {
    const KeyValue* kv = get(s, "ObjectType");
    if (kv == nullptr)
      return ObjectCode::Var;  // CiA 306 §4.6.3.2: missing means VAR
    switch (unsigned_key(s, *kv, 0xFF)) {
      case 0x2:  // DOMAIN: a VAR of type DOMAIN
      case 0x7:
        return ObjectCode::Var;
      case 0x8:
        return ObjectCode::Array;
      case 0x9:
        return ObjectCode::Record;
      case 0x5:
      case 0x6:
        eds_.warnings.push_back(
            fmt::format("{}:{}: [{}] is a data type definition (DEFTYPE/DEFSTRUCT), skipped",
                        source_, s.line, s.name));
        return std::nullopt;
      default:
        fail(kv->line, fmt::format("[{}] ObjectType={}: use 0x7 (VAR), 0x8 (ARRAY) or 0x9 (RECORD)",
                                   s.name, excerpt(kv->value)));
    }
  }

  void objects() {
    std::map<std::uint16_t, EdsObject> objects;
    std::map<std::uint16_t, std::map<unsigned, const Section*>> subs;
    std::map<std::uint16_t, const Section*> names, values;
    for (const Section* s : sections_.in_order()) {
      const auto id = section_id(s->name);
      if (!id)
        continue;  // another section ([Tools], [M1ModuleInfo], ...): not ours
      if (id->name_section) {
        names[id->index] = s;
        continue;
      }
      if (id->value_section) {
        values[id->index] = s;
        continue;
      }
      if (id->sub) {
        if (*id->sub > 0xFE) {
          fail(s->line,
               fmt::format(
                   "[{}]: not a sub-index section; write [XXXXsubN] with N the sub-index in hex, "
                   "0..FE",
                   s->name));
        }
        subs[id->index][*id->sub] = s;
        continue;
      }
      if (id->index == 0)
        fail(s->line, "[0000]: index 0x0000 is not used (CiA 301 table 41)");
      const auto code = object_code(*s);
      if (!code) {
        skipped_.insert(id->index);
        continue;
      }
      if (id->index < 0x1000) {
        skipped_.insert(id->index);
        eds_.warnings.push_back(
            fmt::format("{}:{}: [{}] lies in the data type area 0x0001..0x0FFF, skipped", source_,
                        s->line, s->name));
        continue;
      }
      EdsObject o;
      o.index = id->index;
      o.code = *code;
      o.line = s->line;
      o.name = required(*s, "ParameterName").value;
      if (o.code == ObjectCode::Var)
        o.entries.push_back(entry(*s, 0));
      objects.emplace(o.index, std::move(o));
      sections_by_index_[id->index] = s;
    }
    for (const auto& [index, by_sub] : subs) {
      const auto it = objects.find(index);
      const Section* first = by_sub.begin()->second;
      if (it == objects.end()) {
        if (skipped_.contains(index))
          continue;  // belongs to a skipped data type definition
        fail(first->line,
             fmt::format("[{}] has no parent object section [{:04X}]", first->name, index));
      }
      if (it->second.code == ObjectCode::Var) {
        fail(first->line,
             fmt::format("[{}]: object {:04X} is a VAR, which has no sub-index sections",
                         first->name, index));
      }
    }
    for (auto& [index, o] : objects) {
      if (o.code == ObjectCode::Var)
        continue;
      const Section& s = *sections_by_index_.at(index);
      if (const KeyValue* compact = get(s, "CompactSubObj")) {
        compact_array(o, s, *compact, names.contains(index) ? names.at(index) : nullptr,
                      values.contains(index) ? values.at(index) : nullptr);
        continue;
      }
      if (subs.contains(index)) {
        for (const auto& [sub, sec] : subs.at(index))
          o.entries.push_back(entry(*sec, static_cast<std::uint8_t>(sub)));
      }
      const bool has_element = std::any_of(o.entries.begin(), o.entries.end(),
                                           [](const EdsEntry& e) { return e.sub_index != 0; });
      if (!has_element)
        fail(s.line, fmt::format("[{}] has no sub-index section [{}sub1].. ", s.name, s.name));
      if (const KeyValue* kv = get(s, "SubNumber")) {
        const auto n = unsigned_key(s, *kv, 0xFF);
        if (n != o.entries.size()) {
          eds_.warnings.push_back(
              fmt::format("{}:{}: [{}] SubNumber={} but {} sub-index sections follow", source_,
                          kv->line, s.name, n, o.entries.size()));
        }
      }
      if (o.code == ObjectCode::Array && !contiguous_array(o)) {
        eds_.warnings.push_back(
            fmt::format("{}:{}: [{}] is an ARRAY whose sub-indices are not 0, 1..n of one type; "
                        "imported as a RECORD",
                        source_, s.line, s.name));
        o.code = ObjectCode::Record;
      }
    }
    for (auto& [index, o] : objects)
      eds_.objects.push_back(std::move(o));
  }

  static bool contiguous_array(const EdsObject& o) {
    if (o.entries.size() < 2 || o.entries[0].sub_index != 0)
      return false;
    for (std::size_t i = 1; i < o.entries.size(); ++i) {
      if (o.entries[i].sub_index != i || o.entries[i].spec.type != o.entries[1].spec.type)
        return false;
    }
    return true;
  }

  /// CompactSubObj=n (CiA 306 §4.6.4): sub-indices 1..n all as the object
  /// section describes them, names from [XXXXName], values from [XXXXValue].
  void compact_array(EdsObject& o, const Section& s, const KeyValue& compact, const Section* names,
                     const Section* values) {
    const auto n = unsigned_key(s, compact, 0xFE);
    if (n == 0)
      fail(compact.line,
           fmt::format("[{}] CompactSubObj=0: give the number of sub-indices, 1..254", s.name));
    if (o.code != ObjectCode::Array) {
      fail(compact.line,
           fmt::format("[{}] CompactSubObj is for ARRAY objects (ObjectType=0x8)", s.name));
    }
    EdsEntry sub0;
    sub0.line = s.line;
    sub0.spec = {.name = "Highest sub-index supported",
                 .type = DataType::Unsigned8,
                 .access = Access::ReadOnly,
                 .default_value = n};
    o.entries.push_back(std::move(sub0));
    const EdsEntry element = entry(s, 1);
    for (unsigned k = 1; k <= n; ++k) {
      EdsEntry e = element;
      e.sub_index = static_cast<std::uint8_t>(k);
      e.spec.name = fmt::format("{}{}", o.name, k);
      if (names != nullptr) {
        if (const KeyValue* kv = get(*names, fmt::format("{}", k)))
          e.spec.name = kv->value;
      }
      if (values != nullptr) {
        if (const KeyValue* kv = get(*values, fmt::format("{}", k))) {
          try {
            e.parameter_value =
                parse_value(e.spec.type, kv->value, eds_.node_id).encode_as(e.spec.type);
          } catch (const BadValue& err) {
            fail(kv->line, fmt::format("[{}] {}={}: {}", values->name, kv->key, excerpt(kv->value),
                                       err.message));
          } catch (const std::invalid_argument& err) {
            fail(kv->line, fmt::format("[{}] {}={}: {}", values->name, kv->key, excerpt(kv->value),
                                       err.what()));
          }
        }
      }
      o.entries.push_back(std::move(e));
    }
  }

  void object_lists() {
    std::map<std::uint16_t, std::size_t> listed;
    for (const char* list : {"MandatoryObjects", "OptionalObjects", "ManufacturerObjects"}) {
      const Section* s = sections_.find(list);
      if (s == nullptr)
        continue;
      const KeyValue& count_kv = required(*s, "SupportedObjects");
      const auto count = unsigned_key(*s, count_kv, 0xFFFF);
      for (std::uint64_t i = 1; i <= count; ++i) {
        const KeyValue* kv = get(*s, fmt::format("{}", i));
        if (kv == nullptr) {
          fail(count_kv.line,
               fmt::format("[{}] SupportedObjects={} but there is no {}=", list, count, i));
        }
        const auto index = static_cast<std::uint16_t>(unsigned_key(*s, *kv, 0xFFFF));
        if (!sections_by_index_.contains(index) && !skipped_.contains(index)) {
          fail(kv->line,
               fmt::format("[{}] {}=0x{:04X} lists an object that has no [{:04X}] section", list, i,
                           index, index));
        }
        listed.emplace(index, kv->line);
      }
    }
    for (const auto& [index, section] : sections_by_index_) {
      if (!listed.contains(index)) {
        eds_.warnings.push_back(
            fmt::format("{}:{}: [{}] is in no object list ([MandatoryObjects], "
                        "[OptionalObjects], [ManufacturerObjects]); imported anyway",
                        source_, section->line, section->name));
      }
    }
  }

  std::string source_;
  Sections sections_;
  Eds eds_;
  std::map<std::uint16_t, const Section*> sections_by_index_;
  std::set<std::uint16_t> skipped_;  ///< data type definitions and the data type area
};

}  // namespace

Eds parse_eds(std::string_view text, std::optional<std::uint8_t> node_id, std::string source) {
  if (node_id && !is_valid_node_id(*node_id)) {
    throw EdsError(source, 0, fmt::format("node-ID {} is not 1..127", *node_id));
  }
  return Reader(text, node_id, std::move(source)).run();
}

void build_dictionary(const Eds& eds, ObjectDictionary& dict) {
  for (const EdsObject& o : eds.objects) {
    try {
      switch (o.code) {
        case ObjectCode::Var:
          dict.add_var(o.index, o.entries.at(0).spec);
          break;
        case ObjectCode::Array: {
          std::vector<EntrySpec> elements;
          for (std::size_t i = 1; i < o.entries.size(); ++i)
            elements.push_back(o.entries[i].spec);
          dict.add_array(o.index, o.name, std::move(elements), o.entries.at(0).spec);
          break;
        }
        case ObjectCode::Record: {
          std::vector<std::pair<std::uint8_t, EntrySpec>> subs;
          for (const EdsEntry& e : o.entries)
            subs.emplace_back(e.sub_index, e.spec);
          dict.add_record(o.index, o.name, std::move(subs));
          break;
        }
      }
    } catch (const std::invalid_argument& e) {
      throw EdsError(eds.source, o.line, e.what());
    }
    for (const EdsEntry& e : o.entries) {
      if (!e.parameter_value)
        continue;
      Entry& entry = dict.at(o.index, e.sub_index);
      if (const SdoAbort a = dict.write(entry, *e.parameter_value, Via::Local, RunHooks::No);
          a != SdoAbort::None) {
        throw EdsError(
            eds.source, e.line,
            fmt::format("{}: ParameterValue= is refused: {}", entry.describe(), meaning(a)));
      }
    }
  }
}

}  // namespace canopen
