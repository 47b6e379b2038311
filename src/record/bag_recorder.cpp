#include "cinepilot/record/bag_recorder.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <time.h>

#include <geometry_msgs/PolygonStamped.h>
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <geometry_msgs/Vector3Stamped.h>
#include <nav_msgs/Odometry.h>
#include <nav_msgs/Path.h>
#include <rosbag/bag.h>
#include <rosbag/exceptions.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_msgs/String.h>
#include <std_msgs/UInt8MultiArray.h>
#include <tf2_msgs/TFMessage.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cinepilot/record/bag_time.hpp"
#include "cinepilot/record/topics.hpp"
#include "ros_conversions.hpp"

namespace cinepilot::record {

const char* imageFormatName(ImageFormat format) {
  switch (format) {
    case ImageFormat::kRaw:
      return "raw";
    case ImageFormat::kPng:
      return "png";
    case ImageFormat::kJpeg:
      return "jpeg";
  }
  return "?";
}

namespace {

using detail::rosTime;

// The occupied voxel centres of a grid, in GridSpec index order (the same list as
// MappingStage::occupiedCentres). Reads the stored bytes in place, which is several times
// faster than a state() lookup per voxel.
std::vector<Eigen::Vector3d> occupiedCentres(const mapping::OccupancyGrid& grid) {
  const mapping::GridSpec& spec = grid.spec();
  std::vector<Eigen::Vector3d> out;
  for (int k = 0; k < spec.size.z(); ++k) {
    for (int j = 0; j < spec.size.y(); ++j) {
      for (int i = 0; i < spec.size.x(); ++i) {
        const Eigen::Vector3i v(i, j, k);
        const std::uint8_t value = grid.valueAtStorage(grid.storageIndex(v));
        if (grid.stateOfValue(value) == mapping::VoxelState::Occupied)
          out.push_back(spec.centre(v));
      }
    }
  }
  return out;
}

std::vector<double> isometryRowMajor(const Eigen::Isometry3d& T) {
  std::vector<double> v;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) v.push_back(T.matrix()(r, c));
  return v;
}

geometry_msgs::PoseStamped poseMsg(const ros::Time& stamp, const Eigen::Vector3d& p, double yaw) {
  geometry_msgs::PoseStamped m;
  m.header.stamp = stamp;
  m.header.frame_id = topics::kFrameWorld;
  m.pose.position.x = p.x();
  m.pose.position.y = p.y();
  m.pose.position.z = p.z();
  m.pose.orientation = detail::yawQuaternion(yaw);
  return m;
}

nav_msgs::Odometry odometryMsg(const ros::Time& stamp, const VehicleState& s,
                               const char* child_frame) {
  nav_msgs::Odometry o;
  o.header.stamp = stamp;
  o.header.frame_id = topics::kFrameWorld;
  o.child_frame_id = child_frame;
  o.pose.pose.position.x = s.position_W.x();
  o.pose.pose.position.y = s.position_W.y();
  o.pose.pose.position.z = s.position_W.z();
  o.pose.pose.orientation = s.attitude_W_B ? detail::toMsg(s.attitude_W_B->normalized())
                                           : detail::yawQuaternion(s.yaw_rad);
  // Velocity in W (not REP 105's child frame): it is what the pipeline has, and it comes back
  // unchanged; docs/recording.md says so and the replay's odometry_twist_frame reads both.
  o.twist.twist.linear.x = s.velocity_W.x();
  o.twist.twist.linear.y = s.velocity_W.y();
  o.twist.twist.linear.z = s.velocity_W.z();
  return o;
}

geometry_msgs::Vector3Stamped gimbalMsg(const ros::Time& stamp, const GimbalAngles& g) {
  geometry_msgs::Vector3Stamped m;
  m.header.stamp = stamp;
  m.header.frame_id = topics::kFrameBody;
  m.vector.x = g.roll_rad;
  m.vector.y = g.pitch_rad;
  m.vector.z = g.yaw_rad;
  return m;
}

}  // namespace

struct BagRecorder::Impl {
  using Job = std::function<void(Impl&)>;

  RecorderConfig config;
  std::string path;
  std::int64_t epoch_ns = 0;
  rosbag::Bag bag;  // writer thread only (after construction)

  mutable std::mutex mutex;       // guards queue, open, last_error, camera, last_map_stamp
  std::condition_variable cv;     // writer: work or stop
  std::condition_variable space;  // producers (block_when_full): room in the queue
  std::deque<Job> queue;
  bool open = false;
  bool stopping = false;
  std::string last_error;
  BagRecorder::CameraModelProvider camera_provider;
  // Writer thread only: the model for the last frame size seen.
  int camera_width = -1, camera_height = -1;
  std::optional<CameraModel> camera_for_size;
  double last_map_stamp = -std::numeric_limits<double>::infinity();
  std::thread writer;
  std::mutex close_mutex;  // serialises close()

  std::atomic<std::uint64_t> queued{0}, written{0}, dropped{0}, write_errors{0}, encode_errors{0};
  std::atomic<std::size_t> high_water{0};
  std::atomic<std::uint64_t> producer_waits{0};
  std::atomic<std::int64_t> wait_ns{0};
  std::atomic<std::int64_t> writer_cpu_ns{0};

  ros::Time stamp(double t_s) const { return rosTime(bagNanoseconds(t_s, epoch_ns)); }

  template <class M>
  void write(const char* topic, const ros::Time& t, const M& msg) {
    bag.write(topic, t, msg);
    written.fetch_add(1, std::memory_order_relaxed);
  }

  void fail(const std::string& what) {
    write_errors.fetch_add(1, std::memory_order_relaxed);
    std::lock_guard<std::mutex> lock(mutex);
    last_error = what;
  }

  bool push(Job job) {
    {
      std::unique_lock<std::mutex> lock(mutex);
      if (config.block_when_full && open && !stopping && queue.size() >= config.queue_capacity) {
        const auto t0 = std::chrono::steady_clock::now();
        space.wait(lock, [&] { return !open || stopping || queue.size() < config.queue_capacity; });
        producer_waits.fetch_add(1, std::memory_order_relaxed);
        wait_ns.fetch_add(std::chrono::duration_cast<std::chrono::nanoseconds>(
                              std::chrono::steady_clock::now() - t0)
                              .count(),
                          std::memory_order_relaxed);
      }
      if (!open || stopping || queue.size() >= config.queue_capacity) {
        dropped.fetch_add(1, std::memory_order_relaxed);
        return false;
      }
      queue.push_back(std::move(job));
      const std::size_t n = queue.size();
      if (n > high_water.load(std::memory_order_relaxed)) high_water.store(n);
    }
    queued.fetch_add(1, std::memory_order_relaxed);
    cv.notify_one();
    return true;
  }

  void run() {
    for (;;) {
      Job job;
      {
        std::unique_lock<std::mutex> lock(mutex);
        cv.wait(lock, [&] { return stopping || !queue.empty(); });
        if (queue.empty()) {  // stopping and drained
          timespec cpu{};
          if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &cpu) == 0)
            writer_cpu_ns.store(static_cast<std::int64_t>(cpu.tv_sec) * 1000000000LL + cpu.tv_nsec);
          return;
        }
        job = std::move(queue.front());
        queue.pop_front();
      }
      space.notify_one();
      try {
        job(*this);
      } catch (const std::exception& e) {
        fail(e.what());
      }
    }
  }

  // Writer thread: the camera model for frames of this size (the provider is asked once per
  // size, not per frame).
  std::optional<CameraModel> cameraModelFor(int width, int height) {
    BagRecorder::CameraModelProvider provider;
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (width == camera_width && height == camera_height) return camera_for_size;
      provider = camera_provider;
      camera_width = width;
      camera_height = height;
    }
    std::optional<CameraModel> model;
    if (provider) {
      try {
        model = provider(width, height);
      } catch (const std::exception& e) {
        fail(std::string("camera model: ") + e.what());
      }
    }
    std::lock_guard<std::mutex> lock(mutex);
    camera_for_size = model;
    return model;
  }

  void writeHeaderMessages() {
    nlohmann::json meta;
    meta["format"] = "cinepilot-bag";
    meta["version"] = 1;
    meta["epoch_offset_ns"] = epoch_ns;
    meta["lossless_images"] = config.image_format != ImageFormat::kJpeg;
    meta["image_format"] = imageFormatName(config.image_format);
    meta["image_topic"] =
        config.image_format == ImageFormat::kRaw ? topics::kCameraImageRaw : topics::kCameraImage;
    meta["T_B_L"] = isometryRowMajor(config.T_B_L);
    meta["t_B_G_m"] = {config.t_B_G_m.x(), config.t_B_G_m.y(), config.t_B_G_m.z()};
    meta["T_G_C"] = isometryRowMajor(config.T_G_C);
    meta["frames"] = {{"world", "W, ENU"},
                      {"base_link", "B, FLU"},
                      {"lidar", "L, FLU"},
                      {"gimbal", "G, FLU"},
                      {"camera", "C, optical (x right, y down, z fwd)"}};
    if (!config.run_info_json.empty()) meta["run"] = nlohmann::json::parse(config.run_info_json);
    std_msgs::String s;
    s.data = meta.dump();
    const ros::Time t0 = stamp(0.0);
    write(topics::kMeta, t0, s);

    tf2_msgs::TFMessage tf;
    geometry_msgs::TransformStamped bl;
    bl.header.stamp = t0;
    bl.header.frame_id = topics::kFrameBody;
    bl.child_frame_id = topics::kFrameLidar;
    bl.transform = detail::toTransform(config.T_B_L);
    tf.transforms.push_back(bl);
    geometry_msgs::TransformStamped gc;
    gc.header.stamp = t0;
    gc.header.frame_id = topics::kFrameGimbal;
    gc.child_frame_id = topics::kFrameCamera;
    gc.transform = detail::toTransform(config.T_G_C);
    tf.transforms.push_back(gc);
    write(topics::kTfStatic, t0, tf);
  }
};

BagRecorder::BagRecorder(const std::string& path, const RecorderConfig& config)
    : impl_(std::make_unique<Impl>()) {
  if (config.queue_capacity == 0)
    throw std::invalid_argument("recorder: queue_capacity must be > 0");
  if (config.jpeg_quality < 0 || config.jpeg_quality > 100) {
    throw std::invalid_argument("recorder: jpeg_quality must be 0-100, got " +
                                std::to_string(config.jpeg_quality));
  }
  if (config.png_compression < 0 || config.png_compression > 9) {
    throw std::invalid_argument("recorder: png_compression must be 0-9");
  }
  if (!(config.map_publish_period_s > 0)) {
    throw std::invalid_argument("recorder: map_publish_period_s must be > 0");
  }
  if (!config.run_info_json.empty()) {
    nlohmann::json run;
    try {
      run = nlohmann::json::parse(config.run_info_json);
    } catch (const std::exception& e) {
      throw std::invalid_argument(std::string("recorder: run_info_json is not JSON: ") + e.what());
    }
    if (!run.is_object())
      throw std::invalid_argument("recorder: run_info_json must be a JSON object");
  }
  Impl& d = *impl_;
  d.config = config;
  d.path = path;
  if (config.epoch_offset_ns >= 0) {
    d.epoch_ns = config.epoch_offset_ns;
  } else {
    const auto now = std::chrono::system_clock::now().time_since_epoch();
    d.epoch_ns = std::chrono::duration_cast<std::chrono::seconds>(now).count() * 1000000000LL;
  }
  try {
    d.bag.open(path, rosbag::bagmode::Write);
    d.bag.setChunkThreshold(std::max<std::uint32_t>(config.chunk_threshold_bytes, 4096));
    d.bag.setCompression(rosbag::compression::Uncompressed);
    d.writeHeaderMessages();
  } catch (const std::exception& e) {
    throw std::runtime_error("recorder: cannot write bag '" + path + "': " + e.what());
  }
  d.open = true;
  d.writer = std::thread([this] { impl_->run(); });
}

BagRecorder::~BagRecorder() { close(); }

void BagRecorder::close() {
  Impl& d = *impl_;
  std::lock_guard<std::mutex> serial(d.close_mutex);
  {
    std::lock_guard<std::mutex> lock(d.mutex);
    if (!d.open) return;
    d.stopping = true;
  }
  d.cv.notify_all();
  d.space.notify_all();
  if (d.writer.joinable()) d.writer.join();
  try {
    d.bag.close();
  } catch (const std::exception& e) {
    d.fail(std::string("close: ") + e.what());
  }
  std::lock_guard<std::mutex> lock(d.mutex);
  d.open = false;
}

bool BagRecorder::isOpen() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->open && !impl_->stopping;
}

void BagRecorder::setCameraModel(const CameraModel& model) {
  setCameraModelProvider([model](int, int) { return std::optional<CameraModel>(model); });
}

void BagRecorder::setCameraModelProvider(CameraModelProvider provider) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->camera_provider = std::move(provider);
  impl_->camera_width = impl_->camera_height = -1;  // re-ask at the next frame
}

void BagRecorder::onVehicleState(const VehicleState& state) {
  impl_->push([state](Impl& d) {
    const ros::Time t = d.stamp(state.timestamp);
    const ros::Time ts = d.stamp(state.timestamp_sample);
    d.write(topics::kOdometry, t, odometryMsg(ts, state, topics::kFrameBody));

    std_msgs::Float64MultiArray exact;
    exact.layout.dim.resize(1);
    exact.layout.dim[0].label = "vehicle_state";
    exact.layout.dim[0].size = topics::kVehicleStateSize;
    exact.layout.dim[0].stride = topics::kVehicleStateSize;
    const Eigen::Quaterniond q =
        state.attitude_W_B ? *state.attitude_W_B : Eigen::Quaterniond(0, 0, 0, 0);
    exact.data = {state.timestamp,
                  state.timestamp_sample,
                  state.position_W.x(),
                  state.position_W.y(),
                  state.position_W.z(),
                  state.velocity_W.x(),
                  state.velocity_W.y(),
                  state.velocity_W.z(),
                  state.yaw_rad,
                  state.gimbal.yaw_rad,
                  state.gimbal.pitch_rad,
                  state.gimbal.roll_rad,
                  state.attitude_W_B ? 1.0 : 0.0,
                  q.w(),
                  q.x(),
                  q.y(),
                  q.z()};
    d.write(topics::kVehicleState, t, exact);

    d.write(topics::kGimbal, t, gimbalMsg(ts, state.gimbal));

    tf2_msgs::TFMessage tf;
    geometry_msgs::TransformStamped wb;
    wb.header.stamp = ts;
    wb.header.frame_id = topics::kFrameWorld;
    wb.child_frame_id = topics::kFrameBody;
    Eigen::Isometry3d T_W_B = bodyPose(state.position_W, state.yaw_rad);
    if (state.attitude_W_B) T_W_B.linear() = state.attitude_W_B->normalized().toRotationMatrix();
    wb.transform = detail::toTransform(T_W_B);
    tf.transforms.push_back(wb);
    geometry_msgs::TransformStamped bg;
    bg.header.stamp = ts;
    bg.header.frame_id = topics::kFrameBody;
    bg.child_frame_id = topics::kFrameGimbal;
    Eigen::Isometry3d T_B_G = Eigen::Isometry3d::Identity();
    T_B_G.linear() = R_B_G(state.gimbal);
    T_B_G.translation() = d.config.t_B_G_m;
    bg.transform = detail::toTransform(T_B_G);
    tf.transforms.push_back(bg);
    d.write(topics::kTf, t, tf);
  });
}

void BagRecorder::onScan(const LidarScan& scan) { onScan(std::make_shared<const LidarScan>(scan)); }

void BagRecorder::onScan(const std::shared_ptr<const LidarScan>& shared) {
  if (!shared) return;
  impl_->push([shared](Impl& d) {
    const LidarScan& scan = *shared;
    // Bag time = revolution complete, header stamp = first point (per-point times after it).
    const ros::Time t = d.stamp(scan.timestamp);
    d.write(topics::kLidarPoints, t, detail::scanToCloud(scan, d.stamp(scan.timestamp_sample)));
    std_msgs::Float64MultiArray exact;
    exact.layout.dim.resize(1);
    exact.layout.dim[0].label = "stream,sequence,timestamp,timestamp_sample,source_packets";
    exact.layout.dim[0].size = 5;
    exact.layout.dim[0].stride = 5;
    exact.data = {static_cast<double>(topics::kExactStreamLidar),
                  static_cast<double>(scan.sequence), scan.timestamp, scan.timestamp_sample,
                  static_cast<double>(scan.source_packets)};
    d.write(topics::kExactStamps, t, exact);
  });
}

void BagRecorder::onFrame(const std::shared_ptr<const CameraImage>& image) {
  if (!image) return;
  impl_->push([image](Impl& d) {
    const ros::Time t = d.stamp(image->timestamp);
    const cv::Mat& bgr = image->bgr;
    if (bgr.empty() || bgr.type() != CV_8UC3) {
      d.encode_errors.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    std_msgs::Header header;
    header.stamp = t;
    header.frame_id = topics::kFrameCamera;
    header.seq = static_cast<std::uint32_t>(image->sequence);
    if (d.config.image_format == ImageFormat::kRaw) {
      sensor_msgs::Image msg;
      msg.header = header;
      msg.height = static_cast<std::uint32_t>(bgr.rows);
      msg.width = static_cast<std::uint32_t>(bgr.cols);
      msg.encoding = "bgr8";
      msg.is_bigendian = 0;
      msg.step = static_cast<std::uint32_t>(bgr.cols * 3);
      msg.data.resize(static_cast<std::size_t>(msg.step) * msg.height);
      if (bgr.isContinuous()) {
        std::memcpy(msg.data.data(), bgr.data, msg.data.size());
      } else {
        for (int r = 0; r < bgr.rows; ++r)
          std::memcpy(msg.data.data() + static_cast<std::size_t>(r) * msg.step, bgr.ptr(r),
                      msg.step);
      }
      d.write(topics::kCameraImageRaw, t, msg);
    } else {
      sensor_msgs::CompressedImage msg;
      msg.header = header;
      bool ok = false;
      if (d.config.image_format == ImageFormat::kPng) {
        msg.format = "png";
        ok = cv::imencode(".png", bgr, msg.data,
                          {cv::IMWRITE_PNG_COMPRESSION, d.config.png_compression});
      } else {
        msg.format = "jpeg";
        ok = cv::imencode(".jpg", bgr, msg.data, {cv::IMWRITE_JPEG_QUALITY, d.config.jpeg_quality});
      }
      if (!ok) {
        d.encode_errors.fetch_add(1, std::memory_order_relaxed);
        return;
      }
      d.write(topics::kCameraImage, t, msg);
    }
    if (const std::optional<CameraModel> camera = d.cameraModelFor(bgr.cols, bgr.rows))
      d.write(topics::kCameraInfo, t, detail::toCameraInfo(*camera, t, topics::kFrameCamera));
    std_msgs::Float64MultiArray exact;
    exact.layout.dim.resize(1);
    exact.layout.dim[0].label = "stream,sequence,timestamp,timestamp_sample,source_packets";
    exact.layout.dim[0].size = 5;
    exact.layout.dim[0].stride = 5;
    exact.data = {static_cast<double>(topics::kExactStreamCamera),
                  static_cast<double>(image->sequence), image->timestamp, image->timestamp, 0.0};
    d.write(topics::kExactStamps, t, exact);
  });
}

void BagRecorder::onMap(const std::shared_ptr<const MapSnapshot>& /*map*/) {}

void BagRecorder::onVision(const runtime::FrameRecord& record,
                           const std::shared_ptr<const ActorEstimate>& estimate,
                           const std::optional<GimbalAngles>& gimbal_command) {
  const double stamp_s = record.timestamp;
  const std::optional<cv::Rect2d> box = record.box_px;
  impl_->push([stamp_s, box, estimate, gimbal_command](Impl& d) {
    const ros::Time t = d.stamp(stamp_s);
    geometry_msgs::PolygonStamped poly;
    poly.header.stamp = t;
    poly.header.frame_id = topics::kFrameCamera;
    if (box) {
      const double xs[4] = {box->x, box->x + box->width, box->x + box->width, box->x};
      const double ys[4] = {box->y, box->y, box->y + box->height, box->y + box->height};
      for (int i = 0; i < 4; ++i) {
        geometry_msgs::Point32 p;
        p.x = static_cast<float>(xs[i]);
        p.y = static_cast<float>(ys[i]);
        p.z = 0;
        poly.polygon.points.push_back(p);
      }
    }
    d.write(topics::kTrackBox, t, poly);
    if (estimate && !estimate->forecast.poses.empty()) {
      const ActorForecast& f = estimate->forecast;
      const ros::Time te = d.stamp(estimate->timestamp);
      const Eigen::Vector4d& p0 = f.poses.front();
      d.write(topics::kActorPose, te, poseMsg(te, p0.head<3>(), p0.w()));
      nav_msgs::Path path;
      path.header.stamp = te;
      path.header.frame_id = topics::kFrameWorld;
      for (std::size_t i = 0; i < f.poses.size(); ++i) {
        path.poses.push_back(poseMsg(d.stamp(f.t0 + static_cast<double>(i) * f.dt),
                                     f.poses[i].head<3>(), f.poses[i].w()));
      }
      d.write(topics::kActorForecast, te, path);
    }
    if (gimbal_command) d.write(topics::kGimbalCommand, t, gimbalMsg(t, *gimbal_command));
  });
}

void BagRecorder::onPlan(const std::shared_ptr<const PlannedTrajectory>& plan) {
  if (!plan) return;
  impl_->push([plan](Impl& d) {
    const Trajectory& tr = plan->trajectory;
    const ros::Time t = d.stamp(plan->timestamp);
    nav_msgs::Path path;
    path.header.stamp = t;
    path.header.frame_id = topics::kFrameWorld;
    const double yaw0 = tr.yaw.empty() ? 0.0 : tr.yaw.front();
    path.poses.push_back(poseMsg(d.stamp(tr.t0), plan->q0_W, yaw0));
    for (int i = 0; i < tr.size(); ++i) {
      const double yaw = static_cast<std::size_t>(i) < tr.yaw.size() ? tr.yaw[i] : yaw0;
      path.poses.push_back(
          poseMsg(d.stamp(tr.t0 + (i + 1) * tr.dt), tr.waypoints.row(i).transpose(), yaw));
    }
    d.write(topics::kPlan, t, path);
  });
}

void BagRecorder::onSetpoint(double timestamp, const control::Setpoint& sp) {
  impl_->push([timestamp, sp](Impl& d) {
    const ros::Time t = d.stamp(timestamp);
    nav_msgs::Odometry o;
    o.header.stamp = d.stamp(sp.timestamp);
    o.header.frame_id = topics::kFrameWorld;
    // The hold flag travels in child_frame_id: "setpoint_hold" = hold the current position
    // (the pose and velocity are then not meant to be flown).
    o.child_frame_id = sp.hold ? "setpoint_hold" : "setpoint";
    o.pose.pose.position.x = sp.position_W.x();
    o.pose.pose.position.y = sp.position_W.y();
    o.pose.pose.position.z = sp.position_W.z();
    o.pose.pose.orientation = detail::yawQuaternion(sp.yaw_rad);
    o.twist.twist.linear.x = sp.velocity_W.x();
    o.twist.twist.linear.y = sp.velocity_W.y();
    o.twist.twist.linear.z = sp.velocity_W.z();
    o.twist.twist.angular.z = sp.yaw_rate_radps;
    d.write(topics::kSetpoint, t, o);
  });
}

void BagRecorder::onRawPacket(double stamp_s, const std::uint8_t* data, std::size_t size) {
  if (data == nullptr || size == 0) return;
  std::vector<std::uint8_t> bytes(data, data + size);
  impl_->push([stamp_s, bytes = std::move(bytes)](Impl& d) {
    std_msgs::UInt8MultiArray m;
    m.layout.dim.resize(1);
    m.layout.dim[0].label = "vlp16_udp_payload";
    m.layout.dim[0].size = static_cast<std::uint32_t>(bytes.size());
    m.layout.dim[0].stride = static_cast<std::uint32_t>(bytes.size());
    m.data = bytes;
    d.write(topics::kLidarPackets, d.stamp(stamp_s), m);
  });
}

bool BagRecorder::wantsOccupancy(double stamp_s) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->open && !impl_->stopping &&
         stamp_s >= impl_->last_map_stamp + impl_->config.map_publish_period_s - 1e-9;
}

// Claims the map slot at `stamp_s` (false: too soon after the last one).
static bool claimMapSlot(std::mutex& mutex, double& last_map_stamp, double period_s,
                         double stamp_s) {
  std::lock_guard<std::mutex> lock(mutex);
  if (stamp_s < last_map_stamp + period_s - 1e-9) return false;
  last_map_stamp = stamp_s;
  return true;
}

void BagRecorder::onOccupancy(double stamp_s,
                              const std::shared_ptr<const mapping::OccupancyGrid>& grid) {
  if (!grid) return;
  if (!claimMapSlot(impl_->mutex, impl_->last_map_stamp, impl_->config.map_publish_period_s,
                    stamp_s))
    return;
  impl_->push([stamp_s, grid](Impl& d) {
    const ros::Time t = d.stamp(stamp_s);
    d.write(topics::kMapOccupied, t,
            detail::pointsToCloud(occupiedCentres(*grid), t, topics::kFrameWorld));
  });
}

void BagRecorder::onOccupied(double stamp_s, const std::vector<Eigen::Vector3d>& centres_W) {
  if (!claimMapSlot(impl_->mutex, impl_->last_map_stamp, impl_->config.map_publish_period_s,
                    stamp_s))
    return;
  auto copy = std::make_shared<const std::vector<Eigen::Vector3d>>(centres_W);
  impl_->push([stamp_s, copy](Impl& d) {
    const ros::Time t = d.stamp(stamp_s);
    d.write(topics::kMapOccupied, t, detail::pointsToCloud(*copy, t, topics::kFrameWorld));
  });
}

void BagRecorder::onTruthActorPose(double stamp_s, const Eigen::Vector3d& position_W,
                                   double yaw_rad) {
  impl_->push([stamp_s, position_W, yaw_rad](Impl& d) {
    const ros::Time t = d.stamp(stamp_s);
    d.write(topics::kTruthActorPose, t, poseMsg(t, position_W, yaw_rad));
  });
}

void BagRecorder::onTruthVehicle(const VehicleState& truth) {
  impl_->push([truth](Impl& d) {
    d.write(topics::kTruthVehicle, d.stamp(truth.timestamp),
            odometryMsg(d.stamp(truth.timestamp_sample), truth, topics::kFrameBody));
  });
}

void BagRecorder::onTruthCameraBox(double frame_stamp_s, const std::optional<cv::Rect2d>& box_px,
                                   bool detectable) {
  impl_->push([frame_stamp_s, box_px, detectable](Impl& d) {
    std_msgs::Float64MultiArray m;
    m.layout.dim.resize(1);
    m.layout.dim[0].label = "timestamp,has_box,detectable,x_px,y_px,width_px,height_px";
    m.layout.dim[0].size = topics::kTruthBoxSize;
    m.layout.dim[0].stride = topics::kTruthBoxSize;
    m.data = {frame_stamp_s,
              box_px ? 1.0 : 0.0,
              detectable ? 1.0 : 0.0,
              box_px ? box_px->x : 0.0,
              box_px ? box_px->y : 0.0,
              box_px ? box_px->width : 0.0,
              box_px ? box_px->height : 0.0};
    d.write(topics::kTruthCameraBox, d.stamp(frame_stamp_s), m);
  });
}

RecorderStats BagRecorder::stats() const {
  const Impl& d = *impl_;
  RecorderStats s;
  s.queued = d.queued.load();
  s.written = d.written.load();
  s.dropped = d.dropped.load();
  s.write_errors = d.write_errors.load();
  s.encode_errors = d.encode_errors.load();
  s.queue_high_water = d.high_water.load();
  s.producer_waits = d.producer_waits.load();
  s.producer_wait_s = static_cast<double>(d.wait_ns.load()) * 1e-9;
  s.writer_cpu_s = static_cast<double>(d.writer_cpu_ns.load()) * 1e-9;
  return s;
}

std::uint64_t BagRecorder::dropped() const { return impl_->dropped.load(); }

std::string BagRecorder::lastError() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->last_error;
}

std::int64_t BagRecorder::epochOffsetNanoseconds() const { return impl_->epoch_ns; }

const std::string& BagRecorder::path() const { return impl_->path; }

}  // namespace cinepilot::record
