#include "canopen/realtime_executor.hpp"

#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <system_error>
#include <unordered_map>
#include <utility>
#include <vector>

namespace canopen {

namespace {

// epoll user data: these two keys, watches from kFirstWatchKey on. A key is
// looked up on every event, so a watch removed while a batch of events is being
// handled is simply not found, never a dangling pointer.
constexpr std::uint64_t kWakeKey = 0;
constexpr std::uint64_t kTimerKey = 1;
constexpr std::uint64_t kFirstWatchKey = 2;

// Frames taken from one bus per wakeup (one Bus::receive_many(), which a
// transport serves with one system call: recvmmsg on ipc: and SocketCAN)
// before the loop looks at timers and the other buses again; epoll is
// level-triggered, so the rest are not lost.
constexpr std::size_t kFramesPerWakeup = 64;

[[noreturn]] void throw_errno(const char* what) {
  throw std::system_error(errno, std::generic_category(), what);
}

class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0)
      ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

itimerspec absolute_expiry(std::optional<TimePoint> when) {
  itimerspec spec{};
  if (!when)
    return spec;  // all zero: disarmed
  // An all-zero it_value would disarm the timer; a time at or before the clock's
  // origin is long past anyway, so 1 ns fires at once.
  const auto ns = std::max<std::int64_t>(when->time_since_epoch().count(), 1);
  spec.it_value.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  spec.it_value.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  return spec;
}

}  // namespace

struct RealTimeExecutor::Impl {
  struct Watch {
    Bus* bus = nullptr;
    int fd = -1;
    bool polled = false;  // registered with epoll
    FrameHandler handler;
    LinkHandler on_link;
    LinkState link = LinkState::Up;  // as last seen
    // The frames of the last receive_many(); [next, count) not yet handed to
    // the handler (left there only when a handler threw).
    std::array<RxFrame, kFramesPerWakeup> batch{};
    std::size_t next = 0;
    std::size_t count = 0;
  };

  Fd epoll{::epoll_create1(EPOLL_CLOEXEC)};
  Fd timer{::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC)};
  Fd wake{::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)};

  // Timers, ordered by (due time, id): ids grow with every schedule_at(), so
  // this is "due time, then scheduling order".
  std::map<std::pair<TimePoint, TimerId>, Callback> timers;
  std::unordered_map<TimerId, TimePoint> due_of;
  TimerId next_id = 1;
  std::optional<TimePoint> armed;

  std::mutex posted_mutex;
  std::vector<Callback> posted;  // guarded by posted_mutex

  std::atomic<bool> stop_requested{false};
  // A write to `wake` not yet read: one is enough to end the wait, so the many
  // posts of a busy turn (a shared bus makes one per node and frame) cost one
  // system call, not one each.
  std::atomic<bool> wake_pending{false};
  bool running = false;

  std::unordered_map<std::uint64_t, std::shared_ptr<Watch>> watches;
  std::unordered_map<Bus*, std::uint64_t> watch_key_of;
  std::uint64_t next_watch_key = kFirstWatchKey;
  std::vector<Bus*> held;  // the watched buses, held for a turn

  Impl() {
    if (epoll.get() < 0)
      throw_errno("RealTimeExecutor: epoll_create1");
    if (timer.get() < 0)
      throw_errno("RealTimeExecutor: timerfd_create(CLOCK_MONOTONIC)");
    if (wake.get() < 0)
      throw_errno("RealTimeExecutor: eventfd");
    add_to_epoll(wake.get(), kWakeKey);
    add_to_epoll(timer.get(), kTimerKey);
  }

  void add_to_epoll(int fd, std::uint64_t key) {
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.u64 = key;
    if (::epoll_ctl(epoll.get(), EPOLL_CTL_ADD, fd, &ev) != 0) {
      throw_errno("RealTimeExecutor: epoll_ctl(EPOLL_CTL_ADD)");
    }
  }

  void signal_wake() noexcept {
    if (wake_pending.exchange(true, std::memory_order_acq_rel))
      return;  // the loop has yet to read the last one
    const std::uint64_t one = 1;
    // EAGAIN means the counter is saturated: a wakeup is pending anyway.
    [[maybe_unused]] const auto n = ::write(wake.get(), &one, sizeof one);
  }

  // Read first, then clear: a post racing with this either finds the flag
  // still set (and its callback is already queued for run_posted(), which
  // follows), or writes again.
  void consume_wake() noexcept {
    consume(wake.get());
    wake_pending.store(false, std::memory_order_release);
  }

  void consume(int fd) noexcept {
    std::uint64_t value = 0;
    [[maybe_unused]] const auto n = ::read(fd, &value, sizeof value);
  }

  void push_posted(Callback cb) {
    {
      std::lock_guard lock(posted_mutex);
      posted.push_back(std::move(cb));
    }
    signal_wake();
  }

  void run_posted() {
    std::vector<Callback> batch;
    {
      std::lock_guard lock(posted_mutex);
      batch.swap(posted);
    }
    for (std::size_t i = 0; i < batch.size(); ++i) {
      try {
        batch[i]();
      } catch (...) {
        // Keep what has not run yet, ahead of anything posted meanwhile.
        std::lock_guard lock(posted_mutex);
        posted.insert(posted.begin(),
                      std::make_move_iterator(batch.begin() + static_cast<std::ptrdiff_t>(i) + 1),
                      std::make_move_iterator(batch.end()));
        throw;
      }
    }
  }

  void run_due_timers(TimePoint batch_now) {
    // Only timers that existed when the batch started: a callback that keeps
    // scheduling itself "now" runs again on the next turn, after I/O.
    const TimerId id_limit = next_id;
    while (!timers.empty()) {
      auto it = timers.begin();
      if (it->first.first > batch_now || it->first.second >= id_limit)
        break;
      Callback cb = std::move(it->second);
      due_of.erase(it->first.second);
      timers.erase(it);
      cb();
    }
  }

  void arm(std::optional<TimePoint> deadline) {
    std::optional<TimePoint> target;
    if (!timers.empty())
      target = timers.begin()->first.first;
    if (deadline && (!target || *deadline < *target))
      target = deadline;
    if (target == armed)
      return;
    // A later expiry than the armed one (a timeout pushed out, as an SDO or
    // heartbeat timer is on every frame), or none: keep the earlier one. Its
    // wakeup finds nothing due and arms then; that saves a timerfd_settime()
    // per frame for one spurious wakeup per timeout period.
    if (armed && (!target || *armed <= *target))
      return;
    const itimerspec spec = absolute_expiry(target);
    if (::timerfd_settime(timer.get(), TFD_TIMER_ABSTIME, &spec, nullptr) != 0) {
      throw_errno("RealTimeExecutor: timerfd_settime");
    }
    armed = target;
  }

  void drain(std::uint64_t key, bool hung_up) {
    auto found = watches.find(key);
    if (found == watches.end())
      return;
    // Keep the watch (and its handler) alive even if the handler unwatches.
    const std::shared_ptr<Watch> w = found->second;
    // What a handler that threw left of the last batch goes first; a fresh
    // batch is one receive_many(). Frames of the batch after a handler
    // unwatched the bus are dropped, as they would be by closing it.
    if (w->next == w->count) {
      w->next = 0;
      w->count = w->bus->receive_many(w->batch);
    }
    const std::size_t taken = w->count - w->next;
    try {
      while (w->next < w->count && w->bus != nullptr)
        w->handler(w->batch[w->next++]);
    } catch (...) {
      if (w->bus != nullptr && w->next < w->count)
        post_drain(key);  // the rest of the batch, on the next turn
      throw;
    }
    if (w->bus == nullptr)
      return;
    check_link(*w);
    if (w->bus == nullptr)
      return;  // the link handler unwatched it
    if (w->fd < 0) {
      // fd-less bus: its ready handler fires again only once it has been drained.
      if (taken == kFramesPerWakeup)
        post_drain(key);
    } else if (taken == 0 && hung_up && w->polled) {
      // The peer went away and nothing is left to read: stop polling rather
      // than spin on EPOLLHUP. The bus reports the disconnect through send().
      ::epoll_ctl(epoll.get(), EPOLL_CTL_DEL, w->fd, nullptr);
      w->polled = false;
    }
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

  // One turn of the loop (the callbacks run between two epoll_wait()s) sends
  // on each watched bus in one batch (Bus::hold): what an engine emits at
  // once leaves in one system call, written before the loop waits again.
  void hold_sends() noexcept {
    for (Bus* bus : held)
      bus->hold();
  }
  void flush_sends() {
    for (Bus* bus : held)
      bus->flush();
  }

  void post_drain(std::uint64_t key) {
    push_posted([this, key] { drain(key, false); });
  }

  void loop(std::optional<TimePoint> deadline) {
    if (running)
      throw std::logic_error("RealTimeExecutor::run: already running (run() is not reentrant)");
    running = true;
    struct Reset {
      Impl& impl;
      ~Reset() {
        impl.flush_sends();  // also when a callback threw
        impl.running = false;
      }
    } reset{*this};

    std::array<epoll_event, 16> events{};
    for (;;) {
      hold_sends();
      if (stop_requested.exchange(false, std::memory_order_acq_rel))
        return;
      run_posted();
      run_due_timers(now_steady());
      if (stop_requested.load(std::memory_order_acquire))
        continue;  // consumed at the top
      if (deadline && now_steady() >= *deadline)
        return;
      arm(deadline);

      flush_sends();
      const int n = ::epoll_wait(epoll.get(), events.data(), static_cast<int>(events.size()), -1);
      hold_sends();
      if (n < 0) {
        if (errno == EINTR)
          continue;
        throw_errno("RealTimeExecutor: epoll_wait");
      }
      for (int i = 0; i < n; ++i) {
        const auto key = events[static_cast<std::size_t>(i)].data.u64;
        const auto what = events[static_cast<std::size_t>(i)].events;
        if (key == kWakeKey) {
          consume_wake();  // before run_posted() swaps the queue: no post is missed
        } else if (key == kTimerKey) {
          consume(timer.get());
          armed.reset();  // a one-shot timer that fired is disarmed
        } else {
          drain(key, (what & (EPOLLHUP | EPOLLERR)) != 0);
        }
      }
    }
  }

  static TimePoint now_steady() {
    const auto since = std::chrono::steady_clock::now().time_since_epoch();
    return TimePoint(std::chrono::duration_cast<Duration>(since));
  }
};

RealTimeExecutor::RealTimeExecutor() : impl_(std::make_unique<Impl>()) {}

RealTimeExecutor::~RealTimeExecutor() = default;

TimePoint RealTimeExecutor::now() const {
  return Impl::now_steady();
}

TimerId RealTimeExecutor::schedule_at(TimePoint when, Callback cb) {
  const TimerId id = impl_->next_id++;
  impl_->timers.emplace(std::pair{when, id}, std::move(cb));
  impl_->due_of.emplace(id, when);
  // The timerfd is re-armed by the loop before it waits again; a timer added
  // from another callback is therefore never missed.
  return id;
}

bool RealTimeExecutor::cancel(TimerId id) {
  auto it = impl_->due_of.find(id);
  if (it == impl_->due_of.end())
    return false;
  impl_->timers.erase(std::pair{it->second, id});
  impl_->due_of.erase(it);
  return true;
}

void RealTimeExecutor::post(Callback cb) {
  impl_->push_posted(std::move(cb));
}

void RealTimeExecutor::watch(Bus& bus, FrameHandler handler, LinkHandler on_link) {
  if (impl_->watch_key_of.contains(&bus)) {
    throw std::invalid_argument("RealTimeExecutor::watch: bus '" + bus.interface_name() +
                                "' is already watched; unwatch() it first");
  }
  auto w = std::make_shared<Impl::Watch>();
  w->bus = &bus;
  w->fd = bus.fd();
  impl_->held.push_back(&bus);
  if (impl_->running)
    bus.hold();  // watched from a callback: joins this turn's batch
  w->handler = std::move(handler);
  w->on_link = std::move(on_link);
  w->link = bus.link_state();
  const std::uint64_t key = impl_->next_watch_key++;
  if (w->fd >= 0) {
    impl_->add_to_epoll(w->fd, key);
    w->polled = true;
  }
  impl_->watches.emplace(key, w);
  impl_->watch_key_of.emplace(&bus, key);
  if (w->fd < 0) {
    Impl* impl = impl_.get();
    bus.set_ready_handler([impl, key] { impl->post_drain(key); });
  }
}

void RealTimeExecutor::unwatch(Bus& bus) {
  auto k = impl_->watch_key_of.find(&bus);
  if (k == impl_->watch_key_of.end())
    return;
  auto w = impl_->watches.find(k->second);
  if (w != impl_->watches.end()) {
    if (w->second->polled)
      ::epoll_ctl(impl_->epoll.get(), EPOLL_CTL_DEL, w->second->fd, nullptr);
    if (w->second->fd < 0)
      bus.set_ready_handler({});
    bus.flush();  // what this turn queued goes out now: the bus may be gone next
    std::erase(impl_->held, &bus);
    w->second->bus = nullptr;  // a drain in progress sees this and stops
    impl_->watches.erase(w);
  }
  impl_->watch_key_of.erase(k);
}

void RealTimeExecutor::run() {
  impl_->loop(std::nullopt);
}

void RealTimeExecutor::run_for(Duration d) {
  impl_->loop(now() + d);
}

void RealTimeExecutor::stop() noexcept {
  const int saved_errno = errno;  // stop() may run in a signal handler
  impl_->stop_requested.store(true, std::memory_order_release);
  impl_->signal_wake();
  errno = saved_errno;
}

}  // namespace canopen
