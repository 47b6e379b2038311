#include <cmath>

#include <gtest/gtest.h>

#include "cinepilot/sim/simulated_detector.hpp"

using namespace cinepilot;
using namespace cinepilot::sim;

TEST(SimulatedDetector, NoiseMissAndFalsePositiveStatistics) {
  DetectorSpec spec;
  spec.noise_px = 3.0;
  spec.size_noise = 0.05;
  spec.miss_rate = 0.1;
  spec.false_positive_rate = 0.05;
  SimulatedDetector det(spec, 11);
  const cv::Mat img(540, 960, CV_8UC3, cv::Scalar::all(0));
  const cv::Rect2d truth(400, 200, 60, 150);
  const int frames = 6000;
  int true_dets = 0, false_dets = 0;
  double sx = 0, sxx = 0, sw = 0, sww = 0;
  for (int i = 0; i < frames; ++i) {
    det.setTruth(truth, 0);
    for (const auto& d : det.detect(img)) {
      EXPECT_EQ(d.class_id, 0);
      EXPECT_GE(d.box_px.x, 0);
      EXPECT_LE(d.box_px.x + d.box_px.width, 960);
      if (d.score >= 0.6) {
        ++true_dets;
        const double ex = d.box_px.x + 0.5 * d.box_px.width - 430;
        const double ew = d.box_px.width / 60.0 - 1;
        sx += ex;
        sxx += ex * ex;
        sw += ew;
        sww += ew * ew;
      } else {
        ++false_dets;
      }
    }
  }
  EXPECT_NEAR(1.0 - double(true_dets) / frames, 0.1, 0.015);
  EXPECT_NEAR(double(false_dets) / frames, 0.05, 0.01);
  EXPECT_NEAR(sx / true_dets, 0.0, 0.2);
  EXPECT_NEAR(std::sqrt(sxx / true_dets), 3.0, 0.15);
  EXPECT_NEAR(std::sqrt(sww / true_dets), 0.05, 0.004);
}

TEST(SimulatedDetector, NoTruthOnlyFalsePositivesAndTruthIsConsumed) {
  DetectorSpec spec;
  spec.miss_rate = 0;
  spec.false_positive_rate = 0;
  SimulatedDetector det(spec);
  const cv::Mat img(100, 100, CV_8UC3, cv::Scalar::all(0));
  EXPECT_TRUE(det.detect(img).empty());
  det.setTruth(cv::Rect2d(10, 10, 20, 30), 2);
  const auto d = det.detect(img);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].class_id, 2);
  EXPECT_TRUE(det.detect(img).empty());  // consumed
  det.setTruth(cv::Rect2d(10, 10, 20, 30), 0);
  EXPECT_TRUE(det.detect(cv::Mat()).empty());
  EXPECT_EQ(det.name(), "sim");
}

TEST(SimulatedDetector, SeededAndRepeatable) {
  SimulatedDetector a(DetectorSpec{}, 5), b(DetectorSpec{}, 5);
  const cv::Mat img(200, 200, CV_8UC3, cv::Scalar::all(0));
  for (int i = 0; i < 50; ++i) {
    a.setTruth(cv::Rect2d(50, 50, 30, 60), 0);
    b.setTruth(cv::Rect2d(50, 50, 30, 60), 0);
    const auto da = a.detect(img), db = b.detect(img);
    ASSERT_EQ(da.size(), db.size());
    for (std::size_t k = 0; k < da.size(); ++k) EXPECT_EQ(da[k].box_px, db[k].box_px);
  }
}

TEST(SimulatedDetector, ClassIds) {
  EXPECT_EQ(cocoClassId(ActorKind::kPerson), 0);
  EXPECT_EQ(cocoClassId(ActorKind::kBicycle), 1);
  EXPECT_EQ(cocoClassId(ActorKind::kCar), 2);
}
