// The iteration loop of TrajectoryPlanner::plan() allocates nothing: the number of heap
// allocations of a plan does not depend on how many iterations it runs.
//
// This test binary interposes glibc's malloc/calloc/realloc with counting wrappers
// (test-only), which sees operator new, Eigen's and CHOLMOD's allocations alike.

#include <atomic>
#include <cstdlib>

#include <gtest/gtest.h>

#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void* malloc(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, size);
}
}

namespace cinepilot::planning {
namespace {

TEST(TrajectoryPlannerAllocations, IndependentOfIterationCount) {
  PrimitiveField::Config fc;
  fc.truncation_m = 5;
  PrimitiveField field(fc);
  field.add(Cylinder{Eigen::Vector2d(0.1, 4), 0.3, 0, 12});
  field.add(Sphere{Eigen::Vector3d(3, 6, 3), 1.0});
  field.finalize();
  ActorForecast forecast;
  for (int i = 0; i <= 100; ++i) forecast.poses.emplace_back(0.2 * i * 0.1, 0, 1, 0);
  const ShotSpec shot = ShotSpec::preset("left");
  const Eigen::Vector3d start = shot.idealViewpoint(Eigen::Vector3d(0, 0, 1), 0.0);

  auto count = [&](int max_iterations, int* iterations) {
    PlannerConfig config;
    config.max_iterations = max_iterations;
    config.relative_tolerance = 1e-12;
    TrajectoryPlanner planner(config);
    planner.plan(start, forecast, shot, field);  // first call: CHOLMOD workspace
    const long before = g_allocations.load();
    const PlanResult r = planner.plan(start, forecast, shot, field);
    const long after = g_allocations.load();
    EXPECT_NE(r.status, PlanStatus::InvalidInput) << r.message;
    *iterations = r.iterations;
    return after - before;
  };
  int few = 0, many = 0;
  const long a_few = count(2, &few);
  const long a_many = count(40, &many);
  ASSERT_LT(few, many);  // the second plan really iterates more
  EXPECT_EQ(a_few, a_many) << few << " vs " << many << " iterations";
}

}  // namespace
}  // namespace cinepilot::planning
