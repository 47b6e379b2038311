#include <atomic>
#include <cmath>
#include <thread>

#include <gtest/gtest.h>

#include "cinepilot/sim/sim_vehicle.hpp"

using namespace cinepilot;
using namespace cinepilot::sim;

namespace {
control::Setpoint at(const Eigen::Vector3d& p, const Eigen::Vector3d& v = Eigen::Vector3d::Zero(), double yaw = 0) {
  control::Setpoint s;
  s.position_W = p;
  s.velocity_W = v;
  s.yaw_rad = yaw;
  return s;
}
}  // namespace

TEST(SimVehicle, ConvergesWithinLimits) {
  SimVehicle::Config cfg;
  cfg.max_speed_mps = 8;
  cfg.max_accel_mps2 = 4;
  SimVehicle v(cfg, Eigen::Vector3d(0, 0, 2));
  ASSERT_TRUE(v.setSetpoint(at({40, -20, 10}, Eigen::Vector3d::Zero(), 2.0)));
  const double dt = 0.01;
  Eigen::Vector3d prev_v = v.state().velocity_W;
  double max_speed = 0, max_acc = 0;
  for (int i = 0; i < 2500; ++i) {
    v.step(dt);
    const VehicleState s = v.state();
    max_speed = std::max(max_speed, s.velocity_W.norm());
    max_acc = std::max(max_acc, (s.velocity_W - prev_v).norm() / dt);
    prev_v = s.velocity_W;
  }
  const VehicleState s = v.state();
  EXPECT_LT((s.position_W - Eigen::Vector3d(40, -20, 10)).norm(), 0.02);
  EXPECT_LT(s.velocity_W.norm(), 0.02);
  EXPECT_LE(max_speed, 8 + 1e-9);
  EXPECT_GT(max_speed, 7.5);  // it does use the available speed on a 46 m move
  EXPECT_LE(max_acc, 4 + 1e-6);
  EXPECT_NEAR(s.yaw_rad, 2.0, 1e-6);
  EXPECT_NEAR(s.timestamp, 25.0, 1e-9);
}

TEST(SimVehicle, NoOvershootOnLongMoves) {
  SimVehicle v(SimVehicle::Config{}, Eigen::Vector3d(0, 0, 5));
  v.setSetpoint(at({100, 0, 5}));
  double max_x = 0;
  for (int i = 0; i < 3000; ++i) {
    v.step(0.01);
    max_x = std::max(max_x, v.state().position_W.x());
  }
  EXPECT_LT(max_x, 100.3);
  EXPECT_NEAR(v.state().position_W.x(), 100, 0.01);
}

TEST(SimVehicle, TracksAMovingSetpointWithFeedForward) {
  SimVehicle v(SimVehicle::Config{}, Eigen::Vector3d(0, 0, 5));
  const Eigen::Vector3d vel(3, 1, 0);
  double err = 0;
  for (int i = 0; i < 2000; ++i) {
    const double t = i * 0.01;
    v.setSetpoint(at(Eigen::Vector3d(0, 0, 5) + vel * t, vel));
    v.step(0.01);
    if (t > 10) err = std::max(err, (v.state().position_W - (Eigen::Vector3d(0, 0, 5) + vel * (t + 0.01))).norm());
  }
  EXPECT_LT(err, 0.05);
}

TEST(SimVehicle, HoldAndInvalidSetpoints) {
  SimVehicle v(SimVehicle::Config{}, Eigen::Vector3d(0, 0, 5));
  v.setSetpoint(at({20, 0, 5}));
  for (int i = 0; i < 100; ++i) v.step(0.01);
  const Eigen::Vector3d p1 = v.state().position_W;
  control::Setpoint hold;
  hold.hold = true;
  EXPECT_TRUE(v.setSetpoint(hold));
  for (int i = 0; i < 1000; ++i) v.step(0.01);
  // It brakes from its current speed and settles near where the hold was sent.
  EXPECT_LT((v.state().position_W - p1).norm(), 1.0);
  EXPECT_LT(v.state().velocity_W.norm(), 0.01);
  EXPECT_FALSE(v.setSetpoint(at({std::nan(""), 0, 0})));
  EXPECT_FALSE(v.setGimbalCommand({0, std::nan(""), 0}));
  v.step(-1);
  v.step(std::nan(""));
  EXPECT_NEAR(v.state().timestamp, 11.0, 1e-9);
}

TEST(SimVehicle, FloorAtGround) {
  SimVehicle v(SimVehicle::Config{}, Eigen::Vector3d(0, 0, 1));
  v.setSetpoint(at({0, 0, -10}));
  for (int i = 0; i < 500; ++i) v.step(0.01);
  EXPECT_GE(v.state().position_W.z(), 0.0);
}

TEST(SimVehicle, GimbalIsRateLimitedAndClamped) {
  SimVehicle::Config cfg;
  cfg.gimbal_max_rate_radps = 2.0;
  SimVehicle v(cfg);
  ASSERT_TRUE(v.setGimbalCommand({3.0, 1.0, 0.0}));
  v.step(0.1);
  EXPECT_NEAR(v.state().gimbal.pitch_rad, 0.2, 1e-9);
  EXPECT_NEAR(v.state().gimbal.yaw_rad, 0.2, 1e-9);
  v.step(2.0);
  EXPECT_NEAR(v.state().gimbal.pitch_rad, 1.0, 1e-9);
  EXPECT_NEAR(v.state().gimbal.yaw_rad, 3.0, 1e-9);
  // Yaw takes the short way round: from 3.0 to -3.0 is 0.283 rad through +-pi.
  v.setGimbalCommand({-3.0, 5.0, 2.0});
  v.step(0.2);
  EXPECT_NEAR(v.state().gimbal.yaw_rad, -3.0, 1e-9);
  v.step(2.0);
  EXPECT_NEAR(v.state().gimbal.pitch_rad, cfg.gimbal_pitch_max_rad, 1e-9);
  EXPECT_NEAR(v.state().gimbal.roll_rad, cfg.gimbal_roll_limit_rad, 1e-9);
}

TEST(SimFlightInterface, RefusesBeforeStartAndIsThreadSafe) {
  SimFlightInterface fi(SimVehicle(SimVehicle::Config{}, Eigen::Vector3d(0, 0, 3)));
  EXPECT_EQ(fi.name(), "sim");
  EXPECT_FALSE(fi.sendSetpoint(at({1, 0, 3})));
  std::string err;
  ASSERT_TRUE(fi.start(&err));
  ASSERT_TRUE(fi.sendSetpoint(at({5, 5, 3})));
  std::atomic<bool> done{false};
  std::thread sim([&] {
    for (int i = 0; i < 2000; ++i) fi.step(0.005);
    done = true;
  });
  int sent = 1;
  while (!done) {
    const VehicleState s = fi.state();
    EXPECT_TRUE(s.position_W.allFinite());
    if (fi.sendSetpoint(at({5, 5, 3}))) ++sent;
    fi.sendGimbal({0.5, 0.3, 0});
  }
  sim.join();
  EXPECT_GT(sent, 0);
  EXPECT_NEAR(fi.state().timestamp, 10.0, 1e-9);
  EXPECT_LT((fi.state().position_W - Eigen::Vector3d(5, 5, 3)).norm(), 0.1);
}

TEST(SensorPoses, FollowTheVehicleAndGimbal) {
  VehicleState s;
  s.position_W = Eigen::Vector3d(1, 2, 5);
  s.yaw_rad = M_PI / 2;
  s.gimbal.pitch_rad = 0.3;  // tilted down
  const Eigen::Isometry3d T_W_C = cameraPoseOf(s);
  const Eigen::Vector3d axis = T_W_C.linear().col(2);  // optical axis in W
  EXPECT_NEAR(axis.x(), 0.0, 1e-12);
  EXPECT_NEAR(axis.y(), std::cos(0.3), 1e-12);
  EXPECT_NEAR(axis.z(), -std::sin(0.3), 1e-12);
  EXPECT_LT((T_W_C.translation() - s.position_W).norm(), 1e-12);
  Eigen::Isometry3d T_B_L = Eigen::Isometry3d::Identity();
  T_B_L.translation() = Eigen::Vector3d(0.1, 0, -0.2);
  const Eigen::Isometry3d T_W_L = lidarPose(s, T_B_L);
  EXPECT_LT((T_W_L.translation() - Eigen::Vector3d(1, 2.1, 4.8)).norm(), 1e-12);
}
