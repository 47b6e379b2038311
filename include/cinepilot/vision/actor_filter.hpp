#pragma once
/// @file
/// Actor state estimation on the ground plane and the forecast the planner consumes:
/// a constant-velocity Kalman filter for people and a constant-turn-rate-and-velocity (CTRV)
/// EKF for vehicles, with range- and grazing-angle-dependent measurement noise and heading
/// fusion.

#include <optional>

#include <Eigen/Core>

#include "cinepilot/core/types.hpp"

namespace cinepilot::vision {

enum class MotionModel { kConstantVelocity, kCtrv };

/// The motion model for a COCO class: CTRV for car, bicycle, motorcycle, bus, truck; CV else.
MotionModel motionModelForClass(int class_id);

struct ActorFilterConfig {
  MotionModel model = MotionModel::kConstantVelocity;
  // Constant velocity (people): white-acceleration process noise.
  double cv_accel_sigma_mps2 = 0.3;  ///< [m/s^2] per axis
  // CTRV (vehicles).
  double ctrv_accel_sigma_mps2 = 1.0;        ///< [m/s^2] longitudinal
  double ctrv_yaw_accel_sigma_radps2 = 0.3;  ///< [rad/s^2]
  // Initial uncertainty.
  double init_speed_sigma_mps = 1.5;       ///< [m/s] initial velocity / speed sigma
  double init_yaw_sigma_rad = 3.0;         ///< [rad] CTRV initial yaw sigma (unknown)
  double init_yaw_rate_sigma_radps = 0.5;  ///< [rad/s]
  // Measurement noise of a ground-projected box (see measurementCovariance).
  double meas_base_sigma_m = 0.15;   ///< [m] floor of the position noise
  double meas_pixel_sigma_px = 2.0;  ///< [px] box bottom-centre jitter
  double meas_max_sigma_m = 30.0;    ///< [m] cap on either axis
  // Heading.
  double heading_random_walk_radps = 0.5;  ///< [rad/sqrt(s)] drift of the CV heading estimate
  /// Mahalanobis gate (chi^2, 2 dof) on position measurements; larger innovations are rejected.
  /// <= 0 disables the gate.
  double gate_chi2 = 30.0;
  /// This many position measurements gated out in a row -> the filter re-anchors on the next
  /// one that may re-anchor it (position from it, speed 0 with init_speed_sigma_mps, heading
  /// kept): a filter whose forecast has left the actor (a bike braking hard, a wrong turn)
  /// would otherwise reject every later measurement until reset_after_s. >= 1.
  int gate_max_rejections = 5;
  double reset_after_s = 3.0;  ///< [s] no measurement for this long -> re-initialise
  /// Coasting decay, off by default (coast_velocity_tau_s = 0). On: after coast_hold_s without
  /// a measurement the unobserved actor's velocity (CV) or speed and yaw rate (CTRV) decay as
  /// exp(-t / coast_velocity_tau_s), so the estimate comes to rest about v (hold + tau) past
  /// the last sighting instead of running on at constant velocity for as long as the actor
  /// stays lost; the forecast the planner gets starts from this estimate and extrapolates its
  /// (decayed) velocity. It bounds how far a lost actor's forecast leads the gimbal and the
  /// drone, but it did not raise the forest evaluation's tracked fraction (an actor lost
  /// because the drone fell behind is where the straight line says): docs/vision.md,
  /// "Losing and finding the actor".
  double coast_hold_s = 1.0;          ///< [s] >= 0
  double coast_velocity_tau_s = 0.0;  ///< [s] >= 0; 0 = off
  /// [m/s] CTRV: below this speed the heading is not observable from positions (a stopped
  /// bike's speed estimate wanders around 0 and its yaw with it, and folding a negative
  /// speed flips it by pi): the reported and forecast yaw hold the last one seen above this
  /// speed, and only a speed below -this is folded into yaw + pi. 0: no hold (old behaviour).
  double heading_hold_below_mps = 1.0;
  double actor_centre_height_m = 0.9;  ///< [m] actor centre above the ground (forecast z)
};

/// Filtered actor state in W (ground plane).
struct ActorState {
  double stamp_s = 0;
  Eigen::Vector2d position_W = Eigen::Vector2d::Zero();  ///< [m]
  Eigen::Vector2d velocity_W = Eigen::Vector2d::Zero();  ///< [m/s]
  double yaw_rad = 0;                                    ///< [rad] fused heading in W
  double yaw_sigma_rad = M_PI;                           ///< [rad]
  double yaw_rate_radps = 0;                             ///< [rad/s] (CTRV only; 0 for CV)
  double ground_z_m = 0;  ///< [m] ground height under the actor (last measurement)
  Eigen::Matrix2d position_cov = Eigen::Matrix2d::Identity();  ///< [m^2]
  Eigen::Matrix2d velocity_cov = Eigen::Matrix2d::Identity();  ///< [m^2/s^2]
};

class ActorFilter {
 public:
  explicit ActorFilter(const ActorFilterConfig& config = {});

  /// Ground-position measurement noise for a ray that hit the ground at `range_m` with
  /// `depression_rad` below the horizon, seen along the horizontal direction `view_dir_W`
  /// (need not be unit), with focal length `focal_px`. Lateral sigma = base + pixel_sigma *
  /// range / focal; along the view it is divided by sin(depression) (grazing rays smear the
  /// error along the ground). Both capped at meas_max_sigma_m.
  Eigen::Matrix2d measurementCovariance(double range_m, double depression_rad,
                                        const Eigen::Vector2d& view_dir_W, double focal_px) const;

  /// Predicts to `stamp_s` and fuses a ground position with covariance R_W. Initialises the
  /// filter on the first call (or after reset_after_s without measurements). Returns false when
  /// the measurement is rejected (non-finite, non-positive-definite R, stamp in the past, or
  /// outside the gate). `may_reanchor` false: this measurement is gated as usual but never
  /// re-anchors the filter after gate_max_rejections (its source is not trusted enough to
  /// overrule the forecast: a tracker box no detection confirmed this frame, which may have
  /// slid onto a trunk; re-anchoring on it would stop the forecast on the trunk).
  bool updatePosition(double stamp_s, const Eigen::Vector2d& p_W, const Eigen::Matrix2d& R_W,
                      double ground_z_m = 0.0, bool may_reanchor = true);
  /// Fuses a world-yaw measurement (a HeadingEstimator's: velocity-derived or the network's)
  /// with its sigma. CV: into the separate heading estimate (a 1-D filter with random-walk
  /// drift; the position/velocity state is not touched, so feeding it the velocity direction
  /// does not double count); CTRV: an EKF update of the yaw state. Ignored before
  /// initialisation or when not finite.
  bool updateHeading(double stamp_s, double yaw_W_rad, double sigma_rad);
  /// Advances the state to stamp_s without a measurement (no-op if not initialised).
  void predictTo(double stamp_s);

  bool initialised() const { return initialised_; }
  /// [s] stamp of the last accepted position measurement (meaningless before initialisation).
  double lastMeasurementStamp() const { return last_meas_s_; }
  void reset();
  ActorState state() const;
  const ActorFilterConfig& config() const { return config_; }
  /// Switches the motion model (resets the filter when it changes).
  void setModel(MotionModel model);

  /// n + 1 poses from the current state at spacing dt (poses[0] = now), z = ground_z +
  /// actor_centre_height_m, yaw = predicted heading; position_covariance filled (z variance =
  /// 0). Empty forecast (no poses) when not initialised, n < 0 or dt <= 0.
  ActorForecast forecast(int n, double dt) const;

 private:
  using Vec = Eigen::Matrix<double, 5, 1>;
  using Mat = Eigen::Matrix<double, 5, 5>;
  int dim() const { return config_.model == MotionModel::kCtrv ? 5 : 4; }
  void predictState(double dt, Vec& x, Mat& P) const;
  /// predictState over `dt` of coasting, with the velocity decay (ActorFilterConfig::coast_*).
  void predictCoasting(double dt, Vec& x, Mat& P) const;

  ActorFilterConfig config_;
  bool initialised_ = false;
  double stamp_s_ = 0;
  double last_meas_s_ = 0;
  double ground_z_m_ = 0;
  // CV: x = [px, py, vx, vy]; CTRV: x = [px, py, v, yaw, yaw_rate]. Upper-left dim() block used.
  Vec x_ = Vec::Zero();
  Mat P_ = Mat::Identity();
  // Separate heading estimate of the CV model.
  double cv_yaw_ = 0;
  double cv_yaw_var_ = M_PI * M_PI;
  // CTRV: the last yaw seen while moving (heading_hold_below_mps).
  bool has_held_yaw_ = false;
  double held_yaw_ = 0;
  double held_yaw_sigma_ = M_PI;
  int rejections_ = 0;  // position measurements gated out in a row
  double reportedYaw(const Vec& x) const;
};

}  // namespace cinepilot::vision
