// ActorFilter on simulated walks and drives with seeded noise.
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/vision/actor_filter.hpp"
#include "cinepilot/vision/heading_estimator.hpp"

namespace cinepilot::vision {
namespace {

constexpr double kDt = 0.1;     // 10 Hz camera
constexpr double kNoise = 0.5;  // [m] per axis

/// Runs the filter over truth positions with Gaussian noise; returns the filtered positions
/// (one per measurement) and feeds the velocity heading like the localizer does. `*distance_m`
/// gets the estimated distance travelled, the integral of the filtered speed.
std::vector<Eigen::Vector2d> runFilter(ActorFilter& f, const std::vector<Eigen::Vector2d>& truth,
                                       std::mt19937& rng, double* distance_m,
                                       double noise = kNoise) {
  std::normal_distribution<double> n(0, noise);
  VelocityHeadingEstimator vh;
  std::vector<Eigen::Vector2d> out;
  *distance_m = 0;
  const Eigen::Matrix2d R = noise * noise * Eigen::Matrix2d::Identity();
  for (size_t k = 0; k < truth.size(); ++k) {
    const double t = k * kDt;
    f.updatePosition(t, truth[k] + Eigen::Vector2d(n(rng), n(rng)), R);
    const ActorState s = f.state();
    if (k > 0) *distance_m += s.velocity_W.norm() * kDt;
    HeadingInput in;
    in.velocity_W_mps = s.velocity_W;
    in.velocity_cov = s.velocity_cov;
    if (f.config().model == MotionModel::kConstantVelocity) {
      if (auto m = vh.estimate(in)) f.updateHeading(t, m->yaw_W_rad, m->sigma_rad);
    }
    out.push_back(s.position_W);
  }
  return out;
}

double pathLength(const std::vector<Eigen::Vector2d>& p) {
  double len = 0;
  for (size_t i = 1; i < p.size(); ++i) len += (p[i] - p[i - 1]).norm();
  return len;
}

/// Algebraic (Kasa) least-squares circle fit; returns the diameter.
double fittedDiameter(const std::vector<Eigen::Vector2d>& p) {
  Eigen::MatrixXd A(p.size(), 3);
  Eigen::VectorXd b(p.size());
  for (size_t i = 0; i < p.size(); ++i) {
    A.row(i) << 2 * p[i].x(), 2 * p[i].y(), 1;
    b(i) = p[i].squaredNorm();
  }
  const Eigen::Vector3d s = A.colPivHouseholderQr().solve(b);
  return 2 * std::sqrt(s(2) + s(0) * s(0) + s(1) * s(1));
}

TEST(ActorFilterTest, StraightFortyMetreWalkPathLengthWithinTwoPercent) {
  // 40 m at 1.4 m/s along 30 deg, measured with 0.5 m noise at 10 Hz (reference: 4 %).
  // Path length = integral of the filtered speed. (Summing the 10 Hz filtered position
  // differences instead adds the estimate's jitter: about +28 % here; the end-to-end
  // displacement is checked as well.)
  const double speed = 1.4, len = 40, dir = 30 * M_PI / 180;
  std::vector<Eigen::Vector2d> truth;
  for (double s = 0; s <= len + 1e-9; s += speed * kDt) {
    truth.emplace_back(5 + s * std::cos(dir), -3 + s * std::sin(dir));
  }
  double mean_ratio = 0;
  for (unsigned seed = 1; seed <= 8; ++seed) {
    std::mt19937 rng(seed);
    ActorFilter f;
    double L = 0;
    const auto est = runFilter(f, truth, rng, &L);
    const double ratio = L / pathLength(truth);
    mean_ratio += ratio / 8;
    std::printf("[ filter ] straight walk seed %u: %.2f m estimated for %.2f m (%+.1f %%)\n", seed,
                L, pathLength(truth), 100 * (ratio - 1));
    // Each run within 2.5 %, the mean of the 8 runs within 1 % (see docs/vision.md).
    EXPECT_NEAR(ratio, 1.0, 0.025) << "seed " << seed << " length " << L;
    EXPECT_NEAR((est.back() - est.front()).norm() / len, 1.0, 0.03);
    // Velocity heading: consistent with its reported sigma, and that sigma is small.
    EXPECT_LT(std::abs(wrapAngle(f.state().yaw_rad - dir)), 3 * f.state().yaw_sigma_rad);
    EXPECT_LT(f.state().yaw_sigma_rad, 0.25);
  }
  EXPECT_NEAR(mean_ratio, 1.0, 0.01);
}

TEST(ActorFilterTest, EighteenMetreCircleDiameterWithinTwoPercent) {
  // A walk around an 18 m diameter circle at 1.4 m/s (reference: 18.7 m for 18.3 m, 2 %).
  const double r = 9, speed = 1.4;
  std::vector<Eigen::Vector2d> truth;
  for (double a = 0; a <= 2 * M_PI + 1e-9; a += speed * kDt / r) {
    truth.emplace_back(r * std::cos(a), r * std::sin(a));
  }
  for (unsigned seed = 4; seed <= 9; ++seed) {
    std::mt19937 rng(seed);
    ActorFilter f;
    double L = 0;
    const auto est = runFilter(f, truth, rng, &L);
    const double D = fittedDiameter(est);
    std::printf("[ filter ] circle seed %u: diameter %.2f m (truth 18 m), path %.2f m of %.2f m\n",
                seed, D, L, pathLength(truth));
    EXPECT_NEAR(D / 18.0, 1.0, 0.02) << "seed " << seed << " diameter " << D;
    EXPECT_NEAR(L / pathLength(truth), 1.0, 0.03) << "seed " << seed << " length " << L;
  }
}

TEST(ActorFilterTest, TwoSecondForecastBeatsConstantPosition) {
  // Random walks with slowly turning heading; error 2 s ahead vs. the truth.
  std::mt19937 rng(42);
  std::normal_distribution<double> turn(0, 0.05);
  double err_kf = 0, err_const = 0;
  int count = 0;
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<Eigen::Vector2d> truth;
    Eigen::Vector2d p(0, 0);
    double yaw = trial * 0.3, speed = 1.0 + 0.05 * trial;
    for (int k = 0; k < 200; ++k) {
      truth.push_back(p);
      yaw += turn(rng);
      p += speed * kDt * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
    }
    ActorFilter f;
    std::normal_distribution<double> n(0, kNoise);
    for (int k = 0; k < 180; ++k) {
      f.updatePosition(k * kDt, truth[static_cast<size_t>(k)] + Eigen::Vector2d(n(rng), n(rng)),
                       kNoise * kNoise * Eigen::Matrix2d::Identity());
      if (k >= 50 && k % 10 == 0) {
        const ActorForecast fc = f.forecast(20, 0.1);
        ASSERT_EQ(fc.poses.size(), 21u);
        const Eigen::Vector2d future = truth[static_cast<size_t>(k + 20)];
        err_kf += (fc.poses[20].head<2>() - future).norm();
        err_const += (fc.poses[0].head<2>() - future).norm();
        ++count;
      }
    }
  }
  err_kf /= count;
  err_const /= count;
  std::printf("[ filter ] 2 s forecast error: CV KF %.2f m, constant position %.2f m\n", err_kf,
              err_const);
  EXPECT_LT(err_kf, 0.6 * err_const) << "kf " << err_kf << " m, constant " << err_const << " m";
}

TEST(ActorFilterTest, CtrvTracksATurningCarBetterThanConstantVelocity) {
  // Car on a 30 m radius circle at 8 m/s (yaw rate 0.267 rad/s).
  const double R = 30, v = 8, w = v / R;
  std::vector<Eigen::Vector2d> truth;
  for (int k = 0; k < 300; ++k) {
    const double a = w * k * kDt;
    truth.emplace_back(R * std::sin(a), R * (1 - std::cos(a)));
  }
  ActorFilterConfig cfg;
  cfg.model = MotionModel::kCtrv;
  ActorFilter ctrv(cfg);
  ActorFilterConfig cv_cfg;
  cv_cfg.cv_accel_sigma_mps2 = 2.0;
  ActorFilter cv(cv_cfg);
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, kNoise);
  double e_ctrv = 0, e_cv = 0;
  int count = 0;
  for (int k = 0; k < 270; ++k) {
    const Eigen::Vector2d z = truth[static_cast<size_t>(k)] + Eigen::Vector2d(n(rng), n(rng));
    const Eigen::Matrix2d Rm = kNoise * kNoise * Eigen::Matrix2d::Identity();
    ctrv.updatePosition(k * kDt, z, Rm);
    cv.updatePosition(k * kDt, z, Rm);
    if (k >= 100 && k % 10 == 0) {
      const Eigen::Vector2d future = truth[static_cast<size_t>(k + 20)];
      e_ctrv += (ctrv.forecast(20, 0.1).poses[20].head<2>() - future).norm();
      e_cv += (cv.forecast(20, 0.1).poses[20].head<2>() - future).norm();
      ++count;
    }
  }
  const ActorState s = ctrv.state();
  std::printf(
      "[ filter ] car on a 30 m circle: 2 s forecast error CTRV %.2f m, CV %.2f m; yaw "
      "rate %.3f rad/s (truth %.3f)\n",
      e_ctrv / count, e_cv / count, s.yaw_rate_radps, w);
  EXPECT_NEAR(s.yaw_rate_radps, w, 0.3 * w);
  EXPECT_NEAR(s.velocity_W.norm(), v, 0.5);
  const double yaw_true = w * 269 * kDt;
  EXPECT_NEAR(wrapAngle(s.yaw_rad - yaw_true), 0, 0.1);
  EXPECT_LT(e_ctrv / count, e_cv / count) << "ctrv " << e_ctrv / count << " cv " << e_cv / count;
  EXPECT_LT(e_ctrv / count, 1.5);
}

TEST(ActorFilterTest, ForecastStructureAndCovarianceGrowth) {
  ActorFilterConfig cfg;
  cfg.actor_centre_height_m = 0.9;
  ActorFilter f(cfg);
  EXPECT_TRUE(f.forecast(10, 0.1).poses.empty());  // not initialised
  for (int k = 0; k < 30; ++k) {
    f.updatePosition(k * kDt, Eigen::Vector2d(1.0 * k * kDt, 2.0),
                     0.01 * Eigen::Matrix2d::Identity(), 0.5);
  }
  const ActorForecast fc = f.forecast(10, 0.2);
  ASSERT_EQ(fc.poses.size(), 11u);
  ASSERT_EQ(fc.position_covariance.size(), 11u);
  EXPECT_DOUBLE_EQ(fc.t0, 29 * kDt);
  EXPECT_DOUBLE_EQ(fc.dt, 0.2);
  EXPECT_NEAR(fc.poses[0].x(), f.state().position_W.x(), 1e-12);
  EXPECT_NEAR(fc.poses[0].z(), 0.5 + 0.9, 1e-12);
  EXPECT_NEAR(fc.poses[10].x() - fc.poses[0].x(), 2.0, 0.1);  // 1 m/s for 2 s
  for (size_t i = 1; i < fc.poses.size(); ++i) {
    EXPECT_GT(fc.position_covariance[i].trace(), fc.position_covariance[i - 1].trace());
  }
  EXPECT_TRUE(f.forecast(-1, 0.1).poses.empty());
  EXPECT_TRUE(f.forecast(5, 0.0).poses.empty());
  EXPECT_TRUE(f.forecast(0, 0.1).poses.size() == 1);
}

TEST(ActorFilterTest, HeadingFusionWeighsByUncertainty) {
  ActorFilter f;
  f.updatePosition(0, Eigen::Vector2d::Zero(), Eigen::Matrix2d::Identity());
  EXPECT_NEAR(f.state().yaw_sigma_rad, M_PI, 1e-9);
  f.updateHeading(0, 1.0, 0.1);  // confident
  f.updateHeading(0, 2.0, 1.0);  // vague
  const ActorState s = f.state();
  EXPECT_GT(s.yaw_rad, 1.0);
  EXPECT_LT(s.yaw_rad, 1.05);  // 1 + 1 * 0.01 / 1.01
  EXPECT_LT(s.yaw_sigma_rad, 0.1);
  // Wrap-around: measurements at +-(pi - 0.05) fuse near pi, not near 0.
  ActorFilter g;
  g.updatePosition(0, Eigen::Vector2d::Zero(), Eigen::Matrix2d::Identity());
  g.updateHeading(0, M_PI - 0.05, 0.2);
  g.updateHeading(0, -M_PI + 0.05, 0.2);
  EXPECT_GT(std::abs(g.state().yaw_rad), M_PI - 0.06);
  // CTRV: the yaw state takes the heading measurement.
  ActorFilterConfig c;
  c.model = MotionModel::kCtrv;
  ActorFilter h(c);
  h.updatePosition(0, Eigen::Vector2d::Zero(), Eigen::Matrix2d::Identity());
  h.updateHeading(0, -2.0, 0.05);
  EXPECT_NEAR(h.state().yaw_rad, -2.0, 0.01);
  EXPECT_FALSE(h.updateHeading(0, std::nan(""), 0.1));
  EXPECT_FALSE(h.updateHeading(0, 1.0, 0.0));
}

TEST(ActorFilterTest, MeasurementNoiseGrowsWithRangeAndGrazingAngle) {
  ActorFilter f;
  const Eigen::Vector2d dir(1, 0);
  const Eigen::Matrix2d near = f.measurementCovariance(10, M_PI / 2, dir, 500);
  const Eigen::Matrix2d far = f.measurementCovariance(50, M_PI / 2, dir, 500);
  const Eigen::Matrix2d grazing = f.measurementCovariance(10, 0.2, dir, 500);
  EXPECT_GT(far(0, 0), near(0, 0));
  EXPECT_GT(far(1, 1), near(1, 1));
  EXPECT_NEAR(grazing(1, 1), near(1, 1), 1e-12);                              // lateral unchanged
  EXPECT_NEAR(grazing(0, 0), near(0, 0) / std::pow(std::sin(0.2), 2), 1e-9);  // along the view
  // Rotated view direction rotates the ellipse.
  const Eigen::Matrix2d diag = f.measurementCovariance(10, 0.2, Eigen::Vector2d(1, 1), 500);
  EXPECT_NEAR(diag(0, 1), 0.5 * (grazing(0, 0) - grazing(1, 1)), 1e-9);
  const Eigen::Matrix2d huge = f.measurementCovariance(1e9, 1e-6, dir, 500);
  EXPECT_LE(std::sqrt(huge(0, 0)), f.config().meas_max_sigma_m + 1e-9);
}

TEST(ActorFilterTest, RejectsBadMeasurementsAndOutliers) {
  ActorFilter f;
  EXPECT_FALSE(f.updatePosition(0, Eigen::Vector2d(std::nan(""), 0), Eigen::Matrix2d::Identity()));
  EXPECT_FALSE(f.updatePosition(0, Eigen::Vector2d(0, 0), -Eigen::Matrix2d::Identity()));
  EXPECT_FALSE(f.initialised());
  for (int k = 0; k < 20; ++k) {
    EXPECT_TRUE(
        f.updatePosition(k * kDt, Eigen::Vector2d(0, 0), 0.01 * Eigen::Matrix2d::Identity()));
  }
  EXPECT_FALSE(f.updatePosition(2.0, Eigen::Vector2d(50, 0), 0.01 * Eigen::Matrix2d::Identity()));
  EXPECT_FALSE(f.updatePosition(1.0, Eigen::Vector2d(0, 0), Eigen::Matrix2d::Identity()));  // past
  EXPECT_NEAR(f.state().position_W.norm(), 0, 0.05);
  // After reset_after_s without measurements the filter re-initialises at the new position.
  EXPECT_TRUE(f.updatePosition(10.0, Eigen::Vector2d(50, 0), 0.01 * Eigen::Matrix2d::Identity()));
  EXPECT_NEAR(f.state().position_W.x(), 50, 1e-9);
}

// A bike riding +x at 7 m/s; then a box that slid onto a trunk 15 m behind it reports a
// fixed spot. Measurements no detection confirmed must not re-anchor the forecast there (it
// would stop on the trunk with speed 0); a confirmed one that keeps disagreeing does.
TEST(ActorFilterTest, OnlyConfirmedMeasurementsReanchorAfterPersistentDisagreement) {
  ActorFilterConfig c;
  c.model = MotionModel::kCtrv;
  const Eigen::Matrix2d R = 0.04 * Eigen::Matrix2d::Identity();
  auto ride = [&](ActorFilter& f) {
    for (int k = 0; k <= 30; ++k) {
      ASSERT_TRUE(f.updatePosition(k * kDt, Eigen::Vector2d(7.0 * k * kDt, 0), R));
    }
  };
  const Eigen::Vector2d trunk(7.0 * 3.0 - 15.0, 0.0);

  ActorFilter unconfirmed(c);
  ride(unconfirmed);
  for (int k = 31; k <= 45; ++k) {
    EXPECT_FALSE(unconfirmed.updatePosition(k * kDt, trunk, R, 0.0, /*may_reanchor=*/false));
  }
  // Still coasting at the bike's speed: 1.5 s after the last good fix, about 10.5 m further.
  EXPECT_NEAR(unconfirmed.state().position_W.x(), 7.0 * 4.5, 1.0);
  EXPECT_GT(unconfirmed.state().velocity_W.x(), 6.0);

  ActorFilter confirmed(c);
  ride(confirmed);
  int accepted_at = -1;
  for (int k = 31; k <= 45 && accepted_at < 0; ++k) {
    if (confirmed.updatePosition(k * kDt, trunk, R)) accepted_at = k;
  }
  EXPECT_EQ(accepted_at, 31 + c.gate_max_rejections - 1);
  EXPECT_NEAR((confirmed.state().position_W - trunk).norm(), 0, 1e-9);
  EXPECT_NEAR(confirmed.state().velocity_W.norm(), 0, 1e-9);

  // After unconfirmed rejections, the first confirmed disagreeing measurement re-anchors at once.
  EXPECT_TRUE(unconfirmed.updatePosition(4.6, trunk, R, 0.0, /*may_reanchor=*/true));
  EXPECT_NEAR((unconfirmed.state().position_W - trunk).norm(), 0, 1e-9);
}

// With the coasting decay on (coast_velocity_tau_s > 0; off by default), an actor lost for a
// long time is not extrapolated in a straight line for ever: after coast_hold_s its velocity
// decays, so the estimate (where the gimbal looks and the planner's forecast starts) comes to
// rest near v (hold + tau) past the last sighting.
TEST(ActorFilterTest, ALostActorsEstimateComesToRestNearWhereItWasLastSeen) {
  const Eigen::Matrix2d R = 0.04 * Eigen::Matrix2d::Identity();
  for (const MotionModel model : {MotionModel::kConstantVelocity, MotionModel::kCtrv}) {
    SCOPED_TRACE(model == MotionModel::kCtrv ? "CTRV" : "CV");
    ActorFilterConfig on;
    on.model = model;
    on.coast_velocity_tau_s = 2.0;
    ActorFilterConfig off = on;
    off.coast_velocity_tau_s = 0;
    ActorFilter decaying(on), straight(off);
    for (int k = 0; k <= 30; ++k) {  // 3 s at 7 m/s along +x
      ASSERT_TRUE(decaying.updatePosition(k * kDt, Eigen::Vector2d(7.0 * k * kDt, 0), R));
      ASSERT_TRUE(straight.updatePosition(k * kDt, Eigen::Vector2d(7.0 * k * kDt, 0), R));
    }
    const double last_x = decaying.state().position_W.x();

    // Within coast_hold_s both coast identically.
    decaying.predictTo(3.0 + 0.9 * on.coast_hold_s);
    straight.predictTo(3.0 + 0.9 * on.coast_hold_s);
    EXPECT_NEAR((decaying.state().position_W - straight.state().position_W).norm(), 0, 1e-9);

    // 30 s later: the straight line is ~210 m on; the decaying estimate stops ~21 m on and
    // keeps its heading, with a covariance that has kept growing.
    const Eigen::Matrix2d cov_before = decaying.state().position_cov;
    for (double t = 3.1; t <= 33.0 + 1e-9; t += kDt) {
      decaying.predictTo(t);
      straight.predictTo(t);
    }
    const double expected = 7.0 * (on.coast_hold_s + on.coast_velocity_tau_s);
    EXPECT_NEAR(decaying.state().position_W.x() - last_x, expected, 1.5);
    EXPECT_NEAR(decaying.state().position_W.y(), 0, 0.5);
    EXPECT_GT(straight.state().position_W.x() - last_x, 190.0);
    EXPECT_LT(decaying.state().velocity_W.norm(), 0.01);
    EXPECT_NEAR(decaying.state().yaw_rad, 0, 0.1);
    EXPECT_GT(decaying.state().position_cov.trace(), 10 * cov_before.trace());
    // The forecast from the resting estimate stays there.
    const ActorForecast f = decaying.forecast(100, 0.1);
    EXPECT_NEAR(f.poses.back().x() - f.poses.front().x(), 0, 0.5);
  }
}

TEST(ActorFilterTest, MotionModelForClass) {
  EXPECT_EQ(motionModelForClass(0), MotionModel::kConstantVelocity);
  EXPECT_EQ(motionModelForClass(2), MotionModel::kCtrv);
  EXPECT_EQ(motionModelForClass(1), MotionModel::kCtrv);
  EXPECT_EQ(motionModelForClass(-1), MotionModel::kConstantVelocity);
}

}  // namespace
}  // namespace cinepilot::vision
