// The homing trace (master/homing_trace.hpp) over the sim bus in virtual time:
// a traced homing of axis x (method 3, switch + index; and 19, switch only),
// its CSV read back and checked against the statusword it carries and the
// drive's own record of the homing.

#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "cia402/homing_geometry.hpp"
#include "master/gnuplot.hpp"
#include "master/homing_trace.hpp"
#include "master_rig.hpp"

using namespace test_master;

namespace {

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  bool quoted = false;
  for (const char ch : line) {
    if (ch == '"') {
      quoted = !quoted;
    } else if (ch == ',' && !quoted) {
      out.push_back(cell);
      cell.clear();
    } else {
      cell += ch;
    }
  }
  out.push_back(cell);
  return out;
}

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::size_t column(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == name)
        return i;
    }
    FAIL("no column " << name);
    return 0;
  }
};

Csv parse_csv(const std::string& text) {
  Csv csv;
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);
  csv.header = split(line);
  while (std::getline(in, line))
    csv.rows.push_back(split(line));
  return csv;
}

master::HomingTrace traced_homing(Rig& rig, std::int8_t method) {
  REQUIRE(!rig.bring_up({1}).failure);
  master::HomingTraceRecorder recorder(*rig.master, {1});
  master::HomeRequest request;
  request.node = 1;
  request.method = method;
  const auto r = rig.home(request);
  INFO(r.summary());
  REQUIRE(r.complete);
  auto trace = rig.run<master::HomingTrace>([&](auto done) { recorder.finish(done); });
  REQUIRE(trace);
  return *trace;
}

// The phase the header of homing_trace.hpp gives for a statusword, derived
// here from the bits again.
std::string expected_phase(unsigned sw, int mode) {
  if (mode != 6)
    return "mode " + std::to_string(mode);
  const bool reached = (sw >> 10 & 1U) != 0;
  if ((sw >> 13 & 1U) != 0)
    return reached ? "error" : "error (moving)";
  if ((sw >> 12 & 1U) != 0)
    return reached ? "attained" : "attained (moving)";
  return reached ? "not started" : "in progress";
}

// Every row's phase and bit columns agree with its statusword; time runs forward from 0.
void check_rows(const Csv& csv) {
  REQUIRE(csv.rows.size() > 50);
  const auto sw = csv.column("statusword");
  const auto mode = csv.column("mode");
  const auto phase = csv.column("phase");
  const auto time = csv.column("time_ms");
  double last = 0.0;
  for (const auto& row : csv.rows) {
    REQUIRE(row.size() == csv.header.size());
    const unsigned s = static_cast<unsigned>(std::stoul(row[sw], nullptr, 16));
    CHECK(row[phase] == expected_phase(s, std::stoi(row[mode])));
    CHECK(row[csv.column("homing_attained")] == ((s >> 12 & 1U) != 0 ? "1" : "0"));
    CHECK(row[csv.column("target_reached")] == ((s >> 10 & 1U) != 0 ? "1" : "0"));
    CHECK(row[csv.column("homing_error")] == "0");
    const double t = std::stod(row[time]);
    CHECK(t >= last);
    last = t;
  }
  // Homing attained at the end: the drive's bits 13,12,10 = 0,1,1.
  const auto& end = csv.rows.back();
  CHECK(end[phase] == "attained");
  CHECK(end[csv.column("homing_attained")] == "1");
  CHECK(end[csv.column("target_reached")] == "1");
}

// The row whose events hold `what`, the first one; or nothing.
std::optional<std::size_t> row_with(const Csv& csv, const std::string& what) {
  const auto events = csv.column("events");
  for (std::size_t i = 0; i < csv.rows.size(); ++i) {
    if (csv.rows[i][events].find(what) != std::string::npos)
      return i;
  }
  return std::nullopt;
}

}  // namespace

TEST_CASE("homing trace, method 3: phases from the statusword, the switch, then the index latch", "[trace][homing]") {
  Rig rig;
  const auto trace = traced_homing(rig, 3);
  REQUIRE(trace.axes.size() == 1);
  const master::HomingTraceAxis& x = trace.axes.front();
  CHECK(x.axis == "x");
  const Csv csv = parse_csv(master::homing_trace_csv(trace));
  CHECK(csv.header.front() == "time_ms");
  CHECK(csv.header.size() == 18);
  check_rows(csv);

  // Method 3 (positive switch, Df = -): the switch comes on moving +, goes off
  // moving -, and the drive latches the index after that.
  const auto on = row_with(csv, "home switch on");
  const auto off = row_with(csv, "home switch off");
  const auto latch = row_with(csv, "latch:");
  REQUIRE(on);
  REQUIRE(off);
  REQUIRE(latch);
  CHECK(*on < *off);
  CHECK(*off < *latch);
  REQUIRE(x.latch_ms);
  CHECK(std::stod(csv.rows[*latch][csv.column("time_ms")]) == Approx(*x.latch_ms));
  // 0x6064 re-based there: the step is the distance from the power-on frame
  // (the axis started at -30 deg, 133333 counts below home) less the motion.
  CHECK(std::abs(x.rebase_counts) > 100'000.0);
  // In the homed frame the latch row stands just past the home (0x607C = 0):
  // within what the creep speed (4000 counts/s) covers in a TPDO's delay.
  const double at_latch = std::stod(csv.rows[*latch][csv.column("position_homed_counts")]);
  CHECK(x.home_offset == cia402::home_offset_for(rig.setup.settings.axes[0], 3));
  CHECK(std::abs(at_latch - x.home_offset) < 20.0);
  // The drive's latched edge E (0x2000:5) lies above the home, less than one
  // index period away, and the homed-frame positions pass it moving - before
  // the latch (continuous through the re-base).
  REQUIRE(x.edge_homed);
  CHECK(*x.edge_homed - x.home_offset > 0);
  CHECK(*x.edge_homed - x.home_offset < 16000);
  const double before = std::stod(csv.rows[*latch - 1][csv.column("position_homed_counts")]);
  CHECK(before > at_latch);
  CHECK(before - at_latch < 100.0);
  // What the drive itself says after the homing: the same 0x6064 as the last row.
  CHECK(std::stoi(csv.rows.back()[csv.column("position_counts")]) == rig.drive_position(1));

  // The PNG, when gnuplot is installed (the CSV is written either way).
  const auto dir = std::filesystem::temp_directory_path() / "ds402-test-homing-trace";
  std::filesystem::create_directories(dir);
  const std::string file = (dir / "trace.csv").string();
  const auto error = master::write_homing_trace(trace, file);
  CHECK(std::filesystem::file_size(file) > 1000);
  if (master::gnuplot_available()) {
    INFO(error.value_or(""));
    CHECK_FALSE(error);
    CHECK(std::filesystem::file_size(master::homing_trace_png_path(file)) > 10'000);
  }
  CHECK(master::write_homing_trace(trace, (dir / "trace.png").string()).value_or("").find("names the CSV") !=
        std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST_CASE("homing trace, method 19: the latch is the switch's release", "[trace][homing]") {
  Rig rig;
  const auto trace = traced_homing(rig, 19);
  const master::HomingTraceAxis& x = trace.axes.front();
  const Csv csv = parse_csv(master::homing_trace_csv(trace));
  check_rows(csv);
  const auto off = row_with(csv, "home switch off");
  const auto latch = row_with(csv, "latch:");
  REQUIRE(off);
  REQUIRE(latch);
  // The release and the re-base come in the same control cycle or the next
  // (TPDO3 and TPDO2, each behind its 1 ms inhibit time), in either order.
  const auto time = csv.column("time_ms");
  CHECK(std::abs(std::stod(csv.rows[*off][time]) - std::stod(csv.rows[*latch][time])) <= 3.0);
  CHECK(x.home_offset == 7998);  // the master's nominal release edge for 19
  // The drive's record: E is the home itself.
  if (x.edge_homed)
    CHECK(*x.edge_homed == x.home_offset);
}

TEST_CASE("homing trace, a second homing: no re-base, the latch where the home is passed", "[trace][homing]") {
  Rig rig;
  traced_homing(rig, 3);  // from power-on: 0x6064 steps into the homed frame
  master::HomingTraceRecorder recorder(*rig.master, {1});
  master::HomeRequest request;
  request.node = 1;
  request.method = 3;
  const auto r = rig.home(request);
  REQUIRE(r.complete);
  auto again = rig.run<master::HomingTrace>([&](auto done) { recorder.finish(done); });
  REQUIRE(again);
  const master::HomingTraceAxis& x = again->axes.front();
  CHECK(x.rebase_counts == 0.0);  // homed within a count of the last home: no step
  const Csv csv = parse_csv(master::homing_trace_csv(*again));
  check_rows(csv);
  const auto off = row_with(csv, "home switch off");
  const auto latch = row_with(csv, "latch: the home (0x2000:4) passed moving -");
  REQUIRE(off);
  REQUIRE(latch);
  CHECK(*off < *latch);
  REQUIRE(x.latch_ms);
  const double at = std::stod(csv.rows[*latch][csv.column("position_homed_counts")]);
  CHECK(at <= x.home_offset);
  CHECK(at > x.home_offset - 20.0);
}

TEST_CASE("homing trace: --trace FILE is checked before anything moves", "[trace]") {
  CHECK(master::homing_trace_path_problem("trace.csv").empty());
  CHECK_THAT(master::homing_trace_path_problem("trace.png"), Catch::Contains("names the CSV"));
  CHECK_THAT(master::homing_trace_path_problem("/nonexistent-ds402/trace.csv"),
             Catch::Contains("does not exist"));
  CHECK(master::homing_trace_png_path("out/x.csv") == "out/x.png");
  CHECK(master::homing_trace_png_path("x") == "x.png");
}

TEST_CASE("homing trace analysis: a re-base step is found, a homed axis shows none", "[trace]") {
  master::HomingTrace t;
  master::HomingTraceAxis x;
  x.node = 1;
  x.axis = "x";
  x.counts_per_degree = 4444.4;
  t.axes.push_back(x);
  const auto sample = [](double ms, std::int32_t p, std::int32_t v, std::uint16_t sw) {
    master::HomingTraceSample s;
    s.time_ms = ms;
    s.node = 1;
    s.position = p;
    s.velocity = v;
    s.statusword = sw;
    s.mode_display = 6;
    return s;
  };
  // Moving - at 4000 counts/s: 4 counts per ms; at 3 ms the drive re-bases by -50000.
  t.samples = {sample(0, 60'000, -4000, 0x0237), sample(1, 59'996, -4000, 0x0237),
               sample(2, 59'992, -4000, 0x0237), sample(3, 9'988, -4000, 0x0237), sample(4, 9'984, 0, 0x1637)};
  master::analyse_homing_trace(t);
  REQUIRE(t.axes[0].latch_ms);
  CHECK(*t.axes[0].latch_ms == 3.0);
  CHECK(t.axes[0].rebase_counts == Approx(-50'000.0));
  CHECK(t.samples[0].position_homed == Approx(10'000.0));
  CHECK(t.samples[3].position_homed == 9'988.0);
  CHECK_THAT(t.samples[3].events, Catch::Contains("latch"));
  CHECK_THAT(t.samples[4].events, Catch::Contains("homing attained (bit 12) set"));
  // No step: nothing re-based, positions as received, and the CSV says so.
  t.samples[3].position = 59'988;
  t.samples[4].position = 59'984;
  master::analyse_homing_trace(t);
  CHECK_FALSE(t.axes[0].latch_ms);
  CHECK(t.samples[0].position_homed == 60'000.0);
  CHECK_THAT(t.samples[4].events, Catch::Contains("no latch step"));
}
