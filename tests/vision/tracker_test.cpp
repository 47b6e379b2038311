// Tracker on vtest: the KCF tracker with re-detection follows a walking pedestrian; the
// up-scaled search window makes bare KCF hold small targets.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include <gtest/gtest.h>
#include <opencv2/videoio.hpp>

#include "cinepilot/vision/dnn_detector.hpp"
#include "cinepilot/vision/tracker.hpp"
#include "test_data.hpp"

namespace cinepilot::vision {
namespace {

constexpr int kFirst = 100;
constexpr int kFrames = 100;

/// Detector that replays precomputed detections frame by frame (so the test runs the network
/// once per frame, not once for the ground truth and again for the tracker).
class ReplayDetector : public Detector {
 public:
  explicit ReplayDetector(const std::vector<std::vector<Detection>>* dets) : dets_(dets) {}
  std::vector<Detection> detect(const cv::Mat&) override {
    ++calls;
    return (*dets_)[static_cast<size_t>(frame)];
  }
  std::string name() const override { return "replay"; }
  int frame = 0;
  int calls = 0;

 private:
  const std::vector<std::vector<Detection>>* dets_;
};

struct VtestData {
  std::vector<cv::Mat> frames;                 // frames kFirst .. kFirst + kFrames
  std::vector<std::vector<Detection>> dets;    // person detections per frame
};

const VtestData& data() {
  static VtestData d = [] {
    VtestData v;
    cv::VideoCapture cap(test::vtestPath());
    if (!cap.isOpened() || !std::filesystem::exists(test::modelPath())) return v;
    DnnDetectorConfig c;
    c.model_path = test::modelPath();
    c.class_ids = {0};
    DnnDetector det(c);
    cap.set(cv::CAP_PROP_POS_FRAMES, kFirst);
    for (int i = 0; i <= kFrames; ++i) {
      cv::Mat f;
      if (!cap.read(f)) break;
      v.frames.push_back(f.clone());
      v.dets.push_back(det.detect(f));
    }
    return v;
  }();
  return d;
}

/// The detector's box of one person through the clip: linked frame to frame by IoU. Empty
/// where the detector missed it or the link is ambiguous (a second box also overlaps).
std::vector<std::optional<cv::Rect2d>> groundTruthChain(const cv::Rect2d& start) {
  std::vector<std::optional<cv::Rect2d>> chain;
  cv::Rect2d last = start;
  for (const auto& dets : data().dets) {
    std::optional<cv::Rect2d> best;
    double best_iou = 0, second = 0;
    for (const Detection& d : dets) {
      const double o = iou(d.box_px, last);
      if (o > best_iou) {
        second = best_iou;
        best_iou = o;
        best = d.box_px;
      } else {
        second = std::max(second, o);
      }
    }
    if (best_iou <= 0.3) best.reset();
    if (best) last = *best;
    // Identity is ambiguous while another person is right beside (walking pairs, crossings):
    // such frames are not scored.
    bool crowded = false;
    if (best) {
      const cv::Point2d c(best->x + 0.5 * best->width, best->y + 0.5 * best->height);
      for (const Detection& d : dets) {
        if (d.box_px == *best) continue;
        const cv::Point2d e(d.box_px.x + 0.5 * d.box_px.width, d.box_px.y + 0.5 * d.box_px.height);
        crowded = crowded || std::hypot(c.x - e.x, c.y - e.y) < 0.8 * best->height;
      }
    }
    chain.push_back(best && second < 0.2 && !crowded ? best : std::nullopt);
  }
  return chain;
}

/// Detections of the first frame that walk (the chained box moves > 15 px) and whose identity
/// is unambiguous on at least 30 of the frames.
std::vector<Detection> walkingPeople() {
  std::vector<Detection> out;
  for (const Detection& d : data().dets.front()) {
    const auto chain = groundTruthChain(d.box_px);
    int found = 0;
    cv::Rect2d last_seen = d.box_px;
    for (const auto& c : chain) {
      if (c) last_seen = *c, ++found;
    }
    const double moved = std::hypot(last_seen.x - d.box_px.x, last_seen.y - d.box_px.y);
    if (found >= 30 && moved > 15) out.push_back(d);
  }
  return out;
}

class TrackerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(std::filesystem::exists(test::modelPath())) << test::kFetchHint;
    ASSERT_EQ(static_cast<int>(data().frames.size()), kFrames + 1)
        << "could not read " << test::vtestPath() << " (Debian package opencv-doc)";
  }
};

double fractionGood(const TrackerConfig& config, const Detection& start, int* evaluated,
                    int* detector_calls) {
  const auto chain = groundTruthChain(start.box_px);
  auto replay = std::make_shared<ReplayDetector>(&data().dets);
  ActorTracker tracker(config, replay);
  tracker.setTarget(data().frames[0], start, 0.0);
  int good = 0;
  *evaluated = 0;
  for (int i = 1; i <= kFrames; ++i) {
    replay->frame = i;
    const TrackOutput out = tracker.update(data().frames[static_cast<size_t>(i)], 0.1 * i);
    if (!chain[static_cast<size_t>(i)]) continue;  // missed by the detector, or ambiguous
    ++*evaluated;
    if (out.valid && iou(out.box_px, *chain[static_cast<size_t>(i)]) >= 0.5) ++good;
  }
  *detector_calls = replay->calls;
  return static_cast<double>(good) / std::max(*evaluated, 1);
}

double pooledFraction(const TrackerConfig& c, int* evaluated_total, int* calls_total) {
  int good = 0;
  *evaluated_total = 0;
  *calls_total = 0;
  for (const Detection& d : walkingPeople()) {
    int evaluated = 0, calls = 0;
    const double f = fractionGood(c, d, &evaluated, &calls);
    good += static_cast<int>(std::lround(f * evaluated));
    *evaluated_total += evaluated;
    *calls_total += calls;
    std::printf("[ tracker ] %s start %.0f,%.0f %.0fx%.0f: IoU>=0.5 on %.2f of %d scored frames, "
                "%d detector runs\n", c.backend.c_str(), d.box_px.x, d.box_px.y, d.box_px.width,
                d.box_px.height, f, evaluated, calls);
  }
  return static_cast<double>(good) / std::max(*evaluated_total, 1);
}

void kcfWithRedetectionKeepsIouOnNinetyPercentOfFrames() {
  // Every walking pedestrian of vtest frame 100 in turn, over the next 100 frames; scored on the
  // frames where the detector's box of that person is unambiguous (nobody right beside).
  // Starts 345,198 and 376,178 cross at once and both chains follow the man in jeans; at
  // 5.5-5.7 s a woman walking the other way crosses him while he passes behind the sign (a box
  // for each and a merged one; his thumbnail turns negative): the ambiguous-association and
  // appearance rules of the policy (docs/vision.md, "Tracker, vtest frames 100-200").
  ASSERT_GE(walkingPeople().size(), 3u);
  TrackerConfig c;
  c.backend = "kcf";
  c.detect_every_n_frames = 5;
  // Scored against the detector's own boxes, so the tracker is re-initialised on every
  // associated detection (the flight default does not: on drone footage the detector's boxes
  // are worse than CSRT's, docs/vision.md).
  c.reinit_on_detection_iou = c.min_association_iou;
  int evaluated = 0, calls = 0;
  const double frac = pooledFraction(c, &evaluated, &calls);
  EXPECT_GE(evaluated, 120);
  EXPECT_GE(frac, 0.9) << "scored " << evaluated << " frames";
  // The detector ran on about every 5th frame (plus frames where KCF reported failure).
  const double runs_per_track = static_cast<double>(calls) / walkingPeople().size();
  EXPECT_LE(runs_per_track, 40);
  EXPECT_GE(runs_per_track, 19);
}

void csrtBackendAlsoTracks() {
  TrackerConfig c;
  c.backend = "csrt";
  c.reinit_on_detection_iou = c.min_association_iou;  // as above
  int evaluated = 0, calls = 0;
  EXPECT_GE(pooledFraction(c, &evaluated, &calls), 0.9);
}

void upscaledSearchWindowHelpsBareKcfOnSmallPedestrians() {
  // Bare BoxTracker (no re-detection) for 30 frames from every pedestrian taller than 50 px:
  // frames on which it reports a box with IoU >= 0.5 to the person's detection, up-scaled
  // (min_template_px 64, detect_thresh 0.2) vs. OpenCV's KCF as is (native scale, 0.5).
  auto held_fraction = [](double min_template_px, double detect_threshold) {
    TrackerConfig c;
    c.backend = "kcf";  // the study is about KCF's template size
    c.min_template_px = min_template_px;
    c.kcf_detect_threshold = detect_threshold;
    int total = 0, held = 0;
    for (const Detection& d : data().dets.front()) {
      if (d.box_px.height < 50) continue;
      const auto chain = groundTruthChain(d.box_px);
      BoxTracker t(c);
      EXPECT_TRUE(t.init(data().frames[0], d.box_px));
      for (int i = 1; i <= 30; ++i) {
        const auto box = t.update(data().frames[static_cast<size_t>(i)]);
        if (!chain[static_cast<size_t>(i)]) continue;
        ++total;
        held += box && iou(*box, *chain[static_cast<size_t>(i)]) >= 0.5;
      }
    }
    std::printf("[ tracker ] bare KCF, min_template_px %.0f, detect_thresh %.1f: %d of %d frames "
                "held\n", min_template_px, detect_threshold, held, total);
    return static_cast<double>(held) / std::max(total, 1);
  };
  const double upscaled = held_fraction(64, 0.2);
  const double native = held_fraction(1, 0.5);  // OpenCV's defaults
  EXPECT_GE(upscaled, 0.75);
  EXPECT_GT(upscaled, native + 0.2);
}

// One test case (one process) for the three vtest studies: the 101 detector runs they share
// are the slow part.
TEST_F(TrackerTest, VtestPedestrians) {
  {
    SCOPED_TRACE("KCF with re-detection keeps IoU >= 0.5 on >= 90 % of frames");
    kcfWithRedetectionKeepsIouOnNinetyPercentOfFrames();
  }
  {
    SCOPED_TRACE("CSRT backend also tracks");
    csrtBackendAlsoTracks();
  }
  {
    SCOPED_TRACE("up-scaled search window helps bare KCF on small pedestrians");
    upscaledSearchWindowHelpsBareKcfOnSmallPedestrians();
  }
}

TEST(TrackerPolicyTest, AcquiresDetectsEveryNAndDeclaresLossAfterTimeout) {
  // Backend "none": the policy alone (association to detections every frame).
  std::vector<std::vector<Detection>> dets(30);
  for (int i = 0; i < 10; ++i) dets[static_cast<size_t>(i)] = {{cv::Rect2d(100 + 2 * i, 50, 20, 40), 0, 0.8}};
  // Frames 10..29: the person vanishes.
  auto replay = std::make_shared<ReplayDetector>(&dets);
  TrackerConfig c;
  c.backend = "none";
  c.lost_timeout_s = 0.5;
  ActorTracker tracker(c, replay);
  const cv::Mat img(200, 300, CV_8UC3, cv::Scalar(0, 0, 0));
  TrackOutput out;
  for (int i = 0; i < 10; ++i) {
    replay->frame = i;
    out = tracker.update(img, 0.1 * i);
    EXPECT_TRUE(out.valid) << i;
    EXPECT_EQ(out.state, TrackState::kTracking);
    EXPECT_NEAR(out.box_px.x, 100 + 2 * i, 1e-9);
    EXPECT_EQ(out.track_id, 0);
  }
  int lost = 0;
  for (int i = 10; i < 30; ++i) {
    replay->frame = i;
    out = tracker.update(img, 0.1 * i);
    EXPECT_FALSE(out.valid);
    if (out.state == TrackState::kLost) {
      ++lost;
      EXPECT_NEAR(out.lost_since_s, 1.0, 1e-9);  // the first frame without the person
      EXPECT_TRUE(out.detect_next_frame);        // detector every frame while lost
    }
  }
  EXPECT_EQ(out.state, TrackState::kSearching);
  EXPECT_GE(lost, 4);   // 0.5 s at 10 Hz
  EXPECT_LE(lost, 6);
  EXPECT_EQ(tracker.stats().drops, 1);
  EXPECT_TRUE(tracker.reacquisitions().empty());
  // A new person appears: a new track id.
  dets[29] = {{cv::Rect2d(10, 10, 20, 40), 0, 0.9}};
  replay->frame = 29;
  out = tracker.update(img, 3.0);
  EXPECT_TRUE(out.valid);
  EXPECT_EQ(out.track_id, 1);
  // Time going backwards resets; a bad stamp does not crash.
  out = tracker.update(img, 1.0);
  EXPECT_TRUE(out.valid);
  EXPECT_EQ(out.track_id, 2);
  out = tracker.update(img, std::nan(""));
  EXPECT_FALSE(out.valid);
}

TEST(TrackerPolicyTest, ClassMismatchDoesNotAssociate) {
  std::vector<std::vector<Detection>> dets = {{{cv::Rect2d(100, 50, 20, 40), 0, 0.8}},
                                              {{cv::Rect2d(100, 50, 20, 40), 2, 0.9}}};
  auto replay = std::make_shared<ReplayDetector>(&dets);
  TrackerConfig c;
  c.backend = "none";
  ActorTracker tracker(c, replay);
  const cv::Mat img(200, 300, CV_8UC3, cv::Scalar(0, 0, 0));
  replay->frame = 0;
  EXPECT_TRUE(tracker.update(img, 0.0).valid);
  replay->frame = 1;
  const TrackOutput out = tracker.update(img, 0.1);
  EXPECT_FALSE(out.valid);
  EXPECT_EQ(out.class_id, 0);
}

TEST(TrackerPolicyTest, RejectsBadConfigAndBoxes) {
  TrackerConfig c;
  c.backend = "mosse";
  EXPECT_THROW(BoxTracker{c}, std::invalid_argument);
  c = TrackerConfig();
  c.detect_every_n_frames = 0;
  EXPECT_THROW(BoxTracker{c}, std::invalid_argument);
  BoxTracker t;
  const cv::Mat img(100, 100, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_FALSE(t.init(img, cv::Rect2d(200, 200, 10, 10)));  // outside the image
  EXPECT_FALSE(t.init(cv::Mat(), cv::Rect2d(0, 0, 10, 10)));
  EXPECT_FALSE(t.init(img, cv::Rect2d(std::nan(""), 0, 10, 10)));
  EXPECT_FALSE(t.update(img).has_value());
}

}  // namespace
}  // namespace cinepilot::vision
