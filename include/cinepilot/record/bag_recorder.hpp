#pragma once
/// @file
/// `BagRecorder`: the flight recorder. It sees the pipeline through `runtime::PipelineObserver`
/// (plus a few extra entry points the app calls: raw LiDAR packets, the occupied voxels, the
/// simulator's truth) and writes a ROS 1 bag (format 2.0) with standard message types, so
/// `rosbag info`, RViz and any ROS tool can read a flight, and `record::BagReplay` can feed it
/// back into the pipeline. The topic table is in docs/recording.md and topics.hpp.
///
/// Threading: every `on...` method may be called from any thread at any time. It keeps a
/// `shared_ptr` to what it is given (scans, frames, the occupancy grid copy, plans, estimates)
/// or copies a few small values, pushes one job on a bounded queue and returns; all
/// conversion (PointCloud2 packing, the occupied-voxel pass, image encoding) and the file
/// writes happen on the recorder's own writer thread. A full queue drops the new message and counts
/// it (`dropped()`): the pipeline never waits for the disk (unless `block_when_full`, for lock-step
/// runs).
///
/// Crash safety: the bag is written in chunks of `chunk_threshold_bytes`; a process killed
/// without `close()` leaves every completed chunk on disk, and `rosbag reindex PATH.bag`
/// rebuilds the index (docs/recording.md, "Recovering a killed recording").

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core/types.hpp>

#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/core/frames.hpp"
#include "cinepilot/runtime/observer.hpp"

namespace cinepilot::record {

/// How camera frames are stored. Only the lossless formats let a lock-step replay of a
/// simulated run reproduce it bit for bit: the tracker runs on the decoded pixels, and a JPEG
/// round trip changes them (docs/recording.md, "Images").
enum class ImageFormat {
  /// sensor_msgs/Image, encoding bgr8, on `/cinepilot/camera/image`: lossless and the cheapest
  /// to write (one copy of the pixels, ~0.7 ms per 960x540 frame), the largest (1.5 MB per
  /// 960x540 frame). RViz shows it directly.
  kRaw,
  /// sensor_msgs/CompressedImage, format "png", on `/cinepilot/camera/image/compressed`:
  /// lossless, about half the size of raw, ~14 ms of encoding per 960x540 simulated frame.
  kPng,
  /// sensor_msgs/CompressedImage, format "jpeg", on `/cinepilot/camera/image/compressed`:
  /// ~20x smaller than raw, ~2 ms per frame, lossy (a replay is close, not identical).
  kJpeg,
};

/// "raw", "png", "jpeg".
const char* imageFormatName(ImageFormat format);

struct RecorderConfig {
  /// Messages waiting for the writer thread. Every message holds its payload by shared_ptr
  /// (scans, frames, maps, plans are the pipeline's own immutable objects) or is small, so a
  /// full queue holds at most a few dozen frames: ~1.5 MB each in the pipeline's memory.
  std::size_t queue_capacity = 1024;
  /// false (flight, real time): a full queue drops the new message (counted), the caller
  /// never waits. true (lock-step runs that must be recorded completely, for a bit-exact
  /// replay): the caller waits for room, so the run slows to the writer's pace instead of
  /// losing messages (docs/recording.md, "Queue policy", has the measurement).
  bool block_when_full = false;
  /// Storage of `/cinepilot/camera/...` frames (see ImageFormat).
  ImageFormat image_format = ImageFormat::kRaw;
  /// JPEG quality 0-100 (image_format kJpeg).
  int jpeg_quality = 90;
  /// PNG compression level 0-9 (image_format kPng; lossless at every level).
  int png_compression = 1;
  /// [s] minimum spacing of `/cinepilot/map/occupied` messages (onOccupied calls in between
  /// are ignored before any copy is made).
  double map_publish_period_s = 1.0;
  /// LiDAR mount on the body (`/tf_static` base_link -> lidar).
  Eigen::Isometry3d T_B_L = Eigen::Isometry3d::Identity();
  /// [m] gimbal origin in the body frame (translation of base_link -> gimbal, per state).
  Eigen::Vector3d t_B_G_m = Eigen::Vector3d::Zero();
  /// Camera optical frame on the gimbal (`/tf_static` gimbal -> camera); the nominal mount is
  /// `R_G_C()` without translation (frames.hpp).
  Eigen::Isometry3d T_G_C = Eigen::Isometry3d(R_G_C());
  /// [bytes] chunk size of the bag: a killed recording loses at most the chunk being written.
  std::uint32_t chunk_threshold_bytes = 1u << 20;
  /// [ns] bag time of pipeline time 0 (see bag_time.hpp). Negative: the wall clock (Unix
  /// time, whole seconds) when the recorder opens. Set it for bags that must be identical
  /// between runs.
  std::int64_t epoch_offset_ns = -1;
  /// Extra JSON object stored under "run" in `/cinepilot/meta` (scenario, flags, version).
  /// Must parse as a JSON object; empty: none.
  std::string run_info_json;
};

/// Counters of a recorder (thread-safe snapshot).
struct RecorderStats {
  std::uint64_t queued = 0;          ///< messages accepted onto the queue
  std::uint64_t written = 0;         ///< bag messages written (one callback may write several)
  std::uint64_t dropped = 0;         ///< messages dropped because the queue was full (or closed)
  std::uint64_t write_errors = 0;    ///< conversions / writes that failed (see lastError)
  std::uint64_t encode_errors = 0;   ///< images the encoder refused (empty or not 8-bit BGR)
  std::size_t queue_high_water = 0;  ///< largest queue length seen
  /// block_when_full: calls that found the queue full and waited for the writer (each such
  /// wait slowed the run; 0 means the drop policy would have recorded the same bag).
  std::uint64_t producer_waits = 0;
  double producer_wait_s = 0;  ///< [s, wall] total time those calls waited
  double writer_cpu_s = 0;     ///< [s] CPU time of the writer thread (set once it has ended)
};

class BagRecorder final : public runtime::PipelineObserver {
 public:
  /// Opens `path` for writing (replacing a file there), writes `/cinepilot/meta` and
  /// `/tf_static`, and starts the writer thread.
  /// @throws std::runtime_error naming the path when the file cannot be created, and
  /// std::invalid_argument for a bad config (capacity 0, quality out of range, run_info_json
  /// not a JSON object, non-positive map period).
  BagRecorder(const std::string& path, const RecorderConfig& config = {});
  /// Calls close().
  ~BagRecorder() override;
  BagRecorder(const BagRecorder&) = delete;
  BagRecorder& operator=(const BagRecorder&) = delete;

  /// The camera intrinsics written as `/cinepilot/camera/camera_info` with every frame from
  /// now on (no camera_info is written before the first call or provider).
  void setCameraModel(const CameraModel& model);
  /// For a camera whose model depends on the stream's size (a real camera without a
  /// calibration gets the 80-degree pinhole fallback for its frame size): called on the
  /// writer thread with each new frame size; nullopt writes no camera_info for that size.
  /// Replaces a model set by setCameraModel.
  using CameraModelProvider =
      std::function<std::optional<CameraModel>(int width_px, int height_px)>;
  void setCameraModelProvider(CameraModelProvider provider);

  // runtime::PipelineObserver
  /// `/cinepilot/odometry`, `/cinepilot/vehicle/state`, `/cinepilot/gimbal`, `/tf`.
  void onVehicleState(const VehicleState& state) override;
  /// `/cinepilot/lidar/points` (+ its exact stamps on `/cinepilot/exact_stamps`). Keeps the
  /// pointer; the PointCloud2 is packed on the writer thread. Null is ignored.
  void onScan(const std::shared_ptr<const LidarScan>& scan) override;
  /// Convenience for callers that own a plain scan (tests, tools): one copy, then as above.
  void onScan(const LidarScan& scan);
  /// `/cinepilot/camera/image` (raw) or `/cinepilot/camera/image/compressed` (png, jpeg),
  /// + camera_info and exact stamps. Keeps the pointer; the copy or encoding happens on the
  /// writer thread.
  void onFrame(const std::shared_ptr<const CameraImage>& image) override;
  /// Not recorded: the snapshot holds only the distance field; the occupied voxels come
  /// through onOccupancy().
  void onMap(const std::shared_ptr<const MapSnapshot>& map) override;
  /// True when an occupancy grid at `stamp_s` would be recorded (at most one per
  /// `map_publish_period_s`).
  bool wantsOccupancy(double stamp_s) const override;
  /// `/cinepilot/map/occupied`: the occupied voxel centres of `grid`, listed on the writer
  /// thread. Rate-limited like onOccupied. Null is ignored.
  void onOccupancy(double stamp_s,
                   const std::shared_ptr<const mapping::OccupancyGrid>& grid) override;
  /// `/cinepilot/track/box` (every frame; empty polygon when not tracked), and with an estimate
  /// `/cinepilot/actor/pose`, `/cinepilot/actor/forecast`; `/cinepilot/gimbal/command`.
  void onVision(const runtime::FrameRecord& record,
                const std::shared_ptr<const ActorEstimate>& estimate,
                const std::optional<GimbalAngles>& gimbal_command) override;
  /// `/cinepilot/plan`.
  void onPlan(const std::shared_ptr<const PlannedTrajectory>& plan) override;
  /// `/cinepilot/setpoint`.
  void onSetpoint(double timestamp, const control::Setpoint& setpoint) override;

  // Extra entry points (called by the app).
  /// One raw VLP-16 UDP payload (1206 bytes for a data packet) received at pipeline time
  /// `stamp_s`: `/cinepilot/lidar/packets`. Null data or size 0 is ignored.
  void onRawPacket(double stamp_s, const std::uint8_t* data, std::size_t size);
  /// Occupied voxel centres [m, W] at pipeline time `stamp_s`: `/cinepilot/map/occupied`, at
  /// most once per `map_publish_period_s` (calls in between return before copying).
  void onOccupied(double stamp_s, const std::vector<Eigen::Vector3d>& centres_W);
  /// Simulation truth: `/truth/actor/pose`.
  void onTruthActorPose(double stamp_s, const Eigen::Vector3d& position_W, double yaw_rad);
  /// Simulation truth: `/truth/vehicle/odometry` (timestamp_sample is the header stamp).
  void onTruthVehicle(const VehicleState& truth);
  /// Simulation truth for the camera frame stamped `frame_stamp_s`: `/truth/camera/box` (the
  /// true box, when any, and whether a detector could see it).
  void onTruthCameraBox(double frame_stamp_s, const std::optional<cv::Rect2d>& box_px,
                        bool detectable);

  /// Stops accepting messages, writes everything queued, closes the bag (index written).
  /// Idempotent; safe from any thread except a signal handler (set a flag there and call
  /// close() from the main thread).
  void close();
  bool isOpen() const;

  RecorderStats stats() const;
  std::uint64_t dropped() const;
  /// The last conversion/write error message ("" when none).
  std::string lastError() const;
  /// [ns] bag time of pipeline time 0, as stored in `/cinepilot/meta`.
  std::int64_t epochOffsetNanoseconds() const;
  const std::string& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cinepilot::record
