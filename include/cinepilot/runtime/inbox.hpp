#pragma once
/// @file
/// `Inbox<T>`: a stage's input queue. A lock-free SPSC ring plus two counters: `posted` wakes
/// the consumer (C++20 atomic wait, a futex on Linux) and `done` lets the lock-step executor
/// wait until the stage has finished everything posted so far (`waitIdle`), which is what makes
/// lock-step runs independent of thread scheduling.
///
/// Example (one producer thread, one consumer thread):
/// @code
///   Inbox<Msg, OverflowPolicy::kOverwriteOldest> inbox(2);
///   std::thread consumer([&] { consume(inbox, stop, /*latest_only=*/true, &skipped, handle); });
///   inbox.post(Msg{...});  inbox.waitIdle();      // lock-step: wait for the stage
///   stop = true; wakeForStop(inbox); consumer.join();
/// @endcode

#include <atomic>
#include <cstdint>

#include "cinepilot/runtime/spsc_ring.hpp"

namespace cinepilot::runtime {

template <class T, OverflowPolicy kPolicy>
class Inbox {
 public:
  explicit Inbox(std::size_t capacity) : ring_(capacity) {}
  Inbox(const Inbox&) = delete;
  Inbox& operator=(const Inbox&) = delete;

  /// Producer. kReject: a full inbox drops `msg` (counted). kOverwriteOldest: a full inbox
  /// drops its oldest message (counted, and marked done: it will never be processed).
  /// @return false when `msg` itself was dropped.
  bool post(T&& msg) {
    bool ok = true;
    if constexpr (kPolicy == OverflowPolicy::kOverwriteOldest) {
      const std::uint64_t before = ring_.droppedCount();
      ring_.pushOverwrite(std::move(msg));
      const std::uint64_t lost = ring_.droppedCount() - before;
      if (lost > 0) {
        dropped_.fetch_add(lost);
        markDone(lost);
      }
    } else {
      ok = ring_.tryPush(std::move(msg));
      if (!ok) dropped_.fetch_add(1);
    }
    if (ok) {
      posted_.fetch_add(1, std::memory_order_release);
      posted_.notify_one();
    }
    return ok;
  }

  /// Blocks until everything posted so far is done (lock-step barrier).
  void waitIdle() const {
    for (;;) {
      const std::uint64_t p = posted_.load(std::memory_order_acquire);
      const std::uint64_t d = done_.load(std::memory_order_acquire);
      if (d >= p) return;
      done_.wait(d, std::memory_order_acquire);
    }
  }

  /// Wakes a consumer blocked in `consume` so it can see its stop flag. Balanced so that
  /// `waitIdle` still terminates.
  void wakeForStop() {
    posted_.fetch_add(1);
    posted_.notify_all();
    markDone(1);
  }

  std::uint64_t dropped() const { return dropped_.load(); }
  /// Messages posted and not yet done (0 when idle).
  std::uint64_t pending() const {
    const std::uint64_t d = done_.load(std::memory_order_acquire);
    const std::uint64_t p = posted_.load(std::memory_order_acquire);
    return p > d ? p - d : 0;
  }

  /// Consumer side (used by `consume`).
  SpscRing<T, kPolicy>& ring() { return ring_; }
  std::uint64_t postedCount() const { return posted_.load(std::memory_order_acquire); }
  void waitPosted(std::uint64_t seen) const { posted_.wait(seen, std::memory_order_acquire); }
  void markDone(std::uint64_t n) {
    done_.fetch_add(n, std::memory_order_release);
    done_.notify_all();
  }

 private:
  SpscRing<T, kPolicy> ring_;
  std::atomic<std::uint64_t> posted_{0};
  std::atomic<std::uint64_t> done_{0};
  std::atomic<std::uint64_t> dropped_{0};
};

/// Consumer loop: pops the latest message (`latest_only`, counting the skipped ones) or every
/// message in order, calls `fn(msg)`, marks it done; sleeps while empty; returns once `stop`
/// is set and the inbox is empty. `fn` must not throw (the executor wraps it).
template <class T, OverflowPolicy kPolicy, class Fn>
void consume(Inbox<T, kPolicy>& inbox, const std::atomic<bool>& stop, bool latest_only,
             std::atomic<std::uint64_t>* skipped, Fn&& fn) {
  for (;;) {
    const std::uint64_t seen = inbox.postedCount();
    bool worked = false;
    if (latest_only) {
      std::size_t skip = 0;
      if (auto msg = inbox.ring().popLatest(&skip)) {
        if (skipped != nullptr && skip > 0) skipped->fetch_add(skip);
        fn(*msg);
        msg.reset();  // release what the message holds (maps) before the producer sees idle
        inbox.markDone(skip + 1);
        worked = true;
      }
    } else {
      T msg;
      if (inbox.ring().tryPop(&msg)) {
        fn(msg);
        msg = T{};  // release what the message holds before the producer sees idle
        inbox.markDone(1);
        worked = true;
      }
    }
    if (worked) continue;
    if (stop.load(std::memory_order_acquire)) return;
    inbox.waitPosted(seen);
  }
}

}  // namespace cinepilot::runtime
