// planner_bench: TrajectoryPlanner timing on a forest with a moving actor, cold and warm
// started, side by side with Ceres' GradientProblemSolver (L-BFGS) on the same problems.
//
// Usage: planner_bench [--out FILE] [--plans N] [--ceres-every K] [--n 25,50,100,200]
//                      [--seed S]
// Prints (and writes to FILE) a JSON object {"runs": [...], ...}; see docs/planning.md.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <ceres/ceres.h>
#include <nlohmann/json.hpp>

#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/planning/planner_config_yaml.hpp"
#include "cinepilot/planning/planning_problem.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"

namespace {

using cinepilot::ActorForecast;
using cinepilot::PrimitiveField;
using cinepilot::ShotSpec;
using cinepilot::Trajectory;
using namespace cinepilot::planning;
using Clock = std::chrono::steady_clock;

constexpr double kActorSpeedMps = 2.5;
constexpr double kActorZ = 1.0;
constexpr double kReplanPeriodS = 0.2;
constexpr double kTruncationM = 5.0;

struct Options {
  std::string out;
  int plans = 150;
  int ceres_every = 10;
  std::vector<int> ns = {25, 50, 100, 200};
  unsigned seed = 7;
  double ceres_max_s = 3.0;
  bool verbose = false;
  std::string config_path;  // optional YAML with a planner: section (n is overridden)
};

// The actor's track: a closed rectangle-ish loop; position and heading at arc length s.
struct Track {
  std::vector<Eigen::Vector2d> corners = {{-50, -40}, {45, -40}, {45, 35}, {-35, 35}, {-50, -40}};
  Eigen::Vector3d at(double s, double* yaw) const {
    double total = 0;
    for (size_t i = 0; i + 1 < corners.size(); ++i) total += (corners[i + 1] - corners[i]).norm();
    s = std::fmod(s, total);
    for (size_t i = 0; i + 1 < corners.size(); ++i) {
      const Eigen::Vector2d d = corners[i + 1] - corners[i];
      const double len = d.norm();
      if (s <= len) {
        *yaw = std::atan2(d.y(), d.x());
        const Eigen::Vector2d p = corners[i] + d * (s / len);
        return {p.x(), p.y(), kActorZ};
      }
      s -= len;
    }
    *yaw = 0;
    return {corners.back().x(), corners.back().y(), kActorZ};
  }
  double distanceTo(const Eigen::Vector2d& p) const {
    double best = 1e18;
    for (size_t i = 0; i + 1 < corners.size(); ++i) {
      const Eigen::Vector2d a = corners[i], d = corners[i + 1] - corners[i];
      const double t = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
      best = std::min(best, (a + t * d - p).norm());
    }
    return best;
  }
};

// A forest like the default scenario's random trees: trunks (cylinders) with canopies
// (spheres), at least 3 m from the actor's track.
PrimitiveField makeForest(const Track& track, unsigned seed) {
  PrimitiveField::Config config;
  config.truncation_m = kTruncationM;
  PrimitiveField field(config);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(-70, 65), uy(-60, 55), ur(0.2, 0.5), uh(6, 18),
      uc(1.5, 4);
  int added = 0;
  while (added < 150) {
    const Eigen::Vector2d c(ux(rng), uy(rng));
    const double r = ur(rng), h = uh(rng), canopy = uc(rng);
    if (track.distanceTo(c) < 3.0 + r) continue;
    field.add(cinepilot::Cylinder{c, r, 0, h});
    field.add(cinepilot::Sphere{Eigen::Vector3d(c.x(), c.y(), h), canopy});
    ++added;
  }
  field.finalize();
  return field;
}

ActorForecast forecastAt(const Track& track, double t0, int n, double dt) {
  ActorForecast f;
  f.t0 = t0;
  f.dt = dt;
  for (int i = 0; i <= n; ++i) {
    double yaw = 0;
    const Eigen::Vector3d p = track.at(kActorSpeedMps * (t0 + i * dt), &yaw);
    f.poses.emplace_back(p.x(), p.y(), p.z(), yaw);
  }
  return f;
}

// Ceres adapter over the very same cost function.
class CeresCost final : public ceres::FirstOrderFunction {
 public:
  explicit CeresCost(PlanningProblem* problem) : problem_(problem), q_(problem->size(), 3) {}
  bool Evaluate(const double* x, double* cost, double* gradient) const override {
    const int n = problem_->size();
    q_ = Eigen::Map<const Eigen::MatrixX3d>(x, n, 3);
    if (gradient != nullptr) {
      *cost = problem_->evaluate(q_, nullptr, &g_);
      Eigen::Map<Eigen::MatrixX3d>(gradient, n, 3) = g_;
    } else {
      *cost = problem_->evaluate(q_);
    }
    return std::isfinite(*cost);
  }
  int NumParameters() const override { return 3 * problem_->size(); }

 private:
  PlanningProblem* problem_;
  mutable Eigen::MatrixX3d q_, g_;
};

using TracePoint = PlanResult::TracePoint;

double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// Records (wall ms, CPU ms, cost) at every Ceres iteration.
class TraceCallback final : public ceres::IterationCallback {
 public:
  TraceCallback(Clock::time_point t0, double cpu0) : t0_(t0), cpu0_(cpu0) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    trace.push_back({std::chrono::duration<double, std::milli>(Clock::now() - t0_).count(),
                     threadCpuMs() - cpu0_, s.cost});
    return ceres::SOLVER_CONTINUE;
  }
  std::vector<TracePoint> trace;

 private:
  Clock::time_point t0_;
  double cpu0_;
};

struct CeresOutcome {
  double final_cost = 0;
  std::vector<TracePoint> trace;
};

CeresOutcome runCeres(PlanningProblem& problem, const Eigen::MatrixX3d& initial,
                      double max_time_s) {
  std::vector<double> x(initial.data(), initial.data() + initial.size());
  const auto t0 = Clock::now();
  const double cpu0 = threadCpuMs();
  ceres::GradientProblem gp(new CeresCost(&problem));
  ceres::GradientProblemSolver::Options options;
  options.line_search_direction_type = ceres::LBFGS;
  options.max_num_iterations = 100000;
  options.max_solver_time_in_seconds = max_time_s;
  options.function_tolerance = 1e-12;
  options.gradient_tolerance = 1e-12;
  options.parameter_tolerance = 1e-12;
  options.logging_type = ceres::SILENT;
  TraceCallback trace(t0, cpu0);
  options.callbacks.push_back(&trace);
  ceres::GradientProblemSolver::Summary summary;
  ceres::Solve(options, gp, x.data(), &summary);
  return {summary.final_cost, std::move(trace.trace)};
}

// First (CPU) time a trace reaches cost <= target, or its last time if it never does.
double timeToReach(const std::vector<TracePoint>& trace, double target, bool* reached) {
  for (const auto& p : trace) {
    if (p.cost <= target) {
      *reached = true;
      return p.cpu_ms;
    }
  }
  *reached = false;
  return trace.empty() ? 0.0 : trace.back().cpu_ms;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double idx = p * (v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(idx)), hi = static_cast<size_t>(std::ceil(idx));
  return v[lo] + (v[hi] - v[lo]) * (idx - lo);
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / v.size();
}

nlohmann::json stats(const std::vector<double>& v) {
  return {{"median", percentile(v, 0.5)}, {"p95", percentile(v, 0.95)},
          {"max", v.empty() ? 0.0 : *std::max_element(v.begin(), v.end())}};
}

bool parse(int argc, char** argv, Options* o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    if (a == "--out") {
      o->out = value();
    } else if (a == "--plans") {
      o->plans = std::stoi(value());
    } else if (a == "--ceres-every") {
      o->ceres_every = std::stoi(value());
    } else if (a == "--ceres-max-s") {
      o->ceres_max_s = std::stod(value());
    } else if (a == "--config") {
      o->config_path = value();
    } else if (a == "--verbose") {
      o->verbose = true;
    } else if (a == "--seed") {
      o->seed = static_cast<unsigned>(std::stoul(value()));
    } else if (a == "--n") {
      o->ns.clear();
      std::stringstream ss(value());
      std::string item;
      while (std::getline(ss, item, ',')) o->ns.push_back(std::stoi(item));
    } else if (a == "--help" || a == "-h") {
      std::cout << "planner_bench [--out FILE] [--plans N] [--ceres-every K] [--n 25,50,100,200]"
                   " [--seed S] [--ceres-max-s S] [--config planner.yaml] [--verbose]\n";
      return false;
    } else {
      throw std::invalid_argument("unknown argument " + a);
    }
  }
  if (o->plans < 1 || o->ceres_every < 1 || o->ns.empty())
    throw std::invalid_argument("--plans and --ceres-every must be >= 1, --n non-empty");
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  PlannerConfig base_config;
  try {
    if (!parse(argc, argv, &opt)) return 0;
    if (!opt.config_path.empty()) base_config = plannerConfigFromYamlFile(opt.config_path);
  } catch (const std::exception& e) {
    std::cerr << "planner_bench: " << e.what() << "\n";
    return 2;
  }
  const Track track;
  const PrimitiveField forest = makeForest(track, opt.seed);
  const ShotSpec shot = ShotSpec::preset("left");
  nlohmann::json runs = nlohmann::json::array();

  for (int n : opt.ns) {
    PlannerConfig config = base_config;
    config.n = n;
    const auto tf = Clock::now();
    TrajectoryPlanner warm_planner(config);
    const double factor_ms = std::chrono::duration<double, std::milli>(Clock::now() - tf).count();
    TrajectoryPlanner cold_planner(config);
    PlanningProblem problem(config);

    // One re-planning sequence, flown with the warm-started plans; the cold planner solves
    // the same (start, forecast) problems without the warm start.
    struct Record {
      std::vector<double> ms, iterations, cost, ceres_ms, ceres_cost, our_ms_on_ceres_subset;
      std::vector<double> cpu_ms, ours_ms_99, ceres_ms_99, cost_subset;
      int ceres_reached_99 = 0, restarts = 0, not_certified = 0;
      int ceres_reached = 0, ceres_runs = 0, invalid = 0, iteration_cap = 0;
      double min_clearance = 1e9;
    } rec[2];  // 0 = cold, 1 = warm
    double t = 0;
    double yaw0 = 0;
    const Eigen::Vector3d a0 = track.at(0, &yaw0);
    Eigen::Vector3d start = shot.idealViewpoint(a0, yaw0);
    Trajectory previous;
    bool have_previous = false;
    for (int k = 0; k < opt.plans; ++k, t += kReplanPeriodS) {
      const ActorForecast forecast = forecastAt(track, t, n, config.dt);
      for (int warm = 1; warm >= 0; --warm) {
        TrajectoryPlanner& planner = warm ? warm_planner : cold_planner;
        const Trajectory* ws = warm && have_previous ? &previous : nullptr;
        const PlanResult r = planner.plan(start, forecast, shot, forest, ws);
        Record& R = rec[warm];
        if (r.status == PlanStatus::InvalidInput) {
          ++R.invalid;
          continue;
        }
        R.ms.push_back(r.solve_ms);
        R.cpu_ms.push_back(r.solve_cpu_ms);
        R.iterations.push_back(r.iterations);
        R.cost.push_back(r.cost.total);
        R.iteration_cap += r.status == PlanStatus::IterationLimit;
        R.restarts += r.restarted;
        R.not_certified += !r.path_certified_clear;
        R.min_clearance = std::min(R.min_clearance, r.min_clearance_m);
        if (k % opt.ceres_every == 0) {
          // Same problem, same initial guess. Both run to their own convergence; the common
          // target is 1% above the worse of the two final costs, and each side's time is
          // the first time its cost trace is at or below it (ours: PlanResult::cost_trace,
          // timed from the start of plan(), validation included).
          PlanInputs in;
          planner.prepare(start, forecast, shot, forest, ws, &in);
          problem.setData(in.start, in.actor, in.viewpoints, forest);
          const CeresOutcome c = runCeres(problem, in.initial_guess, opt.ceres_max_s);
          const double target = 1.01 * std::max(r.cost.total, c.final_cost);
          bool ours_reached = false, ceres_reached = false;
          const double ours_ms = timeToReach(r.cost_trace, target, &ours_reached);
          // Stricter, for warm starts whose initial guess is already within 1%: the time to
          // achieve 99% of the decrease from the initial cost to the worse final cost.
          const double j0 = r.cost_trace.front().cost;
          const double target99 =
              std::max(r.cost.total, c.final_cost) + 0.01 * std::max(j0 - std::max(r.cost.total, c.final_cost), 0.0);
          bool r99 = false, c99 = false;
          R.ours_ms_99.push_back(timeToReach(r.cost_trace, target99, &r99));
          R.ceres_ms_99.push_back(timeToReach(c.trace, target99, &c99));
          R.ceres_reached_99 += c99;
          R.ceres_ms.push_back(timeToReach(c.trace, target, &ceres_reached));
          R.ceres_cost.push_back(c.final_cost);
          R.cost_subset.push_back(r.cost.total);
          R.our_ms_on_ceres_subset.push_back(ours_ms);
          R.ceres_reached += ceres_reached;
          if (opt.verbose)
            std::cerr << "  n=" << n << " warm=" << warm << " k=" << k << " ours " << r.cost.total
                      << " (init " << r.initial_cost.total << ", it " << r.iterations << ", evals "
                      << r.cost_evaluations << ", "
                      << (r.status == PlanStatus::Converged ? "conv" : "cap") << ") ceres "
                      << c.final_cost << " after " << c.trace.back().cpu_ms << " ms; terms sm " << r.cost.smooth
                      << " shot " << r.cost.shot << " obs " << r.cost.obstacle << " occ "
                      << r.cost.occlusion << "\n";
          ++R.ceres_runs;
        }
        if (warm) {
          previous = r.trajectory;
          have_previous = true;
        }
      }
      // Fly the warm plan for one re-planning period (dt-aligned: 0.2 s = 2 waypoints).
      if (have_previous) {
        const int idx = std::clamp(static_cast<int>(std::lround(kReplanPeriodS / config.dt)) - 1, 0,
                                   n - 1);
        start = previous.waypoints.row(idx).transpose();
      }
    }
    for (int warm = 0; warm <= 1; ++warm) {
      const Record& R = rec[warm];
      const double ours = percentile(R.our_ms_on_ceres_subset, 0.5);
      const double theirs = percentile(R.ceres_ms, 0.5);
      runs.push_back({{"n", n},
                      {"warm", warm == 1},
                      {"plans", R.ms.size()},
                      {"invalid", R.invalid},
                      {"plan_ms", stats(R.cpu_ms)},
                      {"plan_wall_ms", stats(R.ms)},
                      {"iterations", mean(R.iterations)},
                      {"iterations_max", R.iterations.empty() ? 0.0
                                                              : *std::max_element(R.iterations.begin(),
                                                                                  R.iterations.end())},
                      {"iteration_limit_hits", R.iteration_cap},
                      {"final_cost", mean(R.cost)},
                      {"min_clearance_m", R.min_clearance},
                      {"plans_not_certified_clear", R.not_certified},
                      {"ceres_problems", R.ceres_runs},
                      {"ceres_reached_target", R.ceres_reached},
                      {"ceres_max_s", opt.ceres_max_s},
                      {"ceres_ms", theirs},
                      {"plan_ms_on_ceres_problems", ours},
                      {"speedup_vs_ceres", ours > 0 ? theirs / ours : 0.0},
                      {"ceres_final_cost", mean(R.ceres_cost)},
                      {"restarts", R.restarts},
                      {"final_cost_on_ceres_problems", mean(R.cost_subset)},
                      {"ceres_ms_99pct_decrease", percentile(R.ceres_ms_99, 0.5)},
                      {"plan_ms_99pct_decrease", percentile(R.ours_ms_99, 0.5)},
                      {"speedup_vs_ceres_99pct_decrease",
                       percentile(R.ours_ms_99, 0.5) > 0
                           ? percentile(R.ceres_ms_99, 0.5) / percentile(R.ours_ms_99, 0.5)
                           : 0.0},
                      {"ceres_reached_99pct_decrease", R.ceres_reached_99},
                      {"factorization_ms", factor_ms}});
      std::cerr << "n=" << n << (warm ? " warm" : " cold") << " cpu median "
                << percentile(R.cpu_ms, 0.5) << " ms p95 " << percentile(R.cpu_ms, 0.95)
                << " max " << *std::max_element(R.cpu_ms.begin(), R.cpu_ms.end())
                << " (wall median " << percentile(R.ms, 0.5) << " p95 " << percentile(R.ms, 0.95)
                << ") it "
                << mean(R.iterations) << " ceres " << theirs << " ms (reached " << R.ceres_reached
                << "/" << R.ceres_runs << ")\n";
    }
  }
  nlohmann::json out = {{"runs", runs},
                        {"planner_config", base_config.toString()},
                        {"world", {{"trees", 150}, {"truncation_m", kTruncationM}, {"seed", opt.seed}}},
                        {"actor_speed_mps", kActorSpeedMps},
                        {"replan_period_s", kReplanPeriodS},
                        {"shot", "left"},
                        {"plans_per_run", opt.plans},
                        {"ceres_every", opt.ceres_every}};
  const std::string text = out.dump(2);
  std::cout << text << "\n";
  if (!opt.out.empty()) {
    std::ofstream f(opt.out);
    if (!f) {
      std::cerr << "planner_bench: cannot write " << opt.out << "\n";
      return 1;
    }
    f << text << "\n";
  }
  return 0;
}
