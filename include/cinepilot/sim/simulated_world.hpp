#pragma once
/// @file
/// `SimulatedWorld`: the simulator as one implementation of the pipeline's sensor sources and
/// vehicle. It owns the world geometry, the actor, the vehicle, the LiDAR and camera
/// simulators, and offers exactly what real hardware offers — a `ScanSource`, a `FrameSource`
/// and a `control::FlightInterface` — plus `advance(dt)` (physics) and, on a separate truth
/// channel, what only a simulator knows (actor and vehicle truth, each frame's true box and
/// line of sight). The truth channel is read by the simulated detector and the evaluator; no
/// pipeline stage sees it.
///
/// Threading: the sources and `advance` are called from the executor's driver thread; the
/// flight interface from the driver (latched); `frameTruth` may be called from any thread
/// (the simulated detector runs on the camera thread).

#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "cinepilot/control/flight_interface.hpp"
#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/msg/camera_image.hpp"
#include "cinepilot/msg/lidar_scan.hpp"
#include "cinepilot/msg/source.hpp"
#include "cinepilot/sim/actor_simulator.hpp"
#include "cinepilot/sim/camera_simulator.hpp"
#include "cinepilot/sim/lidar_simulator.hpp"
#include "cinepilot/sim/scenario.hpp"
#include "cinepilot/sim/sim_vehicle.hpp"
#include "cinepilot/sim/world.hpp"
#include "cinepilot/vision/detector.hpp"

namespace cinepilot::sim {

/// What the camera simulator knew about one frame.
struct FrameTruth {
  double timestamp = 0;
  std::optional<cv::Rect2d> box_px;  ///< true box when the actor projects into the image
  bool detectable = false;           ///< visible enough for a detector (not occluded)
  bool line_of_sight_clear = true;   ///< camera-to-actor segment free of obstacles
  Eigen::Vector3d actor_W = Eigen::Vector3d::Zero();
  double actor_yaw_rad = 0;
};

class SimulatedWorld {
 public:
  struct Options {
    Eigen::Isometry3d T_B_L = Eigen::Isometry3d::Identity();  ///< LiDAR mount (from the config)
    Eigen::Vector3d t_B_G = Eigen::Vector3d::Zero();          ///< gimbal origin in B
    double ground_truth_truncation_m = 5.0;  ///< truncation of the ground-truth field
    double settle_s = 2.0;  ///< [s] the vehicle holds its start while the gimbal is slewed on
  };

  /// Builds the world from the scenario (throws std::invalid_argument for a bad scenario).
  SimulatedWorld(const Scenario& scenario, const Options& options);
  ~SimulatedWorld();
  SimulatedWorld(const SimulatedWorld&) = delete;
  SimulatedWorld& operator=(const SimulatedWorld&) = delete;

  // ---- what real hardware offers -------------------------------------------------------
  ScanSource& lidar();
  FrameSource& camera();
  control::FlightInterface& flight();
  /// Integrates the vehicle and the actor by dt [s].
  void advance(double dt_s);
  /// Fault injection: while hidden the camera does not see the actor (it is rendered out of
  /// view and its frames carry no true box); the LiDAR and the truth are unchanged.
  void setActorHidden(bool hidden) { actor_hidden_ = hidden; }
  double time() const { return t_s_; }

  /// The camera model the renderer uses (pinhole, the scenario's size and field of view).
  const CameraModel& cameraModel() const { return camera_model_; }
  /// The camera renderer (e.g. whether it draws the actor from photos).
  const CameraSimulator& cameraSimulator() const { return camera_sim_; }

  // ---- the truth channel ---------------------------------------------------------------
  const Scenario& scenario() const { return scenario_; }
  const World& world() const { return world_; }
  /// The exact world geometry as a signed distance field, truncated like the online map.
  const PrimitiveField& groundTruthField() const { return gt_field_; }
  const ActorState& actorTruth() const { return actor_.state(); }
  VehicleState vehicleTruth() const;
  /// Truth of the frame stamped `timestamp` (exact match within 1 us), if still kept (the
  /// last 256 frames).
  std::optional<FrameTruth> frameTruth(double timestamp) const;
  /// Every frame's truth so far (for the evaluator at the end of a run).
  std::vector<FrameTruth> frameTruthLog() const;
  /// A detector that perturbs each frame's true box (the scenario's detector spec), reading
  /// the truth of the frame it is given by its stamp.
  std::shared_ptr<vision::Detector> makeDetector() const;
  int actorClassId() const;

 private:
  class LidarSource;
  class CameraSource;
  friend class LidarSource;
  friend class CameraSource;

  Scenario scenario_;
  Options options_;
  World world_;
  PrimitiveField gt_field_;
  CameraModel camera_model_;
  CameraSimulator camera_sim_;
  LidarSimulator lidar_sim_;
  ActorSimulator actor_;
  SimVehicle vehicle_;
  std::unique_ptr<SimFlightInterface> flight_;
  std::unique_ptr<LidarSource> lidar_source_;
  std::unique_ptr<CameraSource> camera_source_;
  double t_s_ = 0;
  bool actor_hidden_ = false;

  mutable std::mutex truth_mutex_;
  std::deque<FrameTruth> recent_truth_;
  std::vector<FrameTruth> truth_log_;
};

}  // namespace cinepilot::sim
