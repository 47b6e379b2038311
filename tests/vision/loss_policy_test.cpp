// The loss policy of ActorTracker (docs/vision.md, "Losing and finding the actor"): a tracker
// box the detector does not confirm is distrusted, a box of the wrong size is corrected by a
// containing detection, two detections on the box confirm it without replacing it, a detection
// on the box outweighs its thumbnail, a lost target is re-acquired only inside the forecast's
// gate, a new target with no forecast must be seen twice; and the loss summary the report is
// built from.
#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "cinepilot/vision/dnn_detector.hpp"  // iou
#include "cinepilot/vision/tracker.hpp"
#include "cinepilot/vision/tracking_metrics.hpp"

namespace cinepilot::vision {
namespace {

/// Returns whatever the test put in `next` (once per call).
class ScriptedDetector : public Detector {
 public:
  std::vector<Detection> detect(const cv::Mat&) override {
    ++calls;
    return next;
  }
  std::string name() const override { return "scripted"; }
  std::vector<Detection> next;
  int calls = 0;
};

/// A static frame with a textured target at `box` on a textured background, so a visual
/// tracker has something to hold.
cv::Mat texturedFrame(const cv::Rect& box) {
  cv::Mat img(360, 480, CV_8UC3);
  cv::RNG rng(7);
  rng.fill(img, cv::RNG::UNIFORM, cv::Scalar(60, 90, 60), cv::Scalar(110, 150, 110));
  cv::GaussianBlur(img, img, cv::Size(5, 5), 1.5);
  cv::Mat target = img(box);
  for (int y = 0; y < target.rows; ++y) {
    for (int x = 0; x < target.cols; ++x) {
      const bool dark = ((x / 6) + (y / 6)) % 2 == 0;
      target.at<cv::Vec3b>(y, x) = dark ? cv::Vec3b(20, 20, 160) : cv::Vec3b(230, 230, 240);
    }
  }
  return img;
}

/// KCF with the detector on every frame: each update is one detector run.
TrackerConfig kcfDetectingEveryFrame() {
  TrackerConfig c;
  c.backend = "kcf";
  c.detect_every_n_frames = 1;
  return c;
}

TEST(LossSummaryTest, CountsLossesReacquisitionTimesAndTheOpenLoss) {
  std::vector<TrackFrame> f;
  // Not held before the first acquisition (no loss), then held, lost 0.3 s, held, lost to the end.
  const std::vector<int> held = {0, 0, 1, 1, 0, 0, 0, 1, 1, 0, 0};
  for (std::size_t i = 0; i < held.size(); ++i) f.push_back({0.1 * i, held[i] == 1});
  const LossSummary s = summarizeLosses(f);
  EXPECT_EQ(s.frames, 11);
  EXPECT_EQ(s.frames_held, 4);
  EXPECT_EQ(s.losses, 2);
  ASSERT_EQ(s.reacquire_s.size(), 1u);
  EXPECT_NEAR(s.reacquire_s[0], 0.3, 1e-9);  // lost at 0.4, back at 0.7
  EXPECT_TRUE(s.lost_at_end);
  EXPECT_NEAR(s.open_loss_s, 0.1, 1e-9);  // lost at 0.9, last frame 1.0
  EXPECT_NEAR(s.longest_loss_s, 0.3, 1e-9);
  // Never acquired: no losses; decreasing and NaN stamps skipped.
  const LossSummary none = summarizeLosses({{0, false}, {0.1, false}});
  EXPECT_EQ(none.losses, 0);
  EXPECT_FALSE(none.lost_at_end);
  const LossSummary bad = summarizeLosses({{0.2, true}, {0.1, false}, {std::nan(""), false}});
  EXPECT_EQ(bad.frames, 1);
  EXPECT_EQ(bad.losses, 0);
}

TEST(LossPolicyTest, ContainingDetectionResizesAWrongSizedBox) {
  // KCF keeps its initial size: the actor shrank (rode away), the detector's box is inside the
  // tracked one with IoU ~0.1. It confirms the track, and after two runs the box is corrected.
  const cv::Rect big(180, 120, 100, 120);
  const cv::Mat img = texturedFrame(big);
  auto det = std::make_shared<ScriptedDetector>();
  TrackerConfig c = kcfDetectingEveryFrame();
  ActorTracker tracker(c, det);
  tracker.setTarget(img, Detection{cv::Rect2d(big), 1, 0.9}, 0.0);
  const cv::Rect2d small(215, 160, 30, 40);  // centre inside the big box, IoU 0.1
  det->next = {{small, 1, 0.8}};
  TrackOutput out = tracker.update(img, 0.1);
  ASSERT_TRUE(out.valid);
  EXPECT_TRUE(out.associated);      // confirmed despite the IoU < min_association_iou
  EXPECT_GT(out.box_px.width, 80);  // one disagreement: not adopted yet
  out = tracker.update(img, 0.2);
  ASSERT_TRUE(out.valid);
  EXPECT_NEAR(out.box_px.width, small.width, 1.0);
  EXPECT_NEAR(out.box_px.height, small.height, 1.0);
  EXPECT_EQ(tracker.stats().resizes, 1);

  // Without containment confirmation the same detections leave the box unconfirmed.
  c.confirm_by_containment = false;
  ActorTracker plain(c, det);
  plain.setTarget(img, Detection{cv::Rect2d(big), 1, 0.9}, 0.0);
  out = plain.update(img, 0.1);
  EXPECT_FALSE(out.associated);
  EXPECT_EQ(plain.stats().resizes, 0);
}

TEST(LossPolicyTest, LooseDetectorBoxesOfTheRightTargetDoNotResizeIt) {
  // NanoDet's boxes of a person seen obliquely from a drone are ~1.4x the true box (shadow,
  // legs): IoU < 0.5 with a right-sized tracked box, run after run. Adopting one made CSRT
  // drift off the person on UAV123 person12_1 (docs/vision.md); a box only re-sizes when the
  // size is off by resize_min_scale_ratio (1.6) or more.
  const cv::Rect box(200, 140, 40, 80);
  const cv::Mat img = texturedFrame(box);
  auto det = std::make_shared<ScriptedDetector>();
  TrackerConfig c = kcfDetectingEveryFrame();
  const cv::Rect2d loose(190, 135, 75, 90);  // contains the box; IoU 0.47, 1.45x its size
  ASSERT_LT(iou(loose, cv::Rect2d(box)), 0.5);
  det->next = {{loose, 0, 0.8}};
  ActorTracker tracker(c, det);
  tracker.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  for (int i = 1; i <= 6; ++i) {
    const TrackOutput out = tracker.update(img, 0.1 * i);
    ASSERT_TRUE(out.valid) << i;
    EXPECT_TRUE(out.associated) << i;  // it still confirms the track
    EXPECT_NEAR(out.box_px.width, box.width, 4.0) << i;
    // ... and is reported as the confirming sighting (what the filter measures, by default).
    ASSERT_TRUE(out.confirming_box_px) << i;
    EXPECT_EQ(*out.confirming_box_px, loose) << i;
  }
  EXPECT_EQ(tracker.stats().resizes, 0);

  // Judged by the IoU alone (the rule before), the same boxes re-size the track.
  c.resize_min_scale_ratio = 1.0;
  ActorTracker by_iou(c, det);
  by_iou.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  TrackOutput last;
  for (int i = 1; i <= 6; ++i) {
    last = by_iou.update(img, 0.1 * i);
    // Re-sized onto the detection on run 2: the box is the detection's, no separate sighting.
    EXPECT_EQ(last.confirming_box_px.has_value(), i != 2) << i;
  }
  EXPECT_EQ(by_iou.stats().resizes, 1);  // on run 2; then the box is the detection's
  EXPECT_NEAR(last.box_px.width, loose.width, 4.0);
}

TEST(LossPolicyTest, TwoDetectionsOnTheBoxConfirmItButDoNotReplaceIt) {
  // People crossing: the detector sees the passer-by and the target merged with her, both on
  // the tracked box, and the best IoU may be hers (vtest: 0.42 against 0.39, docs/vision.md).
  // Even when re-initialising on every confirming detection, the tracker keeps its own box and
  // no detection is reported as the sighting.
  const cv::Rect box(200, 140, 40, 80);
  const cv::Mat img = texturedFrame(box);
  auto det = std::make_shared<ScriptedDetector>();
  TrackerConfig c = kcfDetectingEveryFrame();
  c.reinit_on_detection_iou = c.min_association_iou;
  const cv::Rect2d passer_by(202, 118, 40, 84);  // IoU 0.56
  const cv::Rect2d merged(196, 125, 68, 100);    // IoU 0.47, 1.5x the box's size
  ASSERT_GT(iou(passer_by, cv::Rect2d(box)), iou(merged, cv::Rect2d(box)));
  ASSERT_GE(iou(merged, cv::Rect2d(box)), c.min_association_iou);
  det->next = {{passer_by, 0, 0.8}, {merged, 0, 0.7}};
  ActorTracker tracker(c, det);
  tracker.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  for (int i = 1; i <= 4; ++i) {
    const TrackOutput out = tracker.update(img, 0.1 * i);
    ASSERT_TRUE(out.valid) << i;
    EXPECT_TRUE(out.associated) << i;  // the target is seen
    EXPECT_NEAR(out.box_px.y, box.y, 4.0) << i;
    EXPECT_NEAR(out.box_px.width, box.width, 4.0) << i;
    EXPECT_FALSE(out.confirming_box_px) << i;
  }
  EXPECT_EQ(tracker.stats().resizes, 0);

  // One detection alone is adopted (the re-initialisation this configuration asks for).
  det->next = {{passer_by, 0, 0.8}};
  ActorTracker single(c, det);
  single.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  const TrackOutput out = single.update(img, 0.1);
  EXPECT_TRUE(out.associated);
  EXPECT_EQ(out.box_px, passer_by);
}

TEST(LossPolicyTest, DetectionOnTheTrackerBoxOutweighsItsThumbnail) {
  // A sign covers the upper half of the target: the tracker still holds it, its thumbnail no
  // longer matches the target's. The detector (run because of that) finds the target on the
  // box: still tracked. With nothing detected there, the box is distrusted as before.
  const cv::Rect box(200, 140, 40, 80);
  const cv::Mat img = texturedFrame(box);
  cv::Mat covered = img.clone();
  covered(cv::Rect(190, 130, 60, 50)).setTo(cv::Scalar(150, 140, 20));
  auto det = std::make_shared<ScriptedDetector>();
  TrackerConfig c;
  c.backend = "kcf";
  c.detect_every_n_frames = 5;
  c.track_min_appearance = 0.5;
  det->next = {{cv::Rect2d(196, 138, 46, 84), 0, 0.8}};
  ActorTracker tracker(c, det);
  tracker.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  TrackOutput out = tracker.update(covered, 0.1);
  ASSERT_LT(out.appearance, c.track_min_appearance);  // the thumbnail says "not the target"
  EXPECT_TRUE(out.detector_ran);                      // not on schedule: because of it
  EXPECT_TRUE(out.valid);
  EXPECT_TRUE(out.associated);
  EXPECT_NEAR(out.box_px.x, box.x, 4.0);
  EXPECT_EQ(tracker.stats().appearance_losses, 0);
  EXPECT_EQ(tracker.stats().losses, 0);

  det->next.clear();
  ActorTracker unseen(c, det);
  unseen.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  out = unseen.update(covered, 0.1);
  EXPECT_TRUE(out.detector_ran);
  EXPECT_FALSE(out.valid);
  EXPECT_EQ(unseen.stats().appearance_losses, 1);
  EXPECT_EQ(unseen.stats().losses, 1);
}

TEST(LossPolicyTest, NeverConfirmedTrackerSwitchesToADetectionThatPersists) {
  // The tracker holds a texture the detector never confirms, and the detector sees a person
  // 140 px away run after run. The colour thumbnails cannot tell (the detection looks less like
  // the designated target than the tracked box does): what decides is persistence. After
  // switch_after_unconfirmed_detections (3) unconfirmed runs the detection is a rival; seen
  // again where it was (chained), the tracker switches to it.
  const cv::Rect box(180, 120, 60, 80);
  const cv::Mat img = texturedFrame(box);
  auto det = std::make_shared<ScriptedDetector>();
  TrackerConfig c = kcfDetectingEveryFrame();
  const cv::Rect2d person(320, 122, 60, 78);
  det->next = {{person, 0, 0.8}};
  ActorTracker tracker(c, det);
  tracker.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  int switched_at = -1;
  for (int i = 1; i <= 8 && switched_at < 0; ++i) {
    const TrackOutput out = tracker.update(img, 0.1 * i);
    ASSERT_TRUE(out.valid) << i;
    EXPECT_GT(out.appearance, c.reacquire_min_appearance) << i;  // the tracked box looks right
    if (tracker.stats().switches_to_detection == 1) {
      switched_at = i;
      EXPECT_NEAR(out.box_px.x, person.x, 1.0);
    }
  }
  // Unconfirmed on runs 1, 2, 3; a rival from run 3; the same one again on run 4.
  EXPECT_EQ(switched_at, 4);

  // Switched off, the tracker keeps its box.
  c.switch_after_unconfirmed_detections = 0;
  ActorTracker loyal(c, det);
  loyal.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  for (int i = 1; i <= 8; ++i) EXPECT_NEAR(loyal.update(img, 0.1 * i).box_px.x, box.x, 4.0) << i;
  EXPECT_EQ(loyal.stats().switches_to_detection, 0);

  // A detection that is somewhere else on every run is not persistent: no switch.
  c.switch_after_unconfirmed_detections = 3;
  ActorTracker steady(c, det);
  steady.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  for (int i = 1; i <= 8; ++i) {
    det->next = {{i % 2 == 0 ? person : cv::Rect2d(60, 240, 60, 78), 0, 0.8}};
    EXPECT_NEAR(steady.update(img, 0.1 * i).box_px.x, box.x, 4.0) << i;
  }
  EXPECT_EQ(steady.stats().switches_to_detection, 0);
}

TEST(LossPolicyTest, UnconfirmedTrackerBoxIsDeclaredLost) {
  // The visual tracker holds a texture, but the detector never finds the target there (it
  // slid onto a trunk): after max_unconfirmed_s the box is no longer trusted.
  const cv::Rect box(180, 120, 60, 80);
  const cv::Mat img = texturedFrame(box);
  auto det = std::make_shared<ScriptedDetector>();
  TrackerConfig c;
  c.backend = "kcf";
  c.detect_every_n_frames = 2;
  c.max_unconfirmed_s = 0.5;
  ActorTracker tracker(c, det);
  tracker.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  int first_invalid = -1;
  for (int i = 1; i <= 15; ++i) {
    const TrackOutput out = tracker.update(img, 0.1 * i);
    if (!out.valid && first_invalid < 0) first_invalid = i;
  }
  // Confirmed at 0.0; unconfirmed runs at 0.2, 0.4 (>= 2); > 0.5 s at 0.6.
  EXPECT_EQ(first_invalid, 6);
  EXPECT_EQ(tracker.stats().unconfirmed_losses, 1);
  EXPECT_EQ(tracker.stats().losses, 1);

  // With the check off (library default), the same run keeps the box.
  c.max_unconfirmed_s = 0;
  ActorTracker trusting(c, det);
  trusting.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  for (int i = 1; i <= 15; ++i) EXPECT_TRUE(trusting.update(img, 0.1 * i).valid) << i;

  // A confirming detection keeps the box trusted.
  c.max_unconfirmed_s = 0.5;
  ActorTracker confirmed2(c, det);
  confirmed2.setTarget(img, Detection{cv::Rect2d(box), 0, 0.9}, 0.0);
  det->next = {{cv::Rect2d(box), 0, 0.8}};
  for (int i = 1; i <= 15; ++i) EXPECT_TRUE(confirmed2.update(img, 0.1 * i).valid) << i;
}

TEST(LossPolicyTest, ReacquisitionGateFollowsTheForecastUncertainty) {
  // Backend none: the detector every frame. The target vanishes; a detection 150 px from the
  // forecast is rejected while the forecast is sure (sigma 10 px) and accepted when it is not
  // (sigma 80 px: gate 240 px).
  const cv::Mat img(360, 480, CV_8UC3, cv::Scalar(0, 0, 0));
  auto det = std::make_shared<ScriptedDetector>();
  TrackerConfig c;
  c.backend = "none";
  ActorTracker tracker(c, det);
  det->next = {{cv::Rect2d(100, 100, 20, 40), 0, 0.9}};
  ASSERT_TRUE(tracker.update(img, 0.0).valid);
  det->next = {};
  EXPECT_TRUE(tracker.update(img, 0.1).lost);
  const cv::Point2d forecast(110, 120);
  det->next = {{cv::Rect2d(250, 100, 20, 40), 0, 0.9}};  // centre 150 px away
  TrackOutput out = tracker.update(img, 0.2, forecast, 10.0);
  EXPECT_FALSE(out.valid);
  EXPECT_NEAR(out.gate_px, std::max(std::hypot(20.0, 40.0), 3 * 10.0), 1e-9);
  out = tracker.update(img, 0.3, forecast, 80.0);
  EXPECT_TRUE(out.valid);
  EXPECT_TRUE(out.reacquired);
  EXPECT_NEAR(out.gate_px, 240.0, 1e-9);
  ASSERT_EQ(tracker.reacquisitions().size(), 1u);
  EXPECT_NEAR(tracker.reacquisitions()[0].duration_s(), 0.2, 1e-9);
}

TEST(LossPolicyTest, DroppedTargetIsFoundAgainOnlyNearTheForecast) {
  const cv::Mat img(360, 480, CV_8UC3, cv::Scalar(0, 0, 0));
  auto det = std::make_shared<ScriptedDetector>();
  TrackerConfig c;
  c.backend = "none";
  c.lost_timeout_s = 0.3;
  ActorTracker tracker(c, det);
  det->next = {{cv::Rect2d(100, 100, 20, 40), 0, 0.9}};
  ASSERT_TRUE(tracker.update(img, 0.0).valid);
  det->next = {};
  TrackOutput out;
  for (int i = 1; i <= 5; ++i) out = tracker.update(img, 0.1 * i);
  ASSERT_EQ(out.state, TrackState::kSearching);  // dropped
  // Another person far from where the world filter expects the actor: not the actor.
  const cv::Point2d forecast(160, 120);
  det->next = {{cv::Rect2d(400, 250, 20, 40), 0, 0.95}};
  out = tracker.update(img, 0.6, forecast, 15.0);
  EXPECT_FALSE(out.valid);
  // The actor inside the gate (and the other person still there): acquired, flagged as the same
  // actor.
  det->next = {{cv::Rect2d(400, 250, 20, 40), 0, 0.95}, {cv::Rect2d(150, 100, 20, 40), 0, 0.7}};
  out = tracker.update(img, 0.7, forecast, 15.0);
  ASSERT_TRUE(out.valid);
  EXPECT_TRUE(out.acquired_near_forecast);
  EXPECT_NEAR(out.box_px.x, 150, 1e-9);
  EXPECT_EQ(tracker.stats().gated_acquisitions, 1);
}

TEST(LossPolicyTest, NewTargetWithoutForecastMustBeSeenTwice) {
  const cv::Mat img(360, 480, CV_8UC3, cv::Scalar(0, 0, 0));
  auto det = std::make_shared<ScriptedDetector>();
  TrackerConfig c;
  c.backend = "none";
  c.acquire_confirmations = 2;
  ActorTracker tracker(c, det);
  det->next = {{cv::Rect2d(300, 50, 60, 60), 0, 0.5}};  // a one-frame false positive
  EXPECT_FALSE(tracker.update(img, 0.0).valid);
  det->next = {{cv::Rect2d(100, 100, 20, 40), 0, 0.9}};  // the actor, first sighting
  const TrackOutput first = tracker.update(img, 0.1);
  EXPECT_FALSE(first.valid);
  // ... reported as the candidate waiting for its confirmation (the caller holds the camera).
  ASSERT_TRUE(first.candidate_px.has_value());
  EXPECT_NEAR(first.candidate_px->x, 100, 1e-9);
  det->next = {{cv::Rect2d(102, 100, 20, 40), 0, 0.9}};  // again, overlapping
  const TrackOutput out = tracker.update(img, 0.2);
  EXPECT_TRUE(out.valid);
  EXPECT_FALSE(out.candidate_px.has_value());
  EXPECT_NEAR(out.box_px.x, 102, 1e-9);
  // At once with the library default.
  ActorTracker eager(TrackerConfig{.backend = "none"}, det);
  EXPECT_TRUE(eager.update(img, 0.0).valid);
}

TEST(LossPolicyTest, RejectsBadPolicyConfig) {
  TrackerConfig c;
  c.max_unconfirmed_s = -1;
  EXPECT_THROW(BoxTracker{c}, std::invalid_argument);
  c = TrackerConfig{};
  c.resize_after_detections = 0;
  EXPECT_THROW(BoxTracker{c}, std::invalid_argument);
  c = TrackerConfig{};
  c.resize_min_scale_ratio = 0.9;
  EXPECT_THROW(BoxTracker{c}, std::invalid_argument);
  c = TrackerConfig{};
  c.switch_after_unconfirmed_detections = -1;
  EXPECT_THROW(BoxTracker{c}, std::invalid_argument);
  c = TrackerConfig{};
  c.acquire_confirmations = 0;
  EXPECT_THROW(BoxTracker{c}, std::invalid_argument);
  c = TrackerConfig{};
  c.reacquire_gate_sigmas = 0;
  EXPECT_THROW(BoxTracker{c}, std::invalid_argument);
  // A NaN sigma is ignored (falls back to the growth per second), not a crash.
  auto det = std::make_shared<ScriptedDetector>();
  ActorTracker tracker(TrackerConfig{.backend = "none"}, det);
  const cv::Mat img(100, 100, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_FALSE(tracker.update(img, 0.0, cv::Point2d(50, 50), std::nan("")).valid);
}

}  // namespace
}  // namespace cinepilot::vision
