#include "cinepilot/planning/speed_limit.hpp"

namespace cinepilot::planning {

double speedLimitCost(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0, double dt,
                      double v_max_mps, Eigen::MatrixX3d* gradient) {
  const Eigen::Index n = Q.rows();
  if (gradient != nullptr) gradient->setZero(n, 3);
  double value = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d prev = i == 0 ? Eigen::RowVector3d(q0.transpose()) : Q.row(i - 1);
    const Eigen::RowVector3d d = Q.row(i) - prev;
    const double len = d.norm();
    const double excess = len / dt - v_max_mps;
    if (!(excess > 0)) continue;
    value += dt * excess * excess;
    if (gradient != nullptr) {
      // d/dq_i of dt (|d|/dt - v)^2 = 2 (|d|/dt - v) d / |d|; len > v dt >= 0 here.
      const Eigen::RowVector3d g = (2.0 * excess / len) * d;
      gradient->row(i) += g;
      if (i > 0) gradient->row(i - 1) -= g;
    }
  }
  return value;
}

}  // namespace cinepilot::planning
