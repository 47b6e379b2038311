#pragma once
/// @file
/// `ActorLocalizer`: the single-threaded vision facade the camera thread calls once per frame:
/// detect (every N frames or on loss) / track -> ground projection -> filter -> heading, and
/// the forecast the planner consumes. Works with any `vision::Detector` (NanoDet, HOG, or the
/// simulator's SimulatedDetector).

#include <memory>
#include <optional>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/core/config_fields.hpp"
#include "cinepilot/core/types.hpp"
#include "cinepilot/vision/actor_filter.hpp"
#include "cinepilot/vision/detector.hpp"
#include "cinepilot/vision/dnn_detector.hpp"
#include "cinepilot/vision/gimbal_controller.hpp"
#include "cinepilot/vision/ground_projector.hpp"
#include "cinepilot/vision/heading_estimator.hpp"
#include "cinepilot/vision/tracker.hpp"

namespace cinepilot::vision {

struct ActorLocalizerConfig {
  TrackerConfig tracker;
  GroundProjectorConfig ground;
  ActorFilterConfig filter;
  /// Pick the filter's motion model from the tracked class (CV for people, CTRV for vehicles);
  /// false keeps filter.model.
  bool auto_motion_model = true;
  double person_centre_height_m = 0.9;    ///< [m] forecast z above the ground for people
  double vehicle_centre_height_m = 0.75;  ///< [m] ... for vehicles (CTRV classes)
  /// [s] A tracked box that no detection has confirmed for longer than this is not given to
  /// the filter (it coasts on its motion model) nor to the gimbal (it aims at the forecast),
  /// while the tracker still follows it. When the actor passes behind a trunk, KCF / CSRT slide
  /// onto the ground beside it and keep reporting success; fed to the filter that box drags
  /// the estimate, the gimbal and the drone away from where the actor re-appears, and the
  /// actor is lost for good (default scenario, t = 29 s). 0 = off (every tracked box is used).
  double measurement_max_unconfirmed_s = 0.0;
  /// [px] A tracked box within this many pixels of the image's left, right or bottom edge is
  /// cut by the image: its bottom centre is not the actor's footprint, and ray-cast to the
  /// ground it puts the actor metres off (a biker passing 3 m beside the drone at a low tilt:
  /// 7 m across the track, and the estimate coasted away for good). Such a box still steers
  /// the gimbal but is not given to the filter. 0 = off.
  double measurement_border_px = 0.0;
  /// On a frame where a detection confirmed the tracked box, the filter is given the
  /// detection's box (its bottom centre ray-cast to the ground) instead of the visual
  /// tracker's. The tracker keeps its own box (re-sizing it to every detection makes CSRT
  /// learn the background of a loose box and drift: UAV123 person12_1, docs/vision.md), but
  /// its size then drifts by up to the re-size threshold (1.6x), and the bottom edge of a box
  /// 1.5x too tall is a quarter of its height below the feet: metres on the ground at a low
  /// tilt. The detection is an independent sighting of the actor each time.
  bool measure_confirming_detection = true;
  /// The re-acquisition gate's world uncertainty grows, beyond the filter's covariance, by
  /// this fraction of the distance the actor travels at its estimated speed since the last
  /// measurement (added in quadrature as an isotropic sigma). The filter's covariance grows
  /// like a random walk; an actor that turned while unseen (a biker at a corner) is off the
  /// straight-line forecast by about the distance travelled times the turn: 15-25 m after 3 s at
  /// 7 m/s, against a 3-sigma gate of 4-8 m, so the detector saw it again and every detection
  /// was refused as too far (forest runs lost the biker for the rest of the run). 0.5 is a
  /// 30-degree turn. 0 = the filter's covariance only (library default; the flight default is
  /// 0.5, runtime::flightVisionDefaults; docs/vision.md, "Searching for a lost actor").
  double reacquire_reach_fraction = 0.0;
  VelocityHeadingConfig velocity_heading;
  bool use_cnn_heading = false;  ///< build a CnnHeadingEstimator from cnn_heading
  CnnHeadingConfig cnn_heading;
  GimbalControllerConfig gimbal;
};

/// Everything the YAML `vision:` section configures.
struct VisionConfig {
  DetectorConfig detector;
  ActorLocalizerConfig localizer;
};

/// Per-stage wall times of one `process` call.
struct StageTimesMs {
  double detection = 0;          ///< detector (0 on frames it did not run)
  double tracking = 0;           ///< KCF/CSRT update and re-initialisation
  double heading = 0;            ///< heading estimators
  double kf = 0;                 ///< filter predict/update
  double ground_projection = 0;  ///< ray cast of the box
  double total = 0;
};

struct FrameResult {
  double stamp_s = 0;
  TrackOutput track;                ///< box, state, class, detector flags
  std::optional<GroundHit> ground;  ///< world measurement (box bottom on the ground)
  Eigen::Matrix2d measurement_cov = Eigen::Matrix2d::Zero();  ///< [m^2] its noise
  bool measurement_accepted = false;  ///< the filter took it (not gated out)
  /// The box was tracked but not used (unconfirmed for measurement_max_unconfirmed_s).
  bool measurement_withheld = false;
  /// The box was tracked and steers the gimbal, but is cut by the image border
  /// (measurement_border_px) and was not given to the filter.
  bool measurement_clipped = false;
  /// [px] the box given to the filter (ActorLocalizerConfig::measure_confirming_detection):
  /// the confirming detection's, else track.box_px.
  cv::Rect2d measured_box_px;
  std::optional<HeadingMeasurement> heading_cnn;
  std::optional<HeadingMeasurement> heading_velocity;
  bool filter_initialised = false;
  ActorState state;  ///< filtered state (valid if filter_initialised)
  StageTimesMs times_ms;
};

class ActorLocalizer {
 public:
  /// @param detector required (throws std::invalid_argument if null); shared so the caller may
  ///        keep feeding a simulated detector its ground truth.
  /// @param heading_cnn optional image heading estimator; when null and
  ///        config.use_cnn_heading is set, one is built from config.cnn_heading (throws
  ///        std::runtime_error if its model is missing).
  ActorLocalizer(const ActorLocalizerConfig& config, const CameraModel& camera,
                 std::shared_ptr<Detector> detector,
                 std::shared_ptr<HeadingEstimator> heading_cnn = nullptr);
  ~ActorLocalizer();

  /// Processes one camera frame taken at stamp_s with camera pose T_W_C. An empty frame is
  /// passed to the detector only with tracker.backend == "none" (a simulated detector may not
  /// need pixels); otherwise it only advances the filter.
  FrameResult process(const cv::Mat& bgr, double stamp_s, const Eigen::Isometry3d& T_W_C);

  /// n + 1 actor poses at dt from the latest filter time (poses[0] = now); empty poses before
  /// the first measurement.
  ActorForecast forecast(int n, double dt) const;

  /// One gimbal step towards keeping the last frame's actor box centre at the configured
  /// screen position (no target -> the rate decays).
  GimbalCommand gimbalStep(const FrameResult& result, const GimbalAngles& current, double dt);

  void reset();
  const ActorFilter& filter() const { return filter_; }
  const GroundProjector& groundProjector() const { return projector_; }
  ActorTracker& tracker() { return tracker_; }
  const ActorLocalizerConfig& config() const { return config_; }

 private:
  ActorLocalizerConfig config_;
  CameraModel camera_;
  std::shared_ptr<Detector> detector_;
  std::shared_ptr<HeadingEstimator> heading_cnn_;
  ActorTracker tracker_;
  GroundProjector projector_;
  ActorFilter filter_;
  VelocityHeadingEstimator heading_velocity_;
  GimbalController gimbal_;
  int filter_track_id_ = -1;
  int last_track_id_ = -1;            ///< track id of the previous frame
  double last_confirmed_s_ = -1e300;  ///< [s] last frame a detection confirmed the track
};

/// Every key of the `vision:` section with unit, range and meaning (docs/config.md); angle keys
/// exist as `*_rad` and `*_deg`, both setting the same member.
const config::Fields<VisionConfig>& visionConfigFields();
/// The field ranges, then gimbal.min_pitch_rad < gimbal.max_pitch_rad.
/// @return empty when valid, else "vision.<key> = <value>: must be <rule>".
std::optional<std::string> validateVisionConfig(const VisionConfig& config);

/// Parses the `vision:` section of a YAML document. Without a `vision` key the root is parsed
/// when it has any of the section keys (detector, tracker, ground, filter, heading, gimbal),
/// else the defaults are returned (a file for other modules). Missing keys keep their defaults;
/// `_deg` variants of angle keys are accepted (see config/vision.yaml).
/// @throws std::invalid_argument naming the key for unknown keys, wrong types or bad values.
/// Keys the text does not name keep their value from `base`.
VisionConfig parseVisionConfig(const std::string& yaml_text, const VisionConfig& base = {});
/// Reads a YAML file and parses it with parseVisionConfig.
/// @throws std::invalid_argument (as above, prefixed with the path) or when it cannot be read.
VisionConfig loadVisionConfig(const std::string& path);

}  // namespace cinepilot::vision
