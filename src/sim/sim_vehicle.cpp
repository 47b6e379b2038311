#include "cinepilot/sim/sim_vehicle.hpp"

#include <algorithm>
#include <cmath>

namespace cinepilot::sim {
namespace {

bool finite(const GimbalAngles& g) {
  return std::isfinite(g.yaw_rad) && std::isfinite(g.pitch_rad) && std::isfinite(g.roll_rad);
}

double approach(double x, double target, double max_step) {
  return x + std::clamp(target - x, -max_step, max_step);
}

}  // namespace

SimVehicle::SimVehicle(const Config& config, const Eigen::Vector3d& start_W, double yaw_rad)
    : config_(config) {
  reset(start_W, yaw_rad);
}

void SimVehicle::reset(const Eigen::Vector3d& position_W, double yaw_rad, double time_s) {
  time_s_ = time_s;
  p_W_ = position_W;
  v_W_.setZero();
  accel_W_.setZero();
  yaw_rad_ = wrapAngle(yaw_rad);
  setpoint_ = control::Setpoint{};
  setpoint_.position_W = position_W;
  setpoint_.yaw_rad = yaw_rad_;
  gimbal_ = gimbal_cmd_ = GimbalAngles{};
}

bool SimVehicle::setSetpoint(const control::Setpoint& sp) {
  if (!sp.position_W.allFinite() || !sp.velocity_W.allFinite() || !std::isfinite(sp.yaw_rad)) return false;
  setpoint_ = sp;
  if (sp.hold) {
    setpoint_.position_W = p_W_;
    setpoint_.velocity_W.setZero();
    setpoint_.yaw_rad = yaw_rad_;
  }
  return true;
}

bool SimVehicle::setGimbalCommand(const GimbalAngles& g) {
  if (!finite(g)) return false;
  gimbal_cmd_.yaw_rad = wrapAngle(g.yaw_rad);
  gimbal_cmd_.pitch_rad = std::clamp(g.pitch_rad, config_.gimbal_pitch_min_rad, config_.gimbal_pitch_max_rad);
  gimbal_cmd_.roll_rad = std::clamp(g.roll_rad, -config_.gimbal_roll_limit_rad, config_.gimbal_roll_limit_rad);
  return true;
}

void SimVehicle::step(double dt) {
  if (!(dt > 0) || !std::isfinite(dt)) return;
  const int n = std::max(1, static_cast<int>(std::ceil(dt / config_.max_substep_s - 1e-9)));
  for (int i = 0; i < n; ++i) substep(dt / n);
  time_s_ += dt;
}

void SimVehicle::substep(double dt) {
  const double vmax = config_.max_speed_mps, amax = config_.max_accel_mps2;
  const Eigen::Vector3d e = setpoint_.position_W - p_W_;
  Eigen::Vector3d p_term = config_.kp_per_s * e;
  const double e_norm = e.norm();
  const double brake_speed = std::sqrt(2 * config_.braking_fraction * amax * e_norm);
  if (p_term.norm() > brake_speed) p_term *= brake_speed / p_term.norm();
  Eigen::Vector3d v_des = setpoint_.velocity_W + p_term;
  if (v_des.norm() > vmax) v_des *= vmax / v_des.norm();
  Eigen::Vector3d a = (v_des - v_W_) / std::max(config_.velocity_tau_s, dt);
  if (a.norm() > amax) a *= amax / a.norm();
  // Do not overshoot v_des within one step.
  if ((a * dt).norm() > (v_des - v_W_).norm()) a = (v_des - v_W_) / dt;
  accel_W_ = a;
  v_W_ += a * dt;
  if (v_W_.norm() > vmax) v_W_ *= vmax / v_W_.norm();
  p_W_ += v_W_ * dt;
  if (p_W_.z() < 0) {
    p_W_.z() = 0;
    v_W_.z() = std::max(0.0, v_W_.z());
  }
  yaw_rad_ = wrapAngle(yaw_rad_ + std::clamp(wrapAngle(setpoint_.yaw_rad - yaw_rad_),
                                             -config_.max_yaw_rate_radps * dt, config_.max_yaw_rate_radps * dt));
  const double g_step = config_.gimbal_max_rate_radps * dt;
  gimbal_.yaw_rad = wrapAngle(gimbal_.yaw_rad + std::clamp(wrapAngle(gimbal_cmd_.yaw_rad - gimbal_.yaw_rad), -g_step, g_step));
  gimbal_.pitch_rad = approach(gimbal_.pitch_rad, gimbal_cmd_.pitch_rad, g_step);
  gimbal_.roll_rad = approach(gimbal_.roll_rad, gimbal_cmd_.roll_rad, g_step);
}

VehicleState SimVehicle::state() const {
  VehicleState s;
  s.timestamp = s.timestamp_sample = time_s_;
  s.position_W = p_W_;
  s.velocity_W = v_W_;
  s.yaw_rad = yaw_rad_;
  s.gimbal = gimbal_;
  return s;
}

bool SimFlightInterface::start(std::string* /*error*/) {
  std::lock_guard<std::mutex> lock(mutex_);
  started_ = true;
  return true;
}

VehicleState SimFlightInterface::state() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return vehicle_.state();
}

bool SimFlightInterface::sendSetpoint(const control::Setpoint& setpoint) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!started_) return false;
  return vehicle_.setSetpoint(setpoint);
}

bool SimFlightInterface::sendGimbal(const GimbalAngles& gimbal) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!started_) return false;
  return vehicle_.setGimbalCommand(gimbal);
}

void SimFlightInterface::step(double dt) {
  std::lock_guard<std::mutex> lock(mutex_);
  vehicle_.step(dt);
}

SimVehicle SimFlightInterface::vehicle() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return vehicle_;
}

}  // namespace cinepilot::sim
