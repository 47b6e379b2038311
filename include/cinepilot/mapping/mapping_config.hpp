#pragma once
/// @file
/// Configuration of the mapping sub-system and its YAML loader (the `mapping:` section of
/// config/cinepilot.yaml; keys and defaults in docs/mapping.md).

#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "cinepilot/core/config_fields.hpp"
#include "cinepilot/mapping/distance_map.hpp"
#include "cinepilot/mapping/occupancy_grid.hpp"

namespace YAML {
class Node;
}

namespace cinepilot::mapping {

struct MappingConfig {
  GridSpec grid;                      ///< default 250 x 250 x 100 at 1 m, origin (-125,-125,-10)
  OccupancyGrid::Config occupancy;    ///< l_free, l_occ, thresholds
  double truncation_m = 5.0;          ///< [m] distance map truncation
  /// Per-scan work budget of the distance update (`DistanceMap::update(grid, changes,
  /// centre, budget)`); YAML `distance_budget: {max_voxels, backlog_share}`.
  UpdateBudget distance_budget;
  /// LiDAR mount on the body (T_B_L): translation [m] and rotation from roll, pitch, yaw
  /// (R = Rz(yaw) Ry(pitch) Rx(roll); YAML gives degrees). Default: 0.15 m under the body.
  Eigen::Vector3d lidar_xyz_m = Eigen::Vector3d(0, 0, -0.15);
  Eigen::Vector3d lidar_rpy_rad = Eigen::Vector3d::Zero();

  /// T_B_L from `lidar_xyz_m` and `lidar_rpy_rad`.
  Eigen::Isometry3d T_B_L() const;

  /// Whether the mapping stage commits the grid's, the distance map's and the snapshot
  /// buffers' full-volume arrays at start-up (`mapping.prefault`, docs/mapping.md). They are
  /// otherwise committed page by page on first write, i.e. page faults in the mapping thread
  /// and resident memory that grows with the observed space for the whole flight.
  enum class Prefault {
    kAuto,  ///< on when those arrays total at most `prefault_limit_mib`
    kOn,    ///< always (fails loudly at start-up if the memory cannot be committed)
    kOff,   ///< never: resident memory follows the observed space
  };
  Prefault prefault = Prefault::kAuto;
  /// [MiB] `auto` prefaults when the full-volume arrays total at most this. Default 512: the
  /// default 250 x 250 x 100 grid at 1 m needs 136.5 MiB (grid 6.5 MiB + the live distance map
  /// and 4 snapshot buffers of 26 MiB), the same volume at 0.5 m 1017.4 MiB, which stays lazy
  /// so that its RAM follows the observed space.
  double prefault_limit_mib = 512;

  /// Grid and distance map storage per voxel, worst case (every brick touched): the 8-bit
  /// occupancy value plus the distance map's 4 bytes (docs/mapping.md).
  static constexpr std::size_t kBytesPerVoxel = 5;
  /// Largest grid accepted (x * y * z voxels): 2 GB of worst-case storage, checked before any
  /// allocation. The default grid has 6.25 M.
  static constexpr std::size_t kMaxVoxels = 400'000'000;

  /// Empty string when valid, else a message naming the first bad field: the ranges of
  /// `mappingConfigFields()` ("mapping.truncation_m = -1: must be a finite number in (0, 100]"),
  /// then the rules between fields (thresholds, truncation at most 127 voxels, the voxel
  /// count at most kMaxVoxels).
  std::string validate() const;
};

/// Every key of the `mapping:` section with unit, range and meaning (docs/config.md); the
/// one source of the loader's and validate()'s ranges.
const config::Fields<MappingConfig>& mappingConfigFields();

/// Reads a MappingConfig from the value of the `mapping:` key. Missing keys keep their
/// defaults. Keys: grid {origin: [x,y,z], resolution, size: [nx,ny,nz]}, l_free, l_occ,
/// free_threshold, occupied_threshold, truncation_m, lidar_mount {xyz: [..], rpy_deg: [..]}.
/// A null node gives the defaults.
/// @throws std::invalid_argument naming the key for an unknown key, a value of the wrong type
///         or range, or a config that fails `validate()`.
MappingConfig mappingConfigFromYaml(const YAML::Node& mapping_node);

/// Parses YAML text and reads its top-level `mapping:` section (defaults if absent).
/// @throws std::invalid_argument for malformed YAML or bad values (see above).
MappingConfig mappingConfigFromYamlString(const std::string& yaml_text);

/// Loads the `mapping:` section of a YAML file.
/// @throws std::invalid_argument if the file cannot be read, is malformed or has bad values.
MappingConfig loadMappingConfig(const std::string& path);

}  // namespace cinepilot::mapping
