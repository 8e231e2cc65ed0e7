// ds402-study: the accuracy study of issue 7 (study/include/study/accuracy_study.hpp).
//
//   ds402-study [--cycles N] [--seed S] [--switch micro_switch,...] [--strategy switch_only,...]
//               [--hazard-steps N] [--hazard-homings N] [--threads N] [--min-wake-ms MS]
//               [--config FILE] [--out DIR] [--no-plots]
//
// Writes DIR/summary.txt, DIR/cycles.csv, DIR/summary.json, DIR/hazard.csv and
// the plots (DIR/plots.gp, run with gnuplot when it is installed).

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cia402/config_table.hpp"
#include "cli/cli11.hpp"
#include "cli/conventions.hpp"
#include "emulator/physics_config.hpp"
#include "kinematics/config.hpp"
#include "config/data_files.hpp"
#include "study/accuracy_study.hpp"
#include "study/hazard_sweep.hpp"
#include "study/study_report.hpp"

namespace {

constexpr int kExitBadArguments = ds402::cli::kExitUsage;
constexpr int kExitFailed = 5;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The accuracy study: homing error and tool error of the paper's robot, per switch type and "
               "homing strategy, through the real master and emulated drives on virtual time"};
  ds402::cli::Common common{"ds402-study"};
  ds402::cli::add_conventions(app, common);
  study::StudyOptions options;
  study::HazardOptions hazard_options;
  std::string config;
  std::string out_dir = "accuracy-study";
  std::vector<std::string> switches = {"micro_switch", "inductive_proximity", "optical"};
  std::vector<std::string> strategies = {"switch_only", "switch_index", "and_wired", "touch_probe"};
  double min_wake_ms = 10.0;
  bool no_plots = false;
  app.add_option("--cycles", options.cycles, "homing cycles (home-all of five axes) per switch type and strategy")
      ->capture_default_str()->check(CLI::Range(0, 1'000'000));
  app.add_option("--seed", options.seed, "seed of the switch draws and start positions")
      ->capture_default_str()->check(ds402::cli::whole_number());
  app.add_option("--switch", switches, "switch types, comma-separated: micro_switch, inductive_proximity, optical")
      ->delimiter(',')->check(CLI::IsMember(switches))->capture_default_str();
  app.add_option("--strategy", strategies,
                 "strategies, comma-separated: switch_only, switch_index, and_wired, touch_probe")
      ->delimiter(',')->check(CLI::IsMember(strategies))->capture_default_str();
  app.add_option("--hazard-steps", hazard_options.steps, "switch positions across one index period (0: no sweep)")
      ->capture_default_str()->check(CLI::Range(0, 10'000));
  app.add_option("--hazard-homings", hazard_options.homings, "homings per switch position")
      ->capture_default_str()->check(CLI::Range(1, 100'000));
  app.add_option("--threads", options.threads, "worker threads")->capture_default_str()->check(CLI::Range(1, 64));
  app.add_option("--min-wake-ms", min_wake_ms,
                 "the drives wake at most this often (virtual ms; each control cycle still runs at its own time)")
      ->capture_default_str()->check(CLI::Range(0.0, 100.0));
  app.add_option("--config", config,
                 "robot configuration (default: DS402_CONFIG, else share/ds402/robot.toml beside "
                 "the installed program)");
  app.add_option("--out", out_dir, "folder for summary.txt, cycles.csv, summary.json, hazard.csv, plots")
      ->capture_default_str();
  app.add_flag("--no-plots", no_plots, "do not write or run the gnuplot script");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return ds402::cli::exit_of_parse_error(app, e, common, argc, argv);
  }
  spdlog::set_default_logger(ds402::cli::make_logger(common, "study"));

  // Every name passed CLI::IsMember of the lists above, which are the parsers' own names.
  options.switch_types.clear();
  for (const std::string& s : switches)
    options.switch_types.push_back(*study::parse_switch_type(s));
  options.strategies.clear();
  for (const std::string& s : strategies)
    options.strategies.push_back(*study::parse_strategy(s));
  options.min_wake_interval = std::chrono::microseconds(static_cast<std::int64_t>(min_wake_ms * 1000.0));
  hazard_options.min_wake_interval = options.min_wake_interval;
  hazard_options.threads = options.threads;
  hazard_options.seed = options.seed;

  try {
    config = config::robot_config_path(config);
    const emulator::RobotSetup robot = emulator::load_robot_setup(config);
    const kinematics::RobotConfig kin = kinematics::load_robot_config(config);
    if (!kin.ok()) {
      for (const auto& e : kin.errors)
        std::fprintf(stderr, "ds402-study: %s\n", e.to_string().c_str());
      return kExitBadArguments;
    }
    std::filesystem::create_directories(out_dir);
    const study::PaperTableCheck paper = study::paper_table_check(*kin.robot);

    std::fprintf(stderr, "ds402-study: %d cycles x %zu switch types x %zu strategies on %u threads ...\n",
                 options.cycles, options.switch_types.size(), options.strategies.size(), options.threads);
    const study::StudyResult result = study::run_study(robot, *kin.robot, options, [](const study::Summary& s) {
      std::fprintf(stderr, "  done: %-20s %-13s tool error mean %.4f mm, max %.4f mm\n",
                   std::string(emulator::to_string(s.switch_type)).c_str(), std::string(study::to_string(s.strategy)).c_str(),
                   s.tool_error_mm.mean, s.tool_error_mm.max);
    });
    std::string text = study::summary_text(result, paper);

    std::optional<study::HazardResult> hazard;
    if (hazard_options.steps > 0) {
      std::fprintf(stderr, "ds402-study: hazard sweep, %d switch positions x %d homings ...\n", hazard_options.steps,
                   hazard_options.homings);
      hazard = study::run_hazard_sweep(robot, hazard_options);
      text += "\n" + study::hazard_text(*hazard);
    }
    const std::filesystem::path dir(out_dir);
    study::write_cycles_csv(dir / "cycles.csv", result);
    study::write_summary_json(dir / "summary.json", result, paper, hazard ? &*hazard : nullptr);
    if (hazard)
      study::write_hazard_csv(dir / "hazard.csv", *hazard);
    std::ofstream(dir / "summary.txt") << text;
    std::fputs(text.c_str(), stdout);
    if (!no_plots)
      std::printf("\n%s\n", study::write_plots(dir, result, hazard ? &*hazard : nullptr).c_str());
    std::printf("wrote %s/summary.txt, cycles.csv, summary.json%s\n", out_dir.c_str(), hazard ? ", hazard.csv" : "");
    for (const study::Summary& s : result.summaries) {
      if (s.failed_cycles > 0)
        return kExitFailed;
    }
    return 0;
  } catch (const cia402::ConfigError& e) {
    std::fprintf(stderr, "ds402-study: %s\n", e.what());
    return kExitBadArguments;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ds402-study: %s\n", e.what());
    return kExitFailed;
  }
}
