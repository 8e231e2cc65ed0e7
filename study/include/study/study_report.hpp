#pragma once
// What the accuracy study writes, from its rows alone (study/study_rows.hpp:
// a run and a merge of shards write the same bytes): the summary table
// (text), the summary as JSON, the hazard table, and gnuplot figures: every
// strategy and switch type on one log axis (tool_error.png), the spread over
// the cycles as box plots (spread.png), the tool error along the trajectory
// per strategy (error_<strategy>.png) and the hazard sweep (hazard.png).
// How long a run took is apart (timing.json): the machine's, not the study's. Also the comparison with the paper (its Tables III,
// VI and VII, and the conclusion's "about 72 %" and "under 0.025 mm").
//
// The paper's Table III unit. Read as radians of joint error, row k + 1 of
// Table III (Exp 1 .. Exp 11) applied at trajectory point k (HOME, P1 .. P10)
// gives Table VI / VII: FK(q_k + row) - FK(q_k) reproduces every printed
// error to within the rounding of Table III's 4 decimals (P5: -0.0707,
// -0.0065, -0.0258 in against the printed -0.0710, -0.0066, -0.0258).
// paper_table_check() recomputes this.

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "study/accuracy_study.hpp"
#include "study/hazard_sweep.hpp"

namespace study {

/// The paper's numbers the study is compared with.
inline constexpr double kPaperImprovementPercent = 72.0;  ///< conclusion: "approximately 72 %"
inline constexpr double kPaperIndexErrorMm = 0.025;       ///< conclusion: "under 0.025 mm"
inline constexpr double kMillimetresPerInch = 25.4;

/// Table III rows Exp 1 .. Exp 30 (err fi1 .. fi5, as printed).
const std::array<std::array<double, kAxes>, 30>& paper_table_iii();
/// Table VI / VII: the X, Y, Z error at HOME, P1 .. P10 (inches, as printed).
const std::array<std::array<double, 3>, kPoints>& paper_table_vi_vii();

/// Table VI / VII recomputed from Table III read as radians (row k + 1 at
/// point k), inches; and the largest difference from the printed values.
struct PaperTableCheck {
  std::array<std::array<double, 3>, kPoints> recomputed_in{};
  double max_difference_in = 0.0;
  /// The same with Table III read as degrees (the alternative reading).
  double max_difference_if_degrees_in = 0.0;
};
PaperTableCheck paper_table_check(const kinematics::Robot& arm);

/// For one switch type: 1 - mean tool error (strategy) / mean tool error (switch only).
double improvement_over_switch_only(const StudyResult& result, emulator::SwitchType type, Strategy strategy);

/// The summary table, the comparison with the paper and the speed.
std::string summary_text(const StudyResult& result, const PaperTableCheck& paper);
std::string hazard_text(const HazardResult& hazard);

void write_summary_json(const std::filesystem::path& file, const StudyResult& result, const PaperTableCheck& paper,
                        const HazardResult* hazard);
void write_hazard_csv(const std::filesystem::path& file, const HazardResult& hazard);

/// Writes <dir>/plots.gp and the data it reads (per_point.dat, tool_error.dat,
/// spread.dat, hazard.dat), and runs `gnuplot plots.gp` in `dir` when gnuplot
/// is on PATH: tool_error.png, spread.png, error_<strategy>.png per strategy
/// and hazard.png. Returns what it did (or how to make the plots by hand).
std::string write_plots(const std::filesystem::path& dir, const StudyResult& result, const HazardResult* hazard);

/// summary.txt, summary.json, hazard.csv (with `hazard`) and, with `plots`,
/// write_plots(): everything computed from the rows. Returns the summary text
/// and what write_plots did.
std::string write_report(const std::filesystem::path& dir, const StudyResult& result, const HazardResult* hazard,
                         const PaperTableCheck& paper, bool plots);

/// The speed lines: simulated s, wall s, CPU s and threads of the study and the sweep.
std::string timing_text(const RunTiming& study, const RunTiming* hazard);
/// timing.json: the same, and the whole run's wall and CPU time (rows, report and plots included).
void write_timing_json(const std::filesystem::path& file, const RunTiming& study, const RunTiming* hazard,
                       double total_wall_s, double total_cpu_s);
/// timing.json of a merge: each shard's timing.json (null where a shard has none).
void write_merge_timing_json(const std::filesystem::path& file, const std::vector<std::filesystem::path>& shards);

}  // namespace study
