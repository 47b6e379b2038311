#include "cinepilot/control/dji_vehicle.hpp"

#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

namespace cinepilot::control {
namespace {

using dji::DjiGimbalAngles;

DjiConfig validConfig() {
  DjiConfig c;
  c.app_id = 1234567;
  c.app_key = "0123456789abcdef";
  return c;
}

TEST(DjiFactory, FailsWithClearMessageWithoutSdk) {
  if (djiSupportCompiled()) {
    GTEST_SKIP() << "built with the DJI Onboard-SDK";
  }
  std::string error;
  EXPECT_EQ(makeDjiVehicle(validConfig(), &error), nullptr);
  EXPECT_EQ(error,
            "cinepilot was built without the DJI Onboard-SDK (configure with "
            "-DCINEPILOT_WITH_DJI_OSDK=ON and install the SDK)");
  EXPECT_EQ(makeDjiVehicle(validConfig(), nullptr), nullptr);  // null error pointer is fine
}

// Only in builds with the SDK: the factory validates the config and does not connect.
TEST(DjiFactory, WithSdkValidatesConfigWithoutConnecting) {
  if (!djiSupportCompiled()) {
    GTEST_SKIP() << "built without the DJI Onboard-SDK";
  }
  std::string error;
  EXPECT_EQ(makeDjiVehicle(DjiConfig{}, &error), nullptr);  // no app id/key
  EXPECT_NE(error.find("dji.app_id"), std::string::npos) << error;
  const auto vehicle = makeDjiVehicle(validConfig(), &error);
  ASSERT_NE(vehicle, nullptr);
  EXPECT_EQ(vehicle->name(), "dji");
}

TEST(DjiConfig, DefaultNeedsCredentialsAndValidOneValidates) {
  const auto error = DjiConfig{}.validate();
  ASSERT_TRUE(error.has_value());
  EXPECT_NE(error->find("dji.app_id"), std::string::npos) << *error;
  EXPECT_FALSE(validConfig().validate().has_value());
  DjiConfig c = validConfig();
  c.max_vertical_speed_mps = 9;
  ASSERT_TRUE(c.validate().has_value());
  EXPECT_NE(c.validate()->find("dji.max_vertical_speed_mps = 9"), std::string::npos);
  c = validConfig();
  c.baud_rate = 12;
  EXPECT_NE(c.validate()->find("dji.baud_rate"), std::string::npos);
}

TEST(DjiConversions, YawEnuToDjiHeading) {
  EXPECT_NEAR(dji::yawEnuToDjiDeg(0.0), 90.0, 1e-12);           // east
  EXPECT_NEAR(dji::yawEnuToDjiDeg(M_PI / 2), 0.0, 1e-12);       // north
  EXPECT_NEAR(dji::yawEnuToDjiDeg(M_PI), -90.0, 1e-12);         // west
  EXPECT_NEAR(dji::yawEnuToDjiDeg(-M_PI / 2), 180.0, 1e-12);    // south
  EXPECT_NEAR(dji::yawEnuToDjiDeg(3 * M_PI / 4), -45.0, 1e-12);  // north-west
}

TEST(DjiConversions, QuaternionYawRoundTrip) {
  // A pure NED yaw rotation by h: q = (cos h/2, 0, 0, sin h/2); its ENU yaw is pi/2 - h.
  for (double h = -3.0; h <= 3.0; h += 0.25) {
    const double yaw = dji::yawEnuFromDjiQuaternion(std::cos(h / 2), 0, 0, std::sin(h / 2));
    EXPECT_NEAR(wrapAngle(yaw - (M_PI / 2 - h)), 0.0, 1e-12) << h;
    // And back to DJI degrees gives h.
    EXPECT_NEAR(dji::yawEnuToDjiDeg(yaw), wrapAngle(h) * 180 / M_PI, 1e-9) << h;
  }
}

TEST(DjiConversions, GeodeticToEnu) {
  const dji::GeodeticOrigin origin{0.7, 0.2, 100.0};
  const Eigen::Vector3d zero = dji::enuFromGeodetic(0.7, 0.2, 100.0, origin);
  EXPECT_NEAR(zero.norm(), 0.0, 1e-9);
  // 1e-5 rad north is R * 1e-5 = 63.78137 m; east is scaled by cos(latitude).
  const Eigen::Vector3d n = dji::enuFromGeodetic(0.7 + 1e-5, 0.2, 103.0, origin);
  EXPECT_NEAR(n.y(), 63.78137, 1e-6);
  EXPECT_NEAR(n.x(), 0.0, 1e-9);
  EXPECT_NEAR(n.z(), 3.0, 1e-12);
  const Eigen::Vector3d e = dji::enuFromGeodetic(0.7, 0.2 + 1e-5, 100.0, origin);
  EXPECT_NEAR(e.x(), 63.78137 * std::cos(0.7), 1e-6);
}

TEST(DjiConversions, NeuSwapsHorizontalAxes) {
  const Eigen::Vector3d enu(1, 2, 3);
  EXPECT_EQ(dji::neuFromEnu(enu), Eigen::Vector3d(2, 1, 3));
  EXPECT_EQ(dji::enuFromNeu(dji::neuFromEnu(enu)), enu);
}

TEST(DjiConversions, VelocityCommandFeedForwardGainAndLimits) {
  DjiConfig c = validConfig();
  c.position_gain_per_s = 0.5;
  c.max_horizontal_speed_mps = 5;
  c.max_vertical_speed_mps = 2;
  Setpoint sp;
  sp.position_W = Eigen::Vector3d(2, 0, 10);
  sp.velocity_W = Eigen::Vector3d(1, 1, 0);
  const Eigen::Vector3d v = dji::velocityCommandEnu(sp, Eigen::Vector3d(0, 0, 9), c);
  EXPECT_NEAR((v - Eigen::Vector3d(2, 1, 0.5)).norm(), 0.0, 1e-12);
  // Limits: horizontal norm clipped keeping direction, vertical clamped.
  sp.velocity_W = Eigen::Vector3d(30, 40, -9);
  const Eigen::Vector3d w = dji::velocityCommandEnu(sp, Eigen::Vector3d(2, 0, 10), c);
  EXPECT_NEAR(w.head<2>().norm(), 5.0, 1e-12);
  EXPECT_NEAR(w.x() / w.y(), 0.75, 1e-12);
  EXPECT_NEAR(w.z(), -2.0, 1e-12);
  // Hold and NaN give zero.
  sp.hold = true;
  EXPECT_EQ(dji::velocityCommandEnu(sp, Eigen::Vector3d::Zero(), c), Eigen::Vector3d::Zero());
  sp.hold = false;
  EXPECT_EQ(dji::velocityCommandEnu(
                sp, Eigen::Vector3d(std::numeric_limits<double>::quiet_NaN(), 0, 0), c),
            Eigen::Vector3d::Zero());
}

TEST(DjiConversions, GimbalAnglesToDjiUnitsAndRanges) {
  GimbalAngles g;
  g.pitch_rad = 20 * M_PI / 180;  // looking 20 degrees down
  g.yaw_rad = 10 * M_PI / 180;    // to the left (CCW)
  g.roll_rad = 1 * M_PI / 180;
  const DjiGimbalAngles a = dji::gimbalToDji(g);
  EXPECT_EQ(a.pitch, -200);
  EXPECT_EQ(a.yaw, -100);
  EXPECT_EQ(a.roll, 10);
  g.pitch_rad = 2.0;  // 114.6 degrees down: clamped to DJI's -90
  g.roll_rad = -1.0;  // -57.3: clamped to -35
  g.yaw_rad = std::numeric_limits<double>::quiet_NaN();
  const DjiGimbalAngles b = dji::gimbalToDji(g);
  EXPECT_EQ(b.pitch, -900);
  EXPECT_EQ(b.roll, -350);
  EXPECT_EQ(b.yaw, 0);
}

}  // namespace
}  // namespace cinepilot::control
