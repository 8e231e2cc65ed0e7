// The PLCopen axis and the execute-block machinery: Execute edges, output
// latching, aborts, sequences of asynchronous master operations.

#include "master/plcopen/axis.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

#include "canopen/od_types.hpp"
#include "cia402/objects.hpp"
#include "master/plcopen/block.hpp"

namespace master::plcopen {

namespace od402 = cia402::od;

namespace {

template <class T>
std::vector<std::uint8_t> le(T value) {
  std::vector<std::uint8_t> b(canopen::encoded_size<T>());
  canopen::encode(value, b.data());
  return b;
}

}  // namespace

Axis::Axis(Master& master, std::uint8_t node, std::shared_ptr<spdlog::logger> logger)
    : master_(master), node_(node), settings_(master.robot().axis_by_node(node)), logger_(std::move(logger)) {
  if (settings_ == nullptr)
    throw std::invalid_argument(fmt::format("node {} is not an axis of {}", node, master.robot().source));
}

canopen::TimePoint Axis::now() const { return master_.executor().now(); }

void Axis::take(Block& block) {
  if (owner_ != nullptr && owner_ != &block) {
    Block* previous = owner_;
    owner_ = nullptr;
    previous->abort();
  }
  owner_ = &block;
}

void Axis::release(const Block& block) {
  if (owner_ == &block)
    owner_ = nullptr;
}

void Axis::set_state(AxisState state) {
  if (state == state_)
    return;
  logger_->debug("{}: PLCopen axis {} -> {}", settings_->name, to_string(state_), to_string(state));
  state_ = state;
}

void Axis::error_stop(const Block& block, ErrorId id, const std::string& text) {
  logger_->error("{}: {} error 0x{:04X} {}: {}", settings_->name, block.name(), static_cast<unsigned>(id),
                 to_string(id), text);
  stop_motion();
  pending_reference.reset();
  set_state(AxisState::ErrorStop);
}

AsyncHandle Axis::write(std::uint16_t index, std::uint8_t sub, std::vector<std::uint8_t> bytes) {
  auto r = std::make_shared<AsyncResult>();
  master_.sdo_write(node_, index, sub, std::move(bytes), [r, index, sub, this](const canopen::SdoResult& s) {
    r->finished = true;
    if (!s) {
      r->failure = Failure{FailureKind::SdoFailed, node_,
                           fmt::format("{}: writing 0x{:04X}:{:02X} failed: {}", settings_->name, index, sub,
                                       s.error.message()),
                           "check that the drive is operational and supports the object"};
    }
  });
  return r;
}

AsyncHandle Axis::write_u8(std::uint16_t i, std::uint8_t s, std::uint8_t v) { return write(i, s, le(v)); }
AsyncHandle Axis::write_i8(std::uint16_t i, std::uint8_t s, std::int8_t v) { return write(i, s, le(v)); }
AsyncHandle Axis::write_u16(std::uint16_t i, std::uint8_t s, std::uint16_t v) { return write(i, s, le(v)); }
AsyncHandle Axis::write_i16(std::uint16_t i, std::uint8_t s, std::int16_t v) { return write(i, s, le(v)); }
AsyncHandle Axis::write_u32(std::uint16_t i, std::uint8_t s, std::uint32_t v) { return write(i, s, le(v)); }
AsyncHandle Axis::write_i32(std::uint16_t i, std::uint8_t s, std::int32_t v) { return write(i, s, le(v)); }

AsyncHandle Axis::read(std::uint16_t index, std::uint8_t sub) {
  auto r = std::make_shared<AsyncResult>();
  master_.sdo_read(node_, index, sub, [r, index, sub, this](const canopen::SdoResult& s) {
    r->finished = true;
    if (!s) {
      r->failure = Failure{FailureKind::SdoFailed, node_,
                           fmt::format("{}: reading 0x{:04X}:{:02X} failed: {}", settings_->name, index, sub,
                                       s.error.message()),
                           "check that the drive is operational and supports the object"};
      return;
    }
    r->data.assign(s.data.begin(), s.data.end());
  });
  return r;
}

AsyncHandle Axis::drive_to(cia402::DriveState target) {
  auto r = std::make_shared<AsyncResult>();
  master_.drive_to(node_, target, [r](const Failure& f) {
    r->finished = true;
    r->failure = f;
  });
  return r;
}

AsyncHandle Axis::home(const HomeRequest& request) {
  auto r = std::make_shared<AsyncResult>();
  master_.home(request, [r](const AxisHomeReport& report) {
    r->finished = true;
    r->failure = report.failure;
    r->home = report;
  });
  return r;
}

void Axis::stop_motion() {
  (void)write_i32(od402::k60ff_target_velocity, 0, 0);
  master_.halt(node_, "stopped by a PLCopen block");
}

std::int64_t decode_signed(const AsyncResult& r) {
  std::uint64_t u = 0;
  for (std::size_t i = 0; i < r.data.size() && i < 8; ++i)
    u |= static_cast<std::uint64_t>(r.data[i]) << (8 * i);
  const std::size_t bits = 8 * std::min<std::size_t>(r.data.size(), 8);
  if (bits > 0 && bits < 64 && (u >> (bits - 1)) != 0)
    u |= ~std::uint64_t{0} << bits;  // sign extension
  return static_cast<std::int64_t>(u);
}

std::uint64_t decode_unsigned(const AsyncResult& r) {
  std::uint64_t u = 0;
  for (std::size_t i = 0; i < r.data.size() && i < 8; ++i)
    u |= static_cast<std::uint64_t>(r.data[i]) << (8 * i);
  return u;
}

ErrorId error_id_of(const Failure& f) {
  switch (f.kind) {
    case FailureKind::None: return ErrorId::None;
    case FailureKind::BusError:
    case FailureKind::SdoFailed:
    case FailureKind::WrongDevice:
    case FailureKind::DuplicateNode:
    case FailureKind::BadArgument: return ErrorId::CommunicationError;
    case FailureKind::MissingNode:
    case FailureKind::NodeReset:
    case FailureKind::NodeLost: return ErrorId::NodeLost;
    case FailureKind::StateTimeout: return ErrorId::DriveStateTimeout;
    case FailureKind::DriveFault: return ErrorId::DriveFault;
    case FailureKind::HomingError:
    case FailureKind::HomingInterrupted:
    case FailureKind::Halted: return ErrorId::DriveHomingError;
    case FailureKind::HomingTimeout: return ErrorId::TimeLimitExceeded;
  }
  return ErrorId::CommunicationError;
}

// ---- Block ----------------------------------------------------------------------

Block::~Block() { axis_.release(*this); }

void Block::update() {
  if (terminal_ && !execute && terminal_seen_) {
    const BlockOutputs cleared{};
    out_ = cleared;
    terminal_ = false;
  }
  const bool rising = execute && !previous_execute_;
  previous_execute_ = execute;
  if (rising && !out_.busy) {
    out_ = BlockOutputs{};
    terminal_ = false;
    std::string why;
    const ErrorId refused = on_start(why);
    if (refused != ErrorId::None) {
      out_.error = true;
      out_.error_id = refused;
      out_.error_text = why.empty() ? std::string(describe(refused)) : why;
      axis_.logger()->warn("{}: {} refused: {}", axis_.settings().name, name(), out_.error_text);
      set_terminal();
    } else {
      out_.busy = true;
    }
  }
  if (out_.busy)
    on_cycle();
  else
    on_idle();
  if (terminal_)
    terminal_seen_ = true;
}

void Block::set_terminal() {
  terminal_ = true;
  terminal_seen_ = false;
}

void Block::abort() {
  if (!out_.busy)
    return;
  on_abort();
  out_.busy = false;
  out_.active = false;
  out_.command_aborted = true;
  set_terminal();
  if (!nested_)
    axis_.release(*this);
}

void Block::take_axis() {
  if (!nested_)
    axis_.take(*this);
  out_.active = true;
}

void Block::release_axis() {
  if (!nested_)
    axis_.release(*this);
  out_.active = false;
}

void Block::finish_done() {
  out_.busy = false;
  out_.done = true;
  release_axis();
  set_terminal();
}

void Block::finish_error(ErrorId id, std::string text) {
  out_.busy = false;
  out_.error = true;
  out_.error_id = id;
  out_.error_text = std::move(text);
  if (!nested_)
    axis_.error_stop(*this, id, out_.error_text);
  release_axis();
  set_terminal();
}

// ---- Sequence -------------------------------------------------------------------

void Sequence::clear() {
  steps_.clear();
  next_ = 0;
  current_.reset();
  last_.reset();
  failure_ = Failure{};
}

Sequence::Status Sequence::poll() {
  for (;;) {
    if (failure_)
      return Status::Failed;
    if (current_) {
      if (!current_->finished)
        return Status::Running;
      last_ = current_;
      current_.reset();
      if (last_->failure) {
        failure_ = last_->failure;
        return Status::Failed;
      }
    }
    if (next_ >= steps_.size())
      return Status::Done;
    current_ = steps_[next_++]();
    if (!current_)  // a step with nothing to wait for
      continue;
  }
}

}  // namespace master::plcopen
