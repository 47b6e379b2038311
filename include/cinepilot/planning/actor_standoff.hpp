#pragma once
/// @file
/// Actor stand-off cost: the plan keeps a horizontal distance from the actor's forecast.
///
/// With the horizontal distance d_i = |(q_i - a_i)_xy| between waypoint i and the actor's
/// forecast at the same time, and the stand-off r_i:
///
///     J_standoff = 1 / (n - 1) * sum_i 0.5 * max(0, r_i - d_i)^2
///
/// (the shot-quality cost's normalisation), C^1 and zero while every waypoint keeps its r_i.
/// The planning problem uses r_i = min(actor_standoff_m, half the horizontal distance of
/// viewpoint i from the actor), so the stand-off never pushes against the shot's own distance
/// (an overhead shot has none). None of
/// the four costs of the paper keeps the drone off the actor itself: the shot cost pulls it to
/// a viewpoint 6-10 m away, but when the actor turns towards that side the forecast (straight
/// on) and the drone's plan let the two meet. In forest_biker the drone passed 0.4-2.5 m beside
/// the biker at corners; the biker then swept across the image faster than the gimbal turns
/// (7 m/s at 2.5 m is 2.8 rad/s against 1.5 rad/s), left it, and the track was lost for good
/// (docs/planning.md, "Actor stand-off cost"). Horizontal, because the drone flies above the
/// actor: it is the horizontal distance that sets how fast the actor crosses the camera's view
/// and whether the drone is over it.
///
/// Thread-safety: stateless; re-entrant.

#include <Eigen/Core>

namespace cinepilot::planning {

/// J_standoff for waypoints `Q` (n x 3), the actor forecast `actor_xyz` (n x 3, same times) and
/// the stand-off per waypoint `standoff_m` (n, [m]); `gradient` (if not null) receives dJ/dQ
/// (n x 3, resized). A waypoint exactly above the actor has no horizontal direction to be
/// pushed in and gets none (its value counts).
/// @pre Q.rows() == actor_xyz.rows() == standoff_m.size() >= 2, standoff_m >= 0.
double actorStandoffCost(const Eigen::MatrixX3d& Q, const Eigen::MatrixX3d& actor_xyz,
                         const Eigen::VectorXd& standoff_m, Eigen::MatrixX3d* gradient = nullptr);

/// The stand-off the planning problem uses: r_i = min(standoff_m, 0.5 * |(s_i - a_i)_xy|) for
/// viewpoints `S` and actor forecast `actor_xyz` (n x 3 each).
Eigen::VectorXd standoffPerWaypoint(const Eigen::MatrixX3d& S, const Eigen::MatrixX3d& actor_xyz,
                                    double standoff_m);

}  // namespace cinepilot::planning
