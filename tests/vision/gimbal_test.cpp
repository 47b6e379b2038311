// GimbalController: closed loop against the real projection model.
#include <cmath>

#include <gtest/gtest.h>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/vision/gimbal_controller.hpp"

namespace cinepilot::vision {
namespace {

CameraModel camera() { return CameraModel::fromHorizontalFov(960, 540, 80 * M_PI / 180); }

std::optional<Eigen::Vector2d> pixelOf(const Eigen::Vector3d& p_W, const Eigen::Isometry3d& T_W_B,
                                       const GimbalAngles& g, const CameraModel& cam) {
  return cam.project(cameraPose(T_W_B, g).inverse() * p_W);
}

TEST(GimbalControllerTest, ConvergesToDesiredScreenPositionWithinRateLimits) {
  const CameraModel cam = camera();
  GimbalControllerConfig cfg;
  cfg.max_rate_radps = 1.0;
  GimbalController ctl(cfg);
  const Eigen::Isometry3d T_W_B = bodyPose({0, 0, 10}, 0.3);
  const Eigen::Vector3d actor(20, 8, 0.9);  // ahead-left and below
  GimbalAngles g;
  g.pitch_rad = 0.2;
  g.yaw_rad = 0.5;  // starts off: the actor is visible but off-centre
  const double dt = 0.02;
  double max_rate = 0;
  for (int k = 0; k < 250; ++k) {
    const auto px = pixelOf(actor, T_W_B, g, cam);
    ASSERT_TRUE(px);
    const GimbalCommand cmd = ctl.update(px, cam, g, dt);
    max_rate = std::max(max_rate, cmd.rate_radps.cwiseAbs().maxCoeff());
    EXPECT_LE(std::abs(cmd.angles.yaw_rad - g.yaw_rad), cfg.max_rate_radps * dt + 1e-12);
    g = cmd.angles;
  }
  EXPECT_LE(max_rate, cfg.max_rate_radps + 1e-12);
  const auto px = pixelOf(actor, T_W_B, g, cam);
  ASSERT_TRUE(px);
  EXPECT_NEAR(px->x(), 0.5 * cam.width_px, 2.0);
  EXPECT_NEAR(px->y(), 0.5 * cam.height_px, 2.0);
  // Expected angles: the line of sight to the actor.
  const Eigen::Vector3d d = actor - T_W_B.translation();
  EXPECT_NEAR(wrapAngle(g.yaw_rad + 0.3 - std::atan2(d.y(), d.x())), 0, 0.01);
  EXPECT_NEAR(g.pitch_rad, std::atan2(-d.z(), d.head<2>().norm()), 0.01);
}

TEST(GimbalControllerTest, SignsAndOffCentreTarget) {
  const CameraModel cam = camera();
  GimbalControllerConfig cfg;
  cfg.desired_u = 1.0 / 3.0;  // rule-of-thirds framing
  GimbalController ctl(cfg);
  GimbalAngles g;
  // Right of the desired point -> yaw rate negative; below -> pitch rate positive (look down).
  const GimbalCommand c = ctl.update(Eigen::Vector2d(700, 400), cam, g, 0.05);
  EXPECT_LT(c.rate_radps(0), 0);
  EXPECT_GT(c.rate_radps(1), 0);
  EXPECT_LT(c.error_rad(0), 0);
  // Acceleration limit: first step's rate is at most max_accel * dt.
  EXPECT_LE(c.rate_radps.cwiseAbs().maxCoeff(), cfg.max_accel_radps2 * 0.05 + 1e-12);
  // At the desired point (deadband) the commanded rate relaxes to zero.
  GimbalController ctl2(cfg);
  const Eigen::Vector2d at(cam.width_px / 3.0, cam.height_px / 2.0);
  const GimbalCommand c2 = ctl2.update(at, cam, g, 0.05);
  EXPECT_DOUBLE_EQ(c2.rate_radps.norm(), 0);
}

TEST(GimbalControllerTest, LostTargetDecaysAndLimitsHold) {
  const CameraModel cam = camera();
  GimbalControllerConfig cfg;
  GimbalController ctl(cfg);
  GimbalAngles g;
  GimbalCommand c;
  for (int k = 0; k < 20; ++k) {
    c = ctl.update(Eigen::Vector2d(900, 500), cam, g, 0.02);
    g = c.angles;
  }
  const double rate = c.rate_radps.norm();
  EXPECT_GT(rate, 0.1);
  for (int k = 0; k < 100; ++k) {
    c = ctl.update(std::nullopt, cam, g, 0.02);
    g = c.angles;
  }
  EXPECT_DOUBLE_EQ(c.rate_radps.norm(), 0);
  // Pitch limit: a target far below saturates at max_pitch.
  GimbalController down(cfg);
  GimbalAngles h;
  h.pitch_rad = 1.5;
  for (int k = 0; k < 50; ++k) h = down.update(Eigen::Vector2d(480, 539), cam, h, 0.05).angles;
  EXPECT_LE(h.pitch_rad, cfg.max_pitch_rad + 1e-12);
  // Bad dt and NaN input leave the angles unchanged.
  const GimbalCommand same = ctl.update(Eigen::Vector2d(1, 1), cam, g, 0.0);
  EXPECT_EQ(same.angles.yaw_rad, g.yaw_rad);
  const GimbalCommand nan = ctl.update(Eigen::Vector2d(std::nan(""), 1), cam, g, 0.02);
  EXPECT_TRUE(std::isfinite(nan.angles.yaw_rad));
  cfg.max_rate_radps = 0;
  EXPECT_THROW(GimbalController{cfg}, std::invalid_argument);
}

}  // namespace
// The search sweep for a lost actor: straight at the estimate until search_after_s, then a
// continuous yaw sweep of +-amplitude around its bearing (both extremes reached within a
// period, never beyond, steps bounded by the peak rate), looking at the ground at least
// search_min_range_m away; amplitude 0 keeps staring at the estimate.
TEST(GimbalSearchTest, SweepsAroundTheEstimateAfterTheDelay) {
  GimbalControllerConfig cfg;
  cfg.search_after_s = 1.0;
  cfg.search_amplitude_rad = 1.0;
  cfg.search_period_s = 5.0;
  cfg.search_min_range_m = 12.0;
  const Eigen::Vector3d cam(0, 0, 5);
  const Eigen::Vector3d est(4, 3, 1);  // 5 m away, bearing atan2(3, 4)
  const double body_yaw = 0.4;
  const GimbalAngles stare = gimbalPointingAt(cam, est, body_yaw);
  for (double t : {0.0, 0.5, 1.0}) {
    const GimbalAngles g = searchPointing(cfg, cam, est, t, body_yaw);
    EXPECT_NEAR(g.yaw_rad, stare.yaw_rad, 1e-12) << t;
    EXPECT_NEAR(g.pitch_rad, stare.pitch_rad, 1e-12) << t;
  }
  double lo = 0, hi = 0, prev = stare.yaw_rad;
  const double dt = 1.0 / 15;
  for (double t = 1.0 + dt; t < 6.0; t += dt) {
    const GimbalAngles g = searchPointing(cfg, cam, est, t, body_yaw);
    const double off = wrapAngle(g.yaw_rad - stare.yaw_rad);
    lo = std::min(lo, off);
    hi = std::max(hi, off);
    EXPECT_LE(std::abs(wrapAngle(g.yaw_rad - prev)), 1.0 * 2 * M_PI / 5.0 * dt + 1e-9) << t;
    prev = g.yaw_rad;
    // At least 12 m away on the ground plane of the estimate: 4 m below the camera.
    EXPECT_NEAR(g.pitch_rad, std::atan2(4.0, 12.0), 1e-9) << t;
  }
  EXPECT_NEAR(hi, 1.0, 1e-2);
  EXPECT_NEAR(lo, -1.0, 1e-2);
  cfg.search_amplitude_rad = 0;
  const GimbalAngles off = searchPointing(cfg, cam, est, 3.0, body_yaw);
  EXPECT_NEAR(off.yaw_rad, stare.yaw_rad, 1e-12);
  GimbalControllerConfig bad;
  bad.search_amplitude_rad = 4.0;
  EXPECT_THROW(GimbalController{bad}, std::invalid_argument);
}

}  // namespace cinepilot::vision
