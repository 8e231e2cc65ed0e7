#include "plcopen_command.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <string_view>
#include <utility>


namespace ds402_master {

namespace plc = master::plcopen;
using namespace std::chrono_literals;

namespace {

/// The PLC task cycle: every update() of the block and of MC_Power.
constexpr canopen::Duration kCycle = 10ms;

constexpr std::array<std::pair<std::string_view, PlcopenProcedure>, 6> kProcedures{{
    {"HomeAbsSwitch", PlcopenProcedure::HomeAbsSwitch},
    {"HomeLimitSwitch", PlcopenProcedure::HomeLimitSwitch},
    {"HomeRefPulse", PlcopenProcedure::HomeRefPulse},
    {"HomeDirect", PlcopenProcedure::HomeDirect},
    {"HomeAbsolute", PlcopenProcedure::HomeAbsolute},
    {"MC_Home", PlcopenProcedure::McHome},
}};

constexpr std::string_view kProcedureNames =
    "HomeAbsSwitch, HomeLimitSwitch, HomeRefPulse, HomeDirect, HomeAbsolute, MC_Home";
constexpr std::string_view kDirectionNames = "positive, negative, switch-positive, switch-negative";
constexpr std::string_view kSwitchModeNames =
    "on, off, edge-on, edge-off, edge-on-inverse, edge-off-inverse, edge-switch-positive, "
    "edge-switch-negative";

bool has_search(PlcopenProcedure p) {
  return p == PlcopenProcedure::HomeAbsSwitch || p == PlcopenProcedure::HomeLimitSwitch ||
         p == PlcopenProcedure::HomeRefPulse;
}

}  // namespace

std::optional<std::string> option_without_procedure(const PlcopenOptions& o) {
  const std::array<std::pair<const char*, bool>, 9> given{{
      {"--switch-mode", o.switch_mode.has_value()},
      {"--execution", o.execution.has_value()},
      {"--after", o.after.has_value()},
      {"--velocity", o.velocity.has_value()},
      {"--creep-velocity", o.creep_velocity.has_value()},
      {"--acceleration", o.acceleration.has_value()},
      {"--set-position", o.set_position.has_value()},
      {"--time-limit", o.time_limit_s.has_value()},
      {"--distance-limit", o.distance_limit.has_value()},
  }};
  for (const auto& [name, set] : given) {
    if (set)
      return std::string(name);
  }
  return std::nullopt;
}

std::optional<PlcopenRequest> parse_plcopen(const PlcopenOptions& o,
                                            const std::optional<std::string>& direction,
                                            std::optional<int> method,
                                            const cia402::AxisSettings& axis, std::string& error) {
  PlcopenRequest r;
  const std::string& name = o.procedure.value_or("");
  const auto found = std::find_if(kProcedures.begin(), kProcedures.end(),
                                   [&](const auto& p) { return p.first == name; });
  if (found == kProcedures.end()) {
    error = fmt::format("--plcopen {}: not a PLCopen homing procedure; give one of {}", name,
                        kProcedureNames);
    return std::nullopt;
  }
  r.procedure = found->second;
  r.name = name;
  r.geometry = cia402::geometry_of_method(axis.homing.method);
  if (r.procedure == PlcopenProcedure::HomeLimitSwitch)
    r.in = plc::limit_defaults();
  const bool search = has_search(r.procedure);

  if (direction) {
    const auto d = plc::parse_direction(*direction);
    if (!d) {
      error = fmt::format("--direction {}: with --plcopen give one of {}", *direction, kDirectionNames);
      return std::nullopt;
    }
    if (!search) {
      error = fmt::format("--direction goes with HomeAbsSwitch, HomeLimitSwitch and HomeRefPulse, "
                          "not with {}", name);
      return std::nullopt;
    }
    r.in.direction = *d;
  }
  if (o.switch_mode) {
    const auto m = plc::parse_switch_mode(*o.switch_mode);
    if (!m) {
      error = fmt::format("--switch-mode {}: give one of {}", *o.switch_mode, kSwitchModeNames);
      return std::nullopt;
    }
    if (!search) {
      error = fmt::format("--switch-mode goes with HomeAbsSwitch, HomeLimitSwitch and "
                          "HomeRefPulse, not with {}",
                          name);
      return std::nullopt;
    }
    r.in.switch_mode = *m;
  }
  if (o.after) {
    if (r.procedure != PlcopenProcedure::HomeRefPulse) {
      error = fmt::format("--after goes with HomeRefPulse, not with {}", name);
      return std::nullopt;
    }
    if (*o.after == "abs-switch") {
      r.after = plc::HomeRefPulse::Reference::HomeSwitch;
    } else if (*o.after == "limit-switch") {
      r.after = plc::HomeRefPulse::Reference::LimitSwitch;
      if (!direction && !o.switch_mode)
        r.in = plc::limit_defaults();  // method 1, as HomeLimitSwitch
    } else if (*o.after == "none") {
      r.after = plc::HomeRefPulse::Reference::None;
    } else {
      error = fmt::format("--after {}: give abs-switch, limit-switch or none", *o.after);
      return std::nullopt;
    }
  }
  if (o.execution) {
    if (*o.execution == "auto") {
      r.preference = plc::ExecutionPreference::Auto;
    } else if (*o.execution == "drive") {
      r.preference = plc::ExecutionPreference::DriveMethod;
    } else if (*o.execution == "master") {
      r.preference = plc::ExecutionPreference::MasterDriven;
    } else {
      error = fmt::format("--execution {}: give auto (the drive's method when one matches), drive "
                          "or master",
                          *o.execution);
      return std::nullopt;
    }
    if (r.procedure == PlcopenProcedure::HomeAbsolute || r.procedure == PlcopenProcedure::McHome) {
      error = fmt::format("--execution goes with the Part 5 procedures; {} has one way to run", name);
      return std::nullopt;
    }
  }
  if (method && r.procedure != PlcopenProcedure::McHome) {
    error = fmt::format("--method goes with --plcopen MC_Home; {} chooses its method itself", name);
    return std::nullopt;
  }
  if (method)
    r.method = static_cast<std::int8_t>(*method);
  r.in.velocity = o.velocity.value_or(0);
  r.in.creep_velocity = o.creep_velocity.value_or(0);
  r.in.acceleration = o.acceleration.value_or(0);
  r.in.set_position = o.set_position;
  if (o.time_limit_s) {
    r.in.time_limit = std::chrono::duration_cast<canopen::Duration>(
        std::chrono::duration<double>(*o.time_limit_s));
  }
  r.in.distance_limit = o.distance_limit.value_or(0);
  return r;
}

nlohmann::ordered_json plcopen_json(const PlcopenOutcome& outcome) {
  nlohmann::ordered_json j{{"execution", outcome.execution},
                           {"method", outcome.report.method != 0
                                          ? nlohmann::ordered_json(outcome.report.method)
                                          : nlohmann::ordered_json(nullptr)},
                           {"command_aborted", outcome.aborted}};
  if (outcome.error_id != plc::ErrorId::None) {
    j["error_id"] = fmt::format("0x{:04X}", static_cast<unsigned>(outcome.error_id));
    j["error_name"] = plc::to_string(outcome.error_id);
    j["error_text"] = outcome.error_text;
  }
  return j;
}

PlcopenHoming::PlcopenHoming(master::Master& master, canopen::Executor& executor,
                             const cia402::AxisSettings& axis, PlcopenRequest request,
                             std::shared_ptr<spdlog::logger> logger)
    : executor_(executor),
      settings_(axis),
      request_(std::move(request)),
      axis_(master, axis.node, std::move(logger)),
      power_(axis_) {
  switch (request_.procedure) {
    case PlcopenProcedure::HomeAbsSwitch: {
      auto b = std::make_unique<plc::HomeAbsSwitch>(axis_);
      b->in = request_.in;
      b->geometry = request_.geometry;
      b->preference = request_.preference;
      block_ = std::move(b);
      break;
    }
    case PlcopenProcedure::HomeLimitSwitch: {
      auto b = std::make_unique<plc::HomeLimitSwitch>(axis_);
      b->in = request_.in;
      b->preference = request_.preference;
      block_ = std::move(b);
      break;
    }
    case PlcopenProcedure::HomeRefPulse: {
      auto b = std::make_unique<plc::HomeRefPulse>(axis_);
      b->reference = request_.after;
      b->in = request_.in;
      b->geometry = request_.geometry;
      b->preference = request_.preference;
      block_ = std::move(b);
      break;
    }
    case PlcopenProcedure::HomeDirect: {
      auto b = std::make_unique<plc::HomeDirect>(axis_);
      b->position = request_.in.set_position;
      b->preference = request_.preference;
      block_ = std::move(b);
      break;
    }
    case PlcopenProcedure::HomeAbsolute:
      block_ = std::make_unique<plc::HomeAbsolute>(axis_);
      break;
    case PlcopenProcedure::McHome: {
      auto b = std::make_unique<plc::McHome>(axis_);
      b->position = request_.in.set_position;
      b->method = request_.method;
      b->time_limit = request_.in.time_limit;
      b->distance_limit = request_.in.distance_limit;
      b->velocity = request_.in.velocity;
      b->creep_velocity = request_.in.creep_velocity;
      b->acceleration = request_.in.acceleration;
      block_ = std::move(b);
      break;
    }
  }
}

PlcopenHoming::~PlcopenHoming() {
  if (timer_ != 0)
    executor_.cancel(timer_);
}

void PlcopenHoming::start(std::function<void(const PlcopenOutcome&)> done) {
  done_ = std::move(done);
  started_ = executor_.now();
  power_.enable = true;
  timer_ = executor_.schedule_after(kCycle, [this] { cycle(); });
}

void PlcopenHoming::interrupt() {
  if (timer_ != 0)
    executor_.cancel(timer_);
  timer_ = 0;
  axis_.stop_motion();
}

// One PLC task cycle: MC_Power until the axis stands enabled, then the block.
void PlcopenHoming::cycle() {
  timer_ = 0;
  power_.update();
  if (!executing_) {
    if (power_.error()) {
      block_->execute = false;
      return finish();
    }
    if (power_.status()) {
      executing_ = true;
      block_->execute = true;
    }
  }
  if (executing_) {
    block_->update();
    ran_ = ran_ || block_->busy();
    if (block_->done() || block_->error() || block_->command_aborted())
      return finish();
  }
  timer_ = executor_.schedule_after(kCycle, [this] { cycle(); });
}

void PlcopenHoming::finish() {
  PlcopenOutcome o;
  auto& r = o.report;
  std::optional<std::int8_t> method;
  plc::Execution execution = plc::Execution::MasterDriven;
  if (const auto* p = dynamic_cast<const plc::Procedure*>(block_.get())) {
    r = p->report();
    execution = p->execution();
    method = p->method();
  } else if (const auto* h = dynamic_cast<const plc::McHome*>(block_.get())) {
    r = h->report();
    execution = plc::Execution::DriveMethod;
    method = h->method.value_or(settings_.homing.method);
  } else {
    execution = plc::Execution::NoMotion;
  }
  if (!ran_)
    o.execution = "not started";  // refused at the rising edge (or MC_Power failed)
  else if (execution == plc::Execution::DriveMethod && method)
    o.execution = fmt::format("drive method {}", *method);
  else
    o.execution = plc::to_string(execution);
  r.node = settings_.node;
  r.axis = settings_.name;
  r.method = ran_ && execution == plc::Execution::DriveMethod && method ? *method : std::int8_t{0};
  r.procedure = fmt::format("PLCopen {} ({})", request_.name, o.execution);
  r.duration = executor_.now() - started_;
  r.complete = block_->done();
  o.aborted = block_->command_aborted();
  if (!r.complete) {
    o.error_id = power_.error() && !executing_ ? power_.error_id() : block_->error_id();
    o.error_text = block_->outputs().error_text;
    const std::string id_text = fmt::format("ErrorID 0x{:04X} {}", static_cast<unsigned>(o.error_id),
                                            plc::to_string(o.error_id));
    std::string what = o.aborted ? "CommandAborted" : id_text;
    if (!o.error_text.empty())
      what += ": " + o.error_text;
    else if (o.error_id != plc::ErrorId::None)
      what += ": " + std::string(plc::describe(o.error_id));
    // A refusal for the inputs is a bad argument (exit 2), everything else a failed homing.
    const bool bad_input = o.error_id == plc::ErrorId::InvalidParameter ||
                           o.error_id == plc::ErrorId::ImpossibleSwitchMode;
    r.failure = master::Failure{
        bad_input ? master::FailureKind::BadArgument : master::FailureKind::HomingError,
        settings_.node, fmt::format("{} {}: {}", request_.name, settings_.name, what),
        std::string{}};  // the block's text says what to do
  } else {
    r.failure = {};
  }
  if (done_)
    done_(o);
}

}  // namespace ds402_master
