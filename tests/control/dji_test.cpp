// The DJI adapter's SDK-free logic (every build), plus the few checks that need the SDK build
// (skipped without it). No vehicle is involved anywhere.
#include "cinepilot/control/dji_vehicle.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#if defined(CINEPILOT_HAVE_DJI_OSDK)
#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>
#endif

namespace cinepilot::control {
namespace {

using dji::DjiGimbalAngles;
using dji::Loss;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

DjiConfig validConfig() {
  DjiConfig c;
  c.app_id = 1234567;
  c.app_key = "0123456789abcdef";
  return c;
}

std::string errorOf(const DjiConfig& c) { return c.validate().value_or(""); }

// ---- Factory ---------------------------------------------------------------------------------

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
  EXPECT_EQ(vehicle->status().code, DjiStatusCode::kNotStarted);
  // Nothing is commanded before start().
  EXPECT_FALSE(vehicle->sendSetpoint(Setpoint{}));
  EXPECT_FALSE(vehicle->sendGimbal(GimbalAngles{}));
  EXPECT_FALSE(vehicle->land(&error));
  EXPECT_TRUE(std::isnan(vehicle->state().position_W.x()));
}

TEST(DjiFactory, SdkTopicTableMatchesOurs) {
  if (!djiSupportCompiled()) {
    GTEST_SKIP() << "built without the DJI Onboard-SDK (nothing to compare with)";
  }
  const auto mismatch = dji::sdkTopicTableMismatch();
  EXPECT_FALSE(mismatch.has_value()) << *mismatch;
}

#if defined(CINEPILOT_HAVE_DJI_OSDK)
// A pseudo-terminal whose master side never writes is a serial line with a silent flight
// controller. Before the fix, start() failed and the destructor then blocked for ever in the
// SDK's Vehicle destructor (its read thread sits in a read() that needs 18 bytes). The test has
// no time assertion: a hang is caught by the ctest timeout.
TEST(DjiSilentLine, FailedStartReturnsAndDestroys) {
  int master = -1;
  int slave = -1;
  char name[128] = {};
  ASSERT_EQ(openpty(&master, &slave, name, nullptr, nullptr), 0);
  DjiConfig c = validConfig();
  c.device = name;
  c.baud_rate = 115200;
  std::string error;
  {
    auto vehicle = makeDjiVehicle(c, &error);
    ASSERT_NE(vehicle, nullptr) << error;
    EXPECT_FALSE(vehicle->start(&error));
    EXPECT_NE(error.find("no answer"), std::string::npos) << error;
    EXPECT_NE(error.find(name), std::string::npos) << error;
    EXPECT_EQ(vehicle->status().code, DjiStatusCode::kFailed);
    EXPECT_FALSE(vehicle->sendSetpoint(Setpoint{}));
  }  // destructor returns
  // A second adapter on the same line refuses to start while the first SDK instance's read
  // thread is still parked on it.
  {
    auto again = makeDjiVehicle(c, &error);
    ASSERT_NE(again, nullptr);
    EXPECT_FALSE(again->start(&error));
    EXPECT_NE(error.find("still"), std::string::npos) << error;
  }
  // Both ends stay open until the process exits: the first adapter's SDK read thread is still
  // parked in read() on the slave, and is reclaimed with the process.
  (void)master;
  (void)slave;
}
#endif

// ---- Config ----------------------------------------------------------------------------------

TEST(DjiConfig, DefaultNeedsCredentialsAndValidOneValidates) {
  const auto error = DjiConfig{}.validate();
  ASSERT_TRUE(error.has_value());
  EXPECT_NE(error->find("dji.app_id"), std::string::npos) << *error;
  EXPECT_FALSE(validConfig().validate().has_value()) << *validConfig().validate();
  DjiConfig c = validConfig();
  c.max_vertical_speed_mps = 9;
  EXPECT_NE(errorOf(c).find("dji.max_vertical_speed_mps = 9"), std::string::npos) << errorOf(c);
  c = validConfig();
  c.baud_rate = 12;
  EXPECT_NE(errorOf(c).find("dji.baud_rate"), std::string::npos);
  c.baud_rate = 500000;  // a real UART rate, but not one the SDK's driver sets
  EXPECT_NE(errorOf(c).find("dji.baud_rate = 500000"), std::string::npos) << errorOf(c);
  c.baud_rate = 1000000;
  EXPECT_FALSE(c.validate().has_value());
}

TEST(DjiConfig, RatesAreCheckedPerPackageAgainstEachTopicsMaximum) {
  DjiConfig c = validConfig();
  c.telemetry_rate_hz = 200;  // quaternion, velocity, fused altitude all go to 200 Hz
  EXPECT_FALSE(c.validate().has_value()) << errorOf(c);
  c.telemetry_rate_hz = 201;
  EXPECT_NE(errorOf(c).find("dji.telemetry_rate_hz = 201 exceeds 200 Hz"), std::string::npos)
      << errorOf(c);
  c = validConfig();
  c.status_rate_hz = 200;  // the old single package accepted this; GPS fused stops at 50
  EXPECT_NE(errorOf(c).find("dji.status_rate_hz = 200 exceeds 50 Hz, the maximum of "
                            "TOPIC_GPS_FUSED"),
            std::string::npos)
      << errorOf(c);
  c = validConfig();
  c.slow_rate_hz = 5;  // GPS details allow 5, the home-point altitude only 1
  EXPECT_NE(errorOf(c).find("TOPIC_HEIGHT_HOMEPOINT"), std::string::npos) << errorOf(c);
  c = validConfig();
  c.telemetry_rate_hz = 0;
  EXPECT_NE(errorOf(c).find("dji.telemetry_rate_hz = 0 must be at least 1"), std::string::npos);
}

TEST(DjiConfig, PackagesHoldEveryTopicOnceWithinTheSdkTable) {
  const auto pkgs = dji::packages(validConfig());
  ASSERT_EQ(pkgs.size(), 3u);
  int count = 0;
  for (const auto& p : pkgs) {
    for (const auto t : p.topics) {
      ++count;
      EXPECT_GE(p.rate_hz, 1);
      EXPECT_LE(p.rate_hz, dji::topicMaxRateHz(t)) << dji::topicName(t);
      EXPECT_EQ(dji::topicName(t).substr(0, 6), "TOPIC_");
    }
  }
  EXPECT_EQ(count, 11);
  // The numbers transcribed from the SDK (api/src/dji_subscription.cpp).
  EXPECT_EQ(dji::topicMaxRateHz(dji::Topic::kAltitudeFusioned), 200);
  EXPECT_EQ(dji::topicMaxRateHz(dji::Topic::kGpsFused), 50);
  EXPECT_EQ(dji::topicMaxRateHz(dji::Topic::kGimbalAngles), 50);
  EXPECT_EQ(dji::topicMaxRateHz(dji::Topic::kGpsDetails), 5);
  EXPECT_EQ(dji::topicMaxRateHz(dji::Topic::kHeightHomepoint), 1);
}

TEST(DjiConfig, OtherRulesNameTheirKey) {
  const auto expectKey = [](DjiConfig c, const char* key) {
    const std::string e = errorOf(c);
    EXPECT_NE(e.find(key), std::string::npos) << "wanted " << key << ", got '" << e << "'";
  };
  DjiConfig c = validConfig();
  c.min_gps_signal_level = 6;
  expectKey(c, "dji.min_gps_signal_level = 6");
  c = validConfig();
  c.gps_hold_s = kNan;
  expectKey(c, "dji.gps_hold_s");
  c = validConfig();
  c.gps_wait_timeout_s = 1;  // shorter than the 5 s hold
  expectKey(c, "dji.gps_wait_timeout_s");
  c = validConfig();
  c.link_timeout_s = 0.05;  // less than 2 packages at 20 Hz
  c.telemetry_rate_hz = 20;
  expectKey(c, "dji.link_timeout_s");
  c = validConfig();
  c.response_timeout_s = std::numeric_limits<double>::infinity();
  expectKey(c, "dji.response_timeout_s");
  c = validConfig();
  c.device.clear();
  expectKey(c, "dji.device");
}

// ---- YAML ------------------------------------------------------------------------------------

TEST(DjiConfigYaml, ReadsEveryKeyAndKeepsTheRest) {
  const DjiConfig base = validConfig();
  const DjiConfig c = djiConfigFromYaml(
      "device: /dev/ttyTHS1\n"
      "baud_rate: 230400\n"
      "app_id: 42\n"
      "app_key: abc\n"
      "response_timeout_s: 2\n"
      "telemetry_rate_hz: 100\n"
      "status_rate_hz: 10\n"
      "slow_rate_hz: 1\n"
      "min_gps_signal_level: 3\n"
      "min_satellites: 8\n"
      "min_gps_fix_type: 0\n"
      "gps_hold_s: 2.5\n"
      "gps_wait_timeout_s: 30\n"
      "allow_takeoff: true\n"
      "takeoff_timeout_s: 30\n"
      "on_stop: hover\n"
      "link_timeout_s: 0.4\n"
      "command_ack_timeout_s: 2\n"
      "gimbal_tolerance_rad: 0.1\n"
      "gimbal_ack_timeout_s: 3\n"
      "position_gain_per_s: 0.8\n"
      "max_horizontal_speed_mps: 6\n"
      "max_vertical_speed_mps: 2\n",
      base);
  EXPECT_EQ(c.device, "/dev/ttyTHS1");
  EXPECT_EQ(c.baud_rate, 230400);
  EXPECT_EQ(c.app_id, 42);
  EXPECT_EQ(c.app_key, "abc");
  EXPECT_EQ(c.response_timeout_s, 2);
  EXPECT_EQ(c.telemetry_rate_hz, 100);
  EXPECT_EQ(c.status_rate_hz, 10);
  EXPECT_EQ(c.slow_rate_hz, 1);
  EXPECT_EQ(c.min_gps_signal_level, 3);
  EXPECT_EQ(c.min_satellites, 8);
  EXPECT_EQ(c.min_gps_fix_type, 0);
  EXPECT_EQ(c.gps_hold_s, 2.5);
  EXPECT_EQ(c.gps_wait_timeout_s, 30);
  EXPECT_TRUE(c.allow_takeoff);
  EXPECT_EQ(c.takeoff_timeout_s, 30);
  EXPECT_EQ(c.on_stop, DjiStopAction::kHover);
  EXPECT_EQ(c.link_timeout_s, 0.4);
  EXPECT_EQ(c.command_ack_timeout_s, 2);
  EXPECT_EQ(c.gimbal_tolerance_rad, 0.1);
  EXPECT_EQ(c.gimbal_ack_timeout_s, 3);
  EXPECT_EQ(c.position_gain_per_s, 0.8);
  EXPECT_EQ(c.max_horizontal_speed_mps, 6);
  EXPECT_EQ(c.max_vertical_speed_mps, 2);

  const DjiConfig partial = djiConfigFromYaml("dji:\n  min_satellites: 12\n", base);
  EXPECT_EQ(partial.min_satellites, 12);
  EXPECT_EQ(partial.app_key, base.app_key);
  EXPECT_EQ(djiConfigFromYaml("", base).device, base.device);
  EXPECT_EQ(djiConfigFromYaml("~", base).baud_rate, base.baud_rate);
  // Credentials may be left out of the file (makeDjiVehicle refuses them later).
  EXPECT_NO_THROW(djiConfigFromYaml("device: /dev/ttyACM0\n", DjiConfig{}));
}

std::string yamlError(const std::string& text) {
  try {
    djiConfigFromYaml(text, validConfig());
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(DjiConfigYaml, RejectsUnknownKeysWrongTypesAndNonFinite) {
  EXPECT_NE(yamlError("baudrate: 921600\n").find("dji.baudrate: unknown key"), std::string::npos)
      << yamlError("baudrate: 921600\n");
  EXPECT_NE(yamlError("baudrate: 1\n").find("known: "), std::string::npos);
  EXPECT_NE(yamlError("baud_rate: fast\n").find("dji.baud_rate = fast: must be an integer"),
            std::string::npos);
  EXPECT_NE(yamlError("baud_rate: 921600.5\n").find("dji.baud_rate = 921600.5: must be an integer"),
            std::string::npos);
  EXPECT_NE(yamlError("gps_hold_s: .nan\n").find("dji.gps_hold_s = .nan: must be a finite number"),
            std::string::npos)
      << yamlError("gps_hold_s: .nan\n");
  EXPECT_NE(yamlError("link_timeout_s: .inf\n").find("dji.link_timeout_s"), std::string::npos);
  EXPECT_NE(yamlError("gps_hold_s: [1, 2]\n").find("dji.gps_hold_s = [1, 2]: must be a finite number"),
            std::string::npos);
  EXPECT_NE(yamlError("allow_takeoff: maybe\n").find("dji.allow_takeoff = maybe: must be true or false"),
            std::string::npos);
  EXPECT_NE(yamlError("on_stop: crash\n").find("dji.on_stop = crash: must be one of land, hover"),
            std::string::npos);
  EXPECT_NE(yamlError("device: {a: 1}\n").find("dji.device = {a: 1}: must be a non-empty string"), std::string::npos);
  EXPECT_NE(yamlError("status_rate_hz: 200\n").find("dji.status_rate_hz = 200 exceeds 50 Hz"),
            std::string::npos);
  EXPECT_NE(yamlError("app_id: 99999999999\n").find("dji.app_id = 99999999999: must be an integer in [0, 2147483647]"),
            std::string::npos);
  EXPECT_NE(yamlError("[1, 2]\n").find("dji: expected a map"), std::string::npos);
  EXPECT_NE(yamlError("a: [1,\n").find("dji: malformed YAML"), std::string::npos);
}

// ---- GPS gate --------------------------------------------------------------------------------

dji::GpsSample goodGps(double t) {
  dji::GpsSample s;
  s.time_s = t;
  s.signal_level = 5;
  s.satellites = 16;
  s.fix_type = 3;
  s.latitude_rad = 0.7;
  s.longitude_rad = 0.2;
  return s;
}

TEST(DjiGpsGate, NeedsThresholdsHeldForTheHoldTime) {
  DjiConfig c = validConfig();
  c.gps_hold_s = 5;
  dji::GpsGate gate(c);
  EXPECT_FALSE(gate.ready());
  EXPECT_EQ(gate.reason(), "no GPS sample yet");
  for (double t = 0; t < 4.95; t += 0.1) {
    gate.update(goodGps(t));
    EXPECT_FALSE(gate.ready()) << t;
  }
  EXPECT_NE(gate.reason().find("of dji.gps_hold_s"), std::string::npos) << gate.reason();
  gate.update(goodGps(5.0));
  EXPECT_TRUE(gate.ready());
  EXPECT_TRUE(gate.reason().empty());
  EXPECT_EQ(gate.lastSample().latitude_rad, 0.7);
}

TEST(DjiGpsGate, AnyDropRestartsTheHoldAndNamesTheThreshold) {
  DjiConfig c = validConfig();
  c.gps_hold_s = 2;
  dji::GpsGate gate(c);
  gate.update(goodGps(0));
  gate.update(goodGps(1.9));
  dji::GpsSample few = goodGps(2.0);
  few.satellites = 1;  // what the old adapter accepted as a fix
  gate.update(few);
  EXPECT_FALSE(gate.ready());
  EXPECT_EQ(gate.reason(), "1 satellites < dji.min_satellites 10");
  gate.update(goodGps(2.1));
  gate.update(goodGps(4.0));
  EXPECT_FALSE(gate.ready());  // held 1.9 s since the drop
  gate.update(goodGps(4.2));
  EXPECT_TRUE(gate.ready());

  dji::GpsSample weak = goodGps(5);
  weak.signal_level = 2;
  gate.update(weak);
  EXPECT_FALSE(gate.ready());
  EXPECT_EQ(gate.reason(), "GPS signal level 2 < dji.min_gps_signal_level 4");
  dji::GpsSample nofix = goodGps(6);
  nofix.fix_type = 2;
  gate.update(nofix);
  EXPECT_NE(gate.reason().find("GPS fix type 2 < dji.min_gps_fix_type 3"), std::string::npos);
}

TEST(DjiGpsGate, RejectsUninitialisedBuffers) {
  DjiConfig c = validConfig();
  c.gps_hold_s = 0;
  dji::GpsGate gate(c);
  // The SDK returns 0xFF bytes for a topic whose buffer was never filled: NaN doubles, 65535
  // satellites, level 255.
  dji::GpsSample garbage = goodGps(0);
  garbage.latitude_rad = kNan;
  gate.update(garbage);
  EXPECT_FALSE(gate.ready());
  garbage = goodGps(0.1);
  garbage.satellites = 65535;
  gate.update(garbage);
  EXPECT_FALSE(gate.ready());
  garbage = goodGps(0.2);
  garbage.signal_level = 255;
  gate.update(garbage);
  EXPECT_FALSE(gate.ready());
  garbage = goodGps(0.3);
  garbage.latitude_rad = 0;
  garbage.longitude_rad = 0;  // a zeroed buffer
  gate.update(garbage);
  EXPECT_FALSE(gate.ready());
  garbage = goodGps(0.4);
  garbage.fix_type = kNan;
  gate.update(garbage);
  EXPECT_FALSE(gate.ready());
  gate.update(goodGps(0.5));
  EXPECT_TRUE(gate.ready());  // hold 0: the first good sample passes
}

TEST(DjiGpsGate, FixTypeCheckCanBeDisabledForTheSimulator) {
  DjiConfig c = validConfig();
  c.gps_hold_s = 0;
  c.min_gps_fix_type = 0;
  dji::GpsGate gate(c);
  dji::GpsSample s = goodGps(0);
  s.fix_type = 0;  // TOPIC_GPS_DETAILS is zero in DJI's simulator
  gate.update(s);
  EXPECT_TRUE(gate.ready()) << gate.reason();
}

TEST(DjiGpsGate, TimeGoingBackwardsRestartsTheHold) {
  DjiConfig c = validConfig();
  c.gps_hold_s = 1;
  dji::GpsGate gate(c);
  gate.update(goodGps(10));
  gate.update(goodGps(5));  // clock jumped back
  gate.update(goodGps(5.5));
  EXPECT_FALSE(gate.ready());
  gate.update(goodGps(6.0));
  EXPECT_TRUE(gate.ready());
}

TEST(DjiAltitude, TakeoffAltitudeFromFusedOnGroundAndHomePointInAir) {
  EXPECT_EQ(dji::takeoffAltitudeM(false, false, 0, 123.5), 123.5);
  EXPECT_EQ(dji::takeoffAltitudeM(false, true, 99, 123.5), 123.5);  // on ground: current
  EXPECT_EQ(dji::takeoffAltitudeM(true, true, 99, 123.5), 99);      // airborne: take-off point
  EXPECT_FALSE(dji::takeoffAltitudeM(true, false, 99, 123.5).has_value());
  EXPECT_FALSE(dji::takeoffAltitudeM(true, true, kNan, 123.5).has_value());
  EXPECT_FALSE(dji::takeoffAltitudeM(false, true, 99, kNan).has_value());
  // Height above the take-off point through the geodetic conversion.
  const dji::GeodeticOrigin origin{0.7, 0.2, 99.0};
  EXPECT_NEAR(dji::enuFromGeodetic(0.7, 0.2, 119.0, origin).z(), 20.0, 1e-12);
}

// ---- Authority -------------------------------------------------------------------------------

dji::StatusSample flyingSample(double t) {
  dji::StatusSample s;
  s.time_s = t;
  s.fast_package_age_s = 0.02;
  s.status_package_age_s = 0.02;
  s.flight_status = dji::kFlightStatusInAir;
  s.display_mode = dji::kModeSdkControl;
  s.control_device = dji::kControlDeviceSerial;
  s.sdk_authority = true;
  s.control_mode = dji::kCtrlModeVelocityYawAngle;
  return s;
}

dji::AuthorityMonitor commandingMonitor() {
  dji::AuthorityMonitor m(validConfig());
  m.reset(0);
  m.onSetpointSent(0.0);
  EXPECT_EQ(m.update(flyingSample(0.1)), Loss::kNone);
  return m;
}

TEST(DjiAuthority, EachTakeoverIsReportedAndLatched) {
  struct Case {
    const char* what;
    void (*edit)(dji::StatusSample*);
    Loss expected;
  };
  const Case cases[] = {
      {"RC", [](dji::StatusSample* s) { s->control_device = dji::kControlDeviceRc; },
       Loss::kRcTookOver},
      {"app", [](dji::StatusSample* s) { s->control_device = dji::kControlDeviceApp; },
       Loss::kAppTookOver},
      {"revoked", [](dji::StatusSample* s) { s->sdk_authority = false; }, Loss::kAuthorityRevoked},
      {"go home", [](dji::StatusSample* s) { s->display_mode = dji::kModeGoHome; },
       Loss::kReturnHome},
      {"force landing", [](dji::StatusSample* s) { s->display_mode = dji::kModeForceAutoLanding; },
       Loss::kForcedLanding},
      {"landing", [](dji::StatusSample* s) { s->display_mode = dji::kModeAutoLanding; },
       Loss::kForcedLanding},
      {"attitude", [](dji::StatusSample* s) { s->display_mode = dji::kModeAttitude; },
       Loss::kModeSwitch},
      {"P-GPS", [](dji::StatusSample* s) { s->display_mode = dji::kModePGps; }, Loss::kModeSwitch},
      {"on ground", [](dji::StatusSample* s) { s->flight_status = dji::kFlightStatusOnGround; },
       Loss::kMotorsStopped},
      {"stale fast", [](dji::StatusSample* s) { s->fast_package_age_s = 0.6; }, Loss::kLinkLost},
      {"stale status", [](dji::StatusSample* s) { s->status_package_age_s = kNan; },
       Loss::kLinkLost},
  };
  for (const Case& c : cases) {
    dji::AuthorityMonitor m = commandingMonitor();
    m.onSetpointSent(0.15);
    dji::StatusSample s = flyingSample(0.2);
    c.edit(&s);
    EXPECT_EQ(m.update(s), c.expected) << c.what;
    // Latched: a good sample afterwards does not clear it.
    EXPECT_EQ(m.update(flyingSample(0.3)), c.expected) << c.what;
    EXPECT_FALSE(dji::describe(c.expected).empty());
    m.reset(1.0);  // authority obtained again
    EXPECT_EQ(m.update(flyingSample(1.1)), Loss::kNone) << c.what;
  }
}

TEST(DjiAuthority, PGpsBeforeCommandingIsNotALoss) {
  dji::AuthorityMonitor m(validConfig());
  m.reset(0);
  dji::StatusSample s = flyingSample(0.1);
  s.display_mode = dji::kModePGps;  // authority held, no set-point yet: the FC hovers in P-GPS
  EXPECT_EQ(m.update(s), Loss::kNone);
  m.onSetpointSent(0.2);
  s.time_s = 0.3;
  EXPECT_EQ(m.update(s), Loss::kNone);  // commanded, not yet in SDK mode: within the ack time
  s.time_s = 0.2 + 1.5 + 0.01;          // command_ack_timeout_s default 1.5
  EXPECT_EQ(m.update(s), Loss::kCommandsIgnored);
}

TEST(DjiAuthority, SdkModeAcknowledgesTheCommands) {
  dji::AuthorityMonitor m(validConfig());
  m.reset(0);
  m.onSetpointSent(0.2);
  EXPECT_EQ(m.update(flyingSample(0.5)), Loss::kNone);
  for (double t = 0.6; t < 10; t += 0.1) {
    m.onSetpointSent(t);
    ASSERT_EQ(m.update(flyingSample(t)), Loss::kNone) << t;
  }
  // A pause in commanding lets the FC fall back to P-GPS hover without it counting as a loss.
  dji::StatusSample s = flyingSample(12.0);
  s.display_mode = dji::kModePGps;
  EXPECT_EQ(m.update(s), Loss::kNone);
}

TEST(DjiAuthority, ControlModeOtherThanOursIsFlaggedNotLost) {
  dji::AuthorityMonitor m = commandingMonitor();
  EXPECT_FALSE(m.controlModeMismatch());
  dji::StatusSample s = flyingSample(0.2);
  s.control_mode = 5;  // CTRL_MODE_HORIZ_POS_VERT_VEL_YAW_ANG: not what we send
  EXPECT_EQ(m.update(s), Loss::kNone);
  EXPECT_TRUE(m.controlModeMismatch());
  m.reset(1);
  EXPECT_FALSE(m.controlModeMismatch());
}

TEST(DjiAuthority, OurLandingIsNotALossAndEndsLanded) {
  dji::AuthorityMonitor m = commandingMonitor();
  m.onLandingCommanded(1.0);
  dji::StatusSample s = flyingSample(1.1);
  s.display_mode = dji::kModeAutoLanding;
  EXPECT_EQ(m.update(s), Loss::kNone);
  EXPECT_FALSE(m.landed());
  s.time_s = 5;
  s.flight_status = dji::kFlightStatusOnGround;
  EXPECT_EQ(m.update(s), Loss::kNone);
  EXPECT_TRUE(m.landed());
  s.fast_package_age_s = 2;  // but a dead link is still reported
  EXPECT_EQ(m.update(s), Loss::kLinkLost);
}

TEST(DjiAuthority, OurTakeoffModesAreExpected) {
  dji::AuthorityMonitor m(validConfig());
  m.reset(0);
  m.onTakeoffCommanded(0);
  dji::StatusSample s = flyingSample(0.5);
  s.flight_status = dji::kFlightStatusOnGround;
  s.display_mode = dji::kModeAutoTakeoff;
  EXPECT_EQ(m.update(s), Loss::kNone);
  s.display_mode = dji::kModeEngineStart;
  EXPECT_EQ(m.update(s), Loss::kNone);
  s.display_mode = dji::kModePGps;  // on the ground, not taking off any more
  EXPECT_EQ(m.update(s), Loss::kMotorsStopped);
}

TEST(DjiAck, StaleOrForeignAcksAreNotSuccess) {
  EXPECT_TRUE(dji::ackIsSuccessFor(0x01, 0x00, false, 0x01, 0x00));
  EXPECT_FALSE(dji::ackIsSuccessFor(0x00, 0x02, false, 0x01, 0x00));  // activation ACK left over
  EXPECT_FALSE(dji::ackIsSuccessFor(0x01, 0x00, true, 0x01, 0x00));
  EXPECT_NE(dji::describeObtainAuthorityAck(0x0006).find("F mode"), std::string::npos);
  EXPECT_NE(dji::describeObtainAuthorityAck(0xFFFF).find("no answer"), std::string::npos);
  EXPECT_EQ(dji::describeObtainAuthorityAck(0x42), "ACK code 0x42");
  EXPECT_EQ(dji::wholeSeconds(0.2), 1);
  EXPECT_EQ(dji::wholeSeconds(1.0), 1);
  EXPECT_EQ(dji::wholeSeconds(1.2), 2);
  EXPECT_EQ(dji::wholeSeconds(kNan), 1);
}

TEST(DjiStatus, NamesAreDistinct) {
  EXPECT_EQ(djiStatusName(DjiStatusCode::kAuthorityLost), "authority_lost");
  EXPECT_EQ(djiStatusName(DjiStatusCode::kFlying), "flying");
  EXPECT_NE(djiStatusName(DjiStatusCode::kLinkLost), djiStatusName(DjiStatusCode::kFailed));
}

// ---- Gimbal ----------------------------------------------------------------------------------

GimbalAngles deg(double pitch, double yaw, double roll = 0) {
  GimbalAngles g;
  g.pitch_rad = pitch * M_PI / 180;
  g.yaw_rad = yaw * M_PI / 180;
  g.roll_rad = roll * M_PI / 180;
  return g;
}

TEST(DjiGimbal, FollowingGimbalStaysAcknowledged) {
  dji::GimbalMonitor m(validConfig());
  EXPECT_TRUE(m.following());
  for (double t = 0; t < 10; t += 0.1) {
    m.onCommand(t, deg(20, 10));
    m.onMeasurement(t + 0.05, deg(20.5, 10.5));  // 0.5 deg off, tolerance ~3.4 deg
    ASSERT_TRUE(m.following()) << t;
  }
}

TEST(DjiGimbal, StuckGimbalIsReportedAfterTheTimeout) {
  DjiConfig c = validConfig();
  c.gimbal_ack_timeout_s = 2;
  dji::GimbalMonitor m(c);
  m.onCommand(0, deg(30, 0));
  for (double t = 0.1; t <= 1.9; t += 0.1) {
    m.onMeasurement(t, deg(0, 0));  // stays level
    EXPECT_TRUE(m.following()) << t;
  }
  m.onMeasurement(2.2, deg(0, 0));
  EXPECT_FALSE(m.following());
  m.onMeasurement(2.3, deg(30, 0));  // reaches it: acknowledged again
  EXPECT_TRUE(m.following());
  // Never reporting (NaN) counts as not following too.
  m.onCommand(3, deg(10, 0));
  m.onMeasurement(3.1, deg(kNan, 0));
  m.onMeasurement(5.2, deg(kNan, 0));
  EXPECT_FALSE(m.following());
}

TEST(DjiGimbal, CommandsBeyondDjiRangeCompareClamped) {
  dji::GimbalMonitor m(validConfig());
  m.onCommand(0, deg(120, 0));       // DJI clamps pitch to 90 deg down
  m.onMeasurement(0.5, deg(90, 0));  // ... and the gimbal sits at its limit
  m.onMeasurement(5, deg(90, 0));
  EXPECT_TRUE(m.following());
  m.onCommand(6, deg(0, 179));
  m.onMeasurement(6.5, deg(0, -179));  // 2 deg apart across the wrap
  m.onMeasurement(10, deg(0, -179));
  EXPECT_TRUE(m.following());
}

TEST(DjiGimbal, TelemetryToBodyRelativeAngles) {
  // Gimbal heading 30 deg (NED, clockwise from north), body facing north (ENU yaw pi/2):
  // the gimbal looks 30 deg to the right, i.e. body-relative yaw -30 deg.
  const GimbalAngles g = dji::gimbalFromDjiTelemetry(-20, 1, 30, M_PI / 2);
  EXPECT_NEAR(g.pitch_rad, 20 * M_PI / 180, 1e-12);  // DJI pitch -20 = 20 deg down
  EXPECT_NEAR(g.roll_rad, 1 * M_PI / 180, 1e-12);
  EXPECT_NEAR(g.yaw_rad, -30 * M_PI / 180, 1e-12);
  // Round trip with the command conversion (same DJI conventions).
  const DjiGimbalAngles a = dji::gimbalToDji(g);
  EXPECT_EQ(a.pitch, -200);
  EXPECT_EQ(a.yaw, 300);
  EXPECT_EQ(a.roll, 10);
}

// ---- Frames and units ------------------------------------------------------------------------

TEST(DjiConversions, YawEnuToDjiHeading) {
  EXPECT_NEAR(dji::yawEnuToDjiDeg(0.0), 90.0, 1e-12);            // east
  EXPECT_NEAR(dji::yawEnuToDjiDeg(M_PI / 2), 0.0, 1e-12);        // north
  EXPECT_NEAR(dji::yawEnuToDjiDeg(M_PI), -90.0, 1e-12);          // west
  EXPECT_NEAR(dji::yawEnuToDjiDeg(-M_PI / 2), 180.0, 1e-12);     // south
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

TEST(DjiConversions, FullAttitudeInEnuFlu) {
  // Level, nose north: body x (forward) is world +y (north), body y (left) is world -x (west).
  const Eigen::Quaterniond north = dji::attitudeWBFromDjiQuaternion(1, 0, 0, 0);
  EXPECT_NEAR((north * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0, 1e-12);
  EXPECT_NEAR((north * Eigen::Vector3d::UnitY() + Eigen::Vector3d::UnitX()).norm(), 0, 1e-12);
  EXPECT_NEAR((north * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
  // Nose 10 deg up (NED pitch +10 deg about body y, FRD): forward gains +z in ENU.
  const double p = 10 * M_PI / 180;
  const Eigen::Quaterniond up =
      dji::attitudeWBFromDjiQuaternion(std::cos(p / 2), 0, std::sin(p / 2), 0);
  const Eigen::Vector3d fwd = up * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(fwd.z(), std::sin(p), 1e-12);
  EXPECT_NEAR(fwd.y(), std::cos(p), 1e-12);
  // The yaw of the full attitude agrees with the yaw-only conversion.
  const double h = 0.7;
  const Eigen::Quaterniond q =
      dji::attitudeWBFromDjiQuaternion(std::cos(h / 2), 0, 0, std::sin(h / 2));
  const Eigen::Vector3d x = q * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(std::atan2(x.y(), x.x()),
              dji::yawEnuFromDjiQuaternion(std::cos(h / 2), 0, 0, std::sin(h / 2)), 1e-12);
  EXPECT_TRUE(
      dji::attitudeWBFromDjiQuaternion(kNan, 0, 0, 0).isApprox(Eigen::Quaterniond::Identity()));
  EXPECT_TRUE(
      dji::attitudeWBFromDjiQuaternion(0, 0, 0, 0).isApprox(Eigen::Quaterniond::Identity()));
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
  EXPECT_EQ(dji::velocityCommandEnu(sp, Eigen::Vector3d(kNan, 0, 0), c), Eigen::Vector3d::Zero());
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
  g.yaw_rad = kNan;
  const DjiGimbalAngles b = dji::gimbalToDji(g);
  EXPECT_EQ(b.pitch, -900);
  EXPECT_EQ(b.roll, -350);
  EXPECT_EQ(b.yaw, 0);
}

}  // namespace
}  // namespace cinepilot::control
