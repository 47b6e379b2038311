// Cost terms: value identities and exact gradients against central finite differences.

#include <functional>
#include <random>
#include <utility>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/planning/actor_standoff.hpp"
#include "cinepilot/planning/obstacle.hpp"
#include "cinepilot/planning/occlusion.hpp"
#include "cinepilot/planning/planning_problem.hpp"
#include "cinepilot/planning/shot_quality.hpp"
#include "cinepilot/planning/smoothness.hpp"
#include "cinepilot/planning/speed_limit.hpp"

namespace cinepilot::planning {
namespace {

constexpr int kN = 20;
constexpr double kDt = 0.1;
constexpr double kFdStep = 1e-6;
constexpr double kGradientRelTol = 1e-5;

Eigen::MatrixX3d randomMatrix(std::mt19937& rng, int rows, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  Eigen::MatrixX3d m(rows, 3);
  for (int i = 0; i < rows; ++i)
    for (int c = 0; c < 3; ++c) m(i, c) = u(rng);
  return m;
}

// Central finite differences of f at Q.
Eigen::MatrixX3d numericGradient(const std::function<double(const Eigen::MatrixX3d&)>& f,
                                 const Eigen::MatrixX3d& q, double h = kFdStep) {
  Eigen::MatrixX3d g(q.rows(), 3);
  Eigen::MatrixX3d p = q;
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    for (int c = 0; c < 3; ++c) {
      p(i, c) = q(i, c) + h;
      const double fp = f(p);
      p(i, c) = q(i, c) - h;
      const double fm = f(p);
      p(i, c) = q(i, c);
      g(i, c) = (fp - fm) / (2 * h);
    }
  }
  return g;
}

double relativeError(const Eigen::MatrixX3d& analytic, const Eigen::MatrixX3d& numeric) {
  return (analytic - numeric).norm() / std::max(numeric.norm(), 1e-12);
}

// A field of spheres and a box over a ground plane: smooth almost everywhere.
PrimitiveField testField() {
  PrimitiveField field;
  field.add(Sphere{Eigen::Vector3d(2, 1, 3), 1.0});
  field.add(Sphere{Eigen::Vector3d(-1, 3, 2.5), 1.5});
  field.add(Cylinder{Eigen::Vector2d(1, 4), 0.4, 0, 8});
  field.add(Box{Eigen::Vector3d(-3, -2, 0), Eigen::Vector3d(-2, -1, 4)});
  field.finalize();
  return field;
}

TEST(SmoothnessCost, MatchesQuadraticForm) {
  std::mt19937 rng(1);
  const SmoothnessCost cost(kN, kDt, {1.0, 0.5, 2.0});
  const Eigen::MatrixX3d q = randomMatrix(rng, kN, -3, 3);
  const Eigen::Vector3d q0(0.3, -0.2, 1.0);
  const Eigen::MatrixXd a = Eigen::MatrixXd(cost.matrixA());
  const Eigen::MatrixX3d b = cost.linearTerm(q0);
  const double quadratic =
      ((q.transpose() * a * q).trace() + 2 * (q.transpose() * b).trace() + cost.constantTerm(q0)) /
      (2.0 * (kN - 1));
  Eigen::MatrixX3d g;
  const double value = cost.evaluate(q, q0, &g);
  EXPECT_NEAR(value, quadratic, 1e-9 * std::abs(quadratic));
  EXPECT_LT(relativeError(g, (a * q + b) / (kN - 1)), 1e-12);
  // A is symmetric positive definite and banded with bandwidth 3.
  EXPECT_LT((a - a.transpose()).norm(), 1e-9);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(a).eigenvalues().minCoeff(), 0);
  for (int i = 0; i < kN; ++i)
    for (int j = 0; j < kN; ++j) {
      if (std::abs(i - j) > 3) {
        EXPECT_EQ(a(i, j), 0);
      }
    }
}

TEST(SmoothnessCost, HandComputedValue) {
  // n = 3 waypoints on a line: x = 0, 1, 2, 4 at dt = 1 with alpha = 1:
  // velocities 1,1,2 -> 6; accelerations 0,1 -> 1; jerk 1 -> 1; total 8 / (2 * 2) = 2.
  const SmoothnessCost cost(3, 1.0, {1, 1, 1});
  Eigen::MatrixX3d q = Eigen::MatrixX3d::Zero(3, 3);
  q.col(0) << 1, 2, 4;
  EXPECT_DOUBLE_EQ(cost.evaluate(q, Eigen::Vector3d::Zero()), 2.0);
  // dt scaling: halving dt multiplies order d by 2^(2d).
  const SmoothnessCost half(3, 0.5, {1, 1, 1});
  EXPECT_DOUBLE_EQ(half.evaluate(q, Eigen::Vector3d::Zero()), (6 * 4 + 1 * 16 + 1 * 64) / 4.0);
}

TEST(SmoothnessCost, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(2);
  const SmoothnessCost cost(kN, kDt, {1, 1, 1});
  const Eigen::Vector3d q0(1, 2, 3);
  for (int trial = 0; trial < 3; ++trial) {
    const Eigen::MatrixX3d q = randomMatrix(rng, kN, -2, 2);
    Eigen::MatrixX3d g;
    cost.evaluate(q, q0, &g);
    const auto fd =
        numericGradient([&](const Eigen::MatrixX3d& x) { return cost.evaluate(x, q0); }, q, 1e-4);
    EXPECT_LT(relativeError(g, fd), kGradientRelTol);
  }
}

// With the start velocity (ghost point x_(-1) = q0 - v0 dt): the quadratic form, the gradient
// against finite differences, a hand-computed value, and that leaving v0 costs what it should.
TEST(SmoothnessCost, StartVelocityGhostPoint) {
  std::mt19937 rng(4);
  const SmoothnessCost cost(kN, kDt, {1.0, 0.5, 2.0}, /*start_velocity=*/true);
  EXPECT_TRUE(cost.startVelocity());
  const Eigen::MatrixX3d q = randomMatrix(rng, kN, -3, 3);
  const Eigen::Vector3d q0(0.3, -0.2, 1.0), v0(4.0, -1.0, 0.5);
  const Eigen::MatrixXd a = Eigen::MatrixXd(cost.matrixA());
  const Eigen::MatrixX3d b = cost.linearTerm(q0, v0);
  const double quadratic = ((q.transpose() * a * q).trace() + 2 * (q.transpose() * b).trace() +
                            cost.constantTerm(q0, v0)) /
                           (2.0 * (kN - 1));
  Eigen::MatrixX3d g;
  const double value = cost.evaluate(q, q0, &g, v0);
  EXPECT_NEAR(value, quadratic, 1e-9 * std::abs(quadratic));
  EXPECT_LT(relativeError(g, (a * q + b) / (kN - 1)), 1e-12);
  const auto fd = numericGradient(
      [&](const Eigen::MatrixX3d& x) { return cost.evaluate(x, q0, nullptr, v0); }, q, 1e-4);
  EXPECT_LT(relativeError(g, fd), kGradientRelTol);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(a).eigenvalues().minCoeff(), 0);

  // n = 3 on a line at dt = 1, alpha = 1: x_-1 = -1 (v0 = 1), x = 0, 1, 2, 4.
  // velocities 1,1,1,2 -> 7; accelerations 0,0,1 -> 1; jerks 0,1 -> 1; total 9 / 4.
  const SmoothnessCost line(3, 1.0, {1, 1, 1}, true);
  Eigen::MatrixX3d ql = Eigen::MatrixX3d::Zero(3, 3);
  ql.col(0) << 1, 2, 4;
  EXPECT_DOUBLE_EQ(line.evaluate(ql, Eigen::Vector3d::Zero(), nullptr, Eigen::Vector3d(1, 0, 0)),
                   9.0 / 4.0);

  // Continuing at v0 costs nothing beyond the velocity term; starting from rest at v0 does.
  Eigen::MatrixX3d cruise(kN, 3);
  for (int i = 0; i < kN; ++i) cruise.row(i) = (q0 + (i + 1) * kDt * v0).transpose();
  const SmoothnessCost accel_only(kN, kDt, {0, 1, 1}, true);
  EXPECT_NEAR(accel_only.evaluate(cruise, q0, nullptr, v0), 0, 1e-9);
  EXPECT_GT(accel_only.evaluate(cruise, q0, nullptr, Eigen::Vector3d::Zero()), 1.0);
  // Without the ghost point the start velocity is free: the same cruise costs 0 from rest.
  const SmoothnessCost free_start(kN, kDt, {0, 1, 1});
  EXPECT_NEAR(free_start.evaluate(cruise, q0), 0, 1e-9);
}

TEST(SmoothnessCost, RejectsBadParameters) {
  EXPECT_THROW(SmoothnessCost(2, kDt, {1, 1, 1}), std::invalid_argument);
  EXPECT_THROW(SmoothnessCost(kN, 0.0, {1, 1, 1}), std::invalid_argument);
  EXPECT_THROW(SmoothnessCost(kN, kDt, {1, -1, 1}), std::invalid_argument);
}

TEST(ShotQualityCost, ValueGradientAndViewpoint) {
  std::mt19937 rng(3);
  const Eigen::MatrixX3d q = randomMatrix(rng, kN, -5, 5);
  const Eigen::MatrixX3d s = randomMatrix(rng, kN, -5, 5);
  Eigen::MatrixX3d g;
  const double v = ShotQualityCost::evaluate(q, s, &g);
  EXPECT_NEAR(v, (q - s).squaredNorm() / (2.0 * (kN - 1)), 1e-12);
  const auto fd = numericGradient(
      [&](const Eigen::MatrixX3d& x) { return ShotQualityCost::evaluate(x, s); }, q);
  EXPECT_LT(relativeError(g, fd), kGradientRelTol);

  // Left shot of an actor heading +x at the origin: +y side, raised by theta.
  Eigen::MatrixX4d actor(1, 4);
  actor << 0, 0, 1, 0;
  const ShotSpec shot{8, M_PI / 2, 20 * M_PI / 180};
  const Eigen::MatrixX3d vp = idealViewpoints(actor, shot);
  EXPECT_NEAR(vp(0, 0), 0, 1e-12);
  EXPECT_NEAR(vp(0, 1), 8 * std::cos(shot.theta), 1e-12);
  EXPECT_NEAR(vp(0, 2), 1 + 8 * std::sin(shot.theta), 1e-12);
}

TEST(ObstacleCost, PointCostPiecesAreC1) {
  const double eps = 2.0;
  double dc = 0;
  EXPECT_DOUBLE_EQ(obstaclePointCost(-1.0, eps, &dc), 2.0);
  EXPECT_DOUBLE_EQ(dc, -1.0);
  EXPECT_DOUBLE_EQ(obstaclePointCost(0.0, eps, &dc), 1.0);  // eps/2 from both sides
  EXPECT_DOUBLE_EQ(dc, -1.0);
  EXPECT_DOUBLE_EQ(obstaclePointCost(1.0, eps, &dc), 0.25);
  EXPECT_DOUBLE_EQ(dc, -0.5);
  EXPECT_DOUBLE_EQ(obstaclePointCost(3.0, eps, &dc), 0.0);
  EXPECT_DOUBLE_EQ(dc, 0.0);
  EXPECT_EQ(obstaclePointCost(std::numeric_limits<double>::infinity(), eps), 0.0);
  EXPECT_TRUE(std::isinf(obstaclePointCost(std::nan(""), eps)));
}

TEST(ObstacleCost, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(4);
  const PrimitiveField field = testField();
  // Fixed samples per segment, and (last) samples at most 0.25 m apart: the walk's segments
  // longer than 0.5 m get more than 2.
  for (const auto& [samples, spacing_m] : {std::pair{1, 0.0}, {3, 0.0}, {2, 0.25}}) {
    ObstacleCostConfig config{2.0, samples, kDt};
    config.max_sample_spacing_m = spacing_m;
    ObstacleCost cost(config);
    const Eigen::Vector3d q0(0, 0, 2);
    for (int trial = 0; trial < 3; ++trial) {
      // A random walk through the obstacles (some points inside).
      Eigen::MatrixX3d q(kN, 3);
      Eigen::RowVector3d p = q0.transpose();
      std::normal_distribution<double> step(0.0, 0.4);
      for (int i = 0; i < kN; ++i) {
        p += Eigen::RowVector3d(0.15 + step(rng), 0.2 + step(rng), step(rng));
        p.z() = std::max(p.z(), 0.3);
        q.row(i) = p;
      }
      Eigen::MatrixX3d g;
      double dmin = 0;
      const double v = cost.evaluate(q, q0, field, &g, &dmin);
      ASSERT_GT(v, 0);
      ASSERT_GT(g.norm(), 0);
      const auto fd = numericGradient(
          [&](const Eigen::MatrixX3d& x) { return cost.evaluate(x, q0, field); }, q);
      EXPECT_LT(relativeError(g, fd), kGradientRelTol)
          << "samples " << samples << " spacing " << spacing_m;
    }
  }
}

TEST(ObstacleCost, ValueIsDtWeightedSumOverSegmentSamples) {
  const PrimitiveField field = testField();
  const Eigen::Vector3d q0(0, 0, 2);
  Eigen::MatrixX3d q(2, 3);
  q << 1, 0.5, 2.5, 1.8, 1, 3;
  ObstacleCost cost(ObstacleCostConfig{2.0, 2, kDt});
  double expected = 0;
  const Eigen::Vector3d pts[] = {0.5 * (q0 + q.row(0).transpose()), q.row(0).transpose(),
                                 0.5 * (q.row(0) + q.row(1)).transpose(), q.row(1).transpose()};
  for (const auto& p : pts) expected += obstaclePointCost(field.distance(p), 2.0);
  EXPECT_NEAR(cost.evaluate(q, q0, field), kDt / 2 * expected, 1e-12);
}

TEST(ObstacleCost, PathCertificationAgreesWithExactSegmentTests) {
  // Random short polylines near a sphere: a certified path is clear by exact ray casting,
  // and a path that exact ray casting finds blocked is never certified.
  PrimitiveField field;
  field.add(Sphere{Eigen::Vector3d(0, 0, 3), 1.0});
  field.finalize();
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-2.5, 2.5);
  ObstacleCost cost(ObstacleCostConfig{2.0, 2, kDt});
  int certified = 0, blocked = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d q0(u(rng), u(rng), 3 + u(rng));
    Eigen::MatrixX3d q(3, 3);
    for (int i = 0; i < 3; ++i) q.row(i) << u(rng), u(rng), 3 + u(rng);
    bool clear = field.exactDistance(q0) > 0;
    Eigen::Vector3d prev = q0;
    for (int i = 0; i < 3; ++i) {
      clear = clear && field.segmentClear(prev, q.row(i).transpose());
      prev = q.row(i).transpose();
    }
    const bool ok = cost.pathCertifiedClear(q, q0, field);
    if (ok) {
      EXPECT_TRUE(clear) << trial;
      ++certified;
    }
    blocked += !clear;
  }
  EXPECT_GT(certified, 10);
  EXPECT_GT(blocked, 10);
}

// A 2.2 m first segment (22 m/s at dt 0.1 s) whose middle and end samples are clear while a
// 0.3 m trunk stands between them: with two samples per segment the cost and its gradient do
// not see the trunk (the certification refuses the path), with samples at most 0.25 m apart
// they do; the certification is unchanged (it was right either way).
TEST(ObstacleCost, LongSegmentsAreSampledDenselyWithASpacing) {
  PrimitiveField field;
  field.add(Cylinder{Eigen::Vector2d(1.6, 0.0), 0.3, 0.0, 10.0});
  field.finalize();
  const Eigen::Vector3d q0(0, 0, 3);
  Eigen::MatrixX3d q(2, 3);
  q << 2.2, 0.1, 3, 2.4, 0.1, 3;
  ASSERT_GT(field.distance(0.5 * (q0 + q.row(0).transpose())), 0.2);  // the samples are clear
  ASSERT_GT(field.distance(q.row(0).transpose()), 0.2);
  ObstacleCostConfig sparse{0.2, 2, kDt};  // eps 0.2 m: only the trunk itself costs
  ObstacleCostConfig dense = sparse;
  dense.max_sample_spacing_m = 0.25;
  ObstacleCost a(sparse), b(dense);
  Eigen::MatrixX3d ga, gb;
  EXPECT_EQ(a.evaluate(q, q0, field, &ga), 0.0);
  EXPECT_EQ(ga.norm(), 0.0);
  const double vb = b.evaluate(q, q0, field, &gb);
  EXPECT_GT(vb, 0.0);
  // The gradient pushes the segment's end away from the trunk's side it passes (+y).
  EXPECT_LT(gb(0, 1), 0.0);
  EXPECT_FALSE(a.pathCertifiedClear(q, q0, field));
  EXPECT_FALSE(b.pathCertifiedClear(q, q0, field));
  // The same value as sampling that segment by hand at ceil(2.2 / 0.25) = 9 points; the
  // short second segment keeps its 2.
  double expected = 0;
  for (int j = 1; j <= 9; ++j) {
    const double w = j / 9.0;
    expected +=
        kDt / 9 * obstaclePointCost(field.distance((1 - w) * q0 + w * q.row(0).transpose()), 0.2);
  }
  for (int j = 1; j <= 2; ++j) {
    const double w = j / 2.0;
    expected +=
        kDt / 2 *
        obstaclePointCost(field.distance(((1 - w) * q.row(0) + w * q.row(1)).transpose()), 0.2);
  }
  EXPECT_NEAR(vb, expected, 1e-12);
  EXPECT_THROW(ObstacleCost(ObstacleCostConfig{2.0, 2, kDt, 0.0, -0.1}), std::invalid_argument);
}

TEST(SpeedLimitCost, HandValueAndZeroBelowTheLimit) {
  // Segments of 0.5, 1.5 and 1.0 m in 0.1 s: 5, 15 and 10 m/s against a 12 m/s limit.
  const Eigen::Vector3d q0(0, 0, 2);
  Eigen::MatrixX3d q(3, 3);
  q << 0.5, 0, 2, 2.0, 0, 2, 2.0, 1.0, 2;
  Eigen::MatrixX3d g;
  EXPECT_NEAR(speedLimitCost(q, q0, 0.1, 12.0, &g), 0.1 * 3.0 * 3.0, 1e-12);
  // Only the fast segment pulls: q_2 back along it, q_1 forward.
  EXPECT_NEAR(g(1, 0), 2 * 3.0, 1e-12);
  EXPECT_NEAR(g(0, 0), -2 * 3.0, 1e-12);
  EXPECT_EQ(g.row(2).norm(), 0.0);
  EXPECT_EQ(speedLimitCost(q, q0, 0.1, 15.0, &g), 0.0);
  EXPECT_EQ(g.norm(), 0.0);
}

TEST(SpeedLimitCost, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(13);
  const Eigen::Vector3d q0(0.3, -0.2, 2);
  for (int trial = 0; trial < 3; ++trial) {
    // Random steps of up to 2 m per 0.1 s: some segments above the 12 m/s limit, some below.
    Eigen::MatrixX3d q = randomMatrix(rng, kN, -1.2, 1.2);
    for (Eigen::Index i = 0; i < q.rows(); ++i)
      q.row(i) += i == 0 ? Eigen::RowVector3d(q0.transpose()) : Eigen::RowVector3d(q.row(i - 1));
    Eigen::MatrixX3d g;
    ASSERT_GT(speedLimitCost(q, q0, kDt, 12.0, &g), 0);
    const auto fd = numericGradient(
        [&](const Eigen::MatrixX3d& x) { return speedLimitCost(x, q0, kDt, 12.0); }, q);
    EXPECT_LT(relativeError(g, fd), kGradientRelTol);
  }
}

TEST(ActorStandoffCost, HandValueHorizontalOnlyAndTheShotsOwnDistance) {
  // Two waypoints over an actor at the origin: 1 m beside it (3 m inside a 4 m stand-off),
  // and 5 m away (outside). n - 1 = 1.
  Eigen::MatrixX3d q(2, 3), a(2, 3);
  q << 1, 0, 4, 0, 5, 4;
  a << 0, 0, 1, 0, 0, 1;
  const Eigen::VectorXd r = Eigen::VectorXd::Constant(2, 4.0);
  Eigen::MatrixX3d g;
  EXPECT_NEAR(actorStandoffCost(q, a, r, &g), 0.5 * 3.0 * 3.0, 1e-12);
  EXPECT_NEAR(g(0, 0), -3.0, 1e-12);  // pushed away from the actor, horizontally only
  EXPECT_EQ(g(0, 2), 0.0);
  EXPECT_EQ(g.row(1).norm(), 0.0);
  // Height does not count: the same waypoint 30 m up is still 1 m beside the actor.
  q(0, 2) = 30;
  EXPECT_NEAR(actorStandoffCost(q, a, r), 4.5, 1e-12);
  // The stand-off is at most half the shot's horizontal distance: a 3 m shot gets 1.5 m,
  // an overhead shot none.
  Eigen::MatrixX3d s(2, 3);
  s << 3, 0, 4, 0, 0, 9;
  const Eigen::VectorXd per = standoffPerWaypoint(s, a, 4.0);
  EXPECT_NEAR(per(0), 1.5, 1e-12);
  EXPECT_NEAR(per(1), 0.0, 1e-12);
  EXPECT_NEAR(standoffPerWaypoint(s * 10, a, 4.0)(0), 4.0, 1e-12);
}

TEST(ActorStandoffCost, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(17);
  for (int trial = 0; trial < 3; ++trial) {
    const Eigen::MatrixX3d actor = randomMatrix(rng, kN, -2, 2);
    const Eigen::MatrixX3d q = actor + randomMatrix(rng, kN, -5, 5);  // some inside 4 m
    const Eigen::VectorXd r = Eigen::VectorXd::Constant(kN, 4.0);
    Eigen::MatrixX3d g;
    ASSERT_GT(actorStandoffCost(q, actor, r, &g), 0);
    const auto fd = numericGradient(
        [&](const Eigen::MatrixX3d& x) { return actorStandoffCost(x, actor, r); }, q);
    EXPECT_LT(relativeError(g, fd), kGradientRelTol);
  }
}

TEST(OcclusionCost, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(5);
  const PrimitiveField field = testField();
  for (double clearance : {0.0, 1.0}) {
    OcclusionCost cost(OcclusionCostConfig{1.0, 12, clearance, kDt});
    for (int trial = 0; trial < 3; ++trial) {
      // Actor around the obstacles, cameras 4..9 m away: lines of sight graze them.
      Eigen::MatrixX3d actor = randomMatrix(rng, kN, -1, 1);
      actor.col(2).array() = 1.0;
      Eigen::MatrixX3d q = actor + randomMatrix(rng, kN, -6, 6);
      q.col(2) = actor.col(2) + randomMatrix(rng, kN, 1, 4).col(0);
      Eigen::MatrixX3d g;
      const double v = cost.evaluate(q, actor, field, &g);
      ASSERT_GT(v, 0);
      ASSERT_GT(g.norm(), 0);
      const auto fd = numericGradient(
          [&](const Eigen::MatrixX3d& x) { return cost.evaluate(x, actor, field); }, q);
      EXPECT_LT(relativeError(g, fd), kGradientRelTol) << "clearance " << clearance;
    }
  }
}

TEST(OcclusionCost, ClearLineOfSightCostsNothingAndClearanceIsSkipped) {
  PrimitiveField field;  // ground only
  OcclusionCost cost(OcclusionCostConfig{1.0, 16, 1.0, kDt});
  Eigen::MatrixX3d actor(1, 3), q(1, 3);
  actor << 0, 0, 0.5;  // near the ground: only its first metre is below epsilon
  q << 0, 8, 6;
  EXPECT_EQ(cost.evaluate(q, actor, field), 0.0);
  // Without the clearance the ground under the actor counts.
  OcclusionCost no_clearance(OcclusionCostConfig{1.0, 16, 0.0, kDt});
  EXPECT_GT(no_clearance.evaluate(q, actor, field), 0.0);
  // A camera inside the clearance radius contributes nothing.
  q << 0, 0.5, 0.5;
  Eigen::MatrixX3d g;
  EXPECT_EQ(cost.evaluate(q, actor, field, &g), 0.0);
  EXPECT_EQ(g.norm(), 0.0);
}

TEST(OcclusionCost, MidpointRuleMatchesDefinition) {
  // One waypoint: J = dt * (L - c)/K * sum_j c_occ(a + u (c + (j+1/2)/K (L-c))).
  const PrimitiveField field = testField();
  const int k = 8;
  const double c = 1.0, eps = 1.0;
  OcclusionCost cost(OcclusionCostConfig{eps, k, c, kDt});
  Eigen::MatrixX3d actor(1, 3), q(1, 3);
  actor << 0, 0, 1;
  q << 2.5, 6, 3;
  const Eigen::Vector3d a = actor.row(0).transpose(), qq = q.row(0).transpose();
  const double len = (qq - a).norm();
  const Eigen::Vector3d u = (qq - a) / len;
  double sum = 0;
  for (int j = 0; j < k; ++j)
    sum += obstaclePointCost(field.distance(a + u * (c + (j + 0.5) / k * (len - c))), eps);
  const double expected = kDt * (len - c) / k * sum;
  ASSERT_GT(expected, 0);
  EXPECT_NEAR(cost.evaluate(q, actor, field), expected, 1e-12);
}

TEST(PlanningProblem, TotalGradientMatchesFiniteDifferences) {
  std::mt19937 rng(6);
  const PrimitiveField field = testField();
  PlannerConfig config;
  config.n = kN;
  PlanningProblem problem(config);
  Eigen::MatrixX4d actor = Eigen::MatrixX4d::Zero(kN, 4);
  for (int i = 0; i < kN; ++i) actor.row(i) << 0.1 * i, 0.0, 1.0, 0.0;
  const Eigen::MatrixX3d s = idealViewpoints(actor, ShotSpec{});
  problem.setData(Eigen::Vector3d(0, 2, 2), actor, s, field);
  const Eigen::MatrixX3d q = s + randomMatrix(rng, kN, -1.5, 1.5);
  Eigen::MatrixX3d g;
  CostTerms terms;
  const double v = problem.evaluate(q, &terms, &g);
  EXPECT_NEAR(v,
              terms.smooth + config.lambda_shot * terms.shot +
                  config.lambda_obstacle * terms.obstacle +
                  config.lambda_occlusion * terms.occlusion + config.lambda_speed * terms.speed,
              1e-9 * v);
  ASSERT_GT(terms.obstacle, 0);
  ASSERT_GT(terms.occlusion, 0);
  const auto fd =
      numericGradient([&](const Eigen::MatrixX3d& x) { return problem.evaluate(x); }, q, 1e-5);
  EXPECT_LT(relativeError(g, fd), kGradientRelTol);
}

}  // namespace
}  // namespace cinepilot::planning
