#pragma once
/// @file
/// The LiDAR occupancy grid of docs/design.md section 2 and the paper's Algorithm 1: a dense
/// `uint8_t` voxel grid (0 = free ... 255 = occupied, 127 = unknown) updated by exact 3-D ray
/// traversal (Amanatides & Woo 1987), reporting which voxels changed state so that the
/// distance map can be updated incrementally.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "cinepilot/mapping/lazy_array.hpp"
#include "cinepilot/msg/lidar_scan.hpp"

namespace cinepilot::mapping {

/// A regular axis-aligned voxel grid in the world frame W. `origin` is the world position of
/// the grid's min corner; voxel (i, j, k) covers `origin + [i, i+1) x [j, j+1) x [k, k+1) *
/// resolution` and has centre `origin + (i+0.5, j+0.5, k+0.5) * resolution`. Linear indices
/// run x fastest: `index = i + size.x * (j + size.y * k)`.
struct GridSpec {
  Eigen::Vector3d origin = Eigen::Vector3d(-125, -125, -10);  ///< [m] min corner in W
  double resolution = 1.0;                                    ///< [m] voxel edge
  Eigen::Vector3i size = Eigen::Vector3i(250, 250, 100);      ///< voxels per axis

  /// Total voxel count (0 if any size is non-positive).
  std::size_t numVoxels() const;
  /// Empty string when usable, otherwise a message naming the bad field: resolution must be
  /// finite and > 0, origin finite, every size in [1, 2047] (x, y) / [1, 1023] (z).
  std::string validate() const;

  /// True when 0 <= voxel < size on every axis.
  bool contains(const Eigen::Vector3i& voxel) const {
    return voxel.x() >= 0 && voxel.y() >= 0 && voxel.z() >= 0 && voxel.x() < size.x() &&
           voxel.y() < size.y() && voxel.z() < size.z();
  }
  /// Linear index of an in-grid voxel. @pre contains(voxel).
  std::size_t indexUnchecked(const Eigen::Vector3i& voxel) const {
    return static_cast<std::size_t>(voxel.x()) +
           static_cast<std::size_t>(size.x()) *
               (static_cast<std::size_t>(voxel.y()) +
                static_cast<std::size_t>(size.y()) * static_cast<std::size_t>(voxel.z()));
  }
  /// Linear index, or empty outside the grid.
  std::optional<std::size_t> index(const Eigen::Vector3i& voxel) const {
    if (!contains(voxel)) return std::nullopt;
    return indexUnchecked(voxel);
  }
  /// Voxel of a linear index. @pre index < numVoxels().
  Eigen::Vector3i voxelOfIndex(std::size_t index) const {
    const auto nx = static_cast<std::size_t>(size.x());
    const auto ny = static_cast<std::size_t>(size.y());
    return {static_cast<int>(index % nx), static_cast<int>((index / nx) % ny),
            static_cast<int>(index / (nx * ny))};
  }
  /// Voxel containing `p_W` by flooring, without range check (may lie outside the grid;
  /// meaningless for non-finite input).
  Eigen::Vector3i voxelAtUnchecked(const Eigen::Vector3d& p_W) const {
    const Eigen::Vector3d u = (p_W - origin) / resolution;
    return {static_cast<int>(std::floor(u.x())), static_cast<int>(std::floor(u.y())),
            static_cast<int>(std::floor(u.z()))};
  }
  /// Voxel containing `p_W`, or empty when `p_W` is outside the grid or not finite. A point on
  /// the max face of the grid is outside (voxels are half-open).
  std::optional<Eigen::Vector3i> voxelAt(const Eigen::Vector3d& p_W) const;
  /// World position of a voxel centre (any voxel, in the grid or not).
  Eigen::Vector3d centre(const Eigen::Vector3i& voxel) const {
    return origin + (voxel.cast<double>() + Eigen::Vector3d::Constant(0.5)) * resolution;
  }
  /// World position of a voxel centre if the voxel is in the grid, else empty.
  std::optional<Eigen::Vector3d> centreChecked(const Eigen::Vector3i& voxel) const {
    if (!contains(voxel)) return std::nullopt;
    return centre(voxel);
  }
  /// [m] max corner of the grid in W.
  Eigen::Vector3d maxCorner() const { return origin + size.cast<double>() * resolution; }
};

/// [m] Worst-case error of a map distance caused by the discretisation: distances are measured
/// between voxel centres, and a point lies at most half a voxel diagonal (sqrt(3)/2 *
/// resolution) from its voxel's centre. The planner's obstacle inflation and the safety gate
/// add it to their clearance. A non-finite or non-positive resolution gives +infinity (no
/// clearance can be certified).
inline double discretisationErrorBound_m(double resolution_m) {
  if (!std::isfinite(resolution_m) || resolution_m <= 0) {
    return std::numeric_limits<double>::infinity();
  }
  return 0.5 * std::sqrt(3.0) * resolution_m;
}

/// Occupancy state of a voxel, from its value by two thresholds (OccupancyGrid::Config).
enum class VoxelState : uint8_t { Unknown, Free, Occupied };

/// What `integrateRay` / `integrateScan` report: the paper's Algorithm 1 lists plus what the
/// distance map needs to stay exact when obstacles move. Calls append; call `clear()` between
/// scans. Lists may hold duplicates (a voxel touched by several rays). Definitions, for one
/// `integrateRay` call, where "state" is `OccupancyGrid::state` and each voxel's state before
/// and after is read at the moment Algorithm 1 updates it:
///  - `became_free`: voxels whose state changed to Free (from Unknown or Occupied): the
///    paper's V_free.
///  - `became_border`: the paper's V_occ: voxels whose state changed to Occupied (from Free or
///    Unknown), and every in-grid face neighbour that is Unknown at the moment one of its
///    neighbours is appended to `became_free`. (Such a neighbour may already have been a
///    border voxel, or be freed later on the same ray: this is a superset of the voxels that
///    started being border.)
///  - `stopped_border`: voxels whose state changed from Occupied to Free or Unknown (an
///    obstacle moved away or was seen through). Occupied -> Free voxels are also in
///    `became_free`.
///  - `left_free`: voxels whose state changed from Free to Occupied or Unknown (an obstacle
///    appeared in known free space). Their Unknown face neighbours may stop being border.
/// Every voxel whose border status (docs/design.md section 2) changed is in one of the lists or is
/// a face neighbour of a voxel in `left_free`; `DistanceMap::update` relies on exactly that.
struct VoxelChanges {
  std::vector<Eigen::Vector3i> became_free;
  std::vector<Eigen::Vector3i> became_border;
  std::vector<Eigen::Vector3i> stopped_border;
  std::vector<Eigen::Vector3i> left_free;

  /// When false, `became_border` omits the Unknown face neighbours of `became_free` voxels
  /// (only voxels that became Occupied are listed) and consumers derive them:
  /// `DistanceMap::update` then files the six face neighbours of every `became_free` voxel
  /// itself. This cuts the first scan's lists about 4x (docs/mapping.md: 1.28 M entries,
  /// most of them neighbours). Default true: the lists as defined above. Kept by `clear()`.
  bool report_unknown_neighbours = true;

  std::size_t rays_integrated = 0;   ///< rays that reached `integrateRay`'s traversal
  std::size_t rays_nonfinite = 0;    ///< rays skipped: NaN/inf sensor or point
  std::size_t rays_zero_length = 0;  ///< rays skipped: sensor == point
  std::size_t rays_outside = 0;      ///< rays that never touch the grid
  std::size_t voxels_traversed = 0;  ///< voxel visits (traversed + hit endpoints)

  /// Empties the lists and zeroes the counters (keeps capacity).
  void clear();
  /// Pre-allocates and pre-faults room for `voxels` entries in `became_free` and
  /// `became_border` (an eighth of it in the other two), so that the first scan, which
  /// changes about one voxel per traversed voxel, does not pay for growing the lists. Call
  /// once at start-up; 12 bytes per entry.
  void reserve(std::size_t voxels);
  /// True when no voxel changed state.
  bool empty() const {
    return became_free.empty() && became_border.empty() && stopped_border.empty() &&
           left_free.empty();
  }
};

/// Occupancy grid over a GridSpec, one byte per voxel in 8x8x8 bricks (6.5 MiB of address space
/// at the default 250 x 250 x 100). Memory is committed lazily per page (8 bricks along x) on
/// the first write, so resident memory follows the observed space (`memoryBytes()`). Not
/// thread-safe: one writer; readers must not run concurrently with `integrate*`. Copyable
/// (copies the written pages) and movable.
class OccupancyGrid {
 public:
  /// Update values and state thresholds (docs/design.md section 2; defaults in docs/mapping.md).
  struct Config {
    /// Subtracted from every voxel a ray traverses before its endpoint (saturating at 0).
    /// Default 20: one pass turns an unknown voxel (127) free; a freshly occupied voxel
    /// (187) is cleared by 4 passes, a saturated one (255) by 8.
    std::uint8_t l_free = 20;
    /// Added to the endpoint voxel of a hit (saturating at 255). Default 60: one hit turns an
    /// unknown voxel occupied; a saturated-free voxel (0) needs 3 hits.
    std::uint8_t l_occ = 60;
    /// A voxel is Free when value <= free_threshold.
    std::uint8_t free_threshold = 107;
    /// A voxel is Occupied when value >= occupied_threshold; between the two it is Unknown.
    std::uint8_t occupied_threshold = 147;
    /// Initial value of every voxel (Unknown with the default thresholds).
    std::uint8_t initial_value = 127;
    /// In `integrateScan`, a voxel that holds the endpoint of a hit of the same scan is not
    /// lowered by that scan's other rays (hits take precedence over free space within a scan,
    /// as in OctoMap's insertPointCloud). Without it, a thin obstacle that fills a small part of
    /// its voxel (a 0.2 m trunk in a 1 m voxel) is erased by the rays that graze the voxel
    /// beside it: measured in the forest scenarios, where the map then read 2 m of clearance
    /// 0.35 m from a trunk. Moved obstacles are still cleared by later scans that do not hit
    /// them. `integrateRay` alone is always the plain Algorithm 1.
    bool hit_priority_in_scan = true;

    /// Empty when usable, else a message naming the bad field: l_free > 0, l_occ > 0,
    /// free_threshold < initial_value < occupied_threshold.
    std::string validate() const;
  };

  /// Grid with default Config. @throws std::invalid_argument if `spec.validate()` fails.
  explicit OccupancyGrid(const GridSpec& spec);
  /// @throws std::invalid_argument naming the field if `spec` or `config` is invalid.
  OccupancyGrid(const GridSpec& spec, const Config& config);

  /// Algorithm 1 for one ray from `sensor` to `point` (both in W [m]). Traverses every voxel
  /// the segment passes through (Amanatides-Woo, in order), subtracting `l_free` from each
  /// voxel before the endpoint voxel; if `is_hit`, adds `l_occ` to the endpoint voxel. A miss
  /// leaves the endpoint voxel unchanged. The segment is clipped to the grid: a ray starting
  /// outside starts at its entry voxel; a ray ending outside frees every in-grid voxel up to
  /// its exit and updates no endpoint. Non-finite input is skipped (counted in
  /// `changes.rays_nonfinite`), a zero-length ray is a no-op (`rays_zero_length`).
  /// State changes are appended to `changes` (see VoxelChanges).
  void integrateRay(const Eigen::Vector3d& sensor, const Eigen::Vector3d& point, bool is_hit,
                    VoxelChanges& changes);

  /// Registers a scan (`p_W = T_W_L * p_L`, the sensor at `T_W_L.translation()`) and
  /// integrates every ray. Points whose `is_hit` entry is missing (shorter vector) count as
  /// hits. A non-finite pose skips the whole scan (all rays counted as non-finite). With
  /// `Config::hit_priority_in_scan` (default), this scan's hit voxels are not lowered by its
  /// own rays; otherwise the result equals calling `integrateRay` per ray.
  void integrateScan(const LidarScan& scan, const Eigen::Isometry3d& T_W_L, VoxelChanges& changes);

  /// The same for a scan already registered in W (motion-compensated points): ray n runs
  /// from `origins_W[n]` (or `origins_W[0]` when `origins_W` has one element: one sensor
  /// origin per scan) to `points_W[n]`; `is_hit` as in `integrateScan` (missing entries count
  /// as hits). Hit priority applies as in `integrateScan`. An empty `origins_W`, or a size
  /// other than 1 or `points_W.size()`, integrates nothing and counts every ray in
  /// `rays_nonfinite`; non-finite origins or points skip their ray (counted).
  void integrateScanWorld(const std::vector<Eigen::Vector3f>& points_W,
                          const std::vector<std::uint8_t>& is_hit,
                          const std::vector<Eigen::Vector3d>& origins_W, VoxelChanges& changes);
  /// One sensor origin for the whole scan.
  void integrateScanWorld(const std::vector<Eigen::Vector3f>& points_W,
                          const std::vector<std::uint8_t>& is_hit, const Eigen::Vector3d& origin_W,
                          VoxelChanges& changes) {
    integrateScanWorld(points_W, is_hit, std::vector<Eigen::Vector3d>{origin_W}, changes);
  }

  /// T_W_L = T_W_B * T_B_L: the LiDAR pose from the vehicle pose and the mount.
  static Eigen::Isometry3d lidarPose(const Eigen::Isometry3d& T_W_B,
                                     const Eigen::Isometry3d& T_B_L) {
    return T_W_B * T_B_L;
  }

  /// State of a voxel; Unknown outside the grid.
  VoxelState state(const Eigen::Vector3i& voxel) const;
  /// Raw value 0..255; `initial_value` outside the grid.
  std::uint8_t value(const Eigen::Vector3i& voxel) const;
  /// docs/design.md border voxel: Occupied, or Unknown with at least one Free face neighbour (in
  /// the grid). False outside the grid.
  bool isBorder(const Eigen::Vector3i& voxel) const;

  /// Convenience queries by GridSpec linear index (`spec().indexUnchecked(voxel)`); they
  /// convert to the voxel first. @pre index < spec().numVoxels().
  VoxelState stateAtIndex(std::size_t index) const { return state(spec_.voxelOfIndex(index)); }
  bool isBorderAtIndex(std::size_t index) const { return isBorder(spec_.voxelOfIndex(index)); }
  bool isFreeAtIndex(std::size_t index) const {
    return get(storageIndex(spec_.voxelOfIndex(index))) <= config_.free_threshold;
  }

  /// Unchecked fast paths. @pre spec().contains(voxel).
  bool isFreeUnchecked(const Eigen::Vector3i& voxel) const {
    return get(storageIndex(voxel)) <= config_.free_threshold;
  }
  bool isBorderUnchecked(const Eigen::Vector3i& voxel) const {
    const std::size_t index = storageIndex(voxel);
    const std::uint8_t v = get(index);
    if (v >= config_.occupied_threshold) return true;
    if (v <= config_.free_threshold) return false;
    const std::uint8_t f = config_.free_threshold;
    const int i = voxel.x(), j = voxel.y(), k = voxel.z();
    const std::size_t yz = y_off_[std::size_t(j)] + z_off_[std::size_t(k)];
    const std::size_t xz = x_off_[std::size_t(i)] + z_off_[std::size_t(k)];
    const std::size_t xy = x_off_[std::size_t(i)] + y_off_[std::size_t(j)];
    return (i > 0 && get(yz + x_off_[std::size_t(i - 1)]) <= f) ||
           (i + 1 < spec_.size.x() && get(yz + x_off_[std::size_t(i + 1)]) <= f) ||
           (j > 0 && get(xz + y_off_[std::size_t(j - 1)]) <= f) ||
           (j + 1 < spec_.size.y() && get(xz + y_off_[std::size_t(j + 1)]) <= f) ||
           (k > 0 && get(xy + z_off_[std::size_t(k - 1)]) <= f) ||
           (k + 1 < spec_.size.z() && get(xy + z_off_[std::size_t(k + 1)]) <= f);
  }
  /// Where a voxel's value lives in `values()`: voxels are stored in 8 x 8 x 8 bricks (one
  /// 64-byte cache line per brick layer), so rays and neighbourhoods touch few cache lines.
  std::size_t storageIndex(const Eigen::Vector3i& voxel) const {
    return std::size_t(x_off_[std::size_t(voxel.x())]) + y_off_[std::size_t(voxel.y())] +
           z_off_[std::size_t(voxel.z())];
  }
  VoxelState stateOfValue(std::uint8_t v) const {
    if (v <= config_.free_threshold) return VoxelState::Free;
    if (v >= config_.occupied_threshold) return VoxelState::Occupied;
    return VoxelState::Unknown;
  }

  /// Sets a voxel's raw value directly (tests, map loading). Appends the resulting state
  /// change to `changes` like a ray update would (neighbours included). No-op outside.
  void setValue(const Eigen::Vector3i& voxel, std::uint8_t value, VoxelChanges& changes);

  /// World <-> voxel conversions (see GridSpec).
  std::optional<Eigen::Vector3i> voxelAt(const Eigen::Vector3d& p_W) const {
    return spec_.voxelAt(p_W);
  }
  std::optional<Eigen::Vector3d> centre(const Eigen::Vector3i& voxel) const {
    return spec_.centreChecked(voxel);
  }

  const GridSpec& spec() const { return spec_; }
  const Config& config() const { return config_; }
  /// Raw voxel values in storage order (see `storageIndex`; includes brick padding, which
  /// stays at `initial_value`). A decoded copy: for tests and map export, not per scan.
  std::vector<std::uint8_t> values() const;
  /// Raw value at a storage index. @pre index < storageSize().
  std::uint8_t valueAtStorage(std::size_t index) const { return get(index); }
  std::size_t storageSize() const { return values_.size(); }
  /// Bytes of the voxel array and the hit-priority scratch resident in RAM (pages written
  /// so far), plus the layout tables.
  std::size_t memoryBytes() const;
  /// Commits the whole voxel array now (`LazyZeroBytes::commit`), so that no ray takes a page
  /// fault later (`mapping.prefault`, docs/mapping.md). Changes no value; `memoryBytes()`
  /// then reports the full array. @return the bytes committed (0 if the kernel refused).
  std::size_t prefault() { return values_.commit(); }
  /// Address space of the voxel array (brick padding included): what `prefault()` commits.
  std::size_t voxelStorageBytes() const { return values_.capacityBytes(); }

 private:
  // Stored bytes are value ^ initial_value, so never-written (zero) memory reads as the
  // initial value and need not be committed.
  std::uint8_t get(std::size_t index) const {
    return std::uint8_t(values_[index] ^ config_.initial_value);
  }
  void put(std::size_t index, std::uint8_t v) {
    values_[index] = std::uint8_t(v ^ config_.initial_value);
  }
  template <class PointAt>
  void integratePoints(std::size_t n, const PointAt& point_at,
                       const std::vector<std::uint8_t>& is_hit, VoxelChanges& changes);
  void updateVoxel(std::size_t index, int i, int j, int k, bool hit, VoxelChanges& changes);
  void appendUnknownNeighbours(std::size_t index, int i, int j, int k, VoxelChanges& changes);

  GridSpec spec_;
  Config config_;
  LazyZeroArray<std::uint8_t> values_;  ///< value ^ initial_value, brick order
  // Hit priority within a scan: one bit (by storage index) per voxel holding a hit of the
  // current scan, non-null only inside integrateScan; the list clears the marks afterwards.
  std::vector<std::uint64_t> scan_hit_mark_;
  std::vector<std::size_t> scan_hit_list_;
  const std::uint64_t* protected_ = nullptr;
  // Fast path of hit priority (used when the grid does not read neighbours for the change
  // lists): each protected voxel holds a stand-in Occupied value while the scan's rays run,
  // so the free-space inner loop needs no protection test (protected voxels take the rare
  // non-free branch, which tests the mark); the saved values are restored and the hits
  // applied, in ray order, after the last ray. Same final grid as testing every step.
  bool defer_hits_ = false;
  std::vector<std::uint8_t> scan_hit_saved_;  ///< stored bytes, parallel to scan_hit_list_
  struct DeferredHit {
    std::size_t index;
    int i, j, k;
  };
  std::vector<DeferredHit> deferred_hits_;
  std::vector<std::uint32_t> x_off_, y_off_, z_off_;  ///< brick layout tables
};

}  // namespace cinepilot::mapping
