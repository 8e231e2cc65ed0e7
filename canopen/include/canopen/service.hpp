#pragma once
// The contract of a passive protocol engine (docs/ARCHITECTURE.md "The passive-core contract", lely-core's
// can_net): frames and the current time go in; frames to send go out through a
// FrameSink; the engine tells when it next needs to be woken. It owns no socket,
// thread, timer or clock, so the same code runs on vcan in real time and in a
// simulation on virtual time, and tests drive it exactly.

#include <optional>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/frame.hpp"
#include "canopen/time.hpp"

namespace canopen {

/// Where an engine puts the frames it wants on the bus, in order.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void send(const Frame& frame) = 0;
};

/// A FrameSink that keeps what it is given; for tests and for batching.
class FrameQueue final : public FrameSink {
 public:
  void send(const Frame& frame) override { frames.push_back(frame); }
  std::vector<Frame> frames;
};

/// A passive protocol engine. Every call is made on one thread (the executor's)
/// with the executor's current time, which never goes backwards between calls.
class Service {
 public:
  virtual ~Service() = default;

  /// A frame received from the bus at `now`. Engines ignore frames not meant
  /// for them, so a driver may hand every frame to every engine.
  virtual void on_frame(const Frame& frame, TimePoint now, FrameSink& out) = 0;

  /// Time has reached `now`: do whatever is due (timeouts, cyclic frames).
  /// Calling it early, or more than once for the same time, is harmless.
  virtual void on_time(TimePoint now, FrameSink& out) = 0;

  /// The earliest time at which on_time() must next be called, if any. Asked
  /// again after every call into the engine (including the application's own).
  virtual std::optional<TimePoint> next_deadline() const = 0;

  /// The bus endpoint's link changed to `state` at `now` (Executor::watch's
  /// `on_link`): the hub hung up, bus-off, the link came back. Default:
  /// nothing (most engines learn of a dead link from their own time-outs).
  virtual void on_link_change(LinkState state, TimePoint now, FrameSink& out) {
    (void)state;
    (void)now;
    (void)out;
  }
};

}  // namespace canopen
