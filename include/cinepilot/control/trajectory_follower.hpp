#pragma once
/// @file
/// The flight-control stage's algorithm: sample the planner's latest `Trajectory` at the
/// current time into a position / velocity / yaw `Setpoint`, and gate it for safety against the
/// current signed distance field (docs/design.md section 5: refuse setpoints inside known obstacles,
/// hold position when the plan is stale or missing).
///
/// Example (one tick of the flight-control thread, at `config.rate_hz`):
/// @code
///   TrajectoryFollower follower(config);            // once; config.validate() checked before
///   const FollowResult r = follower.update(clock.now(), vehicle.state(),
///                                          trajectory.get(), map.get());
///   vehicle.sendSetpoint(r.setpoint);               // r.status says why if r.setpoint.hold
/// @endcode

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "cinepilot/control/flight_interface.hpp"
#include "cinepilot/control/stopping_guard.hpp"
#include "cinepilot/core/types.hpp"
#include "cinepilot/msg/vehicle_state.hpp"

namespace cinepilot::control {

/// How positions between waypoints are interpolated.
enum class Interpolation : std::uint8_t {
  /// Piecewise linear; velocity = segment difference / dt (discontinuous at waypoints).
  kLinear,
  /// Uniform Catmull-Rom (cubic Hermite with central-difference tangents): passes through
  /// every waypoint, C1 continuous; the velocity at a waypoint is the central difference
  /// (q_{i+1} - q_{i-1}) / (2 dt). Reproduces straight constant-speed motion exactly.
  kCubic,
};

/// Why the follower produced what it produced. `isHold` says which statuses hold position;
/// new values go before kCount (existing values keep their numbers).
enum class FollowStatus : std::uint8_t {
  kTracking = 0,         ///< setpoint sampled from the trajectory
  kEndOfTrajectory,      ///< now is past the last waypoint: setpoint = last waypoint, v = 0
  kHoldNoTrajectory,     ///< no trajectory (null, or no waypoints)
  kHoldStale,            ///< trajectory older than stale_timeout_s (or too far in the future)
  kHoldInvalidTrajectory,///< non-finite values, dt <= 0, or yaw size != waypoint count
  kHoldInvalidInput,     ///< non-finite time or vehicle position
  kHoldNoMap,            ///< require_map is set and no distance field was given
  kHoldUnsafeSetpoint,   ///< setpoint's distance to obstacles is below safety_margin_m
  kHoldUnsafePath,       ///< the straight segment from the vehicle to the setpoint is unsafe
  /// the stopping guard replaced the setpoint by a stop: waiting one more control period to
  /// brake would have let the stop come closer than the guard's required clearance (not a hold:
  /// the vehicle is commanded to decelerate onto the checked rest point)
  kGuardBrake,
  /// the stopping guard refused the planned direction while the vehicle was nearly at rest
  /// next to an obstacle, and sent a slow slide instead: the planned direction without its
  /// part into the obstacle (plus a push out of it when the vehicle is inside the required
  /// clearance), itself checked by the guard. Without it the vehicle stays frozen for as long
  /// as the plans keep pointing past the obstacle (not a hold).
  kGuardSlide,
  kCount  ///< number of statuses (not a status)
};
inline constexpr std::size_t kFollowStatusCount = static_cast<std::size_t>(FollowStatus::kCount);

/// Short stable name ("tracking", "hold_stale", ...) for logs and report.json.
std::string_view toString(FollowStatus status);

/// True for the statuses that make the follower hold position.
constexpr bool isHold(FollowStatus status) {
  switch (status) {
    case FollowStatus::kHoldNoTrajectory:
    case FollowStatus::kHoldStale:
    case FollowStatus::kHoldInvalidTrajectory:
    case FollowStatus::kHoldInvalidInput:
    case FollowStatus::kHoldNoMap:
    case FollowStatus::kHoldUnsafeSetpoint:
    case FollowStatus::kHoldUnsafePath:
      return true;
    case FollowStatus::kTracking:
    case FollowStatus::kEndOfTrajectory:
    case FollowStatus::kGuardBrake:
    case FollowStatus::kGuardSlide:
    case FollowStatus::kCount:
      return false;
  }
  return false;
}

/// Position, velocity and yaw of a trajectory at one time (no safety checks).
struct TrajectorySample {
  Eigen::Vector3d position_W = Eigen::Vector3d::Zero();  ///< [m]
  Eigen::Vector3d velocity_W = Eigen::Vector3d::Zero();  ///< [m/s]
  double yaw_rad = 0;                                    ///< [rad] in (-pi, pi]
  double yaw_rate_radps = 0;                             ///< [rad/s]
  bool past_end = false;  ///< t was after the last waypoint (clamped there, velocity zero)
  bool has_yaw = false;   ///< false when the trajectory carries no yaw values
};

/// Samples `trajectory` at time `t_s`.
///
/// Knots: q_0 at t0 (from `q0_W`, or extrapolated as 2 q_1 - q_2 when not given, q_1 when
/// there is a single waypoint), q_i = waypoints.row(i-1) at t0 + i dt. Times before t0 are
/// clamped to t0; after t0 + n dt to the last waypoint with zero velocity (`past_end`).
/// Yaw is interpolated linearly along the shortest arc between per-waypoint yaws (yaw[0] is
/// used for q_0), with the matching yaw rate.
/// @pre trajectory has >= 1 waypoint, dt > 0, finite values; yaw empty or of size n
/// (`TrajectoryFollower` checks this and holds otherwise; here it is the caller's job).
TrajectorySample sampleTrajectory(const Trajectory& trajectory, double t_s,
                                  Interpolation interpolation,
                                  const Eigen::Vector3d* q0_W = nullptr);

/// Samples the latest trajectory and gates the result for safety. Single-threaded: no threads,
/// no locks, no allocation in `update` (after construction); call it from the flight-control
/// thread only. Copyable (copies carry the statistics).
///
/// Safety gate, in order (the first failing check decides the status):
/// 1. inputs finite; trajectory present, well formed, and not stale
///    (`now - t0 <= stale_timeout_s`, and `t0 - now <= stale_timeout_s` for clock skew);
/// 2. the sampled setpoint has distance >= safety_margin_m in the distance field;
/// 3. the straight segment from the vehicle to the setpoint, sampled every
///    min(length / min_segment_samples, safety_margin_m) metres (at most max_segment_samples
///    points), keeps distance >= min(safety_margin_m, distance at the vehicle). The second term
///    lets a vehicle that drifted inside the margin move out, but never deeper. With a
///    1-Lipschitz field and that spacing the whole segment keeps at least half the required
///    clearance between samples.
/// Non-finite distances count as unsafe.
///    A vehicle inside the guard's required clearance that steps 2-3 have held in place for
///    `slide_after_hold_s` slides out instead (the guard's slide with its inside rule: along the
///    plan's direction without the part into the obstacle, away from it when that stays known
///    free, never closer than the start, its stop proven; status kGuardSlide) on every tick the
///    plan is refused, until one passes.
/// 4. the braking governor (if on) cuts the speed toward the nearest obstacle ahead (with the
///    guard on, also to the fastest speed whose stop the guard proves when braking waits two
///    control periods: guardSpeedLimit);
/// 5. the stopping guard (`Config::guard`, on by default): if braking could not safely wait one
///    more control period, i.e. the stop that starts `guard.latency_s + period_s()` from now (the
///    earliest a *next* setpoint can act) could come closer than the guard's required
///    clearance, the setpoint is replaced by the stop that starts after `guard.latency_s`
///    (status kGuardBrake; if that stop is not provably clear either, the harder stop at
///    `guard.max_accel_mps2` when it is better). Over consecutive brake ticks the rest point
///    is latched: a new stop replaces it only when its rest point lies nearer along the
///    velocity, so the vehicle decelerates onto a point that stays put. If the vehicle is then
///    nearly at rest, a slow slide along the obstacle (kGuardSlide, see there) replaces the stop
///    when the guard proves it safe (`slide_speed_mps`, `slide_step_m`). Needs the vehicle
///    velocity: a non-finite velocity holds (kHoldInvalidInput) while the guard is on.
///
/// Holding: `setpoint.hold = true`, velocity zero, position = the vehicle position when the
/// hold began (latched, so the vehicle does not creep with its own estimate while holding),
/// yaw = the vehicle's yaw then. The latch is released as soon as a safe sample is tracked.
class TrajectoryFollower {
 public:
  struct Config {
    /// [Hz] rate at which the caller runs `update` (docs/design.md: >= 20 Hz). The follower does
    /// not time itself; this is the contract the runtime schedules with (`period_s()`).
    double rate_hz = 50.0;
    /// [m] minimum signed distance required at the setpoint and along the path to it. Set it
    /// to the vehicle radius plus the map's error; the planner keeps a larger margin
    /// (its epsilon) so this gate only triggers on real trouble.
    double safety_margin_m = 0.6;
    /// [s] a trajectory whose t0 is older than this is stale -> hold. The planner replans at
    /// >= 5 Hz, so 1 s means several missed plans.
    double stale_timeout_s = 1.0;
    /// Interpolation between waypoints.
    Interpolation interpolation = Interpolation::kCubic;
    /// If true a missing distance field (nullptr) holds position; if false the safety gate is
    /// skipped without a map (bench tests only).
    bool require_map = true;
    /// Fewest samples on the vehicle-to-setpoint segment (>= 1).
    int min_segment_samples = 4;
    /// Most samples on that segment (bounds the cost: one distance query each).
    int max_segment_samples = 64;
    /// [m/s] feed-forward velocity is clipped to this norm (a sanity bound, not a limit the
    /// planner should rely on).
    double max_feedforward_speed_mps = 15.0;
    /// [m/s^2] braking governor: the speed along the vehicle's direction of motion is limited
    /// to sqrt(2 * braking_decel_mps2 * free), where `free` is how far the map stays at least
    /// `safety_margin_m` clear along that direction, so the vehicle can always stop before a
    /// known obstacle (a hold alone cannot undo momentum). 0 = off. >= 0.
    double braking_decel_mps2 = 0.0;
    /// [m] step of the governor's march along the direction of motion. > 0.
    double braking_step_m = 0.25;
    /// The stopping guard (stopping_guard.hpp): map resolution, drone radius, deceleration,
    /// vehicle acceleration limit and setpoint latency. Set `guard.map_resolution_m` to the
    /// map's voxel edge (0 for the analytic ground-truth field).
    StoppingGuardConfig guard;
    /// [m/s] speed of the guard's slide (status kGuardSlide), in [0, 5]; 0 = off (the vehicle
    /// then waits, braked, until a plan points away from the obstacle).
    double slide_speed_mps = 0.5;
    /// [m] how far ahead the slide's setpoint is placed (and checked), in (0, 5].
    double slide_step_m = 0.5;
    /// [s] a vehicle inside the guard's required clearance that the gate (steps 2-3) has held
    /// in place this long slides out along the plan (the guard's slide, inside rule) on every
    /// tick the gate refuses the plan, until a plan passes; in [0, 60]. Short holds are left
    /// alone: the plan usually clears within a few ticks.
    double slide_after_hold_s = 1.0;

    /// @return empty if valid, else a message naming the field, its value and the rule.
    std::optional<std::string> validate() const;
    /// One line with every field, for the run log.
    std::string toString() const;
    /// Control period [s] = 1 / rate_hz.
    double period_s() const { return 1.0 / rate_hz; }
  };

  /// Per-status counters since construction or `resetStats()`.
  struct Stats {
    std::uint64_t updates = 0;
    std::uint64_t speed_limited = 0;  ///< tracking updates whose speed the braking governor cut
    std::array<std::uint64_t, kFollowStatusCount> by_status{};  ///< indexed by FollowStatus
    /// [m] smallest clearance of a tracked setpoint; +inf if none yet.
    double min_setpoint_clearance_m = 0;
    /// Ticks whose setpoint the stopping guard replaced by a stop or a slide (== count(kGuardBrake)
    /// + count(kGuardSlide)).
    std::uint64_t guard_interventions = 0;
    /// Of those, ticks where neither the planned nor the hardest stop was provably clear (the
    /// vehicle was already committed; the better of the two was sent).
    std::uint64_t guard_no_safe_stop = 0;
    /// Of the guard's brakes, ticks that sent a checked slide instead (== count(kGuardSlide)).
    std::uint64_t guard_slides = 0;
    /// [m] smallest field distance the guard saw along any stop it checked; +inf if none yet.
    double guard_min_map_clearance_m = 0;
    std::uint64_t count(FollowStatus s) const { return by_status[static_cast<std::size_t>(s)]; }
    std::uint64_t holds() const;
  };

  /// Default configuration.
  TrajectoryFollower() : TrajectoryFollower(Config{}) {}
  /// @throws std::invalid_argument with `config.validate()`'s message if the config is invalid.
  explicit TrajectoryFollower(const Config& config);

  const Config& config() const { return config_; }

  /// Result of one tick.
  struct Result {
    Setpoint setpoint;
    FollowStatus status = FollowStatus::kHoldNoTrajectory;
    /// [m] distance of the sampled setpoint in the field (NaN when not evaluated: no map, or
    /// the check did not get that far).
    double setpoint_clearance_m = 0;
    /// [m] smallest field distance along the stop the guard checked this tick (NaN if the
    /// guard did not run).
    double guard_map_clearance_m = 0;
  };

  /// One control tick.
  /// @param now_s current time [s] on the pipeline clock (same time base as trajectory t0).
  /// @param state latest vehicle state (position, velocity and yaw are used).
  /// @param trajectory latest trajectory, or null when the planner has none.
  /// @param map current distance field, or null (see Config::require_map).
  /// @param q0_W the trajectory's start q_0 if known (see sampleTrajectory); may be null.
  /// Never throws; bad inputs produce a hold with the matching status.
  Result update(double now_s, const VehicleState& state, const Trajectory* trajectory,
                const SignedDistanceField* map, const Eigen::Vector3d* q0_W = nullptr);

  const Stats& stats() const { return stats_; }
  void resetStats();
  /// Status of the last `update` (kHoldNoTrajectory before the first).
  FollowStatus lastStatus() const { return last_status_; }

 private:
  Result hold(FollowStatus status, double now_s, const VehicleState& state, double clearance_m);
  void limitForBraking(const VehicleState& state, const SignedDistanceField& map, Setpoint* sp);
  /// [m/s] with the guard on: the largest speed in [0, v_max] along the unit `dir` whose stop,
  /// braking two control periods later, the guard proves (bisection to 0.05 m/s).
  double guardSpeedLimit(const VehicleState& state, const SignedDistanceField& map,
                         const Eigen::Vector3d& dir, double v_max) const;
  FollowStatus checkPath(const Eigen::Vector3d& from_W, const Eigen::Vector3d& to_W,
                         const SignedDistanceField& map) const;
  /// Step 5 of the gate on a tracking result: may replace it by a stop. @return true if it did.
  bool guard(const VehicleState& state, const SignedDistanceField& map, Result* r);
  /// The guard's slide (kGuardSlide): true and `*out` set when the vehicle is nearly at rest
  /// and a slow move along `toward_W` without its part into the obstacle (plus away from it
  /// when `inside` the required clearance and `push_away`) passes the guard and keeps the
  /// clearance.
  bool slide(const VehicleState& state, const SignedDistanceField& map,
             const Eigen::Vector3d& toward_W, bool inside, const Setpoint& planned, Setpoint* out,
             bool push_away = true) const;

  /// The trajectory sample as a setpoint: position, velocity, its yaw (or the vehicle's).
  static Setpoint plannedSetpoint(double now_s, const VehicleState& state,
                                  const TrajectorySample& sample);
  /// Steps 2-3 refused the plan while the vehicle is inside the guard's required clearance:
  /// the guard's slide (inside rule) along the plan's direction instead of a hold, if it is
  /// proven. Counted as a guard slide. @return the result, or nothing (hold as before).
  std::optional<Result> slideOut(double now_s, const VehicleState& state,
                                 const TrajectorySample& sample, const SignedDistanceField& map,
                                 double setpoint_clearance_m);

  Config config_;
  StoppingGuard guard_;
  Stats stats_;
  FollowStatus last_status_ = FollowStatus::kHoldNoTrajectory;
  bool holding_ = false;
  /// [s] when the current run of held ticks began; only a tracked plan ends it (NaN then).
  double held_since_s_ = std::numeric_limits<double>::quiet_NaN();
  Eigen::Vector3d hold_position_W_ = Eigen::Vector3d::Zero();
  /// The rest point of the guard brake in progress (set while consecutive ticks brake). A
  /// position-controlled vehicle only decelerates onto a rest point that stays put: one
  /// recomputed from every new state lies v delay + v^2 / (2 decel) ahead again, and the
  /// simulated vehicle's approach-speed cap sqrt(2 * 0.7 a_max * e) then asks for slightly
  /// *more* than the current speed, so a "brake" that kept being re-proven (or never could
  /// be) coasted on: in a forest_biker variant (tree seed 15) the drone flew 2.5 s at
  /// 9-11 m/s along a descending stop into the ground (docs/design-notes.md, "Guard brakes
  /// that brake").
  std::optional<Eigen::Vector3d> brake_point_W_;
  double hold_yaw_rad_ = 0;
};

/// Convenience alias: the flight-control stage's class under the name used in the issue.
using FlightController = TrajectoryFollower;
/// The follower's statistics (report.json's follower section).
using FollowStats = TrajectoryFollower::Stats;

}  // namespace cinepilot::control
