#include "cinepilot/planning/actor_standoff.hpp"

#include <algorithm>
#include <cmath>

namespace cinepilot::planning {

double actorStandoffCost(const Eigen::MatrixX3d& Q, const Eigen::MatrixX3d& actor_xyz,
                         const Eigen::VectorXd& standoff_m, Eigen::MatrixX3d* gradient) {
  const Eigen::Index n = Q.rows();
  const double inv = 1.0 / static_cast<double>(n - 1);
  if (gradient != nullptr) gradient->setZero(n, 3);
  double value = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double dx = Q(i, 0) - actor_xyz(i, 0), dy = Q(i, 1) - actor_xyz(i, 1);
    const double d = std::hypot(dx, dy);
    const double gap = standoff_m(i) - d;
    if (!(gap > 0)) continue;
    value += 0.5 * inv * gap * gap;
    if (gradient != nullptr && d > 1e-9) {
      // d/dq of 0.5 (r - d)^2 = -(r - d) * (dx, dy, 0) / d.
      const double k = -inv * gap / d;
      (*gradient)(i, 0) = k * dx;
      (*gradient)(i, 1) = k * dy;
    }
  }
  return value;
}

Eigen::VectorXd standoffPerWaypoint(const Eigen::MatrixX3d& S, const Eigen::MatrixX3d& actor_xyz,
                                    double standoff_m) {
  Eigen::VectorXd r(S.rows());
  for (Eigen::Index i = 0; i < S.rows(); ++i) {
    const double shot_m = std::hypot(S(i, 0) - actor_xyz(i, 0), S(i, 1) - actor_xyz(i, 1));
    r(i) = std::min(standoff_m, 0.5 * shot_m);
  }
  return r;
}

}  // namespace cinepilot::planning
