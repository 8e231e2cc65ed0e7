#include "study/study_rows.hpp"

#include <fmt/format.h>

#include <charconv>
#include <fstream>
#include <string>
#include <string_view>
#include <system_error>

#include "kinematics/trajectory.hpp"

namespace study {

std::ofstream open_for_writing(const std::filesystem::path& file) {
  std::ofstream out(file);
  if (!out)
    throw std::runtime_error(fmt::format("cannot write {}: check that its folder exists and is writable",
                                         file.string()));
  return out;
}

namespace {

std::string cycles_header() {
  std::string h = "switch_type,strategy,cycle,seed,complete,simulated_s";
  for (int i = 1; i <= kAxes; ++i) {
    h += fmt::format(
        ",j{0}_error_counts,j{0}_error_encoder_counts,j{0}_error_rad,j{0}_index_distance,j{0}_index_warning,"
        "j{0}_direction",
        i);
  }
  for (const auto& point : kinematics::paper_trajectory())
    h += fmt::format(",{0}_dx_mm,{0}_dy_mm,{0}_dz_mm,{0}_error_mm", point.name);
  return h;
}

constexpr std::string_view kHazardHeader = "number,point,seed,complete,home_counts,neighbour_pulse,warned,simulated_s";

/// Reads one row file field by field, with file:line and the column in every error.
class RowReader {
 public:
  RowReader(const std::filesystem::path& file, std::string_view header) : file_(file), in_(file) {
    if (!in_)
      throw std::runtime_error(fmt::format("cannot read {}: check that it exists and is readable", file.string()));
    std::string first;
    std::getline(in_, first);
    line_number_ = 1;
    split_header(header);
    if (first != header) {
      throw RowsError(fmt::format("{}:1: the header is not that of this ds402-study version's {} (a file of another "
                                  "version or program?)",
                                  file.string(), file.filename().string()));
    }
  }

  /// The next row; false at the end of the file.
  bool next() {
    std::string text;
    while (std::getline(in_, text)) {
      ++line_number_;
      if (text.empty())
        continue;
      line_ = std::move(text);
      fields_.clear();
      std::size_t start = 0;
      for (std::size_t comma = line_.find(','); comma != std::string::npos; comma = line_.find(',', start)) {
        fields_.emplace_back(std::string_view(line_).substr(start, comma - start));
        start = comma + 1;
      }
      fields_.emplace_back(std::string_view(line_).substr(start));
      if (fields_.size() != columns_.size()) {
        throw error(fmt::format("{} fields where the header has {} columns (a cut-off or edited row?)",
                                fields_.size(), columns_.size()));
      }
      column_ = 0;
      return true;
    }
    return false;
  }

  std::string_view text() { return fields_.at(column_++); }

  template <class T>
  T number() {
    const std::string_view field = text();
    T value{};
    const auto [end, ec] = std::from_chars(field.data(), field.data() + field.size(), value);
    if (ec != std::errc{} || end != field.data() + field.size())
      throw error(fmt::format("column {}: '{}' is not a number of the kind it holds", columns_[column_ - 1], field));
    return value;
  }

  bool flag() {
    const auto v = number<int>();
    if (v != 0 && v != 1)
      throw error(fmt::format("column {}: {} is neither 0 nor 1", columns_[column_ - 1], v));
    return v == 1;
  }

  RowsError error(const std::string& what) const {
    return RowsError(fmt::format("{}:{}: {}", file_.string(), line_number_, what));
  }

 private:
  void split_header(std::string_view header) {
    std::size_t start = 0;
    for (std::size_t comma = header.find(','); comma != std::string_view::npos; comma = header.find(',', start)) {
      columns_.emplace_back(header.substr(start, comma - start));
      start = comma + 1;
    }
    columns_.emplace_back(header.substr(start));
  }

  std::filesystem::path file_;
  std::ifstream in_;
  std::string line_;
  std::vector<std::string_view> fields_;
  std::vector<std::string> columns_;
  std::size_t column_ = 0;
  int line_number_ = 0;
};

}  // namespace

void write_cycles_csv(const std::filesystem::path& file, const std::vector<CycleResult>& cycles) {
  std::ofstream out = open_for_writing(file);
  std::string text = cycles_header() + '\n';
  for (const CycleResult& c : cycles) {
    text += fmt::format("{},{},{},{},{},{}", emulator::to_string(c.switch_type), to_string(c.strategy), c.cycle, c.seed,
                        c.complete ? 1 : 0, c.simulated_s);
    for (const AxisOutcome& a : c.axes) {
      text += fmt::format(",{},{},{},{},{},{}", a.error_counts, a.error_encoder_counts, a.error_rad,
                          a.index_distance ? fmt::format("{}", *a.index_distance) : std::string{},
                          a.index_warning ? 1 : 0, a.final_direction);
    }
    for (std::size_t k = 0; k < static_cast<std::size_t>(kPoints); ++k) {
      text += fmt::format(",{},{},{},{}", c.tool_error_mm[k][0], c.tool_error_mm[k][1], c.tool_error_mm[k][2],
                          c.tool_error_norm_mm[k]);
    }
    text += '\n';
  }
  out << text;
  if (!out.flush())
    throw std::runtime_error(fmt::format("writing {} failed (disk full?)", file.string()));
}

std::vector<CycleResult> read_cycles_csv(const std::filesystem::path& file) {
  const std::string header = cycles_header();
  RowReader row(file, header);
  std::vector<CycleResult> cycles;
  while (row.next()) {
    CycleResult c;
    const std::string_view type = row.text();
    const auto t = parse_switch_type(type);
    if (!t)
      throw row.error(fmt::format("column switch_type: '{}' is not a switch type", type));
    c.switch_type = *t;
    const std::string_view strategy = row.text();
    const auto s = parse_strategy(strategy);
    if (!s)
      throw row.error(fmt::format("column strategy: '{}' is not a strategy", strategy));
    c.strategy = *s;
    c.cycle = row.number<int>();
    c.seed = row.number<std::uint64_t>();
    c.complete = row.flag();
    c.simulated_s = row.number<double>();
    for (AxisOutcome& a : c.axes) {
      a.error_counts = row.number<double>();
      a.error_encoder_counts = row.number<std::int64_t>();
      a.error_rad = row.number<double>();
      const std::string_view distance = row.text();
      if (!distance.empty()) {
        std::int64_t d = 0;
        const auto [end, ec] = std::from_chars(distance.data(), distance.data() + distance.size(), d);
        if (ec != std::errc{} || end != distance.data() + distance.size())
          throw row.error(fmt::format("an index distance: '{}' is not a whole number of counts", distance));
        a.index_distance = d;
      }
      a.index_warning = row.flag();
      a.final_direction = row.number<int>();
      // The report counts an axis homed when its cycle is; the row keeps no failure text.
      a.complete = c.complete;
    }
    for (std::size_t k = 0; k < static_cast<std::size_t>(kPoints); ++k) {
      for (std::size_t x = 0; x < 3; ++x)
        c.tool_error_mm[k][x] = row.number<double>();
      c.tool_error_norm_mm[k] = row.number<double>();
    }
    cycles.push_back(c);
  }
  return cycles;
}

void write_hazard_homings_csv(const std::filesystem::path& file, const std::vector<HazardHoming>& homings) {
  std::ofstream out = open_for_writing(file);
  std::string text = std::string(kHazardHeader) + '\n';
  for (const HazardHoming& h : homings) {
    text += fmt::format("{},{},{},{},{},{},{},{}\n", h.number, h.point, h.seed, h.complete ? 1 : 0, h.home_counts,
                        h.neighbour_pulse ? 1 : 0, h.warned ? 1 : 0, h.simulated_s);
  }
  out << text;
  if (!out.flush())
    throw std::runtime_error(fmt::format("writing {} failed (disk full?)", file.string()));
}

std::vector<HazardHoming> read_hazard_homings_csv(const std::filesystem::path& file) {
  RowReader row(file, kHazardHeader);
  std::vector<HazardHoming> homings;
  while (row.next()) {
    HazardHoming h;
    h.number = row.number<int>();
    h.point = row.number<int>();
    h.seed = row.number<std::uint64_t>();
    h.complete = row.flag();
    h.home_counts = row.number<double>();
    h.neighbour_pulse = row.flag();
    h.warned = row.flag();
    h.simulated_s = row.number<double>();
    homings.push_back(h);
  }
  return homings;
}

}  // namespace study
