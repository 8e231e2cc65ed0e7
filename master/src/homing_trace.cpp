// The homing trace (homing_trace.hpp): TPDO samples, the latch as the drive's
// re-base of 0x6064, the CSV and the gnuplot figure.

#include "master/homing_trace.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "cia402/drive_state.hpp"
#include "cia402/objects.hpp"
#include "cia402/touch_probe_bits.hpp"
#include "master/gnuplot.hpp"

namespace master {

namespace od402 = cia402::od;
using cia402::DigitalInput;
using cia402::Statusword;

namespace {

constexpr std::int8_t kHomingMode = static_cast<std::int8_t>(cia402::OperationMode::Homing);

bool bit(std::uint16_t sw, Statusword b) { return cia402::has(sw, b); }

void add_event(HomingTraceSample& s, const std::string& what) {
  s.events += (s.events.empty() ? "" : "; ") + what;
}

// The little-endian value of an SDO upload, sign-extended from its size.
std::optional<std::int64_t> signed_value(const canopen::SdoResult& r) {
  if (r.error || r.data.empty() || r.data.size() > 8)
    return std::nullopt;
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < r.data.size(); ++i)
    v |= static_cast<std::uint64_t>(r.data[i]) << (8 * i);
  const unsigned bits = static_cast<unsigned>(8 * r.data.size());
  if (bits < 64 && (v >> (bits - 1)) != 0)
    v |= ~std::uint64_t{0} << bits;
  return static_cast<std::int64_t>(v);
}

// Events between the previous sample of the same node and this one.
void change_events(const HomingTraceSample* before, HomingTraceSample& now) {
  const auto input = [&](DigitalInput b, const char* name) {
    const bool on = cia402::has(now.digital_inputs, b);
    if (before == nullptr) {
      if (on)
        add_event(now, fmt::format("{} on (at start)", name));
    } else if (on != cia402::has(before->digital_inputs, b)) {
      add_event(now, fmt::format("{} {}", name, on ? "on" : "off"));
    }
  };
  input(DigitalInput::HomeSwitch, "home switch");
  input(DigitalInput::NegativeLimitSwitch, "negative limit");
  input(DigitalInput::PositiveLimitSwitch, "positive limit");
  if (before == nullptr)
    return;
  if (now.mode_display != before->mode_display)
    add_event(now, fmt::format("mode {}", now.mode_display));
  const auto status = [&](Statusword b, const char* name) {
    const bool on = bit(now.statusword, b);
    if (on != bit(before->statusword, b))
      add_event(now, fmt::format("{} {}", name, on ? "set" : "cleared"));
  };
  status(Statusword::TargetReached, "target reached (bit 10)");
  status(Statusword::HomingAttained, "homing attained (bit 12)");
  status(Statusword::HomingError, "homing error (bit 13)");
}

}  // namespace

std::string homing_phase(std::uint16_t sw, std::int8_t mode_display) {
  if (mode_display != kHomingMode)
    return fmt::format("mode {}", mode_display);
  const bool reached = bit(sw, Statusword::TargetReached);
  if (bit(sw, Statusword::HomingError))
    return reached ? "error" : "error (moving)";
  if (bit(sw, Statusword::HomingAttained))
    return reached ? "attained" : "attained (moving)";
  return reached ? "not started" : "in progress";
}

void analyse_homing_trace(HomingTrace& trace) {
  for (auto& s : trace.samples)
    s.events.clear();
  for (HomingTraceAxis& axis : trace.axes) {
    std::vector<std::size_t> mine;
    for (std::size_t i = 0; i < trace.samples.size(); ++i) {
      if (trace.samples[i].node == axis.node)
        mine.push_back(i);
    }
    // The latch: the largest step of 0x6064 that the velocity does not explain.
    std::optional<std::size_t> latch;
    double step = 0.0;
    for (std::size_t k = 1; k < mine.size(); ++k) {
      const HomingTraceSample& a = trace.samples[mine[k - 1]];
      const HomingTraceSample& b = trace.samples[mine[k]];
      const double dt = (b.time_ms - a.time_ms) / 1000.0;
      const double moved = 0.5 * (static_cast<double>(a.velocity) + static_cast<double>(b.velocity)) * dt;
      const double residual = static_cast<double>(b.position) - static_cast<double>(a.position) - moved;
      if (std::abs(residual) > kRebaseThreshold && std::abs(residual) > std::abs(step)) {
        latch = k;
        step = residual;
      }
    }
    axis.latch_ms.reset();
    axis.rebase_counts = 0.0;
    if (latch) {
      axis.latch_ms = trace.samples[mine[*latch]].time_ms;
      axis.rebase_counts = step;
    }
    const HomingTraceSample* before = nullptr;
    for (std::size_t k = 0; k < mine.size(); ++k) {
      HomingTraceSample& s = trace.samples[mine[k]];
      const bool pre = latch && k < *latch;
      s.position_homed = static_cast<double>(s.position) + (pre ? step : 0.0);
      change_events(before, s);
      if (latch && k == *latch) {
        add_event(s, fmt::format("latch: 0x6064 re-based by {:.0f} counts (the home reads 0x607C = {})", step,
                                 axis.home_offset));
      }
      before = &s;
    }
    if (latch || mine.empty())
      continue;
    // No step: the axis was in its homed frame already. With the drive's
    // latched edge E and home (0x2000), the latch is where the homed-frame
    // position, having passed E, passes the home moving Df (Df from E to home).
    std::optional<std::size_t> passed;
    if (axis.edge_homed && *axis.edge_homed != axis.home_offset) {
      const double home = axis.home_offset;
      const double edge = *axis.edge_homed;
      const double df = home > edge ? 1.0 : -1.0;
      bool past_edge = false;
      for (std::size_t k = 1; k < mine.size() && !passed; ++k) {
        const double a = trace.samples[mine[k - 1]].position_homed;
        const double b = trace.samples[mine[k]].position_homed;
        if (!past_edge && (a - edge) * df < 0.0 && (b - edge) * df >= 0.0)
          past_edge = true;
        else if (past_edge && (a - home) * df < 0.0 && (b - home) * df >= 0.0)
          passed = k;
      }
    }
    if (passed) {
      axis.latch_ms = trace.samples[mine[*passed]].time_ms;
      add_event(trace.samples[mine[*passed]],
                fmt::format("latch: the home (0x2000:4) passed moving {}, it reads 0x607C = {} (no re-base step: "
                            "0x6064 was in the homed frame already)",
                            axis.home_offset > *axis.edge_homed ? "+" : "-", axis.home_offset));
    } else {
      add_event(trace.samples[mine.back()],
                fmt::format("no latch step: 0x6064 was within {:.0f} counts of the homed frame already",
                            kRebaseThreshold));
    }
  }
}

// ---- recording ------------------------------------------------------------------

struct HomingTraceRecorder::State {
  explicit State(Master& m) : master(m), start(m.executor().now()) {}
  Master& master;
  canopen::TimePoint start;
  std::vector<std::uint8_t> nodes;
  bool recording = true;
  HomingTrace trace;
};

HomingTraceRecorder::HomingTraceRecorder(Master& master, std::vector<std::uint8_t> nodes)
    : state_(std::make_shared<State>(master)) {
  state_->nodes = std::move(nodes);
  for (const auto n : state_->nodes) {
    HomingTraceAxis a;
    a.node = n;
    if (const auto* s = master.robot().axis_by_node(n)) {
      a.axis = s->name;
      a.counts_per_degree = s->counts_per_output_degree();
    }
    state_->trace.axes.push_back(a);
  }
  std::weak_ptr<State> weak = state_;
  master.add_image_listener([weak](const ImageUpdate& u) {
    const auto st = weak.lock();
    if (!st || !st->recording)
      return;
    if (std::find(st->nodes.begin(), st->nodes.end(), u.node) == st->nodes.end())
      return;
    const DriveImage* d = st->master.image().drive(u.node);
    if (d == nullptr)
      return;
    HomingTraceSample s;
    s.time_ms = std::chrono::duration<double, std::milli>(u.time - st->start).count();
    s.node = u.node;
    s.tpdo = u.tpdo;
    s.statusword = d->statusword;
    s.mode_display = d->mode_display;
    s.position = d->position_actual;
    s.velocity = d->velocity_actual;
    s.digital_inputs = d->digital_inputs;
    st->trace.samples.push_back(s);
  });
}

HomingTraceRecorder::~HomingTraceRecorder() = default;

void HomingTraceRecorder::finish(std::function<void(HomingTrace)> done) {
  state_->recording = false;
  // One SDO read after another: 0x607C, 0x2000:8 and, if valid, :4 and :5 of
  // each axis. (A drive without 0x2000 aborts the read: the edge is left out.)
  using Step = std::function<void(std::function<void()>)>;
  auto steps = std::make_shared<std::vector<Step>>();
  auto st = state_;
  for (std::size_t i = 0; i < st->trace.axes.size(); ++i) {
    const std::uint8_t node = st->trace.axes[i].node;
    auto raw = std::make_shared<std::map<std::uint8_t, std::int64_t>>();
    const auto read = [st, node, raw](std::uint16_t index, std::uint8_t sub) {
      return [st, node, raw, index, sub](std::function<void()> next) {
        st->master.sdo_read(node, index, sub, [raw, index, sub, next](const canopen::SdoResult& r) {
          if (const auto v = signed_value(r))
            (*raw)[index == od402::k607c_home_offset ? 0 : sub] = *v;
          next();
        });
      };
    };
    steps->push_back(read(od402::k607c_home_offset, 0));
    steps->push_back(read(od402::k2000_home_switch_distance, od402::k2000_sub8_measurement_valid));
    steps->push_back([st, node, raw, read](std::function<void()> next) {
      const auto valid = raw->find(od402::k2000_sub8_measurement_valid);
      if (valid == raw->end() || valid->second == 0)
        return next();
      read(od402::k2000_home_switch_distance, od402::k2000_sub4_home_position_count)([read, next] {
        read(od402::k2000_home_switch_distance, od402::k2000_sub5_edge_position_count)(next);
      });
    });
    steps->push_back([st, i, raw](std::function<void()> next) {
      HomingTraceAxis& a = st->trace.axes[i];
      if (const auto o = raw->find(0); o != raw->end())
        a.home_offset = static_cast<std::int32_t>(o->second);
      const auto home = raw->find(od402::k2000_sub4_home_position_count);
      const auto edge = raw->find(od402::k2000_sub5_edge_position_count);
      if (home != raw->end() && edge != raw->end())
        a.edge_homed = static_cast<std::int32_t>(edge->second - home->second + a.home_offset);
      next();
    });
  }
  // The chain holds itself only through the pending step's callback.
  auto run = std::make_shared<std::function<void(std::size_t)>>();
  *run = [steps, self = std::weak_ptr<std::function<void(std::size_t)>>(run), st,
          done = std::move(done)](std::size_t k) {
    if (k == steps->size()) {
      analyse_homing_trace(st->trace);
      done(st->trace);
      return;
    }
    (*steps)[k]([next = self.lock(), k] { (*next)(k + 1); });
  };
  (*run)(0);
}

// ---- output ----------------------------------------------------------------------

std::string homing_trace_csv(const HomingTrace& trace) {
  std::string out =
      "time_ms,node,axis,tpdo,statusword,mode,phase,position_counts,position_homed_counts,"
      "position_homed_deg,velocity_counts_per_s,home_switch,negative_limit,positive_limit,"
      "target_reached,homing_attained,homing_error,events\n";
  std::map<std::uint8_t, const HomingTraceAxis*> axes;
  for (const auto& a : trace.axes)
    axes[a.node] = &a;
  for (const auto& s : trace.samples) {
    const HomingTraceAxis* a = axes.count(s.node) != 0 ? axes[s.node] : nullptr;
    out += fmt::format(
        "{:.3f},{},{},{},0x{:04X},{},{},{},{:.1f},{:.5f},{},{},{},{},{},{},{},\"{}\"\n", s.time_ms, s.node,
        a != nullptr ? a->axis : "", s.tpdo, s.statusword, s.mode_display, homing_phase(s.statusword, s.mode_display),
        s.position, s.position_homed, s.position_homed / (a != nullptr ? a->counts_per_degree : 1.0), s.velocity,
        cia402::has(s.digital_inputs, DigitalInput::HomeSwitch) ? 1 : 0,
        cia402::has(s.digital_inputs, DigitalInput::NegativeLimitSwitch) ? 1 : 0,
        cia402::has(s.digital_inputs, DigitalInput::PositiveLimitSwitch) ? 1 : 0,
        bit(s.statusword, Statusword::TargetReached) ? 1 : 0, bit(s.statusword, Statusword::HomingAttained) ? 1 : 0,
        bit(s.statusword, Statusword::HomingError) ? 1 : 0, s.events);
  }
  return out;
}

std::string homing_trace_png_path(const std::string& csv_path) {
  return std::filesystem::path(csv_path).replace_extension(".png").string();
}

namespace {

// Phase intervals of one axis: [from, to) ms with the phase word.
struct Interval {
  double from = 0.0;
  double to = 0.0;
  std::string phase;
};

std::vector<Interval> phase_intervals(const HomingTrace& trace, std::uint8_t node, double end_ms) {
  std::vector<Interval> out;
  for (const auto& s : trace.samples) {
    if (s.node != node)
      continue;
    const std::string p = homing_phase(s.statusword, s.mode_display);
    if (!out.empty() && out.back().phase == p)
      continue;
    if (!out.empty())
      out.back().to = s.time_ms;
    out.push_back(Interval{s.time_ms, end_ms, p});
  }
  return out;
}

// Fill colours of the phases (light, so the curve stays readable).
struct PositionView {
  double lo = 0.0;
  double hi = 0.0;
  std::optional<double> clipped_from;  ///< the first position, when it lies outside
};

PositionView position_view(const HomingTrace& trace, const HomingTraceAxis& a) {
  std::vector<const HomingTraceSample*> mine;
  for (const auto& s : trace.samples) {
    if (s.node == a.node)
      mine.push_back(&s);
  }
  PositionView v;
  v.lo = v.hi = a.home_offset;
  if (a.edge_homed) {
    v.lo = std::min(v.lo, static_cast<double>(*a.edge_homed));
    v.hi = std::max(v.hi, static_cast<double>(*a.edge_homed));
  }
  if (mine.empty())
    return v;
  std::size_t from = 0;
  const auto home_switch = [](const HomingTraceSample* s) {
    return cia402::has(s->digital_inputs, DigitalInput::HomeSwitch);
  };
  for (std::size_t k = 1; k < mine.size(); ++k) {
    if (home_switch(mine[k]) != home_switch(mine[0])) {
      from = k;
      break;
    }
  }
  for (std::size_t k = from; k < mine.size(); ++k) {
    v.lo = std::min(v.lo, mine[k]->position_homed);
    v.hi = std::max(v.hi, mine[k]->position_homed);
  }
  const double pad = std::max(0.12 * (v.hi - v.lo), 200.0);
  v.lo -= pad;
  v.hi += pad;
  const double first = mine.front()->position_homed;
  if (first < v.lo || first > v.hi)
    v.clipped_from = first;
  return v;
}

std::string phase_colour(const std::string& phase) {
  if (phase == "in progress")
    return "#cfe2f3";
  if (phase.rfind("attained", 0) == 0)
    return "#d9ead3";
  if (phase.rfind("error", 0) == 0)
    return "#f4cccc";
  return "#eeeeee";
}

}  // namespace

std::string homing_trace_gnuplot(const HomingTrace& trace, const std::string& csv_path,
                                 const std::string& png_path) {
  const auto png = gnuplot_quoted(png_path).value_or("''");
  double end_ms = 0.0;
  for (const auto& s : trace.samples)
    end_ms = std::max(end_ms, s.time_ms);
  const double x_end = end_ms * 1.02 + 1.0;
  const std::size_t n = std::max<std::size_t>(trace.axes.size(), 1);
  const int height = 170 + static_cast<int>(n) * 330;
  std::string gp = fmt::format(
      "# Made by ds402-master --trace: the homing as the bus showed it ({})\n"
      "set terminal pngcairo size 960,{} noenhanced font ',10'\n"
      "set output {}\n"
      "set datafile separator ','\n"
      "set multiplot title 'Homing trace: 0x6064 in the homed frame, statusword phases, home switch and latch "
      "(time from the homing start)'\n"
      "set xrange [0:{:.1f}]\n",
      csv_path, height, png, x_end);
  // Each axis's samples as a datablock (time ms, 0x6064 homed frame, home
  // switch, bit 12): filtering the CSV by node in `plot` would break the lines
  // wherever the axes' rows interleave. The CSV holds the same values.
  for (const HomingTraceAxis& a : trace.axes) {
    gp += fmt::format("$axis{} << EOD\n", a.node);
    for (const auto& s : trace.samples) {
      if (s.node == a.node) {
        gp += fmt::format("{:.3f},{:.1f},{},{}\n", s.time_ms, s.position_homed,
                          cia402::has(s.digital_inputs, DigitalInput::HomeSwitch) ? 1 : 0,
                          bit(s.statusword, Statusword::HomingAttained) ? 1 : 0);
      }
    }
    gp += "EOD\n";
  }
  // Layout: per axis a position panel (0.62 of its slot) and a strip below it.
  const double top = 0.95;
  const double slot = (top - 0.03) / static_cast<double>(n);
  for (std::size_t i = 0; i < trace.axes.size(); ++i) {
    const HomingTraceAxis& a = trace.axes[i];
    const double y1 = top - static_cast<double>(i) * slot;
    const double split = y1 - 0.66 * slot;
    const double y0 = y1 - slot + 0.035 * slot;
    gp += "unset object\nunset label\nunset arrow\n";
    gp += fmt::format("set lmargin 17\nset rmargin 3\nset tmargin at screen {:.4f}\nset bmargin at screen {:.4f}\n",
                      y1 - 0.02 * slot, split + 0.01 * slot);
    int k = 1;
    // The last phase runs to the panel's right edge (the state the homing ended in).
    for (const auto& iv : phase_intervals(trace, a.node, x_end)) {
      gp += fmt::format(
          "set object {} rect from {:.3f}, graph 0 to {:.3f}, graph 1 fc rgb '{}' fs solid 1.0 noborder behind\n", k++,
          iv.from, iv.to, phase_colour(iv.phase));
      if (iv.to - iv.from > 0.06 * end_ms)
        gp += fmt::format("set label '{}' at {:.3f}, graph 0.93 center textcolor rgb '#555555'\n", iv.phase,
                          0.5 * (iv.from + iv.to));
    }
    gp += fmt::format("set ylabel \"axis {} (node {})\\n0x6064, counts\"\n", a.axis, a.node);
    // The y range: what happens from the first switch change on (the part the
    // CiA 402 figures draw), with home and E; a long search before it runs in
    // from the panel's edge.
    const auto view = position_view(trace, a);
    gp += fmt::format("set yrange [{:.0f}:{:.0f}]\n", view.lo, view.hi);
    if (view.clipped_from) {
      gp += fmt::format("set label 23 'search from {:.0f} counts' at graph 0.3, graph {} textcolor rgb '#1f4e79'\n",
                        *view.clipped_from, *view.clipped_from < view.lo ? "0.05" : "0.8");
    }
    gp += "set format x ''\nunset xlabel\nset grid\nset key top right opaque box\n";
    gp += fmt::format("set arrow 1 from graph 0, first {} to graph 1, first {} nohead dashtype 2 lc rgb '#38761d'\n",
                      a.home_offset, a.home_offset);
    gp += fmt::format("set label 20 'home (0x607C = {})' at graph 0.01, first {} offset 0,0.7 textcolor rgb '#38761d'\n",
                      a.home_offset, a.home_offset);
    if (a.edge_homed && *a.edge_homed != a.home_offset) {
      gp += fmt::format(
          "set arrow 2 from graph 0, first {} to graph 1, first {} nohead dashtype 3 lc rgb '#b45f06'\n",
          *a.edge_homed, *a.edge_homed);
      gp += fmt::format(
          "set label 21 'switch edge E latched (0x2000:5)' at graph 0.01, first {} offset 0,0.7 textcolor rgb "
          "'#b45f06'\n",
          *a.edge_homed);
    }
    if (a.latch_ms) {
      gp += fmt::format("set arrow 3 from {:.3f}, graph 0 to {:.3f}, graph 1 nohead lw 1.5 lc rgb '#cc0000'\n",
                        *a.latch_ms, *a.latch_ms);
    }
    gp += fmt::format(
        "plot $axis{} using 1:2 with lines lw 2 lc rgb '#1f4e79' title '0x6064 (homed frame)'\n", a.node);
    // The strip: home switch (0x60FD bit 2) and the latch.
    gp += "unset object\nunset label\nunset arrow\n";
    gp += fmt::format("set tmargin at screen {:.4f}\nset bmargin at screen {:.4f}\n", split - 0.005 * slot, y0 + 0.1 * slot);
    // Two rows, each 0 (low) or 1 (high): the home switch below, bit 12 above.
    gp += "set yrange [-0.3:2.8]\n"
          "set ytics (\"home switch\\n0x60FD bit 2\" 0.5, \"homing attained\\nbit 12\" 2.0) font ',9'\n"
          "set grid noytics\nset format x '%g'\nunset ylabel\n"
          "set xlabel 'time since the homing start, ms'\n";
    if (a.latch_ms) {
      gp += fmt::format("set arrow 3 from {:.3f}, graph 0 to {:.3f}, graph 1 nohead lw 1.5 lc rgb '#cc0000'\n",
                        *a.latch_ms, *a.latch_ms);
      const bool right_half = *a.latch_ms > 0.5 * end_ms;
      gp += fmt::format("set label 22 'latch' at {:.3f}, 1.25 {} offset {},0 textcolor rgb '#cc0000'\n",
                        *a.latch_ms, right_half ? "right" : "left", right_half ? "-0.5" : "0.5");
    }
    gp += "unset key\n";
    gp += fmt::format(
        "plot $axis{} using 1:3 with steps lw 2 lc rgb '#b45f06', "
        "'' using 1:(1.5 + $4) with steps lw 2 lc rgb '#38761d'\n",
        a.node);
    gp += "set autoscale y\nset ytics auto font ',10'\nset grid ytics\n";
  }
  gp += "unset multiplot\n";
  return gp;
}

std::string homing_trace_path_problem(const std::string& csv_path) {
  const std::filesystem::path path(csv_path);
  if (csv_path.empty())
    return "give the CSV file to write, e.g. --trace trace.csv";
  if (path.extension() == ".png" || path.extension() == ".gp")
    return fmt::format("{} names the CSV; its .png and .gp are written beside it (e.g. --trace trace.csv)", csv_path);
  const std::filesystem::path folder = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  std::error_code ec;
  if (!std::filesystem::is_directory(folder, ec))
    return fmt::format("{}: the folder {} does not exist; create it or name another", csv_path, folder.string());
  return "";
}

std::optional<std::string> write_homing_trace(const HomingTrace& trace, const std::string& csv_path) {
  if (const std::string problem = homing_trace_path_problem(csv_path); !problem.empty())
    return "--trace " + problem;
  {
    std::ofstream out(csv_path);
    out << homing_trace_csv(trace);
    if (!out)
      return fmt::format("--trace {}: cannot write the file; check the folder exists and is writable", csv_path);
  }
  const std::string png = homing_trace_png_path(csv_path);
  if (!gnuplot_quoted(csv_path) || !gnuplot_quoted(png))
    return fmt::format("--trace {}: wrote the CSV; the file name must not contain a quote for the plot", csv_path);
  const std::string script = std::filesystem::path(csv_path).replace_extension(".gp").string();
  {
    std::ofstream gp(script);
    gp << homing_trace_gnuplot(trace, csv_path, png);
    if (!gp)
      return fmt::format("--trace: wrote {}, cannot write {}", csv_path, script);
  }
  if (const auto error = run_gnuplot(script))
    return fmt::format("--trace: wrote {}; {}", csv_path, *error);
  return std::nullopt;
}

}  // namespace master
