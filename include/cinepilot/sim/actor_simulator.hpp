#pragma once
/// @file
/// The filmed actor: a person, bicycle or car following the scenario's path polyline.

#include <vector>

#include <Eigen/Core>

#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/sim/scenario.hpp"

namespace cinepilot::sim {

/// Truth state of the actor at time `time_s`.
struct ActorState {
  double time_s = 0;
  Eigen::Vector3d position_W = Eigen::Vector3d::Zero();  ///< [m] x, y, centre height
  double yaw_rad = 0;                                     ///< [rad] heading in W
  Eigen::Vector3d velocity_W = Eigen::Vector3d::Zero();  ///< [m/s]
  double speed_mps = 0;
  double yaw_rate_radps = 0;
  double gait_phase_rad = 0;  ///< walking/pedalling/wheel phase, for the renderer
  bool finished = false;      ///< stopped at the end of a non-looping path
  /// As the planner's forecast pose (x, y, z, yaw).
  Eigen::Vector4d pose() const { return {position_W.x(), position_W.y(), position_W.z(), yaw_rad}; }
};

/// Moves the actor along its path at the scenario speed.
/// - person: moves exactly along the polyline at `speed` (a person can turn on the spot); the
///   heading follows the direction of motion through a first-order filter (time constant
///   `person_heading_tau_s`), so corners give a smooth turn of the body.
/// - bicycle / car: a unicycle model steered by pure pursuit (look-ahead
///   `max(lookahead_min_m, lookahead_s * speed)`) with a yaw-rate limit and a lateral
///   acceleration limit (it slows down for sharp corners) and a longitudinal acceleration
///   limit; it cuts corners by up to about half the look-ahead.
/// At the path end: with `loop` the actor continues along the closing segment to the first
/// point and starts over; otherwise it brakes, stops on the last point and reports `finished`.
/// Starts at the first path point, heading along the first segment, at cruise speed.
/// Deterministic; not thread-safe.
class ActorSimulator {
 public:
  struct Config {
    double person_heading_tau_s = 0.3;
    double lookahead_s = 0.6;
    double lookahead_min_m = 2.0;
    double bicycle_max_yaw_rate_radps = 1.2;
    double car_max_yaw_rate_radps = 0.7;
    double max_lateral_accel_mps2 = 3.0;
    double max_longitudinal_accel_mps2 = 2.0;
    /// [m] centre height (the z of the truth pose) per kind.
    double person_centre_height_m = 1.0;
    double bicycle_centre_height_m = 1.0;
    double car_centre_height_m = 0.75;
    /// [s] internal integration step (step(dt) sub-steps)
    double max_substep_s = 0.01;
  };

  explicit ActorSimulator(const ActorSpec& spec) : ActorSimulator(spec, Config{}) {}
  ActorSimulator(const ActorSpec& spec, const Config& config);

  /// Advances the actor by dt seconds. dt <= 0 or non-finite: no change.
  void step(double dt);
  const ActorState& state() const { return state_; }
  ActorKind kind() const { return spec_.kind; }
  const ActorSpec& spec() const { return spec_; }
  double centreHeightM() const;
  /// Total path length [m] (with the closing segment when looping).
  double pathLengthM() const { return cumulative_.back(); }
  /// Point on the path at arc length s (wrapped when looping, clamped otherwise).
  Eigen::Vector2d pathPoint(double s) const;
  /// Arc length of the path point closest to p (global search).
  double closestArcLength(const Eigen::Vector2d& p) const;

 private:
  void substep(double dt);
  double wrapS(double s) const;
  Eigen::Vector2d pathDirection(double s) const;

  ActorSpec spec_;
  Config config_;
  std::vector<Eigen::Vector2d> pts_;     // polyline points, closed loops repeat the first
  std::vector<double> cumulative_;       // arc length at each point
  ActorState state_;
  double s_ = 0;                         // progress along the path [m] (unwrapped)
};

/// The actor's body as solids in W for the LiDAR (a person: a capsule from 0.25 m to 1.55 m,
/// radius 0.25 m; a bicycle: a 1.8 x 0.6 x 1.8 m box; a car: a 4.2 x 1.8 x 1.5 m box, as
/// axis-aligned boxes of the yawed footprint: bounding, so slightly larger when diagonal).
std::vector<Primitive> actorShapes(const ActorState& state, ActorKind kind);

}  // namespace cinepilot::sim
