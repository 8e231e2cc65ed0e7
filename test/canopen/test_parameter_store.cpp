// CiA 301 §7.5.2.13 / .14: store parameters (0x1010) and restore default
// parameters (0x1011) on a file: the signatures, the scopes, load() at reset,
// corrupt files, and a writer killed at every step of a save.

#include <fmt/format.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "canopen/local_node.hpp"
#include "canopen/nmt_master.hpp"
#include "canopen/od.hpp"
#include "canopen/od_communication.hpp"
#include "canopen/parameter_store.hpp"
#include "canopen/tpdo.hpp"
#include "support/test_sink.hpp"

using namespace canopen;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

/// A fresh directory under the system's temporary directory, removed at the end.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "ds402-store-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr)
      throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

std::vector<std::uint8_t> le32(std::uint32_t v) {
  return {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8),
          static_cast<std::uint8_t>(v >> 16), static_cast<std::uint8_t>(v >> 24)};
}

SdoAbort sdo_write32(ObjectDictionary& od, std::uint16_t index, std::uint8_t sub, std::uint32_t v) {
  Entry* e = nullptr;
  if (const SdoAbort a = od.lookup(index, sub, e); a != SdoAbort::None)
    return a;
  return od.write(*e, le32(v), Via::Sdo);
}

/// A node: communication objects wired to `store`, and storable entries in
/// the manufacturer (0x2000) and application (0x6000) areas. `small`: one PDO
/// each way with two mapping entries, for a short file.
void node(ObjectDictionary& od, ParameterStore& store, bool small = false) {
  od::CommunicationConfig c;
  c.node_id = 3;
  if (small) {
    c.rpdo_count = 1;
    c.tpdo_count = 1;
    c.max_mapped_objects = 2;
  }
  store.attach(c);
  od::add_communication_objects(od, c);
  od.add_var(0x2000, {.name = "Speed limit",
                      .type = DataType::Unsigned16,
                      .default_value = 1500,
                      .high_limit = 3000,
                      .storable = true});
  od.add_var(0x2001, {.name = "Label",
                      .type = DataType::VisibleString,
                      .default_value = "axis",
                      .storable = true});
  od.add_var(0x2002, {.name = "Not stored", .type = DataType::Unsigned32, .default_value = 7});
  od.add_var(0x6060, {.name = "Modes of operation", .type = DataType::Integer8, .storable = true});
}

/// What a save covers, set to values that differ from the defaults: generation k >= 0.
void change(ObjectDictionary& od, int k) {
  (void)od.set(0x1017, 0, static_cast<std::uint16_t>(100 + k));
  (void)od.set(0x1800, 2, static_cast<std::uint8_t>(k % 200));
  (void)od.set(0x2000, 0, static_cast<std::uint16_t>(1000 + k % 2000));
  (void)od.set(0x2001, 0, fmt::format("axis {}", k));
  (void)od.set(0x6060, 0, static_cast<std::int8_t>(k % 100));
}

/// Which change() the dictionary holds: k, or -1 for the defaults, or -2 for a mix of generations.
int generation(const ObjectDictionary& od) {
  const int k = static_cast<int>(od.get<std::uint16_t>(0x1017, 0)) - 100;
  const bool consistent =
      k < 0 ? (od.get<std::uint16_t>(0x1017, 0) == 0 && od.get<std::uint16_t>(0x2000, 0) == 1500 &&
               od.get<std::string>(0x2001, 0) == "axis" && od.get<std::int8_t>(0x6060, 0) == 0 &&
               od.get<std::uint8_t>(0x1800, 2) == 0xFF)
            : (od.get<std::uint16_t>(0x2000, 0) == 1000 + k % 2000 &&
               od.get<std::string>(0x2001, 0) == fmt::format("axis {}", k) &&
               od.get<std::int8_t>(0x6060, 0) == k % 100 &&
               od.get<std::uint8_t>(0x1800, 2) == k % 200);
  if (!consistent)
    return -2;
  return k < 0 ? -1 : k;
}

/// Loads `path` into a fresh node and tells which generation it holds.
std::pair<LoadStatus, int> load_fresh(const fs::path& path, bool small = false) {
  ObjectDictionary od;
  ParameterStore store(od, path.string(), test_support::null_logger());
  node(od, store, small);
  const LoadResult r = store.load();
  return {r.status, generation(od)};
}

/// Saves generation `k` of a fresh node to `path`, as a device that ran before would have.
void save_generation(const fs::path& path, int k) {
  ObjectDictionary od;
  ParameterStore store(od, path.string(), test_support::null_logger());
  node(od, store);
  change(od, k);
  REQUIRE(store.store(StoreScope::All) == SdoAbort::None);
}

std::vector<std::uint8_t> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& p, const std::vector<std::uint8_t>& b) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

}  // namespace

TEST_CASE("Parameter file checksum is CRC-32 (IEEE 802.3)", "[storage]") {
  const std::string check = "123456789";
  CHECK(crc32_ieee({reinterpret_cast<const std::uint8_t*>(check.data()), check.size()}) ==
        0xCBF4'3926u);
  CHECK(crc32_ieee({}) == 0u);
}

TEST_CASE("CiA 301 §7.5.2.13: save (0x65766173) to 0x1010:1 stores, load() at power-on restores",
          "[storage]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  {
    ObjectDictionary od;
    auto [log, sink] = test_support::capturing_logger();
    ParameterStore store(od, file.string(), log);
    node(od, store);
    for (std::uint8_t s = 1; s <= 4; ++s)
      CHECK(od.get<std::uint32_t>(0x1010, s) == 1);  // bit 0: saves on command
    CHECK(store.load().status == LoadStatus::NoFile);
    change(od, 5);
    (void)od.set(0x2002, 0, std::uint32_t{99});
    CHECK(sdo_write32(od, 0x1010, 1, od::kSignatureSave) == SdoAbort::None);
    CHECK(od.get<std::uint32_t>(0x1010, 1) == 1);  // the signature is not stored as a value
    CHECK(fs::exists(file));
    CHECK_FALSE(fs::exists(file.string() + ".tmp"));
    CHECK(sink->contains(file.string()));
  }
  ObjectDictionary od;
  ParameterStore store(od, file.string(), test_support::null_logger());
  node(od, store);
  CHECK(generation(od) == -1);
  const LoadResult r = store.load();
  CHECK(r.status == LoadStatus::Loaded);
  CHECK(r.skipped == 0);
  CHECK(generation(od) == 5);
  CHECK(od.get<std::uint32_t>(0x2002, 0) == 7);  // not storable: not stored
}

TEST_CASE("CiA 301 §7.5.2.13: a wrong signature aborts 0x08000020 and stores nothing",
          "[storage]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  ObjectDictionary od;
  ParameterStore store(od, file.string(), test_support::null_logger());
  node(od, store);
  CHECK(sdo_write32(od, 0x1010, 1, 0x6576'6174) == SdoAbort::CannotBeStored);
  CHECK(sdo_write32(od, 0x1010, 1, od::kSignatureLoad) == SdoAbort::CannotBeStored);
  CHECK(sdo_write32(od, 0x1011, 1, od::kSignatureSave) == SdoAbort::CannotBeStored);
  CHECK_FALSE(fs::exists(file));
}

TEST_CASE("CiA 301 §7.5.2.13: sub-indices 2, 3 and 4 store their area and keep the others",
          "[storage]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  ObjectDictionary od;
  ParameterStore store(od, file.string(), test_support::null_logger());
  node(od, store);
  change(od, 1);
  CHECK(sdo_write32(od, 0x1010, 2, od::kSignatureSave) == SdoAbort::None);  // communication only

  const auto loaded = [&] {
    ObjectDictionary fresh;
    ParameterStore s(fresh, file.string(), test_support::null_logger());
    node(fresh, s);
    REQUIRE(s.load().status == LoadStatus::Loaded);
    return std::tuple{fresh.get<std::uint16_t>(0x1017, 0), fresh.get<std::uint16_t>(0x2000, 0),
                      fresh.get<std::int8_t>(0x6060, 0)};
  };
  CHECK(loaded() == std::tuple{std::uint16_t{101}, std::uint16_t{1500}, std::int8_t{0}});

  change(od, 2);
  CHECK(sdo_write32(od, 0x1010, 3, od::kSignatureSave) == SdoAbort::None);  // application: 0x6000..
  CHECK(loaded() == std::tuple{std::uint16_t{101}, std::uint16_t{1500}, std::int8_t{2}});

  CHECK(sdo_write32(od, 0x1010, 4, od::kSignatureSave) ==
        SdoAbort::None);  // manufacturer: 0x2000..0x5FFF
  CHECK(loaded() == std::tuple{std::uint16_t{101}, std::uint16_t{1002}, std::int8_t{2}});
  CHECK(sdo_write32(od, 0x1010, 5, od::kSignatureSave) == SdoAbort::SubIndexDoesNotExist);

  CHECK(sdo_write32(od, 0x1011, 4, od::kSignatureLoad) == SdoAbort::None);  // manufacturer defaults
  CHECK(loaded() == std::tuple{std::uint16_t{101}, std::uint16_t{1500}, std::int8_t{2}});

  // load(scope), as at reset communication: only that area goes back to what is stored.
  change(od, 9);
  CHECK(store.load(StoreScope::Communication).status == LoadStatus::Loaded);
  CHECK(od.get<std::uint16_t>(0x1017, 0) == 101);
  CHECK(od.get<std::uint16_t>(0x2000, 0) == 1009);
}

TEST_CASE(
    "CiA 301 §7.5.2.14: load (0x64616F6C) to 0x1011 gives the defaults at the next reset, not "
    "before",
    "[storage]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  ObjectDictionary od;
  ParameterStore store(od, file.string(), test_support::null_logger());
  node(od, store);
  for (std::uint8_t s = 1; s <= 4; ++s)
    CHECK(od.get<std::uint32_t>(0x1011, s) == 1);  // bit 0: restores on command
  change(od, 4);
  REQUIRE(sdo_write32(od, 0x1010, 1, od::kSignatureSave) == SdoAbort::None);

  SECTION("sub-index 1: everything") {
    CHECK(sdo_write32(od, 0x1011, 1, od::kSignatureLoad) == SdoAbort::None);
    CHECK(generation(od) == 4);  // unchanged until the reset
    CHECK_FALSE(fs::exists(file));
    CHECK(store.load().status == LoadStatus::NoFile);  // the reset
    CHECK(generation(od) == -1);
  }
  SECTION("sub-index 2: the communication parameters only") {
    CHECK(sdo_write32(od, 0x1011, 2, od::kSignatureLoad) == SdoAbort::None);
    CHECK(store.load().status == LoadStatus::Loaded);
    CHECK(od.get<std::uint16_t>(0x1017, 0) == 0);
    CHECK(od.get<std::uint8_t>(0x1800, 2) == 0xFF);
    CHECK(od.get<std::uint16_t>(0x2000, 0) == 1004);
    CHECK(od.get<std::int8_t>(0x6060, 0) == 4);
    // Dropping the rest as well leaves no file.
    CHECK(store.restore_defaults(StoreScope::Manufacturer) == SdoAbort::None);
    CHECK(store.restore_defaults(StoreScope::Application) == SdoAbort::None);
    CHECK_FALSE(fs::exists(file));
  }
  SECTION("nothing stored: nothing to do") {
    fs::remove(file);
    CHECK(sdo_write32(od, 0x1011, 3, od::kSignatureLoad) == SdoAbort::None);
    CHECK_FALSE(fs::exists(file));
  }
}

TEST_CASE("A corrupt parameter file is reported and ignored - the defaults stay", "[storage]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  save_generation(file, 3);
  const std::vector<std::uint8_t> good = read_bytes(file);
  REQUIRE(good.size() > 24);

  const auto expect_corrupt = [&](const std::vector<std::uint8_t>& bytes,
                                  const std::string& reason) {
    write_bytes(file, bytes);
    ObjectDictionary od;
    auto [log, sink] = test_support::capturing_logger();
    ParameterStore store(od, file.string(), log);
    node(od, store);
    change(od, 8);  // load() must put these back to the defaults, not leave them
    const LoadResult r = store.load();
    CHECK(r.status == LoadStatus::Corrupt);
    CHECK(r.applied == 0);
    CHECK(generation(od) == -1);
    CHECK(sink->contains(file.string(), spdlog::level::err));
    CHECK(sink->contains(reason, spdlog::level::err));
    CHECK(sink->contains("Write \"save\" to 0x1010", spdlog::level::err));
  };

  for (const std::size_t at : {std::size_t{0}, std::size_t{9}, std::size_t{17}, std::size_t{22},
                               good.size() / 2, good.size() - 5, good.size() - 1}) {
    INFO("byte " << at << " flipped");
    std::vector<std::uint8_t> bad = good;
    bad[at] ^= 0x01;
    expect_corrupt(bad,
                   at == 0 ? "wrong magic"
                           : (at == 9 ? "format version" : (at == 17 ? "bytes long" : "checksum")));
  }
  for (const std::size_t size : {std::size_t{0}, std::size_t{10}, good.size() - 1}) {
    INFO("truncated to " << size);
    expect_corrupt(
        std::vector<std::uint8_t>(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(size)),
        size < 24 ? "shorter than a header" : "bytes long");
  }
  // A future format version, with a correct checksum.
  std::vector<std::uint8_t> future = good;
  REQUIRE(future.size() == good.size());
  future[8] = 2;
  const std::uint32_t crc = crc32_ieee({future.data(), future.size() - 4});
  for (int i = 0; i < 4; ++i)
    future[future.size() - 4 + static_cast<std::size_t>(i)] =
        static_cast<std::uint8_t>(crc >> (8 * i));
  expect_corrupt(future, "has format version 2, this program reads version 1");

  // "load" to 0x1011 removes a corrupt file, so it is not reported at every start.
  write_bytes(file, future);
  ObjectDictionary od;
  ParameterStore store(od, file.string(), test_support::null_logger());
  node(od, store);
  CHECK(store.restore_defaults(StoreScope::Communication) == SdoAbort::None);
  CHECK_FALSE(fs::exists(file));
}

TEST_CASE("Entries the dictionary no longer has, or whose type or limits changed, are skipped",
          "[storage]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  {
    ObjectDictionary od;
    ParameterStore store(od, file.string(), test_support::null_logger());
    od.add_var(0x2000, {.name = "Gone", .type = DataType::Unsigned16, .storable = true});
    od.add_var(
        0x2001,
        {.name = "Retyped", .type = DataType::Unsigned32, .default_value = 5, .storable = true});
    od.add_var(
        0x2002,
        {.name = "Narrowed", .type = DataType::Unsigned8, .default_value = 200, .storable = true});
    od.add_var(
        0x2003,
        {.name = "Kept", .type = DataType::Integer16, .default_value = -300, .storable = true});
    REQUIRE(store.store(StoreScope::All) == SdoAbort::None);
  }
  ObjectDictionary od;
  auto [log, sink] = test_support::capturing_logger();
  ParameterStore store(od, file.string(), log);
  od.add_var(
      0x2001,
      {.name = "Retyped", .type = DataType::Unsigned16, .default_value = 1, .storable = true});
  od.add_var(0x2002, {.name = "Narrowed",
                      .type = DataType::Unsigned8,
                      .default_value = 1,
                      .high_limit = 100,
                      .storable = true});
  od.add_var(0x2003, {.name = "Kept", .type = DataType::Integer16, .storable = true});
  const LoadResult r = store.load();
  CHECK(r.status == LoadStatus::Loaded);
  CHECK(r.applied == 1);
  CHECK(r.skipped == 3);
  CHECK(od.get<std::int16_t>(0x2003, 0) == -300);
  CHECK(od.get<std::uint16_t>(0x2001, 0) == 1);
  CHECK(od.get<std::uint8_t>(0x2002, 0) == 1);
  CHECK(sink->contains("0x2000:00 skipped: the object dictionary has no such entry"));
  CHECK(sink->contains("0x2001:00 skipped: stored as type 0x0007, the entry is now UNSIGNED16"));
  CHECK(sink->contains("0x2002:00 skipped: the stored value 0xC8 (200) is refused"));
}

TEST_CASE("A save that cannot write aborts 0x06060000 and says what to check", "[storage]") {
  TempDir dir;
  const fs::path file = dir / "missing-directory" / "node3.par";
  ObjectDictionary od;
  auto [log, sink] = test_support::capturing_logger();
  ParameterStore store(od, file.string(), log);
  node(od, store);
  CHECK(sdo_write32(od, 0x1010, 1, od::kSignatureSave) == SdoAbort::HardwareError);
  CHECK(sink->contains(file.string(), spdlog::level::err));
  CHECK(sink->contains("Check that the directory exists", spdlog::level::err));
  CHECK(store.load().status == LoadStatus::NoFile);
}

TEST_CASE("A save killed at any step leaves the old or the new file, never a torn one",
          "[storage]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  ObjectDictionary od;
  ParameterStore store(od, file.string(), test_support::null_logger());
  node(od, store, true);

  // The size of a file, to crash after every byte of it.
  change(od, 1);
  REQUIRE(store.store(StoreScope::All) == SdoAbort::None);
  const std::size_t size = read_bytes(file).size();

  int stored = 1;  // the generation the file holds
  int k = 1;
  int old_seen = 0, new_seen = 0;
  const auto crash_then_check = [&](ParameterStore::CrashPoint point, bool expect_new) {
    ++k;
    change(od, k);
    store.simulate_crash(point);
    CHECK(store.store(StoreScope::All) == SdoAbort::HardwareError);
    store.simulate_crash(std::nullopt);
    const auto [status, gen] = load_fresh(file, true);
    CHECK(status == LoadStatus::Loaded);
    CHECK(gen == (expect_new ? k : stored));
    if (gen == k) {
      ++new_seen;
      stored = k;
    } else if (gen == stored) {
      ++old_seen;
    }
  };
  crash_then_check({SaveStage::CreateTemp}, false);
  for (std::size_t n = 0; n <= size; ++n) {
    INFO("crash after " << n << " of " << size << " bytes");
    crash_then_check({SaveStage::Write, n}, false);
  }
  crash_then_check({SaveStage::SyncFile}, false);
  crash_then_check({SaveStage::Close}, false);
  crash_then_check({SaveStage::Rename}, false);
  crash_then_check({SaveStage::SyncDirectory}, true);  // renamed: the new file is the file
  CHECK(old_seen == static_cast<int>(size) + 5);
  CHECK(new_seen == 1);
  // The next save succeeds over the temporary file a crash left.
  REQUIRE(fs::exists(file.string() + ".tmp") == false);  // the last crash was after the rename
  store.simulate_crash(ParameterStore::CrashPoint{SaveStage::Close});
  ++k;
  change(od, k);
  CHECK(store.store(StoreScope::All) == SdoAbort::HardwareError);
  CHECK(fs::exists(file.string() + ".tmp"));
  store.simulate_crash(std::nullopt);
  CHECK(store.store(StoreScope::All) == SdoAbort::None);
  CHECK(load_fresh(file, true).second == k);
  CHECK_FALSE(fs::exists(file.string() + ".tmp"));

  // With no old file, a crash before the rename leaves no file, not a torn one.
  fs::remove(file);
  change(od, 50);
  store.simulate_crash(ParameterStore::CrashPoint{SaveStage::Write, size / 2});
  CHECK(store.store(StoreScope::All) == SdoAbort::HardwareError);
  CHECK(load_fresh(file, true).first == LoadStatus::NoFile);
}

TEST_CASE("A saving process killed with SIGKILL at random moments leaves the old or the new file",
          "[storage]") {
  // A child saves generation after generation and reports each completed save
  // through a pipe; the parent kills it with SIGKILL at a random moment of a
  // later save. Whatever the moment, the file holds the last reported
  // generation (the old file) or the one after it (the save in progress got
  // as far as the rename): never a mix, never defaults, never unreadable.
  TempDir dir;
  const fs::path file = dir / "node3.par";
  const std::uint32_t seed = 301;
  INFO("seed " << seed);
  std::mt19937 random(seed);
  // A 256 KiB entry makes each write take long enough that some kills land
  // inside one (a writer without the temporary file would leave it torn).
  const auto big_node = [](ObjectDictionary& od, ParameterStore& store) {
    node(od, store, true);
    od.add_var(0x2010, {.name = "Recording", .type = DataType::VisibleString, .storable = true});
  };
  const auto big_value = [](int k) {
    return fmt::format("{:08}", k) + std::string(256 * 1024, static_cast<char>('a' + k % 26));
  };
  const auto load_big = [&] {
    ObjectDictionary od;
    ParameterStore store(od, file.string(), test_support::null_logger());
    big_node(od, store);
    const LoadStatus status = store.load().status;
    int gen = generation(od);
    if (gen >= 0 && od.get<std::string>(0x2010, 0) != big_value(gen))
      gen = -2;  // a mix of generations
    return std::pair{status, gen};
  };
  // A spin of 0..kMaxSpin iterations after the first report moves the kill
  // across the steps of a save (create, write, fsync, rename, fsync); it is
  // jitter for the moment of the kill, not a wait for anything.
  constexpr std::uint32_t kMaxSpin = 3'000'000;
  constexpr int kRounds = 150;
  int stored = 0;  // the generation the file holds (0: no file yet)
  int old_seen = 0, new_seen = 0;
  for (int round = 0; round < kRounds; ++round) {
    const std::uint32_t spin = std::uniform_int_distribution<std::uint32_t>(0, kMaxSpin)(random);
    int pipe_fd[2];
    REQUIRE(::pipe(pipe_fd) == 0);
    const pid_t child = ::fork();
    REQUIRE(child >= 0);
    if (child == 0) {
      // Bounded, should the parent never kill it.
      ::close(pipe_fd[0]);
      ObjectDictionary od;
      ParameterStore store(od, file.string(), test_support::null_logger());
      big_node(od, store);
      (void)store.load();
      for (int k = std::max(generation(od), 0) + 1; k < 100'000; ++k) {
        change(od, k);
        (void)od.set(0x2010, 0, big_value(k));
        if (store.store(StoreScope::All) != SdoAbort::None)
          ::_exit(2);
        if (::write(pipe_fd[1], &k, sizeof k) != sizeof k)
          ::_exit(3);  // atomic: below PIPE_BUF
      }
      ::_exit(0);
    }
    ::close(pipe_fd[1]);
    int first = 0;
    REQUIRE(::read(pipe_fd[0], &first, sizeof first) == sizeof first);
    volatile std::uint32_t spun = 0;  // volatile: the loop is not optimised away
    for (std::uint32_t i = 0; i < spin; ++i)
      spun = i;
    (void)spun;
    ::kill(child, SIGKILL);
    int status = 0;
    REQUIRE(::waitpid(child, &status, 0) == child);
    // Every save reported before the kill is still in the pipe.
    int last = first;
    for (int k = 0; ::read(pipe_fd[0], &k, sizeof k) == sizeof k;)
      last = k;
    ::close(pipe_fd[0]);
    INFO("round " << round << ", spin " << spin << ": generations " << first << ".." << last
                  << " saved before the kill");
    REQUIRE(WIFSIGNALED(status));
    REQUIRE(WTERMSIG(status) == SIGKILL);
    REQUIRE(first == stored + 1);  // the child went on from what the file held
    const auto [load_status, gen] = load_big();
    CHECK(load_status == LoadStatus::Loaded);
    CHECK((gen == last || gen == last + 1));
    if (gen == last)
      ++old_seen;
    if (gen == last + 1)
      ++new_seen;
    stored = std::max(gen, last);  // after a failed check, go on from what was saved
  }
  // Both outcomes are the point; say how often each came up.
  INFO("old file " << old_seen << " times, new file " << new_seen << " times");
  CHECK(old_seen + new_seen == kRounds);
}

TEST_CASE("take_defaults: a device's factory settings are what load() and 0x1011 give back",
          "[storage]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  ObjectDictionary od;
  ParameterStore store(od, file.string(), test_support::null_logger());
  node(od, store);
  // The firmware's factory settings, written once the dictionary is built.
  (void)od.set(0x2000, 0, std::uint16_t{2500});
  (void)od.set(0x1A00, 1, std::uint32_t{0x2000'0010});
  (void)od.set(0x1A00, 0, std::uint8_t{1});
  store.take_defaults();

  change(od, 6);
  (void)od.set(0x1A00, 0, std::uint8_t{0});
  CHECK(store.load().status == LoadStatus::NoFile);
  CHECK(od.get<std::uint16_t>(0x2000, 0) == 2500);  // the factory value, not the EntrySpec's 1500
  CHECK(od.get<std::uint8_t>(0x1A00, 0) == 1);
  CHECK(od.get<std::uint32_t>(0x1A00, 1) == 0x2000'0010u);
  CHECK(od.get<std::uint16_t>(0x1017, 0) == 0);  // no factory value: the EntrySpec default

  change(od, 7);
  REQUIRE(sdo_write32(od, 0x1010, 1, od::kSignatureSave) == SdoAbort::None);
  CHECK(store.load().status == LoadStatus::Loaded);
  CHECK(od.get<std::uint16_t>(0x2000, 0) == 1007);
  REQUIRE(sdo_write32(od, 0x1011, 1, od::kSignatureLoad) == SdoAbort::None);
  CHECK(store.load().status == LoadStatus::NoFile);
  CHECK(od.get<std::uint16_t>(0x2000, 0) == 2500);
  CHECK(od.get<std::uint8_t>(0x1A00, 0) == 1);
}

TEST_CASE(
    "A store without a file: 0x1010 and 0x1011 read 0 and abort 0x08000020, load() gives the "
    "defaults",
    "[storage]") {
  ObjectDictionary od;
  auto [log, sink] = test_support::capturing_logger();
  ParameterStore store(od, "", log);
  node(od, store);
  CHECK_FALSE(store.has_file());
  for (std::uint8_t s = 1; s <= 4; ++s) {
    INFO("sub-index " << int{s});
    CHECK(od.get<std::uint32_t>(0x1010, s) == 0);
    CHECK(od.get<std::uint32_t>(0x1011, s) == 0);
    CHECK(sdo_write32(od, 0x1010, s, od::kSignatureSave) == SdoAbort::CannotBeStored);
    CHECK(sdo_write32(od, 0x1011, s, od::kSignatureLoad) == SdoAbort::CannotBeStored);
  }
  CHECK(store.store(StoreScope::All) == SdoAbort::CannotBeStored);
  (void)od.set(0x2000, 0, std::uint16_t{2222});
  store.take_defaults();
  change(od, 3);
  CHECK(store.load().status == LoadStatus::NoFile);
  CHECK(od.get<std::uint16_t>(0x2000, 0) == 2222);
  CHECK(od.get<std::uint16_t>(0x1017, 0) == 0);
  CHECK(sink->lines().empty());  // nothing to report: no file is expected
}

TEST_CASE(
    "load() writes each mapping count after its entries, so a PDO engine never sees a bad mapping",
    "[storage][pdo]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  ObjectDictionary od;
  ParameterStore store(od, file.string(), test_support::null_logger());
  node(od, store);
  od.add_var(0x2003, {.name = "mapped", .type = DataType::Unsigned32, .pdo_mappable = true});
  auto [log, sink] = test_support::capturing_logger();
  Tpdo tpdo(od, 1, log);
  (void)od.set(0x1A00, 1, std::uint32_t{0x2003'0020});
  (void)od.set(0x1A00, 2, std::uint32_t{0x2003'0020});
  (void)od.set(0x1A00, 0, std::uint8_t{2});
  REQUIRE(store.store(StoreScope::All) == SdoAbort::None);
  // As after a reset: the mapping back at its defaults (count 0, entries 0).
  for (std::uint8_t s = 0; s <= 2; ++s) {
    Entry& e = od.at(0x1A00, s);
    (void)od.write(e, e.default_bytes(), Via::Local, RunHooks::No);
  }
  REQUIRE(tpdo.length() == 0);
  CHECK(store.load(ResetKind::Communication).status == LoadStatus::Loaded);
  CHECK(tpdo.length() == 8);
  CHECK_FALSE(sink->contains("does not resolve"));
  CHECK(sink->lines().empty());
}

TEST_CASE("A corrupt parameter file at reset is an EMCY 0x6300 and a log line - a save clears it",
          "[storage][emcy]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  save_generation(file, 2);
  std::vector<std::uint8_t> bytes = read_bytes(file);
  bytes[bytes.size() / 2] ^= 0x40;
  write_bytes(file, bytes);

  ObjectDictionary od;
  auto [log, sink] = test_support::capturing_logger();
  ParameterStore store(od, file.string(), log);
  node(od, store);
  LocalNode local(od, 3, test_support::null_logger());
  store.report_through(local);
  std::vector<LoadStatus> loads;
  local.on_reset([&](ResetKind kind) { loads.push_back(store.load(kind).status); });
  const TimePoint t0{};
  FrameQueue out;
  local.start(t0, out);
  local.on_time(t0, out);  // pre-operational: the EMCY queued during the reset goes
  REQUIRE(loads == std::vector<LoadStatus>{LoadStatus::Corrupt});
  CHECK(sink->contains("fails its checksum", spdlog::level::err));
  CHECK(generation(od) == -1);  // the defaults
  // Boot-up, then EMCY 0x6300 "data set", error register 0x01 (generic).
  REQUIRE(out.frames.size() == 2);
  CHECK(out.frames[0] == Frame::make(0x703, {0x00}));
  CHECK(out.frames[1] == Frame::make(0x083, {0x00, 0x63, 0x01, 0, 0, 0, 0, 0}));
  CHECK(od.get<std::uint8_t>(0x1001, 0) == 0x01);
  CHECK(od.get<std::uint32_t>(0x1003, 1) == 0x6300u);

  // A reset that still finds it corrupt logs it again; the error stays active.
  out.frames.clear();
  local.on_frame(make_nmt_command_frame(NmtCommand::ResetCommunication, 3), t0 + 1ms, out);
  local.on_time(t0 + 1ms, out);
  CHECK(loads.back() == LoadStatus::Corrupt);
  CHECK(local.emcy().is_active(EmcyCode::DataSet));

  // "save" to 0x1010 writes a good file: the error is reset (EMCY 0x0000).
  out.frames.clear();
  change(od, 5);
  local.on_frame(Frame::make(0x603, {0x23, 0x10, 0x10, 0x01, 's', 'a', 'v', 'e'}), t0 + 2ms, out);
  local.on_time(t0 + 2ms, out);
  const auto sent = [&](const Frame& f) {
    return std::find(out.frames.begin(), out.frames.end(), f) != out.frames.end();
  };
  CHECK(out.frames.size() == 2);
  CHECK(sent(Frame::make(0x583, {0x60, 0x10, 0x10, 0x01, 0, 0, 0, 0})));  // download response
  CHECK(sent(Frame::make(0x083, {0x00, 0x00, 0x00, 0, 0, 0, 0, 0})));     // error reset
  CHECK(od.get<std::uint8_t>(0x1001, 0) == 0x00);
  local.on_frame(make_nmt_command_frame(NmtCommand::ResetNode, 3), t0 + 3ms, out);
  CHECK(loads.back() == LoadStatus::Loaded);
  CHECK(generation(od) == 5);
}

TEST_CASE("A parameter file that is a directory, FIFO, device or huge is refused unread - defaults, EMCY 0x6300",
          "[storage][emcy]") {
  TempDir dir;
  const fs::path file = dir / "node3.par";
  // `replaceable`: a save renames a good file over it (everything but a directory).
  const auto expect_refused = [&](const std::string& reason, bool replaceable = true) {
    ObjectDictionary od;
    auto [log, sink] = test_support::capturing_logger();
    ParameterStore store(od, file.string(), log);
    node(od, store);
    LocalNode local(od, 3, test_support::null_logger());
    store.report_through(local);
    std::vector<LoadStatus> loads;
    local.on_reset([&](ResetKind kind) { loads.push_back(store.load(kind).status); });
    change(od, 8);
    FrameQueue out;
    local.start(TimePoint{}, out);  // power-on: must not throw, whatever the path names
    local.on_time(TimePoint{}, out);
    CHECK(loads == std::vector<LoadStatus>{LoadStatus::Corrupt});
    CHECK(generation(od) == -1);
    CHECK(sink->contains(reason, spdlog::level::err));
    CHECK(local.emcy().is_active(EmcyCode::DataSet));
    // An NMT reset node finds it again: logged, no exception, the drive answers on.
    local.on_frame(make_nmt_command_frame(NmtCommand::ResetNode, 3), TimePoint{} + 1ms, out);
    CHECK(loads.size() == 2);
    CHECK(loads.back() == LoadStatus::Corrupt);
    if (replaceable) {
      // "save" puts a good file in its place (rename), and the next reset loads it.
      change(od, 4);
      CHECK(store.store(StoreScope::All) == SdoAbort::None);
      CHECK(fs::is_regular_file(fs::symlink_status(file)));
      change(od, 9);
      local.on_frame(make_nmt_command_frame(NmtCommand::ResetNode, 3), TimePoint{} + 2ms, out);
      CHECK(loads.back() == LoadStatus::Loaded);
      CHECK(generation(od) == 4);
    } else {
      // A directory cannot be replaced: the save aborts and leaves it as it was.
      CHECK(store.store(StoreScope::All) != SdoAbort::None);
    }
  };

  SECTION("a directory") {
    fs::create_directory(file);
    expect_refused("is a directory, not a regular file", false);
    CHECK(fs::is_directory(file));
  }
  SECTION("a FIFO (open must not wait for a writer)") {
    REQUIRE(::mkfifo(file.c_str(), 0600) == 0);
    expect_refused("is a FIFO, not a regular file");
  }
  SECTION("a character device, through a symbolic link") {
    fs::create_symlink("/dev/zero", file);
    expect_refused("is a character device, not a regular file");
  }
  SECTION("a huge file: refused on its header, not read whole") {
    // A good magic and a header announcing 200 MB of entries; the file is sparse.
    save_generation(file, 1);
    std::vector<std::uint8_t> bytes = read_bytes(file);
    const std::uint32_t payload = 200u << 20;
    for (int i = 0; i < 4; ++i)
      bytes[16 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(payload >> (8 * i));
    bytes.resize(24);
    write_bytes(file, bytes);
    fs::resize_file(file, 20 + std::uintmax_t{payload} + 4);
    expect_refused("more than the 16777216 a parameter file may hold");
  }
  SECTION("a huge file whose header is small") {
    save_generation(file, 1);
    fs::resize_file(file, std::uintmax_t{300} << 20);
    expect_refused("its header announces");
  }
  if (::geteuid() != 0) {
    SECTION("a file the process may not read") {
      save_generation(file, 1);
      fs::permissions(file, fs::perms::none);
      expect_refused("cannot be opened");
    }
  }
}
