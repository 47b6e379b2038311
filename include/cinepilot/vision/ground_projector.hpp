#pragma once
/// @file
/// Back-projects image points (the bottom-centre of an actor's box) onto the ground, and turns
/// image-space headings into world yaw.

#include <functional>
#include <optional>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "cinepilot/core/camera_model.hpp"

namespace cinepilot::vision {

struct GroundProjectorConfig {
  double ground_z_m = 0.0;      ///< [m] height of the ground plane in W
  double max_range_m = 150.0;   ///< [m] intersections farther from the camera are rejected
  /// [rad] rays that descend less steeply than this below the horizon are rejected (they meet
  /// the ground so obliquely that a pixel of error is metres of ground).
  double min_depression_rad = 0.02;
  /// Optional map ground height z = h(x, y) in W; empty -> the plane ground_z_m. Return
  /// nullopt where the map does not know the ground (the plane is used there).
  std::function<std::optional<double>(double x_W, double y_W)> ground_height_fn;
  double march_step_m = 0.5;    ///< [m] ray-marching step with ground_height_fn
};

/// A ray's hit on the ground.
struct GroundHit {
  Eigen::Vector3d p_W;          ///< [m] point on the ground in W
  double range_m = 0;           ///< [m] distance from the camera centre
  double depression_rad = 0;    ///< [rad] angle of the ray below the horizontal (grazing angle)
  Eigen::Vector3d ray_W;        ///< unit ray direction in W
};

class GroundProjector {
 public:
  GroundProjector(const CameraModel& camera, const GroundProjectorConfig& config = {});

  /// Intersects the ray through `pixel` (distorted pixel coordinates) with the ground.
  /// Empty when the pixel is not finite, the ray points at or above the horizon (or less than
  /// min_depression_rad below it), the hit is behind the camera, or it is beyond max_range_m.
  std::optional<GroundHit> project(const Eigen::Vector2d& pixel, const Eigen::Isometry3d& T_W_C) const;

  /// Projects the bottom-centre of a box (the actor's feet / wheels' contact point).
  std::optional<GroundHit> projectBox(const cv::Rect2d& box_px, const Eigen::Isometry3d& T_W_C) const;

  /// Yaw in W of the camera's optical axis z_C (atan2 of its horizontal part). When the axis is
  /// within ~0.06 deg of vertical its horizontal part vanishes; then the image "up" direction
  /// (-y_C) is used instead, which is what an image-space heading is measured against there.
  static double cameraYaw(const Eigen::Isometry3d& T_W_C);

  /// World yaw of an actor whose image-space heading is `image_heading_rad`, defined as
  /// wrapAngle(psi_actor_W - psi_camera_W): world yaw = wrapAngle(cameraYaw + image heading).
  static double imageHeadingToWorldYaw(double image_heading_rad, const Eigen::Isometry3d& T_W_C);
  /// Inverse of imageHeadingToWorldYaw.
  static double worldYawToImageHeading(double yaw_W_rad, const Eigen::Isometry3d& T_W_C);

  const CameraModel& camera() const { return camera_; }
  const GroundProjectorConfig& config() const { return config_; }

 private:
  double groundHeight(double x, double y) const;

  CameraModel camera_;
  GroundProjectorConfig config_;
};

}  // namespace cinepilot::vision
