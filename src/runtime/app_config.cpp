#include "cinepilot/runtime/app_config.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "cinepilot/core/config_fields.hpp"

#include "cinepilot/planning/planner_config_yaml.hpp"

namespace cinepilot::runtime {

const config::Fields<RuntimeConfig>& runtimeConfigFields() {
  using config::closed;
  using config::leftOpen;
  using R = RuntimeConfig;
  static const config::Fields<RuntimeConfig> fields = [] {
    config::Fields<RuntimeConfig> f;
    f.number(
         "planner_rate_hz", [](R& c) -> double& { return c.planner_rate_hz; }, "Hz", closed(1, 100),
         "re-planning rate (pipeline time)")
        .number(
            "sim_step_s", [](R& c) -> double& { return c.sim_step_s; }, "s", leftOpen(0, 0.05),
            "executor step (simulator integration step)")
        .number(
            "map_publish_period_s", [](R& c) -> double& { return c.map_publish_period_s; }, "s",
            leftOpen(0, 10),
            "how often the mapping stage publishes a map; below runtime.max_map_age_s and "
            "the run's duration")
        .number(
            "drone_radius_m", [](R& c) -> double& { return c.drone_radius_m; }, "m", closed(0, 5),
            "a collision is a true clearance below this")
        .number(
            "progress_period_s", [](R& c) -> double& { return c.progress_period_s; }, "s",
            leftOpen(0, 3600), "pipeline time between progress lines")
        .number(
            "ring_capacity", [](R& c) -> int& { return c.ring_capacity; }, "", closed(2, 4096),
            "slots of the LiDAR scan ring buffer")
        .number(
            "max_estimate_age_s", [](R& c) -> double& { return c.max_estimate_age_s; }, "s",
            leftOpen(0, 60), "no plan on an actor estimate older than this")
        .number(
            "max_map_age_s", [](R& c) -> double& { return c.max_map_age_s; }, "s", leftOpen(0, 600),
            "no plan on a map older than this")
        .number(
            "stage_stuck_after_s", [](R& c) -> double& { return c.stage_stuck_after_s; }, "s wall",
            closed(0.5, 60), "a stage holding one message longer is stuck (watchdog withheld)")
        .number(
            "unstick_refusal", [](R& c) -> double& { return c.unstick_refusal; }, "", closed(0, 1),
            "follower refusing this much of the recent past: plans keep its clearance (0 = off)")
        .number(
            "refusal_time_constant_s", [](R& c) -> double& { return c.refusal_time_constant_s; },
            "s", leftOpen(0, 60), "time constant of that measure of refusal")
        .number(
            "lockstep_opencv_threads", [](R& c) -> int& { return c.lockstep_opencv_threads; }, "",
            closed(0, 64),
            "OpenCV workers in lock-step runs (0 = on the stage threads: repeatable bit for bit)");
    return f;
  }();
  return fields;
}

const config::Fields<control::TrajectoryFollower::Config>& controlConfigFields() {
  using config::closed;
  using config::leftOpen;
  using C = control::TrajectoryFollower::Config;
  static const config::Fields<C> fields = [] {
    config::Fields<C> f;
    f.number(
         "rate_hz", [](C& c) -> double& { return c.rate_hz; }, "Hz", closed(20, 1000),
         "control rate")
        .number(
            "safety_margin_m", [](C& c) -> double& { return c.safety_margin_m; }, "m",
            leftOpen(0, 10),
            "clearance the safety gate requires at the setpoint and on the way to it; below "
            "mapping.truncation_m")
        .number(
            "stale_timeout_s", [](C& c) -> double& { return c.stale_timeout_s; }, "s",
            leftOpen(0, 10), "hold once the last plan is older than this")
        .choice(
            "interpolation", [](C& c) -> control::Interpolation& { return c.interpolation; },
            std::vector<std::pair<std::string, control::Interpolation>>{
                {"linear", control::Interpolation::kLinear},
                {"cubic", control::Interpolation::kCubic}},
            "between waypoints")
        .number(
            "max_feedforward_speed_mps",
            [](C& c) -> double& { return c.max_feedforward_speed_mps; }, "m/s", leftOpen(0, 50),
            "feed-forward velocity clip")
        .number(
            "braking_decel_mps2", [](C& c) -> double& { return c.braking_decel_mps2; }, "m/s^2",
            closed(0, 50), "braking governor deceleration (0 = off)")
        .number(
            "braking_step_m", [](C& c) -> double& { return c.braking_step_m; }, "m", leftOpen(0, 5),
            "step of the governor's march along the direction of motion")
        .number(
            "slide_speed_mps", [](C& c) -> double& { return c.slide_speed_mps; }, "m/s",
            closed(0, 5),
            "speed of the stopping guard's slide along an obstacle when it refuses the planned "
            "direction at rest (0 = off: wait braked)")
        .number(
            "slide_step_m", [](C& c) -> double& { return c.slide_step_m; }, "m", leftOpen(0, 5),
            "how far ahead the slide's setpoint is placed and checked")
        .number(
            "slide_after_hold_s", [](C& c) -> double& { return c.slide_after_hold_s; }, "s",
            closed(0, 60),
            "a vehicle inside the guard's clearance that the gate held this long slides out "
            "along the plan until a plan passes")
        .number(
            "min_segment_samples", [](C& c) -> int& { return c.min_segment_samples; }, "",
            closed(1, 1000), "fewest gate samples on the vehicle-to-setpoint segment")
        .number(
            "max_segment_samples", [](C& c) -> int& { return c.max_segment_samples; }, "",
            closed(1, 10000), "most gate samples on that segment (>= min_segment_samples)")
        .section("guard", "the stopping guard (its map, radius and latency follow from the run)")
        .number(
            "guard.decel_mps2", [](C& c) -> double& { return c.guard.decel_mps2; }, "m/s^2",
            leftOpen(0, 50),
            "deceleration of the stopping trajectory (capped by the vehicle's limit)")
        .number(
            "guard.max_samples", [](C& c) -> int& { return c.guard.max_samples; }, "",
            closed(16, 100000), "most field queries per check");
    return f;
  }();
  return fields;
}

planning::PlannerConfig flightPlannerDefaults() {
  planning::PlannerConfig c;
  // Drone radius 0.35 m + half the diagonal of a 1 m voxel = 1.216 m (docs/design-notes.md).
  c.obstacle_inflation_m = planning::inflationForResolution(RuntimeConfig{}.drone_radius_m, 1.0);
  // Not obstacle_sample_spacing_m: measured with the search sweep, the forest evaluation fell
  // (docs/planning.md, "Long segments").
  // Not escalate_below_clearance_m: measured, it does not reliably free a vehicle held beside a
  // pole and it costs forest runs (docs/planning.md, "Certified but too close to fly").
  return c;
}

vision::VisionConfig flightVisionDefaults() {
  vision::VisionConfig c;
  c.localizer.tracker.detect_every_n_frames = 2;
  // In flight the detector runs every 2nd frame, so a box unconfirmed for 1 s (7 detector
  // runs) is a tracker that slid off the actor (docs/vision.md, forest_biker).
  c.localizer.tracker.max_unconfirmed_s = 1.0;
  // ... and its box is not used as a sighting after 0.4 s (3 detector runs) unconfirmed: the
  // filter coasts through a trunk's occlusion instead of following the slid box.
  c.localizer.measurement_max_unconfirmed_s = 0.4;
  c.localizer.measurement_border_px = 2.0;  // boxes cut by the image: no footprint (vision.md)
  // A target with no forecast to check it against must be seen twice (the simulator's false
  // positives are single-frame boxes, a real network's mostly too).
  c.localizer.tracker.acquire_confirmations = 2;
  // Searching for a lost actor: sweep the camera +-60 deg around the estimate after 1 s, and
  // let the re-acquisition gate grow with the distance the actor can have travelled
  // (docs/vision.md, "Searching for a lost actor").
  c.localizer.gimbal.search_amplitude_rad = 60.0 * M_PI / 180.0;
  c.localizer.reacquire_reach_fraction = 0.5;
  return c;
}

control::TrajectoryFollower::Config flightControlDefaults() {
  control::TrajectoryFollower::Config c;
  c.safety_margin_m = 1.0;
  c.braking_decel_mps2 = 4.0;  // two thirds of the simulated vehicle's 6 m/s^2
  return c;
}

std::optional<std::string> RuntimeConfig::validate() const {
  return runtimeConfigFields().check(*this, "runtime");
}

std::optional<std::string> checkAppConfig(const AppConfig& c) {
  if (const std::string e = c.mapping.validate(); !e.empty()) return e;
  if (auto e = c.planner.validate()) return e;  // "planner.<key> = ..."
  if (auto e = controlConfigFields().check(c.control, "control")) return e;
  if (auto e = c.control.validate()) return e;
  if (auto e = c.runtime.validate()) return e;
  const auto num = [](double v) {
    std::ostringstream s;
    s << v;
    return s.str();
  };
  // Rules between sections: settings each in range that together cannot fly.
  const double res = c.mapping.grid.resolution, trunc = c.mapping.truncation_m;
  // The obstacle cost acts below inflation + epsilon of clearance; the distance map reads at
  // most the truncation, so beyond it the cost has no gradient and the path check cannot
  // certify the inflation.
  const double planner_reach = c.planner.obstacle_inflation_m + c.planner.epsilon_obstacle_m;
  if (planner_reach > trunc) {
    return "mapping.truncation_m = " + num(trunc) +
           ": must be at least planner.obstacle_inflation_m + planner.epsilon_obstacle_m = " +
           num(planner_reach) + " m (with grid.resolution " + num(res) +
           " m the inflation is the drone radius + half a voxel diagonal)";
  }
  // The stopping guard keeps drone radius + half a voxel diagonal; the gate requires its
  // margin. A map that cannot read that far would stop the vehicle everywhere.
  const double guard_reach =
      std::max(c.runtime.drone_radius_m + 0.5 * std::sqrt(3.0) * res, c.control.safety_margin_m);
  if (guard_reach >= trunc) {
    return "mapping.truncation_m = " + num(trunc) +
           ": must exceed what the stopping guard and safety gate need, max(runtime.drone_radius_m "
           "+ half a voxel diagonal, control.safety_margin_m) = " +
           num(guard_reach) + " m";
  }
  if (c.runtime.map_publish_period_s >= c.runtime.max_map_age_s) {
    return "runtime.map_publish_period_s = " + num(c.runtime.map_publish_period_s) +
           ": must be below runtime.max_map_age_s = " + num(c.runtime.max_map_age_s) +
           " (every map would be too old to plan on)";
  }
  return std::nullopt;
}

AppConfig parseAppConfig(const std::string& yaml_text) {
  YAML::Node doc;
  try {
    // One document, bounded (a second one, after `---`, is refused; config_fields.hpp).
    doc = config::loadYamlDocument(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(std::string("malformed YAML: ") + e.what());
  }
  AppConfig cfg;
  if (!doc || doc.IsNull()) return cfg;
  if (!doc.IsMap()) throw std::invalid_argument("config: the top level must be a map of sections");
  static const std::set<std::string> kSections{"mapping", "planner", "vision", "control",
                                               "runtime", "camera",  "dji",    "replay"};
  std::set<std::string> seen;
  for (const auto& kv : doc) {
    // A key that is not a scalar (a list or map used as a key) cannot name a section.
    if (!kv.first.IsScalar())
      throw std::invalid_argument("config: a section name must be a plain word");
    const std::string k = kv.first.as<std::string>();
    // yaml-cpp keeps both entries of a repeated key and doc[k] would read only the first.
    if (!seen.insert(k).second) throw std::invalid_argument(k + ": section given twice");
    if (!kSections.count(k))
      throw std::invalid_argument(
          k +
          ": unknown section (known: mapping, planner, vision, control, runtime, camera, dji, "
          "replay)");
  }
  // Sections read by the adapters' own loaders (drivers, DJI) when the app builds them.
  auto section = [&](const char* name) -> std::string {
    const YAML::Node n = doc[name];
    if (!n || n.IsNull()) return {};
    if (!n.IsMap()) throw std::invalid_argument(std::string(name) + ": must be a map");
    YAML::Emitter out;
    out << n;
    return out.c_str();
  };
  cfg.camera_yaml = section("camera");
  cfg.dji_yaml = section("dji");
  cfg.replay_yaml = section("replay");
  if (doc["mapping"]) cfg.mapping = mapping::mappingConfigFromYaml(doc["mapping"]);
  if (doc["planner"]) cfg.planner = planning::plannerConfigFromYaml(yaml_text, cfg.planner);
  if (doc["vision"]) cfg.vision = vision::parseVisionConfig(yaml_text, cfg.vision);
  controlConfigFields().read(doc["control"], "control", cfg.control);
  runtimeConfigFields().read(doc["runtime"], "runtime", cfg.runtime);
  // The planner's obstacle inflation follows from the map unless the file sets it: the drone's
  // radius plus half a voxel diagonal (distances are between voxel centres).
  const bool inflation_given =
      doc["planner"] && doc["planner"].IsMap() && doc["planner"]["obstacle_inflation_m"];
  if (!inflation_given) {
    cfg.planner.obstacle_inflation_m =
        planning::inflationForResolution(cfg.runtime.drone_radius_m, cfg.mapping.grid.resolution);
  }

  if (auto e = checkAppConfig(cfg)) throw std::invalid_argument(*e);
  return cfg;
}

AppConfig loadAppConfig(const std::string& path) {
  // Refuses a directory, a device (/dev/zero would never end), an unreadable or oversized file
  // and binary data before parsing.
  const std::string text = config::readTextFile(path, "config file");
  // A file with no setting at all is a mistake (the wrong file, a failed copy), not a request
  // for the defaults: run without --config for those.
  {
    std::istringstream lines(text);
    bool any = false;
    for (std::string line; !any && std::getline(lines, line);) {
      const std::size_t b = line.find_first_not_of(" \t\r");
      any = b != std::string::npos && line[b] != '#' && line.compare(b, 3, "---") != 0 &&
            line.compare(b, 3, "...") != 0;
    }
    if (!any)
      throw std::invalid_argument(path +
                                  ": the config file is empty (no section); run without "
                                  "--config for the defaults");
  }
  try {
    AppConfig cfg = parseAppConfig(text);
    cfg.source = path;
    return cfg;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
}

}  // namespace cinepilot::runtime
