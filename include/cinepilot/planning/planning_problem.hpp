#pragma once
/// @file
/// The total planning cost `J = J_smooth + l1 J_shot + l2 J_obs + l3 J_occ + l_v J_speed +
/// l_s J_standoff` with its exact gradient, for fixed data (start, actor, viewpoints, map). The
/// planner evaluates it; the benchmark hands the same function to Ceres.
///
/// Thread-safety: `evaluate` uses scratch buffers; one instance per thread. The map and data
/// passed to `setData` are borrowed / copied respectively; the map must outlive the calls.

#include <Eigen/Core>

#include "cinepilot/core/types.hpp"
#include "cinepilot/planning/obstacle.hpp"
#include "cinepilot/planning/occlusion.hpp"
#include "cinepilot/planning/smoothness.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"

namespace cinepilot::planning {

class PlanningProblem {
 public:
  /// @throws std::invalid_argument if `config.validate()` fails.
  explicit PlanningProblem(const PlannerConfig& config);

  const PlannerConfig& config() const { return config_; }
  const SmoothnessCost& smoothness() const { return smoothness_; }
  int size() const { return config_.n; }

  /// Binds the data for the next evaluations (copies the matrices, borrows `map`).
  /// @pre actor has n rows (x, y, z, yaw; z already includes the height offset), viewpoints
  ///      has n rows.
  /// `start_velocity` [m/s] is used with PlannerConfig::start_velocity_continuity.
  void setData(const Eigen::Vector3d& start, const Eigen::MatrixX4d& actor,
               const Eigen::MatrixX3d& viewpoints, const SignedDistanceField& map,
               const Eigen::Vector3d& start_velocity = Eigen::Vector3d::Zero());

  /// Total cost at Q (n x 3); `terms` gets every term, `gradient` dJ/dQ (n x 3).
  /// @param min_clearance if not null, the smallest obstacle-sample distance.
  double evaluate(const Eigen::MatrixX3d& Q, CostTerms* terms = nullptr,
                  Eigen::MatrixX3d* gradient = nullptr, double* min_clearance = nullptr);

  /// The quadratic part: b such that grad(J_smooth + l1 J_shot) = M Q + b, M = (A_smooth +
  /// l1 I)/(n-1). The obstacle-free optimum solves M Q = -b.
  Eigen::MatrixX3d quadraticLinearTerm() const;

  /// `ObstacleCost::pathCertifiedClear` for Q after the bound start.
  bool pathCertifiedClear(const Eigen::MatrixX3d& Q);

  /// Multiplies the obstacle weight l2 in `evaluate` (1 after construction and after every
  /// `setData`): the planner's penalty escalation (PlannerConfig::obstacle_escalations).
  /// @pre scale > 0 and finite.
  void setObstacleWeightScale(double scale) { obstacle_scale_ = scale; }

 private:
  PlannerConfig config_;
  SmoothnessCost smoothness_;
  ObstacleCost obstacle_;
  OcclusionCost occlusion_;
  Eigen::Vector3d start_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d start_velocity_ = Eigen::Vector3d::Zero();
  Eigen::MatrixX3d actor_xyz_, viewpoints_;
  const SignedDistanceField* map_ = nullptr;
  double obstacle_scale_ = 1.0;
  Eigen::VectorXd standoff_m_;  ///< per waypoint (standoffPerWaypoint)
  Eigen::MatrixX3d g_smooth_, g_shot_, g_obs_, g_occ_, g_speed_, g_standoff_;
};

}  // namespace cinepilot::planning
