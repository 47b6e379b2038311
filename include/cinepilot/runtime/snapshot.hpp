#pragma once
/// @file
/// Publishing large shared state (the distance map, the latest actor forecast, the latest
/// trajectory) as immutable snapshots: a writer builds a new `T`, publishes it, and readers
/// take a `std::shared_ptr<const T>` that stays valid and unchanged for as long as they hold
/// it (DESIGN.md section 5).
///
/// Example:
/// @code
///   cinepilot::runtime::Snapshot<Trajectory> latest_trajectory;
///   // planner thread
///   latest_trajectory.publish(std::move(trajectory));
///   // flight-control thread
///   const auto [trajectory, version] = latest_trajectory.read();
///   if (trajectory && version != last_version) { ... }
/// @endcode
///
/// Implementation and blocking (GCC 12 / libstdc++ 12, checked in
/// /usr/include/c++/12/bits/shared_ptr_atomic.h): this uses C++20
/// `std::atomic<std::shared_ptr<...>>`. libstdc++ implements it with a spin lock in the low
/// bit of the control-block pointer (`is_lock_free()` is false). A reader holds that bit only
/// for the reference-count increment of a load, a writer for one pointer exchange, so neither
/// side ever sleeps or waits for the other's work (building or destroying a `T` happens
/// outside the lock); the worst case is a few tens of nanoseconds of spinning when a load and
/// a store hit the same instant. (The older free functions `std::atomic_load(shared_ptr*)` use
/// a global pool of mutexes instead, which is why they are not used here.)
///
/// Where the old value dies: the previous `T` is destroyed by whichever thread drops the last
/// reference: the writer if nobody reads it, otherwise the last reader. Destroying a large map
/// therefore may happen on a reader's thread; keep destructors cheap or hand old values back.

#include <atomic>
#include <cstdint>
#include <memory>
#include <utility>

namespace cinepilot::runtime {

/// A value together with the version it was published as.
template <class T>
struct Versioned {
  std::shared_ptr<const T> value;  ///< null if nothing (or null) was published
  std::uint64_t version = 0;       ///< 0 before the first publish; +1 per publish
};

/// Holder of the latest immutable `T`.
///
/// Thread safety: every method may be called from any number of threads at once. Versions are
/// strictly increasing in publication order even with several writers (publish uses a
/// compare-and-swap on the current entry). Readers see each published value complete, never a
/// partially written one.
///
/// Cost: one small heap allocation per publish (the entry holding the pointer and version)
/// plus the `T` itself when published by value; loads do not allocate.
/// Not copyable or movable (threads hold references to it).
template <class T>
class Snapshot {
 public:
  Snapshot() = default;
  Snapshot(const Snapshot&) = delete;
  Snapshot& operator=(const Snapshot&) = delete;
  Snapshot(Snapshot&&) = delete;
  Snapshot& operator=(Snapshot&&) = delete;

  /// Publishes `value` (may be null, meaning "no data", e.g. a planner that lost its plan).
  /// @return the version assigned to it.
  std::uint64_t publish(std::shared_ptr<const T> value) {
    std::shared_ptr<const Entry> current = entry_.load(std::memory_order_acquire);
    auto next = std::make_shared<Entry>();
    next->value = std::move(value);
    do {
      next->version = (current ? current->version : 0) + 1;
    } while (!entry_.compare_exchange_weak(current, std::shared_ptr<const Entry>(next),
                                           std::memory_order_acq_rel,
                                           std::memory_order_acquire));
    return next->version;
  }

  /// Publishes a copy (or the moved-in value) of `value`.
  std::uint64_t publish(T value) {
    return publish(std::shared_ptr<const T>(std::make_shared<const T>(std::move(value))));
  }

  /// The latest value and its version. Never blocks on a writer's work (see the file note).
  Versioned<T> read() const {
    const std::shared_ptr<const Entry> entry = entry_.load(std::memory_order_acquire);
    if (!entry) {
      return {};
    }
    return Versioned<T>{entry->value, entry->version};
  }

  /// The latest value only; null before the first publish.
  std::shared_ptr<const T> load() const { return read().value; }

  /// The latest version (0 before the first publish). Cheaper than `read()` only in that it
  /// copies no value pointer; use it to poll for changes.
  std::uint64_t version() const {
    const std::shared_ptr<const Entry> entry = entry_.load(std::memory_order_acquire);
    return entry ? entry->version : 0;
  }

 private:
  struct Entry {
    std::shared_ptr<const T> value;
    std::uint64_t version = 0;
  };
  std::atomic<std::shared_ptr<const Entry>> entry_;
};

}  // namespace cinepilot::runtime
