#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/sim/camera_simulator.hpp"

using namespace cinepilot;
using namespace cinepilot::sim;

namespace {

Scenario scene() {
  return parseScenario(R"(
world:
  obstacles:
    - {type: box, min: [30, -10, 0], max: [40, 10, 8]}
    - {type: wire, from: [-20, 15, 6], to: [20, 15, 6], radius: 0.05}
  random_trees: {count: 40, region: [-60, -60, 60, 60]}
actor: {path: [[-20, 0], [20, 0]]}
drone: {start: [0, 8, 4]}
)");
}

ActorState actorAt(const Eigen::Vector3d& p, double yaw) {
  ActorState a;
  a.position_W = p;
  a.yaw_rad = yaw;
  return a;
}

CameraModel camera() { return CameraModel::fromHorizontalFov(960, 540, 80 * M_PI / 180); }

}  // namespace

TEST(Camera, TruthBoxContainsProjectedCentre) {
  const World w(scene());
  CameraSimulator cam(camera(), w);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  int with_box = 0;
  for (int i = 0; i < 200; ++i) {
    const ActorState a = actorAt({10 * u(rng), 3 * u(rng), 1.0}, M_PI * u(rng));
    const Eigen::Vector3d eye = a.position_W + Eigen::Vector3d(8 * u(rng), 8 + 4 * u(rng), 3 + 2 * u(rng));
    // Aim roughly at the actor, with an offset so some boxes touch the border.
    const Eigen::Isometry3d T = CameraSimulator::lookAt(eye, a.position_W + Eigen::Vector3d(3 * u(rng), 3 * u(rng), u(rng)));
    for (ActorKind kind : {ActorKind::kPerson, ActorKind::kBicycle, ActorKind::kCar}) {
      ActorState ak = a;
      if (kind == ActorKind::kCar) ak.position_W.z() = 0.75;
      const CameraTruth t = cam.computeTruth(T, ak, kind);
      ASSERT_TRUE(t.centre_px.has_value());
      const Eigen::Vector2d c = *t.centre_px;
      if (!camera().inImage(c)) continue;
      ASSERT_TRUE(t.box_px.has_value());
      ++with_box;
      EXPECT_TRUE(t.box_px->contains(cv::Point2d(c.x(), c.y())) ||
                  (std::abs(c.x() - t.box_px->x) < 1e-9 || std::abs(c.y() - t.box_px->y) < 1e-9));
      EXPECT_GT(t.box_px->area(), 4.0);
    }
  }
  EXPECT_GT(with_box, 300);
}

TEST(Camera, RenderedFrameShowsTheActorInsideItsBox) {
  const World w(scene());
  CameraSimulator::Config cfg;
  cfg.pixel_noise = 0;
  // The procedural figure (the photo actor, with its ground shadow outside the box, is
  // checked in photo_actor_test.cpp).
  cfg.photo_actor = false;
  CameraSimulator cam(camera(), w, cfg);
  const ActorState a = actorAt({0, 0, 1}, 0.0);
  const Eigen::Isometry3d T = CameraSimulator::lookAt({0, 8, 3.7}, a.position_W);
  const CameraFrame f = cam.render(T, a, ActorKind::kPerson, 2.0);
  ASSERT_EQ(f.bgr.type(), CV_8UC3);
  ASSERT_EQ(f.bgr.cols, 960);
  ASSERT_EQ(f.bgr.rows, 540);
  EXPECT_DOUBLE_EQ(f.timestamp, 2.0);
  cv::Scalar mean, stddev;
  cv::meanStdDev(f.bgr, mean, stddev);
  EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 30.0);  // sky, grass, trees: not a flat image
  ASSERT_TRUE(f.truth.box_px.has_value());
  EXPECT_TRUE(f.truth.line_of_sight_clear);
  EXPECT_TRUE(f.truth.detectable);
  // Same view without the actor (it is moved far behind the camera): the difference is the
  // figure and lies inside the truth box.
  const CameraFrame empty = cam.render(T, actorAt({0, 200, 1}, 0.0), ActorKind::kPerson, 2.0);
  EXPECT_FALSE(empty.truth.box_px.has_value());
  cv::Mat diff;
  cv::absdiff(f.bgr, empty.bgr, diff);
  cv::Mat grey;
  cv::cvtColor(diff, grey, cv::COLOR_BGR2GRAY);
  const double total = cv::sum(grey)[0];
  cv::Rect inner = cv::Rect(*f.truth.box_px);
  inner.x -= 1;
  inner.y -= 1;
  inner.width += 3;
  inner.height += 3;
  const double inside = cv::sum(grey(inner & cv::Rect(0, 0, 960, 540)))[0];
  EXPECT_GT(total, 1000.0);
  EXPECT_GT(inside / total, 0.98);
  // The figure fills a good part of its box (it is drawn where the box says).
  const int changed = cv::countNonZero(grey(inner & cv::Rect(0, 0, 960, 540)) > 10);
  EXPECT_GT(changed, 0.3 * f.truth.box_px->area());
  // Texture for a tracker: the actor's pixels are not uniform.
  cv::meanStdDev(f.bgr(inner & cv::Rect(0, 0, 960, 540)), mean, stddev);
  EXPECT_GT(stddev[2], 25.0);
}

TEST(Camera, DeterministicAndNoisy) {
  const World w(scene());
  CameraSimulator a(camera(), w), b(camera(), w);
  const ActorState s = actorAt({0, 0, 1}, 0.5);
  const Eigen::Isometry3d T = CameraSimulator::lookAt({-5, 9, 4}, s.position_W);
  const CameraFrame fa = a.render(T, s, ActorKind::kBicycle, 0), fb = b.render(T, s, ActorKind::kBicycle, 0);
  EXPECT_EQ(cv::norm(fa.bgr, fb.bgr, cv::NORM_L1), 0.0);
  const CameraFrame fa2 = a.render(T, s, ActorKind::kBicycle, 0);
  EXPECT_GT(cv::norm(fa.bgr, fa2.bgr, cv::NORM_L1), 0.0);  // pixel noise changes per frame
}

TEST(Camera, HeadingIsRelativeToTheOpticalAxis) {
  const World w;
  CameraSimulator cam(camera(), w);
  // Camera at the origin looking along +y (psi_camera = pi/2).
  const Eigen::Isometry3d T = CameraSimulator::lookAt({0, 0, 1}, {0, 10, 1});
  EXPECT_NEAR(CameraSimulator::cameraYaw(T.linear()), M_PI / 2, 1e-12);
  for (double yaw : {0.0, 1.0, M_PI / 2, -2.5, 3.0}) {
    const CameraTruth t = cam.computeTruth(T, actorAt({0, 10, 1}, yaw), ActorKind::kPerson);
    EXPECT_NEAR(t.heading_image_rad, wrapAngle(yaw - M_PI / 2), 1e-12);
    EXPECT_NEAR(t.distance_m, 10.0, 1e-12);
  }
  // Looking straight down: the yaw of the image-up axis.
  const Eigen::Isometry3d down = CameraSimulator::lookAt({0, 0, 10}, {0, 0, 0});
  EXPECT_TRUE(std::isfinite(CameraSimulator::cameraYaw(down.linear())));
  // Through the frames.hpp chain: body yaw 0.7, gimbal yaw 0.2, pitch down 0.3 -> psi 0.9.
  const Eigen::Isometry3d T2 = cameraPose(bodyPose({1, 2, 5}, 0.7), GimbalAngles{0.2, 0.3, 0.0});
  EXPECT_NEAR(CameraSimulator::cameraYaw(T2.linear()), 0.9, 1e-12);
}

TEST(Camera, OcclusionAndOffScreen) {
  Scenario s = scene();
  s.world.random_trees.reset();
  s.world.obstacles.resize(s.world.obstacles.size() + 1);
  s.world.obstacles.back().kind = ObstacleKind::kBox;
  s.world.obstacles.back().shape = Box{Eigen::Vector3d(-1, 3, 0), Eigen::Vector3d(1, 4, 6)};
  const World w(s);
  CameraSimulator cam(camera(), w);
  const ActorState a = actorAt({0, 0, 1}, 0.0);
  const Eigen::Isometry3d T = CameraSimulator::lookAt({0, 8, 3}, a.position_W);
  const CameraTruth blocked = cam.computeTruth(T, a, ActorKind::kPerson);
  EXPECT_TRUE(blocked.box_px.has_value());  // in view ...
  EXPECT_FALSE(blocked.line_of_sight_clear);  // ... but behind the wall
  EXPECT_FALSE(blocked.detectable);
  EXPECT_LT(blocked.visible_fraction, 0.5);
  // Actor behind the camera.
  const Eigen::Isometry3d away = CameraSimulator::lookAt({0, 8, 3}, {0, 20, 3});
  const CameraTruth behind = cam.computeTruth(away, a, ActorKind::kPerson);
  EXPECT_FALSE(behind.box_px.has_value());
  EXPECT_FALSE(behind.centre_px.has_value());
}

TEST(Camera, RenderIsSafeForBadPoses) {
  const World w(scene());
  CameraSimulator cam(camera(), w);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation().x() = std::nan("");
  const CameraFrame f = cam.render(T, actorAt({0, 0, 1}, 0), ActorKind::kPerson, 0);
  EXPECT_EQ(f.bgr.cols, 960);
  EXPECT_FALSE(f.truth.box_px.has_value());
  // Inside a canopy or under the ground: still a frame, no crash.
  const CameraFrame g = cam.render(CameraSimulator::lookAt({0, 8, -2}, {0, 0, 1}), actorAt({0, 0, 1}, 0), ActorKind::kCar, 0);
  EXPECT_EQ(g.bgr.rows, 540);
  CameraModel distorted = camera();
  distorted.distortion(0) = 0.1;
  EXPECT_THROW(CameraSimulator(distorted, w), std::invalid_argument);
}

TEST(Camera, ActorCropsForHeadingDatasets) {
  std::mt19937_64 rng(8);
  const ActorCrop front = CameraSimulator::renderActorCrop(ActorKind::kPerson, M_PI, 0.3, 8.0, 64, rng);
  const ActorCrop back = CameraSimulator::renderActorCrop(ActorKind::kPerson, 0.0, 0.3, 8.0, 64, rng);
  ASSERT_EQ(front.bgr.cols, 64);
  ASSERT_EQ(front.bgr.rows, 64);
  EXPECT_NEAR(std::abs(front.heading_image_rad), M_PI, 1e-9);
  EXPECT_NEAR(back.heading_image_rad, 0.0, 1e-9);
  for (double h : {-2.0, -0.5, 1.3, 2.9}) {
    const ActorCrop c = CameraSimulator::renderActorCrop(ActorKind::kBicycle, h, 0.4, 10.0, 48, rng);
    EXPECT_NEAR(c.heading_image_rad, h, 1e-9);
    EXPECT_GT(c.box_px.width, 10);
  }
  // Front (red jersey) and back (yellow jersey, green backpack) look different: share of
  // red-dominant pixels in the actor's box.
  auto red_share = [](const ActorCrop& c) {
    const cv::Rect box = cv::Rect(c.box_px) & cv::Rect(0, 0, c.bgr.cols, c.bgr.rows);
    int red = 0;
    for (int y = box.y; y < box.y + box.height; ++y)
      for (int x = box.x; x < box.x + box.width; ++x) {
        const cv::Vec3b p = c.bgr.at<cv::Vec3b>(y, x);
        red += (p[2] > p[1] + 60 && p[2] > p[0] + 60) ? 1 : 0;
      }
    return red / static_cast<double>(box.area());
  };
  EXPECT_GT(red_share(front), red_share(back) + 0.1);
  EXPECT_THROW(CameraSimulator::renderActorCrop(ActorKind::kPerson, 0, 0, 0.5, 64, rng), std::invalid_argument);
}

TEST(Camera, FullResolutionGroundMatchesSubsampled) {
  const World w(scene());
  CameraSimulator::Config full_cfg, half_cfg;
  full_cfg.pixel_noise = half_cfg.pixel_noise = 0;
  full_cfg.ground_subsample = 1;
  half_cfg.ground_subsample = 2;
  CameraSimulator full(camera(), w, full_cfg), half(camera(), w, half_cfg);
  const ActorState a = actorAt({0, 0, 1}, 0.3);
  const Eigen::Isometry3d T = CameraSimulator::lookAt({-4, 9, 5}, a.position_W);
  const CameraFrame f = full.render(T, a, ActorKind::kCar, 0), h = half.render(T, a, ActorKind::kCar, 0);
  // Same scene: the mean colour agrees closely, and most pixels are within a few grey levels
  // (edges of the 0.5 m tiles differ by the upscaling).
  const cv::Scalar mf = cv::mean(f.bgr), mh = cv::mean(h.bgr);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(mf[c], mh[c], 2.0);
  cv::Mat diff, grey;
  cv::absdiff(f.bgr, h.bgr, diff);
  cv::cvtColor(diff, grey, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(grey < 8), 0.8 * grey.total());
}
