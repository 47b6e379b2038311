#pragma once
/// @file
/// The DJI Onboard-SDK flight adapter (`--flight dji`), its settings and the SDK-free logic it
/// is built from.
///
/// The adapter itself (src/control/dji_vehicle.cpp) is compiled only when cinepilot is
/// configured with `-DCINEPILOT_WITH_DJI_OSDK=ON` and the SDK (Onboard-SDK 3.9.0, `osdk-core`)
/// is found; it has been compiled and linked against that SDK and exercised on a pseudo-terminal
/// that never answers, but never connected to a flight controller or flown. Everything in this
/// header except `DjiVehicle`/`makeDjiVehicle` is compiled in every build and unit-tested
/// (tests/control/dji_test.cpp). docs/deploy.md ("DJI adapter") describes what the adapter
/// does at start, in flight and when it loses control authority.
///
/// Frames and units: cinepilot's W is ENU with yaw counter-clockwise from east, the body B is
/// FLU, angles are radians. The OSDK uses a ground NEU frame for velocity and control, NED for
/// attitude, yaw clockwise from north in degrees, gimbal angles in 0.1 degree.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "cinepilot/control/flight_interface.hpp"
#include "cinepilot/core/config_fields.hpp"
#include "cinepilot/core/frames.hpp"

namespace cinepilot::control {

/// What `DjiVehicle::stop()` (and the destructor) does with a vehicle that is still airborne
/// under the adapter's control authority.
enum class DjiStopAction {
  kLand,   ///< command an auto-landing (Control::land), then release authority
  kHover,  ///< command zero velocity once and release authority: the FC hovers (P-GPS)
};

/// Connection, telemetry, GPS-gate and control settings for the DJI adapter. The YAML keys
/// (`djiConfigFromYaml`, section `dji:`) are the field names.
struct DjiConfig {
  /// Serial device of the flight controller's OSDK UART.
  std::string device = "/dev/ttyUSB0";
  /// [baud] must match DJI Assistant 2 (SDK page) and be one the SDK's Linux serial driver
  /// sets: 4800, 9600, 19200, 38400, 57600, 115200, 230400, 921600 or 1000000 (any other value
  /// leaves the port at 0 baud, i.e. hung up).
  int baud_rate = 921600;
  /// Application id and key from developer.dji.com (activation). Required.
  int app_id = 0;
  std::string app_key;
  /// [s] how long to wait for each acknowledgement (activation, authority, subscription,
  /// take-off, landing). The SDK takes whole seconds: the value is rounded up.
  double response_timeout_s = 1.0;

  /// [Hz] package 0: TOPIC_QUATERNION, TOPIC_VELOCITY, TOPIC_ALTITUDE_FUSIONED (each up to
  /// 200 Hz in OSDK 3.9.0).
  int telemetry_rate_hz = 50;
  /// [Hz] package 1: TOPIC_GPS_FUSED, TOPIC_GPS_SIGNAL_LEVEL, TOPIC_GIMBAL_ANGLES,
  /// TOPIC_STATUS_FLIGHT, TOPIC_STATUS_DISPLAYMODE, TOPIC_CONTROL_DEVICE (each up to 50 Hz).
  int status_rate_hz = 50;
  /// [Hz] package 2: TOPIC_GPS_DETAILS (up to 5 Hz) and TOPIC_HEIGHT_HOMEPOINT (up to 1 Hz).
  int slow_rate_hz = 1;

  /// GPS gate: the local origin is set, and start() proceeds, only once all of these have held
  /// without a break for `gps_hold_s`. TOPIC_GPS_SIGNAL_LEVEL, 0 (worst) .. 5 (best).
  int min_gps_signal_level = 4;
  /// Minimum TOPIC_GPS_FUSED.visibleSatelliteNumber.
  int min_satellites = 10;
  /// Minimum TOPIC_GPS_DETAILS.fix (the receiver's fix type; 3 = 3-D fix on u-blox-style
  /// receivers). 0 disables the check: use 0 in DJI Assistant 2's simulator, where
  /// TOPIC_GPS_DETAILS is documented not to work.
  int min_gps_fix_type = 3;
  /// [s] how long the thresholds must hold before the origin is set.
  double gps_hold_s = 5.0;
  /// [s] start() fails, naming the failing threshold, when the gate has not passed by then.
  double gps_wait_timeout_s = 60.0;

  /// On the ground at start(): false = start() fails ("take off manually first"), true = the
  /// adapter takes authority and commands an auto take-off.
  bool allow_takeoff = false;
  /// [s] how long the take-off may take (FC "in air" and the take-off display mode finished).
  double takeoff_timeout_s = 25.0;
  /// What stop() does with an airborne vehicle it controls.
  DjiStopAction on_stop = DjiStopAction::kLand;

  /// [s] telemetry older than this means the link is lost: set-points are refused.
  double link_timeout_s = 0.5;
  /// [s] after the first set-point the FC must show SDK control (display mode
  /// MODE_NAVI_SDK_CTRL) within this time, or the set-points count as not accepted.
  double command_ack_timeout_s = 1.5;
  /// [rad] and [s]: a gimbal whose reported angles stay further than the tolerance from the
  /// commanded ones for the timeout is reported as not following.
  double gimbal_tolerance_rad = 0.06;
  double gimbal_ack_timeout_s = 2.0;

  /// [1/s] position error gain: commanded velocity = feed-forward + gain * (setpoint - state).
  /// The adapter flies DJI's velocity mode, which is what the OSDK offers for smooth tracking.
  double position_gain_per_s = 1.0;
  /// [m/s] horizontal and vertical command limits (DJI accepts up to 30 and 5).
  double max_horizontal_speed_mps = 10.0;
  double max_vertical_speed_mps = 3.0;

  /// @return empty if valid, else one line naming the key (`dji.<field>`), its value and the
  /// rule, e.g. "dji.status_rate_hz = 100 exceeds 50 Hz, the maximum of TOPIC_GPS_FUSED".
  std::optional<std::string> validate() const;
};

/// Every key of the `dji:` section with unit, range and meaning (docs/config.md). Its ranges
/// refuse absurd values; `DjiConfig::validate()` adds the SDK's exact rules (baud rates,
/// per-topic rate limits, the link timeout against the rates).
const config::Fields<DjiConfig>& djiConfigFields();

/// Parses the text of the `dji:` section (a YAML map of the `DjiConfig` keys above; a document
/// whose only top-level key is `dji` is accepted too). Keys that are absent keep `base`'s
/// values; an empty or null document returns `base`. `on_stop` takes `land` or `hover`.
/// `app_id` 0 and an empty `app_key` are let through (credentials may come from elsewhere;
/// `makeDjiVehicle` refuses them); every other value is checked with `DjiConfig::validate()`.
/// @throws std::invalid_argument with one line naming the key (`dji.<key> = <value>: must be
/// <rule>`, `dji.<key>: unknown key (known: ...)`) for malformed YAML, an unknown key, a wrong
/// type, a non-finite or out-of-range number, or a result that fails `DjiConfig::validate()`.
DjiConfig djiConfigFromYaml(const std::string& yaml_text_of_the_dji_section, const DjiConfig& base);

/// Typed state of the adapter, for the runtime's status line and decisions.
enum class DjiStatusCode {
  kNotStarted,       ///< start() not called yet
  kFailed,           ///< start() failed (message says why); nothing is commanded
  kFlying,           ///< authority held, set-points accepted
  kLinkLost,         ///< telemetry stale: set-points refused
  kAuthorityLost,    ///< pilot / RC mode switch / FC automation took over: commanding stopped
  kCommandsIgnored,  ///< set-points sent but the FC never showed SDK control
  kLanding,          ///< landing commanded by the adapter
  kLanded,           ///< on the ground after the adapter's landing
  kStopped,          ///< stop() ran: authority released, subscription removed
};

/// One-word name of a status code ("flying", "authority_lost", ...).
std::string_view djiStatusName(DjiStatusCode code);

struct DjiStatus {
  DjiStatusCode code = DjiStatusCode::kNotStarted;
  std::string message;  ///< one line, empty when nothing to add
};

/// The DJI adapter. Besides `FlightInterface` it reports a typed status, lands on request and
/// stops cleanly. Not copyable or movable. Call everything from one thread (the flight-control
/// thread); the SDK's own threads only update counters the adapter reads.
class DjiVehicle : public FlightInterface {
 public:
  /// Connects, activates, clears stale subscription packages, subscribes, waits for the GPS
  /// gate, then takes control authority (and takes off when allowed). Returns in bounded time:
  /// about 5 s (the SDK's fixed version-request wait) on a silent serial line, at most
  /// `gps_wait_timeout_s` + `takeoff_timeout_s` + a few `response_timeout_s` otherwise.
  /// @return false with one line in *error; the status is then kFailed.
  bool start(std::string* error) override = 0;
  /// Sends one set-point. @return false (and sends nothing) unless the status is kFlying: the
  /// link, authority and command acceptance are checked from telemetry on every call, and a
  /// loss is logged once and latched.
  bool sendSetpoint(const Setpoint& setpoint) override = 0;
  /// @return false when not flying under the adapter's authority or when the gimbal has not
  /// followed the commanded angles for `gimbal_ack_timeout_s`.
  bool sendGimbal(const GimbalAngles& gimbal) override = 0;

  /// Current status (re-evaluated from telemetry).
  virtual DjiStatus status() = 0;
  /// Commands an auto-landing (only while flying under the adapter's authority) and waits for
  /// the FC's acknowledgement. @return false with a reason otherwise.
  virtual bool land(std::string* error) = 0;
  /// End of flight: applies `on_stop` while airborne under authority (with kLand it waits up to
  /// 120 s for the FC to report the vehicle on the ground), releases authority, removes the
  /// subscription packages. Idempotent; the destructor calls it, so destroying a flying
  /// adapter lands the vehicle.
  virtual void stop() = 0;
};

/// The message `makeDjiVehicle` reports when the SDK was not compiled in.
inline constexpr std::string_view kDjiNotBuiltMessage =
    "cinepilot was built without the DJI Onboard-SDK (configure with "
    "-DCINEPILOT_WITH_DJI_OSDK=ON and install the SDK)";

/// True when this build contains the DJI adapter.
bool djiSupportCompiled();

/// Creates the DJI adapter, not yet connected (see `DjiVehicle::start`). Its `state()` leaves
/// `timestamp` and `timestamp_sample` at 0 (the SDK's package time is not on cinepilot's
/// clock): stamp the state with the pipeline clock when you read it. Position is NaN until the
/// GPS gate has set the origin.
/// @param error receives a one-line reason when the result is null (may be null itself).
/// @return null with `kDjiNotBuiltMessage` when built without the SDK, or with the validation
/// message when `config` is invalid.
std::unique_ptr<DjiVehicle> makeDjiVehicle(const DjiConfig& config, std::string* error);

/// Pure pieces of the adapter (no SDK, no clock: times are passed in, in seconds).
namespace dji {

// ---- Telemetry topics and packages -------------------------------------------------------

/// The OSDK 3.9.0 topics the adapter subscribes (names as in Telemetry::TopicName).
enum class Topic {
  kQuaternion,
  kVelocity,
  kAltitudeFusioned,
  kHeightHomepoint,
  kGpsFused,
  kGpsDetails,
  kGpsSignalLevel,
  kGimbalAngles,
  kStatusFlight,
  kStatusDisplayMode,
  kControlDevice,
};

/// SDK name, e.g. "TOPIC_GPS_FUSED".
std::string_view topicName(Topic topic);
/// [Hz] the topic's maximum rate: the `maxFreq` column of OSDK 3.9.0's
/// `Telemetry::TopicDataBase` (api/src/dji_subscription.cpp), which `startPackage` enforces.
/// SDK builds check this table against the SDK's (`sdkTopicTableMismatch`).
int topicMaxRateHz(Topic topic);

/// One subscription package.
struct Package {
  int id = 0;                 ///< package id (0..4 in OSDK 3.9.0)
  std::string_view rate_key;  ///< config key holding its rate, e.g. "telemetry_rate_hz"
  int rate_hz = 0;
  std::vector<Topic> topics;
};
/// The three packages the adapter subscribes, with the rates from `config`.
std::vector<Package> packages(const DjiConfig& config);
/// @return empty when every package's rate is in [1, max rate of each of its topics], else one
/// line naming the key, the topic and its maximum.
std::optional<std::string> checkPackageRates(const std::vector<Package>& packages);

/// In SDK builds: empty when `topicMaxRateHz` agrees with the linked SDK's table, else the
/// first disagreement. Without the SDK: always empty (nothing to compare with).
std::optional<std::string> sdkTopicTableMismatch();

// ---- GPS gate ------------------------------------------------------------------------------

/// One reading of the GPS health topics. Out-of-range and non-finite values (an uninitialised
/// SDK buffer reads as NaN or 0xFF..) count as unhealthy.
struct GpsSample {
  double time_s = 0;        ///< [s] when it was read (any monotonic clock)
  int signal_level = 0;     ///< TOPIC_GPS_SIGNAL_LEVEL, 0..5
  int satellites = 0;       ///< TOPIC_GPS_FUSED.visibleSatelliteNumber
  double fix_type = 0;      ///< TOPIC_GPS_DETAILS.fix
  double latitude_rad = 0;  ///< TOPIC_GPS_FUSED
  double longitude_rad = 0;
};

/// Passes once the thresholds of `DjiConfig` have held without a break for `gps_hold_s`; any
/// failing sample restarts the hold. Pure state machine; feed it samples in time order.
class GpsGate {
 public:
  explicit GpsGate(const DjiConfig& config);
  /// A sample with a time earlier than the previous one restarts the hold.
  void update(const GpsSample& sample);
  /// True once the hold time has elapsed (stays true until a failing sample).
  bool ready() const { return ready_; }
  /// Why the gate is not passed (empty when ready), e.g. "3 satellites < dji.min_satellites 10".
  const std::string& reason() const { return reason_; }
  /// The sample that completed the hold (meaningful when ready()).
  const GpsSample& lastSample() const { return last_; }

 private:
  int min_signal_level_;
  int min_satellites_;
  int min_fix_type_;
  double hold_s_;
  std::optional<double> healthy_since_s_;
  bool ready_ = false;
  std::string reason_ = "no GPS sample yet";
  GpsSample last_;
};

/// The altitude z = 0 maps to: the take-off altitude. On the ground it is the current fused
/// altitude (TOPIC_ALTITUDE_FUSIONED); airborne it is TOPIC_HEIGHT_HOMEPOINT (the fused
/// altitude at the last take-off, same ICAO model). @return nullopt when the value needed is
/// not finite, or when airborne without a received home-point altitude.
std::optional<double> takeoffAltitudeM(bool airborne, bool have_homepoint_altitude,
                                       double homepoint_altitude_m, double fused_altitude_m);

// ---- Authority and command acceptance ------------------------------------------------------

/// OSDK 3.9.0 constants the monitor interprets (dji_status.hpp, dji_telemetry.hpp).
inline constexpr int kFlightStatusStopped = 0;    ///< VehicleStatus::FlightStatus::STOPED
inline constexpr int kFlightStatusOnGround = 1;   ///< ON_GROUND
inline constexpr int kFlightStatusInAir = 2;      ///< IN_AIR
inline constexpr int kModeManual = 0;             ///< DisplayMode::MODE_MANUAL_CTRL
inline constexpr int kModeAttitude = 1;           ///< MODE_ATTITUDE
inline constexpr int kModePGps = 6;               ///< MODE_P_GPS
inline constexpr int kModeAssistedTakeoff = 10;   ///< MODE_ASSISTED_TAKEOFF
inline constexpr int kModeAutoTakeoff = 11;       ///< MODE_AUTO_TAKEOFF
inline constexpr int kModeAutoLanding = 12;       ///< MODE_AUTO_LANDING
inline constexpr int kModeGoHome = 15;            ///< MODE_NAVI_GO_HOME
inline constexpr int kModeSdkControl = 17;        ///< MODE_NAVI_SDK_CTRL
inline constexpr int kModeForceAutoLanding = 33;  ///< MODE_FORCE_AUTO_LANDING
inline constexpr int kModeEngineStart = 41;       ///< MODE_ENGINE_START
inline constexpr int kControlDeviceRc = 0;        ///< SDKInfo.deviceStatus: RC
inline constexpr int kControlDeviceApp = 1;       ///< mobile SDK app
inline constexpr int kControlDeviceSerial = 2;    ///< onboard SDK (us)
/// CtlrMode::CTRL_MODE_HORIZ_VEL_VERT_VEL_YAW_ANG, the mode our set-points select.
inline constexpr int kCtrlModeVelocityYawAngle = 3;

/// The status topics at one instant plus the age of each package.
struct StatusSample {
  double time_s = 0;                         ///< [s] now
  double fast_package_age_s = 1e9;           ///< [s] since package 0 last arrived
  double status_package_age_s = 1e9;         ///< [s] since package 1 last arrived
  int flight_status = kFlightStatusStopped;  ///< TOPIC_STATUS_FLIGHT
  int display_mode = kModeManual;            ///< TOPIC_STATUS_DISPLAYMODE
  int control_device = kControlDeviceRc;     ///< TOPIC_CONTROL_DEVICE.deviceStatus
  bool sdk_authority = false;                ///< TOPIC_CONTROL_DEVICE.flightStatus
  int control_mode = 0;                      ///< TOPIC_CONTROL_DEVICE.controlMode
};

/// Why the adapter stopped (or must not start) commanding.
enum class Loss {
  kNone,
  kLinkLost,          ///< a package is older than link_timeout_s
  kRcTookOver,        ///< control device is the RC (mode switch out of F/P-SDK, sticks)
  kAppTookOver,       ///< control device is a mobile-SDK app
  kAuthorityRevoked,  ///< the FC cleared the OSDK authority flag
  kModeSwitch,        ///< display mode manual / attitude, or P-GPS after SDK control
  kReturnHome,        ///< MODE_NAVI_GO_HOME (RC button, low battery, lost RC link)
  kForcedLanding,     ///< MODE_AUTO_LANDING not commanded by us, or MODE_FORCE_AUTO_LANDING
  kMotorsStopped,     ///< flight status on ground / stopped while we were flying
  kCommandsIgnored,   ///< no MODE_NAVI_SDK_CTRL within command_ack_timeout_s of commanding
};
/// One line for a loss, e.g. "RC took over (control device RC)".
std::string describe(Loss loss);

/// Watches the status topics while the adapter holds authority. Latches the first loss: once
/// lost, `update` keeps returning it until `reset`. Pure; feed it samples in time order.
class AuthorityMonitor {
 public:
  explicit AuthorityMonitor(const DjiConfig& config);
  /// Authority obtained at `time_s` (starts watching; clears a previous loss).
  void reset(double time_s);
  /// A set-point was sent at `time_s`.
  void onSetpointSent(double time_s);
  /// The adapter commanded take-off / landing at `time_s` (those display modes are expected).
  void onTakeoffCommanded(double time_s);
  void onLandingCommanded(double time_s);
  /// @return the latched loss, or kNone while control is ours.
  Loss update(const StatusSample& sample);
  Loss loss() const { return loss_; }
  /// True when the adapter commanded landing and the FC reports on ground / stopped.
  bool landed() const { return landed_; }
  /// True when, in SDK control, TOPIC_CONTROL_DEVICE.controlMode was not the velocity/yaw-angle
  /// mode our set-points select (kCtrlModeVelocityYawAngle). Not a loss (the mapping is taken
  /// from dji_status.hpp and unverified on a vehicle): the adapter logs it once.
  bool controlModeMismatch() const { return control_mode_mismatch_; }

 private:
  double link_timeout_s_;
  double command_ack_timeout_s_;
  Loss loss_ = Loss::kNone;
  std::optional<double> first_setpoint_s_;
  std::optional<double> last_setpoint_s_;
  bool seen_sdk_mode_ = false;
  bool takeoff_commanded_ = false;
  bool landing_commanded_ = false;
  bool landed_ = false;
  bool control_mode_mismatch_ = false;
};

/// Checks that the gimbal follows the commands (`setAngle` is never acknowledged): the
/// reported angles must come within the tolerance of the latest command at least once every
/// `gimbal_ack_timeout_s` while commands keep coming. Angles relative to the body, radians.
class GimbalMonitor {
 public:
  explicit GimbalMonitor(const DjiConfig& config);
  void onCommand(double time_s, const GimbalAngles& commanded);
  /// `measured` is the gimbal attitude relative to the body reported by the FC.
  void onMeasurement(double time_s, const GimbalAngles& measured);
  /// False once the gimbal has been away from the command for longer than the timeout.
  bool following() const { return following_; }

 private:
  double tolerance_rad_;
  double timeout_s_;
  std::optional<GimbalAngles> commanded_;
  std::optional<double> off_since_s_;
  bool following_ = true;
};

/// DJI's blocking calls return the SDK's shared ACK buffer even on a timeout, i.e. possibly the
/// ACK of an earlier, different command. @return true only when the ACK is for the expected
/// command (set and id) and the SDK reports no error.
bool ackIsSuccessFor(std::uint8_t ack_cmd_set, std::uint8_t ack_cmd_id, bool sdk_error,
                     std::uint8_t want_cmd_set, std::uint8_t want_cmd_id);

/// One line for a failed obtain-authority ACK code (ErrorCode::ControlACK::SetControl).
std::string describeObtainAuthorityAck(std::uint32_t code);

/// SDK whole-second timeout for a duration [s]: rounded up, at least 1.
int wholeSeconds(double seconds);

// ---- Frames and units ---------------------------------------------------------------------

/// ENU yaw [rad] -> DJI yaw set-point [deg], clockwise from north, in (-180, 180].
double yawEnuToDjiDeg(double yaw_enu_rad);

/// Yaw [rad, ENU] of a DJI attitude quaternion (q0 = w; rotates body FRD into ground NED).
double yawEnuFromDjiQuaternion(double q0, double q1, double q2, double q3);

/// Full attitude R_W_B (W = ENU, B = FLU) of a DJI attitude quaternion (body FRD -> NED).
/// A non-finite or zero quaternion gives the identity.
Eigen::Quaterniond attitudeWBFromDjiQuaternion(double q0, double q1, double q2, double q3);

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

/// TOPIC_GIMBAL_ANGLES (x = pitch, y = roll, z = yaw, degrees, yaw a NED heading) -> angles
/// relative to the body in cinepilot's convention, given the body's ENU yaw.
GimbalAngles gimbalFromDjiTelemetry(double pitch_deg, double roll_deg, double yaw_ned_deg,
                                    double body_yaw_enu_rad);

}  // namespace dji
}  // namespace cinepilot::control
