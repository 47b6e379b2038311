// GroundProjector: synthetic cameras with known geometry, exact to 1e-6.
#include <cmath>

#include <gtest/gtest.h>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/vision/ground_projector.hpp"

namespace cinepilot::vision {
namespace {

CameraModel camera() { return CameraModel::fromHorizontalFov(640, 480, 90 * M_PI / 180); }

Eigen::Isometry3d pose(const Eigen::Vector3d& p, double body_yaw, double gimbal_yaw, double pitch) {
  GimbalAngles g;
  g.yaw_rad = gimbal_yaw;
  g.pitch_rad = pitch;
  return cameraPose(bodyPose(p, body_yaw), g);
}

TEST(GroundProjectorTest, StraightDownHitsBelowAndOffsetsScaleWithHeight) {
  const CameraModel cam = camera();  // fx = 320
  GroundProjector gp(cam);
  const auto T = pose({2, 3, 10}, 0, 0, M_PI / 2);
  const auto c = gp.project({cam.cx_px, cam.cy_px}, T);
  ASSERT_TRUE(c);
  EXPECT_NEAR(c->p_W.x(), 2, 1e-6);
  EXPECT_NEAR(c->p_W.y(), 3, 1e-6);
  EXPECT_NEAR(c->p_W.z(), 0, 1e-9);
  EXPECT_NEAR(c->range_m, 10, 1e-6);
  EXPECT_NEAR(c->depression_rad, M_PI / 2, 1e-6);
  // Half a focal length to the right: image right is -y_W at yaw 0 looking down -> 5 m.
  const auto r = gp.project({cam.cx_px + 0.5 * cam.fx_px, cam.cy_px}, T);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->p_W.x(), 2, 1e-6);
  EXPECT_NEAR(r->p_W.y(), 3 - 5, 1e-6);
  // Image down is -x_W (the top of the image faces the body's forward +x).
  const auto d = gp.project({cam.cx_px, cam.cy_px + 0.25 * cam.fy_px}, T);
  ASSERT_TRUE(d);
  EXPECT_NEAR(d->p_W.x(), 2 - 2.5, 1e-6);
  EXPECT_NEAR(d->p_W.y(), 3, 1e-6);
}

TEST(GroundProjectorTest, ObliqueCameraWithYaw) {
  const CameraModel cam = camera();
  GroundProjectorConfig cfg;
  cfg.ground_z_m = 1.5;
  GroundProjector gp(cam, cfg);
  const double pitch = 30 * M_PI / 180, yaw = 0.4 + 0.3;
  const auto T = pose({1, -2, 11.5}, 0.4, 0.3, pitch);
  const auto hit = gp.project({cam.cx_px, cam.cy_px}, T);
  ASSERT_TRUE(hit);
  const double dist = 10 / std::tan(pitch);  // horizontal distance to the hit
  EXPECT_NEAR(hit->p_W.x(), 1 + dist * std::cos(yaw), 1e-6);
  EXPECT_NEAR(hit->p_W.y(), -2 + dist * std::sin(yaw), 1e-6);
  EXPECT_NEAR(hit->p_W.z(), 1.5, 1e-9);
  EXPECT_NEAR(hit->range_m, 10 / std::sin(pitch), 1e-6);
  EXPECT_NEAR(hit->depression_rad, pitch, 1e-9);
  // The image row of angle alpha below the axis meets the ground at h / tan(pitch + alpha).
  const double alpha = 10 * M_PI / 180;
  const auto lower = gp.project({cam.cx_px, cam.cy_px + cam.fy_px * std::tan(alpha)}, T);
  ASSERT_TRUE(lower);
  const double dist2 = 10 / std::tan(pitch + alpha);
  EXPECT_NEAR((lower->p_W.head<2>() - Eigen::Vector2d(1, -2)).norm(), dist2, 1e-6);
}

TEST(GroundProjectorTest, RaysAtOrAboveTheHorizonAndFarHitsAreRejected) {
  const CameraModel cam = camera();
  GroundProjectorConfig cfg;
  cfg.max_range_m = 100;
  cfg.min_depression_rad = 0.0;
  GroundProjector gp(cam, cfg);
  const auto T = pose({0, 0, 10}, 0, 0, 0);  // level camera
  EXPECT_FALSE(gp.project({cam.cx_px, cam.cy_px}, T));            // horizontal ray
  EXPECT_FALSE(gp.project({cam.cx_px, cam.cy_px - 50}, T));       // above the horizon
  EXPECT_FALSE(gp.project({cam.cx_px, cam.cy_px + 20}, T));       // hits at ~160 m > max range
  const auto near = gp.project({cam.cx_px, cam.cy_px + 100}, T);  // 10 * 320 / 100 = 32 m
  ASSERT_TRUE(near);
  EXPECT_NEAR(near->p_W.x(), 32, 1e-6);
  // min_depression rejects grazing rays even within range.
  cfg.min_depression_rad = 0.5;
  GroundProjector strict(cam, cfg);
  EXPECT_FALSE(strict.project({cam.cx_px, cam.cy_px + 100}, T));
  // Camera below the ground plane, NaN pixel, NaN pose.
  EXPECT_FALSE(gp.project({cam.cx_px, cam.cy_px + 100}, pose({0, 0, -1}, 0, 0, 0.3)));
  EXPECT_FALSE(gp.project({std::nan(""), 1.0}, T));
  Eigen::Isometry3d bad = T;
  bad.translation().x() = std::nan("");
  EXPECT_FALSE(gp.project({cam.cx_px, cam.cy_px + 100}, bad));
  EXPECT_FALSE(gp.projectBox(cv::Rect2d(0, 0, 0, 10), T));
}

TEST(GroundProjectorTest, DistortedPixelsRoundTrip) {
  CameraModel cam = camera();
  cam.distortion << -0.25, 0.08, 0.001, -0.0005, -0.01;
  GroundProjector gp(cam);
  const auto T = pose({0, 0, 12}, 0.2, -0.1, 40 * M_PI / 180);
  for (const Eigen::Vector3d& p_W : {Eigen::Vector3d(12, 4, 0), Eigen::Vector3d(9, -3, 0),
                                    Eigen::Vector3d(20, 9, 0)}) {
    const auto px = cam.project(T.inverse() * p_W);
    ASSERT_TRUE(px);
    ASSERT_TRUE(cam.inImage(*px));
    const auto hit = gp.project(*px, T);
    ASSERT_TRUE(hit);
    EXPECT_NEAR((hit->p_W - p_W).norm(), 0, 1e-6);
  }
}

TEST(GroundProjectorTest, BoxBottomCentreAndMapHeight) {
  const CameraModel cam = camera();
  const auto T = pose({0, 0, 10}, 0, 0, M_PI / 2);
  GroundProjector flat(cam);
  // A box whose bottom-centre is the principal point.
  const auto hit = flat.projectBox(cv::Rect2d(cam.cx_px - 10, cam.cy_px - 40, 20, 40), T);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->p_W.head<2>().norm(), 0, 1e-6);
  // Sloped map ground z = 0.2 x + 1: the hit lies on both the ray and the ground.
  GroundProjectorConfig cfg;
  cfg.ground_height_fn = [](double x, double) { return std::optional<double>(0.2 * x + 1); };
  GroundProjector sloped(cam, cfg);
  const auto T2 = pose({0, 0, 10}, 0, 0, 35 * M_PI / 180);
  const Eigen::Vector2d px(cam.cx_px + 30, cam.cy_px + 40);
  const auto h = sloped.project(px, T2);
  ASSERT_TRUE(h);
  EXPECT_NEAR(h->p_W.z(), 0.2 * h->p_W.x() + 1, 1e-6);
  const Eigen::Vector3d ray = (h->p_W - T2.translation()).normalized();
  EXPECT_NEAR((ray - h->ray_W).norm(), 0, 1e-9);
  EXPECT_NEAR((h->p_W - T2.translation()).norm(), h->range_m, 1e-9);
  // Where the map does not know the ground the plane is used.
  cfg.ground_height_fn = [](double, double) { return std::optional<double>(); };
  GroundProjector unknown(cam, cfg);
  const auto u = unknown.project(px, T2);
  const auto f = flat.project(px, T2);
  ASSERT_TRUE(u && f);
  EXPECT_NEAR((u->p_W - f->p_W).norm(), 0, 1e-6);
}

TEST(GroundProjectorTest, CameraYawAndImageHeading) {
  const auto T = pose({0, 0, 10}, 0.7, 0.2, 0.3);
  EXPECT_NEAR(GroundProjector::cameraYaw(T), 0.9, 1e-12);
  EXPECT_NEAR(GroundProjector::imageHeadingToWorldYaw(0.3, T), 1.2, 1e-12);
  EXPECT_NEAR(GroundProjector::imageHeadingToWorldYaw(3.0, T), wrapAngle(3.9), 1e-12);
  EXPECT_NEAR(GroundProjector::worldYawToImageHeading(1.2, T), 0.3, 1e-12);
  // Straight down: the image "up" direction (-y_C) is the body's forward.
  const auto Td = pose({0, 0, 10}, -1.0, 0, M_PI / 2);
  EXPECT_NEAR(GroundProjector::cameraYaw(Td), -1.0, 1e-9);
}

TEST(GroundProjectorTest, RejectsBadConfig) {
  GroundProjectorConfig cfg;
  cfg.max_range_m = 0;
  EXPECT_THROW(GroundProjector(camera(), cfg), std::invalid_argument);
  CameraModel cam = camera();
  cam.fx_px = 0;
  EXPECT_THROW(GroundProjector{cam}, std::invalid_argument);
}

}  // namespace
}  // namespace cinepilot::vision
