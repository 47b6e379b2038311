// The field list of PlannerConfig and its YAML loader (yaml-cpp stays in this file and core).
#include "cinepilot/planning/planner_config_yaml.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "cinepilot/core/config_fields.hpp"

namespace cinepilot::planning {
namespace {

const std::vector<ColdStart> kAllStarts = {ColdStart::Hover, ColdStart::QuadraticOptimum,
                                           ColdStart::StraightLine, ColdStart::BlendedIdealPath};

}  // namespace

const config::Fields<PlannerConfig>& plannerConfigFields() {
  using config::closed;
  using config::leftOpen;
  using config::open;
  using P = PlannerConfig;
  static const config::Fields<PlannerConfig> fields = [] {
    config::Fields<PlannerConfig> f;
    std::vector<std::string> start_names;
    for (ColdStart c : kAllStarts) start_names.push_back(coldStartName(c));
    f.number(
         "n", [](P& c) -> int& { return c.n; }, "", closed(3, 10000),
         "free waypoints; horizon = n * dt")
        .number(
            "dt", [](P& c) -> double& { return c.dt; }, "s", closed(0.01, 10), "waypoint spacing")
        .vector(
            "alpha", [](P& c) -> std::array<double, 3>& { return c.alpha; }, 3, "", closed(0, 1e6),
            "smoothness weights of velocity, acceleration, jerk")
        .number(
            "lambda_shot", [](P& c) -> double& { return c.lambda_shot; }, "", closed(1e-6, 1e6),
            "shot-quality weight")
        .number(
            "lambda_obstacle", [](P& c) -> double& { return c.lambda_obstacle; }, "",
            closed(0, 1e6), "obstacle weight")
        .number(
            "lambda_occlusion", [](P& c) -> double& { return c.lambda_occlusion; }, "",
            closed(0, 1e6), "occlusion weight")
        .number(
            "epsilon_obstacle_m", [](P& c) -> double& { return c.epsilon_obstacle_m; }, "m",
            leftOpen(0, 100), "clearance below which the obstacle cost starts")
        .number(
            "obstacle_inflation_m", [](P& c) -> double& { return c.obstacle_inflation_m; }, "m",
            closed(0, 100),
            "clearance kept beyond the map's zero level (default: drone radius + half a "
            "voxel diagonal)")
        .number(
            "epsilon_occlusion_m", [](P& c) -> double& { return c.epsilon_occlusion_m; }, "m",
            leftOpen(0, 100), "epsilon of the occlusion cost")
        .number(
            "obstacle_samples_per_segment",
            [](P& c) -> int& { return c.obstacle_samples_per_segment; }, "", closed(1, 100),
            "obstacle samples per segment; n * (this + occlusion_samples) <= 2000000")
        .number(
            "obstacle_sample_spacing_m",
            [](P& c) -> double& { return c.obstacle_sample_spacing_m; }, "m", closed(0, 100),
            "long segments get obstacle samples at most this far apart (0 = off)")
        .number(
            "occlusion_samples", [](P& c) -> int& { return c.occlusion_samples; }, "",
            closed(1, 1000), "quadrature points per line of sight")
        .number(
            "actor_clearance_m", [](P& c) -> double& { return c.actor_clearance_m; }, "m",
            closed(0, 100), "line of sight next to the actor the occlusion cost ignores")
        .number(
            "actor_height_offset_m", [](P& c) -> double& { return c.actor_height_offset_m; }, "m",
            closed(-100, 100), "added to the forecast's z for the line of sight")
        .number(
            "eta", [](P& c) -> double& { return c.eta; }, "", closed(1e-3, 1e3),
            "step scale (1 = Newton step on the quadratic terms)")
        .number(
            "max_iterations", [](P& c) -> int& { return c.max_iterations; }, "", closed(1, 10000),
            "covariant steps per descent")
        .number(
            "relative_tolerance", [](P& c) -> double& { return c.relative_tolerance; }, "",
            open(0, 1), "converged when a step gains less than this fraction of J")
        .number(
            "max_backtracks", [](P& c) -> int& { return c.max_backtracks; }, "", closed(0, 60),
            "step halvings per iteration")
        .number(
            "max_warm_start_age_s", [](P& c) -> double& { return c.max_warm_start_age_s; }, "s",
            leftOpen(0, 3600), "older warm starts are ignored")
        .flag(
            "restart_from_quadratic_optimum",
            [](P& c) -> bool& { return c.restart_from_quadratic_optimum; },
            "also probe the obstacle-free optimum after a warm-started descent")
        .number(
            "restart_probe_iterations", [](P& c) -> int& { return c.restart_probe_iterations; }, "",
            closed(0, 10000), "descent steps of that probe")
        .names(
            "cold_starts", 1, 8, start_names,
            "initial guesses of a cold start, in order (distinct)",
            [](const P& c) {
              std::vector<std::string> out;
              for (ColdStart s : c.cold_starts) out.push_back(coldStartName(s));
              return out;
            },
            [](P& c, const std::vector<std::string>& names) {
              std::vector<ColdStart> starts;
              for (const std::string& n : names) {
                for (ColdStart s : kAllStarts)
                  if (coldStartName(s) == n) starts.push_back(s);
              }
              c.cold_starts = starts;
            })
        .number(
            "cold_start_probe_iterations",
            [](P& c) -> int& { return c.cold_start_probe_iterations; }, "", closed(0, 10000),
            "covariant steps each cold start gets before they are compared")
        .number(
            "polish_iterations", [](P& c) -> int& { return c.polish_iterations; }, "",
            closed(0, 10000), "L-BFGS polish iterations (0 = off)")
        .number(
            "polish_memory", [](P& c) -> int& { return c.polish_memory; }, "", closed(1, 50),
            "L-BFGS correction pairs")
        .number(
            "polish_relative_tolerance",
            [](P& c) -> double& { return c.polish_relative_tolerance; }, "", open(0, 1),
            "the polish stops below this relative gain")
        .flag(
            "polish_warm_starts", [](P& c) -> bool& { return c.polish_warm_starts; },
            "polish warm-started plans too")
        .flag(
            "start_velocity_continuity", [](P& c) -> bool& { return c.start_velocity_continuity; },
            "plans start at the vehicle's velocity (smoothness from a ghost point q0 - v0 dt)")
        .number(
            "max_speed_mps", [](P& c) -> double& { return c.max_speed_mps; }, "m/s",
            leftOpen(0, 100), "the vehicle's speed limit (faster segments pay the speed cost)")
        .number(
            "lambda_speed", [](P& c) -> double& { return c.lambda_speed; }, "", closed(0, 1e6),
            "speed-limit weight (0 = off)")
        .number(
            "actor_standoff_m", [](P& c) -> double& { return c.actor_standoff_m; }, "m",
            closed(0, 100), "horizontal stand-off from the actor's forecast (<= half the shot's)")
        .number(
            "lambda_standoff", [](P& c) -> double& { return c.lambda_standoff; }, "",
            closed(0, 1e6), "actor stand-off weight (0 = off)")
        .number(
            "obstacle_escalations", [](P& c) -> int& { return c.obstacle_escalations; }, "",
            closed(0, 10), "descents with a heavier obstacle weight after an uncertified result")
        .number(
            "obstacle_escalation_factor",
            [](P& c) -> double& { return c.obstacle_escalation_factor; }, "", closed(1, 1e4),
            "obstacle weight factor of each escalation")
        .number(
            "escalate_below_clearance_m",
            [](P& c) -> double& { return c.escalate_below_clearance_m; }, "m", closed(0, 100),
            "escalate certified results closer to the map than this too (0 = off)")
        .number(
            "escalate_clearance_horizon_s",
            [](P& c) -> double& { return c.escalate_clearance_horizon_s; }, "s", leftOpen(0, 3600),
            "... over the plan's first this many seconds");
    return f;
  }();
  return fields;
}

PlannerConfig plannerConfigFromYaml(const std::string& yaml_text, const PlannerConfig& base) {
  YAML::Node root;
  try {
    root = config::loadYamlDocument(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(std::string("planner config: malformed YAML: ") + e.what());
  }
  PlannerConfig config = base;
  if (!root.IsMap() || !root["planner"]) return config;
  plannerConfigFields().read(root["planner"], "planner", config);
  // validate() adds the rules between fields (map samples per evaluation, distinct starts).
  if (auto error = config.validate()) throw std::invalid_argument(*error);
  return config;
}

PlannerConfig plannerConfigFromYamlFile(const std::string& path, const PlannerConfig& base) {
  std::ifstream file(path);
  if (!file) throw std::invalid_argument("planner config: cannot read file '" + path + "'");
  std::ostringstream text;
  text << file.rdbuf();
  return plannerConfigFromYaml(text.str(), base);
}

}  // namespace cinepilot::planning
