#include "trajectory_command.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "cia402/homing_method.hpp"
#include "master/gnuplot.hpp"
#include "kinematics/types.hpp"

namespace ds402_master {

using json = nlohmann::ordered_json;
using master::TrajectoryPointReport;
using master::TrajectoryReport;

namespace {

json xyz(const kinematics::Position& p) { return json::array({p.x(), p.y(), p.z()}); }

std::string xyz_text(const kinematics::Position& p) {
  return fmt::format("{:>9.4f} {:>9.4f} {:>9.4f}", p.x(), p.y(), p.z());
}

constexpr const char* kBlank3 = "        -         -         -";

/// |error| in mm of a point, or |positioning| when there is no truth.
double plotted_mm(const TrajectoryReport& r, const TrajectoryPointReport& p) {
  const kinematics::Position& d = p.error ? *p.error : p.positioning;
  return d.norm() * r.millimetres_per_unit();
}

}  // namespace

std::optional<std::string> choose_homing_methods(cia402::RobotSettings& robot, std::optional<int> method,
                                                 bool switch_only) {
  if (method && switch_only)
    return std::string("--method and --switch-only both say how to home: give one");
  if (method) {
    if (!cia402::is_standard_homing_method(*method))
      return fmt::format("--method {} is not a CiA 402 homing method; use {}", *method,
                         cia402::homing_method_ranges());
    for (auto& a : robot.axes)
      a.homing.method = static_cast<std::int8_t>(*method);
  }
  if (switch_only) {
    for (auto& a : robot.axes) {
      const auto m = cia402::switch_only_method(a.homing.method);
      if (!m)
        return fmt::format("--switch-only: axis {} is configured with method {}, which homes on no "
                           "switch; configure a switch method (1-14 or 17-30) or give --method",
                           a.name, a.homing.method);
      a.homing.method = *m;
    }
  }
  return std::nullopt;
}

std::vector<std::string> trajectory_table(const TrajectoryReport& r, int repeat, int repeats) {
  std::vector<std::string> out;
  const auto unit = kinematics::to_string(r.unit);
  const double mm = r.millimetres_per_unit();
  out.push_back(fmt::format(
      "run {}/{} ({}): tool points in {} (Tables IV/V), error = true - nominal (Tables VI/VII)",
      repeat, repeats, master::to_string(r.mode), unit));
  if (!r.truth_available)
    out.push_back(fmt::format("{}: showing nominal and believed only; "
                              "\"pos. mm\" is the pose deviation believed - nominal",
                              r.truth_note));
  out.push_back(fmt::format("{:5} {:^29} {:^29} {:^29} {:^29} {:>9} {:>9} {:>8}", "point",
                            "nominal x y z", "believed x y z", "true x y z", "error dx dy dz mm",
                            "|err| mm", "|err| in", "pos. mm"));
  for (const auto& p : r.points) {
    const std::string truth = p.truth ? xyz_text(*p.truth) : kBlank3;
    std::string err = kBlank3;
    std::string norm = fmt::format("{:>9} {:>9}", "-", "-");
    if (p.error) {
      const kinematics::Position e = *p.error * mm;
      err = fmt::format("{:>9.4f} {:>9.4f} {:>9.4f}", e.x(), e.y(), e.z());
      norm = fmt::format("{:>9.4f} {:>9.6f}", e.norm(), p.error->norm() * mm /
                                                              kinematics::kMillimetresPerInch);
    }
    out.push_back(fmt::format("{:5} {} {} {} {} {} {:>8.4f}", p.name, xyz_text(p.nominal),
                              xyz_text(p.believed), truth, err, norm, p.positioning.norm() * mm));
  }
  if (r.truth_available) {
    out.push_back(fmt::format(
        "worst error {:.4f} mm at {}; positioning (believed - nominal) at most {:.4f} mm "
        "(0x6067 window + target rounding allow {:.4f} mm)",
        r.worst_error_mm(), r.worst_error_point(), r.worst_positioning_mm(),
        r.worst_tolerance_mm()));
  } else {
    out.push_back(fmt::format("worst pose deviation from the commanded point (believed - "
                              "nominal) {:.4f} mm (0x6067 window + target rounding allow {:.4f} "
                              "mm); the homing error is unknown without truth",
                              r.worst_positioning_mm(), r.worst_tolerance_mm()));
  }
  return out;
}

std::string homing_error_line(const TrajectoryReport& r, const cia402::RobotSettings& robot) {
  if (!r.truth_available || r.points.empty())
    return "";
  std::string line = "homing error (0x4000:4, believed - true):";
  for (const auto& a : r.points.front().axes) {
    const auto* s = robot.axis_by_node(a.node);
    if (!a.homing_error_counts || s == nullptr) {
      line += fmt::format("  {} -", a.axis);
      continue;
    }
    line += fmt::format("  {} {:+.2f} counts ({:+.5f} mdeg)", a.axis, *a.homing_error_counts,
                        1000.0 * *a.homing_error_counts / s->counts_per_output_degree());
  }
  return line;
}

std::vector<std::string> repeat_summary(const std::vector<TrajectoryReport>& runs) {
  std::vector<std::string> out;
  if (runs.empty())
    return out;
  const bool truth = std::all_of(runs.begin(), runs.end(),
                                 [](const TrajectoryReport& r) { return r.truth_available; });
  out.push_back(fmt::format("over {} runs, per point: {} in mm", runs.size(),
                            truth ? "|true - nominal|" : "|believed - nominal| (no truth)"));
  out.push_back(fmt::format("{:5} {:>9} {:>9} {:>4}", "point", "mean", "max", "n"));
  const json j = repeat_summary_json(runs);
  for (const auto& p : j["points"]) {
    out.push_back(fmt::format("{:5} {:>9.4f} {:>9.4f} {:>4}", p["point"].get<std::string>(),
                              p["mean_mm"].get<double>(), p["max_mm"].get<double>(),
                              p["runs"].get<int>()));
  }
  out.push_back(fmt::format("worst over all runs: {:.4f} mm", j["worst_mm"].get<double>()));
  return out;
}

json repeat_summary_json(const std::vector<TrajectoryReport>& runs) {
  std::vector<std::string> order;
  std::map<std::string, std::vector<double>> values;
  const bool truth = std::all_of(runs.begin(), runs.end(),
                                 [](const TrajectoryReport& r) { return r.truth_available; });
  for (const auto& r : runs) {
    for (const auto& p : r.points) {
      if (values.find(p.name) == values.end())
        order.push_back(p.name);
      const kinematics::Position& d = truth && p.error ? *p.error : p.positioning;
      values[p.name].push_back(d.norm() * r.millimetres_per_unit());
    }
  }
  json points = json::array();
  double worst = 0;
  for (const auto& name : order) {
    const auto& v = values[name];
    double sum = 0, max = 0;
    for (const double x : v) {
      sum += x;
      max = std::max(max, x);
    }
    worst = std::max(worst, max);
    points.push_back(json{{"point", name},
                          {"mean_mm", sum / static_cast<double>(v.size())},
                          {"max_mm", max},
                          {"runs", v.size()}});
  }
  return json{{"quantity", truth ? "error (true - nominal)" : "pose deviation (believed - nominal)"},
              {"points", points},
              {"worst_mm", worst}};
}

json trajectory_json(const TrajectoryReport& r, const cia402::RobotSettings& robot) {
  const double mm = r.millimetres_per_unit();
  json points = json::array();
  for (const auto& p : r.points) {
    json axes = json::array();
    for (const auto& a : p.axes) {
      json j{{"axis", a.axis},
             {"node", a.node},
             {"target_counts", a.target_counts},
             {"position_counts", a.position_counts},
             {"nominal_deg", kinematics::degrees(a.nominal_rad)},
             {"believed_deg", kinematics::degrees(a.believed_rad)},
             {"true_deg", a.true_rad ? json(kinematics::degrees(*a.true_rad)) : json(nullptr)},
             {"homing_error_counts",
              a.homing_error_counts ? json(*a.homing_error_counts) : json(nullptr)}};
      if (p.move.complete()) {
        for (const auto& m : p.move.axes) {
          if (m.node == a.node && m.arrival)
            j["arrival_s"] = std::chrono::duration<double>(*m.arrival).count();
        }
      }
      axes.push_back(j);
    }
    json point{{"point", p.name},
               {"nominal", xyz(p.nominal)},
               {"believed", xyz(p.believed)},
               {"true", p.truth ? xyz(*p.truth) : json(nullptr)},
               {"error_mm", p.error ? xyz(*p.error * mm) : json(nullptr)},
               {"error_norm_mm", p.error ? json(p.error->norm() * mm) : json(nullptr)},
               {"error_norm_in",
                p.error ? json(p.error->norm() * mm / kinematics::kMillimetresPerInch)
                        : json(nullptr)},
               {"positioning_mm", xyz(p.positioning * mm)},
               {"positioning_norm_mm", p.positioning.norm() * mm},
               {"tolerance_mm", p.tolerance * mm},
               {"arrival_spread_s", std::chrono::duration<double>(p.move.arrival_spread).count()},
               {"axes", axes}};
    points.push_back(point);
  }
  json homing = json::array();
  if (r.truth_available && !r.points.empty()) {
    for (const auto& a : r.points.front().axes) {
      const auto* s = robot.axis_by_node(a.node);
      homing.push_back(json{
          {"axis", a.axis},
          {"node", a.node},
          {"homing_error_counts", a.homing_error_counts ? json(*a.homing_error_counts) : json(nullptr)},
          {"homing_error_mdeg", a.homing_error_counts && s != nullptr
                                    ? json(1000.0 * *a.homing_error_counts /
                                           s->counts_per_output_degree())
                                    : json(nullptr)}});
    }
  }
  return json{{"ok", r.complete()},
              {"mode", master::to_string(r.mode)},
              {"unit", kinematics::to_string(r.unit)},
              {"truth_available", r.truth_available},
              {"truth_note", r.truth_note},
              {"duration_s", std::chrono::duration<double>(r.duration).count()},
              {"homing_error", homing},
              {"points", points},
              {"worst_error_mm", r.truth_available ? json(r.worst_error_mm()) : json(nullptr)},
              {"worst_error_point", r.truth_available ? json(r.worst_error_point()) : json(nullptr)},
              {"worst_positioning_mm", r.worst_positioning_mm()},
              {"positioning_tolerance_mm", r.worst_tolerance_mm()}};
}

std::string trajectory_csv(const std::vector<TrajectoryReport>& runs) {
  std::string out =
      "run,mode,point,nominal_x,nominal_y,nominal_z,believed_x,believed_y,believed_z,true_x,true_y,"
      "true_z,error_x_mm,error_y_mm,error_z_mm,error_mm,error_in,positioning_mm,tolerance_mm\n";
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const auto& r = runs[k];
    const double mm = r.millimetres_per_unit();
    for (const auto& p : r.points) {
      out += fmt::format("{},{},{},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f}", k + 1,
                         master::to_string(r.mode), p.name, p.nominal.x(), p.nominal.y(),
                         p.nominal.z(), p.believed.x(), p.believed.y(), p.believed.z());
      if (p.truth && p.error) {
        const kinematics::Position e = *p.error * mm;
        out += fmt::format(",{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.7f}",
                           p.truth->x(), p.truth->y(), p.truth->z(), e.x(), e.y(), e.z(), e.norm(),
                           e.norm() / kinematics::kMillimetresPerInch);
      } else {
        out += ",,,,,,,,";
      }
      out += fmt::format(",{:.6f},{:.6f}\n", p.positioning.norm() * mm, p.tolerance * mm);
    }
  }
  return out;
}

std::optional<std::string> write_trajectory_plot(const std::vector<TrajectoryReport>& runs,
                                                 const std::string& png_path) {
  if (runs.empty())
    return std::string("no run to plot");
  const bool truth = std::all_of(runs.begin(), runs.end(),
                                 [](const TrajectoryReport& r) { return r.truth_available; });
  if (!master::gnuplot_available()) {
    return fmt::format("--plot {}: gnuplot not found; install gnuplot-nox "
                       "(cmake/install-deps.sh does) or leave out --plot",
                       png_path);
  }
  if (!master::gnuplot_quoted(png_path))
    return fmt::format("--plot {}: the file name must not contain a quote", png_path);
  const std::filesystem::path script = std::filesystem::path(png_path + ".gp");
  {
    std::ofstream gp(script);
    if (!gp)
      return fmt::format("--plot: cannot write {}", script.string());
    gp << "# Made by ds402-master trajectory\n"
          "set terminal pngcairo size 900,540 noenhanced\n"
       << "set output '" << png_path << "'\n"
       << "set grid\nset key top left\n"
       << "set title '"
       << (truth ? "tool error along the trajectory: |FK(true) - FK(nominal)|"
                 : "pose deviation along the trajectory: |FK(believed) - FK(nominal)| (no truth)")
       << "'\nset xlabel 'trajectory point'\nset ylabel '"
       << (truth ? "|true - nominal|, mm" : "|believed - nominal|, mm") << "'\n";
    std::string tics;
    const auto& first = runs.front().points;
    for (std::size_t i = 0; i < first.size(); ++i)
      tics += fmt::format("{}'{}' {}", i == 0 ? "" : ", ", first[i].name, i);
    gp << "set xtics (" << tics << ")\n";
    for (std::size_t k = 0; k < runs.size(); ++k) {
      gp << "$run" << k + 1 << " << EOD\n";
      for (std::size_t i = 0; i < runs[k].points.size(); ++i)
        gp << fmt::format("{} {:.7f}\n", i, plotted_mm(runs[k], runs[k].points[i]));
      gp << "EOD\n";
    }
    gp << "plot ";
    for (std::size_t k = 0; k < runs.size(); ++k)
      gp << (k == 0 ? "" : ", ") << "$run" << k + 1 << " using 1:2 with linespoints title 'run "
         << k + 1 << " (" << master::to_string(runs[k].mode) << ")'";
    gp << "\n";
  }
  if (const auto error = master::run_gnuplot(script))
    return "--plot: " + *error;
  return std::nullopt;
}

}  // namespace ds402_master
