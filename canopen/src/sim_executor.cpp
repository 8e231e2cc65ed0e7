#include "canopen/sim_executor.hpp"

#include <algorithm>
#include <deque>
#include <optional>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace canopen {

namespace {

// A TimerId packs the pool slot (low 32 bits, +1 so that no id is 0) with the
// slot's generation (high 32 bits), which changes every time the slot is freed.
// A stale id, or a stale queue entry, therefore never matches a reused slot.
constexpr TimerId make_id(std::uint32_t slot, std::uint32_t gen) {
  return (static_cast<TimerId>(gen) << 32) | (static_cast<TimerId>(slot) + 1);
}

// Compaction threshold: cancelled entries are dropped on their way out of the
// queues, and all at once only when there are more of them than live ones.
constexpr std::size_t kMinStaleForCompaction = 256;

}  // namespace

struct SimExecutor::Impl {
  struct Entry {
    TimePoint when;
    std::uint64_t seq;
    std::uint32_t slot;
    std::uint32_t gen;
  };
  // std::push_heap builds a max-heap; "later" makes it a min-heap on (when, seq).
  struct Later {
    bool operator()(const Entry& a, const Entry& b) const {
      return a.when != b.when ? a.when > b.when : a.seq > b.seq;
    }
  };
  struct Slot {
    Callback cb;
    std::uint32_t gen = 0;
    bool live = false;
  };
  struct Watch : std::enable_shared_from_this<Watch> {
    Impl* impl = nullptr;
    Bus* bus = nullptr;
    FrameHandler handler;
    LinkHandler on_link;
    LinkState link = LinkState::Up;  // as last seen
    TimerId drain = 0;      // the pending drain event, if any
    bool draining = false;  // handing frames to the handler right now
  };

  TimePoint now;
  std::vector<Entry> heap;  // events due after `now` at the time they were scheduled
  std::deque<Entry> due;    // events due at `now` (posts, past times), in scheduling order
  std::vector<Slot> slots;
  std::vector<std::uint32_t> free_slots;
  std::uint64_t next_seq = 0;
  std::size_t live = 0;
  std::size_t stale = 0;
  std::uint64_t events_run = 0;
  bool in_callback = false;
  std::unordered_map<Bus*, std::shared_ptr<Watch>> watches;

  bool valid(const Entry& e) const { return slots[e.slot].live && slots[e.slot].gen == e.gen; }

  TimerId schedule(TimePoint when, Callback cb) {
    std::uint32_t slot = 0;
    if (free_slots.empty()) {
      slot = static_cast<std::uint32_t>(slots.size());
      slots.emplace_back();
    } else {
      slot = free_slots.back();
      free_slots.pop_back();
    }
    Slot& s = slots[slot];
    s.cb = std::move(cb);
    s.live = true;
    const Entry e{std::max(when, now), next_seq++, slot, s.gen};
    if (e.when <= now) {
      due.push_back(e);
    } else {
      heap.push_back(e);
      std::push_heap(heap.begin(), heap.end(), Later{});
    }
    ++live;
    return make_id(slot, s.gen);
  }

  void free_slot(std::uint32_t slot) {
    Slot& s = slots[slot];
    s.cb = nullptr;
    s.live = false;
    ++s.gen;
    free_slots.push_back(slot);
    --live;
  }

  bool cancel(TimerId id) {
    const auto low = static_cast<std::uint32_t>(id & 0xFFFF'FFFFu);
    if (low == 0 || low > slots.size())
      return false;
    const std::uint32_t slot = low - 1;
    if (!slots[slot].live || slots[slot].gen != static_cast<std::uint32_t>(id >> 32))
      return false;
    free_slot(slot);
    ++stale;
    if (stale > kMinStaleForCompaction && stale > live)
      compact();
    return true;
  }

  void compact() {
    std::erase_if(heap, [this](const Entry& e) { return !valid(e); });
    std::make_heap(heap.begin(), heap.end(), Later{});
    std::erase_if(due, [this](const Entry& e) { return !valid(e); });
    stale = 0;
  }

  void drop_stale_fronts() {
    while (!due.empty() && !valid(due.front())) {
      due.pop_front();
      --stale;
    }
    while (!heap.empty() && !valid(heap.front())) {
      std::pop_heap(heap.begin(), heap.end(), Later{});
      heap.pop_back();
      --stale;
    }
  }

  // The next event to run, if any, without removing it. `due` entries were all
  // scheduled for the current time, so they come before any heap entry, except
  // heap entries due at the same time that were scheduled earlier.
  std::optional<Entry> peek() {
    drop_stale_fronts();
    if (!due.empty()) {
      if (!heap.empty() && heap.front().when <= due.front().when &&
          heap.front().seq < due.front().seq) {
        return heap.front();
      }
      return due.front();
    }
    if (!heap.empty())
      return heap.front();
    return std::nullopt;
  }

  bool step() {
    if (in_callback)
      throw std::logic_error("SimExecutor: run_*()/step() called from inside a callback");
    const auto next = peek();
    if (!next)
      return false;
    run(*next);
    return true;
  }

  // Runs `next`, the entry peek() just returned.
  void run(const Entry& next) {
    if (in_callback)
      throw std::logic_error("SimExecutor: run_*()/step() called from inside a callback");
    if (!due.empty() && due.front().seq == next.seq) {
      due.pop_front();
    } else {
      std::pop_heap(heap.begin(), heap.end(), Later{});
      heap.pop_back();
    }
    now = next.when;
    Callback cb = std::move(slots[next.slot].cb);
    free_slot(next.slot);
    ++events_run;
    in_callback = true;
    struct Reset {
      bool& flag;
      ~Reset() { flag = false; }
    } reset{in_callback};
    cb();
  }

  // The bus reports frames. Inside an event (a sim: bus delivering at the end
  // of a frame) they are handed on at once: no extra event per receiver. From
  // outside a run (e.g. watch() on a bus that already holds frames) a drain
  // event is posted instead, so the handler never runs inside watch().
  void on_ready(Watch& w) {
    if (w.draining)
      return;  // the drain in progress will take it
    if (in_callback) {
      drain_frames(w);
    } else {
      post_drain(w);
    }
  }

  void drain_frames(Watch& w) {
    const auto keep = w.shared_from_this();  // the handler may unwatch
    w.draining = true;
    try {
      while (w.bus != nullptr) {
        auto rx = w.bus->receive();
        if (!rx)
          break;
        w.handler(*rx);
      }
    } catch (...) {
      w.draining = false;
      // The bus only calls the ready handler again once it has been emptied;
      // keep draining on the next run so no frame is stranded.
      if (w.bus != nullptr)
        post_drain(w);
      throw;
    }
    w.draining = false;
    if (w.bus != nullptr)
      check_link(w);
  }

  // Executor::watch's `on_link`: the state as the bus says it after a read.
  static void check_link(Watch& w) {
    const LinkState state = w.bus->link_state();
    if (state == w.link)
      return;
    w.link = state;
    if (w.on_link)
      w.on_link(state);
  }

  void post_drain(Watch& w) {
    if (w.drain != 0)
      return;
    Watch* wp = &w;
    w.drain = schedule(now, [wp] {
      wp->drain = 0;
      wp->impl->drain_frames(*wp);
    });
  }
};

SimExecutor::SimExecutor(TimePoint start) : impl_(std::make_unique<Impl>()) {
  impl_->now = start;
}

// Watched buses are not touched here: they may already be gone (they are
// usually declared after the executor). Whatever runs on the executor must not
// outlive it, so nothing calls their ready handlers again.
SimExecutor::~SimExecutor() = default;

TimePoint SimExecutor::now() const {
  return impl_->now;
}

TimerId SimExecutor::schedule_at(TimePoint when, Callback cb) {
  return impl_->schedule(when, std::move(cb));
}

bool SimExecutor::cancel(TimerId id) {
  return impl_->cancel(id);
}

void SimExecutor::post(Callback cb) {
  impl_->schedule(impl_->now, std::move(cb));
}

void SimExecutor::watch(Bus& bus, FrameHandler handler, LinkHandler on_link) {
  if (bus.fd() >= 0) {
    throw std::invalid_argument(
        "SimExecutor::watch: bus '" + bus.interface_name() +
        "' has a file descriptor; real transports need the RealTimeExecutor");
  }
  if (impl_->watches.contains(&bus)) {
    throw std::invalid_argument("SimExecutor::watch: bus '" + bus.interface_name() +
                                "' is already watched; unwatch() it first");
  }
  auto w = std::make_shared<Impl::Watch>();
  w->impl = impl_.get();
  w->bus = &bus;
  w->handler = std::move(handler);
  w->on_link = std::move(on_link);
  w->link = bus.link_state();
  Impl::Watch* wp = w.get();
  impl_->watches.emplace(&bus, std::move(w));
  bus.set_ready_handler([wp] { wp->impl->on_ready(*wp); });
}

void SimExecutor::unwatch(Bus& bus) {
  auto it = impl_->watches.find(&bus);
  if (it == impl_->watches.end())
    return;
  bus.set_ready_handler({});
  Impl::Watch& w = *it->second;
  if (w.drain != 0)
    impl_->cancel(w.drain);
  w.bus = nullptr;  // a drain in progress sees this and stops
  impl_->watches.erase(it);
}

bool SimExecutor::step() {
  return impl_->step();
}

void SimExecutor::run_until(TimePoint until) {
  while (const auto next = impl_->peek()) {
    if (next->when > until)
      break;
    impl_->run(*next);
  }
  impl_->now = std::max(impl_->now, until);
}

bool SimExecutor::run_until(const std::function<bool()>& done, TimePoint limit) {
  if (done())
    return true;
  while (const auto next = impl_->peek()) {
    if (next->when > limit)
      break;
    impl_->run(*next);
    if (done())
      return true;
  }
  impl_->now = std::max(impl_->now, limit);
  return done();
}

std::size_t SimExecutor::run_all(TimePoint limit) {
  std::size_t count = 0;
  while (const auto next = impl_->peek()) {
    if (next->when > limit) {
      impl_->now = std::max(impl_->now, limit);
      break;
    }
    impl_->run(*next);
    ++count;
  }
  return count;
}

std::size_t SimExecutor::pending() const {
  return impl_->live;
}

std::uint64_t SimExecutor::events_run() const {
  return impl_->events_run;
}

}  // namespace canopen
