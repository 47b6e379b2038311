#pragma once
/// @file
/// What each stage records per message, for report.json and the evaluation. Records hold
/// what the stage itself knows; the simulator's truth is joined in by the evaluator (app/),
/// by time stamp, and never passes through a stage.

#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

#include "cinepilot/planning/trajectory_planner.hpp"

namespace cinepilot::runtime {

/// Summary statistics of one timed quantity [ms].
struct TimingStats {
  double mean = 0, median = 0, p95 = 0, max = 0;
  std::size_t count = 0;
  static TimingStats of(std::vector<double> samples);
};

/// One plan as recorded by the planning stage.
struct PlanRecord {
  double timestamp = 0;  ///< [s] planning time
  double solve_ms = 0;
  int iterations = 0;
  planning::PlanStatus status = planning::PlanStatus::InvalidInput;
  double smooth = 0, shot = 0, obstacle = 0, occlusion = 0, total = 0;
  double min_clearance_map_m = 0;
  bool certified_clear = false;  ///< published to the control stage
  /// Descents with a heavier obstacle weight (PlannerConfig::obstacle_escalations).
  int obstacle_escalations = 0;
  /// Made for the follower's clearance while it refused the plans (PlanningStage unstick).
  bool unstick = false;
};

/// The horizontal positions of `f` at `horizons_s` past its t0 (nearest pose; the ones past its
/// end are left out, so the result may be shorter).
template <std::size_t N>
std::vector<Eigen::Vector2d> forecastSamples(const ActorForecast& f,
                                             const std::array<double, N>& horizons_s) {
  std::vector<Eigen::Vector2d> out;
  if (!(f.dt > 0)) return out;
  for (const double h : horizons_s) {
    const long i = std::lround(h / f.dt);
    if (i < 0 || i >= static_cast<long>(f.poses.size())) break;
    out.emplace_back(f.poses[static_cast<std::size_t>(i)].head<2>());
  }
  return out;
}

/// One camera frame as recorded by the vision stage.
struct FrameRecord {
  double timestamp = 0;  ///< [s] capture time
  std::uint64_t sequence = 0;
  double detection_ms = 0, tracking_ms = 0, heading_ms = 0, kf_ms = 0, ground_ms = 0;
  bool detector_ran = false;
  bool tracked = false;          ///< the actor's box was found in this frame
  bool estimate_valid = false;   ///< the filter has an estimate
  Eigen::Vector2d estimate_W = Eigen::Vector2d::Zero();
  Eigen::Vector2d estimate_velocity_W = Eigen::Vector2d::Zero();  ///< [m/s]
  double estimate_yaw_rad = 0;  ///< [rad] the filter's fused heading
  /// The forecast published with this frame's estimate at kForecastHorizonsS past the frame
  /// (empty without an estimate); report.json compares them with where the actor went.
  static constexpr std::array<double, 4> kForecastHorizonsS = {1.0, 2.0, 3.0, 5.0};
  std::vector<Eigen::Vector2d> forecast_W;
  std::optional<cv::Rect2d> box_px;
  bool pose_available = true;    ///< the vehicle pose at capture time was known
};

/// One LiDAR revolution as recorded by the mapping stage.
struct ScanRecord {
  double timestamp = 0;  ///< [s] revolution time (first point)
  double register_ms = 0, grid_ms = 0, distance_ms = 0, publish_ms = 0;
  std::size_t points = 0;
  std::size_t changed_voxels = 0;
  bool registered = false;       ///< false: dropped (no vehicle pose for its time span)
  std::size_t distance_backlog = 0;  ///< voxels whose distance is not yet updated after this scan
};

}  // namespace cinepilot::runtime
