#pragma once
// The raw rows of a study run: cycles.csv (one row per cycle of every
// (switch type, strategy) block) and hazard_homings.csv (one row per homing
// of the hazard sweep). Everything the report says (summary.txt,
// summary.json, hazard.csv, the plots) is computed from these rows, so a
// merge of shards (study/shard.hpp) that reads them back writes the same
// bytes as one run.
//
// Lossless: every floating-point value is written as the shortest decimal
// that reads back to the same double (fmt's "{}"), so reading a file gives
// the very values the run computed.

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "study/accuracy_study.hpp"
#include "study/hazard_sweep.hpp"

namespace study {

/// `file` opened for writing; std::runtime_error saying what to check when it
/// cannot be (the rows and the report write every file through it).
std::ofstream open_for_writing(const std::filesystem::path& file);

/// A row file that is not what ds402-study writes: "file:line: what is wrong".
class RowsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

void write_cycles_csv(const std::filesystem::path& file, const std::vector<CycleResult>& cycles);
/// Throws RowsError (file:line, the column and the value) or std::runtime_error
/// when the file cannot be read.
std::vector<CycleResult> read_cycles_csv(const std::filesystem::path& file);

void write_hazard_homings_csv(const std::filesystem::path& file, const std::vector<HazardHoming>& homings);
std::vector<HazardHoming> read_hazard_homings_csv(const std::filesystem::path& file);

}  // namespace study
