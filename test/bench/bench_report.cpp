// ds402_bench_report: merges Google Benchmark JSON results into one table.
//
//   ds402_bench_report [--summary FILE] [--markdown FILE] [--note TEXT] RESULT.json...
//
// Columns: time per item, rate (items per second), and, where the benchmark
// sets them, the counters "success_rate" (0..1) and the targets, with whether
// each is met:
//   "target_rate"        a rate the project asks for: met when items/s reaches
//                        it (and, where a success rate is reported, every solve
//                        succeeded);
//   "<figure>_target_max" a bound on the counter <figure> (a latency, a memory
//                        size, a ratio): met when <figure> is at most the bound;
//   "<figure>_target_min" the same from below (a ratio against a reference
//                        measured in the same run): met when <figure> reaches it.
// Other counters follow as name=value. Above the table: the machine (CPU
// model, number of CPUs, load average now) and the --note (the runner passes
// the load average before the run). The table goes to stdout and, with
// --summary, to FILE; --markdown writes the same rows as a Markdown table.

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace {

using Json = nlohmann::json;

// SI prefix for a rate: 12.3 M, 456 k.
std::string si(double value) {
  if (value >= 1e9) {
    return fmt::format("{:.2f} G", value / 1e9);
  }
  if (value >= 1e6) {
    return fmt::format("{:.2f} M", value / 1e6);
  }
  if (value >= 1e3) {
    return fmt::format("{:.1f} k", value / 1e3);
  }
  return fmt::format("{:.1f}  ", value);
}

std::string duration(double ns) {
  if (ns >= 1e6) {
    return fmt::format("{:.2f} ms", ns / 1e6);
  }
  if (ns >= 1e3) {
    return fmt::format("{:.2f} us", ns / 1e3);
  }
  return fmt::format("{:.1f} ns", ns);
}

double to_ns(double value, const std::string& unit) {
  if (unit == "us") {
    return value * 1e3;
  }
  if (unit == "ms") {
    return value * 1e6;
  }
  if (unit == "s") {
    return value * 1e9;
  }
  return value;
}

constexpr std::array<std::string_view, 21> kStandardFields = {"name",
                                                              "family_index",
                                                              "per_family_instance_index",
                                                              "run_name",
                                                              "run_type",
                                                              "repetitions",
                                                              "repetition_index",
                                                              "threads",
                                                              "iterations",
                                                              "real_time",
                                                              "cpu_time",
                                                              "time_unit",
                                                              "items_per_second",
                                                              "bytes_per_second",
                                                              "label",
                                                              "error_occurred",
                                                              "error_message",
                                                              "aggregate_name",
                                                              "aggregate_unit",
                                                              "success_rate",
                                                              "target_rate"};

constexpr std::string_view kTargetMaxSuffix = "_target_max";
constexpr std::string_view kTargetMinSuffix = "_target_min";

bool is_target_max(const std::string& key) {
  return key.size() > kTargetMaxSuffix.size() && key.ends_with(kTargetMaxSuffix);
}

bool is_target_min(const std::string& key) {
  return key.size() > kTargetMinSuffix.size() && key.ends_with(kTargetMinSuffix);
}

bool standard_field(const std::string& key) {
  return std::find(kStandardFields.begin(), kStandardFields.end(), key) != kStandardFields.end() ||
         is_target_max(key) || is_target_min(key);
}

std::string first_line_of(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

/// "Intel(R) Xeon(R) Processor, 2 CPUs, load average 0.52 0.61 0.80 now".
std::string machine_line() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string model = "?";
  for (std::string line; std::getline(cpuinfo, line);) {
    if (line.rfind("model name", 0) == 0 && line.find(':') != std::string::npos) {
      model = line.substr(line.find(':') + 2);
      break;
    }
  }
  std::istringstream load(first_line_of("/proc/loadavg"));
  std::string one, five, fifteen;
  load >> one >> five >> fifteen;
  return fmt::format("machine: {}, {} CPUs, load average {} {} {} (1, 5, 15 min) at the end",
                     model, std::thread::hardware_concurrency(), one, five, fifteen);
}

/// The targets of one run: "items/s >= 5.00 M", "p50_us <= 10", and whether all are met.
struct Targets {
  std::string text = "-";
  std::string met;
};

Targets targets_of(const Json& run, double rate) {
  std::vector<std::string> parts;
  bool all_met = true;
  if (run.contains("target_rate")) {
    const double want = run["target_rate"].get<double>();
    parts.push_back(fmt::format(">= {}/s", si(want)));
    // "with 100 % success": a rate bought with failed solves does not count.
    const bool all_succeeded = !run.contains("success_rate") || run["success_rate"].get<double>() >= 1.0;
    all_met = all_met && rate >= want && all_succeeded;
  }
  for (const auto& [key, value] : run.items()) {
    const bool max = is_target_max(key);
    if ((!max && !is_target_min(key)) || !value.is_number()) {
      continue;
    }
    const std::string figure = key.substr(0, key.size() - (max ? kTargetMaxSuffix : kTargetMinSuffix).size());
    const double bound = value.get<double>();
    parts.push_back(fmt::format("{} {} {:.4g}", figure, max ? "<=" : ">=", bound));
    const bool met = run.contains(figure) && (max ? run[figure].get<double>() <= bound
                                                  : run[figure].get<double>() >= bound);
    all_met = all_met && met;
  }
  Targets t;
  if (!parts.empty()) {
    t.text = parts[0];
    for (std::size_t i = 1; i < parts.size(); ++i) {
      t.text += ", " + parts[i];
    }
    t.met = all_met ? "yes" : "NO";
  }
  return t;
}

}  // namespace

int run(int argc, char** argv) {
  std::string summary_path;
  std::string note;
  std::string markdown_path;
  std::vector<std::string> inputs;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--summary" && i + 1 < argc) {
      summary_path = argv[++i];
    } else if (arg == "--markdown" && i + 1 < argc) {
      markdown_path = argv[++i];
    } else if (arg == "--note" && i + 1 < argc) {
      note = argv[++i];
    } else {
      inputs.push_back(arg);
    }
  }
  if (inputs.empty()) {
    fmt::print(stderr, "usage: ds402_bench_report [--summary FILE] [--markdown FILE] [--note TEXT] RESULT.json...\n");
    return 2;
  }

  std::string table;
  std::string context;
  table += fmt::format("{:<52} {:>10} {:>11} {:>8} {:>28} {:>4}  {}\n", "benchmark", "time/item",
                       "items/s", "success", "target", "met", "other counters");
  table += std::string(130, '-') + "\n";
  std::string markdown =
      "| benchmark | time/item | items/s | success | target | met | other counters |\n"
      "| --- | --- | --- | --- | --- | --- | --- |\n";
  for (const std::string& input : inputs) {
    std::ifstream in(input);
    Json doc;
    try {
      doc = Json::parse(in);
    } catch (const Json::exception& e) {
      fmt::print(stderr, "ds402_bench_report: {}: not a benchmark result ({})\n", input, e.what());
      return 1;
    }
    if (context.empty() && doc.contains("context")) {
      const Json& c = doc["context"];
      context = fmt::format("host {} ({} CPUs at {} MHz), {}\n", c.value("host_name", "?"),
                            c.value("num_cpus", 0), c.value("mhz_per_cpu", 0), c.value("date", ""));
    }
    for (const Json& run : doc.value("benchmarks", Json::array())) {
      const std::string name = run.value("name", "?");
      if (run.value("error_occurred", false)) {
        table += fmt::format("{:<52} error: {}\n", name, run.value("error_message", ""));
        markdown += fmt::format("| {} | error: {} | | | | | |\n", name, run.value("error_message", ""));
        continue;
      }
      const double rate = run.value("items_per_second", 0.0);
      const double time = rate > 0.0
                              ? 1e9 / rate
                              : to_ns(run.value("real_time", 0.0), run.value("time_unit", "ns"));
      const std::string success =
          run.contains("success_rate")
              ? fmt::format("{:.2f} %", 100.0 * run["success_rate"].get<double>())
              : "-";
      const Targets target = targets_of(run, rate);
      std::string others;
      for (const auto& [key, value] : run.items()) {
        if (!standard_field(key) && value.is_number()) {
          others += fmt::format("{}={:.4g} ", key, value.get<double>());
        }
      }
      table += fmt::format("{:<52} {:>10} {:>11} {:>8} {:>28} {:>4}  {}\n", name, duration(time),
                           rate > 0.0 ? si(rate) : "-", success, target.text, target.met, others);
      markdown += fmt::format("| {} | {} | {} | {} | {} | {} | {} |\n", name, duration(time),
                              rate > 0.0 ? si(rate) : "-", success, target.text, target.met, others);
    }
  }
  std::string text = context + machine_line() + "\n";
  if (!note.empty()) {
    text += note + "\n";
  }
  text += table;
  fmt::print("{}", text);
  if (!summary_path.empty()) {
    std::ofstream out(summary_path);
    out << text;
    if (!out) {
      fmt::print(stderr, "ds402_bench_report: cannot write {}\n", summary_path);
      return 1;
    }
    fmt::print("(written to {})\n", summary_path);
  }
  if (!markdown_path.empty()) {
    std::ofstream out(markdown_path);
    out << context << "\n" << machine_line() << "\n\n";
    if (!note.empty()) {
      out << note << "\n\n";
    }
    out << markdown;
    if (!out) {
      fmt::print(stderr, "ds402_bench_report: cannot write {}\n", markdown_path);
      return 1;
    }
    fmt::print("(and as Markdown to {})\n", markdown_path);
  }
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ds402_bench_report: %s\n", e.what());
    return 1;
  }
}
