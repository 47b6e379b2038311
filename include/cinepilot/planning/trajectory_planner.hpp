#pragma once
/// @file
/// The camera trajectory optimiser (docs/design.md sections 3 and 8): covariant gradient descent
/// on `J = J_smooth + l1 J_shot + l2 J_obs + l3 J_occ` (Bonatti et al. 2019, after CHOMP,
/// Zucker et al. 2013), with the metric `M = Hessian(J_smooth + l1 J_shot)` factored once with
/// SuiteSparse CHOLMOD and re-used for all three coordinates and iterations.
///
/// Example (planner thread):
/// @code
///   cinepilot::planning::TrajectoryPlanner planner;          // default PlannerConfig
///   const Trajectory* previous = nullptr;
///   PlanResult r = planner.plan(drone_position_W, forecast, ShotSpec::preset("left"), map,
///                               previous);
///   if (r.status != PlanStatus::InvalidInput && r.path_certified_clear) publish(r.trajectory);
/// @endcode

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "cinepilot/core/types.hpp"

namespace cinepilot::planning {

/// Initial guesses a cold start (no usable warm start) descends from; see
/// PlannerConfig::cold_starts.
enum class ColdStart {
  /// Every waypoint at the start (hover): the planner's original and only cold start.
  Hover,
  /// The obstacle-free optimum Q* = -M^-1 b: the shot's ideal path, smoothed and joined to the
  /// start (one linear solve with the cached factor).
  QuadraticOptimum,
  /// A straight line from the start to the last ideal viewpoint s_n, at constant speed.
  StraightLine,
  /// The ideal path s_i offset by (start - s_1) (1 - i/n): it begins at the vehicle and
  /// merges linearly into the ideal path at the horizon.
  BlendedIdealPath,
};

/// `hover`, `quadratic_optimum`, `straight_line`, `blended_ideal_path` (YAML names).
std::string coldStartName(ColdStart start);

/// Obstacle inflation [m] for a map of voxel size `resolution_m`: the drone's radius plus half
/// the voxel diagonal (sqrt(3)/2 * resolution_m), the most by which a voxel map's distance can
/// overstate the clearance to a surface inside a border voxel. E.g. (0.35, 1.0) -> 1.216 m,
/// (0.35, 0.5) -> 0.783 m. Use it for PlannerConfig::obstacle_inflation_m.
/// @throws std::invalid_argument if either argument is negative or not finite.
double inflationForResolution(double drone_radius_m, double resolution_m);

/// Planner parameters. Defaults follow docs/design.md section 3; they are valid (`validate()`).
/// Weights are dimensionless multipliers of the cost terms as defined in the cost headers.
/// Every field has a range (in its comment, checked by `validate()`); the upper bounds keep
/// allocation sizes and the metric's conditioning bounded, they are not tuning advice.
struct PlannerConfig {
  /// Number of free waypoints q_1..q_n (q_0 is the fixed start). Horizon = n * dt. [3, 10000].
  int n = 100;
  /// [s] waypoint spacing; the forecast is re-sampled to it if its own dt differs.
  /// [0.01, 10]: the jerk weight scales as 1/dt^6, and below 0.01 s the metric M is too badly
  /// conditioned for a Cholesky factor in double precision.
  double dt = 0.1;

  /// Smoothness weights alpha_1..alpha_3 for velocity, acceleration and jerk, in SI units
  /// (differences divided by dt^d, see smoothness.hpp). [0, 1e6].
  std::array<double, 3> alpha = {1.0, 1.0, 1.0};
  /// l1: shot-quality weight, [1e-6, 1e6] (> 0 keeps the metric M positive definite).
  double lambda_shot = 1.0;
  /// l2: obstacle weight, [0, 1e6].
  double lambda_obstacle = 50.0;
  /// l3: occlusion weight, [0, 1e6].
  double lambda_occlusion = 2.0;

  /// [m] epsilon of the obstacle cost: clearance below which the cost starts. (0, 100].
  double epsilon_obstacle_m = 2.0;
  /// [m] clearance kept beyond the map's zero level by the obstacle cost and the path
  /// certification (see ObstacleCostConfig::inflation_m). 0 = docs/design.md's cost. [0, 100].
  /// `inflationForResolution(drone_radius_m, map_resolution_m)` derives it from the map.
  double obstacle_inflation_m = 0.0;
  /// [m] epsilon of the occlusion cost (smaller than the obstacle one, docs/design.md). (0, 100].
  double epsilon_occlusion_m = 1.0;
  /// Obstacle samples per segment q_(i-1) -> q_i (1 = waypoints only). [1, 100].
  int obstacle_samples_per_segment = 2;
  /// [m] ... and more on a long segment, at most this far apart (ObstacleCostConfig::
  /// max_sample_spacing_m; at most 100 per segment, so up to n * 100 more map samples on a
  /// pathological plan). 0 = off (library and flight defaults: measured, it did not raise the
  /// forest evaluation; docs/planning.md, "Long segments"). [0, 100].
  double obstacle_sample_spacing_m = 0.0;
  /// Quadrature points per line of sight (midpoint rule in tau). [1, 1000]. Together:
  /// n * (obstacle_samples_per_segment + occlusion_samples) <= kMaxMapSamples, the points of
  /// one bulk map query (the planner and the cost objects allocate buffers of that size).
  int occlusion_samples = 16;
  /// [m] length of the line of sight next to the actor that the occlusion cost ignores.
  /// [0, 100].
  double actor_clearance_m = 1.0;
  /// [m] added to the forecast's z to get the line of sight's actor end. The forecast already
  /// carries the actor's centre height (core/types.hpp), so the default is 0; set it (e.g. to
  /// 1 m for a person) only if your forecast gives ground points. [-100, 100].
  double actor_height_offset_m = 0.0;

  /// Step scale: Q <- Q - (1/eta) M^-1 grad J. eta = 1 is a Newton step on the quadratic
  /// terms. [1e-3, 1e3].
  double eta = 1.0;
  /// Iteration cap (accepted covariant steps) of one descent. [1, 10000].
  int max_iterations = 50;
  /// Stop (Converged) when an accepted step lowers J by less than this fraction of J. (0, 1).
  double relative_tolerance = 1e-3;
  /// Step halvings tried before an iteration gives up (then Converged: no descent found).
  /// [0, 60].
  int max_backtracks = 8;
  /// [s] a warm start whose t0 is older than this (relative to the forecast's t0) is ignored
  /// and the planner cold-starts. (0, 3600].
  double max_warm_start_age_s = 2.0;
  /// After a warm-started descent, also probe the obstacle-free optimum Q* = -M^-1 b with
  /// `restart_probe_iterations` descent steps; if the probe already costs less than the warm
  /// result (the warm start was stuck in a worse basin, e.g. on the wrong side of a tree),
  /// finish that descent and return it. Costs one solve plus the probe per warm plan.
  bool restart_from_quadratic_optimum = true;
  /// Descent steps of the restart probe (0 = compare Q* itself). [0, 10000]; more than
  /// max_iterations act as max_iterations.
  int restart_probe_iterations = 3;

  /// Cold start (no usable warm start): the initial guesses tried, in this order. Each gets
  /// `cold_start_probe_iterations` covariant steps; the cheapest after its probe (the first
  /// on ties) continues its descent to `max_iterations`. 1 to 8 distinct entries. The hover
  /// start alone is the original planner; see docs/planning.md for the measured choice.
  std::vector<ColdStart> cold_starts = {ColdStart::Hover, ColdStart::QuadraticOptimum,
                                        ColdStart::BlendedIdealPath};
  /// Covariant steps each cold start gets before they are compared. [0, 10000]; more than
  /// max_iterations act as max_iterations (every start runs to its own convergence), 0
  /// compares the initial guesses themselves.
  int cold_start_probe_iterations = 50;
  /// Quasi-Newton polish after the descent: at most this many L-BFGS iterations whose initial
  /// inverse Hessian is M^-1 (the covariant metric), with an Armijo backtracking line search.
  /// 0 = off. [0, 10000].
  int polish_iterations = 100;
  /// L-BFGS memory (correction pairs) of the polish. [1, 50].
  int polish_memory = 8;
  /// The polish stops when an accepted step lowers J by less than this fraction of J. (0, 1).
  double polish_relative_tolerance = 1e-6;
  /// Polish warm-started plans too (cold plans are always polished when polish_iterations > 0).
  bool polish_warm_starts = false;
  /// The smoothness cost starts from the vehicle's velocity (a ghost point q_0 - v_0 dt before
  /// the start, SmoothnessCost): a plan cannot begin at a speed the vehicle does not have.
  /// false: the start's velocity is free (a plan from rest may begin at 27 m/s, and its first
  /// waypoint jump through a trunk the obstacle cost, weighted by time, hardly charges).
  /// Off by default: near a stopped actor it keeps the drone moving (tests/vision/
  /// stopped_actor_closed_loop_test.sh: 2.7 m and 1.4 m/s after the stop, bounds 2 m and
  /// 0.6 m/s), although in dense forest it keeps the actor far more often
  /// (docs/design-notes.md, "Plans start at the vehicle's velocity").
  bool start_velocity_continuity = false;

  /// [m/s] the vehicle's speed limit: segments faster than this pay the speed-limit cost
  /// (speed_limit.hpp). Set it to the vehicle's maximum speed. (0, 100].
  double max_speed_mps = 12.0;
  /// Weight of the speed-limit cost; 0 = off. [0, 1e6].
  double lambda_speed = 10.0;

  /// [m] horizontal stand-off from the actor's forecast (actor_standoff.hpp), at most half the
  /// shot's own horizontal distance per waypoint. [0, 100].
  double actor_standoff_m = 4.0;
  /// Weight of the stand-off cost; 0 = off. [0, 1e6].
  double lambda_standoff = 100.0;

  /// Penalty escalation: when the result is not certified clear (pathCertifiedClear), descend
  /// again from it with the obstacle weight l2 multiplied by `obstacle_escalation_factor`,
  /// up to this many times (each time by the factor again), until it is. The obstacle cost's
  /// slope is bounded (1 per metre inside an obstacle) while the pull of the quadratic shot and
  /// smoothness terms grows with the distance to the viewpoints, so a drone far behind its
  /// viewpoint gets plans through trunks; a heavier obstacle term pushes them round (the
  /// metric does not contain l2: the factor is reused). docs/planning.md. 0 = off. [0, 10].
  int obstacle_escalations = 2;
  /// Factor of each escalation. [1, 1e4].
  double obstacle_escalation_factor = 10.0;
  /// [m] Escalate a certified result too, when its first escalate_clearance_horizon_s come
  /// nearer the map than this, or than the start if that is nearer (the flight controller refuses
  /// setpoints and paths nearer than its safety margin, and a certified plan it will not fly
  /// deadlocks the vehicle beside a pole: a poles_and_wires variant held 1.9 m from a pole for 70
  /// s). If the escalated descent loses the certificate or is still nearer than this, the
  /// certified plan is kept. 0 = off
  /// (library and flight defaults: measured, it freed that variant but not the original scenario,
  /// and cost forest runs; docs/planning.md). [0, 100].
  double escalate_below_clearance_m = 0.0;
  /// [s] ... checked over the plan's first this many seconds only (from the start to the
  /// waypoint at this time, sampled every 0.25 m): what is flown before later plans take over.
  /// (0, 3600].
  double escalate_clearance_horizon_s = 1.0;

  /// Upper bound of n * (obstacle_samples_per_segment + occlusion_samples).
  static constexpr long kMaxMapSamples = 2'000'000;

  /// Empty when every field is valid, else the first bad field as
  /// "planner.<key> = <value>: must be <rule>" (key = field name, the YAML key).
  std::optional<std::string> validate() const;

  /// One line `key=value ...` for logs.
  std::string toString() const;
};

/// Plan outcome. `InvalidInput` results carry an empty trajectory.
enum class PlanStatus { Converged, IterationLimit, InvalidInput };

/// Cost terms as defined in the cost headers. `total = smooth + l1*shot + l2*obstacle +
/// l3*occlusion` (the terms themselves are unweighted).
struct CostTerms {
  double smooth = 0, shot = 0, obstacle = 0, occlusion = 0, total = 0;
  double speed = 0;     ///< speed-limit term (speed_limit.hpp), weighted by lambda_speed in total
  double standoff = 0;  ///< actor stand-off term (actor_standoff.hpp), by lambda_standoff
};

struct PlanResult {
  /// t0 = forecast.t0, dt = config.dt, n waypoints, yaw per waypoint towards the actor.
  Trajectory trajectory;
  CostTerms cost;       ///< at the returned trajectory
  int iterations = 0;   ///< accepted covariant steps
  double solve_ms = 0;  ///< [ms] wall time of plan(), validation included
  PlanStatus status = PlanStatus::InvalidInput;
  std::string message;  ///< why InvalidInput; otherwise notes (e.g. start in collision)

  // --- additions to docs/design.md section 8 ---
  /// The start was inside an obstacle (signed distance < 0): the trajectory is the best
  /// escape the optimiser found; check `min_clearance_m` before flying it.
  bool start_in_collision = false;
  bool warm_started = false;  ///< the warm start was used
  /// The warm result was replaced by a descent from the obstacle-free optimum
  /// (PlannerConfig::restart_from_quadratic_optimum); `iterations` counts both descents.
  bool restarted = false;
  /// Penalty escalations run (PlannerConfig::obstacle_escalations); the returned `cost` and
  /// `total` are then those of the last escalated problem (l2 scaled), not of the original.
  int obstacle_escalations = 0;
  /// Cold plans: the start the result descends from (PlannerConfig::cold_starts); Hover for
  /// warm-started plans.
  ColdStart cold_start = ColdStart::Hover;
  /// Accepted L-BFGS polish steps (PlannerConfig::polish_iterations), not in `iterations`.
  int polish_iterations = 0;
  CostTerms initial_cost;  ///< at the initial guess (the first cold start)
  /// [m] smallest signed distance over the obstacle samples of the result (waypoints and
  /// segment samples), as read from the map.
  double min_clearance_m = 0;
  /// Every point of the flown polyline start -> q_1 -> ... -> q_n is certified free by the
  /// map's distances (ObstacleCost::pathCertifiedClear): the integrator's safety check.
  bool path_certified_clear = false;
  int cost_evaluations = 0;  ///< trial evaluations (accepted + rejected)
  /// [ms] CPU time of the calling thread spent in plan() (solve_ms is wall time; the two
  /// differ when the machine is loaded).
  double solve_cpu_ms = 0;
  /// One entry at the initial guess and one after every accepted step (restart-probe, cold
  /// start probe and polish steps included, so it is not monotone when several starts ran):
  /// the convergence history.
  struct TracePoint {
    double wall_ms = 0;  ///< [ms] wall time since plan() began
    double cpu_ms = 0;   ///< [ms] thread CPU time since plan() began
    double cost = 0;     ///< total cost J
  };
  std::vector<TracePoint> cost_trace;
};

/// The optimised inputs of one plan, exactly as `plan()` uses them (exposed for benchmarks
/// and tests that run another solver on the same problem).
struct PlanInputs {
  Eigen::Vector3d start = Eigen::Vector3d::Zero();  ///< q_0 [m], W
  /// v_0 [m/s], W (used with PlannerConfig::start_velocity_continuity)
  Eigen::Vector3d start_velocity = Eigen::Vector3d::Zero();
  Eigen::MatrixX4d actor;          ///< n x 4: actor (x, y, z + height offset, yaw) at t_1..t_n
  Eigen::MatrixX3d viewpoints;     ///< n x 3: ideal viewpoints s_i
  Eigen::MatrixX3d initial_guess;  ///< n x 3
  bool warm_started = false;
  bool start_in_collision = false;
  double start_distance_m = 0;  ///< map distance at the start
};

/// Covariant-gradient trajectory optimiser.
///
/// Reads the forecast, shot and map given to `plan()` (borrowed for the call only) and keeps
/// a cached CHOLMOD factor of M plus scratch buffers between calls, so `plan()` is not const:
/// use one TrajectoryPlanner per thread. Move-only; a moved-from planner may only be
/// destroyed or assigned to.
///
/// Each call: validate -> build actor poses at t_i = forecast.t0 + i*dt and the ideal
/// viewpoints -> initial guess (warm start; cold: each of `cold_starts`, probed, the best
/// continued) -> iterate
/// `Q <- Q - step * M^-1 grad J` with `step` starting at min(1/eta, 2 * last accepted step)
/// and halved until J decreases (at most max_backtracks times) -> stop on relative decrease
/// < relative_tolerance (Converged), no descent found (Converged) or max_iterations
/// (IterationLimit). J never rises between accepted iterates. With a warm start, optionally
/// a second descent from the obstacle-free optimum (see restart_from_quadratic_optimum).
/// Then an optional L-BFGS polish preconditioned by M (polish_iterations). Deterministic:
/// the same inputs give the same result bit for bit (no randomness, no threads).
///
/// Cost: one bulk map query of n * (obstacle_samples_per_segment + occlusion_samples)
/// points per evaluation (1800 for the defaults), two banded triangular solves with the
/// CHOLMOD factor (3 columns) per iteration; no heap allocation inside the iteration loop.
class TrajectoryPlanner {
 public:
  /// @throws std::invalid_argument with `config.validate()`'s message if the config is bad.
  explicit TrajectoryPlanner(const PlannerConfig& config = {});
  ~TrajectoryPlanner();
  TrajectoryPlanner(TrajectoryPlanner&&) noexcept;
  TrajectoryPlanner& operator=(TrajectoryPlanner&&) noexcept;
  TrajectoryPlanner(const TrajectoryPlanner&) = delete;
  TrajectoryPlanner& operator=(const TrajectoryPlanner&) = delete;

  const PlannerConfig& config() const;

  /// Replaces the config. The CHOLMOD factor of M is kept when (n, dt, alpha, lambda_shot)
  /// are unchanged and re-factored otherwise.
  /// @throws std::invalid_argument with `config.validate()`'s message if the config is bad.
  void setConfig(const PlannerConfig& config);

  /// Plans n waypoints from `start` (the drone at forecast.t0).
  ///
  /// @param start drone position q_0 [m] in W at forecast.t0.
  /// @param forecast actor poses; must have exactly config().n + 1 poses (poses[0] at t0),
  ///        all finite, dt > 0; when forecast.dt != config().dt the poses are re-sampled by
  ///        time (linear, yaw along the shortest arc, constant velocity past the last pose).
  ///        A non-empty position_covariance must have as many entries as poses.
  /// @param shot the shot; rho >= 0 and all fields finite.
  /// @param map signed distance field (+ in free space); queried in bulk.
  /// @param warm_start previous trajectory (any n, dt): shifted to the new t0 by linear
  ///        interpolation in time, with the new start as its first knot and constant-velocity
  ///        extrapolation past its end. Ignored (cold start) if null, non-finite, older than
  ///        max_warm_start_age_s or in the future. Cold start: every waypoint at `start`.
  /// @return InvalidInput with a message (and no waypoints) for a bad forecast, shot or
  ///        start (non-finite; or outside the map, i.e. negative distance with zero gradient,
  ///        which is how the DistanceMap reads unmapped space), or a map that returns a
  ///        non-finite distance at the start or initial guess; otherwise finite waypoints.
  ///        A start inside an obstacle is planned (best escape) and flagged.
  /// @param start_velocity the vehicle's velocity at `start` [m/s], W (zero: at rest); used
  ///        with PlannerConfig::start_velocity_continuity; non-finite is InvalidInput.
  PlanResult plan(const Eigen::Vector3d& start, const ActorForecast& forecast, const ShotSpec& shot,
                  const SignedDistanceField& map, const Trajectory* warm_start = nullptr,
                  const Eigen::Vector3d& start_velocity = Eigen::Vector3d::Zero());

  /// The validation and set-up part of `plan()`.
  /// @return empty on success (and fills `inputs`), else the InvalidInput message.
  std::optional<std::string> prepare(
      const Eigen::Vector3d& start, const ActorForecast& forecast, const ShotSpec& shot,
      const SignedDistanceField& map, const Trajectory* warm_start, PlanInputs* inputs,
      const Eigen::Vector3d& start_velocity = Eigen::Vector3d::Zero()) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Waypoint yaw [rad] from each q_i towards the actor a_i (atan2 in the xy plane; 0 when they
/// coincide in xy).
std::vector<double> yawTowardsActor(const Eigen::MatrixX3d& waypoints,
                                    const Eigen::MatrixX4d& actor);

}  // namespace cinepilot::planning
