#pragma once
/// @file
/// Single-actor tracking between detections: `BoxTracker` wraps OpenCV contrib's KCF (or CSRT)
/// and makes KCF usable on small targets by running it on an up-scaled search window around
/// the target; `ActorTracker` adds the re-detection policy (detector every N frames or when the
/// tracker fails, IoU + class association, loss after a timeout).

#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "cinepilot/vision/detector.hpp"

namespace cinepilot::vision {

struct TrackerConfig {
  /// "kcf" (cv::TrackerKCF), "csrt" (cv::TrackerCSRT) or "none" (no visual tracker: the
  /// detector runs every frame and is associated to the track; for simulated detectors).
  std::string backend = "csrt";
  /// [px] KCF only: the search window is up-scaled so the box's smaller side is at least this
  /// (OpenCV's KCF reports failure on nearly every frame for ~30x70 px pedestrians at native
  /// scale). CSRT resamples its own template (csrt_template_size_px), so it is not up-scaled.
  double min_template_px = 64.0;
  double max_upscale = 4.0;  ///< upper bound of the up-scaling factor (>= 1)
  /// The tracker runs on a crop of this many box sizes around the target (>= 3; KCF's own
  /// padding is 2.5, CSRT's 3), re-anchored (tracker re-initialised) when the box nears the
  /// crop border. Running on a crop, not the frame, is what keeps CSRT cheap on small targets:
  /// it resamples the whole image it is given by template_size / box size.
  double search_window_scale = 6.0;
  double kcf_detect_threshold = 0.2;  ///< KCF peak response below which it reports failure
  /// CSRT: side of the (square-equivalent) template in its resampled image [px]; OpenCV's
  /// default 200 costs ~2x the time for no gain on the measured sequences (docs/vision.md).
  double csrt_template_size_px = 100.0;
  /// CSRT: cap on its feature grid side (template / cell). CSRT's cell is ceil(area / 400) px
  /// (1..4), so without the cap a 17x50 px box runs on a 33x33 grid and a 14x11 px box on
  /// 39x39 vs 25x25 for a large one; the cost grows with the grid's area.
  double csrt_max_grid_cells = 30;
  int csrt_number_of_scales = 9;       ///< CSRT scale-filter scales (OpenCV default 33)
  double csrt_scale_step = 1.04;       ///< ratio between them (OpenCV default 1.02)
  bool csrt_use_segmentation = false;  ///< colour-histogram mask (costs ~25 % of the update)
  /// [px^2] CSRT: boxes smaller than this are up-scaled (at most max_upscale) on a crop so
  /// CSRT uses its 4-px feature cell (its cell is ceil(area / 400) px, capped at 4), which
  /// costs less. 0 (default): never; measured on truck4_1 (14x11 px) up-scaling by 3.7 cut
  /// precision from 1.00 to 0.21 (docs/vision.md), so CSRT always gets the whole frame.
  double csrt_min_area_px2 = 0;
  /// [px] CSRT on an up-scaled crop: minimum crop side in frame pixels (fewer re-anchors).
  double csrt_min_window_px = 160;
  int detect_every_n_frames = 5;  ///< run the detector at least every N frames (>= 1)
  /// While the target is lost, run the detector on every frame (whatever N is) until it is
  /// re-acquired or dropped.
  bool detect_every_frame_while_lost = true;
  double min_association_iou = 0.3;  ///< [0, 1] detection <-> tracked box association gate
  /// Re-acquisition gate: a detection's centre must be within this many box diagonals of the
  /// forecast centre (the world filter's prediction when given, else the image-space
  /// constant-velocity forecast of the last box) ...
  double reacquire_distance_diagonals = 1.0;
  /// ... growing by this many diagonals per second lost (the forecast's uncertainty grows).
  double reacquire_gate_growth_per_s = 2.0;
  /// Re-acquired box size must be within this factor of the last box (>= 1) in both sides.
  double reacquire_max_size_ratio = 2.0;
  /// [-1, 1] a re-acquired box must also look like the target: normalised cross-correlation
  /// of its colour thumbnail with the target's (updated while tracking). A patch with no
  /// texture (e.g. a blank simulated frame) cannot be judged and passes.
  double reacquire_min_appearance = 0.3;
  /// [-1, 1] the visual tracker's box is trusted only while its thumbnail correlates with the
  /// target's at least this much; below it the detector runs on that frame and the target is
  /// declared lost (KCF / CSRT can lock onto background and still report success) unless a
  /// detection of its class overlaps the box by min_association_iou: a target covered by a
  /// sign or a passer-by changes its thumbnail, not its detection.
  double track_min_appearance = 0.0;
  double appearance_learning_rate = 0.1;  ///< [0, 1] thumbnail update per trusted frame
  /// Once associated with a detection of IoU >= this, the tracker is re-initialised on the
  /// detection's box (size correction); > 1 disables. Never when the association is ambiguous
  /// (two or more detections confirm the tracked box: people crossing, and a merged box of
  /// them; the best IoU may be the passer-by's), nor does such a run count for the re-size.
  double reinit_on_detection_iou = 2.0;
  double lost_timeout_s = 2.0;  ///< [s] lost for this long -> target dropped (searching)
  /// A detection that contradicts the tracker (same class, inside the re-acquisition gate, not
  /// overlapping the tracked box, looking like the target while the tracked box's thumbnail
  /// correlates < reacquire_min_appearance) this many detector runs in a row makes the tracker
  /// switch to it (>= 1).
  int max_unconfirmed_detections = 2;
  /// After this many detector runs in a row that did not confirm the tracked box, a
  /// contradicting detection (as above: class, gate, size, looking like the target) is a rival
  /// even while the tracked box still correlates with the target's thumbnail: CSRT sliding
  /// onto the ground beside a walking person keeps a correlation of 0.3-0.5 while the detector
  /// sees the person 60-300 px away run after run (UAV123 person12_1, docs/vision.md). A
  /// target that is really detected confirms the track and resets the count, so a neighbour
  /// is only taken when the target itself is missed this many times. 0 disables (>= 0).
  int switch_after_unconfirmed_detections = 3;
  /// A detection of the target's class whose centre lies inside the tracked box (and not
  /// overlapping any better) confirms the track even below min_association_iou: the tracker
  /// holds the target but with the wrong size (KCF keeps its initial size; an actor riding
  /// away shrinks 4x in 2 s and the IoU of the correct detection falls to 0.1).
  bool confirm_by_containment = true;
  /// Confirmed with an IoU below this on this many detector runs in a row
  /// (resize_after_detections) -> the tracker is re-initialised on the detection's box, so a
  /// box whose size has gone wrong is corrected, while single bad detector boxes are not
  /// adopted (on oblique drone views NanoDet's boxes are worse than CSRT's; docs/vision.md).
  double resize_below_iou = 0.5;
  /// ... and only when the detection's size differs from the tracked box's by at least this
  /// linear factor (sqrt of the area ratio, either way; >= 1). A box whose size has gone wrong
  /// is off by 2-4x (forest_biker: 2.5); NanoDet's boxes of a walking person seen obliquely
  /// from a drone are 1.4x the true box (UAV123 person12_1), and adopting one of them made
  /// CSRT drift off the person 5 s later (docs/vision.md).
  double resize_min_scale_ratio = 1.6;
  int resize_after_detections = 2;  ///< (>= 1)
  /// [s] The visual tracker's box is trusted only if a detection confirmed it within this
  /// time, once the detector has run at least twice since: KCF / CSRT slide onto a trunk or
  /// the ground when the actor passes behind a tree and keep reporting success. 0 disables
  /// (a detector that misses small targets for long stretches would drop good tracks; the
  /// flight defaults set 1 s).
  double max_unconfirmed_s = 0.0;
  /// Learn the appearance thumbnail only on frames a detection confirmed (else it learns the
  /// background a drifting tracker slid onto, and the appearance gates stop catching drift).
  bool learn_appearance_only_when_confirmed = true;
  /// Re-acquisition gate from the world forecast: when the caller gives the forecast's image
  /// uncertainty (predicted_sigma_px), the gate is max(this many sigmas, the box-diagonal
  /// gate at zero time lost), instead of the fixed growth per second.
  double reacquire_gate_sigmas = 3.0;
  /// A new target found without a forecast to check it against is acquired only after this
  /// many detector runs in a row saw it (overlapping boxes): one spurious detection must not
  /// become the actor (>= 1; 1 = at once; the flight defaults use 2).
  int acquire_confirmations = 1;
  int target_class = -1;             ///< COCO class to acquire; -1: any detected class
  double min_target_height_px = 12;  ///< [px] smaller detections are not acquired
  /// Detector runs on a square crop around the forecast while a target is held (the tiny
  /// targets of high-altitude footage vanish when the whole frame is shrunk to the network's
  /// input); side max(roi_min_px, roi_box_multiple x the box's larger side), clipped to the
  /// image. While lost, every other run is on the whole frame. false: whole frame always.
  bool roi_detection = true;
  double roi_min_px = 416;
  double roi_box_multiple = 8;
};

/// One loss of the target and how long it took to get it back.
struct Reacquisition {
  double lost_at_s = 0;        ///< stamp of the first frame without the target
  double reacquired_at_s = 0;  ///< stamp of the frame that re-acquired it
  int frames_lost = 0;         ///< frames between the two (the re-acquiring one excluded)
  double duration_s() const { return reacquired_at_s - lost_at_s; }
};

/// Counters of the tracking policy (for logs / reports; libraries do not print).
struct TrackerStats {
  int frames = 0;
  int detector_runs = 0;
  int roi_detector_runs = 0;      ///< of which on a crop around the forecast
  int losses = 0;                 ///< transitions tracking -> lost
  int reacquisitions = 0;         ///< lost -> tracking
  int drops = 0;                  ///< lost for lost_timeout_s -> target dropped
  int rejected_far = 0;           ///< candidate detections outside the gate
  int rejected_appearance = 0;    ///< ... inside it but not looking like the target
  int rejected_size = 0;          ///< ... with an implausible size change
  int appearance_losses = 0;      ///< tracker box distrusted on appearance, no detection on it
  int switches_to_detection = 0;  ///< contradicting detections adopted
  int resizes = 0;                ///< box re-initialised on a containing detection
  int unconfirmed_losses = 0;     ///< tracker box not confirmed for max_unconfirmed_s
  int gated_acquisitions = 0;     ///< new targets acquired inside the forecast gate
};

/// Tracks one box with KCF/CSRT on an up-scaled search window. Not thread-safe.
class BoxTracker {
 public:
  explicit BoxTracker(const TrackerConfig& config = {});
  ~BoxTracker();
  BoxTracker(BoxTracker&&) noexcept;
  BoxTracker& operator=(BoxTracker&&) noexcept;

  /// Starts tracking `box_px` (clipped to the image). Returns false for an empty image or a
  /// box with no area inside it.
  bool init(const cv::Mat& bgr, const cv::Rect2d& box_px);
  /// New box in full-image pixels, or empty when the tracker reports failure (or was never
  /// initialised). The box keeps the initial size (KCF does not estimate scale).
  std::optional<cv::Rect2d> update(const cv::Mat& bgr);
  bool initialised() const;
  /// Scale factor applied to the search window at the last init.
  double scale() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// kSearching: no target. kTracking: box valid this frame. kLost: the target was held and is
/// not seen now (forecast only; the detector runs every frame if
/// `detect_every_frame_while_lost`). kCoasting is kept for callers that match on it; the
/// policy no longer emits it.
enum class TrackState { kSearching, kTracking, kCoasting, kLost };

/// Output of `ActorTracker::update`.
struct TrackOutput {
  TrackState state = TrackState::kSearching;
  bool valid = false;  ///< box_px holds the actor in this frame
  cv::Rect2d box_px;   ///< [px] last known box (stale when !valid)
  int class_id = -1;   ///< COCO class of the target (-1: designated, class unknown)
  double score = 0;    ///< score of the last associated detection
  int track_id = -1;   ///< increments each time a new target is acquired
  bool detector_ran = false;
  bool detector_on_roi = false;  ///< ... on a crop around the forecast (detector_roi_px)
  cv::Rect detector_roi_px;
  bool associated = false;  ///< a detection confirmed the track this frame
  /// The detection that confirmed the tracked box this frame (its own box: box_px stays the
  /// visual tracker's); empty when none did, when the box was re-initialised on it, or when
  /// several detections confirmed it (which one is the target is not known).
  std::optional<cv::Rect2d> confirming_box_px;
  bool reacquired = false;  ///< the target was lost and is back this frame
  bool lost = false;        ///< state == kLost
  /// [s] stamp of the first frame without the target (NaN unless lost)
  double lost_since_s = std::numeric_limits<double>::quiet_NaN();
  double time_lost_s = 0;  ///< [s] stamp - lost_since_s while lost, else 0
  /// The tracker will run the detector on the next frame (lost and detect_every_frame_while_lost,
  /// or no target): the runtime can budget for it.
  bool detect_next_frame = false;
  /// Where the policy expects the target this frame (world filter's forecast when given, else
  /// its own image-space forecast); empty without a target.
  std::optional<cv::Point2d> forecast_centre_px;
  double appearance = 0;  ///< [-1, 1] thumbnail correlation of the reported box (if any)
  /// A new target was acquired this frame inside the caller's forecast gate (the same actor,
  /// found again after a drop: the caller may keep its world filter).
  bool acquired_near_forecast = false;
  double gate_px = 0;       ///< [px] re-acquisition gate radius used this frame (0: none)
  /// Searching without a forecast: the detection waiting to be seen again
  /// (acquire_confirmations) before it becomes the target. A camera that keeps moving (a search
  /// sweep) moves it by more than its own width per frame and it is never confirmed; the
  /// caller holds the camera still while there is one.
  std::optional<cv::Rect2d> candidate_px;
  double detection_ms = 0;  ///< [ms] detector time this frame (0 if it did not run)
  double tracking_ms = 0;   ///< [ms] tracker update + association + re-init time this frame
};

/// Detect/track policy for one actor. The detector is shared (it may be the simulator's).
class ActorTracker {
 public:
  /// @param detector may be null: then only `setTarget` starts a track and nothing re-detects.
  ActorTracker(const TrackerConfig& config, std::shared_ptr<Detector> detector);
  ~ActorTracker();

  /// Processes one frame. Time stamps must not decrease (a decrease resets the track).
  /// @param predicted_centre_px where the world filter expects the target's box centre in this
  ///   frame (empty when unknown). While the target is lost, a detection of the target's class
  ///   near it (or near the image-space forecast) re-acquires the target, even when the camera
  ///   has turned so far that the detection is no longer near the last box.
  /// @param predicted_sigma_px the forecast's 1-sigma uncertainty in the image [px] (from
  ///   the world filter's covariance); when given with predicted_centre_px, the gates scale
  ///   with it, and a new target (after a drop) is acquired only inside that gate.
  TrackOutput update(const cv::Mat& bgr, double stamp_s,
                     const std::optional<cv::Point2d>& predicted_centre_px = std::nullopt,
                     std::optional<double> predicted_sigma_px = std::nullopt);
  /// Forces the target (e.g. chosen by an operator) in the given frame. `target.class_id < 0`
  /// means "class unknown": any actor class associates, and the first associated detection
  /// fixes it. The frame counts as tracked.
  void setTarget(const cv::Mat& bgr, const Detection& target, double stamp_s);
  void reset();
  const TrackerConfig& config() const { return config_; }

  /// Every completed loss -> re-acquisition of the current and earlier tracks, in order.
  const std::vector<Reacquisition>& reacquisitions() const { return reacquisitions_; }
  /// Stamp of the first frame of the current loss, if the target is lost now.
  std::optional<double> lostSince() const;
  const TrackerStats& stats() const { return stats_; }

 private:
  struct Candidate;
  bool acquire(const cv::Mat& bgr, const std::vector<Detection>& dets, double stamp_s,
               const std::optional<cv::Point2d>& near_px, double gate_px);
  bool startBox(const cv::Mat& bgr, const cv::Rect2d& box);
  double appearanceOf(const cv::Mat& bgr, const cv::Rect2d& box) const;
  void learnAppearance(const cv::Mat& bgr, const cv::Rect2d& box, double rate);
  bool classMatches(int class_id) const;
  cv::Point2d imageForecast(double stamp_s) const;
  void noteTracked(const cv::Rect2d& box, double stamp_s);

  TrackerConfig config_;
  std::shared_ptr<Detector> detector_;
  BoxTracker box_tracker_;
  bool has_target_ = false;
  bool lost_ = false;
  double lost_since_s_ = 0;
  int frames_lost_ = 0;
  cv::Rect2d last_box_;
  double last_box_stamp_s_ = 0;
  cv::Point2d velocity_pxps_{0, 0};  ///< image-space velocity of the box centre
  bool has_velocity_ = false;
  cv::Mat thumbnail_;  ///< target appearance (CV_32F, zero mean, unit norm)
  int class_id_ = -1;
  double score_ = 0;
  double last_stamp_s_ = -1e300;
  int frames_since_detection_ = 0;
  int detector_runs_while_lost_ = 0;
  int contradictions_ = 0;
  std::optional<cv::Rect2d> last_rival_box_;  ///< the last run's rival (chaining)
  int size_disagreements_ = 0;
  std::optional<Detection> pending_;  ///< candidate target seen by pending_runs_ runs in a row
  int pending_runs_ = 0;
  double last_confirmed_s_ = 0;  ///< stamp of the last detection that confirmed the box
  int detector_runs_unconfirmed_ = 0;
  int track_id_ = -1;
  std::vector<Reacquisition> reacquisitions_;
  TrackerStats stats_;
};

}  // namespace cinepilot::vision
