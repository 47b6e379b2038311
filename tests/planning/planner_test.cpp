// TrajectoryPlanner behaviour: closed-form optimum, safety, occlusion, warm start, bad input.

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Cholesky>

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

// A field with one small sphere far from everything the tests fly through ("something, out of
// the way": the planner wants a map; these tests want it empty).
PrimitiveField openField(const Eigen::Vector3d& sphere_centre = Eigen::Vector3d(-30, -30, 3)) {
  PrimitiveField field;
  field.add(Sphere{sphere_centre, 0.5});
  field.finalize();
  return field;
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
    for (int k = 0; k <= 20; ++k)
      min_d = std::min(min_d, field.exactDistance(prev + (p - prev) * k / 20.0));
    prev = p;
  }
  EXPECT_GT(min_d, 0.0);
}

Eigen::MatrixX3d closedFormOptimum(PlanningProblem& problem) {
  const int n = problem.size();
  const PlannerConfig& c = problem.config();
  const Eigen::MatrixXd m = (Eigen::MatrixXd(problem.smoothness().matrixA()) +
                             c.lambda_shot * Eigen::MatrixXd::Identity(n, n)) /
                            (n - 1);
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
      // From the hover start alone, one Newton step on a quadratic (the default cold start
      // also probes the other starts, whose steps `iterations` counts too).
      PlannerConfig single = config;
      single.cold_starts = {ColdStart::Hover};
      single.polish_iterations = 0;
      TrajectoryPlanner single_planner(single);
      const PlanResult rs = single_planner.plan(start, forecast, ShotSpec::preset("left"), empty);
      EXPECT_LE(rs.iterations, 2);
      EXPECT_LT((rs.trajectory.waypoints - q_star).cwiseAbs().maxCoeff(), 1e-6);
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
    const Eigen::Vector2d to_actor =
        forecast.poses[i + 1].head<2>() - r.trajectory.waypoints.row(i).head<2>().transpose();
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

// Unit spheres 1.5 m apart in the plane y = 14: 6 cm holes between four neighbours.
PrimitiveField wallWithHoles() {
  PrimitiveField field;
  for (double x = -4.5; x <= 4.5; x += 1.5)
    for (double z = 1; z <= 7; z += 1.5) field.add(Sphere{Eigen::Vector3d(x, 14, z), 1.0});
  field.finalize();
  return field;
}

TEST(TrajectoryPlanner, DoesNotThreadNarrowHolesInAWall) {
  // Unit spheres 1.5 m apart leave 6 cm holes between four neighbours. The default obstacle
  // weight goes around the wall; lambda_obstacle = 20 squeezes through a hole (printed: 0.058 m,
  // not certified; with the speed-limit cost on, the penalty escalation does not push it out,
  // see TrajectoryPlannerEscalation below). The hole is the reason for the default of 50
  // (docs/planning.md).
  const PrimitiveField field = wallWithHoles();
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
  for (int i = 1; i <= config.n; ++i)
    previous.waypoints.row(i - 1) = (p0 + v * 0.1 * i).transpose();
  const double t0 = 0.25;  // not a multiple of dt
  const Eigen::Vector3d start = p0 + v * t0;
  PlanInputs in;
  ASSERT_FALSE(planner.prepare(start, staticActor(config.n, Eigen::Vector3d(0, 0, 1), t0),
                               ShotSpec{}, field, &previous, &in));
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
  ASSERT_FALSE(planner.prepare(offset_start, staticActor(config.n, Eigen::Vector3d(0, 0, 1), t0c),
                               ShotSpec{}, field, &coarse, &in));
  ASSERT_TRUE(in.warm_started);
  for (int i = 1; i <= config.n; ++i) {
    const double t = t0c + 0.1 * i;
    Eigen::Vector3d expected = p0 + v * t;
    if (t < 0.6) expected += Eigen::Vector3d(0, 1, 0) * (0.6 - t) / (0.6 - t0c);
    EXPECT_LT((in.initial_guess.row(i - 1).transpose() - expected).norm(), 1e-9) << i;
  }

  // Too old or from the future: cold start (hover).
  previous.t0 = -10;
  ASSERT_FALSE(planner.prepare(start, staticActor(config.n, Eigen::Vector3d(0, 0, 1), t0),
                               ShotSpec{}, field, &previous, &in));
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
  const PlanResult r = planner.plan(Eigen::Vector3d(0, 8, 3),
                                    staticActor(30, Eigen::Vector3d(0, 0, 1)), ShotSpec{}, field);
  EXPECT_NE(r.status, PlanStatus::InvalidInput) << r.message;
  EXPECT_EQ(r.trajectory.size(), 30);
  c.eta = -1;
  EXPECT_THROW(planner.setConfig(c), std::invalid_argument);
}

}  // namespace
}  // namespace cinepilot::planning

namespace cinepilot::planning {
namespace {

// A long reference optimisation: every named cold start plus lateral and vertical detours of
// the ideal path, each run to a tight convergence (covariant descent, then a long L-BFGS
// polish), the lowest cost kept.
double referenceCost(const PlannerConfig& base, const Eigen::Vector3d& start,
                     const ActorForecast& forecast, const ShotSpec& shot,
                     const SignedDistanceField& field) {
  PlannerConfig c = base;
  c.max_iterations = 2000;
  c.relative_tolerance = 1e-9;
  c.polish_iterations = 5000;
  c.polish_relative_tolerance = 1e-12;
  c.cold_start_probe_iterations = c.max_iterations;
  c.cold_starts = {ColdStart::Hover, ColdStart::QuadraticOptimum, ColdStart::StraightLine,
                   ColdStart::BlendedIdealPath};
  TrajectoryPlanner planner(c);
  double best = planner.plan(start, forecast, shot, field).cost.total;
  // Detours: the blended ideal path pushed sideways / up by a bump of height h (sin profile),
  // given as a warm start (a previous plan at the same t0) and polished.
  c.polish_warm_starts = true;
  c.restart_from_quadratic_optimum = false;
  planner.setConfig(c);
  PlanInputs in;
  EXPECT_FALSE(planner.prepare(start, forecast, shot, field, nullptr, &in));
  const int n = c.n;
  for (const Eigen::Vector3d& dir :
       {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(0, 1, 0),
        Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(0, 0, 1)}) {
    for (double h : {2.0, 4.0, 8.0}) {
      Trajectory guess;
      guess.t0 = forecast.t0;
      guess.dt = c.dt;
      guess.waypoints.resize(n, 3);
      for (int i = 1; i <= n; ++i) {
        const double w = static_cast<double>(i) / n;
        guess.waypoints.row(i - 1) = in.viewpoints.row(i - 1) +
                                     (1 - w) * (start.transpose() - in.viewpoints.row(0)) +
                                     h * std::sin(M_PI * w) * dir.transpose();
      }
      const PlanResult r = planner.plan(start, forecast, shot, field, &guess);
      EXPECT_TRUE(r.warm_started);
      best = std::min(best, r.cost.total);
    }
  }
  return best;
}

// A tree (trunk and canopy) between the drone and the shot's ideal path: descending from the
// hover start alone (the original cold start) stops against the canopy at about twice the
// reference cost; the multi-start cold start goes round it.
TEST(TrajectoryPlannerColdStart, MultiStartReachesTheReferenceWhereHoverStops) {
  PrimitiveField::Config fc;
  fc.truncation_m = 5;
  PrimitiveField field(fc);
  field.add(Cylinder{Eigen::Vector2d(2, 11), 0.4, 0, 10});
  field.add(Sphere{Eigen::Vector3d(2, 11, 6), 3.5});
  field.finalize();
  const ShotSpec shot = ShotSpec::preset("left");
  const Eigen::Vector3d start(0, 14, 3.5);
  // The 2 % bar was set with the start's velocity free; planning from rest
  // (start_velocity_continuity) is another cost with its own landscape: there the bar is
  // "clearly out of the hover start's minimum and within 5 % of the reference" (measured
  // 24 Dec: hover-only 46.4, multi-start 34.9, reference 33.8).
  for (const bool from_rest : {false, true}) {
    PlannerConfig config;
    config.n = 50;
    config.start_velocity_continuity = from_rest;
    const ActorForecast forecast = movingActor(config.n, 0.0, 1.5);
    PlannerConfig single = config;
    single.cold_starts = {ColdStart::Hover};
    single.polish_iterations = 0;
    TrajectoryPlanner single_planner(single), planner(config);
    const PlanResult hover = single_planner.plan(start, forecast, shot, field);
    const PlanResult multi = planner.plan(start, forecast, shot, field);
    ASSERT_NE(hover.status, PlanStatus::InvalidInput) << hover.message;
    ASSERT_NE(multi.status, PlanStatus::InvalidInput) << multi.message;
    const double reference = referenceCost(config, start, forecast, shot, field);
    std::printf("tree (%s): hover-only %.4f, multi-start %.4f (%s, %d+%d it), reference %.4f\n",
                from_rest ? "from rest" : "free start velocity", hover.cost.total, multi.cost.total,
                coldStartName(multi.cold_start).c_str(), multi.iterations, multi.polish_iterations,
                reference);
    EXPECT_GT(hover.cost.total, 1.1 * reference);  // the single start really is stuck
    EXPECT_LE(multi.cost.total, (from_rest ? 1.05 : 1.02) * reference);
    EXPECT_TRUE(multi.path_certified_clear);
  }
}

}  // namespace
}  // namespace cinepilot::planning

namespace cinepilot::planning {
namespace {

bool bitwiseEqual(const PlanResult& a, const PlanResult& b) {
  return a.trajectory.waypoints.rows() == b.trajectory.waypoints.rows() &&
         std::memcmp(a.trajectory.waypoints.data(), b.trajectory.waypoints.data(),
                     sizeof(double) * static_cast<size_t>(a.trajectory.waypoints.size())) == 0 &&
         std::memcmp(&a.cost.total, &b.cost.total, sizeof(double)) == 0 &&
         a.iterations == b.iterations && a.polish_iterations == b.polish_iterations &&
         a.cost_evaluations == b.cost_evaluations && a.cold_start == b.cold_start;
}

// Same input, same output bit for bit: from a fresh planner, from the same planner again, and
// after the planner has solved an unrelated problem (scratch buffers, L-BFGS memory and the
// cached factor carry nothing over between calls).
TEST(TrajectoryPlannerColdStart, IsDeterministicBitForBit) {
  PrimitiveField::Config fc;
  fc.truncation_m = 5;
  PrimitiveField field(fc);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(-5, 30), uy(-12, 12);
  for (int k = 0; k < 30; ++k) {
    const Eigen::Vector2d c(ux(rng), uy(rng));
    if (std::abs(c.y()) < 2.5) continue;
    field.add(Cylinder{c, 0.35, 0, 8});
    field.add(Sphere{Eigen::Vector3d(c.x(), c.y(), 8), 2.0});
  }
  field.finalize();
  PlannerConfig config;
  config.n = 60;
  const ShotSpec shot = ShotSpec::preset("left");
  const Eigen::Vector3d start(1, 11, 4);
  const ActorForecast forecast = movingActor(config.n, 0.0, 2.5);
  TrajectoryPlanner first(config), second(config);
  const PlanResult a = first.plan(start, forecast, shot, field);
  ASSERT_NE(a.status, PlanStatus::InvalidInput) << a.message;
  const PlanResult b = first.plan(start, forecast, shot, field);
  // An unrelated problem (and a warm one) in between.
  const PlanResult other = first.plan(Eigen::Vector3d(10, -9, 3), movingActor(config.n, 3.0, 4.0),
                                      ShotSpec::preset("back"), field);
  first.plan(Eigen::Vector3d(10, -9, 3), movingActor(config.n, 3.1, 4.0), ShotSpec::preset("back"),
             field, &other.trajectory);
  const PlanResult c = first.plan(start, forecast, shot, field);
  const PlanResult d = second.plan(start, forecast, shot, field);
  EXPECT_TRUE(bitwiseEqual(a, b));
  EXPECT_TRUE(bitwiseEqual(a, c));
  EXPECT_TRUE(bitwiseEqual(a, d));
  EXPECT_GT(a.polish_iterations, 0);  // the polish ran, so its state was exercised
}

// The polish only ever lowers the cost: each cold start's descent, then L-BFGS from the same
// point, never ends above the descent's result and ends nearer a stationary point.
TEST(TrajectoryPlannerColdStart, PolishNeverRaisesTheCostAndReducesTheGradient) {
  PrimitiveField::Config fc;
  fc.truncation_m = 5;
  PrimitiveField field(fc);
  field.add(Cylinder{Eigen::Vector2d(3, 6), 0.5, 0, 10});
  field.add(Sphere{Eigen::Vector3d(3, 6, 8), 2.5});
  field.add(Cylinder{Eigen::Vector2d(9, 9), 0.4, 0, 10});
  field.finalize();
  const ShotSpec shot = ShotSpec::preset("left");
  for (const ColdStart kind : {ColdStart::Hover, ColdStart::QuadraticOptimum,
                               ColdStart::StraightLine, ColdStart::BlendedIdealPath}) {
    PlannerConfig plain;
    plain.n = 40;
    plain.cold_starts = {kind};
    plain.polish_iterations = 0;
    PlannerConfig polished = plain;
    polished.polish_iterations = 200;
    TrajectoryPlanner p0(plain), p1(polished);
    const Eigen::Vector3d start(0, 12, 3);
    const ActorForecast forecast = movingActor(plain.n, 0.0, 2.0);
    const PlanResult r0 = p0.plan(start, forecast, shot, field);
    const PlanResult r1 = p1.plan(start, forecast, shot, field);
    ASSERT_NE(r1.status, PlanStatus::InvalidInput) << r1.message;
    EXPECT_LE(r1.cost.total, r0.cost.total) << coldStartName(kind);
    // Gradient norms at both results.
    PlanInputs in;
    ASSERT_FALSE(p0.prepare(start, forecast, shot, field, nullptr, &in));
    PlanningProblem problem(plain);
    problem.setData(in.start, in.actor, in.viewpoints, field);
    Eigen::MatrixX3d g0, g1;
    problem.evaluate(r0.trajectory.waypoints, nullptr, &g0);
    problem.evaluate(r1.trajectory.waypoints, nullptr, &g1);
    std::printf("%s: descent J %.6f |g| %.2e, polished J %.6f |g| %.2e (%d L-BFGS steps)\n",
                coldStartName(kind).c_str(), r0.cost.total, g0.norm(), r1.cost.total, g1.norm(),
                r1.polish_iterations);
    EXPECT_LT(g1.norm(), g0.norm()) << coldStartName(kind);
    // The trace never rises inside one descent-plus-polish run from a single start.
    for (size_t k = 1; k < r1.cost_trace.size(); ++k)
      EXPECT_LE(r1.cost_trace[k].cost, r1.cost_trace[k - 1].cost) << k;
  }
}

}  // namespace
}  // namespace cinepilot::planning

namespace cinepilot::planning {
namespace {

// The drone hovers 40 m behind its viewpoint (an actor that rode on while it was held). With
// the start velocity free the optimum begins at a speed no vehicle at rest has (its first
// waypoint far ahead, the segment to it crossing whatever lies between); from rest the plan
// accelerates. And a vehicle already moving keeps its velocity into the plan.
TEST(TrajectoryPlannerStartVelocity, PlansBeginAtTheVehiclesVelocity) {
  PrimitiveField::Config fc;
  fc.truncation_m = 5;
  PrimitiveField empty(fc);
  empty.finalize();
  const ShotSpec shot = ShotSpec::preset("left");
  const ActorForecast forecast = movingActor(100, 0.0, 7.0);
  const Eigen::Vector3d viewpoint0 = shot.idealViewpoint(Eigen::Vector3d(0, 0, kActorZ), 0.0);
  const Eigen::Vector3d behind = viewpoint0 - Eigen::Vector3d(40, 0, 0);
  auto firstSpeed = [&](bool continuity, const Eigen::Vector3d& v0) {
    PlannerConfig c;
    c.start_velocity_continuity = continuity;
    c.lambda_speed = 0;  // the speed-limit cost would cap the free start too (tested below)
    TrajectoryPlanner planner(c);
    const PlanResult r = planner.plan(behind, forecast, shot, empty, nullptr, v0);
    EXPECT_NE(r.status, PlanStatus::InvalidInput) << r.message;
    return Eigen::Vector3d((r.trajectory.waypoints.row(0).transpose() - behind) / c.dt);
  };
  const Eigen::Vector3d free_start = firstSpeed(false, Eigen::Vector3d::Zero());
  const Eigen::Vector3d from_rest = firstSpeed(true, Eigen::Vector3d::Zero());
  const Eigen::Vector3d moving = firstSpeed(true, Eigen::Vector3d(8, 0, 0));
  std::printf(
      "first-segment speed: free start %.2f m/s, from rest %.2f m/s, moving at 8 m/s "
      "%.2f m/s\n",
      free_start.norm(), from_rest.norm(), moving.norm());
  EXPECT_GT(free_start.norm(), 15.0);
  EXPECT_LT(from_rest.norm(), 3.0);
  EXPECT_NEAR(moving.x(), 8.0, 2.5);  // measured 9.55 (it accelerates: 40 m behind)
}

// An uncertified result is descended again with a heavier obstacle term. The wall of
// DoesNotThreadNarrowHolesInAWall with lambda_obstacle = 20: the plain descent squeezes
// through a 6 cm hole (the obstacle cost's slope is bounded while the shot cost's pull grows
// with the distance to the viewpoint); the escalation (x10, x100 from that result) goes round.
TEST(TrajectoryPlannerEscalation, AnUncertifiedPlanIsPushedOutOfTheObstacle) {
  const PrimitiveField field = wallWithHoles();
  const Eigen::Vector3d start(0.5, 20, 3.5);
  const ActorForecast forecast = staticActor(100, Eigen::Vector3d(0, 0, kActorZ));
  PlanResult plain, escalated;
  for (const int escalations : {0, 2}) {
    PlannerConfig config;
    config.lambda_obstacle = 20.0;
    // Without the speed-limit cost: with it the slower path stays in a hole's saddle, where
    // the field's gradient points along the path, and no weight pushes it out (docs/planning.md).
    config.lambda_speed = 0;
    config.obstacle_escalations = escalations;
    TrajectoryPlanner planner(config);
    const PlanResult r = planner.plan(start, forecast, ShotSpec::preset("left"), field);
    ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
    std::printf(
        "escalations %d: certified %d, min clearance %.3f m, escalations run %d, "
        "%d iterations\n",
        escalations, r.path_certified_clear, r.min_clearance_m, r.obstacle_escalations,
        r.iterations);
    (escalations == 0 ? plain : escalated) = r;
  }
  EXPECT_FALSE(plain.path_certified_clear);  // the case the escalation is for
  EXPECT_EQ(plain.obstacle_escalations, 0);
  EXPECT_TRUE(escalated.path_certified_clear);
  EXPECT_GE(escalated.obstacle_escalations, 1);
  expectPathClear(field, start, escalated.trajectory.waypoints);
}

// A certified plan is returned as it was: no escalation runs.
TEST(TrajectoryPlannerEscalation, CertifiedPlansAreNotEscalated) {
  PrimitiveField field;
  field.add(Sphere{Eigen::Vector3d(0, 30, 3), 1.0});
  field.finalize();
  PlannerConfig config;
  TrajectoryPlanner planner(config);
  config.obstacle_escalations = 0;
  TrajectoryPlanner without(config);
  const Eigen::Vector3d start(0.5, 8, 3.5);
  const ActorForecast forecast = staticActor(100, Eigen::Vector3d(0, 0, kActorZ));
  const PlanResult a = planner.plan(start, forecast, ShotSpec::preset("left"), field);
  const PlanResult b = without.plan(start, forecast, ShotSpec::preset("left"), field);
  ASSERT_TRUE(a.path_certified_clear);
  EXPECT_EQ(a.obstacle_escalations, 0);
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ((a.trajectory.waypoints - b.trajectory.waypoints).norm(), 0.0);
}

// A viewpoint 60 m away, from rest: without the speed-limit cost the plan asks for far more
// than the vehicle can fly; with it the segments stay near max_speed_mps (a soft limit).
TEST(TrajectoryPlannerSpeedLimit, AFarViewpointIsApproachedAtTheVehiclesSpeed) {
  const PrimitiveField field = openField();
  const Eigen::Vector3d start(0, 0, 4);
  const ActorForecast forecast = staticActor(100, Eigen::Vector3d(60, -8, kActorZ));
  double fastest[2] = {0, 0};
  for (const int on : {0, 1}) {
    PlannerConfig config;
    config.lambda_speed = on ? PlannerConfig{}.lambda_speed : 0.0;
    TrajectoryPlanner planner(config);
    const PlanResult r = planner.plan(start, forecast, ShotSpec::preset("left"), field);
    ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
    Eigen::Vector3d prev = start;
    for (int k = 0; k < config.n; ++k) {
      const Eigen::Vector3d p = r.trajectory.waypoints.row(k).transpose();
      fastest[on] = std::max(fastest[on], (p - prev).norm() / config.dt);
      prev = p;
    }
    std::printf("lambda_speed %.0f: fastest segment %.1f m/s, last waypoint x %.1f m\n",
                config.lambda_speed, fastest[on], r.trajectory.waypoints(config.n - 1, 0));
  }
  const double limit = PlannerConfig{}.max_speed_mps;
  EXPECT_GT(fastest[0], 1.5 * limit);  // the case the cost is for
  EXPECT_LT(fastest[1], 1.15 * limit);
}

TEST(TrajectoryPlannerStandoff, AShotAcrossTheActorGoesRoundIt) {
  // The drone is on the actor's right and the shot is on its left: the shortest way to the
  // viewpoint passes over the actor (0.3 m beside it). With the stand-off cost the plan goes
  // round at about min(actor_standoff_m, half the shot's 7.5 m) = 3.76 m.
  const PrimitiveField field = openField();
  const Eigen::Vector3d start(0.3, -7.5, 4);
  const ActorForecast forecast = staticActor(100, Eigen::Vector3d(0, 0, kActorZ));
  double closest[2] = {0, 0};
  for (const int on : {0, 1}) {
    PlannerConfig config;
    config.lambda_standoff = on ? PlannerConfig{}.lambda_standoff : 0.0;
    TrajectoryPlanner planner(config);
    const PlanResult r = planner.plan(start, forecast, ShotSpec::preset("left"), field);
    ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
    closest[on] = 1e9;
    for (int k = 0; k < config.n; ++k) {
      closest[on] = std::min(
          closest[on], std::hypot(r.trajectory.waypoints(k, 0), r.trajectory.waypoints(k, 1)));
    }
    const Eigen::RowVector3d last = r.trajectory.waypoints.row(config.n - 1);
    std::printf("lambda_standoff %.0f: closest horizontal approach %.2f m, end (%.1f, %.1f)\n",
                config.lambda_standoff, closest[on], last.x(), last.y());
    EXPECT_GT(last.y(), 6.0);  // it still gets to the shot
  }
  EXPECT_LT(closest[0], 1.0);  // the case the cost is for
  EXPECT_GT(closest[1], 3.0);
}

TEST(TrajectoryPlannerEscalation, ACertifiedPlanTooCloseToFlyIsEscalatedToo) {
  // A sphere 0.4 m under the obstacle-free path (radius 1, centre 1.4 m below waypoint 6, 0.6 s
  // ahead: inside the 1 s the check covers), a light obstacle weight (0.1): the plan bends a little
  // and passes the sphere closer than the follower's 1 m margin while certified (clear of the zero
  // level). The flight controller would refuse it (a poles_and_wires variant held 1.9 m from a pole
  // for 70 s). With escalate_below_clearance_m = 1 the planner escalates it as well.
  const Eigen::Vector3d start(0, 0, 4);
  const ActorForecast forecast = staticActor(100, Eigen::Vector3d(30, -8, kActorZ));
  PlannerConfig free_config;
  free_config.lambda_obstacle = 0;
  const PrimitiveField empty = openField(Eigen::Vector3d(-60, -60, 3));
  const PlanResult free_plan =
      TrajectoryPlanner(free_config).plan(start, forecast, ShotSpec::preset("left"), empty);
  const Eigen::Vector3d mid = free_plan.trajectory.waypoints.row(6).transpose();
  PrimitiveField field;
  field.add(Sphere{mid - Eigen::Vector3d(0, 0, 1.4), 1.0});
  field.finalize();
  double closest[2] = {0, 0};
  int escalations[2] = {0, 0};
  bool certified[2] = {false, false};
  for (const int on : {0, 1}) {
    PlannerConfig config;
    config.lambda_obstacle = 0.1;
    config.escalate_below_clearance_m = on ? 1.0 : 0.0;
    const PlanResult r =
        TrajectoryPlanner(config).plan(start, forecast, ShotSpec::preset("left"), field);
    ASSERT_NE(r.status, PlanStatus::InvalidInput) << r.message;
    closest[on] = 1e9;
    for (int k = 0; k <= 300; ++k) {  // the path, densely, after the start
      const double t = k / 300.0 * (config.n - 1);
      const int i = std::min(static_cast<int>(t), config.n - 2);
      const double f = t - i;
      const Eigen::Vector3d p = (1 - f) * r.trajectory.waypoints.row(i).transpose() +
                                f * r.trajectory.waypoints.row(i + 1).transpose();
      closest[on] = std::min(closest[on], field.distance(p));
    }
    escalations[on] = r.obstacle_escalations;
    certified[on] = r.path_certified_clear;
    std::printf("escalate_below_clearance_m %.0f: closest %.2f m, %d escalations, certified %d\n",
                config.escalate_below_clearance_m, closest[on], escalations[on], certified[on]);
  }
  EXPECT_TRUE(certified[0]);
  EXPECT_LT(closest[0], 1.0);  // the case: certified, and closer than the follower flies
  EXPECT_EQ(escalations[0], 0);
  EXPECT_TRUE(certified[1]);
  EXPECT_GE(escalations[1], 1);
  EXPECT_GT(closest[1], 1.0);

  // The same sphere under waypoint 30 (3 s ahead) is beyond escalate_clearance_horizon_s
  // (1 s): later plans deal with it, this one is not escalated.
  PrimitiveField far_field;
  far_field.add(Sphere{Eigen::Vector3d(free_plan.trajectory.waypoints.row(30).transpose()) -
                           Eigen::Vector3d(0, 0, 1.4),
                       1.0});
  far_field.finalize();
  PlannerConfig config;
  config.lambda_obstacle = 0.1;
  config.escalate_below_clearance_m = 1.0;
  const PlanResult far =
      TrajectoryPlanner(config).plan(start, forecast, ShotSpec::preset("left"), far_field);
  EXPECT_EQ(far.obstacle_escalations, 0);
  EXPECT_TRUE(far.path_certified_clear);

  // A clearance the escalation cannot reach (8 m from a sphere 1.4 m under the path, within
  // the first second): the escalated plans are tried and not kept, the plan is the usual one.
  PlannerConfig usual_config;
  usual_config.lambda_obstacle = 0.1;
  PlannerConfig beyond_config = usual_config;
  beyond_config.escalate_below_clearance_m = 8.0;
  const PlanResult usual =
      TrajectoryPlanner(usual_config).plan(start, forecast, ShotSpec::preset("left"), field);
  const PlanResult beyond =
      TrajectoryPlanner(beyond_config).plan(start, forecast, ShotSpec::preset("left"), field);
  EXPECT_GE(beyond.obstacle_escalations, 1);
  EXPECT_TRUE(beyond.path_certified_clear);
  EXPECT_NEAR((beyond.trajectory.waypoints - usual.trajectory.waypoints).cwiseAbs().maxCoeff(), 0,
              1e-12);
}

}  // namespace
}  // namespace cinepilot::planning
