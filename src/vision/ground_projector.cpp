#include "cinepilot/vision/ground_projector.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "cinepilot/core/frames.hpp"

namespace cinepilot::vision {

GroundProjector::GroundProjector(const CameraModel& camera, const GroundProjectorConfig& config)
    : camera_(camera), config_(config) {
  if (!(camera_.fx_px > 0) || !(camera_.fy_px > 0)) {
    throw std::invalid_argument("GroundProjector: camera focal lengths must be > 0");
  }
  if (!(config_.max_range_m > 0)) {
    throw std::invalid_argument("GroundProjector: max_range_m must be > 0");
  }
  if (!(config_.march_step_m > 0)) {
    throw std::invalid_argument("GroundProjector: march_step_m must be > 0");
  }
  if (!std::isfinite(config_.ground_z_m)) {
    throw std::invalid_argument("GroundProjector: ground_z_m must be finite");
  }
}

double GroundProjector::groundHeight(double x, double y) const {
  if (config_.ground_height_fn) {
    const std::optional<double> h = config_.ground_height_fn(x, y);
    if (h && std::isfinite(*h)) return *h;
  }
  return config_.ground_z_m;
}

std::optional<GroundHit> GroundProjector::project(const Eigen::Vector2d& pixel,
                                                  const Eigen::Isometry3d& T_W_C) const {
  if (!pixel.allFinite() || !T_W_C.matrix().allFinite()) return std::nullopt;
  const Eigen::Vector3d ray_W = (T_W_C.linear() * camera_.unprojectRay(pixel)).normalized();
  const Eigen::Vector3d o_W = T_W_C.translation();
  const double depression = std::asin(std::clamp(-ray_W.z(), -1.0, 1.0));
  if (!(depression >= config_.min_depression_rad)) return std::nullopt;

  double t = 0;
  if (!config_.ground_height_fn) {
    const double dz = config_.ground_z_m - o_W.z();
    if (!(dz < 0)) return std::nullopt;  // camera at or below the ground
    t = dz / ray_W.z();
  } else {
    // March until the ray passes below the ground, then bisect.
    auto below = [&](double s) {
      const Eigen::Vector3d p = o_W + s * ray_W;
      return p.z() - groundHeight(p.x(), p.y());
    };
    if (below(0.0) <= 0) return std::nullopt;
    double lo = 0, hi = -1;
    for (double s = config_.march_step_m; s <= config_.max_range_m + config_.march_step_m;
         s += config_.march_step_m) {
      if (below(s) <= 0) {
        hi = s;
        break;
      }
      lo = s;
    }
    if (hi < 0) return std::nullopt;
    for (int it = 0; it < 60 && hi - lo > 1e-9; ++it) {
      const double mid = 0.5 * (lo + hi);
      (below(mid) > 0 ? lo : hi) = mid;
    }
    t = 0.5 * (lo + hi);
  }
  if (!(t > 0) || t > config_.max_range_m) return std::nullopt;
  GroundHit hit;
  hit.p_W = o_W + t * ray_W;
  hit.range_m = t;
  hit.depression_rad = depression;
  hit.ray_W = ray_W;
  return hit;
}

std::optional<GroundHit> GroundProjector::projectBox(const cv::Rect2d& box_px,
                                                     const Eigen::Isometry3d& T_W_C) const {
  if (!(box_px.width > 0) || !(box_px.height > 0)) return std::nullopt;
  return project(Eigen::Vector2d(box_px.x + 0.5 * box_px.width, box_px.y + box_px.height), T_W_C);
}

double GroundProjector::cameraYaw(const Eigen::Isometry3d& T_W_C) {
  const Eigen::Vector3d z_W = T_W_C.linear().col(2);
  if (std::hypot(z_W.x(), z_W.y()) > 1e-3) return std::atan2(z_W.y(), z_W.x());
  const Eigen::Vector3d up_W = -T_W_C.linear().col(1);
  return std::atan2(up_W.y(), up_W.x());
}

double GroundProjector::imageHeadingToWorldYaw(double image_heading_rad,
                                               const Eigen::Isometry3d& T_W_C) {
  return wrapAngle(cameraYaw(T_W_C) + image_heading_rad);
}

double GroundProjector::worldYawToImageHeading(double yaw_W_rad, const Eigen::Isometry3d& T_W_C) {
  return wrapAngle(yaw_W_rad - cameraYaw(T_W_C));
}

}  // namespace cinepilot::vision
