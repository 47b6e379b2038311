// DnnDetector on real photos and video, box decoding (synthetic and against the reference
// conversion), NMS, the factory and its HOG fallback.
#include <cstdio>
#include <filesystem>
#include <memory>

#include <gtest/gtest.h>
#include <opencv2/dnn.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cinepilot/vision/dnn_detector.hpp"
#include "test_data.hpp"

namespace cinepilot::vision {
namespace {

int countClass(const std::vector<Detection>& dets, int class_id) {
  int n = 0;
  for (const Detection& d : dets) n += d.class_id == class_id;
  return n;
}

class DetectorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!std::filesystem::exists(test::modelPath())) return;
    DnnDetectorConfig c;
    c.model_path = test::modelPath();
    c.class_ids.clear();  // all 80 classes (the photos' horse / truck / dog)
    detector_ = new DnnDetector(c);
  }
  static void TearDownTestSuite() {
    delete detector_;
    detector_ = nullptr;
  }
  void SetUp() override {
    // Not a skip: CI runs tools/setup.sh first, so a missing model is a real failure.
    ASSERT_NE(detector_, nullptr) << test::kFetchHint << " (looked for " << test::modelPath() << ")";
  }
  static cv::Mat image(const std::string& name) {
    cv::Mat img = cv::imread(test::darknetImage(name));
    EXPECT_FALSE(img.empty()) << "missing " << test::darknetImage(name)
                              << " (Debian package darknet)";
    return img;
  }
  static DnnDetector* detector_;
};
DnnDetector* DetectorTest::detector_ = nullptr;

TEST_F(DetectorTest, KiteHasAtLeastFivePeople) {
  const cv::Mat img = image("kite.jpg");
  ASSERT_FALSE(img.empty());
  const auto dets = detector_->detect(img);
  EXPECT_GE(countClass(dets, 0), 5);
  for (const Detection& d : dets) {
    EXPECT_GE(d.score, 0.35);
    EXPECT_GE(d.box_px.x, 0);
    EXPECT_LE(d.box_px.br().x, img.cols + 1e-6);
    EXPECT_LE(d.box_px.br().y, img.rows + 1e-6);
  }
}

TEST_F(DetectorTest, PersonPhotoHasPersonAndHorse) {
  const cv::Mat img = image("person.jpg");
  ASSERT_FALSE(img.empty());
  const auto dets = detector_->detect(img);
  EXPECT_GE(countClass(dets, 0), 1);
  EXPECT_GE(countClass(dets, 17), 1) << "horse";
}

TEST_F(DetectorTest, DogPhotoHasBicycle) {
  const cv::Mat img = image("dog.jpg");
  ASSERT_FALSE(img.empty());
  const auto dets = detector_->detect(img);
  EXPECT_GE(countClass(dets, 1), 1) << "bicycle";
  // The bicycle box covers the middle of the photo (it spans most of its width).
  for (const Detection& d : dets) {
    if (d.class_id == 1) {
      EXPECT_GT(d.box_px.width, 0.3 * img.cols);
    }
  }
}

TEST_F(DetectorTest, VtestFrame100HasAtLeastFivePeople) {
  cv::VideoCapture cap(test::vtestPath());
  ASSERT_TRUE(cap.isOpened()) << "missing " << test::vtestPath() << " (Debian package opencv-doc)";
  cap.set(cv::CAP_PROP_POS_FRAMES, 100);
  cv::Mat frame;
  ASSERT_TRUE(cap.read(frame));
  const auto dets = detector_->detect(frame);
  EXPECT_GE(countClass(dets, 0), 5);
}

TEST_F(DetectorTest, ActorClassFilterKeepsOnlyActorClasses) {
  DnnDetectorConfig c;
  c.model_path = test::modelPath();
  DnnDetector actors(c);
  const cv::Mat img = image("person.jpg");
  ASSERT_FALSE(img.empty());
  const auto dets = actors.detect(img);
  EXPECT_GE(countClass(dets, 0), 1);
  for (const Detection& d : dets) EXPECT_LE(d.class_id, 3);
}

TEST_F(DetectorTest, MatchesReferenceConversionOnSameImage) {
  const std::string ref_path = test::referenceModelPath();
  ASSERT_TRUE(std::filesystem::exists(ref_path))
      << "reference model not found at " << ref_path << " (../shared/models beside the checkout)";
  cv::dnn::Net ref = cv::dnn::readNetFromONNX(ref_path);
  for (const char* name : {"kite.jpg", "dog.jpg"}) {
    const cv::Mat img = image(name);
    ASSERT_FALSE(img.empty());
    const std::vector<cv::Mat> ours = detector_->forwardRaw(img);
    // The reference fed with an independently built blob (cv::dnn::blobFromImage).
    cv::Mat blob = cv::dnn::blobFromImage(img, 1.0, cv::Size(416, 416),
                                          cv::Scalar(103.53, 116.28, 123.675), false, false);
    const float inv_std[3] = {1 / 57.375f, 1 / 57.12f, 1 / 58.395f};
    for (int c = 0; c < 3; ++c) {
      cv::Mat plane(416, 416, CV_32F, blob.ptr<float>(0, c));
      plane *= inv_std[c];
    }
    ref.setInput(blob);
    std::vector<cv::Mat> theirs;
    ref.forward(theirs, std::vector<std::string>{"Identity", "Identity_1", "Identity_2",
                                                 "Identity_3", "Identity_4", "Identity_5"});
    ASSERT_EQ(ours.size(), theirs.size());
    for (size_t i = 0; i < ours.size(); ++i) {
      ASSERT_EQ(ours[i].total(), theirs[i].total());
      EXPECT_LT(cv::norm(ours[i], theirs[i], cv::NORM_INF), 1e-3) << name << " output " << i;
    }
    const auto a = nmsPerClass(DnnDetector::decode(ours, img.size(), 416, 0.35, {}), 0.5);
    const auto b = nmsPerClass(DnnDetector::decode(theirs, img.size(), 416, 0.35, {}), 0.5);
    ASSERT_EQ(a.size(), b.size()) << name;
    ASSERT_FALSE(a.empty());
    for (size_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ(a[i].class_id, b[i].class_id);
      EXPECT_NEAR(a[i].score, b[i].score, 1e-3);
      EXPECT_GT(iou(a[i].box_px, b[i].box_px), 0.99);
    }
  }
}

TEST(DecodeTest, SyntheticOneHotCellGivesExactBox) {
  // Stride 16 level, cell (col 5, row 3): centre (88, 56). Sides 2, 3, 4, 5 bins -> distances
  // 32, 48, 64, 80 px. One-hot logits (large margin) make the softmax expectation exact.
  std::vector<cv::Mat> outs;
  const int ns[3] = {2704, 676, 169};
  for (int l = 0; l < 3; ++l) outs.push_back(cv::Mat::zeros(ns[l], 80, CV_32F));
  for (int l = 0; l < 3; ++l) outs.push_back(cv::Mat::zeros(ns[l], 44, CV_32F));
  const int fw = 416 / 16, idx = 3 * fw + 5;
  outs[1].at<float>(idx, 2) = 0.9f;  // car
  const int bins[4] = {2, 3, 4, 5};
  for (int side = 0; side < 4; ++side) {
    for (int k = 0; k < 11; ++k) outs[4].at<float>(idx, side * 11 + k) = k == bins[side] ? 60.f : 0.f;
  }
  // Image twice the input size horizontally: x scales by 2.
  const auto dets = DnnDetector::decode(outs, cv::Size(832, 416), 416, 0.35, {0, 1, 2, 3});
  ASSERT_EQ(dets.size(), 1u);
  EXPECT_EQ(dets[0].class_id, 2);
  EXPECT_NEAR(dets[0].score, 0.9, 1e-6);
  EXPECT_NEAR(dets[0].box_px.x, (88 - 32) * 2.0, 1e-6);
  EXPECT_NEAR(dets[0].box_px.y, 56 - 48, 1e-6);
  EXPECT_NEAR(dets[0].box_px.width, (32 + 64) * 2.0, 1e-6);
  EXPECT_NEAR(dets[0].box_px.height, 48 + 80, 1e-6);
  // Filtered out when the class is not kept or the score is below threshold.
  EXPECT_TRUE(DnnDetector::decode(outs, cv::Size(832, 416), 416, 0.35, {0}).empty());
  EXPECT_TRUE(DnnDetector::decode(outs, cv::Size(832, 416), 416, 0.95, {}).empty());
  outs.pop_back();
  EXPECT_THROW(DnnDetector::decode(outs, cv::Size(832, 416), 416, 0.35, {}), std::invalid_argument);
}

TEST(NmsTest, SuppressesOverlapsWithinClassOnly) {
  std::vector<Detection> d(4);
  d[0] = {cv::Rect2d(0, 0, 10, 10), 0, 0.9};
  d[1] = {cv::Rect2d(1, 1, 10, 10), 0, 0.8};    // overlaps 0, same class -> dropped
  d[2] = {cv::Rect2d(1, 1, 10, 10), 2, 0.7};    // other class -> kept
  d[3] = {cv::Rect2d(50, 50, 10, 10), 0, 0.95}; // disjoint -> kept, first by score
  const auto k = nmsPerClass(d, 0.5);
  ASSERT_EQ(k.size(), 3u);
  EXPECT_DOUBLE_EQ(k[0].score, 0.95);
  EXPECT_DOUBLE_EQ(k[1].score, 0.9);
  EXPECT_EQ(k[2].class_id, 2);
  EXPECT_EQ(nmsPerClass(d, 0.5, 1).size(), 1u);
  EXPECT_DOUBLE_EQ(iou(cv::Rect2d(0, 0, 10, 10), cv::Rect2d(5, 0, 10, 10)), 50.0 / 150.0);
  EXPECT_DOUBLE_EQ(iou(cv::Rect2d(0, 0, 0, 10), cv::Rect2d(0, 0, 10, 10)), 0.0);
}

TEST(FactoryTest, MissingModelSaysHowToGetItAndFallsBackOnlyWhenAllowed) {
  DetectorConfig c;
  c.dnn.model_path = "/nonexistent/nanodet.onnx";
  std::string err;
  EXPECT_EQ(makeDetector(c, &err), nullptr);
  EXPECT_NE(err.find("tools/models/fetch_models.sh"), std::string::npos) << err;
  EXPECT_THROW(DnnDetector{c.dnn}, std::runtime_error);

  c.allow_hog_fallback = true;
  auto det = makeDetector(c, &err);
  ASSERT_NE(det, nullptr);
  EXPECT_EQ(det->name(), "hog");
  EXPECT_NE(err.find("HOG"), std::string::npos) << err;
  EXPECT_TRUE(det->detect(cv::Mat()).empty());

  c.type = "yolo";
  EXPECT_EQ(makeDetector(c, &err), nullptr);
  EXPECT_NE(err.find("unknown detector type"), std::string::npos);
  EXPECT_EQ(makeDetector(c), nullptr);  // null error pointer is fine
}

TEST(FactoryTest, BuildsNanodetFromTheFetchedModel) {
  ASSERT_TRUE(std::filesystem::exists(test::modelPath())) << test::kFetchHint;
  DetectorConfig c;
  c.dnn.model_path = test::modelPath();
  std::string err;
  auto det = makeDetector(c, &err);
  ASSERT_NE(det, nullptr) << err;
  EXPECT_EQ(det->name(), "nanodet");
  EXPECT_TRUE(err.empty());
  EXPECT_TRUE(det->detect(cv::Mat()).empty());
  EXPECT_THROW(det->detect(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0))), std::invalid_argument);
}

TEST(HogTest, FindsAPedestrianInVtest) {
  cv::VideoCapture cap(test::vtestPath());
  ASSERT_TRUE(cap.isOpened());
  cap.set(cv::CAP_PROP_POS_FRAMES, 100);
  cv::Mat frame;
  ASSERT_TRUE(cap.read(frame));
  HogDetectorConfig c;
  c.upscale = 1.5;  // vtest's pedestrians are ~70 px tall, below HOG's 128 px window
  HogPeopleDetector hog(c);
  const auto dets = hog.detect(frame);
  EXPECT_GE(dets.size(), 1u);
  for (const Detection& d : dets) EXPECT_EQ(d.class_id, 0);
}

}  // namespace
}  // namespace cinepilot::vision

namespace cinepilot::vision {
namespace {

std::string centernetPath() { return test::sourceDir() + "/models/centernet_mbv3_512_coco.onnx"; }

TEST(CenterNetTest, PhotosAndVtestLikeNanodet) {
  ASSERT_TRUE(std::filesystem::exists(centernetPath()))
      << "missing " << centernetPath() << ": run `bash tools/models/fetch_models.sh`";
  CenterNetDetectorConfig c;
  c.model_path = centernetPath();
  c.class_ids.clear();
  CenterNetDetector det(c);
  EXPECT_EQ(det.name(), "centernet");
  const cv::Mat person = cv::imread(test::darknetImage("person.jpg"));
  const cv::Mat dog = cv::imread(test::darknetImage("dog.jpg"));
  const cv::Mat kite = cv::imread(test::darknetImage("kite.jpg"));
  ASSERT_FALSE(person.empty() || dog.empty() || kite.empty());
  const auto p = det.detect(person);
  EXPECT_GE(countClass(p, 0), 1);
  // (Unlike NanoDet it does not report person.jpg's horse at this threshold.)
  std::string classes;
  for (const Detection& d : p) classes += cocoClassName(d.class_id) + " ";
  std::printf("[ centernet ] person.jpg: %s\n", classes.c_str());
  EXPECT_GE(countClass(det.detect(dog), 1), 1) << "bicycle";
  cv::VideoCapture cap(test::vtestPath());
  ASSERT_TRUE(cap.isOpened());
  cap.set(cv::CAP_PROP_POS_FRAMES, 100);
  cv::Mat frame;
  ASSERT_TRUE(cap.read(frame));
  const int kite_people = countClass(det.detect(kite), 0);
  const int vtest_people = countClass(det.detect(frame), 0);
  std::printf("[ centernet ] people: kite.jpg %d, vtest frame 100 %d\n", kite_people, vtest_people);
  EXPECT_GE(kite_people, 3);
  EXPECT_GE(vtest_people, 3);
  EXPECT_TRUE(det.detect(cv::Mat()).empty());
}

TEST(CenterNetTest, DecodeTakesThreeByThreePeaksOnly) {
  const int g = 128;
  const int hdims[4] = {1, g, g, 80}, bdims[4] = {1, g, g, 4};
  cv::Mat heat(4, hdims, CV_32F, cv::Scalar(0)), ltrb(4, bdims, CV_32F, cv::Scalar(0));
  auto h = [&](int y, int x, int c) -> float& { return heat.ptr<float>()[(y * g + x) * 80 + c]; };
  auto b = [&](int y, int x, int k) -> float& { return ltrb.ptr<float>()[(y * g + x) * 4 + k]; };
  h(10, 20, 0) = 0.9f;  // peak
  h(10, 21, 0) = 0.8f;  // neighbour: suppressed
  h(50, 50, 2) = 0.5f;  // a car
  for (int k = 0; k < 4; ++k) b(50, 50, k) = 4;
  const float d[4] = {8, 16, 24, 32};
  for (int k = 0; k < 4; ++k) b(10, 20, k) = d[k];
  const auto dets = CenterNetDetector::decode(heat, ltrb, cv::Size(1024, 512), 0.3, {});
  ASSERT_EQ(dets.size(), 2u);
  const Detection& p = dets[0].class_id == 0 ? dets[0] : dets[1];
  EXPECT_NEAR(p.box_px.x, (80 - 8) * 2.0, 1e-9);
  EXPECT_NEAR(p.box_px.y, 40 - 16, 1e-9);
  EXPECT_NEAR(p.box_px.width, (8 + 24) * 2.0, 1e-9);
  EXPECT_NEAR(p.box_px.height, 16 + 32, 1e-9);
  EXPECT_TRUE(CenterNetDetector::decode(heat, ltrb, cv::Size(1024, 512), 0.95, {}).empty());
  EXPECT_EQ(CenterNetDetector::decode(heat, ltrb, cv::Size(1024, 512), 0.3, {0}).size(), 1u);
  DetectorConfig dc;
  dc.type = "centernet";
  dc.centernet.model_path = "/nonexistent.onnx";
  std::string err;
  EXPECT_EQ(makeDetector(dc, &err), nullptr);
  EXPECT_NE(err.find("fetch_models.sh"), std::string::npos);
}

}  // namespace
}  // namespace cinepilot::vision
