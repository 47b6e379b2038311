#pragma once
/// @file
/// The DJI Onboard-SDK flight adapter (`--flight dji`).
///
/// The adapter itself (src/control/dji_vehicle.cpp) is compiled only when cinepilot is
/// configured with `-DCINEPILOT_WITH_DJI_OSDK=ON` and the SDK (OSDK 3.x API: `DJI::OSDK::Vehicle`,
/// `Control::flightCtrl`, `Gimbal::setAngle`, `DataSubscription`) is found. The SDK is not in
/// Debian, so that file has NOT been compiled or flown by the cinepilot authors: treat it as a
/// starting point to be verified on the bench (props off) first; see docs/deploy.md.
///
/// The frame and unit conversions it relies on are plain functions in `dji` below; they are
/// always compiled and unit-tested.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "cinepilot/control/flight_interface.hpp"
#include "cinepilot/core/frames.hpp"

namespace cinepilot::control {

/// Connection and control settings for the DJI adapter.
struct DjiConfig {
  /// Serial device of the flight controller's OSDK UART.
  std::string device = "/dev/ttyUSB0";
  /// [baud] must match the value set in DJI Assistant 2 (SDK page).
  int baud_rate = 921600;
  /// Application id and key from developer.dji.com (activation). Required.
  int app_id = 0;
  std::string app_key;
  /// [s] how long to wait for each acknowledgement (activation, control authority, telemetry).
  double response_timeout_s = 1.0;
  /// [Hz] rate of the telemetry package (position, velocity, attitude, gimbal); FC max is 50
  /// for GPS-fused position.
  int telemetry_rate_hz = 50;
  /// [1/s] position error gain: commanded velocity = feed-forward + gain * (setpoint - state).
  /// The adapter flies DJI's velocity mode, which is what the OSDK offers for smooth tracking.
  double position_gain_per_s = 1.0;
  /// [m/s] horizontal and vertical command limits (DJI accepts up to 30 and 5).
  double max_horizontal_speed_mps = 10.0;
  double max_vertical_speed_mps = 3.0;

  /// @return empty if valid, else a message naming the field, its value and the rule.
  std::optional<std::string> validate() const;
};

/// The message `makeDjiVehicle` reports when the SDK was not compiled in.
inline constexpr std::string_view kDjiNotBuiltMessage =
    "cinepilot was built without the DJI Onboard-SDK (configure with "
    "-DCINEPILOT_WITH_DJI_OSDK=ON and install the SDK)";

/// True when this build contains the DJI adapter.
bool djiSupportCompiled();

/// Creates the DJI adapter (not yet connected: `start()` opens the serial link, activates,
/// takes control authority and subscribes to telemetry). Its `state()` leaves `timestamp` and
/// `timestamp_sample` at 0 (the SDK's package time is not on cinepilot's clock): stamp the
/// state with the pipeline clock when you read it. Position is NaN until the first GPS fix.
/// @param error receives a one-line reason when the result is null (may be null itself).
/// @return null with `kDjiNotBuiltMessage` when built without the SDK, or with the
/// validation message when `config` is invalid.
std::unique_ptr<FlightInterface> makeDjiVehicle(const DjiConfig& config, std::string* error);

/// Frame and unit conversions between cinepilot (W = ENU, yaw CCW from east, FLU gimbal
/// angles, radians) and the DJI OSDK (ground frame NEU for control, NED attitude, yaw
/// clockwise from north in degrees, gimbal in 0.1 degree).
namespace dji {

/// ENU yaw [rad] -> DJI yaw set-point [deg], clockwise from north, in (-180, 180].
double yawEnuToDjiDeg(double yaw_enu_rad);

/// Yaw [rad, ENU] of a DJI attitude quaternion (q0 = w; rotates body FRD into ground NED).
double yawEnuFromDjiQuaternion(double q0, double q1, double q2, double q3);

/// Local tangent plane around a geodetic origin.
struct GeodeticOrigin {
  double latitude_rad = 0;
  double longitude_rad = 0;
  double height_m = 0;  ///< height that maps to z = 0
};

/// Geodetic position -> ENU metres relative to `origin`, with the small-area (equirectangular)
/// approximation on a sphere of radius 6378137 m: the error grows with the square of the
/// distance from the origin, so re-anchor the origin for flights that roam kilometres.
Eigen::Vector3d enuFromGeodetic(double latitude_rad, double longitude_rad, double height_m,
                                const GeodeticOrigin& origin);

/// ENU vector -> DJI ground NEU (x north, y east, z up) and back.
Eigen::Vector3d neuFromEnu(const Eigen::Vector3d& v_enu);
Eigen::Vector3d enuFromNeu(const Eigen::Vector3d& v_neu);

/// Velocity command [m/s, ENU] for `setpoint` given the current position: feed-forward plus
/// `gain * (position error)`, with horizontal and vertical norms clipped to the limits.
/// Hold set-points and non-finite inputs give zero (hover in place).
Eigen::Vector3d velocityCommandEnu(const Setpoint& setpoint, const Eigen::Vector3d& position_W,
                                   const DjiConfig& config);

/// Gimbal angles relative to the body (cinepilot FLU convention, pitch > 0 looks down) ->
/// DJI absolute AngleData in 0.1 degree, clamped to the documented input ranges:
/// yaw [-3200, 3200], roll [-350, 350], pitch [-900, 300] (negative pitch looks down).
/// Assumes the gimbal is in "Follow" mode (yaw referenced to the body).
struct DjiGimbalAngles {
  std::int16_t yaw = 0;
  std::int16_t roll = 0;
  std::int16_t pitch = 0;
};
DjiGimbalAngles gimbalToDji(const GimbalAngles& gimbal);

}  // namespace dji
}  // namespace cinepilot::control
