#pragma once
/// @file
/// The vehicle's estimated state, as the flight controller reports it.

#include <Eigen/Core>

#include "cinepilot/core/frames.hpp"

namespace cinepilot {

struct VehicleState {
  double timestamp = 0;         ///< [s] publication time
  double timestamp_sample = 0;  ///< [s] measurement time
  Eigen::Vector3d position_W = Eigen::Vector3d::Zero();      ///< [m] body origin in W
  Eigen::Vector3d velocity_W = Eigen::Vector3d::Zero();      ///< [m/s] in W
  double yaw_rad = 0;                                         ///< [rad] body yaw in W
  GimbalAngles gimbal;                                        ///< [rad] relative to B
};

}  // namespace cinepilot
