#pragma once
/// @file
/// The simulator's side of a run: the hooks that advance the simulated world and record its
/// truth (clearance, collisions, the actor and the ideal viewpoint), the ground-truth actor
/// "stage" used by the evaluation conditions, and a frame saver. Only this file and the
/// composition see the simulator's truth; the pipeline's stages never do.

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "cinepilot/runtime/executor.hpp"
#include "cinepilot/sim/simulated_world.hpp"
#include "cinepilot/vision/actor_filter.hpp"

namespace cinepilot::app {

/// Sampled truth of the run, for metrics and pictures.
struct TruthSample {
  double t_s = 0;
  Eigen::Vector3d drone_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d actor_W = Eigen::Vector3d::Zero();
  double actor_yaw_rad = 0;
  double clearance_m = 0;
  Eigen::Vector3d ideal_W = Eigen::Vector3d::Zero();  ///< shot's ideal viewpoint for the truth
};

/// Truth-side metrics of a simulated run.
struct Evaluation {
  std::vector<TruthSample> truth;  ///< every 0.1 s
  int collisions = 0;
  double min_clearance_m = std::numeric_limits<double>::infinity();
  // Per processed camera frame, joined with the simulator's truth by stamp:
  std::size_t frames_joined = 0, frames_occluded = 0, frames_actor_in_image = 0;
  double actor_rmse_m = -1;  ///< estimate vs truth over frames with an estimate (-1: none)
  std::vector<std::pair<double, Eigen::Vector2d>> actor_truth_per_frame;
  /// Per joined frame: the simulator's true box (empty when the actor does not project into
  /// the image) and the IoU of the tracked box with it (0 without a tracked or a true box).
  struct FrameBoxTruth {
    double t_s = 0;
    std::optional<cv::Rect2d> true_box_px;
    bool detectable = false;  ///< in the image and the line of sight is clear
    double iou = 0;
  };
  std::vector<FrameBoxTruth> box_truth_per_frame;
};

class SimEvaluator final : public runtime::RunHooks {
 public:
  SimEvaluator(sim::SimulatedWorld& world, const ShotSpec& shot, double drone_radius_m,
               std::shared_ptr<const MapSnapshot> fixed_map);
  void advance(double dt_s) override { world_.advance(dt_s); }
  void setActorHidden(bool hidden) override { world_.setActorHidden(hidden); }
  void onStep(double t_s, const VehicleState& state,
              const std::shared_ptr<const MapSnapshot>& map) override;
  /// Also write the truth to a recording (`/truth/...` topics); may be null.
  void setRecorder(runtime::PipelineObserver* recorder, std::function<void(double, const VehicleState&,
                   const sim::ActorState&, const std::optional<sim::FrameTruth>&)> write) {
    recorder_ = recorder;
    write_truth_ = std::move(write);
  }
  /// Joins the frames with the simulator's per-frame truth. Call once after the run.
  Evaluation finish(const std::vector<runtime::FrameRecord>& frames);

 private:
  sim::SimulatedWorld& world_;
  ShotSpec shot_;
  double drone_radius_m_;
  std::shared_ptr<const MapSnapshot> fixed_map_;
  Evaluation eval_;
  bool inside_ = false;
  double next_truth_ = 0;
  runtime::PipelineObserver* recorder_ = nullptr;
  std::function<void(double, const VehicleState&, const sim::ActorState&,
                     const std::optional<sim::FrameTruth>&)>
      write_truth_;
};

/// The ground-truth actor (evaluation conditions "ground-truth actor" and "1 m noise"): the
/// actor's true position from the simulator, with uniform noise of `noise_m` per axis, through
/// the same Kalman filter the vision chain uses; the gimbal points at the true actor.
class OracleActorStage final : public runtime::ActorStage {
 public:
  OracleActorStage(const sim::SimulatedWorld& world, const vision::ActorFilterConfig& filter,
                   double noise_m, std::uint64_t seed, int forecast_n, double forecast_dt_s,
                   const runtime::CameraMount& mount);
  runtime::ActorStageOutput step(const CameraImage& image,
                                 const std::optional<VehicleState>& state) override;
  std::string name() const override { return "ground-truth actor"; }

 private:
  const sim::SimulatedWorld& world_;
  vision::ActorFilter filter_;
  double noise_m_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{-1.0, 1.0};
  int forecast_n_;
  double forecast_dt_s_;
  runtime::CameraMount mount_;
};

/// Decorator: runs the inner stage, then writes every k-th frame with the tracked box (orange)
/// and, in simulation, the true box (green) to `dir` (atomically; a failed write throws and so
/// ends the run as a stage failure: an operator asked for the frames).
class FrameSaver final : public runtime::ActorStage {
 public:
  FrameSaver(runtime::ActorStage& inner, std::string dir, int every,
             const sim::SimulatedWorld* world);
  runtime::ActorStageOutput step(const CameraImage& image,
                                 const std::optional<VehicleState>& state) override;
  std::string name() const override { return inner_.name(); }

 private:
  runtime::ActorStage& inner_;
  std::string dir_;
  int every_;
  const sim::SimulatedWorld* world_;
  std::size_t count_ = 0;
};

}  // namespace cinepilot::app
