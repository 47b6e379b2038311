#pragma once
/// @file
/// PD gimbal controller that keeps the actor at a desired screen position.

#include <optional>

#include <Eigen/Core>

#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/core/frames.hpp"

namespace cinepilot::vision {

struct GimbalControllerConfig {
  double desired_u = 0.5;           ///< desired actor position, fraction of image width
  double desired_v = 0.5;           ///< fraction of image height (0 top)
  double kp_per_s = 4.0;            ///< [1/s] angular rate per radian of error
  double kd = 0.1;                  ///< [s] derivative gain (rate per rad/s of error change)
  double max_rate_radps = 1.5;      ///< [rad/s] per axis
  double max_accel_radps2 = 8.0;    ///< [rad/s^2] per axis rate-change limit
  double min_pitch_rad = -0.5;      ///< [rad] (negative looks up)
  double max_pitch_rad = 1.5707963267948966;  ///< [rad] straight down
  double deadband_rad = 0.002;      ///< [rad] errors below are treated as zero
};

/// Output of one step.
struct GimbalCommand {
  GimbalAngles angles;                            ///< new angles (relative to the body)
  Eigen::Vector2d rate_radps = Eigen::Vector2d::Zero();   ///< yaw, pitch rate commanded
  Eigen::Vector2d error_rad = Eigen::Vector2d::Zero();    ///< yaw, pitch angular error
};

/// PD on the angular image error. Error: yaw_err = -atan((u - u_d) / fx) / max(cos(pitch), 0.2),
/// pitch_err = atan((v - v_d) / fy) (target right of the desired point -> yaw decreases; below -> pitch
/// increases, i.e. looks further down). Rate = kp * e + kd * de/dt, limited in magnitude and
/// change, integrated over dt.
class GimbalController {
 public:
  explicit GimbalController(const GimbalControllerConfig& config = {});

  /// One step with the actor at `target_px` (undistorted image error is approximated with the
  /// pinhole model). When target_px is empty (actor not visible) the rate decays to zero
  /// within the acceleration limit. dt <= 0 or non-finite input returns `current` unchanged.
  GimbalCommand update(const std::optional<Eigen::Vector2d>& target_px, const CameraModel& camera,
                       const GimbalAngles& current, double dt);
  void reset();

 private:
  GimbalControllerConfig config_;
  bool has_prev_ = false;
  Eigen::Vector2d prev_error_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d rate_ = Eigen::Vector2d::Zero();
};

}  // namespace cinepilot::vision
