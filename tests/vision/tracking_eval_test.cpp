// One-pass evaluation pieces (metrics, ground-truth parser, image-sequence reader), the
// re-acquisition policy (gate, appearance, loss bookkeeping) and the tracker on a few frames
// of real drone footage (UAV123 person12_1, skipped when the shared data is absent), and the
// whole one-pass run of that sequence with the detector against the drone-footage bar.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/vision/dnn_detector.hpp"
#include "cinepilot/vision/frame_reader.hpp"
#include "cinepilot/vision/tracker.hpp"
#include "cinepilot/vision/tracking_metrics.hpp"
#include "test_data.hpp"

namespace cinepilot::vision {
namespace {

using Boxes = std::vector<std::optional<cv::Rect2d>>;

// ------------------------------------------------------------------------------------------
// Metrics
// ------------------------------------------------------------------------------------------

TEST(OnePassMetricsTest, HandComputedTinyTrack) {
  // Frame 0: exact (IoU 1, error 0). Frame 1: shifted 5 px (IoU 50 / 150 = 1/3, error 5).
  // Frame 2: target absent (not scored). Frame 3: tracker reported nothing (fails).
  const Boxes truth = {cv::Rect2d(0, 0, 10, 10), cv::Rect2d(10, 0, 10, 10), std::nullopt,
                       cv::Rect2d(0, 0, 20, 20)};
  const Boxes pred = {cv::Rect2d(0, 0, 10, 10), cv::Rect2d(15, 0, 10, 10), cv::Rect2d(50, 50, 5, 5),
                      std::nullopt};
  const OnePassMetrics m = evaluateOnePass(pred, truth);
  EXPECT_EQ(m.frames_scored, 3);
  EXPECT_EQ(m.frames_absent, 1);
  EXPECT_EQ(m.frames_tracked, 2);
  EXPECT_NEAR(m.precision, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(m.success, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(m.tracked_fraction, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(m.mean_centre_error_px, 2.5, 1e-12);
  // 21 thresholds 0, 0.05, ..., 1: IoU 1 passes 20 of them (not "> 1"), IoU 1/3 passes 7
  // (0 ... 0.30): AUC = (20 + 7) / 3 / 21.
  ASSERT_EQ(m.auc_thresholds, 21);
  EXPECT_NEAR(m.auc, 27.0 / 63.0, 1e-12);
  EXPECT_NEAR(m.success_curve.front(), 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(m.success_curve.back(), 0.0, 1e-12);

  OnePassOptions o;
  o.precision_threshold_px = 4;
  o.auc_threshold_step = 0.5;  // thresholds 0, 0.5, 1: (2 + 1) / 3 / 3
  const OnePassMetrics m2 = evaluateOnePass(pred, truth, o);
  EXPECT_NEAR(m2.precision, 1.0 / 3.0, 1e-12);
  EXPECT_EQ(m2.auc_thresholds, 3);
  EXPECT_NEAR(m2.auc, 1.0 / 3.0, 1e-12);
  o.auc_threshold_step = 0;
  EXPECT_THROW(evaluateOnePass(pred, truth, o), std::invalid_argument);
}

TEST(OnePassMetricsTest, ScoresOnlyTheCommonLengthAndEmptyInput) {
  const Boxes truth = {cv::Rect2d(0, 0, 10, 10), cv::Rect2d(0, 0, 10, 10)};
  const Boxes pred = {cv::Rect2d(0, 0, 10, 10)};
  const OnePassMetrics m = evaluateOnePass(pred, truth);
  EXPECT_EQ(m.frames_scored, 1);
  EXPECT_DOUBLE_EQ(m.precision, 1.0);
  const OnePassMetrics e = evaluateOnePass({}, {});
  EXPECT_EQ(e.frames_scored, 0);
  EXPECT_DOUBLE_EQ(e.precision, 0.0);
  EXPECT_TRUE(std::isnan(e.mean_centre_error_px));
}

// ------------------------------------------------------------------------------------------
// Ground-truth parser
// ------------------------------------------------------------------------------------------

Boxes parse(const std::string& text) {
  std::istringstream in(text);
  return parseGroundTruth(in, "gt.txt");
}

TEST(GroundTruthParserTest, CommaTabSpaceAndAbsentRows) {
  const Boxes b = parse(
      "1,2,3,4\n5\t6\t7\t8\n9 10 11 12\n1.5, 2.5,  3.5 ,4.5\r\nNaN,NaN,NaN,NaN\n"
      "0,0,0,0\n3,4,0,9\n\n");
  ASSERT_EQ(b.size(), 7u);
  EXPECT_EQ(*b[0], cv::Rect2d(1, 2, 3, 4));
  EXPECT_EQ(*b[1], cv::Rect2d(5, 6, 7, 8));
  EXPECT_EQ(*b[2], cv::Rect2d(9, 10, 11, 12));
  EXPECT_EQ(*b[3], cv::Rect2d(1.5, 2.5, 3.5, 4.5));
  EXPECT_FALSE(b[4]);  // NaN row
  EXPECT_FALSE(b[5]);  // zero size
  EXPECT_FALSE(b[6]);  // zero width
}

void expectError(const std::string& text, int line, const std::string& fragment) {
  try {
    parse(text);
    ADD_FAILURE() << "no error for: " << text;
  } catch (const GroundTruthParseError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    const std::string what = e.what();
    EXPECT_NE(what.find("gt.txt:" + std::to_string(line) + ":"), std::string::npos) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
  }
}

TEST(GroundTruthParserTest, BadLinesNameTheLine) {
  expectError("1,2,3,4\n1,2,x,4\n", 2, "'x' is not a number");
  expectError("1,2,3\n", 1, "expected 4 numbers");
  expectError("1,2,3,4\n1,2,3,4,5\n", 2, "expected 4 numbers");
  expectError("1,2,3,4\n\n1,2,3,4\n", 2, "empty line");
  expectError("1,2,3,4\n1,2,inf,4\n", 2, "infinite");
  EXPECT_THROW(loadGroundTruth("/nonexistent/groundtruth_rect.txt"), GroundTruthParseError);
}

// ------------------------------------------------------------------------------------------
// Image-sequence reader
// ------------------------------------------------------------------------------------------

class FrameReaderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        std::filesystem::temp_directory_path() /
        ("cinepilot_frames_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
         "_" + std::to_string(reinterpret_cast<uintptr_t>(this)));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string file(int i) const {
    char name[32];
    std::snprintf(name, sizeof name, "%06d.png", i);
    return (dir_ / name).string();
  }
  std::filesystem::path dir_;
};

TEST_F(FrameReaderTest, ReadsPatternKeepsGoingPastACorruptFrame) {
  // Frames 1..5 (UAV123 numbering starts at 1); frame 3 is not an image.
  for (int i = 1; i <= 5; ++i) {
    if (i == 3) {
      std::ofstream(file(i)) << "not a png";
      continue;
    }
    cv::Mat img(24, 32, CV_8UC3, cv::Scalar(10 * i, 0, 0));
    ASSERT_TRUE(cv::imwrite(file(i), img));
  }
  std::string err;
  auto reader = FrameReader::open((dir_ / "%06d.png").string(), &err);
  ASSERT_TRUE(reader) << err;
  ReadFrame f;
  std::vector<int> indices, blue;
  std::vector<bool> corrupt;
  while (reader->next(f)) {
    indices.push_back(f.index);
    corrupt.push_back(f.corrupt);
    blue.push_back(f.corrupt ? -1 : f.bgr.at<cv::Vec3b>(0, 0)[0]);
    EXPECT_EQ(f.corrupt, f.bgr.empty());
  }
  EXPECT_EQ(indices, (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(corrupt, (std::vector<bool>{false, false, true, false, false}));
  EXPECT_EQ(blue, (std::vector<int>{10, 20, -1, 40, 50}));
  EXPECT_EQ(reader->corruptFrames(), 1);
  EXPECT_EQ(reader->framesRead(), 5);
}

TEST_F(FrameReaderTest, BadPatternsAndMissingInputs) {
  std::string err;
  EXPECT_FALSE(FrameReader::open((dir_ / "%06d.png").string(), &err));  // nothing there
  EXPECT_NE(err.find("no image matches"), std::string::npos) << err;
  EXPECT_FALSE(FrameReader::open((dir_ / "%s.png").string(), &err));
  EXPECT_NE(err.find("integer"), std::string::npos) << err;
  EXPECT_FALSE(FrameReader::open((dir_ / "%d_%d.png").string(), &err));
  EXPECT_NE(err.find("more than one"), std::string::npos) << err;
  EXPECT_FALSE(FrameReader::open((dir_ / "missing.avi").string(), &err));
  EXPECT_EQ(formatPattern("img/%06d.jpg", 42), "img/000042.jpg");
  EXPECT_EQ(formatPattern("100%%_%d.png", 7), "100%_7.png");
  EXPECT_TRUE(isImagePattern("a/%04d.jpg"));
  EXPECT_FALSE(isImagePattern("a/video.avi"));
}

// ------------------------------------------------------------------------------------------
// Re-acquisition policy
// ------------------------------------------------------------------------------------------

/// Returns a fixed list of detections per call index (set `frame`).
class ScriptedDetector : public Detector {
 public:
  std::vector<Detection> detect(const cv::Mat&) override {
    ++calls;
    return frame < static_cast<int>(script.size()) ? script[static_cast<size_t>(frame)]
                                                   : std::vector<Detection>{};
  }
  std::string name() const override { return "scripted"; }
  std::vector<std::vector<Detection>> script;
  int frame = 0;
  int calls = 0;
};

TEST(ReacquisitionTest, RefusesAFarAwayBoxAndReacquiresNearTheForecast) {
  auto det = std::make_shared<ScriptedDetector>();
  const Detection person{cv::Rect2d(100, 50, 20, 40), 0, 0.8};
  const Detection far{cv::Rect2d(400, 300, 20, 40), 0, 0.95};  // another person, far away
  det->script = {{person}, {far}, {far}, {far}, {far, {cv::Rect2d(103, 51, 20, 40), 0, 0.7}}};
  TrackerConfig c;
  c.backend = "none";
  ActorTracker tracker(c, det);
  const cv::Mat img(480, 640, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_TRUE(tracker.update(img, 0.0).valid);
  for (int i = 1; i <= 3; ++i) {
    det->frame = i;
    const TrackOutput out = tracker.update(img, 0.1 * i);
    EXPECT_FALSE(out.valid) << i;
    EXPECT_EQ(out.state, TrackState::kLost);
    EXPECT_NEAR(out.box_px.x, 100, 1e-9) << "jumped to the far box";
    EXPECT_NEAR(out.lost_since_s, 0.1, 1e-9);
    EXPECT_NEAR(out.time_lost_s, 0.1 * i - 0.1, 1e-9);
    ASSERT_TRUE(tracker.lostSince());
  }
  EXPECT_GE(tracker.stats().rejected_far, 3);
  det->frame = 4;
  const TrackOutput out = tracker.update(img, 0.4);
  EXPECT_TRUE(out.valid);
  EXPECT_TRUE(out.reacquired);
  EXPECT_NEAR(out.box_px.x, 103, 1e-9);
  EXPECT_EQ(out.track_id, 0);  // the same target, not a new one
  ASSERT_EQ(tracker.reacquisitions().size(), 1u);
  EXPECT_NEAR(tracker.reacquisitions()[0].lost_at_s, 0.1, 1e-9);
  EXPECT_NEAR(tracker.reacquisitions()[0].duration_s(), 0.3, 1e-9);
  EXPECT_EQ(tracker.reacquisitions()[0].frames_lost, 3);
  EXPECT_FALSE(tracker.lostSince());
}

TEST(ReacquisitionTest, RefusesANearbyBoxThatLooksDifferent) {
  // Target: a red figure. While it is hidden a blue figure stands next to where it was.
  auto det = std::make_shared<ScriptedDetector>();
  const cv::Rect2d red_box(100, 50, 20, 40), blue_box(112, 52, 20, 40);
  det->script = {
      {{red_box, 0, 0.8}}, {{blue_box, 0, 0.9}}, {{red_box + cv::Point2d(3, 0), 0, 0.8}}};
  TrackerConfig c;
  c.backend = "none";
  ActorTracker tracker(c, det);
  cv::Mat f0(240, 320, CV_8UC3, cv::Scalar(60, 60, 60)), f1 = f0.clone(), f2 = f0.clone();
  cv::rectangle(f0, red_box, cv::Scalar(0, 0, 255), cv::FILLED);
  cv::rectangle(f1, blue_box, cv::Scalar(255, 0, 0), cv::FILLED);
  cv::rectangle(f2, red_box + cv::Point2d(3, 0), cv::Scalar(0, 0, 255), cv::FILLED);
  EXPECT_TRUE(tracker.update(f0, 0.0).valid);
  det->frame = 1;
  TrackOutput out = tracker.update(f1, 0.1);
  EXPECT_FALSE(out.valid);
  EXPECT_EQ(tracker.stats().rejected_appearance, 1);
  det->frame = 2;
  out = tracker.update(f2, 0.2);
  EXPECT_TRUE(out.valid);
  EXPECT_TRUE(out.reacquired);
  EXPECT_GT(out.appearance, 0.5);
}

TEST(ReacquisitionTest, DetectorEveryFrameWhileLostUnlessDisabled) {
  for (bool every_frame : {true, false}) {
    auto det = std::make_shared<ScriptedDetector>();
    det->script = {{{cv::Rect2d(100, 50, 20, 40), 0, 0.8}}};
    TrackerConfig c;
    c.backend = "kcf";
    c.detect_every_n_frames = 5;
    c.detect_every_frame_while_lost = every_frame;
    c.lost_timeout_s = 100;
    ActorTracker tracker(c, det);
    // A textured frame for the acquisition, then blank frames: KCF loses the target.
    cv::Mat f0(240, 320, CV_8UC3);
    cv::randu(f0, cv::Scalar::all(0), cv::Scalar::all(255));
    const cv::Mat blank(240, 320, CV_8UC3, cv::Scalar(0, 0, 0));
    ASSERT_TRUE(tracker.update(f0, 0.0).valid);
    det->frame = 1;  // nothing detected from now on
    int lost_frames = 0;
    const int before = det->calls;
    for (int i = 1; i <= 20; ++i) {
      const TrackOutput out = tracker.update(blank, 0.1 * i);
      lost_frames += out.lost;
    }
    ASSERT_GE(lost_frames, 15) << "KCF kept a box on a blank frame";
    const int runs = det->calls - before;
    if (every_frame) {
      EXPECT_GE(runs, lost_frames);
    } else {
      EXPECT_LE(runs, 6);  // every 5th frame (plus the frame the tracker failed)
    }
  }
}

// ------------------------------------------------------------------------------------------
// Real drone footage: UAV123 person12_1
// ------------------------------------------------------------------------------------------

const std::string& person12Dir() {
  static const std::string dir =
      std::string(CINEPILOT_SHARED_DATA_DIR) + "/video/uav123/person12_1";
  return dir;
}

bool havePerson12() { return std::filesystem::exists(person12Dir() + "/groundtruth_rect.txt"); }

/// The one-pass protocol on person12_1: `truth[0]` designated in frame 0, then `tracker` on the
/// next frames, up to `max_frames` in all (< 0: the whole sequence). `outputs[0]` is the
/// designation (valid, the true box).
void runPerson12(ActorTracker* tracker, const Boxes& truth, int max_frames,
                 std::vector<TrackOutput>* outputs) {
  std::string err;
  auto reader = FrameReader::open(person12Dir() + "/img/%06d.jpg", &err);
  ASSERT_TRUE(reader) << err;
  ReadFrame f;
  for (int i = 0; (max_frames < 0 || i < max_frames) && reader->next(f); ++i) {
    ASSERT_FALSE(f.corrupt) << f.source;
    if (i == 0) {
      tracker->setTarget(f.bgr, Detection{*truth[0], -1, 1.0}, 0.0);
      TrackOutput designation;
      designation.valid = true;
      designation.box_px = *truth[0];
      outputs->push_back(designation);
      continue;
    }
    outputs->push_back(tracker->update(f.bgr, 0.1 * i));
  }
}

TEST(DroneFootageTest, Person12FirstFramesStayWithinTwentyPixels) {
  if (!havePerson12()) {
    GTEST_SKIP() << "UAV123 person12_1 not found under " << person12Dir()
                 << " (the shared read-only data folder beside the checkout)";
  }
  const Boxes truth = loadGroundTruth(person12Dir() + "/groundtruth_rect.txt");
  constexpr int kFrames = 40;
  ASSERT_GE(truth.size(), static_cast<size_t>(kFrames));
  TrackerConfig c;                   // defaults: what flies
  ActorTracker tracker(c, nullptr);  // the visual tracker alone: no detector to rescue it
  std::vector<TrackOutput> outs;
  ASSERT_NO_FATAL_FAILURE(runPerson12(&tracker, truth, kFrames, &outs));
  ASSERT_EQ(outs.size(), static_cast<size_t>(kFrames));
  Boxes pred;
  double worst = 0;
  for (size_t i = 0; i < outs.size(); ++i) {
    ASSERT_TRUE(outs[i].valid) << "lost at frame " << i;
    pred.push_back(outs[i].box_px);
    worst = std::max(worst, centreDistance(outs[i].box_px, *truth[i]));
  }
  const OnePassMetrics m = evaluateOnePass(pred, Boxes(truth.begin(), truth.begin() + kFrames));
  std::printf(
      "[ drone ] person12_1 first %d frames: worst centre error %.1f px, precision %.2f, "
      "success %.2f\n",
      kFrames, worst, m.precision, m.success);
  EXPECT_LE(worst, 20.0);
  EXPECT_GE(m.success, 0.8);
}

TEST(DroneFootageTest, Person12WholeSequenceWithTheDetectorMeetsTheBar) {
  // The one-pass protocol as vision_replay runs it (designation in frame 0, then the default
  // tracker + NanoDet every 5th frame, ROI detection, loss policy) over all 201 frames,
  // against the bar for drone footage of walking people: precision @20 px >= 0.8, success
  // @IoU 0.5 >= 0.6. With the 18 Dec resize rule (IoU alone) this scored 0.43 / 0.39: a loose
  // detector box re-sized the track and CSRT slid off the person (docs/vision.md).
  if (!havePerson12()) {
    GTEST_SKIP() << "UAV123 person12_1 not found under " << person12Dir()
                 << " (the shared read-only data folder beside the checkout)";
  }
  ASSERT_TRUE(std::filesystem::exists(test::modelPath())) << test::kFetchHint;
  const Boxes truth = loadGroundTruth(person12Dir() + "/groundtruth_rect.txt");
  std::string err;
  DetectorConfig dc;
  dc.dnn.model_path = test::modelPath();
  std::shared_ptr<Detector> detector = makeDetector(dc, &err);
  ASSERT_TRUE(detector) << err;
  ActorTracker tracker(TrackerConfig{}, detector);
  std::vector<TrackOutput> outs;
  ASSERT_NO_FATAL_FAILURE(runPerson12(&tracker, truth, -1, &outs));
  ASSERT_EQ(outs.size(), truth.size());
  Boxes pred;
  for (const TrackOutput& out : outs) {
    pred.push_back(out.valid ? std::optional<cv::Rect2d>(out.box_px) : std::nullopt);
  }
  const OnePassMetrics m = evaluateOnePass(pred, truth);
  std::printf(
      "[ drone ] person12_1 whole sequence with NanoDet: precision %.3f, success %.3f, "
      "AUC %.3f, %d losses, %d resizes, %d switches\n",
      m.precision, m.success, m.auc, tracker.stats().losses, tracker.stats().resizes,
      tracker.stats().switches_to_detection);
  EXPECT_GE(m.precision, 0.8);
  EXPECT_GE(m.success, 0.6);
}

}  // namespace
}  // namespace cinepilot::vision
