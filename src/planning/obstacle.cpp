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
  if (!(config.max_sample_spacing_m >= 0) || !std::isfinite(config.max_sample_spacing_m))
    throw std::invalid_argument("ObstacleCost: max_sample_spacing_m must be >= 0");
  if (!(config.dt_s > 0) || !std::isfinite(config.dt_s))
    throw std::invalid_argument("ObstacleCost: dt_s must be > 0");
}

void ObstacleCost::sample(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0, bool with_start) {
  const Eigen::Index n = Q.rows();
  const int s = config_.samples_per_segment;
  const double h = config_.max_sample_spacing_m;
  counts_.resize(static_cast<std::size_t>(n));
  Eigen::Index total = with_start ? 1 : 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d prev = i == 0 ? Eigen::RowVector3d(q0.transpose()) : Q.row(i - 1);
    int si = s;
    if (h > 0) {
      const double len = (Q.row(i) - prev).norm();
      // NaN or huge lengths: the cap (a NaN sample returns an infinite cost anyway).
      const double need = len / h;
      si = need < ObstacleCostConfig::kMaxSamplesPerSegment
               ? std::max(s, static_cast<int>(std::ceil(need)))
               : std::max(s, ObstacleCostConfig::kMaxSamplesPerSegment);
    }
    counts_[static_cast<std::size_t>(i)] = si;
    total += si;
  }
  points_.resize(total, 3);
  Eigen::Index k = 0;
  if (with_start) points_.row(k++) = q0.transpose();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d prev = i == 0 ? Eigen::RowVector3d(q0.transpose()) : Q.row(i - 1);
    const int si = counts_[static_cast<std::size_t>(i)];
    for (int j = 1; j <= si; ++j) {
      const double w = static_cast<double>(j) / si;
      points_.row(k++) = (1 - w) * prev + w * Q.row(i);
    }
  }
}

double ObstacleCost::evaluate(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0,
                              const SignedDistanceField& map, Eigen::MatrixX3d* gradient,
                              double* min_distance) {
  const Eigen::Index n = Q.rows();
  sample(Q, q0, false);
  map.distances(points_, &dist_, gradient != nullptr ? &grad_d_ : nullptr);
  if (gradient != nullptr) {
    gradient->resize(n, 3);
    gradient->setZero();
  }
  // Segments with the base count S share one weight, applied once to their sum (as before
  // the length-adaptive samples existed, so that results are unchanged without them).
  const int s = config_.samples_per_segment;
  double value_base = 0, value_extra = 0;
  double dmin = std::numeric_limits<double>::infinity();
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const int si = counts_[static_cast<std::size_t>(i)];
    const double weight = config_.dt_s / si;
    for (int j = 1; j <= si; ++j, ++k) {
      double dc = 0;
      dmin = std::min(dmin, dist_(k));
      const double c = obstaclePointCost(dist_(k) - config_.inflation_m, config_.epsilon_m, &dc);
      if (si == s) {
        value_base += c;
      } else {
        value_extra += weight * c;
      }
      if (gradient != nullptr && dc != 0) {
        const double w = static_cast<double>(j) / si;
        const Eigen::RowVector3d g = (weight * dc) * grad_d_.row(k);
        gradient->row(i) += w * g;
        if (i > 0 && j < si) gradient->row(i - 1) += (1 - w) * g;
      }
    }
  }
  if (min_distance != nullptr) *min_distance = dmin;
  return config_.dt_s / s * value_base + value_extra;
}

bool ObstacleCost::pathCertifiedClear(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0,
                                      const SignedDistanceField& map) {
  sample(Q, q0, true);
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
