#include "cinepilot/planning/trajectory_planner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>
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
  bool start_velocity = false;
  bool operator==(const FactorKey&) const = default;
};

FactorKey keyOf(const PlannerConfig& c) {
  return {c.n, c.dt, c.alpha, c.lambda_shot, c.start_velocity_continuity};
}

}  // namespace

namespace {

// "planner.<key> = <value>: must be <rule>", the one format of every config error.
std::string configError(const std::string& key, const std::string& value, const std::string& rule) {
  return "planner." + key + " = " + value + ": must be " + rule;
}

// Closed range [lo, hi] (open at lo when lo_open), finite.
std::optional<std::string> checkRange(const std::string& key, double v, double lo, double hi,
                                      bool lo_open = false, bool hi_open = false) {
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  if (ok) return std::nullopt;
  return configError(key, num(v),
                     std::string("finite and in ") + (lo_open ? "(" : "[") + num(lo) + ", " +
                         num(hi) + (hi_open ? ")" : "]"));
}

std::optional<std::string> checkInt(const std::string& key, long v, long lo, long hi) {
  if (v >= lo && v <= hi) return std::nullopt;
  return configError(key, std::to_string(v),
                     "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

}  // namespace

std::string coldStartName(ColdStart start) {
  switch (start) {
    case ColdStart::Hover:
      return "hover";
    case ColdStart::QuadraticOptimum:
      return "quadratic_optimum";
    case ColdStart::StraightLine:
      return "straight_line";
    case ColdStart::BlendedIdealPath:
      return "blended_ideal_path";
  }
  return "unknown";
}

double inflationForResolution(double drone_radius_m, double resolution_m) {
  if (!finiteNonNegative(drone_radius_m) || !finiteNonNegative(resolution_m))
    throw std::invalid_argument("inflationForResolution: drone_radius_m = " + num(drone_radius_m) +
                                ", resolution_m = " + num(resolution_m) +
                                ": both must be finite and >= 0");
  return drone_radius_m + 0.5 * std::sqrt(3.0) * resolution_m;
}

std::optional<std::string> PlannerConfig::validate() const {
  std::optional<std::string> e;
  if ((e = checkInt("n", n, 3, 10000))) return e;
  if ((e = checkRange("dt", dt, 0.01, 10))) return e;
  for (int d = 0; d < 3; ++d)
    if ((e = checkRange("alpha[" + std::to_string(d) + "]", alpha[d], 0, 1e6))) return e;
  if ((e = checkRange("lambda_shot", lambda_shot, 1e-6, 1e6))) return e;
  if ((e = checkRange("lambda_obstacle", lambda_obstacle, 0, 1e6))) return e;
  if ((e = checkRange("lambda_occlusion", lambda_occlusion, 0, 1e6))) return e;
  if ((e = checkRange("epsilon_obstacle_m", epsilon_obstacle_m, 0, 100, true))) return e;
  if ((e = checkRange("obstacle_inflation_m", obstacle_inflation_m, 0, 100))) return e;
  if ((e = checkRange("epsilon_occlusion_m", epsilon_occlusion_m, 0, 100, true))) return e;
  if ((e = checkInt("obstacle_samples_per_segment", obstacle_samples_per_segment, 1, 100)))
    return e;
  if ((e = checkRange("obstacle_sample_spacing_m", obstacle_sample_spacing_m, 0, 100))) return e;
  if ((e = checkInt("occlusion_samples", occlusion_samples, 1, 1000))) return e;
  const long samples = static_cast<long>(n) * (obstacle_samples_per_segment + occlusion_samples);
  if (samples > kMaxMapSamples)
    return configError(
        "occlusion_samples", std::to_string(occlusion_samples),
        "at most " + std::to_string(kMaxMapSamples) +
            " / n - obstacle_samples_per_segment (n (S + K) = " + std::to_string(samples) +
            " map samples per evaluation, limit " + std::to_string(kMaxMapSamples) + ")");
  if ((e = checkRange("actor_clearance_m", actor_clearance_m, 0, 100))) return e;
  if ((e = checkRange("actor_height_offset_m", actor_height_offset_m, -100, 100))) return e;
  if ((e = checkRange("eta", eta, 1e-3, 1e3))) return e;
  if ((e = checkInt("max_iterations", max_iterations, 1, 10000))) return e;
  if ((e = checkRange("relative_tolerance", relative_tolerance, 0, 1, true, true))) return e;
  if ((e = checkInt("max_backtracks", max_backtracks, 0, 60))) return e;
  if ((e = checkRange("max_warm_start_age_s", max_warm_start_age_s, 0, 3600, true))) return e;
  if ((e = checkInt("restart_probe_iterations", restart_probe_iterations, 0, 10000))) return e;
  if (cold_starts.empty() || cold_starts.size() > 8)
    return configError("cold_starts", std::to_string(cold_starts.size()) + " entries",
                       "a list of 1 to 8 distinct starts");
  for (size_t i = 0; i < cold_starts.size(); ++i) {
    const int v = static_cast<int>(cold_starts[i]);
    if (v < 0 || v > static_cast<int>(ColdStart::BlendedIdealPath))
      return configError("cold_starts[" + std::to_string(i) + "]", std::to_string(v),
                         "one of hover, quadratic_optimum, straight_line, blended_ideal_path");
    for (size_t j = 0; j < i; ++j)
      if (cold_starts[j] == cold_starts[i])
        return configError("cold_starts[" + std::to_string(i) + "]", coldStartName(cold_starts[i]),
                           "distinct (already at index " + std::to_string(j) + ")");
  }
  if ((e = checkInt("cold_start_probe_iterations", cold_start_probe_iterations, 0, 10000)))
    return e;
  if ((e = checkInt("polish_iterations", polish_iterations, 0, 10000))) return e;
  if ((e = checkInt("polish_memory", polish_memory, 1, 50))) return e;
  if ((e = checkRange("polish_relative_tolerance", polish_relative_tolerance, 0, 1, true, true)))
    return e;
  if ((e = checkRange("max_speed_mps", max_speed_mps, 0, 100, true))) return e;
  if ((e = checkRange("lambda_speed", lambda_speed, 0, 1e6))) return e;
  if ((e = checkRange("actor_standoff_m", actor_standoff_m, 0, 100))) return e;
  if ((e = checkRange("lambda_standoff", lambda_standoff, 0, 1e6))) return e;
  if ((e = checkInt("obstacle_escalations", obstacle_escalations, 0, 10))) return e;
  if ((e = checkRange("obstacle_escalation_factor", obstacle_escalation_factor, 1, 1e4))) return e;
  if ((e = checkRange("escalate_below_clearance_m", escalate_below_clearance_m, 0, 100))) return e;
  if ((e = checkRange("escalate_clearance_horizon_s", escalate_clearance_horizon_s, 0, 3600, true)))
    return e;
  return std::nullopt;
}

std::string PlannerConfig::toString() const {
  std::ostringstream os;
  os << "n=" << n << " dt=" << dt << " alpha=[" << alpha[0] << "," << alpha[1] << "," << alpha[2]
     << "] lambda_shot=" << lambda_shot << " lambda_obstacle=" << lambda_obstacle
     << " lambda_occlusion=" << lambda_occlusion << " epsilon_obstacle_m=" << epsilon_obstacle_m
     << " obstacle_inflation_m=" << obstacle_inflation_m
     << " epsilon_occlusion_m=" << epsilon_occlusion_m
     << " obstacle_samples_per_segment=" << obstacle_samples_per_segment
     << " obstacle_sample_spacing_m=" << obstacle_sample_spacing_m
     << " occlusion_samples=" << occlusion_samples << " actor_clearance_m=" << actor_clearance_m
     << " actor_height_offset_m=" << actor_height_offset_m << " eta=" << eta
     << " max_iterations=" << max_iterations << " relative_tolerance=" << relative_tolerance
     << " max_backtracks=" << max_backtracks << " max_warm_start_age_s=" << max_warm_start_age_s
     << " restart_from_quadratic_optimum=" << restart_from_quadratic_optimum
     << " restart_probe_iterations=" << restart_probe_iterations << " cold_starts=[";
  for (size_t i = 0; i < cold_starts.size(); ++i)
    os << (i ? "," : "") << coldStartName(cold_starts[i]);
  os << "] cold_start_probe_iterations=" << cold_start_probe_iterations
     << " polish_iterations=" << polish_iterations << " polish_memory=" << polish_memory
     << " polish_relative_tolerance=" << polish_relative_tolerance
     << " polish_warm_starts=" << polish_warm_starts
     << " start_velocity_continuity=" << start_velocity_continuity
     << " max_speed_mps=" << max_speed_mps << " lambda_speed=" << lambda_speed
     << " actor_standoff_m=" << actor_standoff_m << " lambda_standoff=" << lambda_standoff
     << " obstacle_escalations=" << obstacle_escalations
     << " obstacle_escalation_factor=" << obstacle_escalation_factor
     << " escalate_below_clearance_m=" << escalate_below_clearance_m
     << " escalate_clearance_horizon_s=" << escalate_clearance_horizon_s;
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
      try {
        solver = std::make_unique<detail::CholmodSolver>(m);
      } catch (const std::runtime_error& e) {
        // validate()'s ranges keep M well conditioned; this is the backstop for a
        // combination of in-range values that still defeats the factorisation.
        throw std::invalid_argument("planner.dt = " + num(c.dt) +
                                    ": with this n, alpha and lambda_shot the metric M cannot be"
                                    " factored (" +
                                    e.what() + ")");
      }
    }
    q.resize(n, 3);
    q_trial.resize(n, 3);
    grad.resize(n, 3);
    grad_trial.resize(n, 3);
    step_dir.resize(n, 3);
    q_best.resize(n, 3);
    grad_best.resize(n, 3);
    rhs.resize(n, 3);
    lbfgs_s.assign(static_cast<size_t>(c.polish_memory), Eigen::MatrixX3d::Zero(n, 3));
    lbfgs_y.assign(static_cast<size_t>(c.polish_memory), Eigen::MatrixX3d::Zero(n, 3));
    lbfgs_rho.assign(static_cast<size_t>(c.polish_memory), 0.0);
    lbfgs_alpha.assign(static_cast<size_t>(c.polish_memory), 0.0);
  }

  PlannerConfig config;
  PlanningProblem problem;
  FactorKey key;
  std::unique_ptr<detail::CholmodSolver> solver;
  PlanInputs inputs;
  Eigen::MatrixX3d q, q_trial, grad, grad_trial, step_dir, q_best, grad_best, rhs;
  // L-BFGS correction pairs (ring buffer of polish_memory entries).
  std::vector<Eigen::MatrixX3d> lbfgs_s, lbfgs_y;
  std::vector<double> lbfgs_rho, lbfgs_alpha;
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

std::optional<std::string> TrajectoryPlanner::prepare(
    const Eigen::Vector3d& start, const ActorForecast& forecast, const ShotSpec& shot,
    const SignedDistanceField& map, const Trajectory* warm_start, PlanInputs* inputs,
    const Eigen::Vector3d& start_velocity) const {
  const PlannerConfig& c = impl_->config;
  const int n = c.n;
  if (!start.allFinite()) return std::string("start position is not finite");
  if (!start_velocity.allFinite()) return std::string("start velocity is not finite");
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
  inputs->start_velocity = start_velocity;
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
                                   const Trajectory* warm_start,
                                   const Eigen::Vector3d& start_velocity) {
  using Clock = std::chrono::steady_clock;
  const auto t_begin = Clock::now();
  const double cpu_begin = threadCpuMs();
  Impl& s = *impl_;
  const PlannerConfig& c = s.config;
  const int n = c.n;
  PlanResult result;
  result.trajectory.t0 = std::isfinite(forecast.t0) ? forecast.t0 : 0.0;
  result.trajectory.dt = c.dt;
  auto finish = [&](PlanResult& r) {
    r.solve_ms = std::chrono::duration<double, std::milli>(Clock::now() - t_begin).count();
    r.solve_cpu_ms = threadCpuMs() - cpu_begin;
    return std::move(r);
  };

  if (auto error = prepare(start, forecast, shot, map, warm_start, &s.inputs, start_velocity)) {
    result.status = PlanStatus::InvalidInput;
    result.message = *error;
    return finish(result);
  }
  const PlanInputs& in = s.inputs;
  result.warm_started = in.warm_started;
  result.start_in_collision = in.start_in_collision;
  s.problem.setData(in.start, in.actor, in.viewpoints, map, in.start_velocity);

  auto trace = [&](double cost) {
    result.cost_trace.push_back(
        {std::chrono::duration<double, std::milli>(Clock::now() - t_begin).count(),
         threadCpuMs() - cpu_begin, cost});
  };
  // Upper bound of the trace length (no reallocation inside the loops): the starts and their
  // probes, the continued descent, the polish and the penalty escalations.
  const size_t starts = in.warm_started ? 2 : c.cold_starts.size();
  result.cost_trace.reserve(2 + starts * (1 + static_cast<size_t>(c.max_iterations)) +
                            (2 + static_cast<size_t>(c.obstacle_escalations)) *
                                static_cast<size_t>(c.max_iterations) +
                            static_cast<size_t>(c.polish_iterations));

  // Covariant descent from s.q (its cost, terms and gradient already in the arguments).
  // Returns the number of accepted steps; sets `converged`.
  CostTerms terms, trial_terms;
  double clearance = 0, trial_clearance = 0;
  // `extra_backtracks` step halvings beyond max_backtracks (the penalty escalation's).
  auto descend = [&](double* cost, bool* converged, int max_iterations, int extra_backtracks = 0) {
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
      for (int b = 0; b <= c.max_backtracks + extra_backtracks; ++b) {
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

  // L-BFGS from s.q with the initial inverse Hessian M^-1 (one CHOLMOD solve per iteration),
  // Armijo backtracking from the unit step. The covariant step is its first iteration, so it
  // only adds curvature the descent ignores (obstacle and occlusion terms). Returns the
  // accepted steps; `converged` is false only when it stopped at polish_iterations.
  auto polish = [&](double* cost, bool* converged) {
    auto dot = [](const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b) {
      return (a.array() * b.array()).sum();
    };
    const int m = c.polish_memory;
    int stored = 0, newest = m - 1, accepted_steps = 0;
    *converged = false;
    while (accepted_steps < c.polish_iterations) {
      // Two-loop recursion: step_dir = H grad, H the L-BFGS inverse Hessian on M^-1.
      s.rhs = s.grad;
      for (int k = 0; k < stored; ++k) {
        const size_t j = static_cast<size_t>((newest - k + m) % m);
        s.lbfgs_alpha[j] = s.lbfgs_rho[j] * dot(s.lbfgs_s[j], s.rhs);
        s.rhs -= s.lbfgs_alpha[j] * s.lbfgs_y[j];
      }
      if (!s.solver->solve(s.rhs, &s.step_dir)) {
        *converged = true;
        break;
      }
      for (int k = stored - 1; k >= 0; --k) {
        const size_t j = static_cast<size_t>((newest - k + m) % m);
        const double beta = s.lbfgs_rho[j] * dot(s.lbfgs_y[j], s.step_dir);
        s.step_dir += (s.lbfgs_alpha[j] - beta) * s.lbfgs_s[j];
      }
      const double slope = -dot(s.grad, s.step_dir);  // along -step_dir
      if (!(slope < 0)) {
        if (stored > 0) {  // stale curvature: restart from the covariant direction
          stored = 0;
          continue;
        }
        *converged = true;
        break;
      }
      double t = 1.0, trial_cost = *cost;
      bool accepted = false;
      for (int b = 0; b <= c.max_backtracks; ++b) {
        s.q_trial = s.q - t * s.step_dir;
        trial_cost = s.problem.evaluate(s.q_trial, &trial_terms, &s.grad_trial, &trial_clearance);
        ++result.cost_evaluations;
        if (std::isfinite(trial_cost) && s.grad_trial.allFinite() && trial_cost < *cost &&
            trial_cost <= *cost + 1e-4 * t * slope) {
          accepted = true;
          break;
        }
        t *= 0.5;
      }
      if (!accepted) {
        if (stored > 0) {
          stored = 0;
          continue;
        }
        *converged = true;
        break;
      }
      // Correction pair; skipped when the curvature s.y is not safely positive.
      const int next = (newest + 1) % m;
      const size_t nj = static_cast<size_t>(next);
      s.lbfgs_s[nj] = s.q_trial - s.q;
      s.lbfgs_y[nj] = s.grad_trial - s.grad;
      const double sy = dot(s.lbfgs_s[nj], s.lbfgs_y[nj]);
      const double ss = dot(s.lbfgs_s[nj], s.lbfgs_s[nj]), yy = dot(s.lbfgs_y[nj], s.lbfgs_y[nj]);
      if (sy > 1e-12 * std::sqrt(ss * yy)) {
        s.lbfgs_rho[nj] = 1.0 / sy;
        newest = next;
        stored = std::min(stored + 1, m);
      }
      const double decrease = (*cost - trial_cost) / std::max(std::abs(*cost), 1e-12);
      s.q.swap(s.q_trial);
      s.grad.swap(s.grad_trial);
      *cost = trial_cost;
      terms = trial_terms;
      clearance = trial_clearance;
      trace(*cost);
      ++accepted_steps;
      if (decrease < c.polish_relative_tolerance) {
        *converged = true;
        break;
      }
    }
    return accepted_steps;
  };

  // The best iterate so far (multi-start and restart probe).
  CostTerms best_terms;
  double best_cost = 0, best_clearance = 0;
  bool best_converged = false;
  auto save_best = [&](double cost, bool converged) {
    s.q_best = s.q;
    s.grad_best = s.grad;
    best_terms = terms;
    best_clearance = clearance;
    best_cost = cost;
    best_converged = converged;
  };
  auto restore_best = [&](double* cost, bool* converged) {
    s.q.swap(s.q_best);
    s.grad.swap(s.grad_best);
    terms = best_terms;
    clearance = best_clearance;
    *cost = best_cost;
    *converged = best_converged;
  };
  // Fills s.q with a start; false if the linear solve fails.
  auto initial_guess = [&](ColdStart kind) {
    switch (kind) {
      case ColdStart::Hover:
        s.q = in.initial_guess;
        return true;
      case ColdStart::QuadraticOptimum:
        s.rhs = -s.problem.quadraticLinearTerm();
        return s.solver->solve(s.rhs, &s.q);
      case ColdStart::StraightLine:
        for (int i = 1; i <= n; ++i)
          s.q.row(i - 1) =
              in.start.transpose() +
              (static_cast<double>(i) / n) * (in.viewpoints.row(n - 1) - in.start.transpose());
        return true;
      case ColdStart::BlendedIdealPath:
        for (int i = 1; i <= n; ++i)
          s.q.row(i - 1) =
              in.viewpoints.row(i - 1) +
              (1.0 - static_cast<double>(i) / n) * (in.start.transpose() - in.viewpoints.row(0));
        return true;
    }
    return false;
  };

  double cost = 0;
  bool converged = false;
  int iterations = 0;
  if (in.warm_started) {
    s.q = in.initial_guess;
    cost = s.problem.evaluate(s.q, &terms, &s.grad, &clearance);
    result.cost_evaluations = 1;
    if (!std::isfinite(cost) || !s.grad.allFinite()) {
      result.status = PlanStatus::InvalidInput;
      result.message = "cost is not finite at the initial guess (map returned NaN/inf?)";
      return finish(result);
    }
    result.initial_cost = terms;
    trace(cost);
    iterations = descend(&cost, &converged, c.max_iterations);

    // A warm start can stay in the basin of the previous plan (e.g. on the wrong side of a
    // tree). Probe the obstacle-free optimum Q* = -M^-1 b with a few descent steps; if that
    // already beats the warm result, finish that descent and return it instead.
    if (c.restart_from_quadratic_optimum) {
      save_best(cost, converged);
      bool restart = false;
      if (initial_guess(ColdStart::QuadraticOptimum)) {
        double q_star_cost = s.problem.evaluate(s.q, &terms, &s.grad, &clearance);
        ++result.cost_evaluations;
        if (std::isfinite(q_star_cost) && s.grad.allFinite()) {
          const int probe = descend(&q_star_cost, &converged,
                                    std::min(c.restart_probe_iterations, c.max_iterations));
          iterations += probe;
          if (q_star_cost < best_cost) {
            restart = true;
            result.restarted = true;
            if (!converged)
              iterations += descend(&q_star_cost, &converged, c.max_iterations - probe);
            cost = q_star_cost;
          }
        }
      }
      if (!restart) restore_best(&cost, &converged);
    }
  } else {
    // Cold: probe every start, continue the cheapest (the first on ties).
    bool have_best = false;
    int best_probe = 0;
    ColdStart best_kind = c.cold_starts.front();
    for (size_t k = 0; k < c.cold_starts.size(); ++k) {
      const ColdStart kind = c.cold_starts[k];
      if (!initial_guess(kind)) continue;
      double start_cost = s.problem.evaluate(s.q, &terms, &s.grad, &clearance);
      ++result.cost_evaluations;
      if (k == 0) result.initial_cost = terms;
      if (!std::isfinite(start_cost) || !s.grad.allFinite()) continue;
      trace(start_cost);
      bool start_converged = false;
      const int probe = descend(&start_cost, &start_converged,
                                std::min(c.cold_start_probe_iterations, c.max_iterations));
      iterations += probe;
      if (!have_best || start_cost < best_cost) {
        save_best(start_cost, start_converged);
        best_kind = kind;
        best_probe = probe;
        have_best = true;
      }
    }
    if (!have_best) {
      result.status = PlanStatus::InvalidInput;
      result.message = "cost is not finite at the initial guess (map returned NaN/inf?)";
      return finish(result);
    }
    restore_best(&cost, &converged);
    result.cold_start = best_kind;
    if (!converged) iterations += descend(&cost, &converged, c.max_iterations - best_probe);
  }
  result.iterations = iterations;
  result.status = converged ? PlanStatus::Converged : PlanStatus::IterationLimit;

  if (c.polish_iterations > 0 && (!in.warm_started || c.polish_warm_starts)) {
    bool polish_converged = false;
    result.polish_iterations = polish(&cost, &polish_converged);
    result.status = polish_converged ? PlanStatus::Converged : PlanStatus::IterationLimit;
  }

  result.path_certified_clear = s.problem.pathCertifiedClear(s.q);
  // Penalty escalation (PlannerConfig::obstacle_escalations): the uncertified result, or the
  // certified one that passes closer to the map than escalate_below_clearance_m (what the
  // flight controller refuses to fly), is the start of a descent with a heavier obstacle term.
  // Only the part the vehicle flies before the plans after this one take over
  // (escalate_clearance_horizon_s) is checked: a trunk passed closely 5 s ahead is re-planned
  // many times before it is reached, and escalating for it made the forest runs lag.
  auto too_close = [&] {
    if (!(c.escalate_below_clearance_m > 0)) return false;
    const int k_max =
        std::min(c.n, static_cast<int>(std::ceil(c.escalate_clearance_horizon_s / c.dt - 1e-9)));
    // As the follower checks a path: a vehicle already nearer than the margin may fly on as
    // long as it does not get nearer still (else every plan from beside a trunk escalates).
    const double d_start = map.distance(in.start);
    const double required = std::isfinite(d_start) ? std::min(c.escalate_below_clearance_m, d_start)
                                                   : c.escalate_below_clearance_m;
    Eigen::Vector3d prev = in.start;
    for (int k = 0; k < k_max; ++k) {
      const Eigen::Vector3d q = s.q.row(k).transpose();
      const int samples = std::max(1, static_cast<int>(std::ceil((q - prev).norm() / 0.25)));
      for (int j = 1; j <= samples; ++j) {
        const double d = map.distance(prev + (static_cast<double>(j) / samples) * (q - prev));
        if (!(d >= required)) return true;
      }
      prev = q;
    }
    return false;
  };
  // A certified plan is only ever escalated with escalate_below_clearance_m on: only then is
  // there something to restore (and a copy to make on every plan).
  const bool certified_before = result.path_certified_clear && c.escalate_below_clearance_m > 0;
  const Eigen::MatrixX3d q_before = certified_before ? s.q : Eigen::MatrixX3d();
  const CostTerms terms_before = terms;
  const double clearance_before = clearance;
  // too_close() of the current s.q, evaluated once per iterate (only a certified one is checked).
  bool close = result.path_certified_clear && too_close();
  double scale = 1.0;
  for (int k = 0; k < c.obstacle_escalations && (!result.path_certified_clear || close); ++k) {
    scale *= c.obstacle_escalation_factor;
    s.problem.setObstacleWeightScale(scale);
    cost = s.problem.evaluate(s.q, &terms, &s.grad, &clearance);
    ++result.cost_evaluations;
    if (!std::isfinite(cost) || !s.grad.allFinite()) break;
    bool escalated_converged = false;
    // The step starts at the covariant step of a gradient up to `scale` times larger: allow
    // the halvings that take it back to the usual size.
    const int extra = static_cast<int>(std::ceil(std::log2(scale)));
    result.iterations += descend(&cost, &escalated_converged, c.max_iterations, extra);
    ++result.obstacle_escalations;
    result.path_certified_clear = s.problem.pathCertifiedClear(s.q);
    close = result.path_certified_clear && too_close();
  }
  if (certified_before && (!result.path_certified_clear || close)) {
    // Escalated for clearance, and lost the certificate or still too close: the certified
    // plan is the better one (an escalation that does not reach the clearance only bends the
    // plan away from the shot).
    s.q = q_before;
    terms = terms_before;
    clearance = clearance_before;
    result.path_certified_clear = true;
  }
  result.cost = terms;
  result.min_clearance_m = clearance;
  result.trajectory.waypoints = s.q;
  result.trajectory.yaw = yawTowardsActor(s.q, in.actor);
  if (in.start_in_collision) {
    result.message = "start is inside an obstacle (signed distance " + num(in.start_distance_m) +
                     " m): returning the best escape found";
  }
  return finish(result);
}

}  // namespace cinepilot::planning
