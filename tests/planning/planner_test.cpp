// TrajectoryPlanner behaviour: closed-form optimum, safety, occlusion, warm start, bad input.

#include <cmath>
#include <limits>
#include <cstdio>
#include <random>

#include <Eigen/Cholesky>
#include <gtest/gtest.h>

#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/planning/planning_problem.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"

namespace cinepilot::planning {
namespace {

constexpr double kActorZ = 1.0;  // actor centre height [m]

// A static actor at `p` facing +x, n + 1 poses.
ActorForecast staticActor(int n, const Eigen::Vector3d& p, double t0 = 0, double dt = 0.1) {
  ActorForecast f;
  f.t0 = t0;
  f.dt = dt;
  for (int i = 0; i <= n; ++i) f.poses.emplace_back(p.x(), p.y(), p.z(), 0.0);
  return f;
}

// An actor moving along +x at `speed` from x0 at time t0.
ActorForecast movingActor(int n, double t0, double speed, double dt = 0.1) {
  ActorForecast f;
  f.t0 = t0;
  f.dt = dt;
  for (int i = 0; i <= n; ++i) f.poses.emplace_back(speed * (t0 + i * dt), 0.0, kActorZ, 0.0);
  return f;
}

// Every point of the flown path q_0 -> q_1 -> ... -> q_n is outside all solids.
void expectPathClear(const PrimitiveField& field, const Eigen::Vector3d& start,
                     const Eigen::MatrixX3d& q) {
  Eigen::Vector3d prev = start;
  double min_d = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    const Eigen::Vector3d p = q.row(i).transpose();
    EXPECT_TRUE(field.segmentClear(prev, p)) << "segment " << i << " hits an obstacle";
    for (int k = 0; k <= 20; ++k) min_d = std::min(min_d, field.exactDistance(prev + (p - prev) * k / 20.0));
    prev = p;
  }
  EXPECT_GT(min_d, 0.0);
}

Eigen::MatrixX3d closedFormOptimum(PlanningProblem& problem) {
  const int n = problem.size();
  const PlannerConfig& c = problem.config();
  const Eigen::MatrixXd m =
      (Eigen::MatrixXd(problem.smoothness().matrixA()) +
       c.lambda_shot * Eigen::MatrixXd::Identity(n, n)) / (n - 1);
  return m.ldlt().solve(-problem.quadraticLinearTerm());
}

TEST(TrajectoryPlanner, DefaultConfigIsValidAndConstructs) {
  const PlannerConfig config;
  EXPECT_FALSE(config.validate().has_value()) << *config.validate();
  EXPECT_EQ(config.n, 100);
  EXPECT_DOUBLE_EQ(config.dt, 0.1);
  TrajectoryPlanner planner;
  EXPECT_EQ(planner.config().n, 100);
}

TEST(TrajectoryPlanner, ObstacleFreeReachesClosedFormOptimum) {
  PrimitiveField::Config fc;
  fc.ground_z = std::nullopt;  // empty space: only smooth + shot are active
  fc.truncation_m = 5;
  PrimitiveField empty(fc);
  empty.finalize();
  for (double eta : {1.0, 3.0}) {
    PlannerConfig config;
    config.n = 60;
    config.eta = eta;
    config.relative_tolerance = 1e-14;
    config.max_iterations = 200;
    TrajectoryPlanner planner(config);
    const Eigen::Vector3d start(-3, 4, 2);
    const ActorForecast forecast = movingActor(config.n, 0.0, 2.0);
    const PlanResult r = planner.plan(start, forecast, ShotSpec::preset("left"), empty);
    ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
    PlanInputs in;
    ASSERT_FALSE(planner.prepare(start, forecast, ShotSpec::preset("left"), empty, nullptr, &in));
    PlanningProblem problem(config);
    problem.setData(in.start, in.actor, in.viewpoints, empty);
    const Eigen::MatrixX3d q_star = closedFormOptimum(problem);
    EXPECT_LT((r.trajectory.waypoints - q_star).cwiseAbs().maxCoeff(), 1e-6) << "eta " << eta;
    EXPECT_EQ(r.cost.obstacle, 0.0);
    EXPECT_EQ(r.cost.occlusion, 0.0);
    if (eta == 1.0) {
      EXPECT_LE(r.iterations, 2);  // one Newton step on a quadratic
    }
  }
}

TEST(TrajectoryPlanner, CostNeverRisesAndResultIsConsistent) {
  PrimitiveField field;
  field.add(Cylinder{Eigen::Vector2d(3, 4), 0.5, 0, 10});
  field.finalize();
  PlannerConfig config;
  config.n = 50;
  TrajectoryPlanner planner(config);
  const Eigen::Vector3d start(0, 8, 3);
  const ActorForecast forecast = movingActor(config.n, 0.0, 1.5);
  const PlanResult r = planner.plan(start, forecast, ShotSpec::preset("left"), field);
  ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
  EXPECT_LE(r.cost.total, r.initial_cost.total);
  EXPECT_EQ(r.trajectory.size(), config.n);
  EXPECT_TRUE(r.trajectory.waypoints.allFinite());
  ASSERT_EQ(r.trajectory.yaw.size(), static_cast<size_t>(config.n));
  for (int i = 0; i < config.n; ++i) {
    const Eigen::Vector2d to_actor = forecast.poses[i + 1].head<2>() -
                                     r.trajectory.waypoints.row(i).head<2>().transpose();
    EXPECT_NEAR(r.trajectory.yaw[i], std::atan2(to_actor.y(), to_actor.x()), 1e-12);
  }
  EXPECT_GT(r.solve_ms, 0);
  // The reported cost is the cost of the returned trajectory.
  PlanInputs in;
  ASSERT_FALSE(planner.prepare(start, forecast, ShotSpec::preset("left"), field, nullptr, &in));
  PlanningProblem problem(config);
  problem.setData(in.start, in.actor, in.viewpoints, field);
  EXPECT_NEAR(problem.evaluate(r.trajectory.waypoints), r.cost.total, 1e-9 * r.cost.total);
}

TEST(TrajectoryPlanner, WallOfSpheresKeepsPositiveClearanceAlongSegments) {
  // Static actor; the left shot's ideal viewpoint is at y ~ 7.5; the drone starts at y = 20
  // behind a wall of unit spheres at y = 14, 1.25 m apart (no holes: the gap between four
  // neighbours is 0.88 m from each centre).
  PrimitiveField field;
  for (double x = -5; x <= 5; x += 1.25)
    for (double z = 0.5; z <= 7.5; z += 1.25) field.add(Sphere{Eigen::Vector3d(x, 14, z), 1.0});
  field.finalize();
  PlannerConfig config;
  TrajectoryPlanner planner(config);
  const Eigen::Vector3d start(0.5, 20, 3.5);
  const ActorForecast forecast = staticActor(config.n, Eigen::Vector3d(0, 0, kActorZ));
  const ShotSpec shot = ShotSpec::preset("left");

  // Without obstacles the optimum flies straight through the wall.
  PlanInputs in;
  ASSERT_FALSE(planner.prepare(start, forecast, shot, field, nullptr, &in));
  PlanningProblem problem(config);
  problem.setData(in.start, in.actor, in.viewpoints, field);
  const Eigen::MatrixX3d naive = closedFormOptimum(problem);
  bool naive_hits = false;
  Eigen::Vector3d prev = start;
  for (int i = 0; i < config.n; ++i) {
    naive_hits |= !field.segmentClear(prev, naive.row(i).transpose());
    prev = naive.row(i).transpose();
  }
  ASSERT_TRUE(naive_hits);

  const PlanResult r = planner.plan(start, forecast, shot, field);
  ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
  EXPECT_FALSE(r.start_in_collision);
  expectPathClear(field, start, r.trajectory.waypoints);
  EXPECT_GT(r.min_clearance_m, 0);
  EXPECT_TRUE(r.path_certified_clear);
}

TEST(TrajectoryPlanner, DoesNotThreadNarrowHolesInAWall) {
  // Unit spheres 1.5 m apart leave 6 cm holes between four neighbours. The default obstacle
  // weight goes around the wall; lambda_obstacle = 20 squeezes through a hole (printed, the
  // reason for the default of 50; see docs/planning.md).
  PrimitiveField field;
  for (double x = -4.5; x <= 4.5; x += 1.5)
    for (double z = 1; z <= 7; z += 1.5) field.add(Sphere{Eigen::Vector3d(x, 14, z), 1.0});
  field.finalize();
  const Eigen::Vector3d start(0.5, 20, 3.5);
  const ActorForecast forecast = staticActor(100, Eigen::Vector3d(0, 0, kActorZ));
  for (double lambda : {PlannerConfig{}.lambda_obstacle, 20.0}) {
    PlannerConfig config;
    config.lambda_obstacle = lambda;
    TrajectoryPlanner planner(config);
    const PlanResult r = planner.plan(start, forecast, ShotSpec::preset("left"), field);
    ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
    std::printf("lambda_obstacle %.0f: min clearance %.3f m, certified %d\n", lambda,
                r.min_clearance_m, r.path_certified_clear);
    if (lambda == PlannerConfig{}.lambda_obstacle) {
      EXPECT_GT(r.min_clearance_m, 0.5);
      EXPECT_TRUE(r.path_certified_clear);
      expectPathClear(field, start, r.trajectory.waypoints);
    }
  }
}

TEST(TrajectoryPlanner, AvoidsOcclusionByAColumn) {
  // A column on the line of sight between the actor and its ideal (left) viewpoint.
  PrimitiveField field;
  field.add(Cylinder{Eigen::Vector2d(0.1, 4), 0.3, 0, 12});  // slightly off the symmetry plane
  field.finalize();
  PlannerConfig config;
  TrajectoryPlanner planner(config);
  const Eigen::Vector3d actor(0, 0, kActorZ);
  const ShotSpec shot = ShotSpec::preset("left");
  const Eigen::Vector3d ideal = shot.idealViewpoint(actor, 0.0);
  const ActorForecast forecast = staticActor(config.n, actor);
  ASSERT_FALSE(field.segmentClear(actor, ideal));

  const PlanResult r = planner.plan(ideal, forecast, shot, field);
  ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
  std::printf("occlusion: %d it, occ %.4f -> %.4f, shot %.4f\n", r.iterations,
              r.initial_cost.occlusion, r.cost.occlusion, r.cost.shot);
  EXPECT_LT(r.cost.occlusion, r.initial_cost.occlusion);
  // After the first two seconds (the drone starts at the occluded ideal viewpoint) every
  // waypoint sees the actor, where the initial guess (hover at the start) did not.
  const int settle = 20;
  for (int i = settle; i < config.n; ++i) {
    EXPECT_TRUE(field.segmentClear(actor, r.trajectory.waypoints.row(i).transpose()))
        << "waypoint " << i << " is occluded";
  }
  expectPathClear(field, ideal, r.trajectory.waypoints);
}

// A re-planning sequence in a small forest: plan, advance 0.2 s along the plan, re-plan.
TEST(TrajectoryPlanner, WarmStartNeedsFewerIterationsThanColdStart) {
  PrimitiveField::Config fc;
  fc.truncation_m = 5;
  PrimitiveField field(fc);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ux(-5, 40), uy(-12, 12);
  for (int k = 0; k < 40; ++k) {
    const Eigen::Vector2d c(ux(rng), uy(rng));
    if (std::abs(c.y()) < 2.5) continue;  // keep the actor's track clear
    field.add(Cylinder{c, 0.35, 0, 8});
    field.add(Sphere{Eigen::Vector3d(c.x(), c.y(), 8), 2.0});
  }
  field.finalize();
  PlannerConfig config;
  TrajectoryPlanner warm_planner(config), cold_planner(config);
  const ShotSpec shot = ShotSpec::preset("left");
  const double speed = 2.5, replan_dt = 0.2;
  Eigen::Vector3d start = shot.idealViewpoint(Eigen::Vector3d(0, 0, kActorZ), 0.0);
  PlanResult previous = warm_planner.plan(start, movingActor(config.n, 0.0, speed), shot, field);
  ASSERT_NE(previous.status, PlanStatus::InvalidInput) << previous.message;
  int warm_total = 0, cold_total = 0;
  for (int step = 1; step <= 5; ++step) {
    const double t0 = step * replan_dt;
    start = previous.trajectory.waypoints.row(1).transpose();  // flown for 0.2 s
    const ActorForecast forecast = movingActor(config.n, t0, speed);
    const PlanResult warm = warm_planner.plan(start, forecast, shot, field, &previous.trajectory);
    const PlanResult cold = cold_planner.plan(start, forecast, shot, field);
    ASSERT_NE(warm.status, PlanStatus::InvalidInput) << warm.message;
    ASSERT_NE(cold.status, PlanStatus::InvalidInput) << cold.message;
    EXPECT_TRUE(warm.warm_started);
    EXPECT_FALSE(cold.warm_started);
    if (step == 1) {
      EXPECT_LT(warm.iterations, cold.iterations);
    }
    std::printf("step %d warm %d it (%s, J=%.4f) cold %d it (J=%.4f)\n", step, warm.iterations,
                warm.status == PlanStatus::Converged ? "conv" : "cap", warm.cost.total,
                cold.iterations, cold.cost.total);
    warm_total += warm.iterations;
    cold_total += cold.iterations;
    previous = warm;
  }
  EXPECT_LT(warm_total, cold_total);
}

TEST(TrajectoryPlanner, WarmStartIsShiftedInTimeAndExtrapolated) {
  PrimitiveField field;
  field.finalize();
  PlannerConfig config;
  config.n = 10;
  TrajectoryPlanner planner(config);
  // Previous plan: a straight line at constant velocity v from p0 at t0 = 0.
  const Eigen::Vector3d p0(1, 2, 3), v(2, -1, 0.5);
  Trajectory previous;
  previous.t0 = 0;
  previous.dt = 0.1;
  previous.waypoints.resize(config.n, 3);
  for (int i = 1; i <= config.n; ++i) previous.waypoints.row(i - 1) = (p0 + v * 0.1 * i).transpose();
  const double t0 = 0.25;  // not a multiple of dt
  const Eigen::Vector3d start = p0 + v * t0;
  PlanInputs in;
  ASSERT_FALSE(planner.prepare(start, staticActor(config.n, Eigen::Vector3d(0, 0, 1), t0), ShotSpec{},
                               field, &previous, &in));
  ASSERT_TRUE(in.warm_started);
  for (int i = 1; i <= config.n; ++i) {
    const Eigen::Vector3d expected = p0 + v * (t0 + 0.1 * i);  // last 3 are extrapolated
    EXPECT_LT((in.initial_guess.row(i - 1).transpose() - expected).norm(), 1e-9) << i;
  }
  // A coarser previous plan (dt 0.3) and a start off its line: the first new waypoints
  // interpolate between the new start and the first old waypoint after t0 (t = 0.6); past
  // the last one (t = 1.2) they are extrapolated.
  Trajectory coarse;
  coarse.t0 = 0;
  coarse.dt = 0.3;
  coarse.waypoints.resize(4, 3);
  for (int i = 1; i <= 4; ++i) coarse.waypoints.row(i - 1) = (p0 + v * 0.3 * i).transpose();
  const double t0c = 0.35;  // the first old waypoint (t = 0.3) is already in the past
  const Eigen::Vector3d offset_start = p0 + v * t0c + Eigen::Vector3d(0, 1, 0);
  ASSERT_FALSE(planner.prepare(offset_start,
                               staticActor(config.n, Eigen::Vector3d(0, 0, 1), t0c), ShotSpec{},
                               field, &coarse, &in));
  ASSERT_TRUE(in.warm_started);
  for (int i = 1; i <= config.n; ++i) {
    const double t = t0c + 0.1 * i;
    Eigen::Vector3d expected = p0 + v * t;
    if (t < 0.6) expected += Eigen::Vector3d(0, 1, 0) * (0.6 - t) / (0.6 - t0c);
    EXPECT_LT((in.initial_guess.row(i - 1).transpose() - expected).norm(), 1e-9) << i;
  }

  // Too old or from the future: cold start (hover).
  previous.t0 = -10;
  ASSERT_FALSE(planner.prepare(start, staticActor(config.n, Eigen::Vector3d(0, 0, 1), t0), ShotSpec{},
                               field, &previous, &in));
  EXPECT_FALSE(in.warm_started);
  EXPECT_LT((in.initial_guess.row(config.n - 1).transpose() - start).norm(), 1e-12);
}

TEST(TrajectoryPlanner, ResamplesAForecastWithADifferentDt) {
  PrimitiveField field;
  field.finalize();
  PlannerConfig config;
  config.n = 10;
  TrajectoryPlanner planner(config);
  // 11 poses at dt = 0.05 cover only half the horizon: the rest is constant velocity.
  ActorForecast f;
  f.t0 = 1.0;
  f.dt = 0.05;
  for (int i = 0; i <= config.n; ++i) f.poses.emplace_back(3.0 * i * f.dt, 1.0, kActorZ, 0.2);
  PlanInputs in;
  ASSERT_FALSE(planner.prepare(Eigen::Vector3d(0, 8, 3), f, ShotSpec{}, field, nullptr, &in));
  for (int i = 1; i <= config.n; ++i) {
    EXPECT_NEAR(in.actor(i - 1, 0), 3.0 * i * config.dt, 1e-9);
    EXPECT_NEAR(in.actor(i - 1, 1), 1.0, 1e-12);
    EXPECT_NEAR(in.actor(i - 1, 3), 0.2, 1e-12);
  }
}

// A field that is unmapped (-5 m, zero gradient) outside |x|,|y| < 50.
class BoundedField final : public SignedDistanceField {
 public:
  double distance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) const override {
    if (std::abs(p.x()) > 50 || std::abs(p.y()) > 50) {
      if (gradient) gradient->setZero();
      return -5;
    }
    return inner_.distance(p, gradient);
  }
  PrimitiveField inner_;
};

TEST(TrajectoryPlanner, BadInputIsRejectedWithAMessage) {
  PlannerConfig config;
  config.n = 20;
  TrajectoryPlanner planner(config);
  BoundedField field;
  field.inner_.finalize();
  const Eigen::Vector3d start(0, 8, 3);
  const ShotSpec shot;
  auto expect_invalid = [&](const PlanResult& r, const std::string& what) {
    EXPECT_EQ(r.status, PlanStatus::InvalidInput) << what;
    EXPECT_FALSE(r.message.empty()) << what;
    EXPECT_EQ(r.trajectory.waypoints.rows(), 0) << what;
    EXPECT_TRUE(r.trajectory.waypoints.allFinite()) << what;
  };
  const ActorForecast good = staticActor(config.n, Eigen::Vector3d(0, 0, 1));
  ASSERT_NE(planner.plan(start, good, shot, field).status, PlanStatus::InvalidInput);

  ActorForecast nan_pose = good;
  nan_pose.poses[7].y() = std::nan("");
  expect_invalid(planner.plan(start, nan_pose, shot, field), "NaN pose");
  ActorForecast empty = good;
  empty.poses.clear();
  expect_invalid(planner.plan(start, empty, shot, field), "empty");
  ActorForecast short_forecast = good;
  short_forecast.poses.pop_back();
  expect_invalid(planner.plan(start, short_forecast, shot, field), "short");
  ActorForecast zero_dt = good;
  zero_dt.dt = 0;
  expect_invalid(planner.plan(start, zero_dt, shot, field), "dt = 0");
  zero_dt.dt = -0.1;
  expect_invalid(planner.plan(start, zero_dt, shot, field), "dt < 0");
  ActorForecast bad_cov = good;
  bad_cov.position_covariance.resize(3, Eigen::Matrix3d::Identity());
  expect_invalid(planner.plan(start, bad_cov, shot, field), "covariance count");
  expect_invalid(planner.plan(Eigen::Vector3d(std::nan(""), 0, 0), good, shot, field), "NaN start");
  expect_invalid(planner.plan(Eigen::Vector3d(80, 0, 3), good, shot, field), "outside map");
  ShotSpec bad_shot;
  bad_shot.rho = std::numeric_limits<double>::infinity();
  expect_invalid(planner.plan(start, good, bad_shot, field), "bad shot");

  // A broken warm start is ignored, not fatal.
  Trajectory broken;
  broken.waypoints = Eigen::MatrixX3d::Constant(5, 3, std::nan(""));
  const PlanResult r = planner.plan(start, good, shot, field, &broken);
  EXPECT_NE(r.status, PlanStatus::InvalidInput);
  EXPECT_FALSE(r.warm_started);
  EXPECT_TRUE(r.trajectory.waypoints.allFinite());

  PlannerConfig bad = config;
  bad.dt = 0;
  EXPECT_THROW(TrajectoryPlanner{bad}, std::invalid_argument);
}

TEST(TrajectoryPlanner, StartInsideAnObstacleEscapesAndIsFlagged) {
  PrimitiveField field;
  field.add(Sphere{Eigen::Vector3d(0, 8, 3), 1.5});
  field.finalize();
  PlannerConfig config;
  TrajectoryPlanner planner(config);
  const Eigen::Vector3d start(0.3, 8.2, 3.1);  // inside the sphere
  const PlanResult r =
      planner.plan(start, staticActor(config.n, Eigen::Vector3d(0, 0, 1)), ShotSpec{}, field);
  ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
  EXPECT_TRUE(r.start_in_collision);
  EXPECT_FALSE(r.path_certified_clear);
  EXPECT_FALSE(r.message.empty());
  EXPECT_TRUE(r.trajectory.waypoints.allFinite());
  // It gets out: the second half of the path is clear of the sphere.
  for (int i = config.n / 2; i < config.n; ++i)
    EXPECT_GT(field.exactDistance(r.trajectory.waypoints.row(i).transpose()), 0) << i;
}

TEST(TrajectoryPlanner, SetConfigKeepsWorking) {
  PrimitiveField field;
  field.finalize();
  TrajectoryPlanner planner;
  PlannerConfig c = planner.config();
  c.lambda_obstacle = 5;  // same metric: factor kept
  planner.setConfig(c);
  c.n = 30;  // new metric: re-factored
  planner.setConfig(c);
  const PlanResult r =
      planner.plan(Eigen::Vector3d(0, 8, 3), staticActor(30, Eigen::Vector3d(0, 0, 1)), ShotSpec{}, field);
  EXPECT_NE(r.status, PlanStatus::InvalidInput) << r.message;
  EXPECT_EQ(r.trajectory.size(), 30);
  c.eta = -1;
  EXPECT_THROW(planner.setConfig(c), std::invalid_argument);
}

}  // namespace
}  // namespace cinepilot::planning
