// CiA 306 electronic data sheets: the export's layout, $NODEID, the export ->
// import round trip of a sample node's dictionary, the reader's syntax, and
// malformed files that must give a clear error with a line number.

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "canopen/eds.hpp"
#include "canopen/od.hpp"
#include "canopen/od_communication.hpp"

using namespace canopen;

namespace {

constexpr std::uint8_t kNode = 3;

/// A slave's dictionary: the communication objects and, in the manufacturer and
/// profile areas, one object of each kind and of every type family.
void sample_node(ObjectDictionary& od, std::uint8_t node = kNode) {
  od::CommunicationConfig c;
  c.node_id = node;
  c.device_type = 0x0002'0192;
  c.device_name = "ds402 emulator";
  c.hardware_version = "rev B";
  c.software_version = "1.2.3";
  c.identity = {0x0000'0360, 0x0000'0402, 0x0001'0002, 12345};
  c.valid_tpdos = 0x07;  // TPDO4 starts invalid: its COB-ID has bit 31 set
  c.valid_rpdos = 0x01;
  c.store_parameters = [](std::uint8_t) { return SdoAbort::None; };
  od::add_communication_objects(od, c);

  od.add_var(0x2000, {.name = "Speed limit",
                      .type = DataType::Unsigned16,
                      .default_value = 1500,
                      .low_limit = 10,
                      .high_limit = 3000,
                      .pdo_mappable = true,
                      .storable = true});
  od.add_var(0x2001, {.name = "Axis label",
                      .type = DataType::VisibleString,
                      .default_value = "axis A; left = 1",
                      .storable = true});
  od.add_var(0x2002, {.name = "Calibration table",
                      .type = DataType::OctetString,
                      .default_value = std::vector<std::uint8_t>{0x00, 0x7F, 0x80, 0xFF}});
  od.add_var(0x2003,
             {.name = "Firmware image", .type = DataType::Domain, .access = Access::WriteOnly});
  od.add_var(0x2004, {.name = "Log buffer",
                      .type = DataType::Domain,
                      .access = Access::ReadOnly,
                      .default_value = std::vector<std::uint8_t>{1, 2, 3}});
  od.add_var(0x2005, {.name = "Empty string", .type = DataType::VisibleString});
  od.add_array(0x2010, "Offsets", 3,
               {.name = "Offset",
                .type = DataType::Integer32,
                .default_value = -250,
                .low_limit = -100000,
                .high_limit = 100000,
                .pdo_mappable = true,
                .storable = true});
  od.add_record(
      0x2020, "Mixed",
      {{1, {.name = "Flag", .type = DataType::Boolean, .default_value = true}},
       {2,
        {.name = "Gain",
         .type = DataType::Real32,
         .default_value = 0.1f,
         .low_limit = -1.5f,
         .high_limit = 2.75f}},
       {3, {.name = "Precise", .type = DataType::Real64, .default_value = 1.0 / 3.0}},
       {4,
        {.name = "Smallest",
         .type = DataType::Integer64,
         .default_value = std::numeric_limits<std::int64_t>::min()}},
       {5,
        {.name = "Largest",
         .type = DataType::Unsigned64,
         .default_value = std::numeric_limits<std::uint64_t>::max()}},
       {6,
        {.name = "Odd width",
         .type = DataType::Integer24,
         .default_value = -8388608,
         .high_limit = 8388607}},
       {7,
        {.name = "Wide counter",
         .type = DataType::Unsigned48,
         .default_value = 0xABCD'0000'1234ULL}},
       {9,
        {.name = "After a gap",
         .type = DataType::Integer8,
         .access = Access::WriteOnly,
         .default_value = -1}},
       {10, {.name = "Stamp", .type = DataType::TimeOfDay, .default_value = 0x0000'1234'5678ULL}},
       {11,
        {.name = "Unicode",
         .type = DataType::UnicodeString,
         .default_value = std::vector<std::uint8_t>{'h', 0, 'i', 0}}}});
  od.add_var(0x6040, {.name = "Controlword", .type = DataType::Unsigned16, .pdo_mappable = true});
  od.add_var(0x6041, {.name = "Statusword",
                      .type = DataType::Unsigned16,
                      .access = Access::ReadOnly,
                      .pdo_mappable = true});
  od.add_var(0x6060, {.name = "Modes of operation",
                      .type = DataType::Integer8,
                      .default_value = -1,
                      .pdo_mappable = true,
                      .storable = true});
  od.add_var(0x607A, {.name = "Target position",
                      .type = DataType::Integer32,
                      .low_limit = -2000000,
                      .pdo_mappable = true});
  od.add_var(0x6502, {.name = "Supported drive modes",
                      .type = DataType::Unsigned32,
                      .access = Access::Const,
                      .default_value = 0x0000'03ED});
}

EdsWriteOptions options(std::uint8_t node = kNode) {
  EdsWriteOptions o;
  o.node_id = node;
  o.file_info.file_name = "ds402-emulator.eds";
  o.file_info.description = "DS402 drive emulator";
  o.file_info.creation_date = "12-14-2026";
  o.file_info.creation_time = "09:00PM";
  o.file_info.created_by = "test";
  o.vendor_name = "ds402 project";
  o.order_code = "EMU-402";
  o.baud_rates = {false, false, false, true, true, true, false, true};
  o.comments = {"Emulated servo drive.", "Second line."};
  return o;
}

std::string hex(std::span<const std::uint8_t> b) {
  std::string s;
  for (const auto x : b)
    s += fmt::format("{:02X}", x);
  return s;
}

/// Every property of every entry, one line each, for comparing dictionaries.
std::vector<std::string> describe_all(const ObjectDictionary& od) {
  std::vector<std::string> out;
  for (const auto& [index, o] : od.objects()) {
    out.push_back(
        fmt::format("object {:04X} code {} \"{}\"", index, static_cast<int>(o.code), o.name));
  }
  od.for_each_entry([&](const Entry& e) {
    out.push_back(fmt::format(
        "{:04X}:{:02X} \"{}\" type {:04X} {} default {} low {} high {} pdo {} store {} value {}",
        e.index(), e.sub_index(), e.name(), static_cast<unsigned>(e.type()),
        access_name(e.access()), hex(e.default_bytes()),
        e.has_low_limit() ? hex(e.low_limit()) : "-",
        e.has_high_limit() ? hex(e.high_limit()) : "-", e.pdo_mappable(), e.storable(),
        hex(e.bytes())));
  });
  return out;
}

/// The text of one section ("[1800sub1]" up to the next section).
std::string section_text(const std::string& eds, const std::string& name) {
  const std::size_t at = eds.find("[" + name + "]\n");
  if (at == std::string::npos)
    return {};
  const std::size_t end = eds.find("\n[", at + 1);
  return eds.substr(at, end == std::string::npos ? std::string::npos : end - at);
}

std::uint32_t u32(const ObjectDictionary& od, std::uint16_t index, std::uint8_t sub) {
  return od.get<std::uint32_t>(index, sub);
}

/// The 1-based line of the first occurrence of `marker`.
std::size_t line_of(const std::string& text, const std::string& marker) {
  const std::size_t at = text.find(marker);
  return static_cast<std::size_t>(
             std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n')) +
         1;
}

/// A minimal valid EDS around `objects` (sections of one or more objects).
std::string minimal_eds(const std::string& list, const std::string& objects) {
  return "[FileInfo]\nFileName=x.eds\nEDSVersion=4.0\n\n[DeviceInfo]\nVendorName=v\nBaudRate_250="
         "1\n"
         "\n[OptionalObjects]\n" +
         list + "\n" + objects;
}

}  // namespace

TEST_CASE("CiA 306: the export has the v1.3 sections and device information", "[eds]") {
  ObjectDictionary od;
  sample_node(od);
  const std::string eds = write_eds(od, options());
  INFO(eds.substr(0, 1500));

  const std::string file_info = section_text(eds, "FileInfo");
  CHECK(file_info.find("FileName=ds402-emulator.eds\n") != std::string::npos);
  CHECK(file_info.find("EDSVersion=4.0\n") != std::string::npos);
  CHECK(file_info.find("CreationDate=12-14-2026\n") != std::string::npos);
  CHECK(file_info.find("ModificationDate") == std::string::npos);  // empty ones are left out

  const std::string device = section_text(eds, "DeviceInfo");
  for (const char* line :
       {"VendorName=ds402 project\n", "VendorNumber=0x360\n", "ProductName=ds402 emulator\n",
        "ProductNumber=0x402\n", "RevisionNumber=0x10002\n", "OrderCode=EMU-402\n",
        "BaudRate_10=0\n", "BaudRate_125=1\n", "BaudRate_500=1\n", "BaudRate_800=0\n",
        "BaudRate_1000=1\n", "SimpleBootUpMaster=0\n", "SimpleBootUpSlave=1\n", "Granularity=8\n",
        "NrOfRXPDO=4\n", "NrOfTXPDO=4\n", "LSS_Supported=0\n"}) {
    INFO(line);
    CHECK(device.find(line) != std::string::npos);
  }
  CHECK(section_text(eds, "DummyUsage").find("Dummy0001=1\n") != std::string::npos);
  CHECK(section_text(eds, "DummyUsage").find("Dummy0007=1\n") != std::string::npos);
  const std::string comments = section_text(eds, "Comments");
  CHECK(comments.find("Lines=2\nLine1=Emulated servo drive.\nLine2=Second line.\n") !=
        std::string::npos);

  const std::string mandatory = section_text(eds, "MandatoryObjects");
  CHECK(mandatory == "[MandatoryObjects]\nSupportedObjects=3\n1=0x1000\n2=0x1001\n3=0x1018\n");
  const std::string manufacturer = section_text(eds, "ManufacturerObjects");
  CHECK(manufacturer.find("SupportedObjects=8\n1=0x2000\n") != std::string::npos);
  const std::string optional = section_text(eds, "OptionalObjects");
  CHECK(optional.find("1=0x1003\n") != std::string::npos);
  CHECK(optional.find("=0x6502\n") != std::string::npos);
  CHECK(optional.find("=0x1018\n") == std::string::npos);

  // Lists come before their objects; sub-sections follow their parent in order.
  CHECK(eds.find("[MandatoryObjects]") < eds.find("[1000]"));
  CHECK(eds.find("[1000]") < eds.find("[OptionalObjects]"));
  CHECK(eds.find("[1018]") < eds.find("[1018sub0]"));
  CHECK(eds.find("[1018sub0]") < eds.find("[1018sub4]"));
  CHECK(eds.find("[1018sub4]") < eds.find("[OptionalObjects]"));
  CHECK(eds.find("[1A00sub8]") < eds.find("[1A01]"));
}

TEST_CASE("CiA 306: VAR, ARRAY and RECORD sections carry their keys", "[eds]") {
  ObjectDictionary od;
  sample_node(od);
  const std::string eds = write_eds(od, options());

  CHECK(section_text(eds, "2000") ==
        "[2000]\nParameterName=Speed "
        "limit\nObjectType=0x7\nDataType=0x0006\nAccessType=rw\nDefaultValue=0x5DC\n"
        "LowLimit=0xA\nHighLimit=0xBB8\nPDOMapping=1\nStorageLocation=PERSIST\n");
  CHECK(section_text(eds, "6041") ==
        "[6041]\nParameterName=Statusword\nObjectType=0x7\nDataType=0x0006\nAccessType="
        "ro\nDefaultValue=0x0\n"
        "PDOMapping=1\n");
  CHECK(section_text(eds, "2010") ==
        "[2010]\nParameterName=Offsets\nObjectType=0x8\nSubNumber=4\n");
  CHECK(section_text(eds, "2010sub2")
            .find("DefaultValue=-250\nLowLimit=-100000\nHighLimit=100000\n") != std::string::npos);
  CHECK(section_text(eds, "2020") == "[2020]\nParameterName=Mixed\nObjectType=0x9\nSubNumber=11\n");
  CHECK(section_text(eds, "2020sub0").find("AccessType=const\nDefaultValue=0xB\n") !=
        std::string::npos);
  CHECK(section_text(eds, "2020sub4").find("DefaultValue=-9223372036854775808\n") !=
        std::string::npos);
  CHECK(section_text(eds, "2020sub5").find("DefaultValue=0xFFFFFFFFFFFFFFFF\n") !=
        std::string::npos);
  CHECK(section_text(eds, "2020sub9").find("AccessType=wo\n") != std::string::npos);
  CHECK(section_text(eds, "2020sub2").find("DefaultValue=0.1\nLowLimit=-1.5\nHighLimit=2.75\n") !=
        std::string::npos);
  CHECK(section_text(eds, "6502").find("AccessType=const\n") != std::string::npos);
  CHECK(section_text(eds, "2001").find("DefaultValue=axis A; left = 1\n") != std::string::npos);
  CHECK(section_text(eds, "2002").find("DataType=0x000A\nAccessType=rw\nDefaultValue=007F80FF\n") !=
        std::string::npos);
  CHECK(section_text(eds, "2003").find("DefaultValue") ==
        std::string::npos);  // an empty DOMAIN has none
  CHECK(section_text(eds, "2005").find("DefaultValue=\n") != std::string::npos);
  CHECK(section_text(eds, "1017").find("StorageLocation=PERSIST") != std::string::npos);
  CHECK(section_text(eds, "1000").find("StorageLocation") == std::string::npos);
}

TEST_CASE("CiA 306 §4.6.3.2: COB-IDs that derive from the node-ID are written as $NODEID",
          "[eds]") {
  ObjectDictionary od;
  sample_node(od);
  const std::string eds = write_eds(od, options());
  CHECK(section_text(eds, "1014").find("DefaultValue=$NODEID+0x80\n") != std::string::npos);
  CHECK(section_text(eds, "1200sub1").find("DefaultValue=$NODEID+0x600\n") != std::string::npos);
  CHECK(section_text(eds, "1200sub2").find("DefaultValue=$NODEID+0x580\n") != std::string::npos);
  CHECK(section_text(eds, "1400sub1").find("DefaultValue=$NODEID+0x200\n") != std::string::npos);
  CHECK(section_text(eds, "1401sub1").find("DefaultValue=$NODEID+0x80000300\n") !=
        std::string::npos);
  CHECK(section_text(eds, "1800sub1").find("DefaultValue=$NODEID+0x180\n") != std::string::npos);
  CHECK(section_text(eds, "1803sub1").find("DefaultValue=$NODEID+0x80000480\n") !=
        std::string::npos);
  // Not node-dependent: SYNC's COB-ID, and a 0x2000-range value that happens to equal 0x180 + node.
  CHECK(section_text(eds, "1005").find("DefaultValue=0x80\n") != std::string::npos);

  // Without a node-ID the values are written as they are.
  const std::string plain = write_eds(od, options(0));
  CHECK(plain.find("$NODEID") == std::string::npos);
  CHECK(section_text(plain, "1800sub1").find("DefaultValue=0x183\n") != std::string::npos);

  // Imported for another node, the COB-IDs follow it.
  ObjectDictionary other;
  build_dictionary(parse_eds(eds, std::uint8_t{5}), other);
  CHECK(u32(other, 0x1014, 0) == 0x85);
  CHECK(u32(other, 0x1200, 1) == 0x605);
  CHECK(u32(other, 0x1200, 2) == 0x585);
  CHECK(u32(other, 0x1400, 1) == 0x205);
  CHECK(u32(other, 0x1401, 1) == 0x8000'0305);
  CHECK(u32(other, 0x1800, 1) == 0x185);
  CHECK(u32(other, 0x1803, 1) == 0x8000'0485);
  CHECK(u32(other, 0x1005, 0) == 0x80);
}

TEST_CASE("CiA 306: export then import gives the same dictionary, entry by entry", "[eds]") {
  ObjectDictionary od;
  sample_node(od);
  const std::string eds = write_eds(od, options());
  const Eds parsed = parse_eds(eds, kNode, "sample.eds");
  INFO(fmt::format("warnings: {}", fmt::join(parsed.warnings, "\n")));
  CHECK(parsed.warnings.empty());
  ObjectDictionary imported;
  build_dictionary(parsed, imported);

  const auto a = describe_all(od);
  const auto b = describe_all(imported);
  REQUIRE(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    INFO(i);
    CHECK(a[i] == b[i]);
  }
  CHECK(imported.entry_count() == od.entry_count());

  // The header sections round-trip too.
  CHECK(parsed.node_id == kNode);
  CHECK(parsed.file_info.file_name == "ds402-emulator.eds");
  CHECK(parsed.file_info.creation_time == "09:00PM");
  CHECK(parsed.device_info.vendor_name == "ds402 project");
  CHECK(parsed.device_info.vendor_number == 0x360);
  CHECK(parsed.device_info.product_name == "ds402 emulator");
  CHECK(parsed.device_info.revision_number == 0x10002);
  CHECK(parsed.device_info.nr_of_rxpdo == 4);
  CHECK(parsed.device_info.supports_baud_rate(500));
  CHECK_FALSE(parsed.device_info.supports_baud_rate(800));
  CHECK(parsed.comments == std::vector<std::string>{"Emulated servo drive.", "Second line."});

  // And a second export of the import is the same text.
  CHECK(write_eds(imported, options()) == eds);
}

TEST_CASE("CiA 306: the reader takes the syntax other tools write", "[eds]") {
  const std::string text =
      "\xEF\xBB\xBF; written by hand\r\n"
      "[fileinfo]\r\n"
      "filename=hand.eds\r\n"
      "[DEVICEINFO]\r\n"
      "vendorname = Someone\r\n"
      "BAUDRATE_125=1\r\n"
      "[DeviceComissioning]\r\n"
      "NodeID=0x0A\r\n"
      "[OptionalObjects]\r\n"
      "SupportedObjects=3\r\n"
      "1=0x1400\r\n"
      "2=0x2100\r\n"
      "3=0x2200\r\n"
      "[1400]\r\n"
      "ParameterName=RPDO1 communication parameter\r\n"
      "ObjectType=0x9\r\n"
      "SubNumber=3\r\n"
      "[1400sub0]\r\n"
      "ParameterName=Highest sub-index supported\r\n"
      "DataType=0x0005\r\n"
      "AccessType=ro\r\n"
      "DefaultValue=2\r\n"
      "[1400SUB1]\r\n"
      "ParameterName=COB-ID\r\n"
      "DataType=0x0007\r\n"
      "AccessType=RW\r\n"
      "DefaultValue=0x200 + $NODEID   ; the pre-defined RPDO1\r\n"
      "[1400sub2]\r\n"
      "ParameterName=Transmission type\r\n"
      "DataType=5\r\n"
      "AccessType=rww\r\n"
      "DefaultValue=0377\r\n"  // octal 255
      "PDOMapping=0\r\n"
      "[2100]\r\n"
      "ParameterName=Signed in hex\r\n"  // no ObjectType: a VAR
      "DataType=0x0003\r\n"
      "AccessType=rwr\r\n"
      "DefaultValue=0xFFFE\r\n"  // two's complement: -2
      "LowLimit=-0x10\r\n"
      "HighLimit=$NODEID-1\r\n"
      "ParameterValue=\r\n"  // empty: not given
      "PDOMapping=1\r\n"
      "[2200]\r\n"
      "ParameterName=Gains\r\n"
      "ObjectType=0x8\r\n"
      "CompactSubObj=3\r\n"
      "DataType=0x0008\r\n"
      "AccessType=rw\r\n"
      "DefaultValue=0x3FC00000\r\n"  // REAL32 bit pattern: 1.5
      "PDOMapping=0\r\n"
      "[2200Name]\r\n"
      "NrOfEntries=2\r\n"
      "1=Proportional\r\n"
      "3=Derivative\r\n"
      "[2200Value]\r\n"
      "NrOfEntries=1\r\n"
      "2=-2.5\r\n";
  const Eds eds = parse_eds(text, std::nullopt, "hand.eds");
  CHECK(eds.node_id == 10);  // from [DeviceComissioning]
  CHECK(eds.file_info.file_name == "hand.eds");
  CHECK(eds.device_info.vendor_name == "Someone");
  CHECK(eds.device_info.supports_baud_rate(125));
  CHECK_FALSE(eds.device_info.supports_baud_rate(500));
  ObjectDictionary od;
  build_dictionary(eds, od);

  CHECK(od.get<std::uint32_t>(0x1400, 1) == 0x20A);
  CHECK(od.at(0x1400, 1).access() == Access::ReadWrite);
  CHECK(od.get<std::uint8_t>(0x1400, 2) == 255);
  CHECK(od.at(0x1400, 2).access() == Access::ReadWrite);
  CHECK(od.object(0x2100)->code == ObjectCode::Var);
  CHECK(od.get<std::int16_t>(0x2100, 0) == -2);
  CHECK(od.at(0x2100, 0).pdo_mappable());
  CHECK(od.at(0x2100, 0).check(std::vector<std::uint8_t>{0xEF, 0xFF}) ==
        SdoAbort::ValueTooLow);                                                            // -17
  CHECK(od.at(0x2100, 0).check(std::vector<std::uint8_t>{0x09, 0x00}) == SdoAbort::None);  // 9
  CHECK(od.at(0x2100, 0).check(std::vector<std::uint8_t>{0x0A, 0x00}) ==
        SdoAbort::ValueTooHigh);  // 10
  CHECK(od.object(0x2200)->code == ObjectCode::Array);
  CHECK(od.get<std::uint8_t>(0x2200, 0) == 3);
  CHECK(od.at(0x2200, 1).name() == "Proportional");
  CHECK(od.at(0x2200, 2).name() == "Gains2");
  CHECK(od.at(0x2200, 3).name() == "Derivative");
  CHECK(od.get<float>(0x2200, 1) == 1.5f);
  CHECK(od.get<float>(0x2200, 2) == -2.5f);            // ParameterValue from [2200Value]
  CHECK(od.at(0x2200, 2).default_bytes()[3] == 0x3F);  // its default stays 1.5
  CHECK(eds.warnings.empty());

  // An explicit node-ID wins over [DeviceComissioning].
  ObjectDictionary od7;
  build_dictionary(parse_eds(text, std::uint8_t{7}), od7);
  CHECK(od7.get<std::uint32_t>(0x1400, 1) == 0x207);
}

TEST_CASE("CiA 306: what is accepted but not taken as written is reported", "[eds]") {
  const std::string text =
      minimal_eds("SupportedObjects=1\n1=0x2000\n",
                  "[2000]\nParameterName=Listed\nDataType=0x7\nAccessType=ro\n"
                  "[2001]\nParameterName=Not listed\nDataType=0x7\nAccessType=ro\n"
                  "[2002]\nParameterName=Gappy\nObjectType=0x8\nSubNumber=3\n"
                  "[2002sub0]\nParameterName=n\nDataType=0x5\nAccessType=ro\nDefaultValue=4\n"
                  "[2002sub1]\nParameterName=a\nDataType=0x6\nAccessType=rw\n"
                  "[2002sub4]\nParameterName=d\nDataType=0x6\nAccessType=rw\n"
                  "[0007]\nParameterName=UNSIGNED32\nObjectType=0x5\n");
  const Eds eds = parse_eds(text, std::nullopt, "odd.eds");
  INFO(fmt::format("{}", fmt::join(eds.warnings, "\n")));
  REQUIRE(eds.warnings.size() == 4);
  const auto has = [&](const std::string& needle) {
    return std::any_of(eds.warnings.begin(), eds.warnings.end(),
                       [&](const std::string& w) { return w.find(needle) != std::string::npos; });
  };
  CHECK(has(fmt::format("odd.eds:{}: [2001] is in no object list", line_of(text, "[2001]"))));
  CHECK(has("[2002] is an ARRAY whose sub-indices are not 0, 1..n"));
  CHECK(has("[0007] is a data type definition"));
  CHECK(has("[2002] is in no object list"));
  ObjectDictionary od;
  build_dictionary(eds, od);
  CHECK(od.object(0x2002)->code == ObjectCode::Record);
  CHECK(od.find(0x2002, 4) != nullptr);
  CHECK(od.find(0x2002, 2) == nullptr);
  CHECK(od.find(0x0007, 0) == nullptr);
}

TEST_CASE("CiA 306: a malformed EDS is an EdsError naming the line, never a crash", "[eds]") {
  struct Case {
    const char* what;
    std::string text;
    std::string marker;  ///< the error is on the line holding this
    int occurrence = 1;  ///< ... its n-th occurrence
    const char* message = "";
  };
  const std::string one = "SupportedObjects=1\n1=0x2000\n";
  const std::string var = "[2000]\nParameterName=p\nDataType=0x0005\nAccessType=rw\n";
  const std::vector<Case> cases = {
      {"unclosed section", minimal_eds(one, "[2000\n"), "[2000", 1, "has no closing ']'"},
      {"line without '='", minimal_eds(one, "[2000]\njust words\n"), "just words", 1,
       "expected \"Key=Value\""},
      {"key before any section", "Key=1\n", "Key=1", 1, "before the first [Section]"},
      {"duplicate section", minimal_eds(one, var + "[2000]\n"), "[2000]", 2,
       "appears a second time"},
      {"duplicate key", minimal_eds(one, var + "DataType=0x6\n"), "DataType=0x6", 1,
       "a second time (first at line"},
      {"bad number", minimal_eds(one, var + "DefaultValue=0x1G\n"), "DefaultValue", 1,
       "is not a number"},
      {"value too large for the type", minimal_eds(one, var + "DefaultValue=0x100\n"),
       "DefaultValue", 1, "cannot be represented as UNSIGNED8"},
      {"negative unsigned", minimal_eds(one, var + "DefaultValue=-1\n"), "DefaultValue", 1,
       "cannot be represented as UNSIGNED8"},
      {"$NODEID without a node-ID", minimal_eds(one, var + "DefaultValue=$NODEID+1\n"),
       "DefaultValue", 1, "$NODEID needs the node-ID"},
      {"unknown data type",
       minimal_eds(one, "[2000]\nParameterName=p\nDataType=0x0020\nAccessType=rw\n"), "DataType", 1,
       "not a static data type"},
      {"unknown access type",
       minimal_eds(one, "[2000]\nParameterName=p\nDataType=0x5\nAccessType=readwrite\n"),
       "AccessType", 1, "use ro, wo, rw, rww, rwr or const"},
      {"missing DataType", minimal_eds(one, "[2000]\nParameterName=p\nAccessType=rw\n"), "[2000]",
       1, "has no DataType="},
      {"bad object type", minimal_eds(one, var + "ObjectType=0x3\n"), "ObjectType", 1,
       "ObjectType=0x3"},
      {"sub-section without parent", minimal_eds(one, var + "[3000sub1]\nParameterName=q\n"),
       "[3000sub1]", 1, "has no parent object section [3000]"},
      {"malformed sub-index section name",
       minimal_eds(one, var + "[2000sub1FF]\nParameterName=q\n"), "[2000sub1FF]", 1,
       "not a sub-index section"},
      {"sub-section of a VAR", minimal_eds(one, var + "[2000sub1]\nParameterName=q\n"),
       "[2000sub1]", 1, "is a VAR"},
      {"listed object missing", minimal_eds("SupportedObjects=2\n1=0x2000\n2=0x2001\n", var),
       "2=0x2001", 1, "lists an object that has no [2001] section"},
      {"list entry missing", minimal_eds("SupportedObjects=2\n1=0x2000\n", var), "SupportedObjects",
       1, "there is no 2="},
      {"limit on a string",
       minimal_eds(one, "[2000]\nParameterName=p\nDataType=0x9\nAccessType=rw\nLowLimit=1\n"),
       "LowLimit", 1, "limits apply to numeric types"},
      {"odd hex octets",
       minimal_eds(one, "[2000]\nParameterName=p\nDataType=0xA\nAccessType=rw\nDefaultValue=ABC\n"),
       "DefaultValue", 1, "odd number of hex digits"},
      {"default outside the limits (found when building)",
       minimal_eds(one, var + "DefaultValue=5\nHighLimit=4\n"), "[2000]", 1, "outside the limits"},
      {"record without elements", minimal_eds(one, "[2000]\nParameterName=r\nObjectType=0x9\n"),
       "[2000]", 1, "has no sub-index section"},
      {"comments short of lines", "[Comments]\nLines=2\nLine1=a\n", "[Comments]", 1,
       "has no Line2="},
      {"real that is not a number",
       minimal_eds(one,
                   "[2000]\nParameterName=p\nDataType=0x8\nAccessType=rw\nDefaultValue=1.5.2\n"),
       "DefaultValue", 1, "is not a real number"},
      {"node-ID out of range", "[DeviceComissioning]\nNodeID=128\n", "NodeID", 1, "must be 0..127"},
  };
  for (const Case& c : cases) {
    std::size_t at = std::string::npos;
    for (int n = 0; n < c.occurrence; ++n)
      at = c.text.find(c.marker, at == std::string::npos ? 0 : at + 1);
    REQUIRE(at != std::string::npos);
    const auto line = static_cast<std::size_t>(std::count(
                          c.text.begin(), c.text.begin() + static_cast<std::ptrdiff_t>(at), '\n')) +
                      1;
    INFO(c.what << " (expected at line " << line << ")\n" << c.text);
    try {
      ObjectDictionary od;
      build_dictionary(parse_eds(c.text, std::nullopt, "bad.eds"), od);
      FAIL("no error");
    } catch (const EdsError& e) {
      INFO(e.what());
      CHECK(e.line() == line);
      CHECK(std::string(e.what()).find(fmt::format("bad.eds:{}: ", line)) == 0);
      CHECK(std::string(e.what()).find(c.message) != std::string::npos);
    }
  }
}

TEST_CASE("CiA 306: mutated exports parse or give an EdsError, nothing else", "[eds]") {
  ObjectDictionary od;
  sample_node(od);
  const std::string good = write_eds(od, options());
  const std::uint32_t seed = 20261214;
  std::mt19937 rng(seed);
  const std::string alphabet = "[]=;$+-x0F9\n \r\t\x01\xFFsubNODEID";
  int parsed = 0, rejected = 0;
  for (int i = 0; i < 400; ++i) {
    std::string text = good;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < edits; ++k) {
      const std::size_t at = rng() % text.size();
      switch (rng() % 4) {
        case 0:
          text[at] = alphabet[rng() % alphabet.size()];
          break;
        case 1:
          text.erase(at, 1 + rng() % 40);
          break;
        case 2:
          text.insert(at, 1, alphabet[rng() % alphabet.size()]);
          break;
        default:
          text.resize(at);
          break;
      }
      if (text.empty())
        text = "[";
    }
    INFO("seed " << seed << " iteration " << i);
    try {
      ObjectDictionary imported;
      build_dictionary(parse_eds(text, kNode), imported);
      ++parsed;
    } catch (const EdsError& e) {
      CHECK(std::string(e.what()).rfind("EDS", 0) == 0);
      ++rejected;
    }
  }
  CHECK(parsed + rejected == 400);
  CHECK(rejected > 0);
}

TEST_CASE("CiA 306: the writer refuses text an EDS line cannot hold", "[eds]") {
  ObjectDictionary od;
  od.add_var(0x2000, {.name = "Two\nlines", .type = DataType::Unsigned8});
  CHECK_THROWS_WITH(write_eds(od, {}),
                    Catch::Contains("object 0x2000") && Catch::Contains("control character 0x0A"));
  ObjectDictionary od2;
  od2.add_var(0x2000, {.name = "Text", .type = DataType::VisibleString, .default_value = "a\rb"});
  CHECK_THROWS_WITH(write_eds(od2, {}), Catch::Contains("default of 0x2000:00 Text"));
}

TEST_CASE("CiA 306: read_eds_file reads a file and names it in errors", "[eds]") {
  const auto dir =
      std::filesystem::temp_directory_path() / fmt::format("ds402-eds-test-{}", ::getpid());
  std::filesystem::create_directories(dir);
  ObjectDictionary od;
  sample_node(od);
  {
    std::ofstream(dir / "node3.eds") << write_eds(od, options());
    std::ofstream(dir / "broken.eds") << "[FileInfo]\nno equals sign\n";
  }
  ObjectDictionary imported;
  build_dictionary(read_eds_file(dir / "node3.eds", kNode), imported);
  CHECK(describe_all(imported) == describe_all(od));
  CHECK_THROWS_WITH(read_eds_file(dir / "broken.eds", kNode), Catch::StartsWith("broken.eds:2: "));
  CHECK_THROWS_WITH(read_eds_file(dir / "missing.eds", kNode),
                    Catch::Contains("cannot open the file"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("CiA 306: Defaults::PowerOn writes the parameters a device set after creating them",
          "[eds]") {
  // A device that maps its PDOs after add_communication_objects(), as the emulated
  // drive does: the entry defaults say "nothing mapped", the device says 2 objects.
  ObjectDictionary od;
  sample_node(od);
  (void)od.set(0x1A00, 1, std::uint32_t{0x6041'0010});
  (void)od.set(0x1A00, 2, std::uint32_t{0x6064'0020});
  (void)od.set(0x1A00, 0, std::uint8_t{2});
  (void)od.set(0x1800, 5, std::uint16_t{100});
  (void)od.set(0x1001, 0, std::uint8_t{0x01});  // a live value (not storable): its default stays

  const std::string spec = write_eds(od, options());
  CHECK(section_text(spec, "1A00sub0").find("DefaultValue=0x0\n") != std::string::npos);
  CHECK(section_text(spec, "1800sub5").find("DefaultValue=0x0\n") != std::string::npos);

  auto o = options();
  o.defaults = EdsWriteOptions::Defaults::PowerOn;
  const std::string eds = write_eds(od, o);
  CHECK(section_text(eds, "1A00sub0").find("DefaultValue=0x2\n") != std::string::npos);
  CHECK(section_text(eds, "1A00sub1").find("DefaultValue=0x60410010\n") != std::string::npos);
  CHECK(section_text(eds, "1A00sub2").find("DefaultValue=0x60640020\n") != std::string::npos);
  CHECK(section_text(eds, "1800sub5").find("DefaultValue=0x64\n") != std::string::npos);
  CHECK(section_text(eds, "1001").find("DefaultValue=0x0\n") != std::string::npos);
  CHECK(section_text(eds, "1800sub1").find("DefaultValue=$NODEID+0x180\n") != std::string::npos);

  // Read back, the dictionary starts with the device's mapping.
  ObjectDictionary back;
  build_dictionary(parse_eds(eds, kNode), back);
  CHECK(back.get<std::uint8_t>(0x1A00, 0) == 2);
  CHECK(u32(back, 0x1A00, 2) == 0x6064'0020);
  CHECK(back.get<std::uint16_t>(0x1800, 5) == 100);
}
