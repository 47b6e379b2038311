#include "cinepilot/sim/world.hpp"

#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>

#include "cinepilot/core/log.hpp"

namespace cinepilot::sim {
namespace {

/// Horizontal distance from q to the segment a-b.
double segmentDistance2d(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& q) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (q - (a + t * ab)).norm();
}

Material materialFor(const ObstacleSpec& o) {
  switch (o.kind) {
    case ObstacleKind::kBox: return Material::kBuilding;
    case ObstacleKind::kCylinder: return Material::kPole;
    case ObstacleKind::kSphere: return Material::kRock;
    case ObstacleKind::kWire: return Material::kWire;
  }
  return Material::kBuilding;
}

}  // namespace

double World::corridorDistance(const std::vector<Eigen::Vector2d>& path, bool closed,
                               double band_height_m, const Eigen::Vector3d& p) {
  double dh = std::numeric_limits<double>::infinity();
  const std::size_t n = path.size();
  if (n == 1) dh = (p.head<2>() - path[0]).norm();
  for (std::size_t i = 0; i + 1 < n; ++i) dh = std::min(dh, segmentDistance2d(path[i], path[i + 1], p.head<2>()));
  if (closed && n > 2) dh = std::min(dh, segmentDistance2d(path[n - 1], path[0], p.head<2>()));
  // The band is (polyline) x [0, h]: horizontal and vertical parts of the distance separate.
  const double dv = std::max({0.0, p.z() - band_height_m, -p.z()});
  return std::hypot(dh, dv);
}

World::World() { field_.finalize(); }

void World::checkActorPath(const Scenario& sc) const {
  // The actor moves on the ground through its body height: the path must not cross a solid
  // there (wires and canopies above it are fine).
  const double body_h = sc.actor.kind == ActorKind::kCar ? 1.5 : 1.8;
  std::vector<Eigen::Vector2d> pts = sc.actor.path;
  if (sc.actor.loop) pts.push_back(pts.front());
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const int n = static_cast<int>((pts[i + 1] - pts[i]).norm() / 0.25) + 1;
    for (int k = 0; k <= n; ++k) {
      const Eigen::Vector2d p = pts[i] + (pts[i + 1] - pts[i]) * (static_cast<double>(k) / n);
      for (double z : {0.2, 0.5 * body_h, body_h}) {
        for (std::size_t j = 0; j < objects_.size(); ++j) {
          if (signedDistance(objects_[j].shape, Eigen::Vector3d(p.x(), p.y(), z)) < 0) {
            char where[64];
            std::snprintf(where, sizeof where, "(%.1f, %.1f)", p.x(), p.y());
            throw std::invalid_argument("actor.path: passes through world.obstacles[" + std::to_string(j) +
                                        "] near " + where + " (segment " + std::to_string(i) + ")");
          }
        }
      }
    }
  }
}

void World::addObject(const Primitive& shape, Material material, int tree_index) {
  objects_.push_back({shape, material, tree_index});
  field_.add(shape);
}

World::World(const Scenario& sc, const Config& config)
    : origin_(sc.world.origin_m), size_(sc.world.size_m) {
  for (std::size_t i = 0; i < sc.world.obstacles.size(); ++i) {
    const auto& o = sc.world.obstacles[i];
    if (signedDistance(o.shape, sc.drone.start_m) < 0.5)
      throw std::invalid_argument("drone.start: inside or within 0.5 m of world.obstacles[" +
                                  std::to_string(i) + "]");
    addObject(o.shape, materialFor(o), -1);
  }
  checkActorPath(sc);

  if (sc.world.random_trees && sc.world.random_trees->count > 0) {
    const RandomTreesSpec& t = *sc.world.random_trees;
    requested_trees_ = t.count;
    std::mt19937_64 rng(sc.world.seed);
    // Uniform draws through a fixed formula (not std::uniform_real_distribution, whose
    // algorithm differs between standard libraries) so worlds are portable.
    auto uniform = [&rng](double lo, double hi) {
      const double u = static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
      return lo + (hi - lo) * u;
    };
    const long budget = static_cast<long>(t.count) * config.attempts_per_tree;
    for (long attempt = 0; attempt < budget && tree_count_ < t.count; ++attempt) {
      const double x = uniform(t.region(0), t.region(2));
      const double y = uniform(t.region(1), t.region(3));
      const double r_trunk = uniform(t.trunk_radius_m(0), t.trunk_radius_m(1));
      const double h = uniform(t.height_m(0), t.height_m(1));
      const double r_canopy = uniform(t.canopy_radius_m(0), t.canopy_radius_m(1));
      const double zc = std::max(h, r_canopy + config.min_canopy_bottom_m);
      Cylinder trunk{Eigen::Vector2d(x, y), r_trunk, 0.0, zc};
      Sphere canopy{Eigen::Vector3d(x, y, zc), r_canopy};
      // Clearance to the actor corridor and to the drone start, from both solids.
      const double trunk_to_path =
          corridorDistance(sc.actor.path, sc.actor.loop, config.corridor_height_m,
                           Eigen::Vector3d(x, y, 0.0)) - r_trunk;  // trunk spans the band height
      const double canopy_to_path =
          corridorDistance(sc.actor.path, sc.actor.loop, config.corridor_height_m, canopy.center) -
          r_canopy;
      const double to_start = std::min(signedDistance(trunk, sc.drone.start_m),
                                       signedDistance(canopy, sc.drone.start_m));
      if (trunk_to_path < t.clearance_m || canopy_to_path < t.clearance_m || to_start < t.clearance_m)
        continue;
      addObject(trunk, Material::kTrunk, tree_count_);
      addObject(canopy, Material::kCanopy, tree_count_);
      ++tree_count_;
    }
    if (tree_count_ < t.count)
      log::warn("world.random_trees: placed {} of {} trees (region too crowded for the {} m clearance)",
                tree_count_, t.count, t.clearance_m);
  }
  field_.finalize();
}

}  // namespace cinepilot::sim
