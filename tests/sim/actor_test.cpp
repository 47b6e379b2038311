#include <cmath>

#include <gtest/gtest.h>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/sim/actor_simulator.hpp"

using namespace cinepilot;
using namespace cinepilot::sim;

namespace {

ActorSpec spec(ActorKind kind, double speed, std::vector<Eigen::Vector2d> path, bool loop) {
  ActorSpec s;
  s.kind = kind;
  s.speed_mps = speed;
  s.path = std::move(path);
  s.loop = loop;
  return s;
}

double crossTrack(const std::vector<Eigen::Vector2d>& pts, bool loop, const Eigen::Vector2d& p) {
  std::vector<Eigen::Vector2d> q = pts;
  if (loop) q.push_back(pts.front());
  double best = 1e9;
  for (std::size_t i = 0; i + 1 < q.size(); ++i) {
    const Eigen::Vector2d ab = q[i + 1] - q[i];
    const double t = std::clamp((p - q[i]).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (p - q[i] - t * ab).norm());
  }
  return best;
}

}  // namespace

TEST(Actor, PersonWalksThePathAtSpeed) {
  ActorSimulator a(spec(ActorKind::kPerson, 2.0, {{0, 0}, {10, 0}, {10, 10}}, false));
  EXPECT_NEAR(a.state().position_W.z(), 1.0, 1e-12);
  EXPECT_NEAR(a.state().yaw_rad, 0.0, 1e-12);
  for (int i = 0; i < 30; ++i) a.step(0.1);  // 3 s -> 6 m
  EXPECT_NEAR(a.state().position_W.x(), 6.0, 1e-9);
  EXPECT_NEAR(a.state().position_W.y(), 0.0, 1e-9);
  EXPECT_NEAR(a.state().speed_mps, 2.0, 1e-9);
  EXPECT_NEAR(a.state().velocity_W.x(), 2.0, 1e-9);
  EXPECT_NEAR(a.state().time_s, 3.0, 1e-9);
  for (int i = 0; i < 40; ++i) a.step(0.1);  // 7 s: 4 m past the corner
  EXPECT_NEAR(a.state().position_W.x(), 10.0, 1e-9);
  EXPECT_NEAR(a.state().position_W.y(), 4.0, 1e-9);
  EXPECT_NEAR(a.state().yaw_rad, M_PI / 2, 0.01);  // heading has turned smoothly to the new leg
  for (int i = 0; i < 100; ++i) a.step(0.1);
  EXPECT_TRUE(a.state().finished);
  EXPECT_NEAR((a.state().position_W.head<2>() - Eigen::Vector2d(10, 10)).norm(), 0.0, 1e-9);
  EXPECT_NEAR(a.state().speed_mps, 0.0, 1e-9);
}

TEST(Actor, PersonHeadingTurnsSmoothly) {
  ActorSimulator a(spec(ActorKind::kPerson, 2.0, {{0, 0}, {4, 0}, {4, 10}}, false));
  double max_step = 0;
  double prev = a.state().yaw_rad;
  for (int i = 0; i < 80; ++i) {
    a.step(0.05);
    max_step = std::max(max_step, std::abs(wrapAngle(a.state().yaw_rad - prev)));
    prev = a.state().yaw_rad;
  }
  EXPECT_LT(max_step, 0.3);  // a 90 deg corner is spread over several frames
  EXPECT_NEAR(a.state().yaw_rad, M_PI / 2, 0.01);
}

TEST(Actor, LoopReturnsToStart) {
  ActorSimulator a(spec(ActorKind::kPerson, 2.5, {{0, 0}, {20, 0}, {20, 10}, {0, 10}}, true));
  EXPECT_DOUBLE_EQ(a.pathLengthM(), 60.0);
  for (int i = 0; i < 240; ++i) a.step(0.1);  // 24 s = one lap
  EXPECT_LT(a.state().position_W.head<2>().norm(), 1e-6);
  EXPECT_FALSE(a.state().finished);
  for (int i = 0; i < 40; ++i) a.step(0.1);
  EXPECT_NEAR(a.state().position_W.x(), 10.0, 1e-6);
}

TEST(Actor, VehiclesRespectTurnRateAndFollowThePath) {
  const std::vector<Eigen::Vector2d> loop{{0, 0}, {60, 0}, {70, 15}, {60, 40}, {0, 40}, {-10, 20}};
  for (ActorKind kind : {ActorKind::kBicycle, ActorKind::kCar}) {
    ActorSimulator::Config cfg;
    ActorSimulator a(spec(kind, 7.0, loop, true), cfg);
    const double limit = kind == ActorKind::kCar ? cfg.car_max_yaw_rate_radps : cfg.bicycle_max_yaw_rate_radps;
    double max_rate = 0, max_xt = 0, prev_yaw = a.state().yaw_rad, max_speed = 0;
    const double dt = 0.05;
    double travelled = 0;
    Eigen::Vector2d prev = a.state().position_W.head<2>();
    for (int i = 0; i < 2000; ++i) {  // 100 s
      a.step(dt);
      max_rate = std::max(max_rate, std::abs(wrapAngle(a.state().yaw_rad - prev_yaw)) / dt);
      prev_yaw = a.state().yaw_rad;
      max_xt = std::max(max_xt, crossTrack(loop, true, a.state().position_W.head<2>()));
      max_speed = std::max(max_speed, a.state().speed_mps);
      travelled += (a.state().position_W.head<2>() - prev).norm();
      prev = a.state().position_W.head<2>();
      // Heading along the motion.
      if (a.state().speed_mps > 0.5) {
        ASSERT_NEAR(std::atan2(a.state().velocity_W.y(), a.state().velocity_W.x()), a.state().yaw_rad, 1e-9);
      }
    }
    EXPECT_LE(max_rate, limit + 1e-9) << actorKindName(kind);
    EXPECT_LT(max_xt, 2.5) << actorKindName(kind);
    EXPECT_LE(max_speed, 7.0 + 1e-9);
    EXPECT_GT(travelled / 100.0, 0.8 * 7.0) << actorKindName(kind);  // slows only in corners
  }
}

TEST(Actor, VehicleStopsAtTheEnd) {
  ActorSimulator a(spec(ActorKind::kCar, 8.0, {{0, 0}, {50, 0}}, false));
  for (int i = 0; i < 300; ++i) a.step(0.05);
  EXPECT_TRUE(a.state().finished);
  EXPECT_LT((a.state().position_W.head<2>() - Eigen::Vector2d(50, 0)).norm(), 0.5);
  EXPECT_NEAR(a.state().position_W.z(), 0.75, 1e-12);
}

TEST(Actor, BadStepsAreIgnored) {
  ActorSimulator a(spec(ActorKind::kPerson, 2.0, {{0, 0}, {10, 0}}, false));
  a.step(-1);
  a.step(std::nan(""));
  EXPECT_DOUBLE_EQ(a.state().time_s, 0);
  EXPECT_DOUBLE_EQ(a.state().position_W.x(), 0);
}
