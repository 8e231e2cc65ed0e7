// EDS export (CiA 306 v1.3). The layout follows what the common tools write and
// read back (CANopenNode's editor, the python canopen package, Vector CANeds):
// hex for unsigned numbers, decimal for signed ones and reals, "sub" sections
// in hex right after their object.

#include <fmt/format.h>

#include <algorithm>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

#include "canopen/eds.hpp"
#include "canopen/od_communication.hpp"

namespace canopen {

bool EdsDeviceInfo::supports_baud_rate(unsigned kbit_per_s) const noexcept {
  for (std::size_t i = 0; i < kEdsBaudRates.size(); ++i) {
    if (kEdsBaudRates[i] == kbit_per_s)
      return baud_rates[i];
  }
  return false;
}

EdsDeviceInfo device_info_of(const ObjectDictionary& dict) {
  EdsDeviceInfo info;
  const auto u32_default = [&](std::uint16_t index, std::uint8_t sub) -> std::uint32_t {
    const Entry* e = dict.find(index, sub);
    if (e == nullptr || e->type() != DataType::Unsigned32)
      return 0;
    return static_cast<std::uint32_t>(load_le(e->default_bytes().data(), 4));
  };
  info.vendor_number = u32_default(od::k1018_identity, od::k1018_vendor_id);
  info.product_number = u32_default(od::k1018_identity, od::k1018_product_code);
  info.revision_number = u32_default(od::k1018_identity, od::k1018_revision_number);
  if (const Entry* name = dict.find(od::k1008_manufacturer_device_name, 0);
      name != nullptr && name->type() == DataType::VisibleString) {
    info.product_name.assign(name->default_bytes().begin(), name->default_bytes().end());
  }
  for (const auto& [index, object] : dict.objects()) {
    if (index >= od::k1400_rpdo_communication && index <= 0x15FF)
      ++info.nr_of_rxpdo;
    if (index >= od::k1800_tpdo_communication && index <= 0x19FF)
      ++info.nr_of_txpdo;
  }
  return info;
}

namespace {

/// The pre-defined COB-ID base (CiA 301 §7.3.5, table 72) of the communication
/// entries whose default depends on the node-ID; the value is base + node-ID.
std::optional<std::uint32_t> node_id_base(std::uint16_t index, std::uint8_t sub) {
  if (index == od::k1014_cob_id_emcy && sub == 0)
    return 0x080;
  if (index == od::k1200_sdo_server_parameter && sub == od::k1200_cob_id_client_to_server)
    return 0x600;
  if (index == od::k1200_sdo_server_parameter && sub == od::k1200_cob_id_server_to_client)
    return 0x580;
  if (index >= od::k1400_rpdo_communication && index < od::k1400_rpdo_communication + 4 &&
      sub == od::kPdoCobId) {
    return 0x200u + 0x100u * (index - od::k1400_rpdo_communication);
  }
  if (index >= od::k1800_tpdo_communication && index < od::k1800_tpdo_communication + 4 &&
      sub == od::kPdoCobId) {
    return 0x180u + 0x100u * (index - od::k1800_tpdo_communication);
  }
  return std::nullopt;
}

void require_printable(const std::string& text, const std::string& what) {
  for (const char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7F) {
      throw std::invalid_argument(fmt::format(
          "EDS export: {} contains the control character 0x{:02X}, which an EDS line cannot hold; "
          "remove line breaks and control characters from it",
          what, u));
    }
  }
}

std::string hex_octets(std::span<const std::uint8_t> bytes) {
  std::string out;
  out.reserve(2 * bytes.size());
  for (const std::uint8_t b : bytes)
    out += fmt::format("{:02X}", b);
  return out;
}

/// A value of type `t` as an EDS writes it.
std::string format_value(DataType t, std::span<const std::uint8_t> bytes, const Entry& entry) {
  const std::size_t n = data_type_size(t);
  switch (t) {
    case DataType::VisibleString: {
      std::string text(bytes.begin(), bytes.end());
      require_printable(text, fmt::format("the default of {}", entry.describe()));
      return text;
    }
    case DataType::OctetString:
    case DataType::UnicodeString:
    case DataType::Domain:
      return hex_octets(bytes);
    case DataType::Real32:
      return fmt::format("{}", decode<float>(bytes.data()));
    case DataType::Real64:
      return fmt::format("{}", decode<double>(bytes.data()));
    case DataType::Boolean:
      return bytes[0] != 0 ? "1" : "0";
    default:
      break;
  }
  if (is_signed_integer(t))
    return fmt::format("{}", load_le_signed(bytes.data(), n));
  return fmt::format("0x{:X}", load_le(bytes.data(), n));
}

class Writer {
 public:
  Writer(const ObjectDictionary& dict, const EdsWriteOptions& options)
      : dict_(dict), options_(options) {}

  std::string run() {
    file_info();
    device_info();
    dummy_usage();
    comments();
    std::vector<std::uint16_t> mandatory, optional, manufacturer;
    for (const auto& [index, object] : dict_.objects()) {
      if (index == od::k1000_device_type || index == od::k1001_error_register ||
          index == od::k1018_identity) {
        mandatory.push_back(index);
      } else if (index >= 0x2000 && index <= 0x5FFF) {
        manufacturer.push_back(index);
      } else {
        optional.push_back(index);
      }
    }
    object_list("MandatoryObjects", mandatory);
    object_list("OptionalObjects", optional);
    object_list("ManufacturerObjects", manufacturer);
    return std::move(out_);
  }

 private:
  void section(std::string_view name) {
    if (!out_.empty())
      out_ += '\n';
    out_ += fmt::format("[{}]\n", name);
  }
  void key(std::string_view k, std::string_view v) { out_ += fmt::format("{}={}\n", k, v); }
  void key(std::string_view k, std::uint64_t v) { out_ += fmt::format("{}={}\n", k, v); }
  void text_key(std::string_view k, const std::string& v, bool skip_empty = true) {
    if (skip_empty && v.empty())
      return;
    require_printable(v, fmt::format("{}=", k));
    key(k, v);
  }

  void file_info() {
    const EdsFileInfo& f = options_.file_info;
    section("FileInfo");
    text_key("FileName", f.file_name);
    key("FileVersion", f.file_version);
    key("FileRevision", f.file_revision);
    text_key("EDSVersion", f.eds_version.empty() ? std::string("4.0") : f.eds_version);
    text_key("Description", f.description);
    text_key("CreationTime", f.creation_time);
    text_key("CreationDate", f.creation_date);
    text_key("CreatedBy", f.created_by);
    text_key("ModificationTime", f.modification_time);
    text_key("ModificationDate", f.modification_date);
    text_key("ModifiedBy", f.modified_by);
  }

  void device_info() {
    EdsDeviceInfo d = device_info_of(dict_);
    d.vendor_name = options_.vendor_name;
    d.order_code = options_.order_code;
    d.baud_rates = options_.baud_rates;
    d.lss_supported = options_.lss_supported;
    section("DeviceInfo");
    text_key("VendorName", d.vendor_name, false);
    key("VendorNumber", fmt::format("0x{:X}", d.vendor_number));
    require_printable(d.product_name, "the product name (0x1008)");
    key("ProductName", d.product_name);
    key("ProductNumber", fmt::format("0x{:X}", d.product_number));
    key("RevisionNumber", fmt::format("0x{:X}", d.revision_number));
    text_key("OrderCode", d.order_code, false);
    for (std::size_t i = 0; i < kEdsBaudRates.size(); ++i) {
      key(fmt::format("BaudRate_{}", kEdsBaudRates[i]), d.baud_rates[i] ? 1u : 0u);
    }
    key("SimpleBootUpMaster", d.simple_boot_up_master ? 1u : 0u);
    key("SimpleBootUpSlave", d.simple_boot_up_slave ? 1u : 0u);
    key("Granularity", d.granularity);
    key("DynamicChannelsSupported", d.dynamic_channels_supported ? 1u : 0u);
    key("GroupMessaging", d.group_messaging ? 1u : 0u);
    key("NrOfRXPDO", d.nr_of_rxpdo);
    key("NrOfTXPDO", d.nr_of_txpdo);
    key("LSS_Supported", d.lss_supported ? 1u : 0u);
  }

  void dummy_usage() {
    // The dictionary accepts the static data types 0x0001..0x0007 as dummy
    // entries in any RPDO mapping (CiA 301 §7.5.2.36).
    bool has_rpdo = false;
    for (const auto& [index, object] : dict_.objects()) {
      has_rpdo = has_rpdo || (index >= od::k1600_rpdo_mapping && index <= 0x17FF);
    }
    section("DummyUsage");
    for (unsigned i = 1; i <= 7; ++i)
      key(fmt::format("Dummy{:04X}", i), has_rpdo ? 1u : 0u);
  }

  void comments() {
    section("Comments");
    key("Lines", options_.comments.size());
    for (std::size_t i = 0; i < options_.comments.size(); ++i) {
      text_key(fmt::format("Line{}", i + 1), options_.comments[i], false);
    }
  }

  void object_list(std::string_view name, const std::vector<std::uint16_t>& indices) {
    section(name);
    key("SupportedObjects", indices.size());
    for (std::size_t i = 0; i < indices.size(); ++i)
      key(fmt::format("{}", i + 1), fmt::format("0x{:04X}", indices[i]));
    for (const std::uint16_t index : indices)
      object(*dict_.object(index));
  }

  void object(const ObjectInfo& info) {
    require_printable(info.name, fmt::format("the name of object 0x{:04X}", info.index));
    if (info.code == ObjectCode::Var) {
      section(fmt::format("{:04X}", info.index));
      entry(dict_.at(info.index, 0));
      return;
    }
    std::vector<const Entry*> entries;
    for (unsigned s = 0; s <= 0xFF; ++s) {
      if (const Entry* e = dict_.find(info.index, static_cast<std::uint8_t>(s)))
        entries.push_back(e);
    }
    section(fmt::format("{:04X}", info.index));
    key("ParameterName", info.name);
    key("ObjectType", fmt::format("0x{:X}", static_cast<unsigned>(info.code)));
    key("SubNumber", entries.size());
    for (const Entry* e : entries) {
      section(fmt::format("{:04X}sub{:X}", info.index, e->sub_index()));
      entry(*e);
    }
  }

  void entry(const Entry& e) {
    require_printable(e.name(), fmt::format("the name of {}", e.describe()));
    key("ParameterName", e.name());
    key("ObjectType", "0x7");
    key("DataType", fmt::format("0x{:04X}", static_cast<unsigned>(e.type())));
    key("AccessType", access_name(e.access()));
    const auto def = default_of(e);
    if (!(e.type() == DataType::Domain && def.empty()))
      key("DefaultValue", default_value(e));
    if (e.has_low_limit())
      key("LowLimit", format_value(e.type(), e.low_limit(), e));
    if (e.has_high_limit())
      key("HighLimit", format_value(e.type(), e.high_limit(), e));
    key("PDOMapping", e.pdo_mappable() ? "1" : "0");
    if (e.storable())
      key("StorageLocation", "PERSIST");
  }

  // The bytes DefaultValue shows (EdsWriteOptions::defaults).
  std::span<const std::uint8_t> default_of(const Entry& e) const {
    if (options_.defaults == EdsWriteOptions::Defaults::PowerOn && e.storable())
      return e.bytes();
    return e.default_bytes();
  }

  std::string default_value(const Entry& e) {
    const auto def = default_of(e);
    if (options_.node_id != 0 && e.type() == DataType::Unsigned32) {
      if (const auto base = node_id_base(e.index(), e.sub_index())) {
        const auto v = static_cast<std::uint32_t>(load_le(def.data(), 4));
        if ((v & 0x7FF) == *base + options_.node_id)
          return fmt::format("$NODEID+0x{:X}", v - options_.node_id);
      }
    }
    return format_value(e.type(), def, e);
  }

  const ObjectDictionary& dict_;
  const EdsWriteOptions& options_;
  std::string out_;
};

}  // namespace

std::string write_eds(const ObjectDictionary& dict, const EdsWriteOptions& options) {
  return Writer(dict, options).run();
}

}  // namespace canopen
