#include "cinepilot/planning/occlusion.hpp"

#include <cmath>
#include <stdexcept>

#include "cinepilot/planning/obstacle.hpp"

namespace cinepilot::planning {

OcclusionCost::OcclusionCost(const OcclusionCostConfig& config) : config_(config) {
  if (!(config.epsilon_m > 0) || !std::isfinite(config.epsilon_m))
    throw std::invalid_argument("OcclusionCost: epsilon_m must be > 0");
  if (config.samples < 1) throw std::invalid_argument("OcclusionCost: samples must be >= 1");
  if (!(config.actor_clearance_m >= 0) || !std::isfinite(config.actor_clearance_m))
    throw std::invalid_argument("OcclusionCost: actor_clearance_m must be >= 0");
  if (!(config.dt_s > 0) || !std::isfinite(config.dt_s))
    throw std::invalid_argument("OcclusionCost: dt_s must be > 0");
}

double OcclusionCost::evaluate(const Eigen::MatrixX3d& Q, const Eigen::MatrixX3d& actor,
                               const SignedDistanceField& map, Eigen::MatrixX3d* gradient) {
  const Eigen::Index n = Q.rows();
  const int k_samples = config_.samples;
  const double c = config_.actor_clearance_m;
  constexpr double kMinLength = 1e-9;
  points_.resize(n * k_samples, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d rel = Q.row(i) - actor.row(i);
    const double len = rel.norm();
    // Waypoints closer than the clearance contribute nothing; their samples are still
    // queried (at the actor) so that the bulk query has a fixed size.
    const Eigen::RowVector3d u = len > kMinLength ? Eigen::RowVector3d(rel / len)
                                                  : Eigen::RowVector3d::Zero();
    const double span = std::max(len - c, 0.0);
    for (int j = 0; j < k_samples; ++j) {
      const double f = (j + 0.5) / k_samples;
      points_.row(i * k_samples + j) = actor.row(i) + (c + f * span) * u;
    }
  }
  map.distances(points_, &dist_, gradient != nullptr ? &grad_d_ : nullptr);
  if (gradient != nullptr) {
    gradient->resize(n, 3);
    gradient->setZero();
  }
  const double eps = config_.epsilon_m;
  double value = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d rel = Q.row(i) - actor.row(i);
    const double len = rel.norm();
    if (len <= c || len <= kMinLength) continue;
    const Eigen::RowVector3d u = rel / len;
    const double weight = config_.dt_s * (len - c) / k_samples;
    double sum_c = 0;
    Eigen::RowVector3d sum_g = Eigen::RowVector3d::Zero();
    for (int j = 0; j < k_samples; ++j) {
      const Eigen::Index k = i * k_samples + j;
      double dc = 0;
      sum_c += obstaclePointCost(dist_(k), eps, &dc);
      if (gradient != nullptr && dc != 0) {
        const double f = (j + 0.5) / k_samples;
        const double tau = (c + f * (len - c)) / len;
        const Eigen::RowVector3d g = dc * grad_d_.row(k);
        // (dp/dq)^T g with dp/dq = tau I - c (1 - f)/L u u^T.
        sum_g += tau * g - (c * (1 - f) / len) * u.dot(g) * u;
      }
    }
    value += weight * sum_c;
    if (gradient != nullptr) {
      gradient->row(i) = (config_.dt_s / k_samples) * (u * sum_c + (len - c) * sum_g);
    }
  }
  return value;
}

}  // namespace cinepilot::planning
