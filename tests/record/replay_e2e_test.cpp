// End to end: a lock-step simulated flight recorded (lossless) through the executor's
// observer, then replayed through the same stages with the bag as the only input (BagReplay
// sources, ReplayFlight, the simulated detector fed the recorded truth boxes). Lock-step runs
// are deterministic, so the replay must reproduce the run bit for bit: every plan's costs and
// every frame's estimate.

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstring>
#include <filesystem>

#include <opencv2/core/utility.hpp>

#include "cinepilot/record/bag_recorder.hpp"
#include "cinepilot/record/bag_replay.hpp"
#include "cinepilot/runtime/app_config.hpp"
#include "cinepilot/runtime/executor.hpp"
#include "cinepilot/sim/simulated_detector.hpp"
#include "cinepilot/sim/simulated_world.hpp"

namespace fs = std::filesystem;
using namespace cinepilot;

namespace {

constexpr double kDuration_s = 6.0;

bool sameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

struct Stages {
  runtime::AppConfig config;
  std::unique_ptr<runtime::MappingStage> mapping;
  std::unique_ptr<runtime::VisionStage> vision;
  std::unique_ptr<runtime::PlanningStage> planning;
  std::unique_ptr<runtime::ControlStage> control;
  runtime::ExecutorConfig ecfg;

  Stages(const sim::Scenario& scenario, const CameraModel& camera,
         std::shared_ptr<vision::Detector> detector) {
    const runtime::RuntimeConfig& rt = config.runtime;
    ecfg.lidar_period_s = 1.0 / scenario.sensors.lidar.rate_hz;
    ecfg.camera_period_s = 1.0 / scenario.sensors.camera.rate_hz;
    ecfg.step_s = rt.sim_step_s;
    ecfg.duration_s = kDuration_s;
    ecfg.planner_rate_hz = rt.planner_rate_hz;
    ecfg.control_rate_hz = config.control.rate_hz;
    ecfg.scan_ring_capacity = static_cast<std::size_t>(rt.ring_capacity);
    runtime::MappingStage::Config mcfg;
    mcfg.publish_period_s = rt.map_publish_period_s;
    mcfg.distance_update = runtime::MappingStage::DistanceUpdate::kBudgeted;
    mapping = std::make_unique<runtime::MappingStage>(config.mapping, mcfg);
    runtime::VisionStage::Config vcfg;
    vcfg.forecast_n = config.planner.n + 10;
    vcfg.forecast_dt_s = config.planner.dt;
    vcfg.default_frame_period_s = ecfg.camera_period_s;
    vision =
        std::make_unique<runtime::VisionStage>(config.vision.localizer, camera, detector, vcfg);
    runtime::PlanningStage::Config plcfg;
    plcfg.shot = scenario.shot.spec;
    plcfg.max_estimate_age_s = rt.max_estimate_age_s;
    plcfg.max_map_age_s = rt.max_map_age_s;
    planning = std::make_unique<runtime::PlanningStage>(config.planner, plcfg);
    control::TrajectoryFollower::Config ccfg = config.control;
    ccfg.guard.map_resolution_m = config.mapping.grid.resolution;
    ccfg.guard.drone_radius_m = rt.drone_radius_m;
    ccfg.guard.latency_s = 1.0 / ccfg.rate_hz + rt.sim_step_s;
    ccfg.guard.max_accel_mps2 = scenario.drone.max_acceleration_mps2;
    ccfg.guard.decel_mps2 = std::min(ccfg.guard.decel_mps2, scenario.drone.max_acceleration_mps2);
    control = std::make_unique<runtime::ControlStage>(ccfg);
  }

  runtime::PipelineParts parts(ScanSource* lidar, FrameSource* camera,
                               control::FlightInterface* flight, runtime::RunHooks* hooks) {
    runtime::PipelineParts p;
    p.lidar = lidar;
    p.camera = camera;
    p.flight = flight;
    p.mapping = mapping.get();
    p.actor = vision.get();
    p.planning = planning.get();
    p.control = control.get();
    p.hooks = hooks;
    return p;
  }
};

class WorldHooks final : public runtime::RunHooks {
 public:
  explicit WorldHooks(sim::SimulatedWorld& w) : w_(w) {}
  void advance(double dt_s) override { w_.advance(dt_s); }

 private:
  sim::SimulatedWorld& w_;
};

class ReplayHooks final : public runtime::RunHooks {
 public:
  explicit ReplayHooks(record::ReplayFlight& f) : f_(f), t_(f.time()) {}
  void advance(double dt_s) override { f_.advanceTo(t_ += dt_s); }

 private:
  record::ReplayFlight& f_;
  double t_;
};

// The simulated detector, fed the recorded truth box of each frame (as the world's
// TruthLinkedDetector feeds it the live truth).
class ReplayDetector final : public vision::Detector {
 public:
  ReplayDetector(const record::BagReplay& replay, const sim::DetectorSpec& spec, std::uint64_t seed,
                 int class_id)
      : replay_(replay), inner_(spec, seed), class_id_(class_id) {}
  std::vector<vision::Detection> detect(const cv::Mat& bgr) override {
    inner_.setTruth(std::nullopt, class_id_);
    return inner_.detect(bgr);
  }
  std::vector<vision::Detection> detect(const cv::Mat& bgr, double stamp_s) override {
    const auto truth = replay_.truthBoxAt(stamp_s);
    inner_.setTruth(truth && truth->detectable ? truth->box_px : std::nullopt, class_id_);
    return inner_.detect(bgr);
  }
  std::string name() const override { return "sim-replay"; }

 private:
  const record::BagReplay& replay_;
  sim::SimulatedDetector inner_;
  int class_id_;
};

}  // namespace

TEST(ReplayEndToEnd, LockStepReplayOfALosslessRecordingReproducesTheRun) {
  cv::setNumThreads(0);
  const fs::path dir =
      fs::temp_directory_path() / ("cinepilot_replay_e2e_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string bag = (dir / "run.bag").string();
  const sim::Scenario scenario = sim::defaultScenario();
  const runtime::AppConfig config;

  // 1. The simulated run, recorded.
  runtime::RunResult original;
  std::size_t truth_frames = 0;
  {
    sim::SimulatedWorld::Options wopt;
    wopt.T_B_L = config.mapping.T_B_L();
    wopt.ground_truth_truncation_m = config.mapping.truncation_m;
    sim::SimulatedWorld world(scenario, wopt);
    record::RecorderConfig rcfg;
    rcfg.image_format = record::ImageFormat::kRaw;  // lossless (the default)
    rcfg.block_when_full = true;
    rcfg.epoch_offset_ns = 1700000000LL * 1000000000LL;
    rcfg.T_B_L = wopt.T_B_L;
    record::BagRecorder rec(bag, rcfg);
    rec.setCameraModel(world.cameraModel());
    Stages stages(scenario, world.cameraModel(), world.makeDetector());
    WorldHooks hooks(world);
    std::string error;
    ASSERT_TRUE(world.flight().start(&error)) << error;
    runtime::PipelineParts parts =
        stages.parts(&world.lidar(), &world.camera(), &world.flight(), &hooks);
    parts.observer = &rec;
    runtime::LockStepExecutor executor(stages.ecfg);
    original = executor.run(parts);
    for (const sim::FrameTruth& f : world.frameTruthLog()) {
      rec.onTruthCameraBox(f.timestamp, f.box_px, f.detectable);
      ++truth_frames;
    }
    rec.close();
    ASSERT_EQ(rec.dropped(), 0u);
    ASSERT_EQ(rec.stats().write_errors, 0u) << rec.lastError();
  }
  ASSERT_EQ(original.status, runtime::RunStatus::kCompleted) << original.message;
  ASSERT_GT(original.plans.size(), 10u);
  ASSERT_EQ(truth_frames, original.frames.size()) << "the world's truth log dropped frames";

  // 2. The replay: the bag is the only input.
  const record::BagReplay replay(bag);
  EXPECT_TRUE(replay.warnings().empty());
  auto lidar = replay.scanSource();
  auto camera = replay.frameSource();
  auto flight = replay.flight();
  const auto camera_model = replay.cameraModel();
  ASSERT_TRUE(camera_model.has_value());
  auto detector =
      std::make_shared<ReplayDetector>(replay, scenario.sensors.detector, scenario.world.seed + 23,
                                       sim::cocoClassId(scenario.actor.kind));
  Stages stages(scenario, *camera_model, detector);
  ReplayHooks hooks(*flight);
  std::string error;
  ASSERT_TRUE(flight->start(&error));
  runtime::LockStepExecutor executor(stages.ecfg);
  runtime::PipelineParts replay_parts =
      stages.parts(lidar.get(), camera.get(), flight.get(), &hooks);
  const runtime::RunResult replayed = executor.run(replay_parts);

  // 3. Bit for bit.
  ASSERT_EQ(replayed.frames.size(), original.frames.size());
  for (std::size_t i = 0; i < original.frames.size(); ++i) {
    const auto& a = original.frames[i];
    const auto& b = replayed.frames[i];
    ASSERT_TRUE(sameBits(a.timestamp, b.timestamp)) << i;
    EXPECT_EQ(a.tracked, b.tracked) << i;
    EXPECT_EQ(a.estimate_valid, b.estimate_valid) << i;
    EXPECT_TRUE(sameBits(a.estimate_W.x(), b.estimate_W.x()) &&
                sameBits(a.estimate_W.y(), b.estimate_W.y()))
        << "frame " << i << ": " << a.estimate_W.transpose() << " vs " << b.estimate_W.transpose();
  }
  ASSERT_EQ(replayed.plans.size(), original.plans.size());
  std::size_t certified = 0;
  for (std::size_t i = 0; i < original.plans.size(); ++i) {
    const auto& a = original.plans[i];
    const auto& b = replayed.plans[i];
    EXPECT_TRUE(sameBits(a.timestamp, b.timestamp)) << i;
    EXPECT_EQ(a.status, b.status) << i;
    EXPECT_EQ(a.iterations, b.iterations) << i;
    EXPECT_TRUE(sameBits(a.total, b.total)) << "plan " << i << ": " << a.total << " vs " << b.total;
    EXPECT_TRUE(sameBits(a.min_clearance_map_m, b.min_clearance_map_m)) << i;
    certified += a.certified_clear ? 1 : 0;
  }
  EXPECT_GT(certified, 0u);
  EXPECT_EQ(replayed.scans.size(), original.scans.size());
  std::cout << "[ replay ] " << original.plans.size() << " plans, " << original.frames.size()
            << " frames, " << original.scans.size() << " scans reproduced\n";
  fs::remove_all(dir);
}
