#pragma once
/// @file
/// `PipelineObserver`: sees every input exactly as the stages received it and every output as
/// the stages produced it (the flight recorder implements it). Calls come from the executor's
/// threads — the driver (states, commands latched, scans and frames as posted) and each stage
/// thread (its own outputs) — so implementations must be thread-safe and must not block:
/// queue and return. Default implementations do nothing.
///
/// Inputs arrive as `shared_ptr<const ...>` to the very object the stage processes (the
/// stages only read them), so an observer keeps a reference instead of copying a ~0.5 MB
/// scan or a 1.5 MB frame on the driver thread; any conversion belongs on the observer's own
/// thread.

#include <memory>
#include <vector>

#include "cinepilot/control/flight_interface.hpp"
#include "cinepilot/mapping/occupancy_grid.hpp"
#include "cinepilot/msg/camera_image.hpp"
#include "cinepilot/msg/lidar_scan.hpp"
#include "cinepilot/msg/stage_messages.hpp"
#include "cinepilot/msg/vehicle_state.hpp"
#include "cinepilot/runtime/records.hpp"

namespace cinepilot::runtime {

class PipelineObserver {
 public:
  virtual ~PipelineObserver() = default;
  /// Driver thread: the vehicle state captured at a step (pipeline-clock stamp).
  virtual void onVehicleState(const VehicleState& /*state*/) {}
  /// The scan / frame as handed to the mapping / vision stage (never null; immutable from
  /// here on, so holding the pointer is enough).
  virtual void onScan(const std::shared_ptr<const LidarScan>& /*scan*/) {}
  virtual void onFrame(const std::shared_ptr<const CameraImage>& /*image*/) {}
  /// Mapping thread: a published map (every `map_publish_period_s`).
  virtual void onMap(const std::shared_ptr<const MapSnapshot>& /*map*/) {}
  /// Vision thread: the frame's record (tracked box) and the estimate, if any.
  virtual void onVision(const FrameRecord& /*record*/,
                        const std::shared_ptr<const ActorEstimate>& /*estimate*/,
                        const std::optional<GimbalAngles>& /*gimbal_command*/) {}
  /// Planning thread: a certified plan (published to the control stage).
  virtual void onPlan(const std::shared_ptr<const PlannedTrajectory>& /*plan*/) {}
  /// Mapping thread, at low rate (1 Hz of pipeline time): a private copy of the occupancy
  /// grid after the scan stamped `stamp_s`. Copying the grid (a memcpy of the written bricks)
  /// is far cheaper than the pass over every voxel that lists the occupied ones, which the
  /// observer does on its own thread. Ask first (`wantsOccupancy`) so that no copy is made
  /// for nothing.
  virtual bool wantsOccupancy(double /*stamp_s*/) const { return false; }
  virtual void onOccupancy(double /*stamp_s*/,
                           const std::shared_ptr<const mapping::OccupancyGrid>& /*grid*/) {}
  /// Control thread: the setpoint sent at `timestamp`.
  virtual void onSetpoint(double /*timestamp*/, const control::Setpoint& /*setpoint*/) {}
};

}  // namespace cinepilot::runtime
