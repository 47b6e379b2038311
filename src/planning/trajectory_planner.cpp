#include "cinepilot/planning/trajectory_planner.hpp"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "cholmod_solver.hpp"
#include "cinepilot/planning/planning_problem.hpp"
#include "cinepilot/planning/shot_quality.hpp"

namespace cinepilot::planning {
namespace {

bool finitePositive(double v) { return std::isfinite(v) && v > 0; }
bool finiteNonNegative(double v) { return std::isfinite(v) && v >= 0; }

std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double wrapPi(double a) {
  a = std::fmod(a + M_PI, 2 * M_PI);
  if (a < 0) a += 2 * M_PI;
  return a - M_PI;
}

// Actor pose at time t from a forecast with spacing fdt (poses[k] at t0 + k*fdt): linear in
// position, shortest arc in yaw, constant velocity (and constant yaw) past the last pose.
Eigen::Vector4d forecastAt(const ActorForecast& f, double t) {
  const int last = static_cast<int>(f.poses.size()) - 1;
  const double s = (t - f.t0) / f.dt;
  int k = static_cast<int>(std::floor(s));
  k = std::clamp(k, 0, std::max(last - 1, 0));
  if (last == 0) return f.poses[0];
  const double w = s - k;  // may exceed 1 past the end: linear extrapolation
  const Eigen::Vector4d& a = f.poses[k];
  const Eigen::Vector4d& b = f.poses[k + 1];
  Eigen::Vector4d p;
  p.head<3>() = a.head<3>() + w * (b.head<3>() - a.head<3>());
  const double wy = std::min(w, 1.0);
  p(3) = wrapPi(a(3) + wy * wrapPi(b(3) - a(3)));
  return p;
}

struct FactorKey {
  int n = 0;
  double dt = 0;
  std::array<double, 3> alpha{};
  double lambda_shot = 0;
  bool operator==(const FactorKey&) const = default;
};

FactorKey keyOf(const PlannerConfig& c) { return {c.n, c.dt, c.alpha, c.lambda_shot}; }

}  // namespace

std::optional<std::string> PlannerConfig::validate() const {
  if (n < 3) return "PlannerConfig.n must be >= 3, got " + std::to_string(n);
  if (!finitePositive(dt)) return "PlannerConfig.dt must be finite and > 0, got " + num(dt);
  for (int d = 0; d < 3; ++d)
    if (!finiteNonNegative(alpha[d]))
      return "PlannerConfig.alpha[" + std::to_string(d) + "] must be finite and >= 0, got " +
             num(alpha[d]);
  if (!finitePositive(lambda_shot))
    return "PlannerConfig.lambda_shot must be finite and > 0, got " + num(lambda_shot);
  if (!finiteNonNegative(lambda_obstacle))
    return "PlannerConfig.lambda_obstacle must be finite and >= 0, got " + num(lambda_obstacle);
  if (!finiteNonNegative(lambda_occlusion))
    return "PlannerConfig.lambda_occlusion must be finite and >= 0, got " + num(lambda_occlusion);
  if (!(obstacle_inflation_m >= 0) || !std::isfinite(obstacle_inflation_m))
    return "PlannerConfig.obstacle_inflation_m must be finite and >= 0, got " +
           num(obstacle_inflation_m);
  if (!finitePositive(epsilon_obstacle_m))
    return "PlannerConfig.epsilon_obstacle_m must be finite and > 0, got " +
           num(epsilon_obstacle_m);
  if (!finitePositive(epsilon_occlusion_m))
    return "PlannerConfig.epsilon_occlusion_m must be finite and > 0, got " +
           num(epsilon_occlusion_m);
  if (obstacle_samples_per_segment < 1)
    return "PlannerConfig.obstacle_samples_per_segment must be >= 1, got " +
           std::to_string(obstacle_samples_per_segment);
  if (occlusion_samples < 1)
    return "PlannerConfig.occlusion_samples must be >= 1, got " + std::to_string(occlusion_samples);
  if (!finiteNonNegative(actor_clearance_m))
    return "PlannerConfig.actor_clearance_m must be finite and >= 0, got " + num(actor_clearance_m);
  if (!std::isfinite(actor_height_offset_m))
    return "PlannerConfig.actor_height_offset_m must be finite, got " + num(actor_height_offset_m);
  if (!finitePositive(eta)) return "PlannerConfig.eta must be finite and > 0, got " + num(eta);
  if (max_iterations < 1)
    return "PlannerConfig.max_iterations must be >= 1, got " + std::to_string(max_iterations);
  if (!finitePositive(relative_tolerance))
    return "PlannerConfig.relative_tolerance must be finite and > 0, got " +
           num(relative_tolerance);
  if (max_backtracks < 0)
    return "PlannerConfig.max_backtracks must be >= 0, got " + std::to_string(max_backtracks);
  if (restart_probe_iterations < 0)
    return "PlannerConfig.restart_probe_iterations must be >= 0, got " +
           std::to_string(restart_probe_iterations);
  if (!finitePositive(max_warm_start_age_s))
    return "PlannerConfig.max_warm_start_age_s must be finite and > 0, got " +
           num(max_warm_start_age_s);
  return std::nullopt;
}

std::string PlannerConfig::toString() const {
  std::ostringstream os;
  os << "n=" << n << " dt=" << dt << " alpha=[" << alpha[0] << "," << alpha[1] << ","
     << alpha[2] << "] lambda_shot=" << lambda_shot << " lambda_obstacle=" << lambda_obstacle
     << " lambda_occlusion=" << lambda_occlusion << " epsilon_obstacle_m=" << epsilon_obstacle_m
     << " obstacle_inflation_m=" << obstacle_inflation_m
     << " epsilon_occlusion_m=" << epsilon_occlusion_m
     << " obstacle_samples_per_segment=" << obstacle_samples_per_segment
     << " occlusion_samples=" << occlusion_samples << " actor_clearance_m=" << actor_clearance_m
     << " actor_height_offset_m=" << actor_height_offset_m << " eta=" << eta
     << " max_iterations=" << max_iterations << " relative_tolerance=" << relative_tolerance
     << " max_backtracks=" << max_backtracks << " max_warm_start_age_s=" << max_warm_start_age_s
     << " restart_from_quadratic_optimum=" << restart_from_quadratic_optimum
     << " restart_probe_iterations=" << restart_probe_iterations;
  return os.str();
}

std::vector<double> yawTowardsActor(const Eigen::MatrixX3d& waypoints,
                                    const Eigen::MatrixX4d& actor) {
  std::vector<double> yaw(static_cast<size_t>(waypoints.rows()), 0.0);
  for (Eigen::Index i = 0; i < waypoints.rows(); ++i) {
    const double dx = actor(i, 0) - waypoints(i, 0), dy = actor(i, 1) - waypoints(i, 1);
    yaw[static_cast<size_t>(i)] = (dx == 0 && dy == 0) ? 0.0 : std::atan2(dy, dx);
  }
  return yaw;
}

struct TrajectoryPlanner::Impl {
  Impl(const PlannerConfig& c, std::unique_ptr<detail::CholmodSolver> cached)
      : config(c), problem(c), key(keyOf(c)), solver(std::move(cached)) {
    const int n = c.n;
    if (!solver) {
      // M = Hessian of J_smooth + l1 J_shot = (A_smooth + l1 I) / (n-1).
      Eigen::SparseMatrix<double> identity(n, n);
      identity.setIdentity();
      const Eigen::SparseMatrix<double> m =
          (problem.smoothness().matrixA() + c.lambda_shot * identity) * (1.0 / (n - 1));
      solver = std::make_unique<detail::CholmodSolver>(m);
    }
    q.resize(n, 3);
    q_trial.resize(n, 3);
    grad.resize(n, 3);
    grad_trial.resize(n, 3);
    step_dir.resize(n, 3);
    q_best.resize(n, 3);
    rhs.resize(n, 3);
  }

  PlannerConfig config;
  PlanningProblem problem;
  FactorKey key;
  std::unique_ptr<detail::CholmodSolver> solver;
  PlanInputs inputs;
  Eigen::MatrixX3d q, q_trial, grad, grad_trial, step_dir, q_best, rhs;
};

TrajectoryPlanner::TrajectoryPlanner(const PlannerConfig& config) {
  if (auto error = config.validate()) throw std::invalid_argument(*error);
  impl_ = std::make_unique<Impl>(config, nullptr);
}
TrajectoryPlanner::~TrajectoryPlanner() = default;
TrajectoryPlanner::TrajectoryPlanner(TrajectoryPlanner&&) noexcept = default;
TrajectoryPlanner& TrajectoryPlanner::operator=(TrajectoryPlanner&&) noexcept = default;

const PlannerConfig& TrajectoryPlanner::config() const { return impl_->config; }

void TrajectoryPlanner::setConfig(const PlannerConfig& config) {
  if (auto error = config.validate()) throw std::invalid_argument(*error);
  // Same (n, dt, alpha, lambda_shot): keep the factor, rebuild only the cost terms.
  std::unique_ptr<detail::CholmodSolver> cached;
  if (keyOf(config) == impl_->key) cached = std::move(impl_->solver);
  impl_ = std::make_unique<Impl>(config, std::move(cached));
}

std::optional<std::string> TrajectoryPlanner::prepare(const Eigen::Vector3d& start,
                                                      const ActorForecast& forecast,
                                                      const ShotSpec& shot,
                                                      const SignedDistanceField& map,
                                                      const Trajectory* warm_start,
                                                      PlanInputs* inputs) const {
  const PlannerConfig& c = impl_->config;
  const int n = c.n;
  if (!start.allFinite()) return std::string("start position is not finite");
  if (forecast.poses.empty()) return std::string("forecast is empty");
  if (static_cast<int>(forecast.poses.size()) != n + 1)
    return "forecast has " + std::to_string(forecast.poses.size()) +
           " poses; the planner needs n + 1 = " + std::to_string(n + 1) +
           " (poses[0] at t0, PlannerConfig.n = " + std::to_string(n) + ")";
  if (!std::isfinite(forecast.t0)) return std::string("forecast t0 is not finite");
  if (!finitePositive(forecast.dt))
    return "forecast dt must be finite and > 0, got " + num(forecast.dt);
  for (size_t k = 0; k < forecast.poses.size(); ++k)
    if (!forecast.poses[k].allFinite())
      return "forecast pose " + std::to_string(k) + " is not finite";
  if (!forecast.position_covariance.empty() &&
      forecast.position_covariance.size() != forecast.poses.size())
    return "forecast has " + std::to_string(forecast.position_covariance.size()) +
           " covariances for " + std::to_string(forecast.poses.size()) + " poses";
  if (!std::isfinite(shot.rho) || !std::isfinite(shot.phi) || !std::isfinite(shot.theta) ||
      shot.rho < 0)
    return "shot must be finite with rho >= 0 (rho=" + num(shot.rho) + " phi=" + num(shot.phi) +
           " theta=" + num(shot.theta) + ")";

  Eigen::Vector3d start_grad = Eigen::Vector3d::Zero();
  const double d_start = map.distance(start, &start_grad);
  if (!std::isfinite(d_start) || !start_grad.allFinite())
    return "map returned a non-finite distance at the start";
  if (d_start < 0 && start_grad.squaredNorm() == 0)
    return "start is outside the map (signed distance " + num(d_start) +
           " m with zero gradient: unmapped space)";

  inputs->start = start;
  inputs->start_distance_m = d_start;
  inputs->start_in_collision = d_start < 0;
  inputs->actor.resize(n, 4);
  const bool same_dt = std::abs(forecast.dt - c.dt) <= 1e-9 * c.dt;
  for (int i = 1; i <= n; ++i) {
    const Eigen::Vector4d p = same_dt ? forecast.poses[static_cast<size_t>(i)]
                                      : forecastAt(forecast, forecast.t0 + i * c.dt);
    inputs->actor.row(i - 1) = p.transpose();
  }
  inputs->actor.col(2).array() += c.actor_height_offset_m;
  inputs->viewpoints = idealViewpoints(inputs->actor, shot);

  // Initial guess: hover at the start, or the warm start shifted to the new t0.
  inputs->initial_guess = start.transpose().replicate(n, 1);
  inputs->warm_started = false;
  if (warm_start != nullptr) {
    const Trajectory& w = *warm_start;
    const double age = forecast.t0 - w.t0;
    const bool usable = w.waypoints.rows() >= 2 && finitePositive(w.dt) && std::isfinite(w.t0) &&
                        w.waypoints.allFinite() && age >= -1e-9 && age <= c.max_warm_start_age_s;
    if (usable) {
      // Knots: the new start at t0, then every old waypoint strictly after t0.
      const int m = static_cast<int>(w.waypoints.rows());
      int first = 0;  // first old waypoint index (0-based) after t0
      while (first < m && w.t0 + (first + 1) * w.dt <= forecast.t0 + 1e-9) ++first;
      if (m - first >= 1) {
        // Knot k = 0 is the new start at t0; knot k >= 1 is old waypoint first + k - 1.
        const int knots = m - first + 1;
        auto knot_t = [&](int k) { return k == 0 ? forecast.t0 : w.t0 + (first + k) * w.dt; };
        auto knot_p = [&](int k) -> Eigen::Vector3d {
          return k == 0 ? start : Eigen::Vector3d(w.waypoints.row(first + k - 1).transpose());
        };
        int seg = 0;  // current segment [seg, seg + 1] in knot indices
        for (int i = 1; i <= n; ++i) {
          const double t = forecast.t0 + i * c.dt;
          while (seg + 2 < knots && knot_t(seg + 1) < t) ++seg;
          const double ta = knot_t(seg), tb = knot_t(seg + 1);
          const double wgt = (t - ta) / (tb - ta);  // > 1 past the end: extrapolation
          inputs->initial_guess.row(i - 1) =
              (knot_p(seg) + wgt * (knot_p(seg + 1) - knot_p(seg))).transpose();
        }
        inputs->warm_started = true;
      }
    }
  }
  return std::nullopt;
}

PlanResult TrajectoryPlanner::plan(const Eigen::Vector3d& start, const ActorForecast& forecast,
                                   const ShotSpec& shot, const SignedDistanceField& map,
                                   const Trajectory* warm_start) {
  using Clock = std::chrono::steady_clock;
  const auto t_begin = Clock::now();
  const double cpu_begin = threadCpuMs();
  Impl& s = *impl_;
  const PlannerConfig& c = s.config;
  PlanResult result;
  result.trajectory.t0 = std::isfinite(forecast.t0) ? forecast.t0 : 0.0;
  result.trajectory.dt = c.dt;
  auto finish = [&](PlanResult& r) {
    r.solve_ms = std::chrono::duration<double, std::milli>(Clock::now() - t_begin).count();
    r.solve_cpu_ms = threadCpuMs() - cpu_begin;
    return std::move(r);
  };

  if (auto error = prepare(start, forecast, shot, map, warm_start, &s.inputs)) {
    result.status = PlanStatus::InvalidInput;
    result.message = *error;
    return finish(result);
  }
  const PlanInputs& in = s.inputs;
  result.warm_started = in.warm_started;
  result.start_in_collision = in.start_in_collision;
  s.problem.setData(in.start, in.actor, in.viewpoints, map);

  auto trace = [&](double cost) {
    result.cost_trace.push_back(
        {std::chrono::duration<double, std::milli>(Clock::now() - t_begin).count(),
         threadCpuMs() - cpu_begin, cost});
  };
  result.cost_trace.reserve(2 * static_cast<size_t>(c.max_iterations) + 2);

  // Covariant descent from s.q (its cost, terms and gradient already in the arguments).
  // Returns the number of accepted steps; sets `converged`.
  CostTerms terms, trial_terms;
  double clearance = 0, trial_clearance = 0;
  auto descend = [&](double* cost, bool* converged, int max_iterations) {
    const double max_step = 1.0 / c.eta;
    double step = max_step;
    int iterations = 0;
    *converged = false;
    while (iterations < max_iterations) {
      if (!s.solver->solve(s.grad, &s.step_dir)) {
        *converged = true;
        result.message = "linear solve failed; returning the last accepted iterate";
        break;
      }
      bool accepted = false;
      double trial_cost = *cost;
      for (int b = 0; b <= c.max_backtracks; ++b) {
        s.q_trial = s.q - step * s.step_dir;
        trial_cost = s.problem.evaluate(s.q_trial, &trial_terms, &s.grad_trial, &trial_clearance);
        ++result.cost_evaluations;
        if (std::isfinite(trial_cost) && trial_cost < *cost && s.grad_trial.allFinite()) {
          accepted = true;
          break;
        }
        step *= 0.5;
      }
      if (!accepted) {
        *converged = true;  // no descent along the covariant direction
        break;
      }
      ++iterations;
      const double decrease = (*cost - trial_cost) / std::max(std::abs(*cost), 1e-12);
      s.q.swap(s.q_trial);
      s.grad.swap(s.grad_trial);
      *cost = trial_cost;
      terms = trial_terms;
      clearance = trial_clearance;
      trace(*cost);
      step = std::min(max_step, 2.0 * step);
      if (decrease < c.relative_tolerance) {
        *converged = true;
        break;
      }
    }
    return iterations;
  };

  s.q = in.initial_guess;
  double cost = s.problem.evaluate(s.q, &terms, &s.grad, &clearance);
  result.cost_evaluations = 1;
  if (!std::isfinite(cost) || !s.grad.allFinite()) {
    result.status = PlanStatus::InvalidInput;
    result.message = "cost is not finite at the initial guess (map returned NaN/inf?)";
    return finish(result);
  }
  result.initial_cost = terms;
  trace(cost);
  bool converged = false;
  int iterations = descend(&cost, &converged, c.max_iterations);

  // A warm start can stay in the basin of the previous plan (e.g. on the wrong side of a
  // tree). Probe the obstacle-free optimum Q* = -M^-1 b with a few descent steps; if that
  // already beats the warm result, finish that descent and return it instead.
  if (in.warm_started && c.restart_from_quadratic_optimum) {
    s.q_best = s.q;
    const CostTerms best_terms = terms;
    const double best_clearance = clearance, best_cost = cost;
    const bool best_converged = converged;
    s.rhs = -s.problem.quadraticLinearTerm();
    bool restart = false;
    if (s.solver->solve(s.rhs, &s.q)) {
      double q_star_cost = s.problem.evaluate(s.q, &terms, &s.grad, &clearance);
      ++result.cost_evaluations;
      if (std::isfinite(q_star_cost) && s.grad.allFinite()) {
        const int probe = descend(&q_star_cost, &converged, c.restart_probe_iterations);
        iterations += probe;
        if (q_star_cost < best_cost) {
          restart = true;
          result.restarted = true;
          if (!converged) iterations += descend(&q_star_cost, &converged, c.max_iterations - probe);
          cost = q_star_cost;
        }
      }
    }
    if (!restart) {
      s.q.swap(s.q_best);
      terms = best_terms;
      clearance = best_clearance;
      cost = best_cost;
      converged = best_converged;
    }
  }
  result.iterations = iterations;
  result.status = converged ? PlanStatus::Converged : PlanStatus::IterationLimit;

  result.cost = terms;
  result.min_clearance_m = clearance;
  result.path_certified_clear = s.problem.pathCertifiedClear(s.q);
  result.trajectory.waypoints = s.q;
  result.trajectory.yaw = yawTowardsActor(s.q, in.actor);
  if (in.start_in_collision) {
    result.message = "start is inside an obstacle (signed distance " + num(in.start_distance_m) +
                     " m): returning the best escape found";
  }
  return finish(result);
}

}  // namespace cinepilot::planning
