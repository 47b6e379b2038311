// sim_record_demo: records a simulated lock-step flight to a bag with record::BagRecorder
// attached as the executor's PipelineObserver, the way `cinepilot --record PATH.bag` will
// (the app's wiring is the runtime lead's). A bare composition: the scenario's world, the
// online map, the vision chain with the simulated detector, planner and control stages with
// the default config; truth (actor, vehicle, per-frame boxes) written through onTruth...; the
// final map's occupied voxels through onOccupied.
//
//   sim_record_demo OUT.bag [--scenario YAML] [--duration S] [--lossless]
//
// Prints the recorder's counters as JSON. tools/bag/render_bag.py draws the bag.
#include <cstdio>
#include <iostream>
#include <string>

#include <opencv2/core/utility.hpp>

#include "cinepilot/record/bag_recorder.hpp"
#include "cinepilot/runtime/app_config.hpp"
#include "cinepilot/runtime/executor.hpp"
#include "cinepilot/sim/simulated_world.hpp"

using namespace cinepilot;

namespace {

// Advances the world; records the simulator's truth every 0.1 s.
class TruthHooks final : public runtime::RunHooks {
 public:
  TruthHooks(sim::SimulatedWorld& world, record::BagRecorder& rec) : world_(world), rec_(rec) {}
  void advance(double dt_s) override { world_.advance(dt_s); }
  void onStep(double t_s, const VehicleState&, const std::shared_ptr<const MapSnapshot>&) override {
    if (t_s + 1e-9 < next_) return;
    next_ = t_s + 0.1;
    const auto& a = world_.actorTruth();
    rec_.onTruthActorPose(t_s, a.position_W, a.yaw_rad);
    // Stamped with the world's time: vehicleTruth().timestamp runs on the simulated vehicle's
    // own clock, which here read 2 s ahead of the world's (noted in the report to the lead).
    VehicleState truth = world_.vehicleTruth();
    truth.timestamp = truth.timestamp_sample = t_s;
    rec_.onTruthVehicle(truth);
  }

 private:
  sim::SimulatedWorld& world_;
  record::BagRecorder& rec_;
  double next_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s OUT.bag [--scenario YAML] [--duration S] [--lossless]\n",
                 argv[0]);
    return 2;
  }
  const std::string out = argv[1];
  std::string scenario_path;
  double duration = 20;
  bool lossless = false;
  for (int i = 2; i < argc; ++i) {
    const std::string k = argv[i];
    if (k == "--scenario" && i + 1 < argc)
      scenario_path = argv[++i];
    else if (k == "--duration" && i + 1 < argc)
      duration = std::stod(argv[++i]);
    else if (k == "--lossless")
      lossless = true;
    else {
      std::fprintf(stderr, "unknown argument %s\n", k.c_str());
      return 2;
    }
  }
  try {
    cv::setNumThreads(0);
    const runtime::AppConfig config;
    const runtime::RuntimeConfig& rt = config.runtime;
    sim::Scenario scenario =
        scenario_path.empty() ? sim::defaultScenario() : sim::loadScenario(scenario_path);
    scenario.duration_s = duration;
    sim::SimulatedWorld::Options wopt;
    wopt.T_B_L = config.mapping.T_B_L();
    wopt.ground_truth_truncation_m = config.mapping.truncation_m;
    sim::SimulatedWorld world(scenario, wopt);

    record::RecorderConfig rcfg;
    rcfg.T_B_L = config.mapping.T_B_L();
    rcfg.t_B_G_m = wopt.t_B_G;
    rcfg.image_format = lossless ? record::ImageFormat::kRaw : record::ImageFormat::kJpeg;
    rcfg.block_when_full = true;  // lock-step: record everything
    rcfg.epoch_offset_ns = 1700000000LL * 1000000000LL;
    rcfg.run_info_json =
        "{\"scenario\": \"" + scenario.source + "\", \"tool\": \"sim_record_demo\"}";
    record::BagRecorder rec(out, rcfg);
    rec.setCameraModel(world.cameraModel());

    runtime::ExecutorConfig ecfg;
    ecfg.lidar_period_s = 1.0 / scenario.sensors.lidar.rate_hz;
    ecfg.camera_period_s = 1.0 / scenario.sensors.camera.rate_hz;
    ecfg.step_s = rt.sim_step_s;
    ecfg.duration_s = duration;
    ecfg.planner_rate_hz = rt.planner_rate_hz;
    ecfg.control_rate_hz = config.control.rate_hz;
    ecfg.scan_ring_capacity = static_cast<std::size_t>(rt.ring_capacity);

    runtime::MappingStage::Config mcfg;
    mcfg.publish_period_s = rt.map_publish_period_s;
    mcfg.distance_update = runtime::MappingStage::DistanceUpdate::kBudgeted;
    runtime::MappingStage mapping(config.mapping, mcfg);
    runtime::VisionStage::Config vcfg;
    vcfg.forecast_n = config.planner.n + 10;
    vcfg.forecast_dt_s = config.planner.dt;
    vcfg.default_frame_period_s = ecfg.camera_period_s;
    runtime::VisionStage vision(config.vision.localizer, world.cameraModel(), world.makeDetector(),
                                vcfg);
    runtime::PlanningStage::Config plcfg;
    plcfg.shot = scenario.shot.spec;
    plcfg.max_estimate_age_s = rt.max_estimate_age_s;
    plcfg.max_map_age_s = rt.max_map_age_s;
    runtime::PlanningStage planning(config.planner, plcfg);
    control::TrajectoryFollower::Config ccfg = config.control;
    ccfg.guard.map_resolution_m = config.mapping.grid.resolution;
    ccfg.guard.drone_radius_m = rt.drone_radius_m;
    ccfg.guard.latency_s = 1.0 / ccfg.rate_hz + rt.sim_step_s;
    ccfg.guard.max_accel_mps2 = scenario.drone.max_acceleration_mps2;
    ccfg.guard.decel_mps2 = std::min(ccfg.guard.decel_mps2, scenario.drone.max_acceleration_mps2);
    runtime::ControlStage control(ccfg);
    TruthHooks hooks(world, rec);
    std::string error;
    if (!world.flight().start(&error)) throw std::runtime_error(error);

    runtime::PipelineParts parts;
    parts.lidar = &world.lidar();
    parts.camera = &world.camera();
    parts.flight = &world.flight();
    parts.mapping = &mapping;
    parts.actor = &vision;
    parts.planning = &planning;
    parts.control = &control;
    parts.hooks = &hooks;
    parts.observer = &rec;
    runtime::LockStepExecutor executor(ecfg);
    const runtime::RunResult result = executor.run(parts);

    for (const sim::FrameTruth& f : world.frameTruthLog()) {
      rec.onTruthCameraBox(f.timestamp, f.box_px, f.detectable);
    }
    std::vector<Eigen::Vector3d> occupied;
    const mapping::OccupancyGrid& grid = mapping.grid();
    const mapping::GridSpec& spec = grid.spec();
    for (std::size_t i = 0; i < spec.numVoxels(); ++i) {
      if (grid.stateAtIndex(i) == mapping::VoxelState::Occupied) {
        occupied.push_back(spec.centre(spec.voxelOfIndex(i)));
      }
    }
    rec.onOccupied(duration, occupied);
    rec.close();
    const auto st = rec.stats();
    std::printf(
        "{\"bag\": \"%s\", \"written\": %llu, \"dropped\": %llu, \"write_errors\": %llu, "
        "\"occupied_voxels\": %zu, \"frames\": %zu}\n",
        out.c_str(), static_cast<unsigned long long>(st.written),
        static_cast<unsigned long long>(st.dropped),
        static_cast<unsigned long long>(st.write_errors), occupied.size(), result.frames.size());
    return st.write_errors == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sim_record_demo: %s\n", e.what());
    return 1;
  }
}
