#pragma once
/// @file
/// The planning stage: vehicle state + the latest actor estimate + the latest map in, a
/// certified-clear trajectory out. Single-threaded; the executor calls `step` from the
/// planner thread at `runtime.planner_rate_hz`.
///
/// Rules it enforces (each counted in the report):
///  - no plan without an actor estimate, or with one older than `max_estimate_age_s` (the
///    camera has stalled: the control stage then holds once the last plan is stale);
///  - no plan without a map, or with one older than `max_map_age_s` (the LiDAR has stalled);
///  - never publish a plan whose path is not certified clear of known obstacles and unknown
///    space. A plan certified only for its first `min_certified_prefix_s` or more is
///    published cut to that certified prefix (the vehicle flies into the known free space and
///    stops at its end at worst); shorter -> nothing is published (the control stage keeps
///    flying the previous one, or holds).

#include <cstdint>
#include <memory>
#include <optional>

#include "cinepilot/msg/stage_messages.hpp"
#include "cinepilot/msg/vehicle_state.hpp"
#include "cinepilot/planning/obstacle.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"
#include "cinepilot/runtime/records.hpp"

namespace cinepilot::runtime {

/// Re-times a forecast so poses[0] is at `t_now`, with n + 1 poses at `dt` (linear in time,
/// yaw on the circle; past the end extrapolated with the last segment's velocity).
/// An empty forecast gives an empty one.
ActorForecast rebaseForecast(const ActorForecast& forecast, double t_now, int n, double dt);

class PlanningStage {
 public:
  struct Config {
    ShotSpec shot;
    double max_estimate_age_s = 2.0;  ///< [s] older actor estimates are not planned on
    double max_map_age_s = 3.0;       ///< [s] older maps are not planned on
    /// false: never plan (`--hover`: the vehicle holds its position while the vision chain
    /// tracks the actor, the paper's localisation experiment).
    bool enabled = true;
    /// [s] publish the certified prefix of an uncertified plan when it lasts at least this
    /// long (<= 0: never, only fully certified plans). A 10 s plan chasing an actor that rides
    /// away at 7 m/s reaches 70 m ahead, far into space the LiDAR has not seen through the
    /// trees; without prefixes the drone held its start for 60 s in forest_biker even with the
    /// true actor (docs/vision.md).
    double min_certified_prefix_s = 1.0;
    /// [m/s] the planner starts from the previous plan's velocity at this time (the
    /// reference the follower is tracking) when the vehicle's measured velocity is within this
    /// of it, else from the measured one (PlannerConfig::start_velocity_continuity). From the
    /// measured velocity alone every re-plan inherits the follower's tracking lag and the drone
    /// falls behind the viewpoint; from the reference alone a vehicle the guard has stopped
    /// would get plans that start at the speed it no longer has.
    double reference_velocity_tolerance_mps = 2.0;
    /// Unsticking. When the flight-control stage has been refusing the published plans
    /// (Input::follower_refusal >= unstick_refusal: their setpoints, paths or stops came closer
    /// to the map than it flies), the plan is escalated (PlannerConfig::obstacle_escalations)
    /// until its first escalate_clearance_horizon_s keep `unstick_clearance_m`, the clearance
    /// the follower needs. The planner certifies at the map's zero level and its cost is soft
    /// inside the follower's margins, so a warm-started plan grazing a trunk was re-planned
    /// the same way, and refused, for a minute (docs/planning.md, "Unsticking"). At least one
    /// escalation is made even when obstacle_escalations is 0, and an escalation that does not
    /// reach the clearance is not kept (the usual plan is). 0 = off; unstick_refusal in (0, 1].
    double unstick_clearance_m = 0.0;  ///< [m] the app sets the follower's (see app.cpp)
    double unstick_refusal = 0.5;
    /// [m/s] ... and only while the vehicle is slower than this (held: a deadlock, not a
    /// brake at speed). > 0.
    double unstick_below_speed_mps = 1.0;
  };
  struct Input {
    double timestamp = 0;  ///< [s] now
    VehicleState state;
    std::shared_ptr<const ActorEstimate> estimate;
    std::shared_ptr<const MapSnapshot> map;
    /// ControlStage::refusal() now: how much of the recent past the follower refused the plan.
    double follower_refusal = 0;
  };
  struct Output {
    std::optional<PlanRecord> record;                  ///< set when the planner ran
    std::shared_ptr<const PlannedTrajectory> publish;  ///< set when a plan may be flown
  };
  struct Counters {
    std::uint64_t no_estimate = 0, stale_estimate = 0, no_map = 0, stale_map = 0;
    std::uint64_t invalid_input = 0, not_certified = 0, published = 0;
    std::uint64_t published_prefix = 0;  ///< of `published`: cut to their certified prefix
    std::uint64_t unstick = 0;  ///< plans made for the follower's clearance (Config::unstick_*)
  };

  /// @throws std::invalid_argument when the planner config is invalid.
  PlanningStage(const planning::PlannerConfig& planner, const Config& config);

  Output step(const Input& input);
  const Counters& counters() const { return counters_; }
  const Config& config() const { return config_; }

 private:
  Config config_;
  planning::PlannerConfig planner_config_;
  planning::PlannerConfig unstick_config_;  ///< planner_config_ with the unstick escalation
  planning::TrajectoryPlanner planner_;
  bool unsticking_ = false;  ///< planner_ has unstick_config_
  planning::ObstacleCost certifier_;
  std::optional<Trajectory> previous_;
  Eigen::Vector3d previous_start_W_ = Eigen::Vector3d::Zero();  ///< q_0 of previous_
  Counters counters_;
};

}  // namespace cinepilot::runtime
