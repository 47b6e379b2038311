// Hit priority within a scan: a thin obstacle's voxel must survive the rays of the same scan
// that pass through the rest of that voxel.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <tuple>
#include <vector>

#include "cinepilot/mapping/occupancy_grid.hpp"
#include "cinepilot/msg/lidar_scan.hpp"

namespace cinepilot::mapping {
namespace {

GridSpec smallSpec() {
  GridSpec spec;
  spec.origin = Eigen::Vector3d::Zero();
  spec.resolution = 1.0;
  spec.size = Eigen::Vector3i(16, 16, 16);
  return spec;
}

// One ray hits voxel (8, 5, 5); four more rays of the same scan pass through that voxel (they
// graze the obstacle's side) and hit a wall at x = 12.
LidarScan grazingScan() {
  LidarScan scan;
  scan.points_L.emplace_back(7.7f, 0.0f, 0.0f);  // sensor at (0.5, 5.5, 5.5): ends at x = 8.2
  scan.is_hit.push_back(1);
  for (float dy : {0.1f, 0.2f, 0.3f, 0.35f}) {
    scan.points_L.emplace_back(12.0f, dy, 0.0f);
    scan.is_hit.push_back(1);
  }
  return scan;
}

Eigen::Isometry3d sensorPose() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0.5, 5.5, 5.5);
  return T;
}

TEST(HitPriority, ThinObstacleSurvivesItsOwnScan) {
  OccupancyGrid grid(smallSpec());
  ASSERT_TRUE(grid.config().hit_priority_in_scan);
  VoxelChanges changes;
  grid.integrateScan(grazingScan(), sensorPose(), changes);
  EXPECT_EQ(grid.state({8, 5, 5}), VoxelState::Occupied);
  EXPECT_EQ(grid.value({8, 5, 5}), 127 + 60);
  // The voxels in front of it are still cleared by every ray.
  EXPECT_EQ(grid.state({4, 5, 5}), VoxelState::Free);
  EXPECT_EQ(grid.state({12, 5, 5}), VoxelState::Occupied);
}

TEST(HitPriority, WithoutItTheGrazingRaysEraseTheObstacle) {
  OccupancyGrid::Config config;
  config.hit_priority_in_scan = false;
  OccupancyGrid grid(smallSpec(), config);
  VoxelChanges changes;
  grid.integrateScan(grazingScan(), sensorPose(), changes);
  // 127 + 60 - 4 * 20 = 107: the free threshold. Plain Algorithm 1 per ray, in scan order.
  EXPECT_EQ(grid.value({8, 5, 5}), 107);
  EXPECT_EQ(grid.state({8, 5, 5}), VoxelState::Free);
}

TEST(HitPriority, LaterScansStillClearAMovedObstacle) {
  OccupancyGrid grid(smallSpec());
  VoxelChanges changes;
  grid.integrateScan(grazingScan(), sensorPose(), changes);
  ASSERT_EQ(grid.state({8, 5, 5}), VoxelState::Occupied);
  // The obstacle left: the next scans only pass through its voxel.
  LidarScan through;
  through.points_L.emplace_back(12.0f, 0.0f, 0.0f);
  through.is_hit.push_back(1);
  for (int k = 0; k < 4; ++k) grid.integrateScan(through, sensorPose(), changes);
  EXPECT_EQ(grid.state({8, 5, 5}), VoxelState::Free);
}

// A ray that leaves the grid ends its walk in the boundary voxel it exits through; when that
// voxel holds a hit of the same scan, the hit still takes precedence.
TEST(HitPriority, TheExitVoxelOfARayLeavingTheGridIsProtectedToo) {
  LidarScan scan;
  scan.points_L.emplace_back(15.0f, 0.0f, 0.0f);  // hit at x = 15.5: the last voxel (15, 5, 5)
  scan.is_hit.push_back(1);
  scan.points_L.emplace_back(20.0f, 0.2f, 0.0f);  // leaves the grid through (15, 5, 5)
  scan.is_hit.push_back(0);
  for (const bool neighbour_lists : {false, true}) {
    OccupancyGrid g(smallSpec());
    VoxelChanges changes;
    changes.report_unknown_neighbours = neighbour_lists;
    g.integrateScan(scan, sensorPose(), changes);
    EXPECT_EQ(g.value({15, 5, 5}), 127 + 60) << "neighbour lists " << neighbour_lists;
    EXPECT_EQ(g.state({14, 5, 5}), VoxelState::Free);
  }
}

// The grid has two implementations of hit priority (a stand-in value with deferred hits when
// it need not read neighbours, a per-step mark test when it must): both must give the same
// grid and the same change sets on scans where many rays share hit voxels, end inside hit
// voxels of other rays, and leave the grid.
TEST(HitPriority, BothImplementationsGiveTheSameGridAndChanges) {
  GridSpec spec = smallSpec();
  spec.size = Eigen::Vector3i(24, 24, 12);
  std::uint32_t seed = 12345;
  const auto uniform = [&seed](float lo, float hi) {
    seed = seed * 1664525u + 1013904223u;
    return lo + (hi - lo) * float(seed >> 8) / float(1u << 24);
  };
  OccupancyGrid a(spec), b(spec);
  const auto sorted = [](std::vector<Eigen::Vector3i> v) {
    std::sort(v.begin(), v.end(), [](const Eigen::Vector3i& p, const Eigen::Vector3i& q) {
      return std::tie(p.x(), p.y(), p.z()) < std::tie(q.x(), q.y(), q.z());
    });
    return v;
  };
  for (int scan_no = 0; scan_no < 12; ++scan_no) {
    LidarScan scan;
    for (int r = 0; r < 400; ++r) {
      // Rays towards a few "trunks" (many hits per voxel) and some long rays out of the grid.
      const float range = r % 7 == 0 ? 40.0f : uniform(3.0f, 14.0f);
      const float az = r % 3 == 0 ? uniform(-0.2f, 0.2f) : uniform(-3.1f, 3.1f);
      const float el = uniform(-0.5f, 0.5f);
      scan.points_L.emplace_back(range * std::cos(el) * std::cos(az),
                                 range * std::cos(el) * std::sin(az), range * std::sin(el));
      scan.is_hit.push_back(r % 7 == 0 ? 0 : 1);
    }
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(12.3 + 0.4 * scan_no, 12.1, 6.2);
    VoxelChanges ca, cb;
    ca.report_unknown_neighbours = false;  // stand-in path
    cb.report_unknown_neighbours = true;   // per-step test path
    a.integrateScan(scan, T, ca);
    b.integrateScan(scan, T, cb);
    ASSERT_EQ(a.values(), b.values()) << "scan " << scan_no;
    EXPECT_EQ(sorted(ca.became_free), sorted(cb.became_free));
    EXPECT_EQ(sorted(ca.stopped_border), sorted(cb.stopped_border));
    EXPECT_EQ(sorted(ca.left_free), sorted(cb.left_free));
    EXPECT_EQ(ca.voxels_traversed, cb.voxels_traversed);
  }
}

}  // namespace
}  // namespace cinepilot::mapping
