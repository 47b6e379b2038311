#pragma once
/// @file
/// The control stage: vehicle state + the latest certified trajectory + the latest map in, a
/// gated setpoint out (`control::TrajectoryFollower`: sample, safety gate, braking governor,
/// hold when the plan is stale or missing). Single-threaded; the executor calls `step` from
/// the flight-control thread at `control.rate_hz` and sends the setpoint to the vehicle.

#include <limits>
#include <memory>

#include "cinepilot/control/trajectory_follower.hpp"
#include "cinepilot/msg/stage_messages.hpp"
#include "cinepilot/msg/vehicle_state.hpp"

namespace cinepilot::runtime {

class ControlStage {
 public:
  struct Input {
    double timestamp = 0;  ///< [s] now
    VehicleState state;
    std::shared_ptr<const PlannedTrajectory> trajectory;
    std::shared_ptr<const MapSnapshot> map;
  };
  /// @throws std::invalid_argument when the follower config is invalid or
  /// `refusal_time_constant_s` is not > 0.
  explicit ControlStage(const control::TrajectoryFollower::Config& config,
                        double refusal_time_constant_s = 1.0);

  control::TrajectoryFollower::Result step(const Input& input);
  const control::TrajectoryFollower& follower() const { return follower_; }

  /// How much of the recent past the follower refused to fly the planned path, in [0, 1]: an
  /// exponential average (time constant `refusal_time_constant_s`) of 1 on ticks whose
  /// setpoint or path was unsafe or that the stopping guard replaced by a brake or a slide,
  /// 0 on ticks that tracked the plan. Holds for other reasons (no plan, stale plan, no map)
  /// leave it as it is. The executor hands it to the planning stage, which re-plans for the
  /// follower's clearance when it is high (PlanningStage::Config::unstick_refusal).
  double refusal() const { return refusal_; }

  /// Whether `status` is the follower refusing the plan's geometry (see refusal()).
  static bool isRefusal(control::FollowStatus status);

 private:
  control::TrajectoryFollower follower_;
  double refusal_time_constant_s_;
  double refusal_ = 0;
  double last_t_ = std::numeric_limits<double>::quiet_NaN();  ///< [s] previous step (NaN: none)
};

}  // namespace cinepilot::runtime
