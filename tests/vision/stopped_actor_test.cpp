// A bike that stops: the CTRV filter's heading must hold, not wander or flip by pi (the
// planner's shot is defined by it; a wandering heading made the drone circle a stopped actor).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/vision/actor_filter.hpp"

namespace cinepilot::vision {
namespace {

struct StopRun {
  double max_yaw_error_rad = 0;  // reported yaw vs the heading before the stop
  double max_forecast_yaw_error_rad = 0;
  double max_forecast_spread_m = 0;  // 5 s forecast end vs its start, while stopped
};

// 6 m/s along yaw 0.7 rad for 5 s, braking at 4 m/s^2 (1.5 s), then standing; 15 Hz, 0.3 m
// noise.
StopRun runStop(double hold_below_mps, unsigned seed) {
  ActorFilterConfig c;
  c.model = MotionModel::kCtrv;
  c.heading_hold_below_mps = hold_below_mps;
  ActorFilter f(c);
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 0.3);
  const double yaw = 0.7, dt = 1.0 / 15;
  const Eigen::Vector2d dir(std::cos(yaw), std::sin(yaw));
  const Eigen::Matrix2d R = 0.09 * Eigen::Matrix2d::Identity();
  StopRun r;
  for (int k = 0; k <= 20 * 15; ++k) {
    const double t = k * dt;
    const double tb = std::clamp(t - 5.0, 0.0, 1.5);  // braking time so far
    const Eigen::Vector2d p = (6.0 * std::min(t, 5.0) + 6.0 * tb - 2.0 * tb * tb) * dir;
    f.updatePosition(t, p + Eigen::Vector2d(n(rng), n(rng)), R);
    if (t < 9.0) continue;  // 2.5 s after the stop: the speed estimate has settled near 0
    const ActorState s = f.state();
    r.max_yaw_error_rad = std::max(r.max_yaw_error_rad, std::abs(wrapAngle(s.yaw_rad - yaw)));
    const ActorForecast fc = f.forecast(50, 0.1);
    for (const auto& pose : fc.poses) {
      r.max_forecast_yaw_error_rad =
          std::max(r.max_forecast_yaw_error_rad, std::abs(wrapAngle(pose(3) - yaw)));
    }
    r.max_forecast_spread_m = std::max(
        r.max_forecast_spread_m, (fc.poses.back().head<2>() - fc.poses.front().head<2>()).norm());
  }
  return r;
}

TEST(StoppedActorTest, CtrvHeadingHoldsWhileTheActorStands) {
  double worst_held = 0, worst_free = 0, worst_spread = 0;
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const StopRun held = runStop(1.0, seed);
    const StopRun free = runStop(0.0, seed);
    worst_held = std::max({worst_held, held.max_yaw_error_rad, held.max_forecast_yaw_error_rad});
    worst_free = std::max({worst_free, free.max_yaw_error_rad, free.max_forecast_yaw_error_rad});
    worst_spread = std::max(worst_spread, held.max_forecast_spread_m);
  }
  std::printf(
      "stopped bike, 5 seeds: worst yaw error held %.3f rad, without hold %.3f rad; "
      "5 s forecast spread %.2f m\n",
      worst_held, worst_free, worst_spread);
  // The heading the bike had when it stopped, within the filter's accuracy while moving.
  EXPECT_LT(worst_held, 0.2);
  // Without the hold the heading of a standing bike is noise (this is what made the drone loop).
  EXPECT_GT(worst_free, 0.5);
  // The forecast of a standing actor stays put.
  EXPECT_LT(worst_spread, 3.0);
}

}  // namespace
}  // namespace cinepilot::vision
