#pragma once
/// @file
/// The whole-program configuration (config/cinepilot.yaml) and the run options that come from
/// the command line. Files are read here, in runtime, and nowhere else: each module's section
/// is handed to that module's own YAML loader, which names the bad key on error.

#include <optional>
#include <string>

#include "cinepilot/control/trajectory_follower.hpp"
#include "cinepilot/core/config_fields.hpp"
#include "cinepilot/mapping/mapping_config.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"
#include "cinepilot/vision/actor_localizer.hpp"

namespace cinepilot::runtime {

/// The `runtime:` section: rates and bookkeeping of the pipeline itself.
struct RuntimeConfig {
  double planner_rate_hz = 5.0;      ///< [Hz] re-planning rate (simulated time). >= 1.
  double sim_step_s = 0.01;          ///< [s] simulator integration step. (0, 0.05].
  double map_publish_period_s = 0.2; ///< [s] how often the LiDAR stage publishes a map snapshot.
  double drone_radius_m = 0.35;      ///< [m] a collision is the true clearance below this.
  double progress_period_s = 5.0;    ///< [s] simulated time between progress lines.
  int ring_capacity = 8;             ///< slots of the LiDAR scan ring buffer. [2, 4096].
  /// [s] the planner does not plan on an actor estimate older than this (camera stalled or
  /// actor lost for long): the vehicle holds once its last plan is stale. (0, 60].
  double max_estimate_age_s = 2.0;
  /// [s] the planner does not plan on a map older than this (LiDAR stalled). (0, 600].
  double max_map_age_s = 3.0;
  /// [s wall] a stage that holds one message longer than this is stuck: the systemd
  /// watchdog is withheld. Below the unit's WatchdogSec (5 s). [0.5, 60].
  double stage_stuck_after_s = 3.0;
  /// Unsticking (PlanningStage::Config::unstick_*): when the follower has refused this much of
  /// the recent past (ControlStage::refusal(), time constant refusal_time_constant_s), plans
  /// are escalated until they keep the clearance the follower flies (the larger of
  /// control.safety_margin_m and the stopping guard's requirement). [0, 1]; 0 = off.
  double unstick_refusal = 0.5;
  double refusal_time_constant_s = 1.0;  ///< [s] (0, 60].
  /// OpenCV's worker threads in lock-step runs (real-time runs keep OpenCV's own pool). 0: all
  /// OpenCV work runs on the calling stage thread, and a run is repeatable bit for bit. N >= 1:
  /// cv::setNumThreads(N), faster with the detector network (most of the vision thread's time,
  /// the slowest stage), but not promised repeatable: the network's output depends on how
  /// many pieces its layers are split into (8 workers change its scores in the 7th digit), and
  /// when the simulator's renderer and the vision stage call OpenCV at once the split can
  /// depend on the load. Measured in docs/vision.md ("Measured", OpenCV's workers in lock-step).
  /// [0, 64].
  int lockstep_opencv_threads = 0;

  /// Empty when valid, else "runtime.<key> = <value>: must be <rule>" (the ranges of
  /// runtimeConfigFields()).
  std::optional<std::string> validate() const;
};

/// Every key of the `runtime:` section with unit, range and meaning (docs/config.md).
const config::Fields<RuntimeConfig>& runtimeConfigFields();
/// The keys of the `control:` section (a subset of TrajectoryFollower::Config; the guard's
/// map resolution, radius and latency follow from the run).
const config::Fields<control::TrajectoryFollower::Config>& controlConfigFields();

/// The planner as the flight program runs it: the library defaults plus an obstacle inflation
/// of 1.2 m (drone radius 0.35 m + half the diagonal of a 1 m voxel, the online map's
/// discretisation error; docs/design-notes.md).
planning::PlannerConfig flightPlannerDefaults();
/// The follower as the flight program runs it: a 1.0 m safety margin (see above) and the
/// braking governor at 4 m/s^2.
control::TrajectoryFollower::Config flightControlDefaults();

/// Vision as the flight program runs it: the detector every 2nd frame between KCF updates
/// (library default 5). Measured on the four scenarios at full length (docs/design-notes.md):
/// it keeps the actor in three of them where every 5th frame kept it in one.
vision::VisionConfig flightVisionDefaults();

struct AppConfig {
  mapping::MappingConfig mapping;
  planning::PlannerConfig planner = flightPlannerDefaults();
  vision::VisionConfig vision = flightVisionDefaults();
  control::TrajectoryFollower::Config control = flightControlDefaults();
  RuntimeConfig runtime;
  /// The `camera:` and `dji:` sections as YAML text (empty when absent), read by the camera
  /// calibration and DJI adapter loaders when the app builds those parts.
  std::string camera_yaml, dji_yaml, replay_yaml;
  std::string source = "<defaults>";  ///< file it came from
};

/// Every section's field checks, then the rules between sections that a run needs: the
/// distance map's truncation covers the planner's obstacle band and the stopping guard's
/// reach; the map is published more often than it goes stale.
/// @return empty when usable, else a one-line message naming the key(s).
std::optional<std::string> checkAppConfig(const AppConfig& config);

/// Parses a whole config document (sections mapping, planner, vision, control, runtime; all
/// optional). @throws std::invalid_argument naming the section and key on any error.
AppConfig parseAppConfig(const std::string& yaml_text);
/// Reads and parses a config file. @throws std::invalid_argument (prefixed with the path).
AppConfig loadAppConfig(const std::string& path);


}  // namespace cinepilot::runtime
