// The photo-billboard actor of the camera simulator: manifest errors and the fallback, the
// truth box against the drawn pixels, and the real detector (NanoDet) on rendered frames.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/sim/camera_simulator.hpp"
#include "cinepilot/vision/dnn_detector.hpp"

using namespace cinepilot;
using namespace cinepilot::sim;
namespace fs = std::filesystem;

namespace {

// The cut-outs tools/setup.sh prepares (tests run in the source directory).
const std::string kAssets = std::string(CINEPILOT_SOURCE_DIR) + "/models/sim_assets";
const std::string kModel = std::string(CINEPILOT_SOURCE_DIR) + "/models/nanodet_m416_coco.onnx";

bool haveAssets() { return fs::is_regular_file(kAssets + "/actors.txt"); }

Scenario scene() {
  return parseScenario(R"(
world:
  obstacles:
    - {type: box, min: [30, -10, 0], max: [40, 10, 8]}
  random_trees: {count: 40, region: [-60, -60, 60, 60]}
actor: {path: [[-20, 0], [20, 0]]}
drone: {start: [0, 8, 4]}
)");
}

CameraModel camera() { return CameraModel::fromHorizontalFov(960, 540, 80 * M_PI / 180); }

ActorState actorAt(const Eigen::Vector3d& p, double yaw) {
  ActorState a;
  a.position_W = p;
  a.yaw_rad = yaw;
  return a;
}

CameraSimulator::Config photoConfig(const std::string& dir = kAssets) {
  CameraSimulator::Config c;
  c.pixel_noise = 0;
  c.actor_assets_dir = dir;
  return c;
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() /
           ("cp_photo_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

}  // namespace

TEST(PhotoActor, MissingAssetsFallBackToTheFigureWithAReason) {
  const World w(scene());
  CameraSimulator cam(camera(), w, photoConfig("/nonexistent/sim_assets"));
  EXPECT_FALSE(cam.rendersPhotos(ActorKind::kPerson));
  EXPECT_NE(cam.photoStatus().find("/nonexistent/sim_assets/actors.txt"), std::string::npos)
      << cam.photoStatus();
  // Still a frame with the (procedural) actor and its box.
  const ActorState a = actorAt({0, 0, 1}, 0);
  const CameraFrame f =
      cam.render(CameraSimulator::lookAt({0, 8, 3}, a.position_W), a, ActorKind::kPerson, 0);
  ASSERT_TRUE(f.truth.box_px.has_value());
  EXPECT_GT(f.truth.box_px->area(), 100);
  // photo_actor off: no attempt, no reason.
  CameraSimulator::Config off = photoConfig("/nonexistent");
  off.photo_actor = false;
  CameraSimulator cam_off(camera(), w, off);
  EXPECT_FALSE(cam_off.rendersPhotos(ActorKind::kPerson));
  EXPECT_TRUE(cam_off.photoStatus().empty());
}

TEST(PhotoActor, BadManifestsAreRejectedWithTheLine) {
  const World w(scene());
  TempDir d;
  cv::Mat rgba(20, 10, CV_8UC4, cv::Scalar(10, 20, 30, 255)),
      rgb(20, 10, CV_8UC3, cv::Scalar::all(9));
  ASSERT_TRUE(cv::imwrite((d.path / "ok.png").string(), rgba));
  ASSERT_TRUE(cv::imwrite((d.path / "rgb.png").string(), rgb));
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"horse left 1.7 ok.png\n", "actors.txt:1: expected"},
      {"# c\nperson sideways 1.7 ok.png\n", "actors.txt:2: expected"},
      {"person left 0.01 ok.png\n", "height_m must be in"},
      {"person left 1.7 missing.png\n", "cannot read"},
      {"person left 1.7 rgb.png\n", "is not an RGBA image"},
      {"bicycle left 1.0 ok.png 1.5\n", "anchor_x must be in"},
      {"# only comments\n", "lists no cut-outs"},
  };
  for (const auto& [text, expected] : cases) {
    std::ofstream(d.path / "actors.txt") << text;
    CameraSimulator cam(camera(), w, photoConfig(d.path.string()));
    EXPECT_FALSE(cam.rendersPhotos(ActorKind::kPerson)) << text;
    EXPECT_NE(cam.photoStatus().find(expected), std::string::npos)
        << text << " -> " << cam.photoStatus();
  }
  // A good manifest with a person only: persons from photos, cars still procedural.
  std::ofstream(d.path / "actors.txt") << "person left 1.7 ok.png\n";
  CameraSimulator cam(camera(), w, photoConfig(d.path.string()));
  EXPECT_TRUE(cam.photoStatus().empty()) << cam.photoStatus();
  EXPECT_TRUE(cam.rendersPhotos(ActorKind::kPerson));
  EXPECT_FALSE(cam.rendersPhotos(ActorKind::kCar));
}

TEST(PhotoActor, TruthBoxIsTheDrawnCutout) {
  const World w(scene());
  TempDir d;
  // A synthetic cut-out: an opaque magenta rectangle filling the image (so the drawn extent
  // is exactly the billboard's quad), 1.8 m tall.
  cv::Mat rgba(90, 30, CV_8UC4, cv::Scalar(255, 0, 255, 255));
  ASSERT_TRUE(cv::imwrite((d.path / "m.png").string(), rgba));
  std::ofstream(d.path / "actors.txt") << "person left 1.8 m.png\nperson right 1.8 m.png\n"
                                       << "person front 1.8 m.png\nperson back 1.8 m.png\n";
  CameraSimulator cam(camera(), w, photoConfig(d.path.string()));
  ASSERT_TRUE(cam.rendersPhotos(ActorKind::kPerson)) << cam.photoStatus();
  for (double dist : {5.0, 12.0, 25.0}) {
    for (double tilt_deg : {5.0, 30.0, 55.0}) {
      const ActorState a = actorAt({2, 1, 1}, 0.7);
      const double el = tilt_deg * M_PI / 180;
      const Eigen::Vector3d eye =
          a.position_W +
          dist * Eigen::Vector3d(0.3 * std::cos(el), std::cos(el), std::sin(el)).normalized();
      const Eigen::Isometry3d T = CameraSimulator::lookAt(eye, a.position_W);
      const CameraFrame f = cam.render(T, a, ActorKind::kPerson, 0);
      ASSERT_TRUE(f.truth.box_px.has_value());
      // Magenta pixels (B and R high, G low): nothing else in the scene is magenta.
      cv::Mat mag;
      cv::inRange(f.bgr, cv::Scalar(150, 0, 150), cv::Scalar(255, 90, 255), mag);
      const cv::Rect drawn = cv::boundingRect(mag);
      const cv::Rect2d& b = *f.truth.box_px;
      SCOPED_TRACE(testing::Message() << "distance " << dist << " tilt " << tilt_deg << " box " << b
                                      << " drawn " << drawn);
      ASSERT_GT(drawn.area(), 0);
      EXPECT_NEAR(drawn.x, b.x, 1.5);
      EXPECT_NEAR(drawn.y, b.y, 1.5);
      EXPECT_NEAR(drawn.x + drawn.width, b.x + b.width, 1.5);
      EXPECT_NEAR(drawn.y + drawn.height, b.y + b.height, 1.5);
      // Scaled for the distance: 1.8 m tall seen from `dist` (foreshortened by the tilt).
      const double expected_h = camera().fy_px * 1.8 * std::cos(el) / dist;
      EXPECT_NEAR(b.height, expected_h, 0.25 * expected_h);
    }
  }
}

TEST(PhotoActor, ViewFollowsTheHeadingAndMirrors) {
  const World w(scene());
  TempDir d;
  // One side view: left half red, right half blue, of a person walking to the image's left.
  cv::Mat rgba(90, 40, CV_8UC4, cv::Scalar(255, 0, 0, 255));
  rgba(cv::Rect(0, 0, 20, 90)).setTo(cv::Scalar(0, 0, 255, 255));
  ASSERT_TRUE(cv::imwrite((d.path / "a.png").string(), rgba));
  std::ofstream(d.path / "actors.txt") << "person left 1.8 a.png\nbicycle left 1.0 a.png 0.7\n";
  CameraSimulator cam(camera(), w, photoConfig(d.path.string()));
  ASSERT_TRUE(cam.rendersPhotos(ActorKind::kPerson)) << cam.photoStatus();
  const ActorState base = actorAt({0, 0, 1}, 0);
  const Eigen::Isometry3d T = CameraSimulator::lookAt({0, 8, 2.5}, base.position_W);
  const double bearing = std::atan2(-8.0, 0.0);  // from the eye to the actor
  auto render = [&](double rel, ActorKind kind) {
    ActorState a = base;
    a.yaw_rad = wrapAngle(bearing + rel);
    return cam.render(T, a, kind, 0);
  };
  // Red (BGR 0,0,255) on the left when it moves left; mirrored when it moves right.
  auto left_half_red = [](const CameraFrame& f) {
    const cv::Rect b(*f.truth.box_px);
    const cv::Scalar m =
        cv::mean(f.bgr(cv::Rect(b.x + 2, b.y + b.height / 4, b.width / 2 - 4, b.height / 2)));
    return m[2] > 150 && m[0] < 100;
  };
  const CameraFrame moving_left = render(M_PI / 2, ActorKind::kPerson);
  const CameraFrame moving_right = render(-M_PI / 2, ActorKind::kPerson);
  ASSERT_TRUE(moving_left.truth.box_px && moving_right.truth.box_px);
  EXPECT_TRUE(left_half_red(moving_left));
  EXPECT_FALSE(left_half_red(moving_right));
  EXPECT_NEAR(moving_left.truth.box_px->width, moving_right.truth.box_px->width, 1.0);
  // No back view: the side view stands in, narrowed as a body seen end-on.
  const CameraFrame away = render(0, ActorKind::kPerson);
  ASSERT_TRUE(away.truth.box_px);
  EXPECT_LT(away.truth.box_px->width, 0.5 * moving_left.truth.box_px->width);
  // A bicycle seen end-on is narrower than seen from the side; the rider stands on it.
  const CameraTruth side = render(M_PI / 2, ActorKind::kBicycle).truth;
  const CameraTruth end_on = render(0.2, ActorKind::kBicycle).truth;
  ASSERT_TRUE(side.box_px && end_on.box_px);
  EXPECT_LT(end_on.box_px->width, 0.6 * side.box_px->width);
  EXPECT_GT(side.box_px->height,
            1.5 * camera().fy_px * 1.0 / 8.5);  // rider (1.8 m) above a 1 m bicycle
}

// The real network on rendered frames: the point of the photo actor.
TEST(PhotoActor, RealDetectorFindsTheRenderedActor) {
  if (!haveAssets()) GTEST_SKIP() << "photo cut-outs missing: run bash tools/setup.sh";
  if (!fs::is_regular_file(kModel))
    GTEST_SKIP() << "detector model missing: run bash tools/models/fetch_models.sh";
  const World w(scene());
  CameraSimulator::Config cfg = photoConfig();
  cfg.pixel_noise = 2;
  CameraSimulator cam(camera(), w, cfg);
  vision::DnnDetectorConfig dc;
  dc.model_path = kModel;
  vision::DnnDetector det(dc);
  for (ActorKind kind : {ActorKind::kPerson, ActorKind::kBicycle}) {
    int frames = 0, hits = 0;
    for (double dist : {6.0, 10.0, 16.0})
      for (double tilt_deg : {15.0, 30.0})
        for (int h = 0; h < 4; ++h) {
          ActorState a = actorAt({-10.0 + 3 * frames, 0, 1}, 0);
          const double el = tilt_deg * M_PI / 180, bearing = -M_PI / 2 + 0.3 * h;
          const Eigen::Vector3d eye =
              a.position_W - dist * Eigen::Vector3d(std::cos(el) * std::cos(bearing),
                                                    std::cos(el) * std::sin(bearing),
                                                    -std::sin(el));
          a.yaw_rad = wrapAngle(bearing + M_PI / 4 + h * M_PI / 2);
          const CameraFrame f = cam.render(CameraSimulator::lookAt(eye, a.position_W), a, kind, 0);
          if (!f.truth.detectable) continue;
          ++frames;
          for (const vision::Detection& d : det.detect(f.bgr))
            if (vision::iou(d.box_px, *f.truth.box_px) >= 0.3) {
              ++hits;
              break;
            }
        }
    SCOPED_TRACE(kind == ActorKind::kPerson ? "person" : "bicycle");
    ASSERT_GE(frames, 12);  // some views are blocked by trees
    EXPECT_GE(hits, 0.75 * frames) << hits << " / " << frames;
  }
}
