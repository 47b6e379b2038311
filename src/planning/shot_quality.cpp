#include "cinepilot/planning/shot_quality.hpp"

namespace cinepilot::planning {

Eigen::MatrixX3d idealViewpoints(const Eigen::MatrixX4d& actor_poses, const ShotSpec& shot) {
  Eigen::MatrixX3d s(actor_poses.rows(), 3);
  for (Eigen::Index i = 0; i < actor_poses.rows(); ++i) {
    const Eigen::Vector3d a = actor_poses.row(i).head<3>().transpose();
    s.row(i) = shot.idealViewpoint(a, actor_poses(i, 3)).transpose();
  }
  return s;
}

double ShotQualityCost::evaluate(const Eigen::MatrixX3d& Q, const Eigen::MatrixX3d& S,
                                 Eigen::MatrixX3d* gradient) {
  const double inv = 1.0 / static_cast<double>(Q.rows() - 1);
  if (gradient != nullptr) *gradient = (Q - S) * inv;
  return 0.5 * inv * (Q - S).squaredNorm();
}

}  // namespace cinepilot::planning
