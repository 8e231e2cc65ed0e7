// The parameter file of 0x1010 / 0x1011. Durability comes from the order of
// the steps, not from the file system: the new file is complete and on disk
// (fsync) before the rename makes it the file, and the rename is on disk
// (directory fsync) before "save" is answered.

#include "canopen/parameter_store.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <span>
#include <tuple>
#include <utility>
#include <vector>

namespace canopen {

namespace {

constexpr std::array<std::uint8_t, 8> kMagic = {'C', 'O', '3', '0', '1', 'P', 'A', 'R'};
constexpr std::uint16_t kFormatVersion = 1;
constexpr std::size_t kHeaderSize = 20;
constexpr std::size_t kRecordHeaderSize = 9;  // index 2, sub 1, type 2, length 4
constexpr std::size_t kCrcSize = 4;
// Far above any object dictionary's storable entries (a full 127-node OD of
// 64-bit values is under 1 MiB); a larger header is refused before reading on.
constexpr std::uint64_t kMaxPayload = 16u << 20;

std::array<std::uint32_t, 256> make_crc_table() noexcept {
  std::array<std::uint32_t, 256> table{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k)
      c = (c & 1u) != 0 ? 0xEDB8'8320u ^ (c >> 1) : c >> 1;
    table[i] = c;
  }
  return table;
}

void put(std::vector<std::uint8_t>& out, std::uint64_t v, std::size_t n) {
  const std::size_t at = out.size();
  out.resize(at + n);
  store_le(v, out.data() + at, n);
}

std::string system_error(int err) {
  return std::error_code(err, std::generic_category()).message();
}

std::string directory_of(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

enum class FileRead : std::uint8_t { Ok, Missing, Refused };

// Reads the whole parameter file, but never more than its header announces
// (bounded by kMaxPayload): a huge file is refused after 20 bytes, not read
// whole. Whatever the path names (a directory, a FIFO, a device, a file we
// may not read, one that vanishes or changes size while read) ends as
// Refused with a reason, never as an exception: the caller's drive goes on
// with its defaults (docs/FAULTS.md). O_NONBLOCK keeps open() of a FIFO
// from waiting for a writer; O_NOCTTY keeps a terminal from becoming ours.
FileRead read_bounded(const std::string& path, std::vector<std::uint8_t>& data,
                      std::string& problem) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT)
      return FileRead::Missing;
    problem = fmt::format("cannot be opened ({})", system_error(errno));
    return FileRead::Refused;
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    problem = fmt::format("cannot be examined ({})", system_error(errno));
    return FileRead::Refused;
  }
  if (!S_ISREG(st.st_mode)) {
    problem = fmt::format("is {}, not a regular file",
                          S_ISDIR(st.st_mode)    ? "a directory"
                          : S_ISFIFO(st.st_mode) ? "a FIFO"
                          : S_ISCHR(st.st_mode)  ? "a character device"
                          : S_ISBLK(st.st_mode)  ? "a block device"
                          : S_ISSOCK(st.st_mode) ? "a socket"
                                                 : "not a regular file");
    return FileRead::Refused;
  }
  // Reads exactly `n` bytes at the current offset; false on error or early end.
  const auto read_exactly = [&](std::uint8_t* out, std::size_t n) {
    std::size_t got = 0;
    while (got < n) {
      const ssize_t r = ::read(fd, out + got, n - got);
      if (r < 0 && errno == EINTR)
        continue;
      if (r < 0) {
        problem = fmt::format("cannot be read ({})", system_error(errno));
        return false;
      }
      if (r == 0) {
        problem = fmt::format("ends after {} bytes while being read (it is shorter than it said or "
                              "changed meanwhile)",
                              got);
        return false;
      }
      got += static_cast<std::size_t>(r);
    }
    return true;
  };
  const auto size = static_cast<std::uint64_t>(st.st_size);
  if (size < kHeaderSize + kCrcSize) {
    problem = fmt::format("is {} bytes long, shorter than a header", size);
    return FileRead::Refused;
  }
  data.resize(kHeaderSize);
  if (!read_exactly(data.data(), kHeaderSize))
    return FileRead::Refused;
  if (!std::equal(kMagic.begin(), kMagic.end(), data.begin())) {
    problem = "is not a parameter file (wrong magic)";
    return FileRead::Refused;
  }
  const std::uint64_t payload = load_le(data.data() + 16, 4);
  if (payload > kMaxPayload) {
    problem = fmt::format("announces {} bytes of entries, more than the {} a parameter file may "
                          "hold",
                          payload, kMaxPayload);
    return FileRead::Refused;
  }
  if (size != kHeaderSize + payload + kCrcSize) {
    problem = fmt::format("is {} bytes long, its header announces {}", size,
                          kHeaderSize + payload + kCrcSize);
    return FileRead::Refused;
  }
  data.resize(kHeaderSize + payload + kCrcSize);
  if (!read_exactly(data.data() + kHeaderSize, payload + kCrcSize))
    return FileRead::Refused;
  std::uint8_t extra = 0;
  if (::read(fd, &extra, 1) > 0) {
    problem = "grew while being read";
    return FileRead::Refused;
  }
  return FileRead::Ok;
}

/// write() until everything is written (or an error, returned as errno).
int write_all(int fd, const std::uint8_t* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR)
        continue;
      return errno;
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return 0;
}

}  // namespace

std::uint32_t crc32_ieee(std::span<const std::uint8_t> bytes) noexcept {
  static const std::array<std::uint32_t, 256> table = make_crc_table();
  std::uint32_t c = 0xFFFF'FFFFu;
  for (const std::uint8_t b : bytes)
    c = table[(c ^ b) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFF'FFFFu;
}

std::string parameter_file_name(std::uint8_t node_id) {
  return fmt::format("node-{:02}.params", node_id);
}

ParameterStore::ParameterStore(ObjectDictionary& dict, std::string file_path,
                               std::shared_ptr<spdlog::logger> log)
    : dict_(dict),
      path_(std::move(file_path)),
      log_(log ? std::move(log) : std::make_shared<spdlog::logger>("canopen.store")) {}

void ParameterStore::attach(od::CommunicationConfig& config) {
  if (!has_file())
    return;
  const auto scope_of = [](std::uint8_t sub) -> std::optional<StoreScope> {
    if (sub >= 1 && sub <= 4)
      return static_cast<StoreScope>(sub);
    return std::nullopt;
  };
  config.store_parameters = [this, scope_of](std::uint8_t sub) {
    const auto scope = scope_of(sub);
    return scope ? store(*scope) : SdoAbort::CannotBeStored;
  };
  config.restore_defaults = [this, scope_of](std::uint8_t sub) {
    const auto scope = scope_of(sub);
    return scope ? restore_defaults(*scope) : SdoAbort::CannotBeStored;
  };
}

std::vector<std::uint8_t> ParameterStore::serialize(const std::vector<Record>& records) {
  std::vector<std::uint8_t> out(kMagic.begin(), kMagic.end());
  put(out, kFormatVersion, 2);
  put(out, 0, 2);
  put(out, records.size(), 4);
  std::size_t payload = 0;
  for (const Record& r : records)
    payload += kRecordHeaderSize + r.value.size();
  put(out, payload, 4);
  for (const Record& r : records) {
    put(out, r.index, 2);
    put(out, r.sub, 1);
    put(out, static_cast<std::uint16_t>(r.type), 2);
    put(out, r.value.size(), 4);
    out.insert(out.end(), r.value.begin(), r.value.end());
  }
  put(out, crc32_ieee(out), 4);
  return out;
}

ParameterStore::ReadStatus ParameterStore::read_file(std::vector<Record>& records,
                                                     std::string& problem) const {
  records.clear();
  if (!has_file())
    return ReadStatus::NoFile;
  std::vector<std::uint8_t> data;
  switch (read_bounded(path_, data, problem)) {
    case FileRead::Missing:
      return ReadStatus::NoFile;
    case FileRead::Refused:
      return ReadStatus::Corrupt;
    case FileRead::Ok:
      break;
  }
  if (data.size() < kHeaderSize + kCrcSize) {
    problem = fmt::format("is {} bytes long, shorter than a header", data.size());
    return ReadStatus::Corrupt;
  }
  if (!std::equal(kMagic.begin(), kMagic.end(), data.begin())) {
    problem = "is not a parameter file (wrong magic)";
    return ReadStatus::Corrupt;
  }
  const auto version = static_cast<std::uint16_t>(load_le(data.data() + 8, 2));
  if (version != kFormatVersion) {
    problem = fmt::format("has format version {}, this program reads version {}", version,
                          kFormatVersion);
    return ReadStatus::Corrupt;
  }
  const std::uint64_t count = load_le(data.data() + 12, 4);
  const std::uint64_t payload = load_le(data.data() + 16, 4);
  if (kHeaderSize + payload + kCrcSize != data.size()) {
    problem = fmt::format("is {} bytes long, its header announces {}", data.size(),
                          kHeaderSize + payload + kCrcSize);
    return ReadStatus::Corrupt;
  }
  const std::size_t body = data.size() - kCrcSize;
  const auto stored_crc = static_cast<std::uint32_t>(load_le(data.data() + body, 4));
  const std::uint32_t crc = crc32_ieee(std::span<const std::uint8_t>(data.data(), body));
  if (crc != stored_crc) {
    problem = fmt::format("fails its checksum (CRC-32 0x{:08X}, stored 0x{:08X})", crc, stored_crc);
    return ReadStatus::Corrupt;
  }
  std::size_t at = kHeaderSize;
  for (std::uint64_t i = 0; i < count; ++i) {
    if (body - at < kRecordHeaderSize) {
      problem = fmt::format("entry {} of {} runs past the end", i + 1, count);
      return ReadStatus::Corrupt;
    }
    Record r{static_cast<std::uint16_t>(load_le(data.data() + at, 2)),
             data[at + 2],
             static_cast<DataType>(load_le(data.data() + at + 3, 2)),
             {}};
    const std::uint64_t length = load_le(data.data() + at + 5, 4);
    at += kRecordHeaderSize;
    if (body - at < length) {
      problem = fmt::format("entry {} of {} runs past the end", i + 1, count);
      return ReadStatus::Corrupt;
    }
    r.value.assign(data.begin() + static_cast<std::ptrdiff_t>(at),
                   data.begin() + static_cast<std::ptrdiff_t>(at + length));
    at += length;
    records.push_back(std::move(r));
  }
  if (at != body) {
    problem = fmt::format("has {} bytes after its {} entries", body - at, count);
    return ReadStatus::Corrupt;
  }
  return ReadStatus::Ok;
}

SdoAbort ParameterStore::write_file(const std::vector<Record>& records) {
  const std::vector<std::uint8_t> data = serialize(records);
  const std::string temp = path_ + ".tmp";
  const auto crash_here = [&](SaveStage stage) { return crash_ && crash_->stage == stage; };
  const auto failed = [&](const char* step, int err) {
    log_->error(
        "parameter file {}: {} failed: {}; the stored parameters are unchanged. Check that the "
        "directory "
        "exists, is writable and has space, then write \"save\" to 0x1010 again",
        path_, step, system_error(err));
    return SdoAbort::HardwareError;
  };
  const auto crashed = [&](SaveStage stage) {
    log_->warn("parameter file {}: simulated crash at stage {}", path_, static_cast<int>(stage));
    return SdoAbort::HardwareError;
  };

  if (crash_here(SaveStage::CreateTemp))
    return crashed(SaveStage::CreateTemp);
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0)
    return failed("creating the temporary file", errno);

  if (crash_here(SaveStage::Write)) {
    (void)write_all(fd, data.data(), std::min(crash_->after_bytes, data.size()));
    ::close(fd);  // the kernel closes a killed process's files
    return crashed(SaveStage::Write);
  }
  if (const int err = write_all(fd, data.data(), data.size()); err != 0) {
    ::close(fd);
    ::unlink(temp.c_str());
    return failed("writing", err);
  }
  if (crash_here(SaveStage::SyncFile)) {
    ::close(fd);
    return crashed(SaveStage::SyncFile);
  }
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    ::unlink(temp.c_str());
    return failed("fsync of the temporary file", err);
  }
  if (crash_here(SaveStage::Close)) {
    ::close(fd);
    return crashed(SaveStage::Close);
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(temp.c_str());
    return failed("closing the temporary file", err);
  }
  if (crash_here(SaveStage::Rename))
    return crashed(SaveStage::Rename);
  if (::rename(temp.c_str(), path_.c_str()) != 0) {
    const int err = errno;
    ::unlink(temp.c_str());
    return failed("renaming the temporary file over the file", err);
  }
  if (crash_here(SaveStage::SyncDirectory))
    return crashed(SaveStage::SyncDirectory);
  // The rename is durable only once the directory is on disk.
  const std::string dir = directory_of(path_);
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0)
    return failed("opening the directory to fsync it", errno);
  const int rc = ::fsync(dfd);
  const int err = errno;
  ::close(dfd);
  if (rc != 0)
    return failed("fsync of the directory", err);
  return SdoAbort::None;
}

SdoAbort ParameterStore::remove_file() {
  if (::unlink(path_.c_str()) != 0 && errno != ENOENT) {
    log_->error(
        "parameter file {}: cannot remove it ({}); check the directory's permissions, then write "
        "\"load\" "
        "to 0x1011 again",
        path_, system_error(errno));
    return SdoAbort::HardwareError;
  }
  const std::string dir = directory_of(path_);
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    (void)::fsync(dfd);
    ::close(dfd);
  }
  return SdoAbort::None;
}

void ParameterStore::take_defaults() {
  defaults_.clear();
  dict_.for_each_entry([&](const Entry& e) {
    if (!e.storable())
      return;
    const auto value = e.bytes();
    const auto spec = e.default_bytes();
    if (std::equal(value.begin(), value.end(), spec.begin(), spec.end()))
      return;
    defaults_.push_back({dict_.find(e.index(), e.sub_index()), {value.begin(), value.end()}});
  });
}

void ParameterStore::file_is_good() {
  if (node_ != nullptr && node_->emcy().is_active(kEmcyCorruptParameterFile))
    (void)node_->clear_error(kEmcyCorruptParameterFile);
}

SdoAbort ParameterStore::store(StoreScope scope) {
  if (!has_file())
    return SdoAbort::CannotBeStored;
  std::vector<Record> records;
  if (scope != StoreScope::All) {
    std::string problem;
    if (read_file(records, problem) == ReadStatus::Corrupt) {
      log_->warn("parameter file {} {}; saving scope {} alone, the other stored scopes are lost",
                 path_, problem, static_cast<int>(scope));
      records.clear();
    }
    std::erase_if(records, [&](const Record& r) { return in_scope(scope, r.index); });
  }
  dict_.for_each_entry([&](const Entry& e) {
    if (!e.storable() || !in_scope(scope, e.index()))
      return;
    records.push_back({e.index(), e.sub_index(), e.type(), {e.bytes().begin(), e.bytes().end()}});
  });
  std::sort(records.begin(), records.end(), [](const Record& a, const Record& b) {
    return std::tie(a.index, a.sub) < std::tie(b.index, b.sub);
  });
  const SdoAbort result = write_file(records);
  if (result == SdoAbort::None) {
    log_->info("parameter file {}: stored {} entries (scope {})", path_, records.size(),
               static_cast<int>(scope));
    file_is_good();
  }
  return result;
}

SdoAbort ParameterStore::restore_defaults(StoreScope scope) {
  if (!has_file())
    return SdoAbort::CannotBeStored;
  std::vector<Record> records;
  std::string problem;
  const ReadStatus status =
      scope == StoreScope::All ? ReadStatus::NoFile : read_file(records, problem);
  if (scope == StoreScope::All || status == ReadStatus::Corrupt) {
    // A corrupt file gives defaults anyway; removing it stops the warning at every start.
    const SdoAbort a = remove_file();
    if (a == SdoAbort::None) {
      log_->info("parameter file {}: removed; defaults apply from the next reset", path_);
      file_is_good();
    }
    return a;
  }
  if (status == ReadStatus::NoFile)
    return SdoAbort::None;
  std::erase_if(records, [&](const Record& r) { return in_scope(scope, r.index); });
  const SdoAbort a = records.empty() ? remove_file() : write_file(records);
  if (a == SdoAbort::None) {
    log_->info("parameter file {}: scope {} dropped; its defaults apply from the next reset", path_,
               static_cast<int>(scope));
  }
  return a;
}

LoadResult ParameterStore::load(StoreScope scope) {
  // What the storable entries of `scope` become: the defaults, then the file.
  std::vector<std::pair<Entry*, std::span<const std::uint8_t>>> image;
  dict_.for_each_entry([&](const Entry& e) {
    if (e.storable() && in_scope(scope, e.index()))
      image.emplace_back(dict_.find(e.index(), e.sub_index()), e.default_bytes());
  });
  const auto slot = [&](const Entry* entry) {
    return std::find_if(image.begin(), image.end(),
                        [&](const auto& s) { return s.first == entry; });
  };
  for (const Default& d : defaults_) {
    if (const auto s = slot(d.entry); s != image.end())
      s->second = d.value;
  }
  // Every sub-index 0 after the entries it counts (CiA 301 §7.5.2.36): a
  // mapping never names more entries than are written yet.
  const auto apply = [&] {
    for (const bool count : {false, true}) {
      for (const auto& [entry, value] : image) {
        if ((entry->sub_index() == 0) == count)
          (void)dict_.write(*entry, value, Via::Local, RunHooks::No);
      }
    }
  };

  std::vector<Record> records;
  std::string problem;
  switch (read_file(records, problem)) {
    case ReadStatus::NoFile:
      apply();
      if (has_file())
        log_->info("parameter file {} does not exist: defaults", path_);
      file_is_good();
      return {LoadStatus::NoFile};
    case ReadStatus::Corrupt:
      apply();
      log_->error(
          "parameter file {} {}: nothing of it is applied, the defaults are used. Write \"save\" "
          "to 0x1010 "
          "to store the current values again, or delete the file",
          path_, problem);
      if (node_ != nullptr) {
        (void)node_->raise_error({.code = kEmcyCorruptParameterFile});  // register: generic
      }
      return {LoadStatus::Corrupt};
    case ReadStatus::Ok:
      break;
  }
  LoadResult result{LoadStatus::Loaded};
  for (const Record& r : records) {
    if (!in_scope(scope, r.index))
      continue;
    Entry* entry = dict_.find(r.index, r.sub);
    const auto skip = [&](const std::string& why) {
      log_->warn("parameter file {}: 0x{:04X}:{:02X} skipped: {}", path_, r.index, r.sub, why);
      ++result.skipped;
    };
    if (entry == nullptr) {
      skip("the object dictionary has no such entry");
      continue;
    }
    if (entry->type() != r.type) {
      skip(fmt::format("stored as type 0x{:04X}, the entry is now {}",
                       static_cast<unsigned>(r.type), data_type_name(entry->type())));
      continue;
    }
    if (!entry->storable()) {
      skip("the entry is no longer storable");
      continue;
    }
    if (const SdoAbort a = entry->check(r.value); a != SdoAbort::None) {
      skip(fmt::format("the stored value {} is refused: {}", format_encoded(r.type, r.value),
                       meaning(a)));
      continue;
    }
    if (const auto s = slot(entry); s != image.end()) {
      s->second = r.value;
      ++result.applied;
    }
  }
  apply();
  log_->info("parameter file {}: {} entries restored, {} skipped", path_, result.applied,
             result.skipped);
  file_is_good();
  return result;
}

}  // namespace canopen
