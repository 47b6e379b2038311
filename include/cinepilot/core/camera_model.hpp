#pragma once
/// @file
/// Pinhole camera with OpenCV's radial-tangential distortion (k1, k2, p1, p2, k3), in the
/// optical frame C (x right, y down, z forward). Used by the simulator to render and by the
/// vision stage to back-project boxes to the ground.

#include <optional>

#include <Eigen/Core>

namespace cinepilot {

struct CameraModel {
  int width_px = 960;
  int height_px = 540;
  double fx_px = 572.0;
  double fy_px = 572.0;
  double cx_px = 480.0;
  double cy_px = 270.0;
  /// OpenCV order: k1, k2, p1, p2, k3. Zero for an ideal pinhole.
  Eigen::Matrix<double, 5, 1> distortion = Eigen::Matrix<double, 5, 1>::Zero();

  /// A distortion-free camera with the given horizontal field of view, square pixels and the
  /// principal point at the image centre.
  static CameraModel fromHorizontalFov(int width_px, int height_px, double hfov_rad);

  /// Projects a point in C to pixels. Empty when the point is not in front of the camera
  /// (z <= 1e-9). The pixel may lie outside the image; check with `inImage`.
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& p_C) const;

  /// Unit ray in C through a (distorted) pixel. Undistortion is Newton iteration (converges for
  /// the moderate distortion of real lenses).
  Eigen::Vector3d unprojectRay(const Eigen::Vector2d& pixel) const;

  bool inImage(const Eigen::Vector2d& pixel) const {
    return pixel.x() >= 0 && pixel.y() >= 0 && pixel.x() < width_px && pixel.y() < height_px;
  }
};

}  // namespace cinepilot
