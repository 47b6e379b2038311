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
  /// Search while the actor is lost (searchPointing): after `search_after_s` without a
  /// sighting the camera sweeps in yaw, +-search_amplitude_rad around the bearing of the
  /// filter's estimate with period search_period_s, aimed at the ground at least
  /// search_min_range_m away. Without it the camera stares at the straight-line forecast, and
  /// an actor that turned at a corner is never in the image again (forest runs lost the biker
  /// for the rest of the run while it rode 15-55 m from the drone). 0 amplitude = off.
  double search_after_s = 1.0;  ///< [s] >= 0
  /// [rad] [0, pi]; 0 = off (library default; flight default 60 deg, runtime::
  /// flightVisionDefaults, docs/vision.md "Searching for a lost actor").
  double search_amplitude_rad = 0.0;
  double search_period_s = 5.0;      ///< [s] > 0
  double search_min_range_m = 12.0;  ///< [m] >= 0
};

/// Gimbal angles (relative to a body of yaw `body_yaw_rad`) that look for a lost actor whose
/// estimated centre is `estimate_W`, `lost_for_s` after the last sighting, from a camera at
/// `camera_W`: straight at the estimate until `search_after_s`, then the sweep above (the yaw
/// offset is A sin(2 pi (lost - after) / period), so the sweep starts at the estimate's
/// bearing and moves continuously; its peak rate A 2 pi / period is 1.3 rad/s by default,
/// inside the controller's rate limit). The look point stays at the estimate's height.
GimbalAngles searchPointing(const GimbalControllerConfig& config, const Eigen::Vector3d& camera_W,
                            const Eigen::Vector3d& estimate_W, double lost_for_s,
                            double body_yaw_rad);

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
