// Parts of the DJI adapter that do not need the SDK: config validation and the frame and unit
// conversions (always compiled, unit-tested in tests/control/dji_test.cpp).
#include <algorithm>
#include <cmath>
#include <sstream>

#include "cinepilot/control/dji_vehicle.hpp"

namespace cinepilot::control {

std::optional<std::string> DjiConfig::validate() const {
  std::ostringstream msg;
  if (device.empty()) {
    msg << "dji.device is empty (expected the serial port, e.g. /dev/ttyUSB0)";
  } else if (baud_rate < 9600 || baud_rate > 4000000) {
    msg << "dji.baud_rate = " << baud_rate << " must be in [9600, 4000000]";
  } else if (app_id <= 0) {
    msg << "dji.app_id = " << app_id << " must be the positive id from developer.dji.com";
  } else if (app_key.empty()) {
    msg << "dji.app_key is empty (expected the key from developer.dji.com)";
  } else if (!(response_timeout_s > 0 && response_timeout_s <= 30)) {
    msg << "dji.response_timeout_s = " << response_timeout_s << " must be in (0, 30] s";
  } else if (telemetry_rate_hz < 1 || telemetry_rate_hz > 200) {
    msg << "dji.telemetry_rate_hz = " << telemetry_rate_hz << " must be in [1, 200] Hz";
  } else if (!(position_gain_per_s >= 0 && position_gain_per_s <= 5)) {
    msg << "dji.position_gain_per_s = " << position_gain_per_s << " must be in [0, 5] 1/s";
  } else if (!(max_horizontal_speed_mps > 0 && max_horizontal_speed_mps <= 30)) {
    msg << "dji.max_horizontal_speed_mps = " << max_horizontal_speed_mps
        << " must be in (0, 30] m/s (DJI limit)";
  } else if (!(max_vertical_speed_mps > 0 && max_vertical_speed_mps <= 5)) {
    msg << "dji.max_vertical_speed_mps = " << max_vertical_speed_mps
        << " must be in (0, 5] m/s (DJI limit)";
  } else {
    return std::nullopt;
  }
  return msg.str();
}

namespace dji {
namespace {
constexpr double kEarthRadiusM = 6378137.0;
constexpr double kRadToDeg = 180.0 / M_PI;

double wrapDeg(double deg) {
  double a = std::fmod(deg + 180.0, 360.0);
  if (a <= 0) a += 360.0;
  return a - 180.0;
}

std::int16_t tenthsOfDegree(double rad, int lo, int hi) {
  if (!std::isfinite(rad)) return 0;
  const double v = std::round(rad * kRadToDeg * 10.0);
  return static_cast<std::int16_t>(std::clamp(v, static_cast<double>(lo), static_cast<double>(hi)));
}
}  // namespace

double yawEnuToDjiDeg(double yaw_enu_rad) { return wrapDeg(90.0 - yaw_enu_rad * kRadToDeg); }

double yawEnuFromDjiQuaternion(double q0, double q1, double q2, double q3) {
  const double yaw_ned = std::atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3));
  return wrapAngle(M_PI / 2 - yaw_ned);
}

Eigen::Vector3d enuFromGeodetic(double latitude_rad, double longitude_rad, double height_m,
                                const GeodeticOrigin& origin) {
  const double east = kEarthRadiusM * wrapAngle(longitude_rad - origin.longitude_rad) *
                      std::cos(origin.latitude_rad);
  const double north = kEarthRadiusM * (latitude_rad - origin.latitude_rad);
  return {east, north, height_m - origin.height_m};
}

Eigen::Vector3d neuFromEnu(const Eigen::Vector3d& v) { return {v.y(), v.x(), v.z()}; }
Eigen::Vector3d enuFromNeu(const Eigen::Vector3d& v) { return {v.y(), v.x(), v.z()}; }

Eigen::Vector3d velocityCommandEnu(const Setpoint& setpoint, const Eigen::Vector3d& position_W,
                                   const DjiConfig& config) {
  if (setpoint.hold || !setpoint.position_W.allFinite() || !setpoint.velocity_W.allFinite() ||
      !position_W.allFinite()) {
    return Eigen::Vector3d::Zero();
  }
  Eigen::Vector3d v =
      setpoint.velocity_W + config.position_gain_per_s * (setpoint.position_W - position_W);
  const double horizontal = v.head<2>().norm();
  if (horizontal > config.max_horizontal_speed_mps) {
    v.head<2>() *= config.max_horizontal_speed_mps / horizontal;
  }
  v.z() = std::clamp(v.z(), -config.max_vertical_speed_mps, config.max_vertical_speed_mps);
  return v;
}

DjiGimbalAngles gimbalToDji(const GimbalAngles& gimbal) {
  DjiGimbalAngles out;
  // DJI yaw and pitch turn the other way round (clockwise yaw, pitch up positive); roll
  // (right side down positive) agrees with FLU roll about +x.
  out.yaw = tenthsOfDegree(-wrapAngle(gimbal.yaw_rad), -3200, 3200);
  out.roll = tenthsOfDegree(gimbal.roll_rad, -350, 350);
  out.pitch = tenthsOfDegree(-gimbal.pitch_rad, -900, 300);
  return out;
}

}  // namespace dji
}  // namespace cinepilot::control
