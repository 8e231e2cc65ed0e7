#include "study/shard.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cstdlib>
#include <fstream>
#include <array>
#include <nlohmann/json.hpp>
#include <sstream>
#include <system_error>

#include "config/read_file.hpp"
#include "config/version.hpp"
#include "study/study_rows.hpp"

namespace study {

namespace {

using Json = nlohmann::ordered_json;

constexpr std::uint64_t kFnvOffsetBasis = 0xCBF2'9CE4'8422'2325ULL;  // FNV-1a 64-bit
constexpr std::uint64_t kFnvPrime = 0x0000'0100'0000'01B3ULL;

std::uint64_t fnv1a64(std::string_view bytes, std::uint64_t hash = kFnvOffsetBasis) {
  for (const char c : bytes) {
    hash ^= static_cast<unsigned char>(c);
    hash *= kFnvPrime;
  }
  return hash;
}

std::optional<int> whole_number(std::string_view text) {
  int value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec != std::errc{} || end != text.data() + text.size())
    return std::nullopt;
  return value;
}

std::int64_t nanoseconds(canopen::Duration d) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(d).count();
}

Json study_json(const StudyOptions& o) {
  Json types = Json::array();
  for (const emulator::SwitchType t : o.switch_types)
    types.push_back(std::string(emulator::to_string(t)));
  Json strategies = Json::array();
  for (const Strategy s : o.strategies)
    strategies.push_back(std::string(to_string(s)));
  return {{"cycles", o.cycles},
          {"switch_types", types},
          {"strategies", strategies},
          {"start_min_deg", o.start_min_deg},
          {"start_max_deg", o.start_max_deg},
          {"min_wake_interval_ns", nanoseconds(o.min_wake_interval)}};
}

Json hazard_json(const HazardOptions& o) {
  return {{"node", o.node},
          {"switch_type", std::string(emulator::to_string(o.switch_type))},
          {"steps", o.steps},
          {"distances_counts", o.distances_counts},
          {"homings", o.homings},
          {"seed", o.seed},
          {"start_min_deg", o.start_min_deg},
          {"start_max_deg", o.start_max_deg},
          {"min_wake_interval_ns", nanoseconds(o.min_wake_interval)}};
}

Json range_json(const IndexRange& r) { return Json::array({r.begin, r.end}); }

IndexRange range_of(const Json& j) {
  return IndexRange{j.at(0).get<int>(), j.at(1).get<int>()};
}

emulator::SwitchType switch_type_of(const Json& j) {
  const auto name = j.get<std::string>();
  const auto t = parse_switch_type(name);
  if (!t)
    throw ShardError(fmt::format("'{}' is not a switch type", name));
  return *t;
}

StudyOptions study_of(const Json& j) {
  StudyOptions o;
  o.cycles = j.at("cycles").get<int>();
  o.switch_types.clear();
  for (const Json& t : j.at("switch_types"))
    o.switch_types.push_back(switch_type_of(t));
  o.strategies.clear();
  for (const Json& s : j.at("strategies")) {
    const auto name = s.get<std::string>();
    const auto strategy = parse_strategy(name);
    if (!strategy)
      throw ShardError(fmt::format("'{}' is not a strategy", name));
    o.strategies.push_back(*strategy);
  }
  o.start_min_deg = j.at("start_min_deg").get<double>();
  o.start_max_deg = j.at("start_max_deg").get<double>();
  o.min_wake_interval = std::chrono::nanoseconds(j.at("min_wake_interval_ns").get<std::int64_t>());
  return o;
}

HazardOptions hazard_of(const Json& j) {
  HazardOptions o;
  o.node = j.at("node").get<std::uint8_t>();
  o.switch_type = switch_type_of(j.at("switch_type"));
  o.steps = j.at("steps").get<int>();
  o.distances_counts = j.at("distances_counts").get<std::vector<double>>();
  o.homings = j.at("homings").get<int>();
  o.seed = j.at("seed").get<std::uint64_t>();
  o.start_min_deg = j.at("start_min_deg").get<double>();
  o.start_max_deg = j.at("start_max_deg").get<double>();
  o.min_wake_interval = std::chrono::nanoseconds(j.at("min_wake_interval_ns").get<std::int64_t>());
  return o;
}

// A manifest or the copied robot.toml of a folder that may not be ours:
// bounded, and refused unless a regular file.
std::string read_file(const std::filesystem::path& file) {
  std::string bytes;
  std::string why;
  if (!config::read_regular_file(file, config::kMaxConfigFileBytes, bytes, why)) {
    throw ShardError(
        fmt::format("{} {}: a ds402-study folder holds it; was the folder copied whole?", file.string(), why));
  }
  return bytes;
}

struct Folder {
  std::filesystem::path dir;
  Manifest manifest;
};

std::string range_text(const IndexRange& r) { return fmt::format("{}..{}", r.begin, r.end); }

/// The ranges of `folders` (by `range`) cover [0, total) once; else ShardError.
template <class Range>
void check_coverage(const std::vector<Folder>& folders, Range range, int total, std::string_view what) {
  std::vector<const Folder*> order;
  for (const Folder& f : folders) {
    if (range(f).size() > 0)
      order.push_back(&f);
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](const Folder* a, const Folder* b) { return range(*a).begin < range(*b).begin; });
  int covered = 0;
  const Folder* last = nullptr;
  for (const Folder* f : order) {
    const IndexRange r = range(*f);
    if (r.begin > covered) {
      throw ShardError(fmt::format("{} {}..{} are in no shard{}: run the missing shard, or give its folder to merge",
                                   what, covered, r.begin,
                                   last != nullptr ? fmt::format(" (between {} and {})", last->dir.string(), f->dir.string())
                                                   : fmt::format(" (before {})", f->dir.string())));
    }
    if (r.begin < covered) {
      throw ShardError(fmt::format("{} {} and {} both hold {} {}..{} ({} and {}): give each shard once",
                                   "shards", last->dir.string(), f->dir.string(), what, r.begin,
                                   std::min(covered, r.end), range_text(range(*last)), range_text(r)));
    }
    covered = r.end;
    last = f;
  }
  if (covered != total) {
    throw ShardError(fmt::format("{} {}..{} are in no shard (the study has {} of them{}): run the missing shard, or "
                                 "give its folder to merge",
                                 what, covered, total, total,
                                 last != nullptr ? fmt::format("; the last given ends in {}", last->dir.string())
                                                 : std::string{}));
  }
}

}  // namespace

std::optional<std::string> process_environment(const char* name) {
  const char* value = std::getenv(name);  // NOLINT(concurrency-mt-unsafe): read once at start-up
  if (value == nullptr)
    return std::nullopt;
  return std::string(value);
}

Shard parse_shard(std::string_view text, const EnvironmentLookup& environment) {
  const std::size_t slash = text.find('/');
  const auto usage = [&](std::string_view why) {
    return ShardError(fmt::format("--shard {}: {}; give I/N (0 <= I < N, e.g. 0/4) or env/N (I from "
                                  "JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID)",
                                  text, why));
  };
  if (slash == std::string_view::npos)
    throw usage("no '/'");
  const std::string_view left = text.substr(0, slash);
  const auto count = whole_number(text.substr(slash + 1));
  if (!count || *count < 1)
    throw usage("N is not a whole number of 1 or more");
  Shard shard;
  shard.count = *count;
  if (left != "env") {
    const auto index = whole_number(left);
    if (!index)
      throw usage("I is neither a whole number nor 'env'");
    if (*index < 0 || *index >= shard.count)
      throw usage(fmt::format("I = {} is not in 0..{}", *index, shard.count - 1));
    shard.index = *index;
    return shard;
  }
  std::string source;
  int index = 0;
  const auto read = [&](const char* name) -> std::optional<int> {
    const auto value = environment(name);
    if (!value)
      return std::nullopt;
    const auto n = whole_number(*value);
    if (!n)
      throw ShardError(fmt::format("--shard {}: {}='{}' is not a whole number", text, name, *value));
    return n;
  };
  if (const auto k8s = read("JOB_COMPLETION_INDEX")) {
    index = *k8s;
    source = fmt::format("JOB_COMPLETION_INDEX {}", *k8s);
  } else if (const auto slurm = read("SLURM_ARRAY_TASK_ID")) {
    const int min = read("SLURM_ARRAY_TASK_MIN").value_or(0);
    index = *slurm - min;
    source = fmt::format("SLURM_ARRAY_TASK_ID {} - SLURM_ARRAY_TASK_MIN {}", *slurm, min);
  } else {
    throw ShardError(fmt::format("--shard {}: neither JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) nor "
                                 "SLURM_ARRAY_TASK_ID (a Slurm job array) is set; give the index yourself: --shard I/{}",
                                 text, shard.count));
  }
  if (index < 0 || index >= shard.count) {
    throw ShardError(fmt::format("--shard {}: the shard index {} (from {}) is not in 0..{}: give the job {} "
                                 "completions (Kubernetes) or submit the array as --array=0-{} (Slurm)",
                                 text, index, source, shard.count - 1, shard.count, shard.count - 1));
  }
  shard.index = index;
  return shard;
}

IndexRange shard_range(const Shard& shard, int total) {
  const auto at = [&](int i) {
    return static_cast<int>(static_cast<std::int64_t>(i) * total / shard.count);
  };
  return IndexRange{at(shard.index), at(shard.index + 1)};
}

std::string config_hash(std::string_view config_text, const StudyOptions& study, const HazardOptions* hazard) {
  const Json options = {{"study", study_json(study)}, {"hazard", hazard != nullptr ? hazard_json(*hazard) : Json()}};
  std::uint64_t h = fnv1a64(config_text);
  h = fnv1a64(std::string_view("\0", 1), h);
  h = fnv1a64(options.dump(), h);
  return fmt::format("fnv1a64:{:016x}", h);
}

void write_manifest(const std::filesystem::path& dir, const Manifest& m) {
  const Json j = {{"program", "ds402-study"},
                  {"version", m.version},
                  {"seed", m.seed},
                  {"config_hash", m.config_hash},
                  {"config_file", kConfigCopy},
                  {"study", study_json(m.study)},
                  {"hazard", m.hazard ? hazard_json(*m.hazard) : Json()},
                  {"cycle_range", range_json(m.cycles)},
                  {"hazard_homing_range", range_json(m.hazard_homings)}};
  const std::filesystem::path file = dir / kManifestFile;
  std::ofstream out(file);
  out << j.dump(2) << '\n';
  if (!out.flush())
    throw std::runtime_error(fmt::format("cannot write {}: check that the folder is writable", file.string()));
}

Manifest read_manifest(const std::filesystem::path& dir) {
  const std::filesystem::path file = dir / kManifestFile;
  const std::string text = read_file(file);
  try {
    const Json j = Json::parse(text);
    if (j.value("program", std::string{}) != "ds402-study")
      throw ShardError("it is not a ds402-study manifest (no \"program\": \"ds402-study\")");
    Manifest m;
    m.version = j.at("version").get<std::string>();
    m.seed = j.at("seed").get<std::uint64_t>();
    m.config_hash = j.at("config_hash").get<std::string>();
    m.study = study_of(j.at("study"));
    if (!j.at("hazard").is_null())
      m.hazard = hazard_of(j.at("hazard"));
    m.cycles = range_of(j.at("cycle_range"));
    m.hazard_homings = range_of(j.at("hazard_homing_range"));
    return m;
  } catch (const nlohmann::json::exception& e) {
    throw ShardError(fmt::format("{}: not a manifest this ds402-study can read: {}", file.string(), e.what()));
  } catch (const ShardError& e) {
    throw ShardError(fmt::format("{}: {}", file.string(), e.what()));
  }
}

MergedStudy merge_shards(const std::vector<std::filesystem::path>& dirs) {
  if (dirs.empty())
    throw ShardError("merge: give the shards' folders (ds402-study merge DIR... --out DIR)");
  std::vector<Folder> folders;
  for (const std::filesystem::path& dir : dirs)
    folders.push_back(Folder{dir, read_manifest(dir)});

  const Folder& first = folders.front();
  for (const Folder& f : folders) {
    const Manifest& m = f.manifest;
    if (m.version != ds402::kVersion) {
      throw ShardError(fmt::format("shard {} was written by ds402-study {}, this is {}: merge with the version that "
                                   "ran the shards (the report is recomputed by the merging program)",
                                   f.dir.string(), m.version, ds402::kVersion));
    }
    if (m.seed != first.manifest.seed) {
      throw ShardError(fmt::format("shard {} has seed {}, shard {} seed {}: every shard of one study runs with the "
                                   "same --seed",
                                   f.dir.string(), m.seed, first.dir.string(), first.manifest.seed));
    }
    if (m.config_hash != first.manifest.config_hash) {
      throw ShardError(fmt::format("shard {} has configuration hash {}, shard {} {}: another robot.toml or other "
                                   "study options (every shard runs the same command but for --shard)",
                                   f.dir.string(), m.config_hash, first.dir.string(), first.manifest.config_hash));
    }
    const std::string text = read_file(f.dir / kConfigCopy);
    const std::string hash = config_hash(text, m.study, m.hazard ? &*m.hazard : nullptr);
    if (hash != m.config_hash) {
      throw ShardError(fmt::format("shard {}: {} and the options hash to {}, its manifest says {}: the folder was "
                                   "edited after the run; run the shard again",
                                   f.dir.string(), kConfigCopy, hash, m.config_hash));
    }
  }
  const int cycles = first.manifest.study.cycles;
  const int homings = first.manifest.hazard ? hazard_homings_total(*first.manifest.hazard) : 0;
  check_coverage(folders, [](const Folder& f) { return f.manifest.cycles; }, cycles, "cycles");
  check_coverage(folders, [](const Folder& f) { return f.manifest.hazard_homings; }, homings, "hazard homings");

  // Rows: check each folder's against its manifest, then lay them out as one run would.
  const std::size_t blocks = first.manifest.study.switch_types.size() * first.manifest.study.strategies.size();
  std::vector<std::vector<CycleResult>> rows(folders.size());
  std::vector<std::vector<HazardHoming>> hazard_rows(folders.size());
  for (std::size_t s = 0; s < folders.size(); ++s) {
    const Folder& f = folders[s];
    const IndexRange r = f.manifest.cycles;
    rows[s] = read_cycles_csv(f.dir / kCyclesFile);
    if (rows[s].size() != blocks * static_cast<std::size_t>(r.size())) {
      throw ShardError(fmt::format("shard {}: {} has {} rows, its manifest says {} blocks x cycles {} = {}: the run "
                                   "did not finish; run the shard again",
                                   f.dir.string(), kCyclesFile, rows[s].size(), blocks, range_text(r),
                                   blocks * static_cast<std::size_t>(r.size())));
    }
    std::size_t i = 0;
    for (const emulator::SwitchType type : f.manifest.study.switch_types) {
      for (const Strategy strategy : f.manifest.study.strategies) {
        for (int c = r.begin; c < r.end; ++c, ++i) {
          const CycleResult& row = rows[s][i];
          if (row.switch_type != type || row.strategy != strategy || row.cycle != c) {
            throw ShardError(fmt::format("shard {}: {} row {} is {} / {} cycle {}, where the manifest puts {} / {} "
                                         "cycle {}: the file is not this run's",
                                         f.dir.string(), kCyclesFile, i + 1, emulator::to_string(row.switch_type),
                                         to_string(row.strategy), row.cycle, emulator::to_string(type),
                                         to_string(strategy), c));
          }
        }
      }
    }
    if (first.manifest.hazard) {
      const IndexRange h = f.manifest.hazard_homings;
      hazard_rows[s] = read_hazard_homings_csv(f.dir / kHazardHomingsFile);
      bool in_order = hazard_rows[s].size() == static_cast<std::size_t>(h.size());
      for (std::size_t k = 0; in_order && k < hazard_rows[s].size(); ++k)
        in_order = hazard_rows[s][k].number == h.begin + static_cast<int>(k);
      if (!in_order) {
        throw ShardError(fmt::format("shard {}: {} does not hold homings {} in order, as its manifest says: run the "
                                     "shard again",
                                     f.dir.string(), kHazardHomingsFile, range_text(h)));
      }
    }
  }

  std::vector<std::size_t> by_cycles(folders.size());
  for (std::size_t s = 0; s < by_cycles.size(); ++s)
    by_cycles[s] = s;
  std::vector<std::size_t> by_homings = by_cycles;
  std::stable_sort(by_cycles.begin(), by_cycles.end(), [&](std::size_t a, std::size_t b) {
    return folders[a].manifest.cycles.begin < folders[b].manifest.cycles.begin;
  });
  std::stable_sort(by_homings.begin(), by_homings.end(), [&](std::size_t a, std::size_t b) {
    return folders[a].manifest.hazard_homings.begin < folders[b].manifest.hazard_homings.begin;
  });

  MergedStudy merged;
  merged.manifest = first.manifest;
  merged.manifest.cycles = IndexRange{0, cycles};
  merged.manifest.hazard_homings = IndexRange{0, homings};
  merged.config_file = first.dir / kConfigCopy;
  merged.cycles.reserve(blocks * static_cast<std::size_t>(cycles));
  for (std::size_t b = 0; b < blocks; ++b) {
    for (const std::size_t s : by_cycles) {
      const auto n = static_cast<std::ptrdiff_t>(folders[s].manifest.cycles.size());
      const auto begin = rows[s].begin() + static_cast<std::ptrdiff_t>(b) * n;
      merged.cycles.insert(merged.cycles.end(), begin, begin + n);
    }
  }
  for (const std::size_t s : by_homings)
    merged.hazard_homings.insert(merged.hazard_homings.end(), hazard_rows[s].begin(), hazard_rows[s].end());
  return merged;
}

}  // namespace study
