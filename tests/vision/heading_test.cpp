// Heading estimators: the velocity estimator, and the trained CNN on held-out crops rendered by
// the simulator (a seed the training set did not use) and on a full rendered frame.
#include <cmath>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/sim/camera_simulator.hpp"
#include "cinepilot/sim/scenario.hpp"
#include "cinepilot/sim/simulated_detector.hpp"
#include "cinepilot/vision/actor_localizer.hpp"
#include "cinepilot/sim/world.hpp"
#include "cinepilot/vision/ground_projector.hpp"
#include "cinepilot/vision/heading_estimator.hpp"
#include "test_data.hpp"

namespace cinepilot::vision {
namespace {

std::string headingModel() { return test::sourceDir() + "/tools/heading/heading_cnn.onnx"; }

double absAngleDeg(double a) { return std::abs(wrapAngle(a)) * 180 / M_PI; }

TEST(VelocityHeadingTest, DirectionAndSigmaFromVelocity) {
  VelocityHeadingEstimator est;
  HeadingInput in;
  in.velocity_W_mps = Eigen::Vector2d(0, 2);
  in.velocity_cov = Eigen::Vector2d(0.04, 0.01).asDiagonal();
  const auto m = est.estimate(in);
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->yaw_W_rad, M_PI / 2, 1e-12);
  EXPECT_NEAR(m->sigma_rad, 0.2 / 2, 1e-12);  // perpendicular sigma / speed
  in.velocity_W_mps = Eigen::Vector2d(0.1, 0.1);
  EXPECT_FALSE(est.estimate(in));  // too slow
  in.velocity_W_mps = Eigen::Vector2d(std::nan(""), 1);
  EXPECT_FALSE(est.estimate(in));
}

TEST(CnnHeadingTest, MissingModelSaysHowToGetIt) {
  CnnHeadingConfig c;
  c.model_path = "/nonexistent/heading.onnx";
  try {
    CnnHeadingEstimator e(c);
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("train_heading.py"), std::string::npos);
  }
}

class CnnHeadingModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(std::filesystem::exists(headingModel()))
        << "missing " << headingModel() << " (trained by tools/heading/train_heading.py)";
    CnnHeadingConfig c;
    c.model_path = headingModel();
    est_ = std::make_unique<CnnHeadingEstimator>(c);
  }
  std::unique_ptr<CnnHeadingEstimator> est_;
};

TEST_F(CnnHeadingModelTest, HeldOutRenderedCropsErrorIsBounded) {
  // 300 crops from a seed (12345) the training set (seed 1) and its held-out set (seed 2) did
  // not use, drawn the way render_heading_crops draws them.
  std::mt19937_64 rng(12345);
  const sim::World world(sim::defaultScenario());
  std::uniform_real_distribution<double> heading(-M_PI, M_PI);
  std::uniform_real_distribution<double> elevation(5 * M_PI / 180, 60 * M_PI / 180);
  std::uniform_real_distribution<double> log_distance(std::log(5.0), std::log(40.0));
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> err_person, err_all;
  int unsure = 0;
  for (int i = 0; i < 300; ++i) {
    const double r = u(rng);
    const sim::ActorKind kind = r < 0.6 ? sim::ActorKind::kPerson
                                : r < 0.8 ? sim::ActorKind::kBicycle
                                          : sim::ActorKind::kCar;
    const double h = heading(rng), el = elevation(rng), d = std::exp(log_distance(rng));
    const sim::ActorCrop crop = sim::CameraSimulator::renderActorCrop(kind, h, el, d, 64, rng,
                                                                      u(rng) < 0.5 ? &world : nullptr);
    const std::optional<double> est = est_->imageHeading(crop.bgr);
    if (!est) {
      ++unsure;
      continue;
    }
    const double e = absAngleDeg(*est - crop.heading_image_rad);
    err_all.push_back(e);
    if (kind == sim::ActorKind::kPerson) err_person.push_back(e);
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 180.0 : v[v.size() / 2];
  };
  auto within = [](const std::vector<double>& v, double deg) {
    return std::count_if(v.begin(), v.end(), [&](double e) { return e < deg; }) /
           static_cast<double>(std::max<size_t>(v.size(), 1));
  };
  std::printf("[ heading ] held-out crops: median error %.1f deg (people %.1f deg), %.0f%% within "
              "30 deg, %d of 300 unsure\n",
              median(err_all), median(err_person), 100 * within(err_all, 30), unsure);
  EXPECT_LT(unsure, 30);
  // Chance level is a 90 deg median; the bounds leave margin over the measured numbers
  // (docs/vision.md).
  EXPECT_LT(median(err_all), 10.0);
  EXPECT_LT(median(err_person), 10.0);
  EXPECT_GT(within(err_all, 45), 0.9);
}

TEST_F(CnnHeadingModelTest, WorldYawFromAFullRenderedFrame) {
  // A person walking at yaw 0.8 rad seen by an oblique camera: the estimator's world yaw
  // (camera yaw + image heading) is close to the truth, and to the renderer's own truth.
  const sim::World world(sim::defaultScenario());
  const CameraModel cam = CameraModel::fromHorizontalFov(960, 540, 1.2);
  // The heading network was trained on the procedural figure (tools/heading) and is off by
  // default; the photo cut-outs the simulator now draws are not in its training set, so this
  // checks it on the figure it learned.
  sim::CameraSimulator::Config render;
  render.photo_actor = false;
  sim::CameraSimulator camera(cam, world, render);
  int ok = 0, n = 0;
  for (double yaw : {0.8, -2.0, 2.6}) {
    sim::ActorState a;
    a.position_W = Eigen::Vector3d(15, 3, 0.9);
    a.yaw_rad = yaw;
    a.gait_phase_rad = 1.0;
    const Eigen::Isometry3d T =
        sim::CameraSimulator::lookAt(Eigen::Vector3d(5, -1, 5), a.position_W);
    const sim::CameraFrame f = camera.render(T, a, sim::ActorKind::kPerson, 0.0);
    ASSERT_TRUE(f.truth.box_px);
    EXPECT_NEAR(GroundProjector::cameraYaw(T), f.truth.camera_yaw_rad, 1e-9);
    HeadingInput in;
    in.bgr = &f.bgr;
    in.box_px = *f.truth.box_px;
    in.T_W_C = T;
    const auto m = est_->estimate(in);
    ++n;
    if (m && absAngleDeg(m->yaw_W_rad - yaw) < 45) ++ok;
    if (m) {
      EXPECT_NEAR(wrapAngle(m->yaw_W_rad - m->image_heading_rad - f.truth.camera_yaw_rad), 0, 1e-9);
    }
  }
  EXPECT_GE(ok, 2) << ok << " of " << n;
}

}  // namespace
}  // namespace cinepilot::vision

namespace cinepilot::vision {
namespace {

TEST(ActorLocalizerSimTest, RenderedWalkWithSimulatedDetectorKcfAndCnnHeading) {
  // The camera-thread path on rendered frames: the simulator's SimulatedDetector, KCF between
  // detections, ground projection, CV filter, velocity + CNN heading fused.
  ASSERT_TRUE(std::filesystem::exists(headingModel()));
  const sim::World world;  // flat ground, nothing in the way
  const CameraModel cam = CameraModel::fromHorizontalFov(960, 540, 1.2);
  sim::CameraSimulator camera(cam, world);
  auto detector = std::make_shared<sim::SimulatedDetector>(sim::DetectorSpec{}, 21);
  ActorLocalizerConfig cfg;
  cfg.tracker.backend = "kcf";  // what this test is about (the library default is CSRT now)
  // Re-initialise KCF on each confirming detection, as before the drone-footage policy made
  // it opt-in (docs/vision.md): the rendered figure changes shape with its gait.
  cfg.tracker.reinit_on_detection_iou = cfg.tracker.min_association_iou;
  cfg.use_cnn_heading = true;
  cfg.cnn_heading.model_path = headingModel();
  ActorLocalizer loc(cfg, cam, detector);
  const double yaw = 0.6, speed = 1.3;
  const Eigen::Vector3d eye(0, -12, 7);
  int valid = 0, cnn = 0;
  FrameResult r;
  sim::ActorState a;
  for (int k = 0; k < 60; ++k) {
    const double t = 0.1 * k;
    a.position_W = Eigen::Vector3d(8 + speed * t * std::cos(yaw), speed * t * std::sin(yaw), 0.9);
    a.yaw_rad = yaw;
    a.speed_mps = speed;
    a.gait_phase_rad = 5 * t;
    const Eigen::Isometry3d T = sim::CameraSimulator::lookAt(eye, a.position_W);
    const sim::CameraFrame f = camera.render(T, a, sim::ActorKind::kPerson, t);
    detector->setTruth(f.truth.detectable ? f.truth.box_px : std::nullopt, 0);
    r = loc.process(f.bgr, t, T);
    valid += r.track.valid;
    cnn += r.heading_cnn.has_value();
  }
  std::printf("[ localizer ] rendered walk: %d/60 valid boxes, %d CNN headings, final position "
              "error %.2f m, yaw error %.1f deg\n",
              valid, cnn, (r.state.position_W - a.position_W.head<2>()).norm(),
              absAngleDeg(r.state.yaw_rad - yaw));
  EXPECT_GE(valid, 45);
  EXPECT_GE(cnn, 30);
  ASSERT_TRUE(r.filter_initialised);
  EXPECT_LT((r.state.position_W - a.position_W.head<2>()).norm(), 1.0);
  EXPECT_LT(absAngleDeg(r.state.yaw_rad - yaw), 20.0);
  EXPECT_LT(r.state.yaw_sigma_rad, 0.2);
  const ActorForecast fc = loc.forecast(20, 0.1);
  ASSERT_EQ(fc.poses.size(), 21u);
  const Eigen::Vector2d truth_2s = a.position_W.head<2>() + 2.0 * speed * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
  EXPECT_LT((fc.poses[20].head<2>() - truth_2s).norm(), 1.5);
}

}  // namespace
}  // namespace cinepilot::vision
