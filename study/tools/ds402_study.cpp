// ds402-study: the accuracy study of issue 7 (study/include/study/accuracy_study.hpp).
//
//   ds402-study [--cycles N] [--seed S] [--switch micro_switch,...] [--strategy switch_only,...]
//               [--hazard-steps N] [--hazard-homings N] [--trajectory-sample K] [--threads N]
//               [--min-wake-ms MS] [--config FILE] [--out DIR] [--no-plots] [--shard I/N | --shard env/N]
//   ds402-study merge DIR... --out DIR [--no-plots]
//
// Writes DIR/manifest.json, robot.toml (the configuration it read), the rows
// (cycles.csv, hazard_homings.csv), timing.json, and, for the whole study,
// the report: summary.txt, summary.json, hazard.csv and the plots (plots.gp,
// run with gnuplot when it is installed). A shard writes its rows only;
// `merge` checks that shards belong together (study/shard.hpp) and writes
// the report of the whole study from their rows.

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <sys/resource.h>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <array>
#include <optional>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "cia402/config_table.hpp"
#include "cli/cli11.hpp"
#include "cli/conventions.hpp"
#include "config/data_files.hpp"
#include "config/read_file.hpp"
#include "config/version.hpp"
#include "emulator/physics_config.hpp"
#include "kinematics/config.hpp"
#include "study/accuracy_study.hpp"
#include "study/hazard_sweep.hpp"
#include "study/shard.hpp"
#include "study/study_report.hpp"
#include "study/study_rows.hpp"

namespace {

constexpr int kExitBadArguments = ds402::cli::kExitUsage;
constexpr int kExitFailed = 5;

/// A user's mistake: the message and exit 2.
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string read_bytes(const std::filesystem::path& file) {
  std::string bytes;
  std::string why;
  if (!config::read_regular_file(file, config::kMaxConfigFileBytes, bytes, why))
    throw BadInput(fmt::format("the configuration {} {}: give a robot.toml with --config", file.string(), why));
  return bytes;
}

void write_bytes(const std::filesystem::path& file, const std::string& bytes) {
  std::ofstream out(file, std::ios::binary);
  out << bytes;
  if (!out.flush())
    throw std::runtime_error(fmt::format("cannot write {}: check that the folder is writable", file.string()));
}

/// CPU time of this process (every thread) and of the children it waited for (gnuplot), s.
double cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  rusage children{};
  getrusage(RUSAGE_CHILDREN, &children);
  const auto seconds = [](const timeval& v) { return static_cast<double>(v.tv_sec) + 1e-6 * static_cast<double>(v.tv_usec); };
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec) + seconds(children.ru_utime) +
         seconds(children.ru_stime);
}

/// The robot and the arm of a configuration file; BadInput with the reader's messages.
struct Robot {
  emulator::RobotSetup setup;
  kinematics::Robot arm;
};

Robot load_robot(const std::filesystem::path& config) {
  Robot robot{emulator::load_robot_setup(config.string()), {}};
  const kinematics::RobotConfig kin = kinematics::load_robot_config(config.string());
  if (!kin.ok()) {
    std::string text;
    for (const auto& e : kin.errors)
      text += (text.empty() ? "" : "\nds402-study: ") + e.to_string();
    throw BadInput(text);
  }
  robot.arm = *kin.robot;
  return robot;
}

bool any_failed(const study::StudyResult& result) {
  for (const study::Summary& s : result.summaries) {
    if (s.failed_cycles > 0)
      return true;
  }
  return false;
}

struct RunArguments {
  study::StudyOptions options;
  study::HazardOptions hazard;
  std::string config;
  std::string out_dir;
  std::string shard;
  bool plots = true;
};

int run(RunArguments& args) {
  const double cpu0 = cpu_seconds();
  const auto wall0 = std::chrono::steady_clock::now();
  study::StudyOptions& options = args.options;
  std::optional<study::HazardOptions> hazard_options;
  if (args.hazard.steps > 0)
    hazard_options = args.hazard;

  const std::string config_text = read_bytes(args.config);
  const Robot robot = load_robot(args.config);
  study::Manifest manifest;
  manifest.version = std::string(ds402::kVersion);
  manifest.seed = options.seed;
  manifest.study = options;
  manifest.hazard = hazard_options;
  manifest.config_hash = study::config_hash(config_text, options, hazard_options ? &*hazard_options : nullptr);
  manifest.cycles = study::IndexRange{0, options.cycles};
  const int homings = hazard_options ? study::hazard_homings_total(*hazard_options) : 0;
  manifest.hazard_homings = study::IndexRange{0, homings};
  if (!args.shard.empty()) {
    // The cross-check's measurements are not among the rows a merge reads, so
    // a merged report could not show them.
    if (options.trajectory_sample > 0)
      throw BadInput("--trajectory-sample cannot be combined with --shard (the rows a merge reads do not carry "
                     "the cross-check): run the cross-check in one unsharded run");
    const study::Shard shard = study::parse_shard(args.shard);
    manifest.cycles = study::shard_range(shard, options.cycles);
    manifest.hazard_homings = study::shard_range(shard, homings);
    options.range = manifest.cycles;
    if (hazard_options)
      hazard_options->range = manifest.hazard_homings;
    std::fprintf(stderr, "ds402-study: shard %d/%d: cycles %d..%d of each block, hazard homings %d..%d\n", shard.index,
                 shard.count, manifest.cycles.begin, manifest.cycles.end, manifest.hazard_homings.begin,
                 manifest.hazard_homings.end);
  }
  const bool whole = manifest.cycles == study::IndexRange{0, options.cycles} &&
                     manifest.hazard_homings == study::IndexRange{0, homings};

  const std::filesystem::path dir(args.out_dir);
  std::filesystem::create_directories(dir);
  // No more threads than cycles (run_study starts no idle ones).
  const std::size_t cycles_run =
      static_cast<std::size_t>(options.cycle_range().size()) * options.switch_types.size() * options.strategies.size();
  std::fprintf(stderr, "ds402-study: %d cycles x %zu switch types x %zu strategies on %zu threads ...\n",
               options.cycle_range().size(), options.switch_types.size(), options.strategies.size(),
               std::max<std::size_t>(1, std::min<std::size_t>(options.threads, cycles_run)));
  const study::StudyResult result =
      study::run_study(robot.setup, robot.arm, options, [](const study::Summary& s) {
        std::fprintf(stderr, "  done: %-20s %-13s tool error mean %.4f mm, max %.4f mm\n",
                     std::string(emulator::to_string(s.switch_type)).c_str(),
                     std::string(study::to_string(s.strategy)).c_str(), s.tool_error_mm.mean, s.tool_error_mm.max);
      });
  std::optional<study::HazardResult> hazard;
  if (hazard_options) {
    std::fprintf(stderr, "ds402-study: hazard sweep, %d homings (%d switch positions x %d) ...\n",
                 manifest.hazard_homings.size(), hazard_options->steps, hazard_options->homings);
    hazard = study::run_hazard_sweep(robot.setup, *hazard_options);
  }

  // Rows first, the manifest last: a folder with a manifest holds all its rows.
  write_bytes(dir / study::kConfigCopy, config_text);
  study::write_cycles_csv(dir / study::kCyclesFile, result.cycles);
  if (hazard)
    study::write_hazard_homings_csv(dir / study::kHazardHomingsFile, hazard->homings);
  study::write_manifest(dir, manifest);

  if (whole) {
    const study::PaperTableCheck paper = study::paper_table_check(robot.arm);
    std::fputs(study::write_report(dir, result, hazard ? &*hazard : nullptr, paper, args.plots).c_str(), stdout);
  } else {
    std::printf("shard: cycles %d..%d, hazard homings %d..%d written to %s; when every shard is done:\n"
                "  ds402-study merge SHARD_DIR... --out DIR\n",
                manifest.cycles.begin, manifest.cycles.end, manifest.hazard_homings.begin, manifest.hazard_homings.end,
                dir.string().c_str());
  }
  const std::string timing = study::timing_text(result.timing, hazard ? &hazard->timing : nullptr);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const double cpu = cpu_seconds() - cpu0;
  study::write_timing_json(dir / "timing.json", result.timing, hazard ? &hazard->timing : nullptr, wall, cpu);
  std::printf("\n%sWhole run (homings, rows, report, plots with gnuplot): %.1f s wall, %.1f s CPU\nwrote %s: %s\n", timing.c_str(), wall, cpu,
              dir.string().c_str(),
              whole ? "manifest.json, robot.toml, cycles.csv, summary.txt, summary.json, timing.json and the plots"
                    : "manifest.json, robot.toml, cycles.csv, timing.json");
  return any_failed(result) ? kExitFailed : 0;
}

int merge(const std::vector<std::string>& shard_dirs, const std::string& out_dir, bool plots) {
  std::vector<std::filesystem::path> dirs(shard_dirs.begin(), shard_dirs.end());
  const std::filesystem::path out(out_dir);
  for (const std::filesystem::path& d : dirs) {
    std::error_code ec;
    if (std::filesystem::equivalent(d, out, ec))
      throw BadInput(fmt::format("merge: --out {} is one of the shards: give a new folder", out_dir));
  }
  const study::MergedStudy merged = study::merge_shards(dirs);
  const Robot robot = load_robot(merged.config_file);
  const std::string config_text = read_bytes(merged.config_file);

  study::StudyResult result;
  result.options = merged.manifest.study;
  result.options.seed = merged.manifest.seed;
  result.cycles = merged.cycles;
  study::summarize_all(result, robot.setup);
  std::optional<study::HazardResult> hazard;
  if (merged.manifest.hazard) {
    hazard = study::hazard_grid(robot.setup, *merged.manifest.hazard);
    hazard->homings = merged.hazard_homings;
    study::count_homings(*hazard);
  }

  std::filesystem::create_directories(out);
  write_bytes(out / study::kConfigCopy, config_text);
  study::write_cycles_csv(out / study::kCyclesFile, result.cycles);
  if (hazard)
    study::write_hazard_homings_csv(out / study::kHazardHomingsFile, hazard->homings);
  study::write_manifest(out, merged.manifest);
  const study::PaperTableCheck paper = study::paper_table_check(robot.arm);
  std::fputs(study::write_report(out, result, hazard ? &*hazard : nullptr, paper, plots).c_str(), stdout);
  study::write_merge_timing_json(out / "timing.json", dirs);
  std::printf("merged %zu shards into %s\n", dirs.size(), out_dir.c_str());
  return any_failed(result) ? kExitFailed : 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The accuracy study: homing error and tool error of the paper's robot, per switch type and "
               "homing strategy, through the real master and emulated drives on virtual time"};
  ds402::cli::Common common{"ds402-study"};
  ds402::cli::add_conventions(app, common);
  RunArguments args;
  args.out_dir = "accuracy-study";
  std::vector<std::string> switches = {"micro_switch", "inductive_proximity", "optical"};
  std::vector<std::string> strategies = {"switch_only", "switch_index", "and_wired", "touch_probe"};
  double min_wake_ms = 10.0;
  bool no_plots = false;
  app.add_option("--cycles", args.options.cycles, "homing cycles (home-all of five axes) per switch type and strategy")
      ->capture_default_str()->check(CLI::Range(0, 1'000'000));
  app.add_option("--seed", args.options.seed, "seed of the switch draws and start positions")
      ->capture_default_str()->check(ds402::cli::whole_number());
  app.add_option("--switch", switches, "switch types, comma-separated: micro_switch, inductive_proximity, optical")
      ->delimiter(',')->check(CLI::IsMember(switches))->capture_default_str();
  app.add_option("--strategy", strategies,
                 "strategies, comma-separated: switch_only, switch_index, and_wired, touch_probe")
      ->delimiter(',')->check(CLI::IsMember(strategies))->capture_default_str();
  app.add_option("--hazard-steps", args.hazard.steps, "switch positions across one index period (0: no sweep)")
      ->capture_default_str()->check(CLI::Range(0, 10'000));
  app.add_option("--hazard-homings", args.hazard.homings, "homings per switch position")
      ->capture_default_str()->check(CLI::Range(1, 100'000));
  app.add_option("--trajectory-sample", args.options.trajectory_sample,
                 "cross-check: for K cycles of each block (every cycles/K-th) also run the trajectory over the bus "
                 "and compare its measured tool error with the formula (0: off)")
      ->capture_default_str()->check(CLI::Range(0, 1'000'000));
  app.add_option("--threads", args.options.threads, "worker threads (default: the cores, hardware_concurrency)")
      ->capture_default_str()->check(CLI::Range(1U, std::numeric_limits<unsigned>::max()));
  app.add_option("--min-wake-ms", min_wake_ms,
                 "the drives wake at most this often (virtual ms; each control cycle still runs at its own time)")
      ->capture_default_str()->check(CLI::Range(0.0, 100.0));
  app.add_option("--config", args.config,
                 "robot configuration (default: DS402_CONFIG, else share/ds402/robot.toml beside "
                 "the installed program)");
  app.add_option("--out", args.out_dir,
                 "folder for manifest.json, robot.toml, cycles.csv, summary.txt, summary.json, hazard.csv, plots")
      ->capture_default_str();
  app.add_option("--shard", args.shard,
                 "run one of N contiguous slices of the cycles and hazard homings: I/N (0 <= I < N), or env/N with I "
                 "from JOB_COMPLETION_INDEX (Kubernetes) or SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN (Slurm); "
                 "writes the rows only, for `merge`");
  app.add_flag("--no-plots", no_plots, "do not write or run the gnuplot script");

  CLI::App* merge_command = app.add_subcommand(
      "merge", "check that the shards' folders belong together (version, seed, configuration hash, no gap or overlap) "
               "and write the whole study's report from their rows, as one run would");
  std::vector<std::string> merge_dirs;
  std::string merge_out;
  bool merge_no_plots = false;
  merge_command->add_option("dirs", merge_dirs, "the shards' --out folders")->required()->check(CLI::ExistingDirectory);
  merge_command->add_option("--out", merge_out, "folder for the merged study")->required();
  merge_command->add_flag("--no-plots", merge_no_plots, "do not write or run the gnuplot script");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return ds402::cli::exit_of_parse_error(app, e, common, argc, argv);
  }
  spdlog::set_default_logger(ds402::cli::make_logger(common, "study"));

  try {
    if (merge_command->parsed())
      return merge(merge_dirs, merge_out, !merge_no_plots);

    args.plots = !no_plots;
    args.config = config::robot_config_path(args.config);
    // Every name passed CLI::IsMember of the lists above, which are the parsers' own names.
    args.options.switch_types.clear();
    for (const std::string& s : switches)
      args.options.switch_types.push_back(*study::parse_switch_type(s));
    args.options.strategies.clear();
    for (const std::string& s : strategies)
      args.options.strategies.push_back(*study::parse_strategy(s));
    args.options.min_wake_interval = std::chrono::microseconds(static_cast<std::int64_t>(min_wake_ms * 1000.0));
    args.hazard.min_wake_interval = args.options.min_wake_interval;
    args.hazard.threads = args.options.threads;
    args.hazard.seed = args.options.seed;
    return run(args);
  } catch (const BadInput& e) {
    std::fprintf(stderr, "ds402-study: %s\n", e.what());
    return kExitBadArguments;
  } catch (const study::ShardError& e) {
    std::fprintf(stderr, "ds402-study: %s\n", e.what());
    return kExitBadArguments;
  } catch (const study::RowsError& e) {
    std::fprintf(stderr, "ds402-study: %s\n", e.what());
    return kExitBadArguments;
  } catch (const cia402::ConfigError& e) {
    std::fprintf(stderr, "ds402-study: %s\n", e.what());
    return kExitBadArguments;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ds402-study: %s\n", e.what());
    return kExitFailed;
  }
}
