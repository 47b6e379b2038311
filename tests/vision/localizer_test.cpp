// ActorLocalizer end to end on a synthetic camera with a detector that projects the true actor.
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/vision/actor_localizer.hpp"

namespace cinepilot::vision {
namespace {

/// Detector that boxes a known actor (feet at p_W, height_m) as seen from the current camera,
/// with seeded pixel noise -- what the simulator's SimulatedDetector does.
class ProjectingDetector : public Detector {
 public:
  ProjectingDetector(CameraModel cam, int class_id, unsigned seed)
      : cam_(cam), class_id_(class_id), rng_(seed) {}
  std::vector<Detection> detect(const cv::Mat&) override {
    if (!visible) return {};
    const auto feet = cam_.project(T_W_C.inverse() * p_W);
    const auto head = cam_.project(T_W_C.inverse() * (p_W + Eigen::Vector3d(0, 0, height_m)));
    if (!feet || !head) return {};
    std::normal_distribution<double> n(0, pixel_noise);
    const double h = feet->y() - head->y();
    const double w = 0.4 * h;
    Detection d;
    d.box_px = cv::Rect2d(feet->x() - 0.5 * w + n(rng_), head->y() + n(rng_), w, h);
    if (clip_to_image) {  // as a detector does: only the visible part is boxed
      d.box_px &= cv::Rect2d(0, 0, cam_.width_px, cam_.height_px);
      if (d.box_px.area() <= 0) return {};
    }
    d.class_id = class_id_;
    d.score = 0.8;
    return {d};
  }
  std::string name() const override { return "projecting"; }
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  double height_m = 1.8;
  double pixel_noise = 1.0;
  bool clip_to_image = false;
  bool visible = true;

 private:
  CameraModel cam_;
  int class_id_;
  std::mt19937 rng_;
};

TEST(ActorLocalizerTest, LocalisesAndForecastsAWalkingPerson) {
  const CameraModel cam = CameraModel::fromHorizontalFov(960, 540, 80 * M_PI / 180);
  auto det = std::make_shared<ProjectingDetector>(cam, 0, 11);
  ActorLocalizerConfig cfg;
  cfg.tracker.backend = "none";  // blank frames: associate detections every frame
  ActorLocalizer loc(cfg, cam, det);
  GimbalAngles g;
  g.pitch_rad = 25 * M_PI / 180;
  const Eigen::Isometry3d T_W_C = cameraPose(bodyPose({0, 0, 12}, 0.0), g);
  const cv::Mat frame(cam.height_px, cam.width_px, CV_8UC3, cv::Scalar(90, 90, 90));
  FrameResult r;
  const Eigen::Vector2d v(0.3, 1.2);
  for (int k = 0; k <= 80; ++k) {
    const double t = 0.1 * k;
    det->T_W_C = T_W_C;
    det->p_W = Eigen::Vector3d(22 + v.x() * t, -5 + v.y() * t, 0);
    r = loc.process(frame, t, T_W_C);
    ASSERT_TRUE(r.track.valid) << k;
    ASSERT_TRUE(r.ground) << k;
    EXPECT_GE(r.times_ms.detection, 0);
    EXPECT_GE(r.times_ms.total, r.times_ms.kf);
  }
  EXPECT_EQ(loc.filter().config().model, MotionModel::kConstantVelocity);
  ASSERT_TRUE(r.filter_initialised);
  EXPECT_NEAR((r.state.position_W - det->p_W.head<2>()).norm(), 0, 0.4);
  EXPECT_NEAR((r.state.velocity_W - v).norm(), 0, 0.25);
  EXPECT_NEAR(wrapAngle(r.state.yaw_rad - std::atan2(v.y(), v.x())), 0, 0.2);
  ASSERT_TRUE(r.heading_velocity);
  EXPECT_NEAR(r.measurement_cov.trace(), r.measurement_cov.trace(), 0);  // finite
  EXPECT_GT(r.measurement_cov.determinant(), 0);

  const ActorForecast fc = loc.forecast(20, 0.1);
  ASSERT_EQ(fc.poses.size(), 21u);
  const Eigen::Vector2d truth_2s = det->p_W.head<2>() + 2.0 * v;
  EXPECT_NEAR((fc.poses[20].head<2>() - truth_2s).norm(), 0, 0.8);
  EXPECT_NEAR(fc.poses[0].z(), cfg.person_centre_height_m, 1e-9);

  // Gimbal step towards the box centre.
  const GimbalCommand cmd = loc.gimbalStep(r, g, 0.05);
  EXPECT_TRUE(std::isfinite(cmd.angles.pitch_rad));
}

TEST(ActorLocalizerTest, VehicleGetsCtrvAndEmptyFramesOnlyPredict) {
  const CameraModel cam = CameraModel::fromHorizontalFov(640, 480, 90 * M_PI / 180);
  auto det = std::make_shared<ProjectingDetector>(cam, 2, 3);
  det->height_m = 1.5;
  ActorLocalizerConfig cfg;
  cfg.tracker.backend = "none";
  ActorLocalizer loc(cfg, cam, det);
  GimbalAngles g;
  g.pitch_rad = 0.5;
  const Eigen::Isometry3d T = cameraPose(bodyPose({0, 0, 15}, 0.0), g);
  det->T_W_C = T;
  det->p_W = Eigen::Vector3d(25, 0, 0);
  const cv::Mat frame(cam.height_px, cam.width_px, CV_8UC3, cv::Scalar(0, 0, 0));
  const FrameResult r = loc.process(frame, 0.0, T);
  ASSERT_TRUE(r.track.valid);
  EXPECT_EQ(loc.filter().config().model, MotionModel::kCtrv);
  EXPECT_NEAR(loc.forecast(0, 0.1).poses[0].z(), cfg.vehicle_centre_height_m, 1e-9);

  // KCF backend with an empty frame: nothing is detected or tracked, nothing crashes.
  ActorLocalizerConfig kcf_cfg;
  ActorLocalizer kcf(kcf_cfg, cam, det);
  const FrameResult e = kcf.process(cv::Mat(), 0.0, T);
  EXPECT_FALSE(e.track.valid);
  EXPECT_FALSE(e.filter_initialised);
  EXPECT_TRUE(kcf.forecast(10, 0.1).poses.empty());
  EXPECT_THROW(ActorLocalizer(cfg, cam, nullptr), std::invalid_argument);
  // A box the ground projection rejects (camera looking up) gives no measurement.
  GimbalAngles up;
  up.pitch_rad = -0.6;
  const Eigen::Isometry3d T_up = cameraPose(bodyPose({0, 0, 1}, 0.0), up);
  det->T_W_C = T_up;
  det->p_W = Eigen::Vector3d(10, 0, 5);  // on a hill above the camera's horizon
  ActorLocalizer loc2(cfg, cam, det);
  const FrameResult u = loc2.process(frame, 0.0, T_up);
  EXPECT_TRUE(u.track.valid);
  EXPECT_FALSE(u.ground);
  EXPECT_FALSE(u.filter_initialised);
}

// A person walking towards a low camera (2.5 m up, 10 deg down: a biker passing close to the
// drone) until the feet leave the image at its bottom edge, then the head too. While the box
// is cut by the border its bottom is not the footprint, and ray-cast to the ground it stays
// where the image ends (about 3.5 m out). With `measurement_border_px` the cut boxes are
// flagged and not used, and the filter coasts on its motion model; without, they hold the
// estimate at the image's edge while the person walks on.
double worstErrorLeavingTheImage(double border_px, int* clipped_frames) {
  const CameraModel cam = CameraModel::fromHorizontalFov(960, 540, 80 * M_PI / 180);
  auto det = std::make_shared<ProjectingDetector>(cam, 0, 5);
  det->pixel_noise = 0.0;
  det->clip_to_image = true;
  ActorLocalizerConfig cfg;
  cfg.tracker.backend = "none";
  cfg.measurement_border_px = border_px;
  ActorLocalizer loc(cfg, cam, det);
  GimbalAngles g;
  g.pitch_rad = 10 * M_PI / 180;
  const Eigen::Isometry3d T_W_C = cameraPose(bodyPose({0, 0, 2.5}, 0.0), g);
  det->T_W_C = T_W_C;
  const Eigen::Vector2d v(-1.5, 0.0);
  double worst = 0;
  *clipped_frames = 0;
  for (int k = 0; k <= 45; ++k) {  // x from 8 m to 1.25 m
    const double t = 0.1 * k;
    det->p_W = Eigen::Vector3d(8.0 + v.x() * t, 0.3, 0);
    const FrameResult r = loc.process(cv::Mat(cam.height_px, cam.width_px, CV_8UC3), t, T_W_C);
    if (r.measurement_clipped) {
      ++*clipped_frames;
      EXPECT_FALSE(r.ground) << k;
    }
    if (r.filter_initialised) {
      worst = std::max(worst, (r.state.position_W - det->p_W.head<2>()).norm());
    }
  }
  return worst;
}

TEST(ActorLocalizerTest, ABoxCutByTheImageBorderIsNotAFootprint) {
  int clipped_on = 0, clipped_off = 0;
  const double with_rule = worstErrorLeavingTheImage(2.0, &clipped_on);
  const double without = worstErrorLeavingTheImage(0.0, &clipped_off);
  EXPECT_GT(clipped_on, 10);
  EXPECT_EQ(clipped_off, 0);
  EXPECT_LT(with_rule, 0.3);
  EXPECT_GT(without, 2 * with_rule);
  std::printf(
      "[border] worst position error: %.3f m with the rule "
      "(%d cut frames), %.3f m without\n",
      with_rule, clipped_on, without);
}

}  // namespace
// A car driving at 5 m/s along +x is seen for 2 s, then unseen for 1.5 s while it turns onto
// +y, then seen again about 10 m from the straight-line forecast. The filter's covariance alone
// gives a re-acquisition gate of a few metres and the car is refused, frame after frame;
// with `reacquire_reach_fraction` the gate has grown with the 7.5 m it travelled unseen and
// the first frame it is seen again re-acquires it.
int framesRefusedAfterATurnUnseen(double reach_fraction) {
  const CameraModel cam = CameraModel::fromHorizontalFov(640, 480, 90 * M_PI / 180);
  auto det = std::make_shared<ProjectingDetector>(cam, 2, 11);
  det->height_m = 1.5;
  det->pixel_noise = 0.5;
  ActorLocalizerConfig cfg;
  cfg.tracker.backend = "none";
  cfg.reacquire_reach_fraction = reach_fraction;
  ActorLocalizer loc(cfg, cam, det);
  GimbalAngles g;
  g.pitch_rad = 0.7;
  const Eigen::Isometry3d T = cameraPose(bodyPose({0, 0, 20}, 0.0), g);
  det->T_W_C = T;
  const cv::Mat frame(cam.height_px, cam.width_px, CV_8UC3, cv::Scalar(0, 0, 0));
  const double dt = 0.1;
  int refused = 0;
  for (int k = 0; k <= 45; ++k) {
    const double t = k * dt;
    det->visible = t < 2.0 - 1e-9 || t > 3.5 - 1e-9;
    det->p_W =
        t <= 2.0 ? Eigen::Vector3d(15 + 5 * t, -5, 0) : Eigen::Vector3d(25, -5 + 5 * (t - 2.0), 0);
    const FrameResult r = loc.process(frame, t, T);
    if (t < 2.0 - 1e-9) {
      EXPECT_TRUE(r.track.valid) << t;
    }
    if (det->visible && t > 3.5 - 1e-9 && !r.track.valid) ++refused;
  }
  return refused;
}

TEST(ActorLocalizerTest, AnActorThatTurnedUnseenIsFoundAgainWithTheReachGate) {
  EXPECT_EQ(framesRefusedAfterATurnUnseen(0.5), 0);
  EXPECT_GE(framesRefusedAfterATurnUnseen(0.0), 3);
}

}  // namespace cinepilot::vision
