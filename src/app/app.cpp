#include "cinepilot/app/app.hpp"
#include "cinepilot/app/config_print.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <stdexcept>

#include <opencv2/core/utility.hpp>

#include "cinepilot/control/dji_vehicle.hpp"
#include "cinepilot/control/fixed_pose_flight.hpp"
#include "cinepilot/core/log.hpp"
#include "cinepilot/drivers/camera_calibration.hpp"
#include "cinepilot/drivers/vlp16_source.hpp"
#include "cinepilot/runtime/systemd_notify.hpp"
#include "cinepilot/sim/simulated_world.hpp"
#include "cinepilot/vision/dnn_detector.hpp"
#include "cinepilot/record/bag_recorder.hpp"
#include "cinepilot/record/bag_replay.hpp"
#include "cinepilot/sim/simulated_detector.hpp"
#include "sources.hpp"

#include <nlohmann/json.hpp>

namespace cinepilot::app {
namespace {

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument(what); }

bool startsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

// Everything one run owns. Destroyed in reverse order: stages, then sources and the world.
struct Parts {
  std::unique_ptr<sim::SimulatedWorld> world;
  std::unique_ptr<ScanSource> lidar_owned;
  std::unique_ptr<FrameSource> camera_owned;
  std::unique_ptr<control::FlightInterface> flight_owned;
  ScanSource* lidar = nullptr;
  FrameSource* camera = nullptr;
  control::FlightInterface* flight = nullptr;
  std::unique_ptr<runtime::MappingStage> mapping;
  std::unique_ptr<runtime::ActorStage> actor;
  std::unique_ptr<FrameSaver> saver;
  std::unique_ptr<runtime::PlanningStage> planning;
  std::unique_ptr<runtime::ControlStage> control;
  std::unique_ptr<SimEvaluator> evaluator;
  std::shared_ptr<const MapSnapshot> fixed_map;
  std::unique_ptr<record::BagReplay> replay;
  std::unique_ptr<runtime::RunHooks> replay_hooks;
  std::unique_ptr<record::BagRecorder> recorder;
};

// Replay: each executor step moves the recorded vehicle state stream on.
class ReplayHooks final : public runtime::RunHooks {
 public:
  explicit ReplayHooks(record::ReplayFlight& flight) : flight_(flight) {}
  void advance(double dt_s) override {
    t_s_ += dt_s;
    flight_.advanceTo(t_s_);
  }

 private:
  record::ReplayFlight& flight_;
  double t_s_ = 0;
};

// The simulated detector on a replay: the recorded true box of each frame, perturbed exactly as
// in the recorded run (same spec and seed, same sequence of calls).
class ReplayTruthDetector final : public vision::Detector {
 public:
  ReplayTruthDetector(const record::BagReplay& replay, const sim::DetectorSpec& spec,
                      std::uint64_t seed, int class_id)
      : replay_(replay), inner_(spec, seed), class_id_(class_id) {}
  std::vector<vision::Detection> detect(const cv::Mat& bgr) override {
    inner_.setTruth(std::nullopt, class_id_);
    return inner_.detect(bgr);
  }
  std::vector<vision::Detection> detect(const cv::Mat& bgr, double stamp_s) override {
    const auto t = replay_.truthBoxAt(stamp_s);
    inner_.setTruth(t && t->detectable ? t->box_px : std::nullopt, class_id_);
    return inner_.detect(bgr);
  }
  std::string name() const override { return "sim (recorded truth)"; }

 private:
  const record::BagReplay& replay_;
  sim::SimulatedDetector inner_;
  int class_id_;
};

// A map published less often than the run lasts is never published: nothing could be planned.
void checkMapPublishedWithin(const runtime::RuntimeConfig& rt, double duration_s,
                             const RunOptions& options) {
  if (options.ground_truth_map || options.hover || rt.map_publish_period_s < duration_s) return;
  bad("runtime.map_publish_period_s = " + config::formatValue(rt.map_publish_period_s) +
      ": must be below the run's duration (" + config::formatValue(duration_s) +
      " s), else no map is published");
}

// One line for a message from a library (rosbag, OpenCV): newlines become spaces.
std::string oneLine(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

// Whether the run will use the detector network whatever else it finds: --detector dnn, or
// auto on real sensors. (auto on a replay depends on the bag's truth topic.)
bool dnnCertain(const RunOptions& options) {
  return options.detector == "dnn" ||
         (options.detector == "auto" && !options.simulated() && options.replay_path.empty());
}

// The detector network, built before any other part: a missing or broken model file is a bad
// input (exit 2), found before the world is built or a sensor opened.
std::shared_ptr<vision::Detector> makeNetworkDetector(const runtime::AppConfig& config) {
  const vision::DetectorConfig& dc = config.vision.detector;
  if (dc.type != "hog" && !dc.allow_hog_fallback) {
    const bool centernet = dc.type == "centernet";
    const std::string& path = centernet ? dc.centernet.model_path : dc.dnn.model_path;
    const std::string key =
        centernet ? "vision.detector.centernet.model_path" : "vision.detector.model_path";
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
      bad("--detector dnn: " + key + " = " + path +
          ": no such model file (bash tools/models/fetch_models.sh fetches it)");
    }
  }
  std::string error;
  std::unique_ptr<vision::Detector> d = vision::makeDetector(dc, &error);
  if (!d) bad("--detector dnn: " + oneLine(error));
  if (!error.empty()) log::warn("detector: {}", oneLine(error));
  return d;
}

}  // namespace

void RunOptions::validate() const {
  // Every flag's own range, choices and rule (the same list the parser reads through).
  if (auto e = config::validate(runOptionFields().list(), this, "")) bad(*e);
  const bool lidar_sim = lidar == "sim";
  const bool camera_sim = camera == "sim";
  if (startsWith(flight, "fixed:")) control::FixedPoseFlight::fromSpec(flight.substr(6));  // throws
  if (!replay_path.empty()) {
    if (!lidar_sim || !camera_sim || flight != "sim") {
      bad("--replay makes the bag the LiDAR, camera and vehicle: drop --lidar, --camera and --flight");
    }
    if (ground_truth_map || ground_truth_actor) {
      bad("--ground-truth-map / --ground-truth-actor need the simulator, not a replay");
    }
    if (!record_path.empty() && record_path == replay_path) bad("--record must not overwrite the --replay bag");
  } else if (simulated()) {
    if (!lidar_sim || !camera_sim) {
      bad("--flight sim flies the simulator, whose LiDAR and camera are simulated too: use "
          "--lidar sim --camera sim, or a real vehicle (--flight fixed:... or dji) with real "
          "sensors");
    }
  } else {
    if (lidar_sim || camera_sim) {
      bad("--lidar sim / --camera sim need the simulated world (--flight sim); with --flight " +
          flight + " give real sensors (--lidar vlp16:..., --camera v4l2:|gst:|file:...)");
    }
    if (ground_truth_map || ground_truth_actor) {
      bad("--ground-truth-map / --ground-truth-actor exist only in simulation (--flight sim)");
    }
    if (detector == "sim") bad("--detector sim needs the simulator's truth: use --detector dnn");
    if (!scenario_path.empty()) bad("--scenario describes a simulated world: it needs --flight sim (or --replay)");
    if (flight == "dji" && !realtime) bad("--flight dji flies a real vehicle: add --realtime");
  }
  if (actor_noise_m > 0 && !ground_truth_actor) {
    bad("--actor-noise applies to the ground-truth actor only: add --ground-truth-actor");
  }
  if (record_lossless && record_path.empty()) bad("--record-lossless needs --record PATH.bag");
  if (record_images != "auto" && record_path.empty()) bad("--record-images needs --record PATH.bag");
  if (record_lossless && record_images != "auto" && record_images != "png")
    bad("--record-lossless (png) contradicts --record-images " + record_images);
  if (frames_every != 1 && frames_dir.empty()) bad("--save-frames-every needs --save-frames DIR");
  for (const std::string& f : faults) {
    const runtime::Fault fault = runtime::parseFault(f);  // checked above; the type matters here
    if (fault.type == runtime::FaultType::kActorHidden && !simulated()) {
      bad("--fault " + f + ": actor_hidden needs the simulator (--flight sim)");
    }
  }
}

void prepareOutputDir(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) bad("--out: cannot create '" + dir + "': " + ec.message());
  const fs::path probe = fs::path(dir) / ".cinepilot-write-test";
  {
    std::ofstream out(probe);
    out << "x";
    if (!out.good()) bad("--out: '" + dir + "' is not writable");
  }
  fs::remove(probe, ec);
  const fs::path report = fs::path(dir) / "report.json";
  if (fs::exists(report)) {
    fs::rename(report, fs::path(dir) / "report.previous.json", ec);
    if (ec) bad("--out: cannot move the previous report aside: " + ec.message());
  }
}

RunOutcome runCinepilot(const RunOptions& options, const runtime::AppConfig& config,
                        const runtime::ProgressFn& progress, const std::function<void()>& on_ready) {
  options.validate();
  // Config built in code is held to the same field ranges and cross-section rules as a file.
  if (auto e = runtime::checkAppConfig(config)) bad(*e);
  checkAdapterSections(config);
  if (options.duration_s) checkMapPublishedWithin(config.runtime, *options.duration_s, options);
  sim::Scenario scenario;
  std::vector<runtime::Fault> scenario_faults;  // the scenario's `faults:` (simulation)
  // The scenario (simulation; on a replay it gives the shot and the simulated detector's spec)
  // is read and checked before anything is created or written, the output folder included.
  if (options.simulated() || !options.replay_path.empty()) {
    scenario = options.scenario_path.empty() ? sim::defaultScenario()
                                             : sim::loadScenario(options.scenario_path);
  }
  if (options.simulated()) {
    if (options.duration_s) scenario.duration_s = *options.duration_s;
    if (options.shot_type) {
      scenario.shot.type = *options.shot_type;
      scenario.shot.spec.phi = ShotSpec::preset(*options.shot_type).phi;
    }
    if (options.shot_distance_m) scenario.shot.spec.rho = *options.shot_distance_m;
    if (options.shot_tilt_rad) scenario.shot.spec.theta = *options.shot_tilt_rad;
    // Inputs that cannot produce a useful run are refused before any work.
    const mapping::GridSpec& g = config.mapping.grid;
    const Eigen::Vector3d gmax = g.origin + g.resolution * g.size.cast<double>();
    auto inGrid = [&](const Eigen::Vector3d& q) {
      return (q.array() > g.origin.array()).all() && (q.array() < gmax.array()).all();
    };
    if (!inGrid(scenario.drone.start_m)) {
      bad("the drone's start (" + std::to_string(scenario.drone.start_m.x()) + ", " +
          std::to_string(scenario.drone.start_m.y()) + ", " +
          std::to_string(scenario.drone.start_m.z()) +
          ") is outside the map (mapping.grid): nothing could be planned");
    }
    for (const auto& q : scenario.actor.path) {
      if (!inGrid(Eigen::Vector3d(q.x(), q.y(), g.origin.z() + 0.5 * (gmax.z() - g.origin.z())))) {
        bad("the actor's path leaves the map (mapping.grid) at (" + std::to_string(q.x()) + ", " +
            std::to_string(q.y()) + ")");
      }
    }
    checkMapPublishedWithin(config.runtime, scenario.duration_s, options);
    for (std::size_t i = 0; i < scenario.faults.size(); ++i) {
      try {
        scenario_faults.push_back(runtime::parseFault(scenario.faults[i]));
      } catch (const std::invalid_argument& e) {
        bad(scenario.source + ": faults[" + std::to_string(i) + "]: " + e.what());
      }
    }
  }
  if (!options.frames_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(options.frames_dir, ec);
    if (ec) bad("--save-frames: cannot create '" + options.frames_dir + "': " + ec.message());
  }
  prepareOutputDir(options.out_dir);
  if (!options.record_path.empty()) {
    // The recorder opens its bag after the world is built; a path it cannot create is found
    // now. A file that did not exist is removed again.
    const bool existed = std::filesystem::exists(options.record_path);
    std::ofstream probe(options.record_path, std::ios::app);
    if (!probe) bad("--record " + options.record_path + ": cannot create the file");
    probe.close();
    if (!existed) std::filesystem::remove(options.record_path);
  }
  std::shared_ptr<vision::Detector> network;
  if (!options.ground_truth_actor && dnnCertain(options)) network = makeNetworkDetector(config);
  const runtime::RuntimeConfig& rt = config.runtime;
  // Lock-step runs must not depend on OpenCV's thread pool: how it splits work (and breaks
  // ties) can vary with load, and one CI run saw a vision estimate differ between two
  // identical runs. Run OpenCV on the calling thread; the pipeline's own threads still run in
  // parallel. runtime.lockstep_opencv_threads > 0 trades that for speed with the network.
  if (!options.realtime) cv::setNumThreads(rt.lockstep_opencv_threads);
#if defined(__SANITIZE_THREAD__)
  // Under ThreadSanitizer real-time runs too: OpenCV's pool is TBB (uninstrumented), whose
  // hand-over of a parallel_for_ region to a worker TSan cannot see, so every image a stage
  // thread passes to the pool was reported as a race (docs/testing.md, "Sanitizer results").
  // On the calling thread, OpenCV's work is ordered by the pipeline's own synchronisation,
  // which is what TSan is here to check.
  cv::setNumThreads(0);
#endif

  RunOutcome outcome;
  RunContext& ctx = outcome.context;
  ctx.simulated = options.simulated();
  Parts p;
  runtime::ExecutorConfig ecfg;
  SourceOptions sopt;
  sopt.pace_realtime = options.realtime;
  double duration = std::numeric_limits<double>::infinity();

  // ---- sources and vehicle ----------------------------------------------------------------
  if (ctx.simulated) {
    sim::SimulatedWorld::Options wopt;
    wopt.T_B_L = config.mapping.T_B_L();
    wopt.ground_truth_truncation_m = config.mapping.truncation_m;
    p.world = std::make_unique<sim::SimulatedWorld>(scenario, wopt);
    p.lidar = &p.world->lidar();
    p.camera = &p.world->camera();
    p.flight = &p.world->flight();
    duration = scenario.duration_s;
    ctx.label = scenario.source;
    ctx.shot_type = scenario.shot.type;
    ctx.shot = scenario.shot.spec;
    ecfg.lidar_period_s = 1.0 / scenario.sensors.lidar.rate_hz;
    ecfg.camera_period_s = 1.0 / scenario.sensors.camera.rate_hz;
  } else if (!options.replay_path.empty()) {
    // The scenario (default or --scenario) gives what a recording does not hold: the shot and
    // the simulated detector's spec and seed.
    record::ReplayConfig rcfg;
    if (!config.replay_yaml.empty()) rcfg = record::replayConfigFromYaml(config.replay_yaml, rcfg);
    // A bag that cannot be opened or read (missing, not a bag, truncated, damaged) is a bad
    // input: exit 2 with the reason, before any work.
    try {
      p.replay = std::make_unique<record::BagReplay>(options.replay_path, rcfg);
      p.lidar_owned = p.replay->scanSource(sopt);
      p.camera_owned = p.replay->frameSource(sopt);
    } catch (const std::exception& e) {
      bad("--replay " + options.replay_path + ": " + oneLine(e.what()));
    }
    for (const std::string& w : p.replay->warnings()) log::warn("replay: {}", w);
    p.lidar = p.lidar_owned.get();
    p.camera = p.camera_owned.get();
    std::unique_ptr<record::ReplayFlight> rf;
    try {
      rf = p.replay->flight();
    } catch (const std::exception& e) {
      bad("--replay " + options.replay_path + ": " + oneLine(e.what()));
    }
    p.replay_hooks = std::make_unique<ReplayHooks>(*rf);
    p.flight_owned = std::move(rf);
    p.flight = p.flight_owned.get();
    if (options.duration_s) duration = *options.duration_s;
    ctx.label = "replay of " + options.replay_path;
    ctx.shot_type = options.shot_type.value_or(scenario.shot.type);
    ctx.shot = scenario.shot.spec;
    if (options.shot_type) ctx.shot.phi = ShotSpec::preset(*options.shot_type).phi;
    if (options.shot_distance_m) ctx.shot.rho = *options.shot_distance_m;
    if (options.shot_tilt_rad) ctx.shot.theta = *options.shot_tilt_rad;
    ecfg.lidar_period_s = 1.0 / scenario.sensors.lidar.rate_hz;
    ecfg.camera_period_s = 1.0 / scenario.sensors.camera.rate_hz;
  } else {
    p.lidar_owned = makeLidarSource(options.lidar, config, sopt);
    p.camera_owned = makeCameraSource(options.camera, options.camera_fps, sopt);
    p.lidar = p.lidar_owned.get();
    p.camera = p.camera_owned.get();
    if (startsWith(options.flight, "fixed:")) {
      p.flight_owned = std::make_unique<control::FixedPoseFlight>(
          control::FixedPoseFlight::fromSpec(options.flight.substr(6)));
    } else {
      p.flight_owned = makeDjiFlight(config);
    }
    p.flight = p.flight_owned.get();
    if (options.duration_s) duration = *options.duration_s;
    ctx.label = p.lidar->name() + " + " + p.camera->name();
    ctx.shot_type = options.shot_type.value_or("left");
    ctx.shot = ShotSpec::preset(ctx.shot_type);
    if (options.shot_distance_m) ctx.shot.rho = *options.shot_distance_m;
    if (options.shot_tilt_rad) ctx.shot.theta = *options.shot_tilt_rad;
    ecfg.lidar_period_s = 0.1;
    ecfg.camera_period_s = 1.0 / options.camera_fps;
  }
  ctx.flight_name = p.flight->name();

  // ---- stages ---------------------------------------------------------------------------------
  runtime::MappingStage::Config mcfg;
  mcfg.publish_period_s = rt.map_publish_period_s;
  mcfg.publish = !options.ground_truth_map;
  // Lock-step and real time share the deterministic work budget (mapping.distance_budget).
  mcfg.distance_update = runtime::MappingStage::DistanceUpdate::kBudgeted;
  p.mapping = std::make_unique<runtime::MappingStage>(config.mapping, mcfg);
  if (options.ground_truth_map) {
    auto snap = std::make_shared<MapSnapshot>();
    // The world outlives the run; the snapshot does not own the field.
    snap->field = std::shared_ptr<const SignedDistanceField>(
        std::shared_ptr<void>(), &p.world->groundTruthField());
    snap->timestamp = std::numeric_limits<double>::infinity();  // never stale
    snap->resolution_m = 0;
    p.fixed_map = snap;
  }
  ctx.map_mode = options.ground_truth_map ? "ground-truth" : "online";

  const planning::PlannerConfig& pcfg = config.planner;
  runtime::VisionStage::Config vcfg;
  vcfg.forecast_n = pcfg.n + 10;
  vcfg.forecast_dt_s = pcfg.dt;
  vcfg.default_frame_period_s = ecfg.camera_period_s;
  if (options.ground_truth_actor) {
    vision::ActorFilterConfig fcfg = config.vision.localizer.filter;
    fcfg.model = vision::motionModelForClass(p.world->actorClassId());
    p.actor = std::make_unique<OracleActorStage>(*p.world, fcfg, options.actor_noise_m,
                                                 scenario.world.seed + 31, vcfg.forecast_n,
                                                 vcfg.forecast_dt_s, vcfg.mount);
    ctx.actor_mode = "ground-truth";
    ctx.detector_name = "none (ground-truth actor)";
    ctx.actor_noise_m = options.actor_noise_m;
  } else {
    const bool replay_truth = p.replay && !p.replay->truthBoxes().empty();
    const std::string det = options.detector == "auto" ? (ctx.simulated || replay_truth ? "sim" : "dnn")
                                                       : options.detector;
    std::shared_ptr<vision::Detector> detector;
    if (det == "sim" && p.world) {
      detector = p.world->makeDetector();
    } else if (det == "sim") {
      if (!replay_truth) {
        throw std::invalid_argument("--detector sim on a replay needs the recording's /truth/camera/box topic");
      }
      detector = std::make_shared<ReplayTruthDetector>(*p.replay, scenario.sensors.detector,
                                                       scenario.world.seed + 23,
                                                       sim::cocoClassId(scenario.actor.kind));
    } else {
      std::shared_ptr<vision::Detector> d = network ? network : makeNetworkDetector(config);
      if (ctx.simulated && p.world && !p.world->cameraSimulator().rendersPhotos(scenario.actor.kind)) {
        log::warn("--detector dnn will not work well: the simulator draws its procedural actor ({}), which the "
                  "network recognises in few frames; run `bash tools/setup.sh` for the photo cut-outs",
                  p.world->cameraSimulator().photoStatus().empty() ? "no cut-out of this actor kind"
                                                                   : p.world->cameraSimulator().photoStatus());
      }
      detector = std::move(d);
    }
    ctx.detector_name = detector->name();
    ctx.actor_mode = "vision";
    if (ctx.simulated) {
      p.actor = std::make_unique<runtime::VisionStage>(config.vision.localizer,
                                                       p.world->cameraModel(), detector, vcfg);
    } else if (p.replay && p.replay->cameraModel()) {
      p.actor = std::make_unique<runtime::VisionStage>(config.vision.localizer,
                                                       *p.replay->cameraModel(), detector, vcfg);
    } else {
      p.actor = makeCameraVisionStage(config, detector, vcfg, &ctx.camera_calibration_fallback);
    }
  }
  runtime::ActorStage* actor = p.actor.get();
  if (!options.frames_dir.empty()) {
    p.saver = std::make_unique<FrameSaver>(*p.actor, options.frames_dir, options.frames_every,
                                           p.world.get());
    actor = p.saver.get();
  }
  runtime::PlanningStage::Config plcfg;
  plcfg.shot = ctx.shot;
  plcfg.max_estimate_age_s = rt.max_estimate_age_s;
  plcfg.max_map_age_s = rt.max_map_age_s;
  plcfg.enabled = !options.hover;
  // In simulation the planner's speed limit is at most the simulated vehicle's: a plan faster
  // than the vehicle can fly is one it falls behind (docs/planning.md, "Speed-limit cost").
  planning::PlannerConfig planner_run = pcfg;
  if (ctx.simulated)
    planner_run.max_speed_mps = std::min(planner_run.max_speed_mps, scenario.drone.max_speed_mps);
  ctx.planner_config = planner_run.toString();
  // The stopping guard's bounds follow from what this run flies on: the map's resolution (0
  // for the exact ground-truth field), the vehicle's radius and acceleration limit, and the
  // command latency (one control period + one executor step of latching).
  control::TrajectoryFollower::Config ccfg = config.control;
  ccfg.guard.map_resolution_m = options.ground_truth_map ? 0.0 : config.mapping.grid.resolution;
  ccfg.guard.drone_radius_m = rt.drone_radius_m;
  ccfg.guard.latency_s = 1.0 / ccfg.rate_hz + rt.sim_step_s;
  if (ctx.simulated) {
    ccfg.guard.max_accel_mps2 = scenario.drone.max_acceleration_mps2;
    ccfg.guard.decel_mps2 = std::min(ccfg.guard.decel_mps2, scenario.drone.max_acceleration_mps2);
  }
  p.control = std::make_unique<runtime::ControlStage>(ccfg, rt.refusal_time_constant_s);
  // Unsticking: the clearance the follower flies is the larger of its setpoint margin and the
  // stopping guard's requirement (drone radius + the map's error bound).
  if (rt.unstick_refusal > 0) {
    plcfg.unstick_refusal = rt.unstick_refusal;
    plcfg.unstick_clearance_m =
        std::max(ccfg.safety_margin_m,
                 ccfg.guard.enabled ? control::StoppingGuard(ccfg.guard).requiredClearance() : 0.0);
  }
  p.planning = std::make_unique<runtime::PlanningStage>(planner_run, plcfg);
  if (p.world) {
    p.evaluator = std::make_unique<SimEvaluator>(*p.world, ctx.shot, rt.drone_radius_m, p.fixed_map);
  }

  {
    std::string error;
    if (!p.flight->start(&error)) throw std::runtime_error("--flight " + options.flight + ": " + error);
  }

  // ---- executor -------------------------------------------------------------------------------
  ecfg.step_s = rt.sim_step_s;
  ecfg.duration_s = duration;
  ecfg.planner_rate_hz = rt.planner_rate_hz;
  ecfg.control_rate_hz = config.control.rate_hz;
  ecfg.scan_ring_capacity = static_cast<std::size_t>(rt.ring_capacity);
  ecfg.progress_period_s = rt.progress_period_s;
  ecfg.stage_stuck_after_s = rt.stage_stuck_after_s;
  // Real sensors: their stamps and the vehicle states on one time line from the moment the
  // sources were opened. (The simulator and a replay keep their own time from zero.)
  if (!ctx.simulated && !p.replay) ecfg.clock_origin = sopt.origin;
  ecfg.watchdog_interval_s = runtime::watchdogInterval();
  ecfg.on_ready = on_ready;
  ecfg.stop_requested = options.stop_requested;
  ecfg.progress = progress;
  for (const std::string& f : options.faults) ecfg.faults.push_back(runtime::parseFault(f));
  ecfg.faults.insert(ecfg.faults.end(), scenario_faults.begin(), scenario_faults.end());

  if (!options.record_path.empty()) {
    record::RecorderConfig rc;
    rc.T_B_L = config.mapping.T_B_L();
    // Lock-step: lossless raw frames (the tracker runs on the pixels: a JPEG round trip
    // changes them and the replay then drifts from the run) at the lowest writer cost. Real
    // time: JPEG, a flight's bandwidth (a real-time run is not reproducible bit for bit anyway).
    const std::string images = options.record_lossless     ? "png"
                               : options.record_images == "auto" ? (options.realtime ? "jpeg" : "raw")
                                                                 : options.record_images;
    rc.image_format = images == "png"    ? record::ImageFormat::kPng
                      : images == "jpeg" ? record::ImageFormat::kJpeg
                                         : record::ImageFormat::kRaw;
    // A real camera: its mount from the `camera:` section (the simulator's is the default).
    std::optional<drivers::CameraCalibration> real_camera;
    if (!p.world && !p.replay) {
      real_camera = drivers::cameraCalibrationFromYaml(config.camera_yaml);
      rc.T_G_C = real_camera->T_G_C();
    }
    // Lock-step runs are recorded completely (the run waits for the writer); in real time a
    // full queue drops and counts, and the count is in the report.
    rc.block_when_full = !options.realtime;
    nlohmann::json info = {{"label", ctx.label}, {"lidar", options.lidar}, {"camera", options.camera},
                           {"flight", options.flight}, {"realtime", options.realtime},
                           {"scenario", options.scenario_path}};
    rc.run_info_json = info.dump();
    p.recorder = std::make_unique<record::BagRecorder>(options.record_path, rc);
    if (p.world) {
      p.recorder->setCameraModel(p.world->cameraModel());
      record::BagRecorder* rec = p.recorder.get();
      p.evaluator->setRecorder(rec, [rec](double t, const VehicleState& truth, const sim::ActorState& actor,
                                          const std::optional<sim::FrameTruth>& frame) {
        VehicleState v = truth;
        v.timestamp = v.timestamp_sample = t;
        rec->onTruthVehicle(v);
        rec->onTruthActorPose(t, actor.position_W, actor.yaw_rad);
        if (frame) rec->onTruthCameraBox(t, frame->box_px, frame->detectable);
      });
    } else if (p.replay && p.replay->cameraModel()) {
      p.recorder->setCameraModel(*p.replay->cameraModel());
    } else if (real_camera) {
      // camera_info for the frames as captured (distorted): the `camera:` calibration, or the
      // 80-degree pinhole at the stream's size, exactly what the vision stage resolves.
      p.recorder->setCameraModelProvider([cal = *real_camera](int width, int height) {
        return std::optional<CameraModel>(
            drivers::resolveCameraCalibration(cal, width, height).calibration.distortedModel());
      });
    }
    // A VLP-16 source also records its raw packets, so the decoder can be re-run on the bag.
    if (auto* vlp = dynamic_cast<drivers::Vlp16ScanSource*>(p.lidar)) {
      record::BagRecorder* rec = p.recorder.get();
      vlp->setPacketTap([rec](double stamp_s, const std::uint8_t* data, std::size_t size) {
        rec->onRawPacket(stamp_s, data, size);
      });
    }
  }

  runtime::PipelineParts parts;
  parts.lidar = p.lidar;
  parts.camera = p.camera;
  parts.flight = p.flight;
  parts.mapping = p.mapping.get();
  parts.actor = actor;
  parts.planning = p.planning.get();
  parts.control = p.control.get();
  parts.fixed_map = p.fixed_map;
  parts.hooks = p.evaluator ? static_cast<runtime::RunHooks*>(p.evaluator.get()) : p.replay_hooks.get();
  parts.observer = p.recorder.get();
  log::info("cinepilot: {} ({}), config {}, {} clock, {} map, {} actor, flight {}", ctx.label,
            std::isfinite(duration) ? std::to_string(duration) + " s" : "until stopped",
            config.source, options.realtime ? "real-time" : "lock-step", ctx.map_mode,
            ctx.actor_mode, ctx.flight_name);
  if (options.realtime) {
    runtime::RealTimeExecutor executor(ecfg);
    outcome.result = executor.run(parts);
  } else {
    runtime::LockStepExecutor executor(ecfg);
    outcome.result = executor.run(parts);
  }

  // ---- results --------------------------------------------------------------------------------
  if (p.recorder) {
    // What is still queued is written now; how long that takes (after the run's wall time)
    // and how often the run waited for the writer belong to the recording's cost.
    const auto close_t0 = std::chrono::steady_clock::now();
    p.recorder->close();
    const record::RecorderStats rs = p.recorder->stats();
    log::info("recording {}: {} bag messages, {} dropped, queue high water {}, run waited for the "
              "writer {} times ({:.3f} s), writer thread CPU {:.3f} s, closing took {:.3f} s",
              options.record_path, rs.written, rs.dropped, rs.queue_high_water, rs.producer_waits,
              rs.producer_wait_s, rs.writer_cpu_s,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - close_t0).count());
    outcome.recording_dropped = p.recorder->dropped();
    outcome.recording_path = options.record_path;
  }
  if (p.evaluator) outcome.evaluation = p.evaluator->finish(outcome.result.frames);
  outcome.planning = p.planning->counters();
  outcome.mapping = p.mapping->counters();
  outcome.follower = p.control->follower().stats();
  // One pass over the grid gives both the count and the cells for the picture (above 0.5 m:
  // the ground would cover everything else).
  const std::vector<Eigen::Vector3d> occupied = p.mapping->occupiedCentres();
  outcome.occupied_voxels = occupied.size();
  for (const Eigen::Vector3d& c : occupied) {
    if (c.z() > 0.5) outcome.occupied_cells_W.push_back(c);
  }
  outcome.report_json = writeReport(outcome, options, config, p.world ? &p.world->world() : nullptr);
  return outcome;
}

}  // namespace cinepilot::app
