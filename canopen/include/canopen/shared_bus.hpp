#pragma once
// One bus connection shared by several nodes of one process, as one device
// with several nodes shares its CAN controller (docs/ARCHITECTURE.md "How a
// frame travels"). The emulator runs all its drives on one: on ipc: the hub
// then has one client for the whole emulator instead of one per node, and
// serves every frame once to it rather than once per node (127 nodes made the
// hub's and the kernel's fan-out the bottleneck).
//
// Contract:
// - attach() makes an endpoint, a Bus like any other (fd-less: the executor
//   drains it through its ready handler). Every frame the upstream bus
//   receives is delivered to every endpoint; every frame an endpoint sends
//   goes to the upstream bus and, once the upstream took it, to every other
//   endpoint, never back to its sender (the Bus contract's "no echo"). A
//   frame the upstream refuses (TxQueueFull, Disconnected, ...) reaches no
//   one, as on a real bus a frame that never got on the wire.
// - Order: a frame is queued at every endpoint before any endpoint's handler
//   runs, so a frame sent in reaction to another is queued behind it
//   everywhere; all endpoints see one order. The upstream's other clients see
//   the same order for the frames of this process; between this process's and
//   theirs the order may differ by what was in flight, as between two
//   controllers on one CAN bus before arbitration.
// - Receive time: frames from the upstream carry its timestamp; frames from
//   another endpoint the executor's now() (virtual time on a SimExecutor).
// - Link state and error are the upstream's; when the upstream's changes (or
//   replace_upstream() puts another in its place) every endpoint is made to be
//   read, so the executors watching them report the change (Executor::watch's
//   `on_link`). Each endpoint has its own
//   filters, error-frame switch and counters; its receive queue is bounded by
//   kQueueLimit frames (beyond: rx_dropped), which a watched endpoint never
//   reaches since the executor drains it every turn.
// - All calls on the executor's thread. The endpoints must be destroyed before
//   the SharedBus, the SharedBus before the executor.

#include <cstddef>
#include <memory>
#include <vector>

#include "canopen/bus.hpp"
#include "canopen/executor.hpp"

namespace canopen {

class SharedBus {
 public:
  static constexpr std::size_t kQueueLimit = 4096;

  /// Watches `upstream` on `executor` (std::invalid_argument for a null one).
  SharedBus(Executor& executor, std::unique_ptr<Bus> upstream);
  ~SharedBus();  ///< unwatches the upstream
  SharedBus(const SharedBus&) = delete;
  SharedBus& operator=(const SharedBus&) = delete;

  /// A new endpoint on the shared connection.
  std::unique_ptr<Bus> attach();

  /// Puts a new connection in the place of the old one (a reconnect): the
  /// endpoints stay, their link state is the new upstream's from now on.
  void replace_upstream(std::unique_ptr<Bus> upstream);

  Bus& upstream() { return *upstream_; }
  std::size_t endpoints() const { return endpoints_.size(); }

 private:
  class Endpoint;
  void deliver(const RxFrame& rx, const Endpoint* sender);
  void watch_upstream();
  void signal_all();  // makes every endpoint be read (a link change)

  Executor& executor_;
  std::unique_ptr<Bus> upstream_;
  std::vector<Endpoint*> endpoints_;  // attach order; each removes itself
};

}  // namespace canopen
