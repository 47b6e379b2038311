#include "cinepilot/vision/actor_localizer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <Eigen/Eigenvalues>

namespace cinepilot::vision {

namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
}  // namespace

ActorLocalizer::ActorLocalizer(const ActorLocalizerConfig& config, const CameraModel& camera,
                               std::shared_ptr<Detector> detector,
                               std::shared_ptr<HeadingEstimator> heading_cnn)
    : config_(config),
      camera_(camera),
      detector_(std::move(detector)),
      heading_cnn_(std::move(heading_cnn)),
      tracker_(config.tracker, detector_),
      projector_(camera, config.ground),
      filter_(config.filter),
      heading_velocity_(config.velocity_heading),
      gimbal_(config.gimbal) {
  if (!detector_) throw std::invalid_argument("ActorLocalizer: detector must not be null");
  if (!heading_cnn_ && config_.use_cnn_heading) {
    heading_cnn_ = std::make_shared<CnnHeadingEstimator>(config_.cnn_heading);
  }
}

ActorLocalizer::~ActorLocalizer() = default;

void ActorLocalizer::reset() {
  tracker_.reset();
  filter_.reset();
  gimbal_.reset();
  filter_track_id_ = -1;
  last_track_id_ = -1;
  last_confirmed_s_ = -1e300;
}

FrameResult ActorLocalizer::process(const cv::Mat& bgr, double stamp_s,
                                    const Eigen::Isometry3d& T_W_C) {
  const auto t_start = Clock::now();
  FrameResult r;
  r.stamp_s = stamp_s;

  if (!bgr.empty() || config_.tracker.backend == "none") {
    // Where the filter expects the actor in this frame: the re-acquisition anchor once the
    // visual tracker has lost it (the gimbal may have turned since the last good box).
    // Its uncertainty in pixels (largest position sigma over the range) sizes the
    // re-acquisition gate: a loss of 0.2 s and one of 3 s are not equally well forecast.
    std::optional<cv::Point2d> predicted;
    std::optional<double> predicted_sigma_px;
    if (filter_.initialised() &&
        stamp_s - filter_.lastMeasurementStamp() <= filter_.config().reset_after_s) {
      ActorFilter ahead = filter_;  // the filter's own motion model (CTRV curves) to this frame
      ahead.predictTo(stamp_s);
      const ActorState s = ahead.state();
      const Eigen::Vector3d p_W(s.position_W.x(), s.position_W.y(),
                                s.ground_z_m + ahead.config().actor_centre_height_m);
      const Eigen::Vector3d p_C = T_W_C.inverse() * p_W;
      if (const auto px = camera_.project(p_C)) {
        predicted = cv::Point2d(px->x(), px->y());
        const double reach_m = config_.reacquire_reach_fraction * s.velocity_W.norm() *
                               std::max(0.0, stamp_s - filter_.lastMeasurementStamp());
        const double lambda_max = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(
                                      0.5 * (s.position_cov + s.position_cov.transpose()))
                                      .eigenvalues()
                                      .maxCoeff() +
                                  reach_m * reach_m;
        const double range_m = p_C.norm();
        if (range_m > 1e-3 && lambda_max >= 0) {
          predicted_sigma_px = camera_.fx_px * std::sqrt(lambda_max) / range_m;
        }
      }
    }
    r.track = tracker_.update(bgr, stamp_s, predicted, predicted_sigma_px);
    r.times_ms.detection = r.track.detection_ms;
    r.times_ms.tracking = r.track.tracking_ms;
  }

  // A new target: the filter restarts with the model and centre height of its class.
  // A target found again inside the forecast's gate after a drop is the same actor: the
  // filter (and its forecast) carries on.
  const bool same_actor = r.track.acquired_near_forecast && filter_.initialised() &&
                          (!config_.auto_motion_model ||
                           motionModelForClass(r.track.class_id) == filter_.config().model);
  if (r.track.track_id != filter_track_id_ && r.track.valid && same_actor) {
    filter_track_id_ = r.track.track_id;
  } else if (r.track.track_id != filter_track_id_ && r.track.valid) {
    filter_track_id_ = r.track.track_id;
    ActorFilterConfig fc = config_.filter;
    if (config_.auto_motion_model) fc.model = motionModelForClass(r.track.class_id);
    fc.actor_centre_height_m = fc.model == MotionModel::kCtrv ? config_.vehicle_centre_height_m
                                                              : config_.person_centre_height_m;
    filter_ = ActorFilter(fc);
  }

  // A box is confirmed when a detection agrees with it; a newly acquired or re-acquired one
  // comes from a detection.
  const bool confirmed_now = r.track.valid && (r.track.associated || r.track.reacquired ||
                                               r.track.track_id != last_track_id_);
  if (confirmed_now) last_confirmed_s_ = stamp_s;
  last_track_id_ = r.track.track_id;
  r.measurement_withheld = r.track.valid && config_.measurement_max_unconfirmed_s > 0 &&
                           stamp_s - last_confirmed_s_ > config_.measurement_max_unconfirmed_s;
  // The box the filter is given: the confirming detection's when there is one.
  r.measured_box_px = config_.measure_confirming_detection && r.track.confirming_box_px
                          ? *r.track.confirming_box_px
                          : r.track.box_px;
  if (r.track.valid && !r.measurement_withheld && config_.measurement_border_px > 0) {
    const cv::Rect2d& b = r.measured_box_px;
    const double m = config_.measurement_border_px;
    r.measurement_clipped =
        b.x < m || b.x + b.width > camera_.width_px - m || b.y + b.height > camera_.height_px - m;
  }
  if (r.track.valid && !r.measurement_withheld && !r.measurement_clipped) {
    const auto t0 = Clock::now();
    r.ground = projector_.projectBox(r.measured_box_px, T_W_C);
    r.times_ms.ground_projection = msSince(t0);
  }

  {
    const auto t0 = Clock::now();
    if (r.ground) {
      r.measurement_cov = filter_.measurementCovariance(r.ground->range_m, r.ground->depression_rad,
                                                        r.ground->ray_W.head<2>(), camera_.fx_px);
      // Only a box a detection confirmed this frame may re-anchor a filter whose forecast it
      // keeps contradicting: between detector runs the box is the visual tracker's, which
      // slides onto a trunk when the actor passes behind it (forest_biker variants: the
      // forecast re-anchored on the trunk with speed 0 and stood there for 40 s).
      r.measurement_accepted =
          filter_.updatePosition(stamp_s, r.ground->p_W.head<2>(), r.measurement_cov,
                                 r.ground->p_W.z(), /*may_reanchor=*/confirmed_now);
    } else {
      filter_.predictTo(stamp_s);
    }
    r.times_ms.kf = msSince(t0);
  }

  if (filter_.initialised()) {
    const auto t0 = Clock::now();
    const ActorState s = filter_.state();
    HeadingInput in;
    in.bgr = bgr.empty() ? nullptr : &bgr;
    in.box_px = r.track.box_px;
    in.T_W_C = T_W_C;
    in.velocity_W_mps = s.velocity_W;
    in.velocity_cov = s.velocity_cov;
    // CTRV carries the heading in its state already; only the CV model needs the velocity's.
    if (filter_.config().model == MotionModel::kConstantVelocity) {
      r.heading_velocity = heading_velocity_.estimate(in);
      if (r.heading_velocity) {
        filter_.updateHeading(stamp_s, r.heading_velocity->yaw_W_rad,
                              r.heading_velocity->sigma_rad);
      }
    }
    if (heading_cnn_ && r.track.valid && in.bgr) {
      r.heading_cnn = heading_cnn_->estimate(in);
      if (r.heading_cnn) {
        filter_.updateHeading(stamp_s, r.heading_cnn->yaw_W_rad, r.heading_cnn->sigma_rad);
      }
    }
    r.times_ms.heading = msSince(t0);
  }

  r.filter_initialised = filter_.initialised();
  if (r.filter_initialised) r.state = filter_.state();
  r.times_ms.total = msSince(t_start);
  return r;
}

ActorForecast ActorLocalizer::forecast(int n, double dt) const { return filter_.forecast(n, dt); }

GimbalCommand ActorLocalizer::gimbalStep(const FrameResult& result, const GimbalAngles& current,
                                         double dt) {
  std::optional<Eigen::Vector2d> target;
  if (result.track.valid && !result.measurement_withheld) {
    const cv::Rect2d& b = result.track.box_px;
    target = Eigen::Vector2d(b.x + 0.5 * b.width, b.y + 0.5 * b.height);
  }
  return gimbal_.update(target, camera_, current, dt);
}

}  // namespace cinepilot::vision
