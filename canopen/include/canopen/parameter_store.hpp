#pragma once
// Store and restore parameters (CiA 301 §7.5.2.13 0x1010 "store parameters",
// §7.5.2.14 0x1011 "restore default parameters") on a file per node.
//
// Sub-indices of 0x1010 / 0x1011 and what they cover (StoreScope):
//   1 all parameters            every storable entry
//   2 communication parameters  0x1000..0x1FFF
//   3 application parameters    0x6000..0x9FFF
//   4 manufacturer parameters   0x2000..0x5FFF (CiA 301 leaves 4..127 to the
//                               manufacturer; add_communication_objects() creates 1..4)
// Writing "save" (0x65766173) to 0x1010:n writes the storable entries
// (Entry::storable()) of that scope to the file at once; writing "load"
// (0x64616F6C) to 0x1011:n drops that scope from the file, so the next load()
// (at the next reset or power-on) keeps the defaults. A wrong signature aborts
// with 0x08000020 (checked by add_communication_objects()); a file that cannot
// be written aborts with 0x06060000 (hardware error) and leaves the old file.
//
// The stored parameters of a device are this one object: what a reset brings
// back is the defaults (the EntrySpec defaults, or what take_defaults() took:
// a device's factory settings such as its default PDO set), then what the
// file holds. A store without a file (empty path) is a device that does not
// save: 0x1010 / 0x1011 read 0 and abort 0x08000020, and load() gives the defaults.
//
// The file (little-endian):
//   offset 0   8  magic "CO301PAR"
//          8   2  format version (1)
//         10   2  reserved (0)
//         12   4  entry count
//         16   4  payload length in bytes
//         20   .. entries: index (2), sub-index (1), data type (2), length (4), value (length)
//        end-4 4  CRC-32 (IEEE 802.3, as zlib) of every byte before it
// It is replaced atomically: written to "<file>.tmp" in the same directory,
// fsync'ed, renamed over the file, and the directory fsync'ed. A crash at any
// point leaves the old file or the new one, never a mix.
//
// A corrupt file is logged (error) at each load and, with report_through(node),
// is an EMCY (CiA 301 §7.2.7.1, table 21):
//
// | EMCY   | meaning  | register | bytes 3..7 | raised by                | cleared (0x0000) by    |
// |--------|----------|----------|------------|--------------------------|------------------------|
// | 0x6300 | data set | 0x01     | 0          | a load() that finds the  | a load, save or restore|
// |        |          | generic  |            | file corrupt             | that leaves a good file|
// |        |          |          |            |                          | or none                |
//
// While the condition lasts it is not sent again (the EMCY producer sends an
// error once while it is active).
//
// Single-threaded like the dictionary. store() blocks on the two fsyncs; it
// runs on the executor's thread while the SDO answer waits.

#include <spdlog/logger.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "canopen/emcy.hpp"
#include "canopen/local_node.hpp"
#include "canopen/od.hpp"
#include "canopen/od_communication.hpp"

namespace canopen {

/// What a sub-index of 0x1010 / 0x1011 covers.
enum class StoreScope : std::uint8_t {
  All = 1,
  Communication = 2,
  Application = 3,
  Manufacturer = 4
};

/// What a reset reloads (CiA 301 §7.5.2.14): reset node every scope, reset
/// communication the communication parameters.
constexpr StoreScope scope_of(ResetKind kind) noexcept {
  return kind == ResetKind::Node ? StoreScope::All : StoreScope::Communication;
}

/// The EMCY code of a corrupt parameter file: 0x6300 "data set" (CiA 301 table 21).
inline constexpr EmcyCode kEmcyCorruptParameterFile = EmcyCode::DataSet;

/// "node-03.params": the file of node `node_id` in a store directory.
std::string parameter_file_name(std::uint8_t node_id);

/// Whether an entry at `index` belongs to `scope`.
constexpr bool in_scope(StoreScope scope, std::uint16_t index) noexcept {
  switch (scope) {
    case StoreScope::All:
      return true;
    case StoreScope::Communication:
      return index >= 0x1000 && index <= 0x1FFF;
    case StoreScope::Application:
      return index >= 0x6000 && index <= 0x9FFF;
    case StoreScope::Manufacturer:
      return index >= 0x2000 && index <= 0x5FFF;
  }
  return false;
}

enum class LoadStatus : std::uint8_t {
  Loaded,   ///< the file was read and applied (entries it could not apply are counted in `skipped`)
  NoFile,   ///< nothing stored: defaults
  Corrupt,  ///< unreadable, bad size, magic, version or checksum: nothing applied, defaults
};

struct LoadResult {
  LoadStatus status;
  std::size_t applied = 0;  ///< entries set from the file
  /// Entries in the file that the dictionary lacks, or whose type or limits changed.
  std::size_t skipped = 0;
};

/// The steps of an atomic save, in order; for fault injection (ParameterStore::simulate_crash).
enum class SaveStage : std::uint8_t { CreateTemp, Write, SyncFile, Close, Rename, SyncDirectory };

/// CRC-32 (IEEE 802.3, reflected 0xEDB88320, as zlib's crc32): 0xCBF43926 for "123456789".
std::uint32_t crc32_ieee(std::span<const std::uint8_t> bytes) noexcept;

class ParameterStore {
 public:
  /// `file_path`: this node's file (e.g. "params/node-03.params"); its
  /// directory must exist. Empty: no file (the device does not save).
  ParameterStore(ObjectDictionary& dict, std::string file_path,
                 std::shared_ptr<spdlog::logger> log);
  ParameterStore(const ParameterStore&) = delete;  // the configured hooks refer to this object
  ParameterStore& operator=(const ParameterStore&) = delete;

  /// Installs the store into the 0x1010 / 0x1011 hooks of `config`: call it
  /// before add_communication_objects(dict, config). Then 0x1010:n and 0x1011:n
  /// read 1 (the device saves on command) and the signatures act through
  /// store() / restore_defaults(); the sub-index picks the StoreScope.
  /// Without a file it installs nothing (0x1010 / 0x1011 read 0).
  /// The store must outlive the dictionary's use of those entries.
  void attach(od::CommunicationConfig& config);

  /// The current values of the storable entries become the defaults that
  /// load() restores (and so what 0x1011 "load" gives), in place of their
  /// EntrySpec defaults: call it once the device has written its factory
  /// settings (e.g. a default PDO set) and before the first load().
  void take_defaults();

  /// From now on the file's condition is reported through `node` as EMCY
  /// 0x6300 (table at the top). `node` must outlive the store's use.
  void report_through(LocalNode& node) noexcept { node_ = &node; }

  /// "save": replaces the file by one holding the current values of the
  /// storable entries of `scope` and, for a partial scope, what the file held
  /// for the other scopes. SdoAbort::HardwareError if the file cannot be written
  /// (logged with the file name and the system's reason); the old file stays.
  /// SdoAbort::CannotBeStored without a file.
  SdoAbort store(StoreScope scope);

  /// "load": drops `scope` from the file (removes the file for All or when
  /// nothing stays), so the next load() keeps the defaults. The values in the
  /// dictionary do not change now (CiA 301: defaults take effect at the next reset).
  /// SdoAbort::CannotBeStored without a file.
  SdoAbort restore_defaults(StoreScope scope);

  /// Power-on and reset: puts the storable entries of `scope` to their defaults,
  /// then applies what the file holds for that scope (local writes, no hooks;
  /// subscribers see the changes; every sub-index 0 after the other entries,
  /// as in the PDO mapping procedure of §7.5.2.36). A Corrupt file is logged
  /// (file name, reason, what to do), raises the EMCY and nothing of it is
  /// applied; an entry that the dictionary lacks, whose type changed or whose
  /// value its limits now refuse is skipped and logged.
  LoadResult load(StoreScope scope = StoreScope::All);
  /// The application's LocalNode::on_reset(kind): load(scope_of(kind)).
  LoadResult load(ResetKind kind) { return load(scope_of(kind)); }

  bool has_file() const noexcept { return !path_.empty(); }

  const std::string& file_path() const noexcept { return path_; }

  /// Fault injection for tests: the next saves stop at `point` as a process
  /// killed there would (the temporary file is left as it is; at Write, after
  /// `after_bytes` bytes) and return SdoAbort::HardwareError. nullopt: no crash.
  struct CrashPoint {
    SaveStage stage;
    std::size_t after_bytes = 0;
  };
  void simulate_crash(std::optional<CrashPoint> point) noexcept { crash_ = point; }

 private:
  struct Record {
    std::uint16_t index;
    std::uint8_t sub;
    DataType type;
    std::vector<std::uint8_t> value;
  };
  enum class ReadStatus : std::uint8_t { Ok, NoFile, Corrupt };
  ReadStatus read_file(std::vector<Record>& records, std::string& problem) const;
  SdoAbort write_file(const std::vector<Record>& records);
  SdoAbort remove_file();
  static std::vector<std::uint8_t> serialize(const std::vector<Record>& records);
  /// The file is good again (or gone): the corrupt-file EMCY clears.
  void file_is_good();

  ObjectDictionary& dict_;
  std::string path_;
  std::shared_ptr<spdlog::logger> log_;
  std::optional<CrashPoint> crash_;
  struct Default {
    Entry* entry;
    std::vector<std::uint8_t> value;
  };
  std::vector<Default> defaults_;  // take_defaults(): where they differ from the EntrySpec
  LocalNode* node_ = nullptr;
};

}  // namespace canopen
