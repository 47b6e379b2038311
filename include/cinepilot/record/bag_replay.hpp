#pragma once
/// @file
/// `BagReplay`: a ROS 1 bag as the pipeline's sources. It opens a bag (a cinepilot recording
/// or one made by another system: topic names and types come from `ReplayConfig`), checks that
/// the required streams are there, and provides
///   - a `ScanSource` (sensor_msgs/PointCloud2, with or without per-point time and is_hit),
///   - a `FrameSource` (sensor_msgs/CompressedImage jpeg/png, or sensor_msgs/Image
///     bgr8/rgb8/mono8),
///   - the vehicle pose stream as time-ordered `VehicleState`s (cinepilot's exact state topic,
///     else nav_msgs/Odometry, geometry_msgs/PoseStamped or TF world -> base_link), and a
///     `ReplayFlight` (control::FlightInterface) that reports the recorded state at the
///     replay's current time,
///   - the simulator's true camera boxes per frame stamp, when the bag has them.
///
/// Time: every stamp is rebased to the pipeline clock: pipeline = bag time - offset, the
/// offset being `/cinepilot/meta`'s epoch when present (a cinepilot bag then replays at the
/// very times it was recorded at), else the earliest stamp of the replayed streams (= 0).
///
/// Threads: the scan and frame sources each read the bag through their own file handle, so
/// the executor may call them from different threads; `BagReplay` itself is immutable after
/// construction.

#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "cinepilot/control/flight_interface.hpp"
#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/core/config_fields.hpp"
#include "cinepilot/core/frames.hpp"
#include "cinepilot/msg/camera_image.hpp"
#include "cinepilot/msg/lidar_scan.hpp"
#include "cinepilot/msg/source.hpp"
#include "cinepilot/msg/vehicle_state.hpp"

namespace cinepilot::record {

namespace detail {
struct ReplayData;  // bag_replay.cpp
}  // namespace detail

enum class BagErrorKind {
  kOpenFailed,     ///< the file is missing or unreadable
  kNotABag,        ///< not a ROS bag format 2.0
  kUnindexed,      ///< no index (a recording that did not close): run `rosbag reindex`
  kMissingStream,  ///< a required stream (LiDAR points, camera images, vehicle pose) is absent
  kWrongType,      ///< a configured topic holds a message type the replay cannot read
  kBadConfig,      ///< ReplayConfig / `replay:` section invalid
  /// A record, index entry or message cannot be read (a damaged file): what() names what
  /// is wrong, e.g. the topic and bag time of the message.
  kDamaged,
};

/// What BagReplay and replayConfigFromYaml throw; what() is a one-line message naming the
/// file, the stream / topic or the config key.
class BagError : public std::runtime_error {
 public:
  BagError(BagErrorKind kind, const std::string& message)
      : std::runtime_error(message), kind_(kind) {}
  BagErrorKind kind() const { return kind_; }

 private:
  BagErrorKind kind_;
};

struct ReplayConfig {
  // Streams. Types are read from the bag; the `*_type` fields restrict them ("auto": any
  // supported type).
  std::string lidar_topic = "/cinepilot/lidar/points";  ///< sensor_msgs/PointCloud2
  /// sensor_msgs/CompressedImage or sensor_msgs/Image.
  std::string camera_topic = "/cinepilot/camera/image/compressed";
  std::string camera_type = "auto";  ///< auto | compressed | raw
  std::string camera_info_topic = "/cinepilot/camera/camera_info";
  /// cinepilot's exact VehicleState (std_msgs/Float64MultiArray); used first when present.
  std::string vehicle_state_topic = "/cinepilot/vehicle/state";
  /// nav_msgs/Odometry, geometry_msgs/PoseStamped or tf2_msgs/TFMessage (then the transform
  /// `tf_world_frame` -> `tf_body_frame` is used).
  std::string pose_topic = "/cinepilot/odometry";
  std::string pose_type = "auto";  ///< auto | odometry | pose | tf
  /// Used when `pose_topic` is absent from the bag (or pose_type = tf).
  std::string tf_topic = "/tf";
  std::string tf_world_frame = "world";
  std::string tf_body_frame = "base_link";
  /// Odometry twist frame: world (cinepilot writes velocity_W), child (REP 105: the body
  /// frame), auto: world for cinepilot bags (meta present), child otherwise.
  std::string odometry_twist_frame = "auto";
  /// geometry_msgs/Vector3Stamped (x roll, y pitch, z yaw [rad], relative to the body).
  /// Absent from the bag: a warning, and every state gets `fixed_gimbal`.
  std::string gimbal_topic = "/cinepilot/gimbal";
  GimbalAngles fixed_gimbal;  ///< camera fixed to the body (the config's extrinsic)
  std::string truth_box_topic = "/truth/camera/box";
  std::string exact_stamps_topic = "/cinepilot/exact_stamps";
  std::string meta_topic = "/cinepilot/meta";

  // PointCloud2 fields (a missing optional field is fine: see LidarScan's empty vectors).
  std::string point_time_field = "time";  ///< per-point time after the header stamp
  double point_time_scale = 1.0;          ///< field unit -> s (e.g. 1e-9 for Ouster's `t`)
  std::string point_ring_field = "ring";
  std::string point_intensity_field = "intensity";
  std::string point_hit_field = "is_hit";  ///< absent: every point is a hit
  /// Drop points with a non-finite coordinate (organised clouds mark missing returns NaN).
  bool drop_non_finite_points = true;

  bool require_lidar = true;   ///< missing LiDAR stream: BagError (false: no scan source)
  bool require_camera = true;  ///< missing camera stream: BagError (false: no frame source)
};

/// Every key of the `replay:` section with its meaning (docs/config.md).
const config::Fields<ReplayConfig>& replayConfigFields();

/// Reads a `replay:` section. `yaml_text` is either a whole config whose root has a
/// `replay:` map, or the section's map itself. Keys are ReplayConfig's field names
/// (fixed_gimbal as `fixed_gimbal_deg: [roll, pitch, yaw]`); fields not given keep `base`.
/// @throws BagError(kBadConfig) naming an unknown key, a value of the wrong type or an
/// invalid choice (camera_type, pose_type, odometry_twist_frame).
ReplayConfig replayConfigFromYaml(const std::string& yaml_text, const ReplayConfig& base = {});

/// The simulator's true box for one camera frame (`/truth/camera/box`).
struct TruthBox {
  double timestamp = 0;  ///< [s, pipeline] the frame's stamp
  std::optional<cv::Rect2d> box_px;
  bool detectable = false;
};

/// `control::FlightInterface` over a recorded state stream. `state()` returns the latest
/// recorded state whose `timestamp` is <= the replay time + 1 us (the slack absorbs a time
/// accumulated step by step landing an ulp early; no interpolation: a lock-step
/// replay samples at the recorded step times and must see the recorded values), the first
/// state before it. Setpoints and gimbal commands are accepted and counted, and move nothing.
/// Thread-safe.
class ReplayFlight final : public control::FlightInterface {
 public:
  /// @throws std::invalid_argument when `states` is empty.
  explicit ReplayFlight(std::vector<VehicleState> states);
  /// Moves the replay time to `t_s` (the lead calls it once per executor step). Earlier
  /// times are allowed (seeking back).
  void advanceTo(double t_s);
  double time() const;
  bool start(std::string* error) override;
  VehicleState state() const override;
  bool sendSetpoint(const control::Setpoint& setpoint) override;
  bool sendGimbal(const GimbalAngles& gimbal) override;
  std::string name() const override { return "replay"; }
  std::uint64_t setpoints() const;
  std::uint64_t gimbalCommands() const;
  /// True once the replay time is past the last recorded state.
  bool finished() const;

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

class BagReplay {
 public:
  /// Opens and validates the bag, reads the pose, gimbal, truth and stamp streams.
  /// @throws BagError (kind and message say what is wrong and what to do), and nothing else:
  /// rosbag's and roscpp's exceptions on a damaged file come out as kDamaged (a message on
  /// one of the streams read here that cannot be read is one too; the scan and frame sources
  /// skip such messages and count them in `bad_packets`).
  explicit BagReplay(const std::string& path, const ReplayConfig& config = {});
  ~BagReplay();
  BagReplay(const BagReplay&) = delete;
  BagReplay& operator=(const BagReplay&) = delete;

  /// A new scan source from the start of the bag (each call opens its own file handle).
  /// nullptr when the bag has no LiDAR stream and require_lidar is false.
  /// `options.pace_realtime`: next() waits until `options.origin + stamp` on the steady
  /// clock (at most its timeout). `options.start_offset_s` is added to every stamp.
  std::unique_ptr<ScanSource> scanSource(const SourceOptions& options = {}) const;
  /// As scanSource for the camera stream.
  std::unique_ptr<FrameSource> frameSource(const SourceOptions& options = {}) const;
  /// Vehicle states in time order (pipeline clock), never empty.
  const std::vector<VehicleState>& states() const;
  /// A flight interface replaying states(), its time at the first state.
  std::unique_ptr<ReplayFlight> flight() const;
  /// The camera model from the first camera_info message, if the bag has one.
  std::optional<CameraModel> cameraModel() const;
  /// True boxes in time order (empty when the bag has none).
  const std::vector<TruthBox>& truthBoxes() const;
  /// The true box of the frame stamped `frame_stamp_s` (within `tolerance_s`).
  std::optional<TruthBox> truthBoxAt(double frame_stamp_s, double tolerance_s = 1e-6) const;

  /// Things that work but deserve a look (no gimbal angles, odometry twist frame assumed...).
  const std::vector<std::string>& warnings() const;
  /// [ns] bag time of pipeline time 0.
  std::int64_t offsetNanoseconds() const;
  /// true: the bag has cinepilot's `/cinepilot/meta` (the offset comes from it).
  bool hasMeta() const;
  /// The meta JSON text ("" without meta).
  const std::string& metaJson() const;
  std::size_t scanCount() const;
  std::size_t frameCount() const;
  /// Descriptions of the streams used, e.g. "pose: /cinepilot/vehicle/state (exact)".
  const std::vector<std::string>& streams() const;
  const std::string& path() const;

 private:
  std::shared_ptr<const detail::ReplayData> impl_;
};

}  // namespace cinepilot::record
