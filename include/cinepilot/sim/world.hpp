#pragma once
/// @file
/// The simulated world: the scenario's explicit obstacles plus seeded random trees (trunk
/// cylinder + canopy sphere) over a flat ground at z = 0, held as a `PrimitiveField` (exact
/// signed distance, ray casting, line-of-sight). It is the ground truth for the LiDAR, the
/// camera's visibility flag and the report's clearance/collision metrics.
///
/// Immutable after construction: safe to query from any number of threads.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/sim/scenario.hpp"

namespace cinepilot::sim {

/// What an object is, for the renderer's colours.
enum class Material { kBuilding, kPole, kWire, kRock, kTrunk, kCanopy };

struct WorldObject {
  Primitive shape;
  Material material = Material::kBuilding;
  int tree_index = -1;  ///< >= 0 for the trunk and canopy of random tree i
};

class World {
 public:
  struct Config {
    /// [m] height of the corridor above the actor's path that trees keep clear of (the
    /// clearance is measured from each tree's trunk and canopy to the vertical band
    /// path x [0, corridor_height_m]).
    double corridor_height_m = 2.5;
    /// [m] lowest canopy bottom above the ground (canopies are lifted to respect it).
    double min_canopy_bottom_m = 2.5;
    /// Rejection-sampling budget per requested tree.
    int attempts_per_tree = 60;
  };

  /// Builds the world of a scenario: explicit obstacles, then `random_trees` drawn from
  /// `world.seed`, rejecting trees closer than `random_trees.clearance` to the actor's path
  /// (including the closing segment when the path loops) or to the drone's start.
  /// Deterministic: the same scenario gives the same world.
  /// @throws std::invalid_argument "drone.start: ..." when the drone starts inside or within
  ///         0.5 m of an explicit obstacle, "actor.path: passes through world.obstacles[i] ..."
  ///         when the path (sampled every 0.25 m, at 0.2 m, half and full body height) crosses
  ///         an explicit obstacle.
  explicit World(const Scenario& scenario) : World(scenario, Config{}) {}
  World(const Scenario& scenario, const Config& config);

  /// An empty world (ground only); handy for tests.
  World();

  const PrimitiveField& field() const { return field_; }
  const std::vector<WorldObject>& objects() const { return objects_; }
  /// Number of random trees actually placed (can be below the requested count when the region
  /// is too crowded to respect the clearance; a warning is logged then).
  int treeCount() const { return tree_count_; }
  int requestedTreeCount() const { return requested_trees_; }
  const Eigen::Vector3d& origin() const { return origin_; }
  const Eigen::Vector3d& size() const { return size_; }
  double groundZ() const { return 0.0; }

  /// Exact distance [m] from p to the nearest surface (ground included); negative inside.
  double clearance(const Eigen::Vector3d& p) const { return field_.exactDistance(p); }

  /// Distance [m] from the tree-clearance corridor (band over `path`) to a point; exposed for
  /// tests. `closed` adds the segment from the last point to the first.
  static double corridorDistance(const std::vector<Eigen::Vector2d>& path, bool closed,
                                 double band_height_m, const Eigen::Vector3d& p);

 private:
  void addObject(const Primitive& shape, Material material, int tree_index);
  void checkActorPath(const Scenario& scenario) const;

  PrimitiveField field_;
  std::vector<WorldObject> objects_;
  int tree_count_ = 0;
  int requested_trees_ = 0;
  Eigen::Vector3d origin_ = Eigen::Vector3d(-125, -125, 0);
  Eigen::Vector3d size_ = Eigen::Vector3d(250, 250, 100);
};

}  // namespace cinepilot::sim
