#include "study/study_report.hpp"

#include "study/study_rows.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "config/version.hpp"
#include "kinematics/forward.hpp"
#include "master/gnuplot.hpp"
#include "kinematics/trajectory.hpp"

namespace study {

namespace {

std::string label(emulator::SwitchType type, Strategy strategy) {
  return fmt::format("{} / {}", emulator::to_string(type), to_string(strategy));
}

const Summary* find_summary(const StudyResult& result, emulator::SwitchType type, Strategy strategy) {
  for (const Summary& s : result.summaries) {
    if (s.switch_type == type && s.strategy == strategy)
      return &s;
  }
  return nullptr;
}

nlohmann::json spread_json(const Spread& s) {
  return {{"mean", s.mean}, {"p99", s.p99}, {"max", s.max}, {"n", s.n}};
}

nlohmann::json signed_json(const SignedStats& s) {
  return {{"n", s.n}, {"mean", s.mean}, {"mean_abs", s.mean_abs}, {"min", s.min}, {"max", s.max}};
}

std::string signed_row(const Summary& s, const std::string& axis, const std::string& direction,
                       const SignedStats& st) {
  return fmt::format("{:<20} {:<13} {:<4} {:>3} {:>6} {:>8.4f} {:>8.4f} {:>8.4f} {:>8.4f}\n",
                     emulator::to_string(s.switch_type), to_string(s.strategy), axis, direction, st.n, st.mean,
                     st.mean_abs, st.min, st.max);
}

const char* direction_text(int direction) { return direction > 0 ? "+" : (direction < 0 ? "-" : "?"); }

// The final direction of axis `i` in a block's cycles (the same in every cycle: it is the configured method's).
int axis_direction(const StudyResult& result, const Summary& s, std::size_t i) {
  for (const CycleResult& c : result.cycles) {
    if (c.switch_type == s.switch_type && c.strategy == s.strategy && c.axes[i].final_direction != 0)
      return c.axes[i].final_direction;
  }
  return 0;
}

}  // namespace

const std::array<std::array<double, kAxes>, 30>& paper_table_iii() {
  static const std::array<std::array<double, kAxes>, 30> rows = {{
      {-0.0001, 0.0000, 0.0000, 0.0000, 0.0000},     {0.0003, 0.0004, 0.0005, 0.0007, 0.0015},
      {0.0000, 0.0000, 0.0000, 0.0000, 0.0001},      {0.0001, 0.0001, 0.0002, 0.0002, 0.0005},
      {0.0005, 0.0006, 0.0009, 0.0013, 0.0026},      {0.0011, 0.0014, 0.0018, 0.0027, 0.0055},
      {0.0002, 0.0003, 0.0004, 0.0006, 0.0012},      {-0.0001, -0.0001, -0.0002, -0.0002, -0.0005},
      {-0.0002, -0.0002, -0.0003, -0.0005, -0.0010}, {-0.0003, -0.0003, -0.0004, -0.0006, -0.0013},
      {-0.0001, -0.0002, -0.0002, -0.0003, -0.0007}, {-0.0008, -0.0010, -0.0013, -0.0020, -0.0040},
      {-0.0004, -0.0005, -0.0007, -0.0011, -0.0022}, {-0.0002, -0.0002, -0.0003, -0.0004, -0.0008},
      {0.0002, 0.0002, 0.0003, 0.0005, 0.0010},      {-0.0001, -0.0001, -0.0002, -0.0002, -0.0005},
      {-0.0004, -0.0005, -0.0007, -0.0010, -0.0021}, {-0.0001, -0.0002, -0.0002, -0.0003, -0.0007},
      {-0.0002, -0.0002, -0.0003, -0.0004, -0.0009}, {0.0002, 0.0003, 0.0004, 0.0005, 0.0011},
      {-0.0001, -0.0001, -0.0001, -0.0002, -0.0004}, {0.0002, 0.0003, 0.0004, 0.0005, 0.0011},
      {0.0004, 0.0005, 0.0006, 0.0009, 0.0019},      {0.0000, 0.0000, 0.0000, 0.0000, 0.0001},
      {-0.0001, -0.0002, -0.0002, -0.0003, -0.0007}, {-0.0005, -0.0006, -0.0008, -0.0012, -0.0025},
      {-0.0004, -0.0004, -0.0006, -0.0009, -0.0018}, {-0.0005, -0.0007, -0.0009, -0.0013, -0.0027},
      {0.0002, 0.0002, 0.0003, 0.0005, 0.0010},      {0.0003, 0.0004, 0.0005, 0.0007, 0.0015},
  }};
  return rows;
}

const std::array<std::array<double, 3>, kPoints>& paper_table_vi_vii() {
  static const std::array<std::array<double, 3>, kPoints> rows = {{
      {0.0003, -0.0020, 0.0004},   // HOME
      {-0.0136, 0.0049, -0.0149},  // P1
      {-0.0010, 0.0002, -0.0009},  // P2
      {-0.0057, 0.0006, -0.0038},  // P3
      {-0.0321, 0.0001, -0.0162},  // P4
      {-0.0710, -0.0066, -0.0258}, // P5
      {-0.0158, -0.0029, -0.0037}, // P6
      {0.0066, 0.0018, 0.0007},    // P7
      {0.0128, 0.0047, -0.0003},   // P8
      {0.0158, 0.0074, -0.0027},   // P9
      {0.0079, 0.0045, -0.0026},   // P10
  }};
  return rows;
}

PaperTableCheck paper_table_check(const kinematics::Robot& arm) {
  PaperTableCheck check;
  const auto trajectory = kinematics::paper_trajectory();
  const double to_inch = kinematics::millimetres_per(arm.unit) / kMillimetresPerInch;
  for (std::size_t k = 0; k < static_cast<std::size_t>(kPoints) && k < trajectory.size(); ++k) {
    const kinematics::JointVector& q = trajectory[k].joints;
    kinematics::JointVector row;
    for (int i = 0; i < kAxes; ++i)
      row[i] = paper_table_iii()[k][static_cast<std::size_t>(i)];
    const Eigen::Vector3d p0 = kinematics::fk_dh(arm.dh, q).block<3, 1>(0, 3);
    const Eigen::Vector3d rad = (kinematics::fk_dh(arm.dh, q + row).block<3, 1>(0, 3) - p0) * to_inch;
    const Eigen::Vector3d deg =
        (kinematics::fk_dh(arm.dh, q + row * (kinematics::kPi / 180.0)).block<3, 1>(0, 3) - p0) * to_inch;
    for (int c = 0; c < 3; ++c) {
      const double printed = paper_table_vi_vii()[k][static_cast<std::size_t>(c)];
      check.recomputed_in[k][static_cast<std::size_t>(c)] = rad[c];
      check.max_difference_in = std::max(check.max_difference_in, std::abs(rad[c] - printed));
      check.max_difference_if_degrees_in = std::max(check.max_difference_if_degrees_in, std::abs(deg[c] - printed));
    }
  }
  return check;
}

double improvement_over_switch_only(const StudyResult& result, emulator::SwitchType type, Strategy strategy) {
  const Summary* base = find_summary(result, type, Strategy::SwitchOnly);
  const Summary* other = find_summary(result, type, strategy);
  if (base == nullptr || other == nullptr || !(base->tool_error_mm.mean > 0.0))
    return std::nan("");
  return 1.0 - other->tool_error_mm.mean / base->tool_error_mm.mean;
}

std::string summary_text(const StudyResult& result, const PaperTableCheck& paper) {
  std::string out;
  out += fmt::format("Accuracy study: {} cycles per switch type and strategy, seed {}, five axes homed together (F8)\n",
                     result.options.cycles, result.options.seed);
  out += "joint error = believed - true (motor counts: 16000 per motor revolution; um at the 50 mm switch lever);\n";
  out += "tool error = |FK(true joints) - FK(believed joints)| over HOME, P1..P10\n\n";
  out += fmt::format("{:<20} {:<13} {:>5} {:>8} {:>8} {:>8} {:>7} {:>7} {:>7} {:>8} {:>8} {:>8} {:>9} {:>5} {:>5}\n",
                     "switch", "strategy", "fail", "j.mean", "j.p99", "j.max", "um.mean", "um.p99", "um.max",
                     "mm.mean", "mm.p99", "mm.max", "in.max", "slip", "warn");
  out += fmt::format("{:<20} {:<13} {:>5} {:>8} {:>8} {:>8} {:>7} {:>7} {:>7} {:>8} {:>8} {:>8} {:>9} {:>5} {:>5}\n",
                     "", "", "", "counts", "counts", "counts", "", "", "", "", "", "", "", "", "");
  for (const Summary& s : result.summaries) {
    out += fmt::format(
        "{:<20} {:<13} {:>5} {:>8.2f} {:>8.2f} {:>8.2f} {:>7.1f} {:>7.1f} {:>7.1f} {:>8.4f} {:>8.4f} {:>8.4f} {:>9.6f} {:>5} "
        "{:>5}\n",
        emulator::to_string(s.switch_type), to_string(s.strategy), s.failed_cycles, s.joint_error_counts.mean,
        s.joint_error_counts.p99, s.joint_error_counts.max, s.joint_error_um.mean, s.joint_error_um.p99,
        s.joint_error_um.max, s.tool_error_mm.mean, s.tool_error_mm.p99, s.tool_error_mm.max,
        s.tool_error_mm.max / kMillimetresPerInch, s.neighbour_pulse, s.index_warnings);
  }
  out += "\n(slip: axes homed one index period or more off; warn: the master's index-distance warning fired)\n\n";
  out += "Joint error per axis and per direction of the final approach (dir: the method's Df, the direction of the\n"
         "index crossing), signed, believed - true in counts. Homed on the index the model leaves floor(x) - x, in\n"
         "(-1, 0]: mean -1/2, mean |e| 1/2 (the index edges lie on count boundaries), the same in both directions.\n";
  out += fmt::format("{:<20} {:<13} {:<4} {:>3} {:>6} {:>8} {:>8} {:>8} {:>8}\n", "switch", "strategy", "axis", "dir",
                     "n", "mean", "mean|e|", "min", "max");
  for (const Summary& s : result.summaries) {
    for (std::size_t i = 0; i < s.per_axis_signed.size(); ++i) {
      if (s.per_axis_signed[i].n == 0)
        continue;
      out += signed_row(s, fmt::format("j{}", i + 1), direction_text(axis_direction(result, s, i)),
                        s.per_axis_signed[i]);
    }
    out += signed_row(s, "all", "-", s.per_direction[direction_slot(-1)]);
    out += signed_row(s, "all", "+", s.per_direction[direction_slot(+1)]);
  }
  out += "\n";
  out += "Improvement over switch only (mean tool error), beside the paper's conclusion:\n";
  for (const emulator::SwitchType type : result.options.switch_types) {
    for (const Strategy strategy : result.options.strategies) {
      if (strategy == Strategy::SwitchOnly)
        continue;
      const Summary* s = find_summary(result, type, strategy);
      const double gain = improvement_over_switch_only(result, type, strategy);
      if (s == nullptr || std::isnan(gain))
        continue;
      out += fmt::format("  {:<36} {:7.2f} %  (paper: about {:.0f} %)   max tool error {:.5f} mm (paper: under {} mm)\n",
                         label(type, strategy), 100.0 * gain, kPaperImprovementPercent, s->tool_error_mm.max,
                         kPaperIndexErrorMm);
    }
  }
  if (!result.touch_probe_available)
    out += "  touch probe: not run (Master::home_all_by_touch_probe is not available in this build)\n";
  out += fmt::format(
      "\nPaper, Table III: its values are joint errors in RADIANS. Row k+1 (Exp 1..Exp 11) applied at point k\n"
      "(HOME, P1..P10) reproduces Tables VI/VII within {:.4f} in (the rounding of Table III's 4 decimals);\n"
      "read as degrees the same rows miss by up to {:.4f} in. The paper's conclusion is internally loose:\n"
      "its Table VI maximum is 0.0710 in = 1.80 mm, so 'under 0.025 mm' would be a 98.6 % improvement, not 72 %.\n",
      paper.max_difference_in, paper.max_difference_if_degrees_in);
  if (result.options.trajectory_sample > 0) {
    out += fmt::format(
        "\nCross-check over the bus (--trajectory-sample {}: cycles 0, {}, ... of each block): after the cycle's\n"
        "homing the robot runs HOME..P10 over the sim: bus (ds402-master trajectory's library, profile position);\n"
        "measured = FK(true) - FK(nominal) from the drives' truth 0x4000:1 at each point, formula = the study's\n"
        "FK(true joints) - FK(believed joints) from the joint errors after homing. They must agree within the\n"
        "positioning tolerance the run reports at each point (0x6067 window + target rounding, through the Jacobian).\n",
        result.options.trajectory_sample,
        std::max(1, result.options.cycles / std::max(1, result.options.trajectory_sample)));
    out += fmt::format("{:<20} {:<13} {:>7} {:>6} {:>8} {:>18} {:>14}\n", "switch", "strategy", "sampled", "failed",
                       "outside", "max disagreement", "max tolerance");
    for (const Summary& s : result.summaries) {
      out += fmt::format("{:<20} {:<13} {:>7} {:>6} {:>8} {:>15.3f} um {:>11.3f} um\n",
                         emulator::to_string(s.switch_type), to_string(s.strategy), s.trajectory_samples,
                         s.trajectory_failed, s.trajectory_outside, 1000.0 * s.trajectory_max_disagreement_mm,
                         1000.0 * s.trajectory_max_tolerance_mm);
    }
  }
  return out;
}

std::string hazard_text(const HazardResult& hazard) {
  std::string out;
  out += fmt::format(
      "Switch-to-index hazard: node {}, {}, method 3/5 (switch + index), {} homings per point; index period {:.0f} "
      "counts = {:.2f} deg at the output\n",
      hazard.options.node, emulator::to_string(hazard.options.switch_type), hazard.options.homings,
      hazard.index_period_counts, hazard.index_period_deg);
  out += fmt::format("{:>10} {:>8} {:>7} {:>7} {:>10} {:>10}   (switch repeatability +-{:.0f} counts, warning margin {:.0f})\n",
                     "d counts", "d / P", "homed", "slip", "warned", "slip+warn",
                     hazard.points.empty() ? 0.0 : hazard.points.front().repeatability_counts,
                     hazard.points.empty() ? 0.0 : hazard.points.front().margin_counts);
  for (const HazardPoint& p : hazard.points) {
    out += fmt::format("{:>10.0f} {:>8.3f} {:>7} {:>7} {:>10} {:>10}\n", p.edge_to_index_counts, p.fraction_of_period,
                       p.homings - p.failed, p.neighbour_pulse, p.warnings, p.warned_neighbour);
  }
  int slips = 0;
  int slips_warned = 0;
  for (const HazardPoint& p : hazard.points) {
    slips += p.neighbour_pulse;
    slips_warned += p.warned_neighbour;
  }
  out += fmt::format("{} homings took the neighbouring index pulse; the master warned for {} of them.\n", slips,
                     slips_warned);
  return out;
}

void write_summary_json(const std::filesystem::path& file, const StudyResult& result, const PaperTableCheck& paper,
                        const HazardResult* hazard) {
  nlohmann::json j;
  j["schema"] = "ds402-study/summary/1";  // docs/JSON.md
  j["version"] = std::string(ds402::kVersion);
  j["cycles_per_block"] = result.options.cycles;
  j["seed"] = result.options.seed;
  j["min_wake_interval_ms"] = std::chrono::duration<double, std::milli>(result.options.min_wake_interval).count();
  j["touch_probe_available"] = result.touch_probe_available;
  // Virtual time of every cycle (a sum over the rows). How long the run took
  // on this machine is timing.json's: it differs from run to run.
  j["trajectory_sample"] = result.options.trajectory_sample;
  j["simulated_s"] = result.simulated_s;
  nlohmann::json blocks = nlohmann::json::array();
  for (const Summary& s : result.summaries) {
    nlohmann::json b;
    b["switch_type"] = emulator::to_string(s.switch_type);
    b["strategy"] = to_string(s.strategy);
    b["cycles"] = s.cycles;
    b["failed_cycles"] = s.failed_cycles;
    b["joint_error_counts"] = spread_json(s.joint_error_counts);
    b["joint_error_sigma_counts"] = s.joint_error_sigma_counts;
    nlohmann::json axes = nlohmann::json::array();
    for (std::size_t i = 0; i < s.per_axis_signed.size(); ++i) {
      nlohmann::json a = signed_json(s.per_axis_signed[i]);
      a["axis"] = i + 1;
      a["final_direction"] = axis_direction(result, s, i);
      axes.push_back(a);
    }
    b["joint_error_counts_per_axis"] = axes;
    b["joint_error_counts_per_direction"] = {{"negative", signed_json(s.per_direction[direction_slot(-1)])},
                                             {"positive", signed_json(s.per_direction[direction_slot(+1)])}};
    b["joint_error_urad"] = spread_json(s.joint_error_urad);
    b["joint_error_um_at_lever"] = spread_json(s.joint_error_um);
    b["tool_error_mm"] = spread_json(s.tool_error_mm);
    b["tool_error_in_max"] = s.tool_error_mm.max / kMillimetresPerInch;
    nlohmann::json points = nlohmann::json::array();
    for (const Spread& p : s.per_point_mm)
      points.push_back(spread_json(p));
    b["tool_error_mm_per_point"] = points;
    b["neighbour_pulse_axes"] = s.neighbour_pulse;
    b["index_warnings"] = s.index_warnings;
    if (result.options.trajectory_sample > 0) {
      b["trajectory_check"] = {{"sampled_cycles", s.trajectory_samples},
                               {"failed", s.trajectory_failed},
                               {"outside_tolerance", s.trajectory_outside},
                               {"max_disagreement_um", 1000.0 * s.trajectory_max_disagreement_mm},
                               {"tolerance_um", 1000.0 * s.trajectory_max_tolerance_mm}};
    }
    const double gain = improvement_over_switch_only(result, s.switch_type, s.strategy);
    if (!std::isnan(gain) && s.strategy != Strategy::SwitchOnly)
      b["improvement_over_switch_only"] = gain;
    blocks.push_back(b);
  }
  j["summaries"] = blocks;
  j["paper"] = {{"improvement_percent", kPaperImprovementPercent},
                {"index_error_mm", kPaperIndexErrorMm},
                {"table_iii_unit", "rad"},
                {"table_vi_vii_max_difference_in", paper.max_difference_in},
                {"table_vi_vii_max_difference_if_degrees_in", paper.max_difference_if_degrees_in}};
  if (hazard != nullptr) {
    nlohmann::json h;
    h["node"] = hazard->options.node;
    h["switch_type"] = emulator::to_string(hazard->options.switch_type);
    h["index_period_counts"] = hazard->index_period_counts;
    h["simulated_s"] = hazard->simulated_s;
    nlohmann::json pts = nlohmann::json::array();
    for (const HazardPoint& p : hazard->points) {
      pts.push_back({{"edge_to_index_counts", p.edge_to_index_counts},
                     {"fraction_of_period", p.fraction_of_period},
                     {"homings", p.homings},
                     {"failed", p.failed},
                     {"neighbour_pulse", p.neighbour_pulse},
                     {"warnings", p.warnings},
                     {"warned_neighbour", p.warned_neighbour}});
    }
    h["points"] = pts;
    j["hazard"] = h;
  }
  open_for_writing(file) << j.dump(2) << '\n';
}

void write_hazard_csv(const std::filesystem::path& file, const HazardResult& hazard) {
  std::ofstream out = open_for_writing(file);
  out << "edge_to_index_counts,fraction_of_period,homings,failed,neighbour_pulse,warnings,warned_neighbour\n";
  for (const HazardPoint& p : hazard.points) {
    out << fmt::format("{:.1f},{:.5f},{},{},{},{},{}\n", p.edge_to_index_counts, p.fraction_of_period, p.homings,
                       p.failed, p.neighbour_pulse, p.warnings, p.warned_neighbour);
  }
}

namespace {

// One colour per switch type (the per-point plots: mean and p99 of a type
// share it) and per strategy (the comparison and spread figures), from the
// ColorBrewer Set1 and Dark2 palettes: distinct, and readable by most
// colour-blind readers.
std::string_view colour_of(emulator::SwitchType type) {
  switch (type) {
    case emulator::SwitchType::MicroSwitch:
      return "#e41a1c";
    case emulator::SwitchType::InductiveProximity:
      return "#377eb8";
    case emulator::SwitchType::Optical:
      return "#4daf4a";
  }
  return "#000000";
}

std::string_view colour_of(Strategy strategy) {
  switch (strategy) {
    case Strategy::SwitchOnly:
      return "#d95f02";
    case Strategy::SwitchIndex:
      return "#1b9e77";
    case Strategy::AndWired:
      return "#7570b3";
    case Strategy::TouchProbe:
      return "#e7298a";
  }
  return "#000000";
}

/// Nearest-rank quantile of sorted values (as spread_of's p99).
double quantile(const std::vector<double>& sorted, double q) {
  const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(sorted.size())));
  return sorted[std::clamp<std::size_t>(rank, 1, sorted.size()) - 1];
}

/// The largest tool error over HOME..P10 of each complete cycle of a block, sorted.
std::vector<double> worst_per_cycle(const StudyResult& result, emulator::SwitchType type, Strategy strategy) {
  std::vector<double> values;
  for (const CycleResult& c : result.cycles) {
    if (c.switch_type != type || c.strategy != strategy || !c.complete)
      continue;
    values.push_back(*std::max_element(c.tool_error_norm_mm.begin(), c.tool_error_norm_mm.end()));
  }
  std::sort(values.begin(), values.end());
  return values;
}

/// The log axis of the comparison and spread figures, whole decades: from the
/// one below the lowest value (with room: the lowest points clear the frame)
/// to the one above `headroom` times the highest (room for labels above).
std::pair<double, double> log_axis(double lo, double hi, double headroom) {
  return {std::pow(10.0, std::floor(std::log10(lo / 1.5))), std::pow(10.0, std::ceil(std::log10(headroom * hi)))};
}

/// The x position of a block in the grouped figures: one group per switch
/// type, one slot per strategy, a gap between groups.
double slot_x(std::size_t type_index, std::size_t strategy_index, std::size_t strategies) {
  return static_cast<double>(type_index * (strategies + 1) + strategy_index);
}

std::string group_xtics(const StudyResult& result) {
  std::string tics;
  const std::size_t n = result.options.strategies.size();
  for (std::size_t t = 0; t < result.options.switch_types.size(); ++t) {
    tics += fmt::format("{}'{}' {}", t == 0 ? "" : ", ", emulator::to_string(result.options.switch_types[t]),
                        slot_x(t, 0, n) + 0.5 * static_cast<double>(n - 1));
  }
  return tics;
}

}  // namespace

std::string write_plots(const std::filesystem::path& dir, const StudyResult& result, const HazardResult* hazard) {
  // per_point.dat: one block per strategy (blank-line separated pairs for gnuplot's index),
  // columns: point number, then mean and p99 per switch type.
  {
    std::ofstream dat = open_for_writing(dir / "per_point.dat");
    for (const Strategy strategy : result.options.strategies) {
      dat << "# " << to_string(strategy) << "\n";
      for (std::size_t k = 0; k < static_cast<std::size_t>(kPoints); ++k) {
        dat << k;
        for (const emulator::SwitchType type : result.options.switch_types) {
          const Summary* s = find_summary(result, type, strategy);
          dat << fmt::format(" {:.6e} {:.6e}", s ? s->per_point_mm[k].mean : 0.0, s ? s->per_point_mm[k].p99 : 0.0);
        }
        dat << '\n';
      }
      dat << "\n\n";
    }
  }
  // tool_error.dat (the comparison at a glance) and spread.dat (per cycle):
  // one gnuplot index per strategy, one row per switch type at its slot.
  //   tool_error.dat: x, mean, p99 of |tool error| over every point of every cycle (the summary's)
  //   spread.dat:     x, q1, min, max, q3, median of each cycle's largest |tool error| over HOME..P10
  const std::size_t strategies = result.options.strategies.size();
  // Log-axis bounds of each figure: [lo, hi] of what it shows.
  std::pair<double, double> means{std::numeric_limits<double>::infinity(), 0.0};
  std::pair<double, double> spreads = means;
  std::string labels;
  bool any = false;
  {
    std::ofstream comparison = open_for_writing(dir / "tool_error.dat");
    std::ofstream spread = open_for_writing(dir / "spread.dat");
    comparison << "# x mean_mm p99_mm, per strategy (index) and switch type (row)\n";
    spread << "# x q1_mm min_mm max_mm q3_mm median_mm of each cycle's largest tool error, per strategy and switch type\n";
    for (std::size_t si = 0; si < strategies; ++si) {
      const Strategy strategy = result.options.strategies[si];
      comparison << "# " << to_string(strategy) << '\n';
      spread << "# " << to_string(strategy) << '\n';
      for (std::size_t ti = 0; ti < result.options.switch_types.size(); ++ti) {
        const emulator::SwitchType type = result.options.switch_types[ti];
        const Summary* s = find_summary(result, type, strategy);
        const std::vector<double> worst = worst_per_cycle(result, type, strategy);
        if (s == nullptr || worst.empty() || !(s->tool_error_mm.mean > 0.0) || !(worst.front() > 0.0))
          continue;  // nothing a log axis can show
        any = true;
        const double x = slot_x(ti, si, strategies);
        comparison << fmt::format("{} {:.6e} {:.6e}\n", x, s->tool_error_mm.mean, s->tool_error_mm.p99);
        spread << fmt::format("{} {:.6e} {:.6e} {:.6e} {:.6e} {:.6e}\n", x, quantile(worst, 0.25), worst.front(),
                              worst.back(), quantile(worst, 0.75), quantile(worst, 0.5));
        means = {std::min(means.first, s->tool_error_mm.mean), std::max(means.second, s->tool_error_mm.p99)};
        spreads = {std::min(spreads.first, worst.front()), std::max(spreads.second, worst.back())};
        const double gain = improvement_over_switch_only(result, type, strategy);
        const std::string text = strategy == Strategy::SwitchOnly || std::isnan(gain)
                                     ? fmt::format("{:.3f} mm", s->tool_error_mm.mean)
                                     : fmt::format("-{:.1f} %", 100.0 * gain);
        labels += fmt::format("set label '{}' at {}, {:.6e} center rotate by 90 offset 0,2.6 font ',9'\n", text, x,
                              s->tool_error_mm.p99);
      }
      comparison << "\n\n";
      spread << "\n\n";
    }
  }
  std::ofstream gp = open_for_writing(dir / "plots.gp");
  gp << "# Made by ds402-study; run: gnuplot plots.gp (in this folder)\n"
        "set terminal pngcairo size 960,600 noenhanced font 'Sans,11'\n"
        "set grid\n";
  if (any) {
    const double x1 = slot_x(result.options.switch_types.size() - 1, strategies - 1, strategies) + 0.7;
    const auto axes = [&](std::pair<double, double> range, double headroom) {
      const auto [y0, y1] = log_axis(range.first, range.second, headroom);
      return fmt::format(
          "set logscale y\nset format y '%g'\nset yrange [{:g}:{:g}]\nset xrange [-0.7:{}]\nset xtics ({}) scale 0\n"
          "set grid noxtics ytics mytics\nset key below horizontal maxcols 4 spacing 1.2\nunset xlabel\n",
          y0, y1, x1, group_xtics(result));
    };
    gp << "set output 'tool_error.png'\n"
       << fmt::format("set title \"Tool error over HOME..P10 by home switch and homing strategy, {} cycles each\\n"
                      "labels: mean tool error with the switch alone; with the index, how much less it is\"\n",
                      result.options.cycles)
       << axes(means, 5.0) << "set ylabel 'tool error |FK(true) - FK(believed)|, mm (log scale)'\n" << labels << "plot ";
    for (std::size_t si = 0; si < strategies; ++si) {
      const Strategy strategy = result.options.strategies[si];
      gp << fmt::format("'tool_error.dat' index {0} using 1:2:(0):($3-$2) with vectors nohead lc rgb '{1}' notitle, "
                        "'tool_error.dat' index {0} using 1:2 with points pt 7 ps 1.6 lc rgb '{1}' title '{2} mean', "
                        "'tool_error.dat' index {0} using 1:3 with points pt 9 ps 1.4 lc rgb '{1}' title '{2} p99'{3}",
                        si, colour_of(strategy), to_string(strategy), si + 1 < strategies ? ", " : "\n");
    }
    gp << "unset label\n"
          "set output 'spread.png'\n"
       << fmt::format("set title \"Spread over the cycles: the largest tool error over HOME..P10 in each of {} cycles\\n"
                      "box: quartiles, thick bar: median, whiskers: min and max\"\n",
                      result.options.cycles)
       << axes(spreads, 1.5) << "set ylabel 'largest tool error in one cycle, mm (log scale)'\nset boxwidth 0.6\n"
                           "set style fill solid 0.35 border\nplot ";
    for (std::size_t si = 0; si < strategies; ++si) {
      const Strategy strategy = result.options.strategies[si];
      gp << fmt::format("'spread.dat' index {0} using 1:2:3:4:5 with candlesticks whiskerbars 0.5 lc rgb '{1}' "
                        "title '{2}', 'spread.dat' index {0} using 1:6:6:6:6 with candlesticks lc rgb '{1}' lw 3 "
                        "notitle{3}",
                        si, colour_of(strategy), to_string(strategy), si + 1 < strategies ? ", " : "\n");
    }
    gp << "unset logscale y\nset format y '% h'\nset style fill empty\nset grid xtics ytics nomytics\n";
  }
  gp << "set key below vertical maxrows 2\nset xrange [*:*]\nset yrange [0:*]\n"
        "set xlabel 'trajectory point'\nset ylabel 'tool error |FK(true) - FK(believed)|, mm'\n"
        "set xtics ('HOME' 0, 'P1' 1, 'P2' 2, 'P3' 3, 'P4' 4, 'P5' 5, 'P6' 6, 'P7' 7, 'P8' 8, 'P9' 9, 'P10' 10) "
        "scale 1\n";
  int block = 0;
  for (const Strategy strategy : result.options.strategies) {
    gp << fmt::format("set output 'error_{}.png'\nset title 'Tool error per point: {} ({} cycles per switch type)'\n",
                      to_string(strategy), to_string(strategy), result.options.cycles);
    gp << "plot ";
    int column = 2;
    bool first = true;
    for (const emulator::SwitchType type : result.options.switch_types) {
      if (!first)
        gp << ", ";
      first = false;
      gp << fmt::format("'per_point.dat' index {0} using 1:{1} with linespoints pt 7 lc rgb '{4}' title '{2} mean', "
                        "'per_point.dat' index {0} using 1:{3} with lines dashtype 2 lc rgb '{4}' title '{2} p99'",
                        block, column, emulator::to_string(type), column + 1, colour_of(type));
      column += 2;
    }
    gp << "\n";
    ++block;
  }
  if (hazard != nullptr) {
    std::ofstream dat = open_for_writing(dir / "hazard.dat");
    for (const HazardPoint& p : hazard->points) {
      const double n = std::max(1, p.homings - p.failed);
      dat << fmt::format("{:.5f} {:.5f} {:.5f}\n", p.fraction_of_period, p.neighbour_pulse / n, p.warnings / n);
    }
    gp << "set output 'hazard.png'\nset title 'Switch + index homing: neighbouring index pulse taken, by where the "
          "switch edge lies'\n"
          "set xtics auto\nset xrange [0:1]\nset xlabel 'distance from the switch edge to the home index / index period'\n"
          "set ylabel 'fraction of homings'\nset yrange [0:1.05]\nset key below horizontal\n"
          "plot 'hazard.dat' using 1:2 with linespoints pt 7 lc rgb '#d95f02' title 'took the neighbouring pulse', "
          "'hazard.dat' using 1:3 with lines dashtype 2 lw 2 lc rgb '#1b9e77' title 'master warned (index_distance)'\n";
  }
  gp.close();
  if (const auto error = master::run_gnuplot("plots.gp", dir))
    return *error;
  return fmt::format("plots: {}/{}error_<strategy>.png{} (gnuplot)", dir.string(),
                     any ? "tool_error.png, spread.png, " : "", hazard ? ", hazard.png" : "");
}

std::string write_report(const std::filesystem::path& dir, const StudyResult& result, const HazardResult* hazard,
                         const PaperTableCheck& paper, bool plots) {
  std::string text = summary_text(result, paper);
  if (hazard != nullptr)
    text += "\n" + hazard_text(*hazard);
  {
    std::ofstream out = open_for_writing(dir / "summary.txt");
    out << text;
  }
  write_summary_json(dir / "summary.json", result, paper, hazard);
  if (hazard != nullptr)
    write_hazard_csv(dir / "hazard.csv", *hazard);
  if (plots)
    text += "\n" + write_plots(dir, result, hazard) + "\n";
  return text;
}

std::string timing_text(const RunTiming& study, const RunTiming* hazard) {
  const auto line = [](std::string_view what, const RunTiming& t) {
    return fmt::format("{}: {:.0f} simulated s in {:.1f} s wall, {:.1f} s CPU ({} threads): {:.0f} simulated s per "
                       "wall s, {:.0f} per CPU s\n",
                       what, t.simulated_s, t.wall_s, t.cpu_s, t.threads, t.wall_s > 0.0 ? t.simulated_s / t.wall_s : 0.0,
                       t.cpu_s > 0.0 ? t.simulated_s / t.cpu_s : 0.0);
  };
  std::string out = line("Speed, study", study);
  if (hazard != nullptr)
    out += line("Speed, hazard sweep", *hazard);
  return out;
}

void write_timing_json(const std::filesystem::path& file, const RunTiming& study, const RunTiming* hazard,
                       double total_wall_s, double total_cpu_s) {
  const auto timing_json = [](const RunTiming& t) {
    return nlohmann::json{{"simulated_s", t.simulated_s},
                          {"wall_s", t.wall_s},
                          {"cpu_s", t.cpu_s},
                          {"threads", t.threads},
                          {"simulated_s_per_wall_s", t.wall_s > 0 ? t.simulated_s / t.wall_s : 0.0},
                          {"simulated_s_per_cpu_s", t.cpu_s > 0 ? t.simulated_s / t.cpu_s : 0.0}};
  };
  nlohmann::json j;
  j["version"] = std::string(ds402::kVersion);
  j["note"] = "how long this run took on this machine; not a result of the study (it differs from run to run)";
  j["study"] = timing_json(study);
  if (hazard != nullptr)
    j["hazard"] = timing_json(*hazard);
  j["total_wall_s"] = total_wall_s;
  j["total_cpu_s"] = total_cpu_s;
  open_for_writing(file) << j.dump(2) << '\n';
}

void write_merge_timing_json(const std::filesystem::path& file, const std::vector<std::filesystem::path>& shards) {
  nlohmann::json j;
  j["version"] = std::string(ds402::kVersion);
  j["note"] = "a merge: each shard's timing.json as it ran; not a result of the study";
  nlohmann::json list = nlohmann::json::array();
  for (const std::filesystem::path& dir : shards) {
    std::ifstream in(dir / "timing.json");
    nlohmann::json timing = nlohmann::json::parse(in, nullptr, false);
    list.push_back({{"folder", dir.string()}, {"timing", timing.is_discarded() ? nlohmann::json() : timing}});
  }
  j["shards"] = list;
  open_for_writing(file) << j.dump(2) << '\n';
}

}  // namespace study
