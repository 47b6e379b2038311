#pragma once
/// @file
/// The stopping guard of the flight-control stage: at every control tick the vehicle must keep
/// a *stopping trajectory* (brake along the current velocity at `decel_mps2` once a command can
/// take effect) that stays `drone_radius_m + mapErrorBound()` clear of every known obstacle
/// and every unknown voxel in the distance field over its whole length. `TrajectoryFollower`
/// asks it whether braking may wait one more control period; when it may not, the follower
/// sends the stop instead of the planner's setpoint (docs/design-notes.md, "Stopping guard").
///
/// The check is independent of the vehicle's controller: during the delay before a brake can
/// act, the vehicle may accelerate anywhere within `max_accel_mps2`, so the stop is a tube
/// around the nominal straight stop that widens with the possible change of direction. It uses
/// only the *true* geometry's 1-Lipschitz property and the map's error bound:
/// true clearance(q) >= field(q) - mapErrorBound(), so a sample q whose field value exceeds
/// the requirement by m proves a ball of radius m clear, and the next sample is placed where
/// that ball ends (no step can skip a voxel).
///
/// Example:
/// @code
///   StoppingGuard guard(config);                          // config.validate() checked
///   const StopCheck c = guard.check(state.position_W, state.velocity_W,
///                                   latency_s + period_s, map);
///   if (!c.safe) { /* brake now: guard.brakeSetpoint(...) */ }
/// @endcode

#include <limits>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "cinepilot/control/flight_interface.hpp"
#include "cinepilot/core/types.hpp"

namespace cinepilot::control {

/// Result of checking one stopping trajectory.
struct StopCheck {
  /// The whole tube was proven clear (or, in recovery, never deeper than the start).
  bool safe = false;
  /// The vehicle already was inside the required clearance at the start; the check then only
  /// asks that the stop never gets closer than where the vehicle is (so it can leave).
  bool recovery = false;
  /// [m] smallest field distance seen at the samples (+inf when no sample was taken).
  double min_map_clearance_m = std::numeric_limits<double>::infinity();
  /// [m] smallest (field distance - requirement at that sample); negative = violation.
  double worst_margin_m = std::numeric_limits<double>::infinity();
  /// [m] distance along the nominal stop of the first violating sample (NaN if none).
  double violation_at_m = std::numeric_limits<double>::quiet_NaN();
  int samples = 0;                                            ///< field queries made
  double length_m = 0;                                        ///< [m] nominal stop length
  Eigen::Vector3d stop_point_W = Eigen::Vector3d::Zero();     ///< [m] nominal rest point
};

/// Configuration of the stopping guard. Every field has a unit and a validated range.
struct StoppingGuardConfig {
  /// Off: the follower behaves as before the guard (bench comparisons only).
  bool enabled = true;
  /// [m] voxel edge of the distance field the follower is given, in [0, 5]. The map's distance
  /// is measured between voxel centres, so it can over-state the clearance to a surface by
  /// up to half a voxel diagonal; 0 means an exact (analytic) field such as the ground-truth
  /// map. Must match the map: a larger value is only more cautious.
  double map_resolution_m = 1.0;
  /// [m] vehicle radius (props included), in [0, 5]; the true clearance kept is at least this.
  double drone_radius_m = 0.35;
  /// [m/s^2] deceleration the stopping trajectory assumes, in (0, max_accel_mps2]. Below the
  /// vehicle's limit, so the vehicle's position loop can follow it (the simulated vehicle's
  /// approach speed is capped at 0.7 of its 6 m/s^2).
  double decel_mps2 = 4.0;
  /// [m/s^2] the vehicle's acceleration limit, in (0, 50]: during the delay before a command
  /// takes effect the vehicle may accelerate up to this much in any direction.
  double max_accel_mps2 = 6.0;
  /// [s] from the vehicle state the follower is given to the setpoint taking effect in the
  /// vehicle, in [0, 1]. In the simulator: one control period plus one simulator step.
  double latency_s = 0.03;
  /// Most field queries per check, in [16, 100000]; a stop not proven within them is unsafe.
  int max_samples = 4000;

  /// @return empty if valid, else a message naming the field (prefixed "control.guard."), its
  /// value and the rule.
  std::optional<std::string> validate() const;
  /// Every field, "guard.enabled=true guard.map_resolution_m=1 ...".
  std::string toString() const;
};

/// See the file comment. Stateless apart from its configuration; copyable; no allocation.
class StoppingGuard {
 public:
  using Config = StoppingGuardConfig;

  StoppingGuard() : StoppingGuard(Config{}) {}
  /// @throws std::invalid_argument with `config.validate()`'s message if invalid.
  explicit StoppingGuard(const Config& config);

  const Config& config() const { return config_; }

  /// [m] how much the field may over-state the true clearance, from the resolution res and
  /// the drone radius r: h + min(h, 3 res^2 / (8 (r + h))) with h = sqrt(3)/2 res, half a
  /// voxel diagonal (the surface inside the nearest border voxel may be h from its centre)
  /// plus the trilinear interpolation's excess between voxel centres (1.174 m at 1 m and
  /// 0.553 m at 0.5 m for r = 0.35). Assumes the voxel distances are exact centre-to-centre
  /// distances. Measured in tests/control/stopping_guard_test.cpp.
  double mapErrorBound() const;
  /// [m] field distance the stop must keep: drone_radius_m + mapErrorBound().
  double requiredClearance() const { return config_.drone_radius_m + mapErrorBound(); }

  /// Checks the stop that starts braking `delay_s` after a state at `position_W` with
  /// `velocity_W`, braking at `decel` (default: config decel_mps2) along the velocity.
  /// `slow_direction_W` (optional, any length) is the nominal direction when the vehicle is so
  /// slow that it could be going anywhere by the time it brakes (the follower passes the
  /// direction to its setpoint); otherwise +x. Non-finite input is unsafe. Never throws.
  ///
  /// Normal mode: safe iff every point within the tube is proven `requiredClearance()` clear
  /// (see the file comment). Recovery (the start itself is inside that requirement): safe iff
  /// the field along the nominal line never drops below its value at the start, and stays
  /// known free if the start is. A near-rest start (speed <= max_accel * delay) whose proof
  /// fails within `3 x stop length` outside the requirement, where no stop from rest can be
  /// proven, gets the recovery rule too (`recovery` is then true).
  StopCheck check(const Eigen::Vector3d& position_W, const Eigen::Vector3d& velocity_W,
                  double delay_s, const SignedDistanceField& map,
                  std::optional<double> decel_mps2 = std::nullopt,
                  const Eigen::Vector3d* slow_direction_W = nullptr) const;

  /// A braking setpoint for a stop computed by `check`: position at its rest point, velocity
  /// zero (a position-controlled vehicle then decelerates onto the rest point along the
  /// checked line), the given yaw, `hold = false`.
  static Setpoint brakeSetpoint(const StopCheck& stop, double timestamp_s, double yaw_rad,
                                double yaw_rate_radps);

 private:
  Config config_;
};

}  // namespace cinepilot::control
