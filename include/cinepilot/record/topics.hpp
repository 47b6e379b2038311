#pragma once
/// @file
/// Topic and frame names of a cinepilot bag (docs/recording.md has the table with message
/// types and rates). The replay's defaults (`ReplayConfig`) are these names.

namespace cinepilot::record::topics {

inline constexpr const char* kMeta = "/cinepilot/meta";                 // std_msgs/String (JSON)
inline constexpr const char* kLidarPoints = "/cinepilot/lidar/points";  // sensor_msgs/PointCloud2
inline constexpr const char* kLidarPackets =
    "/cinepilot/lidar/packets";  // std_msgs/UInt8MultiArray
inline constexpr const char* kCameraImage =
    "/cinepilot/camera/image/compressed";  // CompressedImage (png or jpeg recordings)
inline constexpr const char* kCameraImageRaw =
    "/cinepilot/camera/image";  // sensor_msgs/Image bgr8 (raw recordings, the default)
inline constexpr const char* kCameraInfo =
    "/cinepilot/camera/camera_info";                             // sensor_msgs/CameraInfo
inline constexpr const char* kOdometry = "/cinepilot/odometry";  // nav_msgs/Odometry
inline constexpr const char* kVehicleState =
    "/cinepilot/vehicle/state";  // std_msgs/Float64MultiArray
inline constexpr const char* kExactStamps =
    "/cinepilot/exact_stamps";                               // std_msgs/Float64MultiArray
inline constexpr const char* kGimbal = "/cinepilot/gimbal";  // geometry_msgs/Vector3Stamped
inline constexpr const char* kGimbalCommand = "/cinepilot/gimbal/command";  // Vector3Stamped
inline constexpr const char* kMapOccupied = "/cinepilot/map/occupied";  // sensor_msgs/PointCloud2
inline constexpr const char* kPlan = "/cinepilot/plan";                 // nav_msgs/Path
inline constexpr const char* kActorPose = "/cinepilot/actor/pose";      // geometry_msgs/PoseStamped
inline constexpr const char* kActorForecast = "/cinepilot/actor/forecast";  // nav_msgs/Path
inline constexpr const char* kSetpoint = "/cinepilot/setpoint";             // nav_msgs/Odometry
inline constexpr const char* kTrackBox = "/cinepilot/track/box";     // geometry_msgs/PolygonStamped
inline constexpr const char* kTf = "/tf";                            // tf2_msgs/TFMessage
inline constexpr const char* kTfStatic = "/tf_static";               // tf2_msgs/TFMessage
inline constexpr const char* kTruthActorPose = "/truth/actor/pose";  // geometry_msgs/PoseStamped
inline constexpr const char* kTruthVehicle = "/truth/vehicle/odometry";  // nav_msgs/Odometry
inline constexpr const char* kTruthCameraBox = "/truth/camera/box";  // std_msgs/Float64MultiArray

// Frames (frames.hpp letters): W, B, L, G, C.
inline constexpr const char* kFrameWorld = "world";
inline constexpr const char* kFrameBody = "base_link";
inline constexpr const char* kFrameLidar = "lidar";
inline constexpr const char* kFrameGimbal = "gimbal";
inline constexpr const char* kFrameCamera = "camera";

/// `/cinepilot/exact_stamps` data layout: [stream, sequence, timestamp, timestamp_sample,
/// source_packets]; stream 0 = LiDAR scan, 1 = camera frame.
inline constexpr int kExactStreamLidar = 0;
inline constexpr int kExactStreamCamera = 1;
/// `/cinepilot/vehicle/state` data layout (17 doubles, exact VehicleState): timestamp,
/// timestamp_sample, px py pz [m, W], vx vy vz [m/s, W], yaw [rad], gimbal yaw pitch roll [rad],
/// has_attitude (0/1), qw qx qy qz (R_W_B; zeros when has_attitude = 0).
inline constexpr int kVehicleStateSize = 17;
/// `/truth/camera/box` data layout: [frame timestamp, has_box, detectable, x, y, width,
/// height] (pixels; the box fields are 0 when has_box = 0).
inline constexpr int kTruthBoxSize = 7;

}  // namespace cinepilot::record::topics
