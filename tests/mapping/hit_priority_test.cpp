// Hit priority within a scan: a thin obstacle's voxel must survive the rays of the same scan
// that pass through the rest of that voxel.
#include <gtest/gtest.h>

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

}  // namespace
}  // namespace cinepilot::mapping
