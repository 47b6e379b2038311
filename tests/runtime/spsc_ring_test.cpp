#include "cinepilot/runtime/spsc_ring.hpp"

#include <atomic>
#include <cstdint>
#include <memory>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace cinepilot::runtime {
namespace {

constexpr std::uint64_t kStressItems = 1'000'000;

TEST(SpscRing, RejectsZeroCapacity) {
  EXPECT_THROW(SpscRing<int>(0), std::invalid_argument);
}

template <class Ring>
void checkFullEmpty(Ring& ring, std::size_t capacity) {
  EXPECT_TRUE(ring.empty());
  EXPECT_FALSE(ring.full());
  EXPECT_EQ(ring.size(), 0u);
  EXPECT_FALSE(ring.tryPop().has_value());
  for (std::size_t i = 0; i < capacity; ++i) {
    EXPECT_TRUE(ring.tryPush(static_cast<int>(i))) << i;
    EXPECT_EQ(ring.size(), i + 1);
  }
  EXPECT_TRUE(ring.full());
  EXPECT_FALSE(ring.tryPush(-1));  // full: rejected, contents unchanged
  EXPECT_EQ(ring.size(), capacity);
  for (std::size_t i = 0; i < capacity; ++i) {
    const auto v = ring.tryPop();
    ASSERT_TRUE(v.has_value());
    EXPECT_EQ(*v, static_cast<int>(i));
  }
  EXPECT_TRUE(ring.empty());
  int out = 42;
  EXPECT_FALSE(ring.tryPop(&out));
  EXPECT_EQ(out, 42);  // untouched on failure
}

TEST(SpscRing, FullAndEmptyPowerOfTwoAndNot) {
  for (const std::size_t capacity : {1u, 3u, 4u, 7u, 8u}) {
    SpscRing<int> ring(capacity);
    EXPECT_EQ(ring.capacity(), capacity);
    // Twice, so the indices wrap around the storage.
    checkFullEmpty(ring, capacity);
    checkFullEmpty(ring, capacity);
  }
}

TEST(SpscRing, OverwritePolicyAlsoRejectsOnTryPush) {
  SpscRing<int, OverflowPolicy::kOverwriteOldest> ring(5);
  checkFullEmpty(ring, 5);
  checkFullEmpty(ring, 5);
}

TEST(SpscRing, MoveOnlyElements) {
  SpscRing<std::unique_ptr<int>> ring(2);
  EXPECT_TRUE(ring.tryPush(std::make_unique<int>(7)));
  auto v = ring.tryPop();
  ASSERT_TRUE(v.has_value());
  ASSERT_NE(*v, nullptr);
  EXPECT_EQ(**v, 7);
}

TEST(SpscRing, WrapAroundKeepsOrderWithInterleavedOps) {
  SpscRing<int> ring(3);
  std::mt19937 rng(1234);
  int next_in = 0, next_out = 0;
  for (int step = 0; step < 10000; ++step) {
    if (rng() % 2 == 0) {
      if (ring.tryPush(next_in)) ++next_in;
    } else if (auto v = ring.tryPop()) {
      ASSERT_EQ(*v, next_out);
      ++next_out;
    }
    ASSERT_LE(next_in - next_out, 3);
    ASSERT_EQ(ring.size(), static_cast<std::size_t>(next_in - next_out));
  }
}

TEST(SpscRing, OverwriteDropsOldestSingleThread) {
  SpscRing<int, OverflowPolicy::kOverwriteOldest> ring(3);
  EXPECT_EQ(ring.pushOverwrite(1), PushResult::kPushed);
  EXPECT_EQ(ring.pushOverwrite(2), PushResult::kPushed);
  EXPECT_EQ(ring.pushOverwrite(3), PushResult::kPushed);
  EXPECT_EQ(ring.pushOverwrite(4), PushResult::kOverwrote);  // drops 1
  EXPECT_EQ(ring.pushOverwrite(5), PushResult::kOverwrote);  // drops 2
  EXPECT_EQ(ring.droppedCount(), 2u);
  EXPECT_EQ(ring.size(), 3u);
  EXPECT_EQ(*ring.tryPop(), 3);
  EXPECT_EQ(ring.pushOverwrite(6), PushResult::kPushed);  // a slot was freed
  EXPECT_EQ(ring.pushOverwrite(7), PushResult::kOverwrote);  // drops 4
  EXPECT_EQ(*ring.tryPop(), 5);
  EXPECT_EQ(*ring.tryPop(), 6);
  EXPECT_EQ(*ring.tryPop(), 7);
  EXPECT_FALSE(ring.tryPop().has_value());
}

TEST(SpscRing, PopLatestSkipsOlder) {
  SpscRing<int, OverflowPolicy::kOverwriteOldest> ring(4);
  std::size_t skipped = 99;
  EXPECT_FALSE(ring.popLatest(&skipped).has_value());
  EXPECT_EQ(skipped, 0u);
  for (int i = 0; i < 10; ++i) ring.pushOverwrite(i);
  const auto latest = ring.popLatest(&skipped);
  ASSERT_TRUE(latest.has_value());
  EXPECT_EQ(*latest, 9);
  EXPECT_EQ(skipped, 3u);  // 6, 7, 8 were stored and skipped; 0..5 were overwritten
  EXPECT_TRUE(ring.empty());
}

// Two threads, 1e6 items through a small ring: every item arrives exactly once, in order.
TEST(SpscRing, TwoThreadStressNoLossInOrder) {
  for (const std::size_t capacity : {std::size_t{64}, std::size_t{7}}) {
    SpscRing<std::uint64_t> ring(capacity);
    std::thread producer([&] {
      for (std::uint64_t i = 0; i < kStressItems; ++i) {
        while (!ring.tryPush(i)) std::this_thread::yield();
      }
    });
    std::uint64_t expected = 0;
    std::uint64_t mismatches = 0;
    while (expected < kStressItems) {
      std::uint64_t v = 0;
      if (ring.tryPop(&v)) {
        if (v != expected) ++mismatches;
        expected = v + 1;
      } else {
        std::this_thread::yield();
      }
    }
    producer.join();
    EXPECT_EQ(mismatches, 0u) << "capacity " << capacity;
    EXPECT_EQ(expected, kStressItems);
    EXPECT_TRUE(ring.empty());
    EXPECT_EQ(ring.pushedCount(), kStressItems);
  }
}

// With heap-owning elements a torn read or a double move would show up as a wrong payload
// (or as a crash under the sanitizers).
TEST(SpscRing, TwoThreadStressVectorsPayloadIntact) {
  SpscRing<std::vector<std::uint64_t>> ring(16);
  constexpr std::uint64_t kItems = 200'000;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kItems; ++i) {
      std::vector<std::uint64_t> v(1 + i % 5, i);
      while (!ring.tryPush(std::move(v))) std::this_thread::yield();
    }
  });
  std::uint64_t expected = 0, bad = 0;
  std::vector<std::uint64_t> v;
  while (expected < kItems) {
    if (!ring.tryPop(&v)) {
      std::this_thread::yield();
      continue;
    }
    if (v.size() != 1 + expected % 5) ++bad;
    for (const auto x : v) bad += (x != expected);
    ++expected;
  }
  producer.join();
  EXPECT_EQ(bad, 0u);
}

// Overwrite policy under contention: the consumer sees a strictly increasing subsequence,
// nothing is duplicated, and pushed = received + dropped + left in the ring.
TEST(SpscRing, TwoThreadStressOverwriteIncreasingAndAccounted) {
  SpscRing<std::uint64_t, OverflowPolicy::kOverwriteOldest> ring(8);
  std::uint64_t pushed = 0, dropped_new = 0, overwrote = 0;
  std::atomic<bool> producer_done{false};
  std::thread producer([&] {
    for (std::uint64_t i = 1; i <= kStressItems; ++i) {
      switch (ring.pushOverwrite(i)) {
        case PushResult::kPushed: ++pushed; break;
        case PushResult::kOverwrote: ++pushed; ++overwrote; break;
        case PushResult::kDroppedNew: ++dropped_new; break;
      }
    }
    producer_done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0, received = 0, not_increasing = 0;
  std::mt19937 rng(99);
  auto drain = [&] {
    std::uint64_t v = 0;
    while (ring.tryPop(&v)) {
      if (v <= last) ++not_increasing;
      last = v;
      ++received;
      if (rng() % 64 == 0) std::this_thread::yield();  // let the ring fill up sometimes
    }
  };
  while (!producer_done.load(std::memory_order_acquire)) {
    drain();
    std::this_thread::yield();
  }
  producer.join();
  drain();
  EXPECT_EQ(not_increasing, 0u);
  EXPECT_EQ(pushed + dropped_new, kStressItems);
  EXPECT_EQ(ring.pushedCount(), pushed);
  EXPECT_EQ(ring.droppedCount(), overwrote + dropped_new);
  // Every pushed element is received or was overwritten.
  EXPECT_EQ(received + overwrote, pushed);
  EXPECT_GT(received, 0u);
}

// Overwrite policy with heap-owning elements: a slot written by the producer while the
// consumer moves it out would show up as a wrong payload (or a sanitizer report).
TEST(SpscRing, TwoThreadStressOverwriteVectorsPayloadIntact) {
  SpscRing<std::vector<std::uint64_t>, OverflowPolicy::kOverwriteOldest> ring(4);
  constexpr std::uint64_t kItems = 200'000;
  std::atomic<bool> producer_done{false};
  std::thread producer([&] {
    for (std::uint64_t i = 1; i <= kItems; ++i) {
      ring.pushOverwrite(std::vector<std::uint64_t>(1 + i % 7, i));
    }
    producer_done.store(true, std::memory_order_release);
  });
  std::uint64_t bad = 0, last = 0, received = 0;
  std::vector<std::uint64_t> v;
  auto drain = [&] {
    while (ring.tryPop(&v)) {
      ++received;
      if (v.empty()) {
        ++bad;
        continue;
      }
      const std::uint64_t id = v.front();
      if (id <= last || v.size() != 1 + id % 7) ++bad;
      for (const auto x : v) bad += (x != id);
      last = id;
    }
  };
  while (!producer_done.load(std::memory_order_acquire)) drain();
  producer.join();
  drain();
  EXPECT_EQ(bad, 0u);
  EXPECT_GT(received, 0u);
}

}  // namespace
}  // namespace cinepilot::runtime
