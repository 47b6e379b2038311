#include "cinepilot/mapping/mapping_config.hpp"

#include <cmath>

namespace cinepilot::mapping {

Eigen::Isometry3d MappingConfig::T_B_L() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(lidar_rpy_rad.z(), Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(lidar_rpy_rad.y(), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(lidar_rpy_rad.x(), Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = lidar_xyz_m;
  return T;
}

std::string MappingConfig::validate() const {
  if (const auto e = mappingConfigFields().check(*this, "mapping")) return *e;
  // GridSpec and OccupancyGrid::Config keep their own checks (they are built in code too).
  if (std::string e = grid.validate(); !e.empty()) return "mapping." + e;
  if (std::string e = occupancy.validate(); !e.empty()) return "mapping." + e;
  if (truncation_m / grid.resolution > 127) {
    return "mapping.truncation_m = " + std::to_string(truncation_m) +
           ": must be at most 127 voxels (grid.resolution * 127 = " +
           std::to_string(127 * grid.resolution) + " m)";
  }
  // Before any allocation: the grid's worst-case storage.
  const double voxels = double(grid.size.x()) * double(grid.size.y()) * double(grid.size.z());
  if (voxels > double(kMaxVoxels)) {
    return "mapping.grid.size = [" + std::to_string(grid.size.x()) + ", " +
           std::to_string(grid.size.y()) + ", " + std::to_string(grid.size.z()) +
           "]: must hold at most " + std::to_string(kMaxVoxels) + " voxels (" +
           std::to_string(std::llround(voxels)) + " voxels x " + std::to_string(kBytesPerVoxel) +
           " bytes would need " + std::to_string(std::llround(voxels * kBytesPerVoxel / 1e6)) +
           " MB)";
  }
  return {};
}

}  // namespace cinepilot::mapping
