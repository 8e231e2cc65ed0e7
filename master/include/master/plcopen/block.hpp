#pragma once
// The PLCopen execute-type function block: rising edge of Execute starts it,
// cyclic update() advances it, the outputs follow PLCopen Part 1 "general
// rules": Busy while running, then exactly one of Done, CommandAborted,
// Error (+ ErrorID); those stay while Execute is high and for one update()
// when Execute is already low. A rising edge while Busy has no effect.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "master/plcopen/axis.hpp"
#include "master/plcopen/types.hpp"

namespace master::plcopen {

class Block {
 public:
  explicit Block(Axis& axis) : axis_(axis) {}
  virtual ~Block();
  Block(const Block&) = delete;
  Block& operator=(const Block&) = delete;

  /// Input: start on the rising edge.
  bool execute = false;

  /// Call cyclically on the executor's thread.
  void update();
  const BlockOutputs& outputs() const { return out_; }
  bool done() const { return out_.done; }
  bool busy() const { return out_.busy; }
  bool active() const { return out_.active; }
  bool command_aborted() const { return out_.command_aborted; }
  bool error() const { return out_.error; }
  ErrorId error_id() const { return out_.error_id; }
  virtual std::string_view name() const = 0;

  /// Another block took the axis (or the procedure that runs this step was
  /// aborted): stop and set CommandAborted.
  void abort();

  /// A step run by a procedure: it neither takes nor releases the axis, and
  /// its errors are reported through the procedure.
  void set_nested(bool nested) { nested_ = nested; }

 protected:
  /// The rising edge: check the axis and parameters, start. Return an error
  /// ID to refuse (the block reports Error, the axis is not touched).
  virtual ErrorId on_start(std::string& why) = 0;
  /// One cycle while Busy.
  virtual void on_cycle() = 0;
  /// Stop what runs (CommandAborted or ErrorStop follows).
  virtual void on_abort() {}
  /// Every update() while not Busy (after the outputs' reset).
  virtual void on_idle() {}

  void finish_done();
  /// A failure of the motion or the drive: Error, ErrorStop.
  void finish_error(ErrorId id, std::string text);
  /// Takes the axis for this block (unless nested).
  void take_axis();
  void release_axis();

  Axis& axis_;

 private:
  void set_terminal();
  BlockOutputs out_;
  bool previous_execute_ = false;
  bool terminal_ = false;
  bool terminal_seen_ = false;
  bool nested_ = false;
};

/// Asynchronous operations run one after the other from update(): each
/// element starts one and returns its handle.
class Sequence {
 public:
  using Start = std::function<AsyncHandle()>;
  enum class Status : std::uint8_t { Running, Done, Failed };

  void clear();
  void add(Start start) { steps_.push_back(std::move(start)); }
  bool empty() const { return steps_.empty(); }
  /// Starts the next operation when the current one finished.
  Status poll();
  const Failure& failure() const { return failure_; }
  /// The last finished operation's result.
  const AsyncResult* last() const { return last_.get(); }

 private:
  std::vector<Start> steps_;
  std::size_t next_ = 0;
  AsyncHandle current_;
  AsyncHandle last_;
  Failure failure_;
};

}  // namespace master::plcopen
