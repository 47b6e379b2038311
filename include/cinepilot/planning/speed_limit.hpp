#pragma once
/// @file
/// Speed-limit cost: the plan may not ask for speeds the vehicle cannot fly.
///
/// With segment speeds s_i = |q_i - q_(i-1)| / dt (q_0 = the fixed start) and the limit v:
///
///     J_speed = dt * sum_i max(0, s_i - v)^2
///
/// C^1, zero while every segment is at or below v. Without it nothing but the weak velocity
/// row of the smoothness cost bounds a plan's speed: a drone far behind its viewpoint got plans
/// at 45 m/s (4.5-5 m per 0.1 s waypoint, forest_biker at t = 40 s), whose first segment jumped
/// through a trunk the obstacle cost, sampled twice per segment, hardly charged; the plan was
/// then not certified, and the drone held for the rest of the run (docs/planning.md).
///
/// Thread-safety: stateless; re-entrant.

#include <Eigen/Core>

namespace cinepilot::planning {

/// J_speed for waypoints `Q` (n x 3) after `q0`; `gradient` (if not null) receives dJ/dQ
/// (n x 3, resized). @pre dt > 0, v_max >= 0.
double speedLimitCost(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0, double dt,
                      double v_max_mps, Eigen::MatrixX3d* gradient = nullptr);

}  // namespace cinepilot::planning
