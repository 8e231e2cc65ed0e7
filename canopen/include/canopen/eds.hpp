#pragma once
// Electronic Data Sheets (CiA 306 v1.3, EDSVersion=4.0): export a node's object
// dictionary as an EDS that CANopen tools import, and import an EDS into an
// ObjectDictionary, the master's view of a remote node.
//
// The file is an INI text: [FileInfo], [DeviceInfo], [DummyUsage], [Comments],
// the object lists [MandatoryObjects] (0x1000, 0x1001, 0x1018),
// [OptionalObjects] (0x1002..0x1FFF, 0x6000..0xFFFF) and [ManufacturerObjects]
// (0x2000..0x5FFF), each "SupportedObjects=n" then "1=0x1000" ..., then one
// section per object:
//
//   [1800]                 ParameterName=TPDO1 communication parameter
//                          ObjectType=0x9       (0x7 VAR, 0x8 ARRAY, 0x9 RECORD)
//                          SubNumber=6          (sub-indices present, 0 included)
//   [1800sub1]             ParameterName=COB-ID used by TPDO1
//                          ObjectType=0x7
//                          DataType=0x0007      (the type's index, CiA 301 table 44)
//                          AccessType=rw        (ro, wo, rw, rww, rwr, const)
//                          DefaultValue=$NODEID+0x180
//                          PDOMapping=0
//                          LowLimit= / HighLimit=   (only where the entry has them)
//
// Values: unsigned integers in hex (0x...), signed integers and reals in
// decimal, VISIBLE_STRING verbatim, OCTET_STRING / UNICODE_STRING / DOMAIN as
// hex octets. `$NODEID` (CiA 306 §4.6.3.2) stands for the node-ID in the
// COB-IDs that the pre-defined connection set derives from it.
//
// Beyond CiA 306, entries that "store parameters" (0x1010) saves carry
// StorageLocation=PERSIST (the key CANopenNode and the python canopen package
// use; others ignore it), so an export/import round trip keeps Entry::storable().
// EntrySpec::max_size of strings and domains has no EDS key and is not exported.
//
// No clock is read here: creation and modification dates come in EdsFileInfo.

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "canopen/od.hpp"

namespace canopen {

/// [FileInfo]. Dates and times are written as given (CiA 306: "hh:mm(AM|PM)",
/// "mm-dd-yyyy"); empty ones are left out.
struct EdsFileInfo {
  std::string file_name;
  std::uint8_t file_version = 1;
  std::uint8_t file_revision = 0;
  std::string eds_version = "4.0";
  std::string description;
  std::string creation_time;
  std::string creation_date;
  std::string created_by;
  std::string modification_time;
  std::string modification_date;
  std::string modified_by;
};

/// The bit rates of [DeviceInfo] BaudRate_10 .. BaudRate_1000, in kbit/s.
inline constexpr std::array<unsigned, 8> kEdsBaudRates = {10, 20, 50, 125, 250, 500, 800, 1000};

/// [DeviceInfo].
struct EdsDeviceInfo {
  std::string vendor_name;
  std::uint32_t vendor_number = 0;    ///< 0x1018:01
  std::string product_name;           ///< 0x1008
  std::uint32_t product_number = 0;   ///< 0x1018:02
  std::uint32_t revision_number = 0;  ///< 0x1018:03
  std::string order_code;
  /// One flag per kEdsBaudRates entry.
  std::array<bool, 8> baud_rates = {true, true, true, true, true, true, true, true};
  bool simple_boot_up_master = false;
  bool simple_boot_up_slave = true;
  std::uint8_t granularity = 8;  ///< PDO mapping granularity in bits (8: whole bytes)
  bool dynamic_channels_supported = false;
  bool group_messaging = false;
  std::uint16_t nr_of_rxpdo = 0;
  std::uint16_t nr_of_txpdo = 0;
  bool lss_supported = false;

  bool supports_baud_rate(unsigned kbit_per_s) const noexcept;
};

/// What the dictionary says about the device: vendor, product and revision
/// numbers from 0x1018, the product name from 0x1008, the PDO counts from the
/// communication parameter objects 0x1400..0x15FF / 0x1800..0x19FF. The rest
/// keeps the EdsDeviceInfo defaults.
EdsDeviceInfo device_info_of(const ObjectDictionary& dict);

struct EdsWriteOptions {
  /// The node whose dictionary is written: the default COB-IDs of EMCY (0x1014),
  /// the default SDO server (0x1200:01/02), the RPDOs (0x1400..0x1403:01) and the
  /// TPDOs (0x1800..0x1803:01) that equal their pre-defined value for this
  /// node are written as $NODEID+base. 0: write every value as it is.
  std::uint8_t node_id = 0;
  EdsFileInfo file_info;
  std::string vendor_name;
  std::string order_code;
  std::array<bool, 8> baud_rates = {true, true, true, true, true, true, true, true};
  bool lss_supported = false;
  /// [Comments] Line1.. (one line each, no line breaks).
  std::vector<std::string> comments;
  /// Where DefaultValue comes from. EntrySpec: each entry's defined default.
  /// PowerOn: for the parameters (storable entries, what 0x1010 saves and 0x1011
  /// restores) the value the dictionary holds now, which for a dictionary taken
  /// right after power-on without a parameter file is the device's factory
  /// setting, as ParameterStore::take_defaults() keeps it (a drive's PDO
  /// mappings and timers, configured after the entries were created); the
  /// other entries keep their defined default. DefaultValue is what a device
  /// holds after power-on or a restore (CiA 306).
  enum class Defaults : std::uint8_t { EntrySpec, PowerOn };
  Defaults defaults = Defaults::EntrySpec;
};

/// The EDS of `dict`. [DeviceInfo] is device_info_of(dict) with the options'
/// vendor name, order code, baud rates and LSS flag; [DummyUsage] lists the
/// dummy entries 0x0001..0x0007 as usable when the device has an RPDO (the
/// dictionary accepts them in RPDO mappings, ObjectDictionary::check_pdo_mapping).
/// Throws std::invalid_argument, naming the entry, for a name or string default
/// with a line break or another control character, which an EDS cannot hold.
std::string write_eds(const ObjectDictionary& dict, const EdsWriteOptions& options);

// ---- Import -------------------------------------------------------------------

/// A malformed EDS: what() reads "drive.eds:42: [2000sub1] DefaultValue=0x1FF:
/// value 511 cannot be represented as UNSIGNED8; ...". line() is 0 when the
/// problem is not on one line (a file that cannot be read, a missing section).
class EdsError : public std::runtime_error {
 public:
  EdsError(const std::string& source, std::size_t line, const std::string& message);
  std::size_t line() const noexcept { return line_; }

 private:
  std::size_t line_;
};

/// One sub-object as the EDS describes it.
struct EdsEntry {
  std::uint8_t sub_index = 0;
  EntrySpec spec;
  /// ParameterValue= (a DCF's configured value), if present.
  std::optional<std::vector<std::uint8_t>> parameter_value;
  std::size_t line = 0;  ///< where its section starts
};

/// One object as the EDS describes it: a VAR has one entry (sub-index 0); an
/// ARRAY or RECORD its sub-indices in order, 0 first.
struct EdsObject {
  std::uint16_t index = 0;
  ObjectCode code = ObjectCode::Var;
  std::string name;
  std::vector<EdsEntry> entries;
  std::size_t line = 0;
};

/// A parsed EDS.
struct Eds {
  std::string source;  ///< the name errors and warnings use
  EdsFileInfo file_info;
  EdsDeviceInfo device_info;
  std::vector<std::string> comments;
  std::uint8_t node_id = 0;        ///< what $NODEID stood for (0: no node-ID given)
  std::vector<EdsObject> objects;  ///< in index order
  /// What was accepted but not taken as written, each naming its line: an
  /// object section no list names, an ARRAY with gaps imported as a RECORD, a
  /// data type definition (0x0001..0x0FFF) skipped.
  std::vector<std::string> warnings;
};

/// Parses an EDS (or DCF). Section names and keys are case-insensitive; lines
/// starting with ';' are comments, and so is the rest of a numeric value after
/// ';' (a string value is taken whole); numbers are decimal, hex (0x..) or
/// octal (a leading 0), a hex value of a signed type is its two's complement
/// and of a REAL its IEEE 754 bit pattern; a number may be a sum or difference
/// with $NODEID ("$NODEID+0x180", "0x600+$NODEID"); an empty numeric
/// DefaultValue= is no default (zero); rww and rwr read as rw; CompactSubObj
/// arrays (with their [XXXXName] / [XXXXValue] sections) are expanded. `node_id` is what $NODEID
/// stands for; when empty, [DeviceComissioning] NodeID is used, and $NODEID without either is an
/// error. `source` names the text in messages ("drive.eds").
/// Throws EdsError for anything malformed; never reads past the text.
Eds parse_eds(std::string_view text, std::optional<std::uint8_t> node_id,
              std::string source = "EDS");
/// parse_eds on a file's contents; EdsError (line 0) if the file cannot be read.
/// (In canopen_io: the protocol core reads no file.)
Eds read_eds_file(const std::filesystem::path& path, std::optional<std::uint8_t> node_id);

/// Adds the objects of `eds` to `dict` (usually an empty one), then writes
/// each ParameterValue= as the entry's value. Throws EdsError, with the line
/// of the object's section, when the dictionary refuses an object (an index it
/// already has, a default outside the limits, ...); objects before it are added.
void build_dictionary(const Eds& eds, ObjectDictionary& dict);

}  // namespace canopen
