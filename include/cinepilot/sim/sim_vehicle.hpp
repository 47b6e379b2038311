#pragma once
/// @file
/// The simulated quadrotor: a point mass with speed and acceleration limits tracking
/// position + velocity setpoints, a rate-limited body yaw and a rate-limited 3-axis gimbal.
/// `SimFlightInterface` exposes it to the flight-control stage as a `control::FlightInterface`.

#include <mutex>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "cinepilot/control/flight_interface.hpp"
#include "cinepilot/core/frames.hpp"
#include "cinepilot/msg/vehicle_state.hpp"

namespace cinepilot::sim {

/// Position loop: `v_des = v_sp + kp * (p_sp - p)`, where the proportional part is capped by
/// the braking speed `sqrt(2 * braking_fraction * a_max * |e|)` and the result by `max_speed`;
/// the velocity loop `a = (v_des - v) / velocity_tau_s` is saturated at `max_accel` (a PD on
/// position with velocity feed-forward, saturated). Semi-implicit Euler at <= `max_substep_s`.
/// The ground is a floor: z >= 0 (the vehicle does not otherwise touch the World; collisions
/// are measured, not simulated). The gimbal moves each axis towards its command at <= its
/// rate limit and within its angle limits (yaw wraps freely). Not thread-safe.
class SimVehicle {
 public:
  struct Config {
    double max_speed_mps = 12;
    double max_accel_mps2 = 6;
    double kp_per_s = 1.2;            ///< position gain [1/s]
    double velocity_tau_s = 0.25;     ///< velocity loop time constant [s]
    double braking_fraction = 0.7;    ///< share of max_accel used by the braking-speed cap
    double max_yaw_rate_radps = 1.5;
    double gimbal_max_rate_radps = 3.0;     ///< per axis
    double gimbal_pitch_min_rad = -0.5;     ///< up 28 deg (pitch > 0 tilts down)
    double gimbal_pitch_max_rad = 1.5708;   ///< straight down
    double gimbal_roll_limit_rad = 0.5;
    double max_substep_s = 0.005;
  };

  SimVehicle() : SimVehicle(Config{}) {}
  explicit SimVehicle(const Config& config, const Eigen::Vector3d& start_W = Eigen::Vector3d::Zero(),
                      double yaw_rad = 0);

  /// Sets the tracked setpoint. hold = true latches the current position with zero velocity.
  /// @return false (ignored) when it contains a non-finite value.
  bool setSetpoint(const control::Setpoint& setpoint);
  /// @return false (ignored) for non-finite angles. Angles are clamped to the limits.
  bool setGimbalCommand(const GimbalAngles& command);

  /// Advances dt seconds (sub-stepped). dt <= 0 or non-finite: no change.
  void step(double dt);

  /// Truth state, stamped with the vehicle's own simulated time.
  VehicleState state() const;
  double timeS() const { return time_s_; }
  const Eigen::Vector3d& acceleration() const { return accel_W_; }
  const Config& config() const { return config_; }
  /// Teleports (tests, scenario reset).
  void reset(const Eigen::Vector3d& position_W, double yaw_rad, double time_s = 0);

 private:
  void substep(double dt);

  Config config_;
  double time_s_ = 0;
  Eigen::Vector3d p_W_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_W_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_W_ = Eigen::Vector3d::Zero();
  double yaw_rad_ = 0;
  GimbalAngles gimbal_, gimbal_cmd_;
  control::Setpoint setpoint_;
};

/// The LiDAR's pose in W for a vehicle state and the mount T_B_L (config).
inline Eigen::Isometry3d lidarPose(const VehicleState& state, const Eigen::Isometry3d& T_B_L) {
  return bodyPose(state.position_W, state.yaw_rad) * T_B_L;
}

/// The gimbal camera's optical frame in W for a vehicle state (frames.hpp cameraPose), with the
/// gimbal origin `t_B_G` in the body frame.
inline Eigen::Isometry3d cameraPoseOf(const VehicleState& state,
                                      const Eigen::Vector3d& t_B_G = Eigen::Vector3d::Zero()) {
  return cameraPose(bodyPose(state.position_W, state.yaw_rad), state.gimbal, t_B_G);
}

/// `control::FlightInterface` over a SimVehicle, shared between the simulator thread (which
/// calls `step`) and the flight-control thread (which calls `state`, `sendSetpoint`,
/// `sendGimbal`). Every method locks one small mutex, so all are thread-safe.
class SimFlightInterface final : public control::FlightInterface {
 public:
  explicit SimFlightInterface(const SimVehicle& vehicle) : vehicle_(vehicle) {}

  bool start(std::string* error) override;
  VehicleState state() const override;
  /// Before `start()` setpoints and gimbal commands are refused (return false).
  bool sendSetpoint(const control::Setpoint& setpoint) override;
  bool sendGimbal(const GimbalAngles& gimbal) override;
  std::string name() const override { return "sim"; }

  /// Simulator side: advances the vehicle.
  void step(double dt);
  /// A copy of the vehicle (truth, acceleration, config).
  SimVehicle vehicle() const;

 private:
  mutable std::mutex mutex_;
  SimVehicle vehicle_;
  bool started_ = false;
};

}  // namespace cinepilot::sim
