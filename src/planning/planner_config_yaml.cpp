#include "cinepilot/planning/planner_config_yaml.hpp"

#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

namespace cinepilot::planning {
namespace {

template <class T>
T as(const YAML::Node& node, const std::string& key) {
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    throw std::invalid_argument("planner." + key + ": expected " +
                                (std::is_same_v<T, int> ? std::string("an integer")
                                                        : std::string("a number")));
  }
}

}  // namespace

PlannerConfig plannerConfigFromYaml(const std::string& yaml_text, const PlannerConfig& base) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(std::string("planner config: malformed YAML: ") + e.what());
  }
  PlannerConfig config = base;
  if (!root.IsMap() || !root["planner"]) return config;
  const YAML::Node planner = root["planner"];
  if (planner.IsNull()) return config;
  if (!planner.IsMap()) throw std::invalid_argument("planner: expected a map of settings");

  using Setter = std::function<void(const YAML::Node&, const std::string&)>;
  const std::map<std::string, Setter> setters = {
      {"n", [&](const YAML::Node& v, const std::string& k) { config.n = as<int>(v, k); }},
      {"dt", [&](const YAML::Node& v, const std::string& k) { config.dt = as<double>(v, k); }},
      {"alpha",
       [&](const YAML::Node& v, const std::string& k) {
         if (!v.IsSequence() || v.size() != 3)
           throw std::invalid_argument("planner." + k + ": expected a list of 3 numbers");
         for (int d = 0; d < 3; ++d) config.alpha[d] = as<double>(v[d], k);
       }},
      {"lambda_shot",
       [&](const YAML::Node& v, const std::string& k) { config.lambda_shot = as<double>(v, k); }},
      {"lambda_obstacle", [&](const YAML::Node& v,
                              const std::string& k) { config.lambda_obstacle = as<double>(v, k); }},
      {"lambda_occlusion",
       [&](const YAML::Node& v, const std::string& k) {
         config.lambda_occlusion = as<double>(v, k);
       }},
      {"epsilon_obstacle_m",
       [&](const YAML::Node& v, const std::string& k) {
         config.epsilon_obstacle_m = as<double>(v, k);
       }},
      {"obstacle_inflation_m",
       [&](const YAML::Node& v, const std::string& k) {
         config.obstacle_inflation_m = as<double>(v, k);
       }},
      {"epsilon_occlusion_m",
       [&](const YAML::Node& v, const std::string& k) {
         config.epsilon_occlusion_m = as<double>(v, k);
       }},
      {"obstacle_samples_per_segment",
       [&](const YAML::Node& v, const std::string& k) {
         config.obstacle_samples_per_segment = as<int>(v, k);
       }},
      {"occlusion_samples", [&](const YAML::Node& v,
                                const std::string& k) { config.occlusion_samples = as<int>(v, k); }},
      {"actor_clearance_m",
       [&](const YAML::Node& v, const std::string& k) {
         config.actor_clearance_m = as<double>(v, k);
       }},
      {"actor_height_offset_m",
       [&](const YAML::Node& v, const std::string& k) {
         config.actor_height_offset_m = as<double>(v, k);
       }},
      {"eta", [&](const YAML::Node& v, const std::string& k) { config.eta = as<double>(v, k); }},
      {"max_iterations",
       [&](const YAML::Node& v, const std::string& k) { config.max_iterations = as<int>(v, k); }},
      {"relative_tolerance",
       [&](const YAML::Node& v, const std::string& k) {
         config.relative_tolerance = as<double>(v, k);
       }},
      {"max_backtracks",
       [&](const YAML::Node& v, const std::string& k) { config.max_backtracks = as<int>(v, k); }},
      {"max_warm_start_age_s",
       [&](const YAML::Node& v, const std::string& k) {
         config.max_warm_start_age_s = as<double>(v, k);
       }},
      {"restart_probe_iterations",
       [&](const YAML::Node& v, const std::string& k) {
         config.restart_probe_iterations = as<int>(v, k);
       }},
      {"restart_from_quadratic_optimum",
       [&](const YAML::Node& v, const std::string& k) {
         try {
           config.restart_from_quadratic_optimum = v.as<bool>();
         } catch (const YAML::Exception&) {
           throw std::invalid_argument("planner." + k + ": expected true or false");
         }
       }},
  };
  for (const auto& entry : planner) {
    const std::string key = entry.first.as<std::string>();
    const auto it = setters.find(key);
    if (it == setters.end()) {
      std::string valid;
      for (const auto& [name, setter] : setters) valid += (valid.empty() ? "" : ", ") + name;
      throw std::invalid_argument("planner." + key + ": unknown key (valid: " + valid + ")");
    }
    it->second(entry.second, key);
  }
  if (auto error = config.validate()) {
    // validate() names the field as "PlannerConfig.<field>", which is the YAML key.
    std::string message = *error;
    const std::string prefix = "PlannerConfig.";
    if (message.rfind(prefix, 0) == 0) message = "planner." + message.substr(prefix.size());
    throw std::invalid_argument(message);
  }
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
