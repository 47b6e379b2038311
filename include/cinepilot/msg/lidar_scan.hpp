#pragma once
/// @file
/// One LiDAR revolution, in the sensor frame L.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace cinepilot {

struct LidarScan {
  double timestamp = 0;         ///< [s] when the scan was published
  double timestamp_sample = 0;  ///< [s] when the revolution was measured
  /// Ray end points in L [m]. A miss is reported as the point at max range along its beam.
  std::vector<Eigen::Vector3f> points_L;
  /// 1 where the beam returned (a hit), 0 for a miss; same length as points_L.
  std::vector<std::uint8_t> is_hit;
};

}  // namespace cinepilot
