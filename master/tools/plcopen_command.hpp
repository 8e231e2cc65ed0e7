#pragma once
// `ds402-master home AXIS --plcopen PROCEDURE`: one PLCopen homing block
// (master/include/master/plcopen/homing.hpp) run on one axis, its update()
// cycled every 10 ms by a timer on the program's executor until Done, Error
// or CommandAborted (README.md of plcopen/ for the procedures and the CiA 402
// methods they map onto).
//
// Threading: everything on the executor's thread, like the Master.

#include <spdlog/logger.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "canopen/executor.hpp"
#include "master/master.hpp"
#include "master/plcopen/admin.hpp"
#include "master/plcopen/homing.hpp"

namespace ds402_master {

/// The options as given on the command line (nullopt: not given).
struct PlcopenOptions {
  std::optional<std::string> procedure;  ///< --plcopen
  std::optional<std::string> switch_mode;
  std::optional<std::string> execution;  ///< auto, drive, master
  std::optional<std::string> after;      ///< HomeRefPulse: abs-switch, limit-switch, none
  std::optional<std::uint32_t> velocity, creep_velocity, acceleration;  ///< counts/s, counts/s²
  std::optional<std::int32_t> set_position;
  std::optional<double> time_limit_s;
  std::optional<std::int64_t> distance_limit;
};

enum class PlcopenProcedure : std::uint8_t {
  HomeAbsSwitch,
  HomeLimitSwitch,
  HomeRefPulse,
  HomeDirect,
  HomeAbsolute,
  McHome,
};

/// The block to run, its inputs checked.
struct PlcopenRequest {
  PlcopenProcedure procedure = PlcopenProcedure::HomeAbsSwitch;
  std::string name;  ///< as given: "HomeAbsSwitch", "MC_Home", ...
  master::plcopen::SearchInputs in;
  master::plcopen::HomeRefPulse::Reference after = master::plcopen::HomeRefPulse::Reference::None;
  master::plcopen::ExecutionPreference preference = master::plcopen::ExecutionPreference::Auto;
  /// The home switch the axis's configured homing method assumes
  /// (cia402::geometry_of_method); none: master-driven only.
  std::optional<cia402::HomeSwitchGeometry> geometry;
  std::optional<std::int8_t> method;  ///< MC_Home: --method (else the configured 0x6098)
};

/// The first PLCopen option given ("--switch-mode", ...), for the error when --plcopen is not.
std::optional<std::string> option_without_procedure(const PlcopenOptions& options);

/// Checks the options for `axis`; `direction` is home's --direction (PLCopen
/// names here), `method` home's --method. nullopt with `error` saying which
/// value was wrong and what the allowed ones are.
std::optional<PlcopenRequest> parse_plcopen(const PlcopenOptions& options,
                                            const std::optional<std::string>& direction,
                                            std::optional<int> method,
                                            const cia402::AxisSettings& axis, std::string& error);

/// How the block ended.
struct PlcopenOutcome {
  /// complete / failure (FailureKind::HomingError with the ErrorID's text on a
  /// block error; BadArgument for InvalidParameter / ImpossibleSwitchMode),
  /// the drive's report when it ran a drive method;
  /// procedure = "PLCopen NAME (drive method N | master-driven | no motion)".
  master::AxisHomeReport report;
  std::string execution;  ///< "drive method 19", "master-driven", "no motion", "not started"
  master::plcopen::ErrorId error_id = master::plcopen::ErrorId::None;
  std::string error_text;
  bool aborted = false;  ///< CommandAborted
};

/// The outcome's PLCopen part for the --json document.
nlohmann::ordered_json plcopen_json(const PlcopenOutcome& outcome);

/// Runs one request: MC_Power enables the axis, then the block runs from a
/// rising edge of Execute to its end. The axis must be brought up.
class PlcopenHoming {
 public:
  PlcopenHoming(master::Master& master, canopen::Executor& executor, const cia402::AxisSettings& axis,
                PlcopenRequest request, std::shared_ptr<spdlog::logger> logger);
  ~PlcopenHoming();
  PlcopenHoming(const PlcopenHoming&) = delete;
  PlcopenHoming& operator=(const PlcopenHoming&) = delete;

  /// Starts the cycle; `done` once, on the executor's thread.
  void start(std::function<void(const PlcopenOutcome&)> done);
  /// Stops the axis (target velocity 0, halt) and the cycle: on a signal.
  void interrupt();

 private:
  void cycle();
  void finish();
  master::plcopen::Block& block() { return *block_; }

  canopen::Executor& executor_;
  const cia402::AxisSettings& settings_;
  PlcopenRequest request_;
  master::plcopen::Axis axis_;
  master::plcopen::McPower power_;
  std::unique_ptr<master::plcopen::Block> block_;
  std::function<void(const PlcopenOutcome&)> done_;
  canopen::TimerId timer_ = 0;
  canopen::TimePoint started_{};
  bool executing_ = false;
  bool ran_ = false;  ///< the block was Busy at least once (else it refused to start)
};

}  // namespace ds402_master
