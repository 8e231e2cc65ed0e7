#include "emulator/axis.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <spdlog/logger.h>

namespace emulator {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

int direction_of(double velocity) { return velocity > 0.0 ? 1 : (velocity < 0.0 ? -1 : 0); }

// Time after which a monotone quadratic motion (position offset 0, velocity v,
// acceleration a, moving in `direction`) has covered `delta`. The form
// 2Δ / (v ± √(v² + 2aΔ)) avoids the cancellation of the textbook formula.
double time_to_cover(double delta, double v, double a, int direction) {
  if (delta == 0.0) {
    return 0.0;
  }
  if (a == 0.0) {
    return v != 0.0 ? delta / v : 0.0;
  }
  const double disc = std::max(0.0, v * v + 2.0 * a * delta);
  const double den = v + static_cast<double>(direction) * std::sqrt(disc);
  return den != 0.0 ? 2.0 * delta / den : 0.0;
}

// The switches' seeds: one independent stream per switch from the axis seed.
std::uint64_t switch_seed(std::uint64_t seed, std::uint64_t which) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32U),
                    static_cast<std::uint32_t>(which)};
  std::array<std::uint32_t, 2> words{};
  seq.generate(words.begin(), words.end());
  return (static_cast<std::uint64_t>(words[0]) << 32U) | words[1];
}

}  // namespace

// Candidates for the next edge within a monotone piece of motion. Equal levels
// are ordered by `priority` (index, home switch, limits, following error) so
// that the gated home input follows the index edge that opens it.
struct Axis::Candidate {
  enum class Kind : std::uint8_t { Index, Home, NegativeLimit, PositiveLimit, FollowingError };
  double level = 0.0;
  Kind kind = Kind::Index;
  bool becomes_active = false;
  std::int64_t window = 0;
};

Axis::Axis(AxisConfig config, canopen::TimePoint start, std::shared_ptr<spdlog::logger> logger)
    : config_(std::move(config)), logger_(std::move(logger)), epoch_(start), now_(start) {
  if (const std::string problem = validate(config_); !problem.empty()) {
    throw std::invalid_argument(problem);
  }
  counts_per_output_rad_ = config_.counts_per_output_rad();
  cpr_ = static_cast<double>(config_.encoder.counts_per_revolution());
  const double x0 = config_.initial_position_rad * counts_per_output_rad_;
  origin_floor_ = std::floor(x0);
  index_base_ = config_.encoder.index_angle_rad / (2.0 * std::numbers::pi) * cpr_;
  index_width_ = config_.encoder.index_width_counts;
  stop_min_ = config_.hard_stop_negative_rad * counts_per_output_rad_;
  stop_max_ = config_.hard_stop_positive_rad * counts_per_output_rad_;
  fe_window_ = config_.following_error_window_counts;
  profile_ = MotionProfile(x0, 0.0);

  const auto counts_of_travel = [&](double metres) {
    return config_.travel_to_rad(metres) * counts_per_output_rad_;
  };
  const auto make = [&](double lower, double upper, const SwitchConfig& sw, std::uint64_t which) {
    return SwitchModel(lower, upper, counts_of_travel(sw.characteristics.hysteresis_m),
                       counts_of_travel(sw.characteristics.repeatability_m),
                       switch_seed(config_.seed, which), x0);
  };
  if (config_.home.present) {
    const double c = counts_per_output_rad_;
    switch (config_.home.geometry) {
      case HomeSwitchGeometry::Positive:
        home_.emplace(make(config_.home.edge_rad * c, kInf, config_.home.sw, 1));
        break;
      case HomeSwitchGeometry::Negative:
        home_.emplace(make(-kInf, config_.home.edge_rad * c, config_.home.sw, 1));
        break;
      case HomeSwitchGeometry::Cam:
        home_.emplace(
            make(config_.home.lower_rad * c, config_.home.upper_rad * c, config_.home.sw, 1));
        break;
    }
  }
  if (config_.negative_limit.present) {
    negative_limit_.emplace(make(-kInf, config_.negative_limit.position_rad * counts_per_output_rad_,
                                 config_.negative_limit.sw, 2));
  }
  if (config_.positive_limit.present) {
    positive_limit_.emplace(make(config_.positive_limit.position_rad * counts_per_output_rad_,
                                 kInf, config_.positive_limit.sw, 3));
  }
  if (config_.encoder.index_present) {
    const double k = std::floor((x0 - index_base_) / cpr_);
    index_window_ = static_cast<std::int64_t>(k);
    index_on_ = x0 - (index_base_ + k * cpr_) < index_width_;
  }
  home_input_ = home_input_level();
}

double Axis::seconds_of(canopen::TimePoint t) const {
  return std::chrono::duration<double>(t - epoch_).count();
}

canopen::TimePoint Axis::time_of(double seconds) const {
  return epoch_ + canopen::Duration{static_cast<canopen::Duration::rep>(std::llround(seconds * 1e9))};
}

std::int64_t Axis::count_of(double x) const {
  return static_cast<std::int64_t>(std::floor(x) - origin_floor_) + count_jump_;
}

double Axis::actual_at(double demand_position) const {
  return std::clamp(demand_position, stop_min_, stop_max_);
}

bool Axis::home_input_level() const {
  if (!home_) {
    return config_.home.sw.input_inverted;
  }
  const bool electrical = home_->actuated() != config_.home.sw.normally_closed;
  const bool gated =
      config_.home_input == HomeInputWiring::SwitchAndIndex ? (electrical && index_on_) : electrical;
  return gated != config_.home.sw.input_inverted;
}

std::optional<Axis::Candidate> Axis::next_index_crossing(double x, int direction) const {
  if (!config_.encoder.index_present) {
    return std::nullopt;
  }
  Candidate c;
  c.kind = Candidate::Kind::Index;
  if (index_on_) {
    const double a = index_base_ + static_cast<double>(index_window_) * cpr_;
    c.level = direction > 0 ? a + index_width_ : a;
    c.becomes_active = false;
    c.window = index_window_;
  } else if (direction > 0) {
    const double k = std::ceil((x - index_base_) / cpr_);
    c.level = index_base_ + k * cpr_;
    c.becomes_active = true;
    c.window = static_cast<std::int64_t>(k);
  } else {
    const double k = std::floor((x - index_base_ - index_width_) / cpr_);
    c.level = index_base_ + k * cpr_ + index_width_;
    c.becomes_active = true;
    c.window = static_cast<std::int64_t>(k);
  }
  return c;
}

void Axis::advance_to(canopen::TimePoint t, std::vector<EdgeEvent>& events) {
  const double t_end = seconds_of(t);
  if (!(t > now_)) {
    return;
  }
  sensors_.reset();
  while (t_ < t_end) {
    const auto& segments = profile_.segments();
    const std::size_t i = profile_.segment_at(t_);
    const MotionSegment& s = segments[i];
    const double segment_end = i + 1 < segments.size() ? segments[i + 1].start_s : kInf;
    double piece_end = std::min(segment_end, t_end);
    if (s.acceleration != 0.0) {
      // Split at the turning point so that every piece is monotone.
      const double t_turn = s.start_s - s.velocity / s.acceleration;
      if (t_turn > t_ && t_turn < piece_end) {
        piece_end = t_turn;
      }
    }
    const int direction = direction_of(s.velocity_at(0.5 * (t_ + piece_end)));
    if (direction != 0) {
      scan_piece(s, t_, piece_end, direction, events);
    }
    t_ = piece_end;
  }
  t_ = t_end;
  now_ = t;
}

std::vector<EdgeEvent> Axis::advance_to(canopen::TimePoint t) {
  std::vector<EdgeEvent> events;
  advance_to(t, events);
  return events;
}

void Axis::scan_piece(const MotionSegment& segment, double t_begin, double t_end, int direction,
                      std::vector<EdgeEvent>& events) {
  const double x_begin = segment.position_at(t_begin);
  const double v_begin = segment.velocity_at(t_begin);
  const double x_end = segment.position_at(t_end);
  const double dir = static_cast<double>(direction);
  double x = x_begin;  // demand position; the truth is actual_at(x)

  for (;;) {
    std::optional<Candidate> best;
    const auto consider = [&](const Candidate& c, bool sensor) {
      if (sensor && (c.level < stop_min_ || c.level > stop_max_)) {
        return;  // beyond an end stop: the axis never gets there
      }
      const double ahead = (c.level - x) * dir;
      if (ahead < 0.0 || (x_end - c.level) * dir < 0.0) {
        return;
      }
      if (!best || ahead < (best->level - x) * dir) {
        best = c;  // equal distance keeps the earlier (higher-priority) candidate
      }
    };
    const double xt = actual_at(x);
    if (auto c = next_index_crossing(xt, direction)) {
      consider(*c, true);
    }
    const auto switch_candidate = [&](const std::optional<SwitchModel>& sw, Candidate::Kind kind) {
      if (!sw) {
        return;
      }
      if (auto crossing = sw->next_crossing(xt, direction)) {
        consider(Candidate{crossing->level, kind, !sw->actuated(), 0}, true);
      }
    };
    switch_candidate(home_, Candidate::Kind::Home);
    switch_candidate(negative_limit_, Candidate::Kind::NegativeLimit);
    switch_candidate(positive_limit_, Candidate::Kind::PositiveLimit);
    {
      Candidate c{0.0, Candidate::Kind::FollowingError, false, 0};
      const double hi = stop_max_ + fe_window_;
      const double lo = stop_min_ - fe_window_;
      if (following_error_side_ == 0) {
        c.level = direction > 0 ? hi : lo;
        c.becomes_active = true;
        consider(c, false);
      } else if (following_error_side_ * direction < 0) {
        c.level = following_error_side_ > 0 ? hi : lo;
        consider(c, false);
      }
    }
    if (!best) {
      return;
    }

    const double tau = time_to_cover(best->level - x_begin, v_begin, segment.acceleration, direction);
    const double t = std::clamp(t_begin + tau, t_begin, t_end);
    const double velocity = segment.velocity_at(t);
    x = best->level;
    const bool home_before = home_input_;
    switch (best->kind) {
      case Candidate::Kind::Index:
        index_on_ = best->becomes_active;
        index_window_ = best->window;
        emit(events, t, Signal::IndexPulse, index_on_, direction, x, velocity);
        log_truth(t, TruthSignal::IndexPulse, index_on_, direction, x);
        break;
      case Candidate::Kind::Home:
        home_->cross(x, direction);
        log_truth(t, TruthSignal::HomeSwitch, home_->actuated(), direction, x);
        break;
      case Candidate::Kind::NegativeLimit: {
        negative_limit_->cross(x, direction);
        const auto& sw = config_.negative_limit.sw;
        emit(events, t, Signal::NegativeLimit,
             (negative_limit_->actuated() != sw.normally_closed) != sw.input_inverted, direction, x,
             velocity);
        log_truth(t, TruthSignal::NegativeLimit, negative_limit_->actuated(), direction, x);
        break;
      }
      case Candidate::Kind::PositiveLimit: {
        positive_limit_->cross(x, direction);
        const auto& sw = config_.positive_limit.sw;
        emit(events, t, Signal::PositiveLimit,
             (positive_limit_->actuated() != sw.normally_closed) != sw.input_inverted, direction, x,
             velocity);
        log_truth(t, TruthSignal::PositiveLimit, positive_limit_->actuated(), direction, x);
        break;
      }
      case Candidate::Kind::FollowingError:
        following_error_side_ = best->becomes_active ? direction : 0;
        emit(events, t, Signal::FollowingError, best->becomes_active, direction, actual_at(x),
             velocity);
        break;
    }
    home_input_ = home_input_level();
    if (home_input_ != home_before) {
      emit(events, t, Signal::HomeInput, home_input_, direction, x, velocity);
    }
  }
}

std::int64_t Axis::latched_count(double x, int direction) const {
  return static_cast<std::int64_t>(count_entered(x, direction) - origin_floor_) + count_jump_;
}

void Axis::emit(std::vector<EdgeEvent>& events, double t, Signal signal, bool level,
                int direction, double x, double velocity) {
  // The hardware latch (index, touch probe, home and limit inputs) holds the
  // count of the quadrature state the encoder enters at the edge. Moving -
  // that is not floor(x) when the edge lies on a count boundary: the one-count
  // gated index's leading edge moving - is its upper end a_k + 1, where
  // floor() would give the state just left, one count above the index's own
  // (a gated Z, ANDed with A and B to one quadrature state, latches that
  // state's count whichever way the shaft turns).
  events.push_back(EdgeEvent{time_of(t), signal, level, direction, latched_count(x, direction), velocity});
  if (signal == Signal::IndexPulse && level) {
    check_index(events.back().count);
  }
  if (logger_ && logger_->should_log(spdlog::level::trace)) {
    logger_->trace("axis edge {} -> {} at count {} moving {} ({:.1f} counts/s)", to_string(signal),
                   level ? 1 : 0, events.back().count, direction, velocity);
  }
}

void Axis::check_index(std::int64_t count) {
  const auto period = static_cast<std::int64_t>(cpr_);
  const std::int64_t residue = ((count % period) + period) % period;
  if (!index_reference_) {
    index_reference_ = residue;
    return;
  }
  std::int64_t off = residue - *index_reference_;
  if (off > period / 2) {
    off -= period;
  } else if (off < -period / 2) {
    off += period;
  }
  const auto tolerance = static_cast<std::int64_t>(std::ceil(index_width_)) + 1;
  if ((off > tolerance || off < -tolerance) && !encoder_error_) {
    encoder_error_ = off;
    if (logger_) {
      logger_->debug("encoder index check: the index pulse came at count {}, {} counts off", count, off);
    }
  }
}

void Axis::acknowledge_encoder_error() {
  encoder_error_.reset();
  index_reference_.reset();
}

void Axis::inject_count_jump(std::int64_t counts) {
  sensors_.reset();
  count_jump_ += counts;
}

void Axis::log_truth(double t, TruthSignal signal, bool active, int direction, double x) {
  const TruthEdge edge{time_of(t), signal, active, direction, x - origin_floor_, x / counts_per_output_rad_};
  if (config_.record_truth_edges) {
    truth_edges_.push_back(edge);
  }
  // A short history for the truth side (0x4000 "simulation only"), which looks
  // up the edge a homing latched once the homing has ended.
  recent_truth_edges_.push_back(edge);
  if (recent_truth_edges_.size() > kRecentTruthEdges) {
    recent_truth_edges_.pop_front();
  }
}

std::optional<TruthEdge> Axis::truth_edge_at(canopen::TimePoint time, TruthSignal signal) const {
  for (auto it = recent_truth_edges_.rbegin(); it != recent_truth_edges_.rend(); ++it) {
    if (it->time == time && it->signal == signal) {
      return *it;
    }
  }
  return std::nullopt;
}

IndexGeometry Axis::truth_index() const {
  return IndexGeometry{config_.encoder.index_present, index_base_, cpr_, index_width_};
}

SensorView Axis::sensors() const {
  if (sensors_) {
    return *sensors_;
  }
  const double x = actual_at(profile_.at(t_).position);
  SensorView view;
  view.encoder_count = count_of(x);
  view.index_pulse = index_on_;
  view.home_input = home_input_;
  const auto logical = [](const std::optional<SwitchModel>& sw, const LimitSwitchConfig& c) {
    const bool actuated = sw && sw->actuated();
    return (actuated != c.sw.normally_closed) != c.sw.input_inverted;
  };
  view.negative_limit = logical(negative_limit_, config_.negative_limit);
  view.positive_limit = logical(positive_limit_, config_.positive_limit);
  sensors_ = view;
  return view;
}

Demand Axis::demand() const {
  const MotionState s = profile_.at(t_);
  return Demand{s.position - origin_floor_, s.velocity, s.acceleration, profile_.at_rest(t_)};
}

double Axis::following_error() const {
  const double x = profile_.at(t_).position;
  return x - actual_at(x);
}

bool Axis::command_velocity(double velocity, double acceleration, double deceleration) {
  sensors_.reset();
  return profile_.velocity_move(t_, velocity, acceleration, deceleration);
}

bool Axis::command_position(double target, double max_speed, double acceleration,
                            double deceleration) {
  sensors_.reset();
  return profile_.position_move(t_, target + origin_floor_, max_speed, acceleration, deceleration);
}

bool Axis::command_stop(double deceleration) {
  sensors_.reset();
  return profile_.velocity_move(t_, 0.0, deceleration, deceleration);
}

void Axis::align_demand_to_actual() {
  sensors_.reset();
  profile_.hold(t_, actual_at(profile_.at(t_).position));
  following_error_side_ = 0;
}

AxisTruth Axis::truth() const {
  const MotionState s = profile_.at(t_);
  const double x = actual_at(s.position);
  const bool free = s.position > stop_min_ && s.position < stop_max_;
  AxisTruth t;
  t.counts = x - origin_floor_;
  t.output_position_rad = x / counts_per_output_rad_;
  t.output_velocity_rad_s = free ? s.velocity / counts_per_output_rad_ : 0.0;
  t.output_acceleration_rad_s2 = free ? s.acceleration / counts_per_output_rad_ : 0.0;
  t.motor_position_rad = x / cpr_ * 2.0 * std::numbers::pi;
  t.at_hard_stop = s.position < stop_min_ || s.position > stop_max_;
  t.home_switch_actuated = home_ && home_->actuated();
  t.negative_limit_actuated = negative_limit_ && negative_limit_->actuated();
  t.positive_limit_actuated = positive_limit_ && positive_limit_->actuated();
  return t;
}

double Axis::truth_counts_of(double output_rad) const {
  return output_rad * counts_per_output_rad_ - origin_floor_;
}

double Axis::truth_output_rad_of(double counts) const {
  return (counts + origin_floor_) / counts_per_output_rad_;
}

const SwitchModel* Axis::truth_home_switch() const { return home_ ? &*home_ : nullptr; }
const SwitchModel* Axis::truth_negative_limit() const {
  return negative_limit_ ? &*negative_limit_ : nullptr;
}
const SwitchModel* Axis::truth_positive_limit() const {
  return positive_limit_ ? &*positive_limit_ : nullptr;
}

}  // namespace emulator
