#pragma once
/// @file
/// The boundary between cinepilot and a flight controller. Implementations: the simulator's
/// vehicle (`sim::SimFlightInterface`) and the DJI Onboard-SDK adapter (`control::DjiVehicle`,
/// built only with -DCINEPILOT_WITH_DJI_OSDK=ON when the SDK is found).

#include <string>

#include <Eigen/Core>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/msg/vehicle_state.hpp"

namespace cinepilot::control {

/// A position/velocity/yaw setpoint in W for the vehicle's own position controller.
struct Setpoint {
  double timestamp = 0;                                     ///< [s]
  Eigen::Vector3d position_W = Eigen::Vector3d::Zero();     ///< [m]
  Eigen::Vector3d velocity_W = Eigen::Vector3d::Zero();     ///< [m/s] feed-forward
  double yaw_rad = 0;                                       ///< [rad] body yaw in W
  bool hold = false;  ///< true: hold the current position (velocity zero), ignore the rest
  /// [rad/s] yaw-rate feed-forward (0 when unknown). Last, so positional initialisers
  /// written before it was added keep their meaning.
  double yaw_rate_radps = 0;
};

/// Implementations must make every method safe to call from the flight-control thread; they
/// need not be safe to call from several threads at once.
class FlightInterface {
 public:
  virtual ~FlightInterface() = default;
  /// Connects / arms what is needed. @return false with a one-line reason in *error.
  virtual bool start(std::string* error) = 0;
  /// Latest vehicle state estimate.
  virtual VehicleState state() const = 0;
  /// Sends one setpoint. @return false if the vehicle rejected it.
  virtual bool sendSetpoint(const Setpoint& setpoint) = 0;
  /// Commands the gimbal angles (relative to the body).
  virtual bool sendGimbal(const GimbalAngles& gimbal) = 0;
  virtual std::string name() const = 0;
};

}  // namespace cinepilot::control
