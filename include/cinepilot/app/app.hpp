#pragma once
/// @file
/// The composition: turns the command line and the config into sources + stages + a flight
/// interface (+ the simulator's evaluator), runs them on an executor, and writes the report.
/// The `cinepilot` executable is a thin layer over `runCinepilot`.

#include <functional>
#include <optional>
#include <string>

#include "cinepilot/app/evaluation.hpp"
#include "cinepilot/app/run_options.hpp"
#include "cinepilot/runtime/app_config.hpp"
#include "cinepilot/runtime/executor.hpp"
#include "cinepilot/sim/scenario.hpp"

namespace cinepilot::app {

/// What was flown and how, for the report.
struct RunContext {
  std::string label;           ///< the scenario's source, or the sources' names
  std::string shot_type;       ///< the shot flown (after --shot overrides)
  ShotSpec shot;
  std::string map_mode;        ///< "online" | "ground-truth"
  std::string actor_mode;      ///< "vision" | "ground-truth"
  std::string detector_name;
  std::string flight_name;
  double actor_noise_m = 0;    ///< applied noise (0 unless the ground-truth actor is used)
  bool simulated = false;
  bool camera_calibration_fallback = false;
  /// The planner configuration the run planned with (`PlannerConfig::toString`): the config's,
  /// with the simulated vehicle's speed limit applied in simulation.
  std::string planner_config;
};

struct RunOutcome {
  runtime::RunResult result;
  RunContext context;
  std::optional<Evaluation> evaluation;  ///< simulation only
  runtime::PlanningStage::Counters planning;
  runtime::MappingStage::Counters mapping;
  control::TrajectoryFollower::Stats follower;
  std::size_t occupied_voxels = 0;       ///< final online map
  std::vector<Eigen::Vector3d> occupied_cells_W;  ///< for the top-down picture (above 0.5 m)
  std::string recording_path;             ///< --record: the bag written
  std::uint64_t recording_dropped = 0;    ///< messages the recorder's full queue dropped
  std::string report_json;
};

/// Builds and runs the pipeline, then writes report.json (and pictures) into options.out_dir.
/// @param on_ready called once every source has delivered and every stage has run
///        (systemd READY=1).
/// @throws std::invalid_argument for bad options, config or combinations (before any work),
///         std::runtime_error when a part cannot start (missing model, device, SDK) or the
///         report cannot be written. A stage failure does not throw: see result.status.
RunOutcome runCinepilot(const RunOptions& options, const runtime::AppConfig& config,
                        const runtime::ProgressFn& progress = {},
                        const std::function<void()>& on_ready = {});

/// Checks the output folder before a run (creatable, writable) and moves a previous
/// report.json aside (to report.previous.json), so a killed run never leaves an old report
/// looking current. @throws std::invalid_argument naming the folder and the reason.
void prepareOutputDir(const std::string& dir);

/// Writes report.json (atomically) and, if enabled, topdown.png and timeline.png.
/// @return the report as JSON text. @throws std::runtime_error on a failed write.
std::string writeReport(const RunOutcome& outcome, const RunOptions& options,
                        const runtime::AppConfig& config, const sim::World* world);

}  // namespace cinepilot::app
