// The adapter-section check and the config printers (config_print.hpp).
#include "cinepilot/app/config_print.hpp"

#include <sstream>
#include <stdexcept>

#include "cinepilot/control/dji_vehicle.hpp"
#include "cinepilot/drivers/camera_calibration.hpp"
#include "cinepilot/planning/planner_config_yaml.hpp"
#include "cinepilot/app/run_options.hpp"
#include "cinepilot/record/bag_replay.hpp"

namespace cinepilot::app {
namespace {

struct Adapters {
  drivers::CameraCalibration camera;
  control::DjiConfig dji;
  record::ReplayConfig replay;
};

Adapters parseAdapters(const runtime::AppConfig& c) {
  Adapters a;
  if (!c.camera_yaml.empty()) a.camera = drivers::cameraCalibrationFromYaml(c.camera_yaml);
  if (!c.dji_yaml.empty()) a.dji = control::djiConfigFromYaml(c.dji_yaml, a.dji);
  try {
    if (!c.replay_yaml.empty()) a.replay = record::replayConfigFromYaml(c.replay_yaml);
  } catch (const record::BagError& e) {
    // A config error like the others: exit 2, not a failed part.
    throw std::invalid_argument(e.what());
  }
  return a;
}

}  // namespace

void checkAdapterSections(const runtime::AppConfig& config) { parseAdapters(config); }

std::string effectiveConfigYaml(const runtime::AppConfig& c, const sim::Scenario* scenario) {
  const Adapters a = parseAdapters(c);
  std::ostringstream os;
  os << "# cinepilot effective configuration (from " << c.source
     << "); every key with its unit and range, docs/config.md\n";
  os << config::printYaml(mapping::mappingConfigFields().list(), &c.mapping, "mapping");
  os << config::printYaml(planning::plannerConfigFields().list(), &c.planner, "planner");
  os << config::printYaml(vision::visionConfigFields().list(), &c.vision, "vision");
  os << config::printYaml(runtime::controlConfigFields().list(), &c.control, "control");
  os << config::printYaml(runtime::runtimeConfigFields().list(), &c.runtime, "runtime");
  os << config::printYaml(drivers::cameraCalibrationFields().list(), &a.camera, "camera");
  os << config::printYaml(control::djiConfigFields().list(), &a.dji, "dji");
  os << config::printYaml(record::replayConfigFields().list(), &a.replay, "replay");
  if (scenario) {
    os << "\n# scenario " << scenario->source << " (a separate file, --scenario)\n";
    std::istringstream lines(config::printYaml(sim::scenarioFields().list(), scenario, ""));
    // Commented out, so the whole output stays a loadable config file.
    for (std::string line; std::getline(lines, line);) os << "# " << line << "\n";
  }
  return os.str();
}

std::string configReferenceMarkdown() {
  const runtime::AppConfig c;
  const Adapters a;
  const sim::Scenario sc = sim::defaultScenario();
  const sim::RandomTreesSpec trees;
  std::ostringstream os;
  os << "# Configuration reference\n\n"
        "Generated from the code by `cinepilot --print-config-markdown > docs/config.md`; do not\n"
        "edit by hand. Every key below is read through one field list per config struct\n"
        "(`include/cinepilot/core/config_fields.hpp`), which also checks structs built in code\n"
        "and prints the effective configuration (`cinepilot --print-config [--config FILE]\n"
        "[--scenario FILE]`).\n\n"
        "Rules for every key:\n\n"
        "- Numbers must be finite: `.nan`, `.inf` and values beyond the range are refused.\n"
        "  Integer keys take integral values only (`50`, `50.0` and `5e1` are 50; `2.5` is\n"
        "  refused).\n"
        "- An unknown key is refused with the list of the keys known at that level.\n"
        "- A bad value ends `cinepilot` before any work with exit code 2 and one line naming the\n"
        "  full key, the value as written and the rule, e.g.\n"
        "  `cinepilot: error: mapping.grid.resolution = 100: must be a finite number in [0.01, "
        "10]`.\n"
        "- Missing keys keep the defaults listed here (the flight program's defaults: the "
        "planner's\n"
        "  obstacle inflation follows from `runtime.drone_radius_m` and `mapping.grid.resolution`\n"
        "  unless set; vision runs the detector every 2nd frame).\n\n"
        "Rules between keys, checked after the keys themselves:\n\n"
        "- `mapping.free_threshold` < 127 < `mapping.occupied_threshold`;\n"
        "  `mapping.truncation_m` is at most 127 voxels;\n"
        "  the grid holds at most "
     << mapping::MappingConfig::kMaxVoxels << " voxels (" << mapping::MappingConfig::kBytesPerVoxel
     << " bytes each, worst case), checked before any allocation.\n"
        "- `mapping.truncation_m` >= `planner.obstacle_inflation_m` + "
        "`planner.epsilon_obstacle_m`\n"
        "  (the obstacle cost needs distances that far) and > max(`runtime.drone_radius_m` + half "
        "a\n"
        "  voxel diagonal, `control.safety_margin_m`) (the stopping guard and the safety gate).\n"
        "- `runtime.map_publish_period_s` < `runtime.max_map_age_s` and below the run's duration\n"
        "  (else no map is ever fresh enough to plan on).\n"
        "- `planner.n` * (`planner.obstacle_samples_per_segment` + `planner.occlusion_samples`) <= "
     << planning::PlannerConfig::kMaxMapSamples
     << " (the planner's buffers);\n"
        "  `planner.cold_starts` distinct.\n"
        "- `control.max_segment_samples` >= `control.min_segment_samples`; `dji.*` also the SDK's\n"
        "  baud rates and per-topic rate limits; `vision.gimbal.min_pitch_rad` < `max_pitch_rad`.\n"
        "- Scenario: the drone starts above the ground inside the world box and inside the map\n"
        "  (`mapping.grid`), and the actor's path stays inside the map; otherwise nothing could "
        "be\n"
        "  planned and the run is refused.\n\n"
        "## Config file (`--config`, e.g. config/cinepilot.yaml)\n\n"
        "Sections: `mapping`, `planner`, `vision`, `control`, `runtime`, `camera`, `dji`,\n"
        "`replay`; all optional. Angles given as `*_deg` are stored in radians; the vision angle\n"
        "keys exist in both spellings (`*_rad`, `*_deg`).\n\n";
  const auto section = [&os](const char* title, const std::string& table) {
    os << "### " << title << "\n\n" << table << "\n";
  };
  section("mapping",
          config::printMarkdown(mapping::mappingConfigFields().list(), &c.mapping, "mapping"));
  section("planner",
          config::printMarkdown(planning::plannerConfigFields().list(), &c.planner, "planner"));
  section("vision",
          config::printMarkdown(vision::visionConfigFields().list(), &c.vision, "vision"));
  section("control",
          config::printMarkdown(runtime::controlConfigFields().list(), &c.control, "control"));
  section("runtime",
          config::printMarkdown(runtime::runtimeConfigFields().list(), &c.runtime, "runtime"));
  section("camera (real camera calibration)",
          config::printMarkdown(drivers::cameraCalibrationFields().list(), &a.camera, "camera"));
  section("dji (DJI Onboard-SDK adapter)",
          config::printMarkdown(control::djiConfigFields().list(), &a.dji, "dji"));
  section("replay (`--replay` bags from other systems)",
          config::printMarkdown(record::replayConfigFields().list(), &a.replay, "replay"));
  os << "## Scenario files (`--scenario`, config/scenarios/)\n\n"
        "Defaults are those of the built-in default scenario (config/scenarios/default.yaml) "
        "where\n"
        "it sets a key. `actor.path` is required.\n\n";
  section("scalar keys", config::printMarkdown(sim::scenarioFields().list(), &sc, ""));
  section("world.random_trees",
          config::printMarkdown(sim::randomTreesFields().list(), &trees, "world.random_trees"));
  os << "### world.obstacles\n\n"
        "Each entry is a map with `type` and the keys of that type (coordinates in "
        "[-1000000, 1000000] m,\nradii in (0, 1000] m):\n\n"
        "| type | keys |\n|---|---|\n"
        "| `box` | `min: [x, y, z]`, `max: [x, y, z]` (above min on every axis) |\n"
        "| `cylinder` | `center: [x, y]`, `radius`, `height` in (0, 10000], `base` in [-10000, "
        "10000] (default 0) |\n"
        "| `sphere` | `center: [x, y, z]`, `radius` |\n"
        "| `wire` | `from: [x, y, z]`, `to: [x, y, z]` (distinct), `radius` |\n";
  const RunOptions flags;
  os << "\n## Command-line flags\n\n"
        "Read through the same kind of field list (`app::runOptionFields()`, "
        "src/app/run_options.cpp), which\n"
        "also writes `cinepilot --help`. A number must be the whole value in decimal notation "
        "(`20`, `2.5e1`;\n"
        "`nan`, `inf`, `0x14`, `20s`, `1e999` and an empty value are refused); a flag that takes "
        "one value\n"
        "may be given once. A bad value, a bad combination (e.g. `--actor-noise` without\n"
        "`--ground-truth-actor`, `--replay` with `--lidar`) or an input that cannot produce a "
        "useful run\n"
        "(the drone or the actor's path outside `mapping.grid`, a map published less often than "
        "the run\n"
        "lasts, a missing `--detector dnn` model, a bag `--replay` cannot open) ends `cinepilot` "
        "before any\n"
        "work with exit code 2 and one line, e.g.\n"
        "`cinepilot: error: --duration = nan: must be a finite number in [0.001, 86400]`.\n\n"
     << config::printMarkdown(runOptionFields().list(), &flags, "") << "\n"
     << "`--print-config` and `--print-config-markdown` print and exit; `--help` lists the "
        "flags.\n";
  return os.str();
}

}  // namespace cinepilot::app
