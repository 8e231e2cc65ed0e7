#pragma once
// `ds402-master trajectory`: the output of master::run_trajectory()
// (master/trajectory.hpp), one run per repeat: the per-point table in the
// layout of the paper's Tables IV/V (tool points) and VI/VII (errors), the
// --json document, the CSV and the gnuplot PNG of the error along the
// trajectory, and the per-point mean / max over the repeats.
//
// Where each number comes from (the README's "Three quantities"):
//   nominal  = FK(q_nominal), the point's joints (Tables I/II);
//   believed = FK(q_read), 0x6064 of each drive at arrival (GetAbsolutePosition's angles);
//   true     = FK(q_true), 0x4000:1 of each drive (the emulator's physics; a
//              real drive has no such object);
//   error    = true - nominal, in mm and in the robot's unit.

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "master/trajectory.hpp"

namespace ds402_master {

/// How `trajectory --home` homes: `method` for every axis, or with
/// `switch_only` each axis's configured method without its index step
/// (cia402::switch_only_method: 3 -> 19, 5 -> 21). Changes the axes' methods in
/// `robot`, so that bring-up writes them with their home offsets
/// (cia402::home_offset_for). Returns what is wrong with the choice, or nullopt.
std::optional<std::string> choose_homing_methods(cia402::RobotSettings& robot, std::optional<int> method,
                                                 bool switch_only);

/// One table line per string (no trailing newline), `repeat` 1-based.
std::vector<std::string> trajectory_table(const master::TrajectoryReport& report, int repeat,
                                          int repeats);
/// The homing error per axis from 0x4000:4, one line ("" without truth).
std::string homing_error_line(const master::TrajectoryReport& report,
                              const cia402::RobotSettings& robot);
/// Per point over the runs: mean and max of |error| (|positioning| without truth).
std::vector<std::string> repeat_summary(const std::vector<master::TrajectoryReport>& runs);

nlohmann::ordered_json trajectory_json(const master::TrajectoryReport& report,
                                       const cia402::RobotSettings& robot);
nlohmann::ordered_json repeat_summary_json(const std::vector<master::TrajectoryReport>& runs);

/// One row per point per run.
std::string trajectory_csv(const std::vector<master::TrajectoryReport>& runs);

/// Writes the PNG through gnuplot (one line per run: |error| in mm, or the
/// pose deviation without truth); nullopt on success, else what went wrong
/// and what to do (gnuplot missing: install gnuplot-nox).
std::optional<std::string> write_trajectory_plot(const std::vector<master::TrajectoryReport>& runs,
                                                 const std::string& png_path);

}  // namespace ds402_master
