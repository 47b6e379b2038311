#pragma once
/// @file
/// Single-actor tracking between detections: `BoxTracker` wraps OpenCV contrib's KCF (or CSRT)
/// and makes KCF usable on small targets by running it on an up-scaled search window around
/// the target; `ActorTracker` adds the re-detection policy (detector every N frames or when the
/// tracker fails, IoU + class association, loss after a timeout).

#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "cinepilot/vision/detector.hpp"

namespace cinepilot::vision {

struct TrackerConfig {
  /// "kcf" (cv::TrackerKCF), "csrt" (cv::TrackerCSRT) or "none" (no visual tracker: the
  /// detector runs every frame and is associated to the track; for simulated detectors).
  std::string backend = "kcf";
  /// [px] the search window is up-scaled so the box's smaller side is at least this (OpenCV's
  /// KCF reports failure on nearly every frame for ~30x70 px pedestrians at native scale).
  double min_template_px = 64.0;
  double max_upscale = 3.0;           ///< upper bound of that scale factor (>= 1)
  /// The tracker runs on a crop of this many box sizes around the target (>= 3; KCF's own
  /// padding is 2.5), re-anchored when the box nears the crop border.
  double search_window_scale = 4.0;
  double kcf_detect_threshold = 0.2;  ///< KCF peak response below which it reports failure
  int detect_every_n_frames = 5;      ///< run the detector at least every N frames (>= 1)
  double min_association_iou = 0.3;   ///< [0, 1] detection <-> track association gate
  /// When the tracker has failed, a detection whose centre is within this many box diagonals of
  /// the last box also associates (the target moved while the tracker lost it).
  double reacquire_distance_diagonals = 1.0;
  double lost_timeout_s = 2.0;        ///< [s] no confirming detection for this long -> lost
  /// After this many consecutive detector runs that do not confirm the tracker's box, the box
  /// is reported invalid (coasting) until a detection re-acquires it (>= 1).
  int max_unconfirmed_detections = 2;
  int target_class = -1;              ///< COCO class to acquire; -1: any detected class
  double min_target_height_px = 12;   ///< [px] smaller detections are not acquired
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

enum class TrackState { kSearching, kTracking, kCoasting };

/// Output of `ActorTracker::update`.
struct TrackOutput {
  TrackState state = TrackState::kSearching;
  bool valid = false;        ///< box_px holds the actor in this frame
  cv::Rect2d box_px;         ///< [px] last known box (stale when !valid)
  int class_id = -1;         ///< COCO class of the target
  double score = 0;          ///< score of the last associated detection
  int track_id = -1;         ///< increments each time a new target is acquired
  bool detector_ran = false;
  bool associated = false;   ///< a detection confirmed the track this frame
  double detection_ms = 0;   ///< [ms] detector time this frame (0 if it did not run)
  double tracking_ms = 0;    ///< [ms] tracker update + re-init time this frame
};

/// Detect/track policy for one actor. The detector is shared (it may be the simulator's).
class ActorTracker {
 public:
  /// @param detector may be null: then only `setTarget` starts a track and nothing re-detects.
  ActorTracker(const TrackerConfig& config, std::shared_ptr<Detector> detector);
  ~ActorTracker();

  /// Processes one frame. Time stamps must not decrease (a decrease resets the track).
  /// @param predicted_centre_px where the world filter expects the target's box centre in this
  ///   frame (empty when unknown). While the visual tracker has failed or is unconfirmed, a
  ///   detection of the target's class near it (within `reacquire_distance_diagonals` box
  ///   diagonals) re-acquires the target, even when the camera has turned so far that the
  ///   detection is no longer near the last box.
  TrackOutput update(const cv::Mat& bgr, double stamp_s,
                     const std::optional<cv::Point2d>& predicted_centre_px = std::nullopt);
  /// Forces the target (e.g. chosen by an operator) in the frame last passed to update / the
  /// given frame.
  void setTarget(const cv::Mat& bgr, const Detection& target, double stamp_s);
  void reset();
  const TrackerConfig& config() const { return config_; }

 private:
  bool acquire(const cv::Mat& bgr, const std::vector<Detection>& dets, double stamp_s);

  TrackerConfig config_;
  std::shared_ptr<Detector> detector_;
  BoxTracker box_tracker_;
  bool has_target_ = false;
  bool tracker_failed_ = false;
  cv::Rect2d last_box_;
  int class_id_ = -1;
  double score_ = 0;
  double last_confirm_s_ = 0;
  double last_stamp_s_ = -1e300;
  int frames_since_detection_ = 0;
  int unconfirmed_runs_ = 0;
  int track_id_ = -1;
};

}  // namespace cinepilot::vision
