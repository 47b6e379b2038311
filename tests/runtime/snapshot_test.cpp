#include "cinepilot/runtime/snapshot.hpp"

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace cinepilot::runtime {
namespace {

// A value whose consistency a reader can check: every element equals `id`, size = id % 50 + 1.
struct Blob {
  std::uint64_t id = 0;
  std::vector<std::uint64_t> data;
};

Blob makeBlob(std::uint64_t id) { return Blob{id, std::vector<std::uint64_t>(id % 50 + 1, id)}; }

bool consistent(const Blob& b) {
  if (b.data.size() != b.id % 50 + 1) return false;
  for (const auto x : b.data) {
    if (x != b.id) return false;
  }
  return true;
}

TEST(Snapshot, EmptyBeforeFirstPublish) {
  Snapshot<int> s;
  EXPECT_EQ(s.version(), 0u);
  EXPECT_EQ(s.load(), nullptr);
  const auto r = s.read();
  EXPECT_EQ(r.value, nullptr);
  EXPECT_EQ(r.version, 0u);
}

TEST(Snapshot, PublishIncrementsVersionAndKeepsOldValuesAlive) {
  Snapshot<Blob> s;
  EXPECT_EQ(s.publish(makeBlob(3)), 1u);
  const std::shared_ptr<const Blob> held = s.load();
  EXPECT_EQ(s.publish(makeBlob(4)), 2u);
  // The reader's copy is immutable and still alive after the swap.
  ASSERT_NE(held, nullptr);
  EXPECT_EQ(held->id, 3u);
  EXPECT_TRUE(consistent(*held));
  const auto r = s.read();
  EXPECT_EQ(r.version, 2u);
  EXPECT_EQ(r.value->id, 4u);
  // Publishing null means "no data" and still counts as a version.
  EXPECT_EQ(s.publish(std::shared_ptr<const Blob>()), 3u);
  EXPECT_EQ(s.load(), nullptr);
  EXPECT_EQ(s.version(), 3u);
}

// One writer, three readers: readers always see a complete value, the value id and the
// version only increase, and the final read sees the last publish.
TEST(Snapshot, ConcurrentReadersOneWriter) {
  Snapshot<Blob> s;
  constexpr std::uint64_t kPublishes = 20'000;
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> inconsistent{0}, went_back{0}, reads{0};
  std::atomic<int> started{0};
  auto reader = [&] {
    std::uint64_t last_version = 0, last_id = 0;
    bool first = true;
    while (first || !done.load(std::memory_order_acquire)) {
      const auto r = s.read();
      reads.fetch_add(1, std::memory_order_relaxed);
      if (first) started.fetch_add(1);
      first = false;
      if (!r.value) continue;
      if (!consistent(*r.value)) inconsistent.fetch_add(1);
      if (r.version < last_version || r.value->id < last_id) went_back.fetch_add(1);
      // Value and version are published together: value id i is always version i.
      if (r.version != r.value->id) inconsistent.fetch_add(1);
      last_version = r.version;
      last_id = r.value->id;
    }
  };
  std::vector<std::thread> readers;
  for (int i = 0; i < 3; ++i) readers.emplace_back(reader);
  // On a loaded machine the readers may start late; make sure they overlap the writer.
  while (started.load() < 3) std::this_thread::yield();
  for (std::uint64_t i = 1; i <= kPublishes; ++i) {
    s.publish(makeBlob(i));
    if (i % 1000 == 0) std::this_thread::yield();
  }
  done.store(true, std::memory_order_release);
  for (auto& t : readers) t.join();
  EXPECT_EQ(inconsistent.load(), 0u);
  EXPECT_EQ(went_back.load(), 0u);
  EXPECT_GT(reads.load(), 0u);
  EXPECT_EQ(s.version(), kPublishes);
  EXPECT_EQ(s.load()->id, kPublishes);
}

// Two writers: no publish is lost (versions are assigned by CAS, so the final version counts
// every publish) and versions seen by a reader never decrease.
TEST(Snapshot, TwoWritersVersionsCountEveryPublish) {
  Snapshot<std::uint64_t> s;
  constexpr std::uint64_t kEach = 10'000;
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> went_back{0};
  std::thread reader([&] {
    std::uint64_t last = 0;
    while (!done.load(std::memory_order_acquire)) {
      const std::uint64_t v = s.version();
      if (v < last) went_back.fetch_add(1);
      last = v;
    }
  });
  auto writer = [&](std::uint64_t base) {
    for (std::uint64_t i = 0; i < kEach; ++i) s.publish(base + i);
  };
  std::thread w1(writer, 0), w2(writer, 1'000'000);
  w1.join();
  w2.join();
  done.store(true, std::memory_order_release);
  reader.join();
  EXPECT_EQ(s.version(), 2 * kEach);
  EXPECT_EQ(went_back.load(), 0u);
}

}  // namespace
}  // namespace cinepilot::runtime
