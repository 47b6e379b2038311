#include <cmath>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "cinepilot/core/config_fields.hpp"

#include "cinepilot/record/bag_replay.hpp"

namespace cinepilot::record {

namespace {

BagError bad(const std::string& what) {
  return BagError(BagErrorKind::kBadConfig, "replay config: " + what);
}

}  // namespace

const config::Fields<ReplayConfig>& replayConfigFields() {
  using config::closed;
  using R = ReplayConfig;
  static const config::Fields<ReplayConfig> fields = [] {
    config::Fields<ReplayConfig> f;
    const auto topic = [&f](const char* key, std::string R::*member, const char* doc) {
      f.text(
          key, [member](R & c) -> auto& { return c.*member; }, doc);
    };
    using S = std::vector<std::pair<std::string, std::string>>;
    topic("lidar_topic", &R::lidar_topic, "sensor_msgs/PointCloud2 scans (empty: none)");
    topic("camera_topic", &R::camera_topic, "camera images (empty: none)");
    f.choice(
        "camera_type", [](R & c) -> auto& { return c.camera_type; },
        S{{"auto", "auto"}, {"compressed", "compressed"}, {"raw", "raw"}},
        "sensor_msgs/CompressedImage or Image (auto: from the bag)");
    topic("camera_info_topic", &R::camera_info_topic, "sensor_msgs/CameraInfo");
    topic("vehicle_state_topic", &R::vehicle_state_topic, "the recorder's exact vehicle states");
    topic("pose_topic", &R::pose_topic, "vehicle pose when there are no exact states");
    f.choice(
        "pose_type", [](R & c) -> auto& { return c.pose_type; },
        S{{"auto", "auto"}, {"odometry", "odometry"}, {"pose", "pose"}, {"tf", "tf"}},
        "message type of the pose stream");
    topic("tf_topic", &R::tf_topic, "TF stream (pose_type tf)");
    topic("tf_world_frame", &R::tf_world_frame, "TF parent frame");
    topic("tf_body_frame", &R::tf_body_frame, "TF child frame");
    f.choice(
        "odometry_twist_frame", [](R & c) -> auto& { return c.odometry_twist_frame; },
        S{{"auto", "auto"}, {"world", "world"}, {"child", "child"}},
        "frame of nav_msgs/Odometry twists");
    topic("gimbal_topic", &R::gimbal_topic, "gimbal angles (absent: fixed_gimbal_deg)");
    f.custom(
        [] {
          config::FieldInfo i;
          i.key = "fixed_gimbal_deg";
          i.kind = config::Kind::kRealList;
          i.size = 3;
          i.unit = "deg";
          i.range = closed(-360, 360);
          i.doc = "roll, pitch, yaw of a camera fixed to the body";
          return i;
        }(),
        [](const R& c) -> config::Value {
          const double deg = 180.0 / M_PI;
          return std::vector<double>{c.fixed_gimbal.roll_rad * deg, c.fixed_gimbal.pitch_rad * deg,
                                     c.fixed_gimbal.yaw_rad * deg};
        },
        [](R& c, const config::Value& v) {
          const auto& d = std::get<std::vector<double>>(v);
          const double rad = M_PI / 180.0;
          c.fixed_gimbal.roll_rad = d[0] * rad;
          c.fixed_gimbal.pitch_rad = d[1] * rad;
          c.fixed_gimbal.yaw_rad = d[2] * rad;
        });
    topic("truth_box_topic", &R::truth_box_topic, "simulated runs: the actor's true box");
    topic("exact_stamps_topic", &R::exact_stamps_topic, "the recorder's exact stamps");
    topic("meta_topic", &R::meta_topic, "the recorder's run information");
    topic("point_time_field", &R::point_time_field, "per-point time field of the scans");
    f.number(
        "point_time_scale", [](R & c) -> auto& { return c.point_time_scale; }, "s/unit",
        config::leftOpen(0, 1e3), "point time field unit in seconds (1e-9 for ns)");
    topic("point_ring_field", &R::point_ring_field, "per-point ring field");
    topic("point_intensity_field", &R::point_intensity_field, "per-point intensity field");
    topic("point_hit_field", &R::point_hit_field, "per-point hit flag (absent: all hits)");
    f.flag(
         "drop_non_finite_points", [](R & c) -> auto& { return c.drop_non_finite_points; },
         "drop NaN points instead of refusing the scan")
        .flag(
            "require_lidar", [](R & c) -> auto& { return c.require_lidar; },
            "a missing LiDAR stream is an error")
        .flag(
            "require_camera", [](R & c) -> auto& { return c.require_camera; },
            "a missing camera stream is an error");
    return f;
  }();
  return fields;
}

ReplayConfig replayConfigFromYaml(const std::string& yaml_text, const ReplayConfig& base) {
  YAML::Node root;
  try {
    root = config::loadYamlDocument(yaml_text);
  } catch (const YAML::Exception& e) {
    throw bad(std::string("not YAML: ") + e.what());
  }
  if (root.IsMap() && root["replay"]) root = root["replay"];
  ReplayConfig c = base;
  if (!root || root.IsNull()) return c;
  try {
    replayConfigFields().read(root, "replay", c);
  } catch (const std::invalid_argument& e) {
    throw bad(e.what());
  }
  if (c.lidar_topic.empty() && c.require_lidar)
    throw bad("replay.lidar_topic is empty but replay.require_lidar is true");
  if (c.camera_topic.empty() && c.require_camera)
    throw bad("replay.camera_topic is empty but replay.require_camera is true");
  return c;
}

}  // namespace cinepilot::record
