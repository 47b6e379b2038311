#include "cinepilot/planning/obstacle.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace cinepilot::planning {

double obstaclePointCost(double d, double eps, double* derivative) {
  if (std::isnan(d) || d == -std::numeric_limits<double>::infinity()) {
    if (derivative != nullptr) *derivative = 0;
    return std::numeric_limits<double>::infinity();
  }
  if (d < 0) {
    if (derivative != nullptr) *derivative = -1;
    return -d + 0.5 * eps;
  }
  if (d <= eps) {
    const double e = d - eps;
    if (derivative != nullptr) *derivative = e / eps;
    return e * e / (2 * eps);
  }
  if (derivative != nullptr) *derivative = 0;
  return 0;
}

ObstacleCost::ObstacleCost(const ObstacleCostConfig& config) : config_(config) {
  if (!(config.epsilon_m > 0) || !std::isfinite(config.epsilon_m))
    throw std::invalid_argument("ObstacleCost: epsilon_m must be > 0");
  if (!(config.inflation_m >= 0) || !std::isfinite(config.inflation_m))
    throw std::invalid_argument("ObstacleCost: inflation_m must be >= 0");
  if (config.samples_per_segment < 1)
    throw std::invalid_argument("ObstacleCost: samples_per_segment must be >= 1");
  if (!(config.dt_s > 0) || !std::isfinite(config.dt_s))
    throw std::invalid_argument("ObstacleCost: dt_s must be > 0");
}

double ObstacleCost::evaluate(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0,
                              const SignedDistanceField& map, Eigen::MatrixX3d* gradient,
                              double* min_distance) {
  const Eigen::Index n = Q.rows();
  const int s = config_.samples_per_segment;
  points_.resize(n * s, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d prev = i == 0 ? Eigen::RowVector3d(q0.transpose()) : Q.row(i - 1);
    for (int j = 1; j <= s; ++j) {
      const double w = static_cast<double>(j) / s;
      points_.row(i * s + j - 1) = (1 - w) * prev + w * Q.row(i);
    }
  }
  map.distances(points_, &dist_, gradient != nullptr ? &grad_d_ : nullptr);
  const double weight = config_.dt_s / s;
  if (gradient != nullptr) {
    gradient->resize(n, 3);
    gradient->setZero();
  }
  double value = 0;
  double dmin = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < n; ++i) {
    for (int j = 1; j <= s; ++j) {
      const Eigen::Index k = i * s + j - 1;
      double dc = 0;
      dmin = std::min(dmin, dist_(k));
      value += obstaclePointCost(dist_(k) - config_.inflation_m, config_.epsilon_m, &dc);
      if (gradient != nullptr && dc != 0) {
        const double w = static_cast<double>(j) / s;
        const Eigen::RowVector3d g = (weight * dc) * grad_d_.row(k);
        gradient->row(i) += w * g;
        if (i > 0 && j < s) gradient->row(i - 1) += (1 - w) * g;
      }
    }
  }
  if (min_distance != nullptr) *min_distance = dmin;
  return weight * value;
}

bool ObstacleCost::pathCertifiedClear(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0,
                                      const SignedDistanceField& map) {
  const Eigen::Index n = Q.rows();
  const int s = config_.samples_per_segment;
  points_.resize(n * s + 1, 3);
  points_.row(0) = q0.transpose();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d prev = i == 0 ? Eigen::RowVector3d(q0.transpose()) : Q.row(i - 1);
    for (int j = 1; j <= s; ++j) {
      const double w = static_cast<double>(j) / s;
      points_.row(1 + i * s + j - 1) = (1 - w) * prev + w * Q.row(i);
    }
  }
  map.distances(points_, &dist_, nullptr);
  // Certification is against the map's zero level, not the inflated one: the inflation
  // shapes the cost, and the flight controller's safety margin guards the setpoints. (Certifying
  // the inflated level deadlocks at take-off, when the known free space around the drone is a
  // LiDAR wedge only a few metres thick.)
  for (Eigen::Index k = 0; k < points_.rows(); ++k) {
    if (!(dist_(k) > 0)) return false;
    if (k > 0 && !(dist_(k - 1) + dist_(k) > (points_.row(k) - points_.row(k - 1)).norm()))
      return false;
  }
  return true;
}

}  // namespace cinepilot::planning
