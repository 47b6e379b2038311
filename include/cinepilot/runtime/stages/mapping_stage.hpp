#pragma once
/// @file
/// The mapping stage: a LiDAR revolution (sensor frame) + the vehicle pose history in, a map
/// snapshot out. Registers the scan into W with the body pose at each point's own time
/// (motion compensation, `mapping::registerScan`), integrates it into the occupancy grid
/// (Algorithm 1), updates the signed distance map, and publishes an immutable copy every
/// `publish_period_s`. Scans outside the pose history are counted and dropped, never
/// registered with a guessed pose. Single-threaded; the executor calls `step` from the LiDAR
/// thread.

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Geometry>

#include "cinepilot/core/pose_buffer.hpp"
#include "cinepilot/mapping/distance_map.hpp"
#include "cinepilot/mapping/mapping_config.hpp"
#include "cinepilot/mapping/occupancy_grid.hpp"
#include "cinepilot/mapping/scan_registration.hpp"
#include "cinepilot/msg/lidar_scan.hpp"
#include "cinepilot/msg/stage_messages.hpp"
#include "cinepilot/runtime/records.hpp"

namespace cinepilot::runtime {

class MappingStage {
 public:
  enum class DistanceUpdate {
    /// Every change applied on every scan (unbounded: the first scan alone is ~1.3 M changes).
    kExact,
    /// The deterministic work budget (`mapping.distance_budget`, voxels processed, not
    /// milliseconds), nearest-first around the vehicle: the same bounded update in lock-step
    /// and real time. Space not yet updated reads as unknown (never free).
    kBudgeted,
  };
  struct Config {
    double publish_period_s = 0.2;  ///< [s] between published snapshots
    bool publish = true;            ///< false when the planner flies on a fixed map
    DistanceUpdate distance_update = DistanceUpdate::kBudgeted;
    mapping::RegistrationConfig registration;  ///< motion-compensation time bins
    /// Snapshot buffers made (and prefaulted) at start-up when `mapping.prefault` is on; the
    /// pool is then fixed at this size. It holds the newest snapshot plus those that queued
    /// and running planner and control ticks still read: 3 sufficed at load 2-11, a fourth
    /// was needed at load 25 (docs/testing.md, Soak). When every buffer is still held, the
    /// publish is skipped and retried on the next scan (Counters::publish_skipped), rather
    /// than committing another copy in flight. Without prefault the pool grows on demand.
    std::size_t prefault_snapshot_buffers = 4;
  };
  struct Output {
    ScanRecord record;
    std::shared_ptr<const MapSnapshot> snapshot;  ///< set when a snapshot was published
  };
  struct Counters {
    std::uint64_t scans = 0, registered = 0;
    std::uint64_t dropped_too_old = 0, dropped_too_new = 0, dropped_no_pose = 0;
    std::uint64_t dropped_malformed = 0, empty = 0;
    std::size_t max_backlog_voxels = 0;      ///< largest distance backlog after a scan
    std::uint64_t max_backlog_age_scans = 0; ///< oldest pending change, in scans
    std::size_t snapshot_buffers = 0;        ///< distance-map copies in the snapshot pool
    std::uint64_t publish_skipped = 0;       ///< publishes skipped: every buffer still held
    bool prefaulted = false;                 ///< `mapping.prefault` was applied at start-up
    std::size_t prefaulted_bytes = 0;        ///< bytes committed by it (start-up and later)
  };

  /// Prefaults the full-volume arrays when `mapping.prefault` says so (docs/mapping.md).
  /// @throws std::invalid_argument for an invalid mapping config, std::runtime_error when
  ///         `mapping.prefault: on` and the kernel refuses to commit the memory.
  MappingStage(const mapping::MappingConfig& mapping, const Config& config);

  Output step(const LidarScan& scan, const PoseBuffer& poses);

  const mapping::OccupancyGrid& grid() const { return grid_; }
  const mapping::DistanceMap& distanceMap() const { return distance_map_; }
  const Counters& counters() const { return counters_; }
  /// Occupied voxels now (a pass over the grid: call at the end or at low rate).
  std::size_t countOccupied() const;
  /// Centres of the occupied voxels [m, W] (a pass over the grid: low rate only).
  std::vector<Eigen::Vector3d> occupiedCentres() const;

 private:
  mapping::MappingConfig mapping_;
  Config config_;
  Eigen::Isometry3d T_B_L_;
  mapping::OccupancyGrid grid_;
  mapping::DistanceMap distance_map_;
  mapping::VoxelChanges changes_;
  mapping::RegisteredScan registered_;
  double last_publish_ = -1e300;
  // Published snapshots are recycled: a buffer is rewritten only when no reader holds it.
  std::vector<std::shared_ptr<mapping::DistanceMap>> pool_;
  Counters counters_;
  /// Makes a snapshot buffer (a copy of the live map), prefaulted when the stage prefaults.
  std::shared_ptr<mapping::DistanceMap> newSnapshotBuffer();
};

}  // namespace cinepilot::runtime
