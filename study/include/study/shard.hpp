#pragma once
// A study split across processes or machines, and put back together.
//
// `ds402-study --shard I/N` runs the I-th of N contiguous slices of the
// study: cycles [floor(I C / N), floor((I + 1) C / N)) of every (switch
// type, strategy) block (C = --cycles), and the same slice of the hazard
// sweep's homings. Contiguous, not every N-th cycle, so that a shard is named
// by one range in its manifest and a merge can check coverage by ranges
// alone: shards from different N (a slow shard re-run as two) still merge,
// and a gap or an overlap is one sentence. Every cycle and homing draws from
// its own seed (cycle_seed of its number), so the rows do not depend on N.
//
// Each run, shard or whole, writes into its folder: manifest.json (the
// program version, the seed, the study and hazard options, the configuration
// hash, the ranges it ran), robot.toml (a copy of the configuration it read),
// and its rows (study/study_rows.hpp). merge_shards() checks that the
// folders belong together and returns the rows of the whole study in the
// order one run writes them; the report is then computed from those rows as
// a single run computes it, so the merged folder is byte for byte the one
// run's (timing.json aside: it is the machine's, not the study's).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "study/accuracy_study.hpp"
#include "study/hazard_sweep.hpp"

namespace study {

/// A wrong shard text, or folders that do not belong together: what differs, in which folder.
class ShardError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Shard {
  int index = 0;
  int count = 1;
};

/// Reads the environment variable `name`; nullopt when unset.
using EnvironmentLookup = std::function<std::optional<std::string>(const char* name)>;
/// std::getenv.
std::optional<std::string> process_environment(const char* name);

/// "I/N" with 0 <= I < N; or "env/N": I from JOB_COMPLETION_INDEX (a
/// Kubernetes Indexed Job) when set, else SLURM_ARRAY_TASK_ID minus
/// SLURM_ARRAY_TASK_MIN (0 when unset; a Slurm job array --array=0-(N-1) or
/// 1-N). Throws ShardError saying what was wrong.
Shard parse_shard(std::string_view text, const EnvironmentLookup& environment = process_environment);

/// The shard's slice of [0, total): [floor(I total / N), floor((I + 1) total / N)).
IndexRange shard_range(const Shard& shard, int total);

/// What a study folder's manifest.json says.
struct Manifest {
  std::string version;      ///< ds402::kVersion of the program that ran
  std::uint64_t seed = 0;
  std::string config_hash;  ///< config_hash() of robot.toml and the options
  StudyOptions study;       ///< range and threads not used: see `cycles`
  std::optional<HazardOptions> hazard;
  IndexRange cycles;        ///< the cycles of every block this folder holds
  IndexRange hazard_homings;
};

/// FNV-1a (64 bit) of the configuration file's bytes and of the options
/// that shape the rows and the report (everything but the seed, the ranges
/// and the threads), as "fnv1a64:" and 16 hex digits.
std::string config_hash(std::string_view config_text, const StudyOptions& study, const HazardOptions* hazard);

inline constexpr const char* kManifestFile = "manifest.json";
inline constexpr const char* kConfigCopy = "robot.toml";
inline constexpr const char* kCyclesFile = "cycles.csv";
inline constexpr const char* kHazardHomingsFile = "hazard_homings.csv";

void write_manifest(const std::filesystem::path& dir, const Manifest& manifest);
/// Throws ShardError naming the folder when the manifest is missing or not one of ours.
Manifest read_manifest(const std::filesystem::path& dir);

/// The whole study from its shards' folders.
struct MergedStudy {
  Manifest manifest;  ///< ranges: the whole study
  std::filesystem::path config_file;  ///< the first shard's robot.toml (all are the same bytes)
  std::vector<CycleResult> cycles;    ///< block order, then cycle: as one run writes them
  std::vector<HazardHoming> hazard_homings;
};

/// Reads every folder's manifest and rows and checks that they belong
/// together: the same program version (and this program's), seed and
/// configuration hash, robot.toml as hashed, the cycle and hazard ranges
/// covering the study once (no gap, no overlap), rows as the manifest says.
/// Throws ShardError naming the folder and what differs.
MergedStudy merge_shards(const std::vector<std::filesystem::path>& dirs);

}  // namespace study
