#pragma once
/// @file
/// Obstacle (safety) cost (docs/design.md section 3).
///
/// Per point, with `d` the signed distance and `eps = epsilon_m`:
///
///     c(d) = -d + eps/2            (d < 0)
///            (d - eps)^2 / (2 eps)  (0 <= d <= eps)
///            0                      (d > eps)
///
/// `c` is C^1 (c'(0) = -1, c'(eps) = 0). The trajectory cost samples each segment
/// `q_(i-1) -> q_i` (i = 1..n, q_0 = fixed start) at `S = samples_per_segment` points
/// `p_ij = (1 - j/S) q_(i-1) + (j/S) q_i`, j = 1..S, and weights every sample by `dt / S`:
///
///     J_obs = dt / S * sum_i sum_j c(d(p_ij))
///
/// With S = 1 this is exactly docs/design.md's `sum_i c(q_i) * dt`. The weight is time (`dt`), not
/// the paper's speed `|q_i - q_(i-1)|`, so that a hovering drone inside an obstacle still
/// pays. S > 1 also penalises the segments between waypoints (the path is flown as straight
/// segments), which the safety test checks.
///
/// With `max_sample_spacing_m` > 0 a long segment gets more samples: S_i = max(S, ceil(|q_i -
/// q_(i-1)| / spacing)), at most kMaxSamplesPerSegment, each weighted by dt / S_i (still the
/// time integral of c along the segment). Without it a fast segment, e.g. a 2.2 m jump in 0.1
/// s, is sampled only at its middle and its end and a trunk between them is invisible to the
/// cost and its gradient; the path certification then refuses the plan every time and the
/// vehicle holds (forest_biker on the exact field: 40 s beside a trunk). S_i is piecewise
/// constant in Q, so the gradient is exact except where a segment's length crosses a multiple
/// of the spacing.
///
/// Thread-safety: `evaluate` uses internal scratch buffers; one instance per thread.

#include <vector>

#include <Eigen/Core>

#include "cinepilot/core/types.hpp"

namespace cinepilot::planning {

/// c(d) above; `derivative` (if not null) receives dc/dd.
/// @pre eps > 0. d = +inf (no obstacle in range) costs 0; NaN or -inf returns +inf, which
/// the planner treats as a rejected step.
double obstaclePointCost(double d, double eps, double* derivative = nullptr);

struct ObstacleCostConfig {
  double epsilon_m = 2.0;       ///< [m] distance below which the cost starts, > 0
  int samples_per_segment = 2;  ///< samples per segment, >= 1 (1 = waypoints only)
  double dt_s = 0.1;            ///< [s] weight per unit of trajectory time, > 0
  /// [m] subtracted from every map distance before the cost: the clearance the plan tries to
  /// keep beyond the map's zero level (drone radius plus the map's discretisation error;
  /// 0 = docs/design.md's cost exactly). `pathCertifiedClear` still certifies the zero level. >= 0.
  double inflation_m = 0.0;
  /// [m] samples at most this far apart along a segment (see above); 0 = S per segment only.
  /// >= 0.
  double max_sample_spacing_m = 0.0;
  /// Upper bound of S_i (bounds the bulk query of a pathological plan).
  static constexpr int kMaxSamplesPerSegment = 100;
};

class ObstacleCost {
 public:
  /// @throws std::invalid_argument on a config that breaks the rules above.
  explicit ObstacleCost(const ObstacleCostConfig& config = {});

  const ObstacleCostConfig& config() const { return config_; }

  /// J_obs for waypoints `Q` (n x 3) after the fixed start `q0`, one bulk query of `map`.
  /// @param gradient if not null, receives dJ_obs/dQ (n x 3), the exact gradient of the sum
  ///        above given the map's gradient; resized if needed.
  /// @param min_distance if not null, receives the smallest signed distance over the samples.
  double evaluate(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0,
                  const SignedDistanceField& map, Eigen::MatrixX3d* gradient = nullptr,
                  double* min_distance = nullptr);

  /// True when every point of the polyline q0 -> q_1 -> ... -> q_n is certified free: the
  /// distances at q0 and at every sample are > 0 and consecutive samples a, b satisfy
  /// d(a) + d(b) > |a - b| (a 1-Lipschitz distance field cannot reach 0 between them). Exact
  /// for analytic fields; for a voxel map it is as good as the map's distances.
  bool pathCertifiedClear(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0,
                          const SignedDistanceField& map);

 private:
  // Fills points_ with the samples of q0 -> Q (first q0 itself when with_start), and
  // counts_ with S_i per segment.
  void sample(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0, bool with_start);

  ObstacleCostConfig config_;
  std::vector<int> counts_;
  Eigen::MatrixX3d points_, grad_d_;
  Eigen::VectorXd dist_;
};

}  // namespace cinepilot::planning
