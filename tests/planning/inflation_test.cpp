// The obstacle inflation: the clearance a plan keeps beyond the map's zero level, which the
// runtime sets to cover the drone's radius and the online map's 1 m discretisation.
#include <gtest/gtest.h>

#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/planning/obstacle.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"

namespace cinepilot::planning {
namespace {

constexpr double kActorZ = 1.0;

ActorForecast walkingActor(int n) {
  ActorForecast f;
  f.t0 = 0;
  f.dt = 0.1;
  for (int i = 0; i <= n; ++i) f.poses.emplace_back(1.5 * i * f.dt, 0.0, kActorZ, 0.0);
  return f;
}

// A column of trunks along the left shot's ideal path (y ~ 7.5).
PrimitiveField trunks() {
  PrimitiveField field;
  for (double x = 2; x <= 14; x += 4) field.add(Cylinder{Eigen::Vector2d(x, 7.6), 0.3, 0, 12});
  field.finalize();
  return field;
}

double minClearanceAlong(const PrimitiveField& field, const Eigen::Vector3d& start,
                         const Eigen::MatrixX3d& Q) {
  double best = 1e9;
  Eigen::Vector3d prev = start;
  for (Eigen::Index i = 0; i < Q.rows(); ++i) {
    for (int k = 0; k <= 10; ++k) {
      const Eigen::Vector3d p = prev + (Q.row(i).transpose() - prev) * (k / 10.0);
      best = std::min(best, field.exactDistance(p));
    }
    prev = Q.row(i).transpose();
  }
  return best;
}

TEST(ObstacleInflation, KeepsTheInflatedClearance) {
  const PrimitiveField field = trunks();
  const Eigen::Vector3d start(0, 10, 3.5);
  PlannerConfig plain;
  PlannerConfig inflated;
  inflated.obstacle_inflation_m = 1.2;
  ASSERT_FALSE(inflated.validate().has_value());
  TrajectoryPlanner a(plain), b(inflated);
  const ActorForecast f = walkingActor(plain.n);
  const PlanResult ra = a.plan(start, f, ShotSpec::preset("left"), field);
  const PlanResult rb = b.plan(start, f, ShotSpec::preset("left"), field);
  ASSERT_NE(ra.status, PlanStatus::InvalidInput) << ra.message;
  ASSERT_NE(rb.status, PlanStatus::InvalidInput) << rb.message;
  ASSERT_TRUE(rb.path_certified_clear);
  const double ca = minClearanceAlong(field, start, ra.trajectory.waypoints);
  const double cb = minClearanceAlong(field, start, rb.trajectory.waypoints);
  // Certified with inflation: the sampled path keeps >= inflation (the exact field equals the
  // analytic one here, so only the samples between certification points can dip, by little).
  EXPECT_GT(cb, 1.2 - 0.1);
  EXPECT_GT(cb, ca);
}

TEST(ObstacleInflation, CostStartsEarlierAndCertificationKeepsTheZeroLevel) {
  PrimitiveField field;
  field.add(Sphere{Eigen::Vector3d(5, 0, 3), 1.0});
  field.finalize();
  ObstacleCost inflated(ObstacleCostConfig{2.0, 2, 0.1, 1.0});
  ObstacleCost plain(ObstacleCostConfig{2.0, 2, 0.1, 0.0});
  // A straight pass 3.5 m from the sphere's centre: 2.5 m clearance, beyond epsilon = 2 m but
  // within epsilon + inflation.
  Eigen::MatrixX3d Q(10, 3);
  for (int i = 0; i < 10; ++i) Q.row(i) << i + 1.0, 3.5, 3;
  const Eigen::Vector3d q0(0, 3.5, 3);
  EXPECT_EQ(plain.evaluate(Q, q0, field), 0.0);
  EXPECT_GT(inflated.evaluate(Q, q0, field), 0.0);
  EXPECT_TRUE(inflated.pathCertifiedClear(Q, q0, field));
  EXPECT_THROW(ObstacleCost(ObstacleCostConfig{2.0, 2, 0.1, -1.0}), std::invalid_argument);
}

}  // namespace
}  // namespace cinepilot::planning
