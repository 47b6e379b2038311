#pragma once
/// @file
/// Analytic geometry: spheres, boxes, vertical cylinders, capsules (wires) and a ground
/// plane, with exact signed distance, gradient and ray casting. It is the simulator's world
/// truth and the planner's ground-truth map (`--ground-truth-map`), and a test oracle.

#include <limits>
#include <optional>
#include <variant>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "cinepilot/core/types.hpp"

namespace cinepilot {

struct Sphere {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius_m = 1;
};
struct Box {  ///< axis-aligned
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Ones();
};
struct Cylinder {  ///< vertical, from z_min to z_max
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double radius_m = 0.3;
  double z_min = 0;
  double z_max = 10;
};
struct Capsule {  ///< all points within radius of a segment: wires, cables, beams
  Eigen::Vector3d from = Eigen::Vector3d::Zero();
  Eigen::Vector3d to = Eigen::Vector3d::UnitX();
  double radius_m = 0.05;
};
using Primitive = std::variant<Sphere, Box, Cylinder, Capsule>;

/// Exact signed distance to one primitive (negative inside) and its gradient.
double signedDistance(const Primitive& shape, const Eigen::Vector3d& p,
                      Eigen::Vector3d* gradient = nullptr);

/// Smallest t in [0, max_t] with origin + t * direction on the primitive's surface (or
/// origin itself when it starts inside), or empty. `direction` must be unit length.
std::optional<double> raycast(const Primitive& shape, const Eigen::Vector3d& origin,
                              const Eigen::Vector3d& direction, double max_t);

/// Axis-aligned bounds of a primitive.
void bounds(const Primitive& shape, Eigen::Vector3d* lo, Eigen::Vector3d* hi);

/// A union of primitives plus an optional ground plane `z = ground_z` (everything below is
/// solid). Distances are exact outside the solids, and the union's `min` inside (a lower bound
/// on the depth). Queries use a 2-D bucket grid so that a forest of hundreds of trees costs a
/// few primitive tests per query.
///
/// Build it (add, then `finalize()`), then query from any number of threads.
class PrimitiveField final : public SignedDistanceField {
 public:
  struct Config {
    /// [m] distances are clamped to +truncation_m (as the online map is); infinity = exact.
    double truncation_m = std::numeric_limits<double>::infinity();
    /// ground plane height [m]; empty = no ground
    std::optional<double> ground_z = 0.0;
    /// [m] side of the xy buckets used to cull primitives
    double bucket_m = 8.0;
  };

  PrimitiveField() : PrimitiveField(Config{}) {}
  explicit PrimitiveField(const Config& config);

  void add(const Primitive& shape);
  /// Builds the bucket grid; call after the last `add`. Queries before it are brute force.
  void finalize();

  const std::vector<Primitive>& primitives() const { return shapes_; }
  const Config& config() const { return config_; }

  double distance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient = nullptr) const override;

  /// Exact distance to the nearest surface without truncation (for clearance metrics).
  double exactDistance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient = nullptr) const;

  /// First hit along a ray within max_t (ground included), or empty.
  std::optional<double> raycast(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                double max_t) const;

  /// True when the open segment a-b touches no solid (ground included).
  bool segmentClear(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;

 private:
  double distanceBounded(const Eigen::Vector3d& p, double bound, Eigen::Vector3d* gradient) const;

  Config config_;
  std::vector<Primitive> shapes_;
  std::vector<Eigen::Vector3d> lo_, hi_;
  // Bucket grid over the xy bounds of all shapes.
  bool finalized_ = false;
  Eigen::Vector2d grid_origin_ = Eigen::Vector2d::Zero();
  int grid_nx_ = 0, grid_ny_ = 0;
  std::vector<std::vector<int>> buckets_;
};

}  // namespace cinepilot
