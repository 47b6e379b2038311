#pragma once
/// @file
/// A spinning multi-beam LiDAR (VLP-16 pattern by default) cast against the World.

#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "cinepilot/msg/lidar_scan.hpp"
#include "cinepilot/sim/scenario.hpp"
#include "cinepilot/sim/world.hpp"

namespace cinepilot::sim {

/// Casts one full revolution per `scan()` from a single sensor pose (the motion of the vehicle
/// during the 0.1 s revolution is not modelled). Beam b (0 = lowest) has elevation
/// `fov_min + b * (fov_max - fov_min) / (beams - 1)`; column a has azimuth `a * step` in L
/// (x forward, y left, z up), a = 0 .. round(2 pi / step) - 1. `points_L[a * beams + b]` is
/// that ray's end point in L: the (noisy) hit, or the point at `max_range_m` with is_hit = 0.
/// Hits get gaussian range noise (std-dev `noise_m`, clamped to [0, max_range]) from the
/// simulator's own seeded engine, so a run is repeatable.
///
/// Holds a reference to the World, which must outlive it. Not thread-safe (one scan at a time).
class LidarSimulator {
 public:
  LidarSimulator(const LidarSpec& spec, const World& world, std::uint64_t seed = 1);

  /// One revolution from the true sensor pose T_W_L, stamped `timestamp` (both stamps).
  /// `dynamic` are moving solids that the beams also hit (the actor's body: see
  /// `actorShapes` in actor_simulator.hpp), in W; they are not part of the World's field.
  /// A non-finite pose returns an empty scan.
  LidarScan scan(const Eigen::Isometry3d& T_W_L, double timestamp,
                 const std::vector<Primitive>& dynamic = {});

  /// Reference implementation (PrimitiveField::raycast per ray plus brute force over
  /// `dynamic`, no noise); for tests.
  LidarScan scanReference(const Eigen::Isometry3d& T_W_L, double timestamp,
                          const std::vector<Primitive>& dynamic = {}) const;

  int raysPerScan() const { return static_cast<int>(directions_L_.size()); }
  int beams() const { return spec_.beams; }
  int columns() const { return columns_; }
  double periodS() const { return 1.0 / spec_.rate_hz; }
  const LidarSpec& spec() const { return spec_; }
  /// Unit direction in L of ray i (same order as the scan's points).
  const Eigen::Vector3d& directionL(int i) const { return directions_L_[i]; }

 private:
  LidarSpec spec_;
  const World& world_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  int columns_ = 0;
  std::vector<Eigen::Vector3d> directions_L_;
  // Per-scan culling: candidate objects per azimuth bin, sorted by their near distance.
  struct Candidate {
    float near_m;
    int index;
  };
  int bins_ = 360;
  std::vector<std::vector<Candidate>> bin_candidates_;
  std::vector<int> column_bin_;
};

}  // namespace cinepilot::sim
