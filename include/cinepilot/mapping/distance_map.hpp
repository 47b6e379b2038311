#pragma once
/// @file
/// Incremental truncated signed Euclidean distance map over an OccupancyGrid (docs/design.md
/// section 2): `d(v)` is the distance from voxel centre v to the nearest border voxel centre,
/// truncated at `truncation`, positive where the grid says Free and negative elsewhere.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "cinepilot/core/types.hpp"
#include "cinepilot/mapping/lazy_array.hpp"
#include "cinepilot/mapping/occupancy_grid.hpp"

namespace cinepilot::mapping {

/// Dense signed distance map, updated by raise/lower wavefronts from the voxels whose border
/// status changed (the dynamic brushfire of Lau et al. 2013, in 3-D with 26-connectivity and
/// a bucketed priority queue). A removed border voxel first clears (raises) every cell that
/// pointed at it; each cleared cell then pulls the best still-valid candidate from its 26
/// neighbours, and one lower wavefront (ordered by distance) settles everything. Each voxel stores its nearest border voxel, so values are true
/// distances to a real border voxel: never below the exact value, and at most a small fraction
/// of a voxel above it (tests check <= 0.5 voxel against brute force after every update).
///
/// Memory: 4 bytes per voxel (offset to the nearest border voxel 3, flags 1) in 8x8x8 bricks
/// of 2 KiB, committed lazily (a never-touched brick costs no RAM), plus the wavefront queues
/// and a 64-byte pending mask per brick.
///
/// Work budget (docs/mapping.md): `update(grid, changes, centre_W, budget)` files the changes
/// per brick and applies pending bricks nearest-first around `centre_W` until
/// `budget.max_voxels` units of work (rechecks + wavefront pops + raised cells) are spent; the
/// rest stays pending. Every voxel within the influence range of a pending brick is
/// *unsettled* and reads as unknown (`-truncation`, `isKnownFree` false) until its bricks are
/// applied. The result depends only on the inputs (no clocks): lock-step runs stay
/// deterministic.
///
/// Thread safety: `update` / `reset` write; every other method is const and safe to call from
/// several threads while no writer runs. The planner polls `version()` and takes a copy
/// (copy-assignment copies only the bricks written so far, see docs/mapping.md).
/// Deterministic per-scan work budget of `DistanceMap::update(grid, changes, centre, budget)`.
struct UpdateBudget {
  /// Work units per call: one per re-checked changed voxel, per wavefront queue pop and per
  /// raised (cleared) cell. The call stops starting new bricks once this is reached, so it may
  /// overshoot by one brick's work (bounded by the truncation). 0 applies nothing.
  std::size_t max_voxels = 150000;
  /// Share of `max_voxels` reserved for the oldest pending bricks (served after the
  /// nearest-first part), so that a far backlog is eventually served while changes keep
  /// arriving near the vehicle. Nearest-first gets the rest; whatever one part leaves unused
  /// the other may take. A pure priority ageing was tried first: with a large backlog (0.5 m)
  /// the old far bricks then starved the vehicle's own surroundings.
  double backlog_share = 0.25;
};

class DistanceMap : public SignedDistanceField {
 public:
  /// Map over `spec` with everything unknown (every voxel reads `-truncation`), matching a
  /// freshly constructed OccupancyGrid.
  /// @param truncation [m] > 0 and at most 127 voxels; distances beyond read +-truncation.
  /// @throws std::invalid_argument for an invalid spec or truncation.
  DistanceMap(const GridSpec& spec, double truncation);

  /// Copies copy only the bricks that were ever written (and clear the destination's others),
  /// so a snapshot costs time and memory proportional to the observed space.
  DistanceMap(const DistanceMap&);
  DistanceMap& operator=(const DistanceMap&);
  DistanceMap(DistanceMap&&) noexcept = default;
  DistanceMap& operator=(DistanceMap&&) noexcept = default;
  ~DistanceMap() override = default;

  /// Work done by the last update, for monitoring, benchmarks and the run report.
  struct UpdateStats {
    std::size_t borders_added = 0;    ///< voxels that became border
    std::size_t borders_removed = 0;  ///< voxels that stopped being border
    std::size_t sign_changes = 0;     ///< voxels whose Free flag flipped
    std::size_t cells_popped = 0;     ///< wavefront queue pops
    std::size_t cells_raised = 0;     ///< cells cleared because their border voxel went away
    std::size_t cells_lowered = 0;    ///< pops that spread a lower
    std::size_t cells_improved = 0;   ///< distance decreases written
    std::size_t rechecked = 0;        ///< changed voxels re-checked against the grid
    /// Work units spent (rechecked + cells_popped + cells_raised): what UpdateBudget bounds.
    std::size_t processed = 0;
    std::size_t backlog_voxels = 0;   ///< changed voxels still pending after the call
    std::size_t backlog_bricks = 0;   ///< 8x8x8 bricks holding them
    std::uint64_t backlog_oldest_age_updates = 0;  ///< updates the oldest pending brick waited
    /// [m] every voxel centre closer than this to the call's centre is settled (equals the
    /// exact map); infinity when nothing is pending.
    double exact_radius_m = std::numeric_limits<double>::infinity();
    std::size_t deferred = 0;         ///< = backlog_voxels (name kept for older callers)
  };

  /// Exact, unbounded: brings the map in line with `grid` after `changes` were applied to it
  /// (re-checks the border status and sign of every voxel named in `changes` and the face
  /// neighbours of `left_free` voxels, then runs the wavefronts), and drains everything left
  /// pending by earlier budgeted calls, so afterwards every voxel equals the definition.
  /// `changes` must cover every state change since the previous update.
  /// @throws std::invalid_argument if `grid.spec()` differs from this map's spec.
  const UpdateStats& update(const OccupancyGrid& grid, const VoxelChanges& changes);

  /// Deterministic budgeted update: files `changes` into per-brick pending masks, then applies
  /// pending bricks nearest-first around `centre_W` (ties by brick index) until
  /// `(1 - budget.backlog_share) * budget.max_voxels` work units are spent, then the oldest
  /// pending bricks until `budget.max_voxels` are spent. Voxels that pending bricks can still influence read as unknown. A non-finite
  /// centre applies everything (the exact update).
  /// @throws std::invalid_argument if `grid.spec()` differs from this map's spec.
  UpdateStats update(const OccupancyGrid& grid, const VoxelChanges& changes,
                     const Eigen::Vector3d& centre_W, const UpdateBudget& budget);

  /// Wall-clock budgeted update (kept for older callers; not deterministic): every brick
  /// that can influence a voxel within `exact_radius_m` of `focus_W` is applied, then the
  /// rest nearest-first until `budget_ms` has elapsed (at least a third of it is spent on
  /// the rest even after a long mandatory part).
  /// @throws std::invalid_argument if `grid.spec()` differs from this map's spec.
  void updateBudgeted(const OccupancyGrid& grid, const VoxelChanges& changes,
                      const Eigen::Vector3d& focus_W, double budget_ms,
                      double exact_radius_m = 30.0);

  /// Work left pending by budgeted updates.
  struct Pending {
    std::size_t voxels = 0;         ///< changed voxels not yet applied
    std::size_t bricks = 0;         ///< 8x8x8 bricks holding them
    std::uint64_t oldest_age = 0;   ///< updates since the oldest pending brick filled
    double nearest_m = 0;           ///< distance from the last centre to the nearest pending
                                    ///< brick (infinity when nothing is pending)
  };
  Pending pending() const;

  /// Recomputes everything from `grid` (for a map attached to a grid that already holds data,
  /// or after changes were lost). Cost: a full pass plus a full wavefront.
  /// @throws std::invalid_argument if `grid.spec()` differs from this map's spec.
  void reset(const OccupancyGrid& grid);

  /// Signed distance [m] at a voxel (docs/design.md section 2); `-truncation` outside the grid
  /// and at unsettled voxels (pending changes could still alter them: read as unknown).
  double distance(const Eigen::Vector3i& voxel) const;

  /// Trilinear interpolation of `d` over the 8 voxel centres around `p` (W, metres), and its
  /// analytic gradient. Corners outside the grid or unsettled count as `-truncation`. A point
  /// outside the grid, or not finite, reads `-truncation` with zero gradient.
  double interpolate(const Eigen::Vector3d& p, Eigen::Vector3d* gradient = nullptr) const;

  /// SignedDistanceField query: the same as `interpolate`.
  double distance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient = nullptr) const override;

  /// False while a pending change could still alter this voxel's distance or sign (the
  /// voxel then reads as unknown); true outside the grid.
  bool isSettled(const Eigen::Vector3i& voxel) const;
  /// The map's unknown test for the planner and safety gate: true when the voxel containing
  /// `p_W` is outside the grid, unsettled, or not Free.
  bool isUnknownOrOccupied(const Eigen::Vector3d& p_W) const;
  /// True when the voxel containing `p_W` is settled and Free.
  bool isKnownFree(const Eigen::Vector3d& p_W) const override { return !isUnknownOrOccupied(p_W); }

  /// Nearest border voxel of `voxel` if one lies within the truncation, else empty.
  std::optional<Eigen::Vector3i> nearestBorder(const Eigen::Vector3i& voxel) const;

  /// Whether the map currently counts `voxel` as a border voxel (false outside).
  bool isBorder(const Eigen::Vector3i& voxel) const;

  /// Incremented by every update / reset that changed any voxel's border status or sign, or
  /// settled pending space.
  std::uint64_t version() const { return version_; }

  const UpdateStats& lastUpdateStats() const { return stats_; }

  const GridSpec& spec() const { return spec_; }
  double truncation() const { return truncation_m_; }
  /// Bytes in use: the bricks written so far (2 KiB each) plus per-brick tables and queues.
  std::size_t memoryBytes() const;
  /// Address space of the per-voxel cell array (every brick, 2 KiB each): what `prefault()`
  /// commits.
  std::size_t cellStorageBytes() const { return cells_.capacityBytes(); }
  /// Commits the whole cell array now (`LazyZeroBytes::commit`), so that no update or copy
  /// takes a page fault later (`mapping.prefault`, docs/mapping.md). Changes no value and
  /// marks no brick written: copies still copy only the written bricks. Not thread-safe
  /// (a writer, like `update`). @return the bytes committed (0 if the kernel refused).
  std::size_t prefault();

 private:
  /// kQueued: a lower entry with key == sq_ is pending (suppresses duplicate entries).
  /// kHasOffset: dx, dy, dz hold the offset to the nearest border voxel (else: none within
  /// the truncation). All-zero bytes are the initial "unknown, no border near" cell, so
  /// untouched bricks need no memory.
  static constexpr std::uint8_t kFree = 1, kBorder = 2, kRaise = 4, kQueued = 8, kHasOffset = 32;

  struct Cell {
    std::int8_t dx = 0, dy = 0, dz = 0;
    std::uint8_t flags = 0;
  };
  static_assert(sizeof(Cell) == 4);
  static std::uint32_t sqOf(const Cell& c) {
    return (c.flags & kHasOffset)
               ? std::uint32_t(int(c.dx) * c.dx + int(c.dy) * c.dy + int(c.dz) * c.dz)
               : 0xFFFFFFFFu;
  }

  std::uint32_t pack(int i, int j, int k) const {
    return static_cast<std::uint32_t>(i) | (static_cast<std::uint32_t>(j) << 11) |
           (static_cast<std::uint32_t>(k) << 22);
  }
  /// Cells are stored in 8x8x8 bricks (2 KiB each): cell index = brick * 512 + local.
  std::size_t cellIndex(int i, int j, int k) const {
    return std::size_t(x_off_[std::size_t(i)]) + y_off_[std::size_t(j)] + z_off_[std::size_t(k)];
  }
  std::size_t indexOfPacked(std::uint32_t p) const {
    return cellIndex(int(p & 0x7FFu), int((p >> 11) & 0x7FFu), int(p >> 22));
  }
  std::size_t cellIndex(const Eigen::Vector3i& v) const { return cellIndex(v.x(), v.y(), v.z()); }
  Cell& writeCell(std::size_t index) {
    touched_[index >> 9] = 1;
    return cells_[index];
  }
  template <class F>
  void forEachNeighbour(std::uint32_t packed, F&& f) const;
  double unsignedDistanceAt(std::size_t cell) const;
  double signedDistanceAt(std::size_t cell) const;
  void checkSpec(const OccupancyGrid& grid) const;
  void recheck(const OccupancyGrid& grid, const Eigen::Vector3i& voxel);
  template <class F>
  void forEachCandidate(const VoxelChanges& changes, F&& f) const;
  void fileChanges(const VoxelChanges& changes);
  void addPending(const Eigen::Vector3i& voxel);
  void markUnsettled(std::size_t brick, int delta);
  void applyBrick(const OccupancyGrid& grid, std::size_t brick);
  double brickDistance(std::size_t brick, const Eigen::Vector3d& p_W, int grow_bricks) const;
  /// Pending bricks sorted nearest-first (priority key, brick index).
  std::vector<std::pair<double, std::uint32_t>> orderPending(const Eigen::Vector3d& centre_W,
                                                              bool oldest_first) const;
  void compactPendingList();
  void finishStats(const Eigen::Vector3d& centre_W, bool changed_before);
  void push(std::uint32_t packed, std::uint32_t key);
  void runRaise();
  void processQueue();
  void lower(std::uint32_t packed, std::size_t cell);

  GridSpec spec_;
  double truncation_m_ = 5;
  std::uint32_t max_sq_ = 25;  ///< largest kept squared distance [voxels^2]
  std::size_t nx_ = 0, ny_ = 0, nz_ = 0;
  std::size_t bx_ = 0, by_ = 0, bz_ = 0;  ///< bricks per axis
  int influence_bricks_ = 2;  ///< a pending brick unsettles bricks within this Chebyshev radius
  std::vector<std::uint32_t> x_off_, y_off_, z_off_;  ///< brick layout tables
  LazyZeroArray<Cell> cells_;                        ///< brick order (see cellIndex), lazy
  std::vector<std::uint8_t> touched_;                ///< per brick: ever written
  std::vector<std::vector<std::uint32_t>> buckets_;  ///< lower queue by squared distance
  std::vector<std::uint32_t> raise_stack_;           ///< cleared cells still to spread
  std::vector<std::uint32_t> cleared_;               ///< every cell cleared in this update
  std::vector<std::uint64_t> pending_mask_;          ///< 8 words per brick: voxels to recheck
  std::vector<std::uint16_t> pending_count_;         ///< per brick: set bits in its mask
  std::vector<std::uint16_t> unsettled_;             ///< per brick: pending bricks in range
  std::vector<std::uint64_t> brick_since_;           ///< update count when a brick filled
  std::vector<std::uint32_t> pending_bricks_;        ///< bricks with pending voxels (may hold
                                                     ///< drained ones until compacted)
  std::size_t pending_voxels_ = 0, pending_brick_count_ = 0;
  std::uint64_t update_count_ = 0;
  Eigen::Vector3d last_centre_ = Eigen::Vector3d::Zero();
  std::uint32_t queue_min_ = 0;
  std::size_t queue_size_ = 0;
  std::uint64_t version_ = 0;
  bool settled_earlier_ = false;  ///< this call applied a brick filed by an earlier call
  UpdateStats stats_;
};

}  // namespace cinepilot::mapping
