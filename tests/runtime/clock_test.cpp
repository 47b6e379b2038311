#include "cinepilot/runtime/clock.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <thread>

#include <gtest/gtest.h>

namespace cinepilot::runtime {
namespace {

TEST(SimClock, StartsAtGivenTimeAndAdvancesExactly) {
  SimClock clock(2.5);
  EXPECT_DOUBLE_EQ(clock.now(), 2.5);
  EXPECT_FALSE(clock.isRealTime());
  SimClock c;
  for (int i = 0; i < 10000; ++i) c.advance(0.01);
  // Integer nanoseconds: no floating-point drift after 10k steps.
  EXPECT_EQ(c.nowNanoseconds(), 100'000'000'000LL);
  EXPECT_EQ(c.now(), 100.0);
}

TEST(SimClock, NeverGoesBackAndIgnoresBadSteps) {
  SimClock clock(1.0);
  clock.advance(-0.5);
  clock.advance(std::numeric_limits<double>::quiet_NaN());
  clock.advance(std::numeric_limits<double>::infinity());
  EXPECT_EQ(clock.now(), 1.0);
  clock.advanceTo(0.5);
  EXPECT_EQ(clock.now(), 1.0);
  clock.advanceTo(3.0);
  EXPECT_EQ(clock.now(), 3.0);
  clock.advanceTo(std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(clock.now(), 3.0);
}

TEST(SimClock, SleepUntilReturnsAtOnceWhenReached) {
  SimClock clock(5.0);
  EXPECT_TRUE(clock.sleepUntil(4.0));
  EXPECT_TRUE(clock.sleepUntil(5.0));
  EXPECT_TRUE(clock.sleepUntil(std::numeric_limits<double>::quiet_NaN()));
}

TEST(SimClock, SleepUntilWakesWhenAnotherThreadAdvances) {
  SimClock clock;
  std::atomic<bool> woke{false};
  std::atomic<double> woke_at{-1};
  std::thread sleeper([&] {
    const bool reached = clock.sleepUntil(1.0);
    woke_at.store(clock.now());
    woke.store(reached);
  });
  // Advance in steps; the sleeper must not return before time 1.0.
  for (int i = 0; i < 20; ++i) {
    clock.advance(0.1);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  sleeper.join();
  EXPECT_TRUE(woke.load());
  EXPECT_GE(woke_at.load(), 1.0 - 1e-12);
}

TEST(SimClock, InterruptWakesSleepers) {
  SimClock clock;
  std::atomic<int> result{-1};
  std::thread sleeper([&] { result.store(clock.sleepUntil(1e6) ? 1 : 0); });
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  clock.interrupt();
  sleeper.join();
  EXPECT_EQ(result.load(), 0);
  EXPECT_TRUE(clock.interrupted());
  EXPECT_FALSE(clock.sleepUntil(1e6));  // future sleeps return at once
}

TEST(WallClock, MonotonicAndSleeps) {
  WallClock clock;
  EXPECT_TRUE(clock.isRealTime());
  const double t0 = clock.now();
  EXPECT_GE(t0, 0.0);
  EXPECT_TRUE(clock.sleepUntil(t0 + 0.02));
  const double t1 = clock.now();
  EXPECT_GE(t1, t0 + 0.02);  // slept at least until the target (no upper bound asserted)
  EXPECT_TRUE(clock.sleepUntil(t1 - 1.0));  // past: immediate
}

TEST(WallClock, InterruptWakesSleeper) {
  WallClock clock;
  std::atomic<int> result{-1};
  std::thread sleeper(
      [&] { result.store(clock.sleepUntil(std::numeric_limits<double>::infinity()) ? 1 : 0); });
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  clock.interrupt();
  sleeper.join();
  EXPECT_EQ(result.load(), 0);
}

}  // namespace
}  // namespace cinepilot::runtime
