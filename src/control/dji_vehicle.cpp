// DJI Onboard-SDK adapter: FlightInterface over DJI::OSDK::Vehicle (OSDK 3.x API).
//
// UNTESTED: compiled only with -DCINEPILOT_WITH_DJI_OSDK=ON when the SDK is found; the SDK is
// not available where cinepilot is developed, so this file has never been compiled against
// the real SDK or flown (only built against a stand-in header + stub library re-declaring the
// SDK calls it uses; see docs/deploy.md).
// It was written against the OSDK 3.x headers (dji_vehicle.hpp, dji_control.hpp,
// dji_gimbal.hpp, dji_subscription.hpp, dji_telemetry.hpp). Verify on the bench, props off,
// before any flight (docs/deploy.md).
//
// Control: horizontal + vertical velocity in the ground frame (NEU) with absolute yaw and
// stable mode, i.e. Control::flightCtrl(CtrlData{HORIZONTAL_VELOCITY | VERTICAL_VELOCITY |
// YAW_ANGLE | HORIZONTAL_GROUND | STABLE_ENABLE, v_north, v_east, v_up, yaw_deg}). The position
// loop closes here (dji::velocityCommandEnu). Position: GPS-fused latitude/longitude and
// fused height, relative to the first fix after start() (W origin = where start() ran).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <vector>

#include <dji_vehicle.hpp>

#include "cinepilot/control/dji_vehicle.hpp"
#include "cinepilot/core/log.hpp"

namespace cinepilot::control {
namespace {

using DJI::OSDK::Control;
using DJI::OSDK::Gimbal;
using DJI::OSDK::Vehicle;
namespace Telemetry = DJI::OSDK::Telemetry;

constexpr int kTelemetryPackage = 0;

class DjiVehicle final : public FlightInterface {
 public:
  explicit DjiVehicle(const DjiConfig& config) : config_(config) {}

  ~DjiVehicle() override {
    if (vehicle_ != nullptr) {
      if (subscribed_) vehicle_->subscribe->removePackage(kTelemetryPackage, timeoutS());
      if (have_authority_) vehicle_->releaseCtrlAuthority(timeoutS());
    }
  }

  DjiVehicle(const DjiVehicle&) = delete;
  DjiVehicle& operator=(const DjiVehicle&) = delete;

  bool start(std::string* error) override {
    auto fail = [&](const std::string& what) {
      if (error != nullptr) *error = "dji: " + what;
      return false;
    };
    vehicle_ = std::make_unique<Vehicle>(config_.device.c_str(),
                                         static_cast<uint32_t>(config_.baud_rate), true);
    if (vehicle_->protocolLayer == nullptr ||
        !vehicle_->protocolLayer->getDriver()->getDeviceStatus()) {
      return fail("cannot talk to the flight controller on " + config_.device +
                  " (device, baud rate, cable, API enabled in DJI Assistant 2?)");
    }
    Vehicle::ActivateData activation{};
    activation.ID = static_cast<uint32_t>(config_.app_id);
    key_.assign(config_.app_key.begin(), config_.app_key.end());
    key_.push_back('\0');
    activation.encKey = key_.data();
    activation.version = vehicle_->getFwVersion();
    if (DJI::OSDK::ACK::getError(vehicle_->activate(&activation, timeoutS()))) {
      return fail("activation failed (app id/key, internet on the DJI Go app first time)");
    }
    if (DJI::OSDK::ACK::getError(vehicle_->obtainCtrlAuthority(timeoutS()))) {
      return fail("could not obtain control authority (RC mode switch in P/F mode?)");
    }
    have_authority_ = true;
    if (DJI::OSDK::ACK::getError(vehicle_->subscribe->verify(timeoutS()))) {
      return fail("telemetry subscription version check failed");
    }
    Telemetry::TopicName topics[] = {Telemetry::TOPIC_QUATERNION, Telemetry::TOPIC_VELOCITY,
                                     Telemetry::TOPIC_GPS_FUSED, Telemetry::TOPIC_HEIGHT_FUSION,
                                     Telemetry::TOPIC_GIMBAL_ANGLES};
    const int topic_count = static_cast<int>(sizeof(topics) / sizeof(topics[0]));
    if (!vehicle_->subscribe->initPackageFromTopicList(
            kTelemetryPackage, topic_count, topics, false,
            static_cast<uint16_t>(config_.telemetry_rate_hz))) {
      return fail("could not create the telemetry package");
    }
    if (DJI::OSDK::ACK::getError(
            vehicle_->subscribe->startPackage(kTelemetryPackage, timeoutS()))) {
      vehicle_->subscribe->removePackage(kTelemetryPackage, timeoutS());
      return fail("could not start the telemetry package");
    }
    subscribed_ = true;
    log::info("dji: connected on {} at {} baud, telemetry at {} Hz", config_.device,
              config_.baud_rate, config_.telemetry_rate_hz);
    return true;
  }

  VehicleState state() const override {
    VehicleState s;
    if (!subscribed_) return s;
    const auto q = vehicle_->subscribe->getValue<Telemetry::TOPIC_QUATERNION>();
    const auto v = vehicle_->subscribe->getValue<Telemetry::TOPIC_VELOCITY>();
    const auto gps = vehicle_->subscribe->getValue<Telemetry::TOPIC_GPS_FUSED>();
    const double height = vehicle_->subscribe->getValue<Telemetry::TOPIC_HEIGHT_FUSION>();
    const auto gimbal = vehicle_->subscribe->getValue<Telemetry::TOPIC_GIMBAL_ANGLES>();
    {
      const std::lock_guard<std::mutex> lock(origin_mutex_);
      if (!have_origin_ && gps.visibleSatelliteNumber > 0) {
        origin_ = dji::GeodeticOrigin{gps.latitude, gps.longitude, height};
        have_origin_ = true;
      }
      if (have_origin_) {
        s.position_W = dji::enuFromGeodetic(gps.latitude, gps.longitude, height, origin_);
      } else {
        s.position_W.setConstant(std::numeric_limits<double>::quiet_NaN());  // no fix yet
      }
    }
    // TOPIC_VELOCITY is ground NEU when DJI Assistant 2 is set to ground frame (the default).
    s.velocity_W = dji::enuFromNeu(Eigen::Vector3d(v.data.x, v.data.y, v.data.z));
    s.yaw_rad = dji::yawEnuFromDjiQuaternion(q.q0, q.q1, q.q2, q.q3);
    // TOPIC_GIMBAL_ANGLES: x = pitch, y = roll, z = yaw [deg], DJI conventions (see
    // gimbalToDji); the yaw is a ground-frame heading, made relative to the body here.
    constexpr double kDegToRad = M_PI / 180.0;
    s.gimbal.pitch_rad = -gimbal.x * kDegToRad;
    s.gimbal.roll_rad = gimbal.y * kDegToRad;
    s.gimbal.yaw_rad = wrapAngle(M_PI / 2 - gimbal.z * kDegToRad - s.yaw_rad);
    return s;
  }

  bool sendSetpoint(const Setpoint& setpoint) override {
    if (!have_authority_) return false;
    const VehicleState now = state();
    const Eigen::Vector3d v_enu = now.position_W.allFinite()
                                      ? dji::velocityCommandEnu(setpoint, now.position_W, config_)
                                      : Eigen::Vector3d::Zero();
    const Eigen::Vector3d v_neu = dji::neuFromEnu(v_enu);
    const double yaw_deg =
        dji::yawEnuToDjiDeg(setpoint.hold || !std::isfinite(setpoint.yaw_rad) ? now.yaw_rad
                                                                               : setpoint.yaw_rad);
    // The flag ORs values of five different enums (deprecated between enum types in C++20).
    const auto bits = [](auto e) { return static_cast<unsigned>(e); };
    const auto flag = static_cast<uint8_t>(
        bits(Control::HORIZONTAL_VELOCITY) | bits(Control::VERTICAL_VELOCITY) |
        bits(Control::YAW_ANGLE) | bits(Control::HORIZONTAL_GROUND) |
        bits(Control::STABLE_ENABLE));
    Control::CtrlData data(flag, static_cast<float>(v_neu.x()), static_cast<float>(v_neu.y()),
                           static_cast<float>(v_neu.z()), static_cast<float>(yaw_deg));
    vehicle_->control->flightCtrl(data);
    return true;
  }

  bool sendGimbal(const GimbalAngles& gimbal) override {
    if (vehicle_ == nullptr || vehicle_->gimbal == nullptr) return false;
    const dji::DjiGimbalAngles a = dji::gimbalToDji(gimbal);
    Gimbal::AngleData data{};
    data.yaw = a.yaw;
    data.roll = a.roll;
    data.pitch = a.pitch;
    data.mode = 1;      // bit 0: absolute angles
    data.duration = 1;  // [0.1 s] reach the angles within one control period or so
    vehicle_->gimbal->setAngle(&data);
    return true;
  }

  std::string name() const override { return "dji"; }

 private:
  // OSDK blocking calls take whole seconds.
  int timeoutS() const {
    return std::max(1, static_cast<int>(std::lround(config_.response_timeout_s)));
  }

  DjiConfig config_;
  std::unique_ptr<Vehicle> vehicle_;
  std::vector<char> key_;  // activation keeps a char* into it
  bool have_authority_ = false;
  bool subscribed_ = false;
  mutable std::mutex origin_mutex_;  // state() is const but latches the origin once
  mutable bool have_origin_ = false;
  mutable dji::GeodeticOrigin origin_;
};

}  // namespace

bool djiSupportCompiled() { return true; }

std::unique_ptr<FlightInterface> makeDjiVehicle(const DjiConfig& config, std::string* error) {
  if (const auto invalid = config.validate()) {
    if (error != nullptr) *error = *invalid;
    return nullptr;
  }
  return std::make_unique<DjiVehicle>(config);
}

}  // namespace cinepilot::control
