#include "cinepilot/runtime/stages/vision_stage.hpp"

#include <cmath>
#include <utility>

namespace cinepilot::runtime {

Eigen::Isometry3d CameraMount::cameraPose(const VehicleState& state) const {
  Eigen::Isometry3d T_W_B = bodyPose(state.position_W, state.yaw_rad);
  if (state.attitude_W_B) T_W_B.linear() = state.attitude_W_B->normalized().toRotationMatrix();
  Eigen::Isometry3d T_B_G = Eigen::Isometry3d::Identity();
  T_B_G.linear() = R_B_G(state.gimbal);
  T_B_G.translation() = t_B_G;
  return T_W_B * T_B_G * T_G_C;
}

VisionStage::VisionStage(const vision::ActorLocalizerConfig& localizer, const CameraModel& camera,
                         std::shared_ptr<vision::Detector> detector, const Config& config,
                         Undistort undistort)
    : config_(config),
      localizer_(localizer, camera, std::move(detector)),
      undistort_(std::move(undistort)) {}

ActorStageOutput VisionStage::step(const CameraImage& image,
                                   const std::optional<VehicleState>& state) {
  ActorStageOutput out;
  FrameRecord& rec = out.record;
  rec.timestamp = image.timestamp;
  rec.sequence = image.sequence;
  if (!state) {
    // No pose for this frame: ray casting would use a guessed camera pose. Count and skip.
    rec.pose_available = false;
    return out;
  }
  const double dt = last_frame_t_ < 0 ? config_.default_frame_period_s
                                      : std::max(image.timestamp - last_frame_t_, 1e-3);
  last_frame_t_ = image.timestamp;
  const Eigen::Isometry3d T_W_C = config_.mount.cameraPose(*state);
  const cv::Mat bgr = undistort_ ? undistort_(image.bgr) : image.bgr;

  const vision::FrameResult r = localizer_.process(bgr, image.timestamp, T_W_C);
  rec.detection_ms = r.times_ms.detection;
  rec.tracking_ms = r.times_ms.tracking;
  rec.heading_ms = r.times_ms.heading;
  rec.kf_ms = r.times_ms.kf;
  rec.ground_ms = r.times_ms.ground_projection;
  rec.detector_ran = r.track.detector_ran;
  rec.tracked = r.track.valid;
  if (r.track.valid) rec.box_px = r.track.box_px;
  rec.estimate_valid = r.filter_initialised;
  rec.estimate_W = r.state.position_W;
  rec.estimate_velocity_W = r.state.velocity_W;
  rec.estimate_yaw_rad = r.state.yaw_rad;
  // A tracked box no detection has confirmed for a while is not trusted as a sighting
  // (ActorLocalizerConfig::measurement_max_unconfirmed_s): the estimate coasts and the gimbal
  // looks where the filter says the actor is.
  const bool seen = r.track.valid && !r.measurement_withheld;
  if (seen) last_seen_t_ = image.timestamp;
  const double lost_for_s = seen || last_seen_t_ < 0 ? 0.0 : image.timestamp - last_seen_t_;

  if (r.filter_initialised) {
    auto estimate = std::make_shared<ActorEstimate>();
    estimate->timestamp = image.timestamp;
    estimate->forecast = localizer_.forecast(config_.forecast_n, config_.forecast_dt_s);
    rec.forecast_W = forecastSamples(estimate->forecast, FrameRecord::kForecastHorizonsS);
    estimate->tracked_in_image = seen;
    estimate->box_px = rec.box_px;
    estimate->lost_for_s = lost_for_s;
    out.estimate = std::move(estimate);
  }
  if (seen) {
    out.gimbal_command = localizer_.gimbalStep(r, state->gimbal, dt).angles;
  } else if (r.filter_initialised) {
    // Lost in the image: look where the filter says the actor is now (it keeps forecasting
    // with a growing covariance), then sweep around it, so the detector can find it again.
    const Eigen::Vector3d est(r.state.position_W.x(), r.state.position_W.y(),
                              r.state.ground_z_m + 1.0);
    if (r.track.candidate_px && localizer_.config().gimbal.search_amplitude_rad > 0) {
      // Sweeping, a detection waits to be seen again: hold the camera so that it can be.
      out.gimbal_command = state->gimbal;
    } else {
      out.gimbal_command = vision::searchPointing(localizer_.config().gimbal, T_W_C.translation(),
                                                  est, lost_for_s, state->yaw_rad);
    }
  }
  return out;
}

}  // namespace cinepilot::runtime
