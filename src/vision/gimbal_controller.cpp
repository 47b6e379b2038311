#include "cinepilot/vision/gimbal_controller.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cinepilot::vision {

GimbalController::GimbalController(const GimbalControllerConfig& config) : config_(config) {
  if (!(config_.max_rate_radps > 0) || !(config_.max_accel_radps2 > 0)) {
    throw std::invalid_argument("GimbalController: max_rate_radps and max_accel_radps2 must be > 0");
  }
  if (!(config_.kp_per_s >= 0) || !(config_.kd >= 0)) {
    throw std::invalid_argument("GimbalController: gains must be >= 0");
  }
  if (!(config_.search_after_s >= 0) || !(config_.search_amplitude_rad >= 0) ||
      !(config_.search_amplitude_rad <= M_PI) || !(config_.search_period_s > 0) ||
      !(config_.search_min_range_m >= 0)) {
    throw std::invalid_argument(
        "GimbalController: search_after_s >= 0, search_amplitude_rad in [0, pi], "
        "search_period_s > 0 and search_min_range_m >= 0 required");
  }
  if (!(config_.min_pitch_rad < config_.max_pitch_rad)) {
    throw std::invalid_argument("GimbalController: min_pitch_rad must be < max_pitch_rad");
  }
}

GimbalAngles searchPointing(const GimbalControllerConfig& config, const Eigen::Vector3d& camera_W,
                            const Eigen::Vector3d& estimate_W, double lost_for_s,
                            double body_yaw_rad) {
  const Eigen::Vector2d d = (estimate_W - camera_W).head<2>();
  if (!(lost_for_s > config.search_after_s) || !(config.search_amplitude_rad > 0) ||
      !(config.search_period_s > 0) || !d.allFinite()) {
    return gimbalPointingAt(camera_W, estimate_W, body_yaw_rad);
  }
  const double phase = 2 * M_PI * (lost_for_s - config.search_after_s) / config.search_period_s;
  const double bearing = std::atan2(d.y(), d.x()) + config.search_amplitude_rad * std::sin(phase);
  const double range = std::max(d.norm(), config.search_min_range_m);
  const Eigen::Vector3d look(camera_W.x() + range * std::cos(bearing),
                             camera_W.y() + range * std::sin(bearing), estimate_W.z());
  return gimbalPointingAt(camera_W, look, body_yaw_rad);
}

void GimbalController::reset() {
  has_prev_ = false;
  prev_error_.setZero();
  rate_.setZero();
}

GimbalCommand GimbalController::update(const std::optional<Eigen::Vector2d>& target_px,
                                       const CameraModel& camera, const GimbalAngles& current,
                                       double dt) {
  GimbalCommand cmd;
  cmd.angles = current;
  if (!(dt > 0) || !std::isfinite(dt)) return cmd;
  Eigen::Vector2d desired_rate = Eigen::Vector2d::Zero();
  const bool visible = target_px && target_px->allFinite();
  if (visible) {
    const double ud = config_.desired_u * camera.width_px;
    const double vd = config_.desired_v * camera.height_px;
    Eigen::Vector2d e(-std::atan((target_px->x() - ud) / camera.fx_px),
                      std::atan((target_px->y() - vd) / camera.fy_px));
    // A yaw step about the body z axis moves the image horizontally by about cos(pitch) of
    // it, so the yaw error is scaled up when looking down (bounded near the vertical).
    e(0) /= std::max(std::cos(current.pitch_rad), 0.2);
    for (int i = 0; i < 2; ++i) {
      if (std::abs(e(i)) < config_.deadband_rad) e(i) = 0;
    }
    const Eigen::Vector2d de = has_prev_ ? Eigen::Vector2d((e - prev_error_) / dt)
                                         : Eigen::Vector2d::Zero();
    desired_rate = config_.kp_per_s * e + config_.kd * de;
    prev_error_ = e;
    has_prev_ = true;
    cmd.error_rad = e;
  } else {
    has_prev_ = false;
  }
  for (int i = 0; i < 2; ++i) {
    desired_rate(i) = std::clamp(desired_rate(i), -config_.max_rate_radps, config_.max_rate_radps);
    const double max_step = config_.max_accel_radps2 * dt;
    rate_(i) += std::clamp(desired_rate(i) - rate_(i), -max_step, max_step);
  }
  cmd.angles.yaw_rad = current.yaw_rad + rate_(0) * dt;
  const double pitch = current.pitch_rad + rate_(1) * dt;
  cmd.angles.pitch_rad = std::clamp(pitch, config_.min_pitch_rad, config_.max_pitch_rad);
  if (cmd.angles.pitch_rad != pitch) rate_(1) = 0;  // at the stop
  cmd.rate_radps = rate_;
  return cmd;
}

}  // namespace cinepilot::vision
