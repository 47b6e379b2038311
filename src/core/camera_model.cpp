#include "cinepilot/core/camera_model.hpp"

#include <cmath>

#include <Eigen/LU>

namespace cinepilot {

CameraModel CameraModel::fromHorizontalFov(int width_px, int height_px, double hfov_rad) {
  CameraModel cam;
  cam.width_px = width_px;
  cam.height_px = height_px;
  cam.fx_px = 0.5 * width_px / std::tan(0.5 * hfov_rad);
  cam.fy_px = cam.fx_px;
  cam.cx_px = 0.5 * width_px;
  cam.cy_px = 0.5 * height_px;
  return cam;
}

namespace {
// Applies the OpenCV distortion model to normalised coordinates.
Eigen::Vector2d distort(const Eigen::Matrix<double, 5, 1>& d, const Eigen::Vector2d& xy) {
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + d(0) * r2 + d(1) * r2 * r2 + d(4) * r2 * r2 * r2;
  const double xd = x * radial + 2 * d(2) * x * y + d(3) * (r2 + 2 * x * x);
  const double yd = y * radial + d(2) * (r2 + 2 * y * y) + 2 * d(3) * x * y;
  return {xd, yd};
}
}  // namespace

std::optional<Eigen::Vector2d> CameraModel::project(const Eigen::Vector3d& p_C) const {
  if (!(p_C.z() > 1e-9)) return std::nullopt;
  const Eigen::Vector2d xy = distort(distortion, p_C.head<2>() / p_C.z());
  return Eigen::Vector2d(fx_px * xy.x() + cx_px, fy_px * xy.y() + cy_px);
}

Eigen::Vector3d CameraModel::unprojectRay(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d xd((pixel.x() - cx_px) / fx_px, (pixel.y() - cy_px) / fy_px);
  Eigen::Vector2d xy = xd;
  if (!distortion.isZero()) {
    // Newton's method on distort(x) = xd with a central-difference Jacobian.
    for (int it = 0; it < 20; ++it) {
      const Eigen::Vector2d err = distort(distortion, xy) - xd;
      if (err.squaredNorm() < 1e-26) break;
      Eigen::Matrix2d J;
      const double h = 1e-7;
      for (int a = 0; a < 2; ++a) {
        Eigen::Vector2d dx = Eigen::Vector2d::Zero();
        dx(a) = h;
        J.col(a) = (distort(distortion, xy + dx) - distort(distortion, xy - dx)) / (2 * h);
      }
      xy -= J.partialPivLu().solve(err);
    }
  }
  return Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
}

}  // namespace cinepilot
