// record: BagRecorder -> bag -> BagReplay round trips (bit-exact), rosbag-level content,
// error handling (not a bag, truncated, killed, missing streams, damaged records and
// messages), foreign bags (Odometry / PoseStamped / TF poses, raw images, no gimbal), the
// replay config, and a bag written by Python's rosbag from the real VLP-16 capture and
// UAV123 frames.

#include <gtest/gtest.h>

#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>
#include <typeinfo>

#include <geometry_msgs/PolygonStamped.h>
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/Vector3Stamped.h>
#include <nav_msgs/Odometry.h>
#include <nav_msgs/Path.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_msgs/String.h>
#include <std_msgs/UInt8MultiArray.h>
#include <tf2_msgs/TFMessage.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/record/bag_replay.hpp"
#include "cinepilot/record/bag_time.hpp"
#include "cinepilot/record/topics.hpp"
#include "sample_recording.hpp"

namespace fs = std::filesystem;
using namespace cinepilot;
using namespace cinepilot::record;

namespace {

fs::path tempDir() {
  const fs::path dir =
      fs::temp_directory_path() / ("cinepilot_record_" + std::to_string(::getpid()) + "_" +
                                   ::testing::UnitTest::GetInstance()->current_test_info()->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

bool sameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
// memcmp of n bytes; n == 0 is equal without the call: an empty vector's data() may be null,
// and memcmp with a null pointer is undefined even for 0 bytes (UBSan "null pointer passed as
// argument 1" on the sample's scan 2, which has no per-point times).
bool sameBytes(const void* a, const void* b, std::size_t n) {
  return n == 0 || std::memcmp(a, b, n) == 0;
}

#define EXPECT_BITS(a, b) EXPECT_TRUE(sameBits((a), (b))) << #a " = " << (a) << " vs " << (b)

std::string writeSample(const fs::path& dir, const sample::Sample& s,
                        RecorderConfig cfg = sample::sampleConfig()) {
  const std::string path = (dir / "sample.bag").string();
  BagRecorder rec(path, cfg);
  sample::recordSample(s, rec);
  rec.close();
  EXPECT_EQ(rec.dropped(), 0u);
  EXPECT_EQ(rec.stats().write_errors, 0u) << rec.lastError();
  return path;
}

BagErrorKind errorKind(const std::string& path, const ReplayConfig& cfg, std::string* message) {
  try {
    BagReplay replay(path, cfg);
  } catch (const BagError& e) {
    *message = e.what();
    return e.kind();
  }
  ADD_FAILURE() << "no BagError for " << path;
  return BagErrorKind::kBadConfig;
}

bool haveRosbagCli() { return fs::exists("/usr/bin/rosbag") && fs::exists("/usr/bin/python3"); }

int run(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

}  // namespace

TEST(BagTime, SimClockTimesRoundTripBitExactly) {
  // runtime::SimClock reports now() = ns * 1e-9; every such time must come back unchanged.
  const std::int64_t epoch = 1700000000LL * 1000000000LL;
  std::mt19937_64 rng(3);
  for (int i = 0; i < 200000; ++i) {
    const std::int64_t ns = i < 100000 ? i * 10000000LL  // 0.01 s steps up to 1000 s
                                       : static_cast<std::int64_t>(rng() % 86400000000000ULL);
    const double t = static_cast<double>(ns) * 1e-9;
    const std::int64_t bag_ns = bagNanoseconds(t, epoch);
    ASSERT_EQ(bag_ns, epoch + ns);
    ASSERT_TRUE(sameBits(pipelineSeconds(bag_ns, epoch), t)) << ns;
  }
  // Other doubles come back within half a nanosecond.
  double acc = 0;
  for (int i = 0; i < 10000; ++i) {
    acc += 0.01;
    EXPECT_NEAR(pipelineSeconds(bagNanoseconds(acc, epoch), epoch), acc, 0.5e-9);
  }
  EXPECT_EQ(bagNanoseconds(-1.0, 0), 1);  // before the Unix epoch: clamped
  EXPECT_EQ(bagNanoseconds(std::nan(""), epoch), 1);
  EXPECT_EQ(bagNanoseconds(1e300, epoch), 4294967295LL * 1000000000LL);  // year 2106
  EXPECT_EQ(bagNanoseconds(-1e300, epoch), 1);
}

TEST(BagRoundTrip, EveryFieldComesBackBitExact) {
  const fs::path dir = tempDir();
  const sample::Sample s = sample::makeSample();
  const std::string path = writeSample(dir, s);

  const BagReplay replay(path);
  EXPECT_TRUE(replay.hasMeta());
  EXPECT_EQ(replay.offsetNanoseconds(), sample::sampleConfig().epoch_offset_ns);
  EXPECT_TRUE(replay.warnings().empty()) << replay.warnings().front();
  const auto meta = nlohmann::json::parse(replay.metaJson());
  EXPECT_EQ(meta.at("run").at("scenario"), "synthetic");
  EXPECT_EQ(meta.at("image_format"), "raw");
  EXPECT_EQ(meta.at("image_topic"), topics::kCameraImageRaw);

  // States: every double bit-exact, the attitude's presence kept.
  ASSERT_EQ(replay.states().size(), s.states.size());
  for (std::size_t i = 0; i < s.states.size(); ++i) {
    const VehicleState& a = s.states[i];
    const VehicleState& b = replay.states()[i];
    EXPECT_BITS(b.timestamp, a.timestamp);
    EXPECT_BITS(b.timestamp_sample, a.timestamp_sample);
    for (int k = 0; k < 3; ++k) {
      EXPECT_BITS(b.position_W[k], a.position_W[k]);
      EXPECT_BITS(b.velocity_W[k], a.velocity_W[k]);
    }
    EXPECT_BITS(b.yaw_rad, a.yaw_rad);
    EXPECT_BITS(b.gimbal.yaw_rad, a.gimbal.yaw_rad);
    EXPECT_BITS(b.gimbal.pitch_rad, a.gimbal.pitch_rad);
    EXPECT_BITS(b.gimbal.roll_rad, a.gimbal.roll_rad);
    ASSERT_EQ(b.attitude_W_B.has_value(), a.attitude_W_B.has_value()) << i;
    if (a.attitude_W_B) {
      for (int k = 0; k < 4; ++k)
        EXPECT_BITS(b.attitude_W_B->coeffs()[k], a.attitude_W_B->coeffs()[k]);
    }
  }

  // Scans: points, flags, per-point times, rings, intensities, stamps, counters.
  auto scans = replay.scanSource();
  ASSERT_TRUE(scans);
  EXPECT_FALSE(scans->isLive());
  EXPECT_EQ(replay.scanCount(), s.scans.size());
  for (const LidarScan& a : s.scans) {
    const auto stamp = scans->nextStamp();
    ASSERT_TRUE(stamp.has_value());
    EXPECT_BITS(*stamp, a.timestamp);
    const auto b = scans->next(0);
    ASSERT_TRUE(b.has_value());
    EXPECT_BITS(b->timestamp, a.timestamp);
    EXPECT_BITS(b->timestamp_sample, a.timestamp_sample);
    EXPECT_EQ(b->sequence, a.sequence);
    EXPECT_EQ(b->source_packets, a.source_packets);
    ASSERT_EQ(b->points_L.size(), a.points_L.size());
    EXPECT_TRUE(sameBytes(b->points_L.data(), a.points_L.data(), a.points_L.size() * 12));
    EXPECT_EQ(b->is_hit, a.is_hit);
    EXPECT_EQ(b->ring, a.ring);
    EXPECT_EQ(b->intensity, a.intensity);
    ASSERT_EQ(b->time_offset_s.size(), a.time_offset_s.size());
    EXPECT_TRUE(sameBytes(b->time_offset_s.data(), a.time_offset_s.data(),
                          a.time_offset_s.size() * sizeof(float)));
  }
  EXPECT_FALSE(scans->next(0).has_value());
  EXPECT_TRUE(scans->exhausted());
  EXPECT_EQ(scans->counters().messages, s.scans.size());
  EXPECT_EQ(scans->counters().bad_packets, 0u);

  // Frames: lossless (raw sensor_msgs/Image, the default), equal pixel for pixel.
  auto frames = replay.frameSource();
  ASSERT_TRUE(frames);
  for (const auto& a : s.frames) {
    const auto b = frames->next(0);
    ASSERT_TRUE(b.has_value());
    EXPECT_BITS(b->timestamp, a->timestamp);
    EXPECT_EQ(b->sequence, a->sequence);
    ASSERT_EQ(b->bgr.size(), a->bgr.size());
    ASSERT_EQ(b->bgr.type(), CV_8UC3);
    EXPECT_EQ(cv::norm(b->bgr, a->bgr, cv::NORM_INF), 0.0);
  }
  EXPECT_TRUE(frames->exhausted());

  // Truth boxes per frame stamp.
  ASSERT_EQ(replay.truthBoxes().size(), s.truth_boxes.size());
  for (const auto& a : s.truth_boxes) {
    const auto b = replay.truthBoxAt(a.timestamp, 0.0);
    ASSERT_TRUE(b.has_value());
    EXPECT_BITS(b->timestamp, a.timestamp);
    EXPECT_EQ(b->detectable, a.detectable);
    ASSERT_EQ(b->box_px.has_value(), a.box.has_value());
    if (a.box) {
      EXPECT_BITS(b->box_px->x, a.box->x);
      EXPECT_BITS(b->box_px->y, a.box->y);
      EXPECT_BITS(b->box_px->width, a.box->width);
      EXPECT_BITS(b->box_px->height, a.box->height);
    }
  }
  EXPECT_FALSE(replay.truthBoxAt(1234.5).has_value());

  // Camera model from camera_info.
  const auto cam = replay.cameraModel();
  ASSERT_TRUE(cam.has_value());
  EXPECT_EQ(cam->width_px, s.camera.width_px);
  EXPECT_EQ(cam->height_px, s.camera.height_px);
  EXPECT_BITS(cam->fx_px, s.camera.fx_px);
  EXPECT_BITS(cam->cy_px, s.camera.cy_px);
  for (int k = 0; k < 5; ++k) EXPECT_BITS(cam->distortion[k], s.camera.distortion[k]);

  // ReplayFlight: the latest recorded state at or before the replay time.
  auto flight = replay.flight();
  std::string err;
  EXPECT_TRUE(flight->start(&err));
  EXPECT_BITS(flight->state().timestamp, s.states.front().timestamp);
  flight->advanceTo(s.states[10].timestamp);
  EXPECT_BITS(flight->state().position_W.x(), s.states[10].position_W.x());
  flight->advanceTo(0.5 * (s.states[10].timestamp + s.states[11].timestamp));
  EXPECT_BITS(flight->state().timestamp, s.states[10].timestamp);
  flight->advanceTo(-5);
  EXPECT_BITS(flight->state().timestamp, s.states.front().timestamp);
  EXPECT_FALSE(flight->finished());
  flight->advanceTo(100);
  EXPECT_TRUE(flight->finished());
  EXPECT_BITS(flight->state().timestamp, s.states.back().timestamp);
  EXPECT_TRUE(flight->sendSetpoint({}));
  EXPECT_EQ(flight->setpoints(), 1u);
}

TEST(BagRoundTrip, ProductsAreStandardMessagesWithTheRecordedValues) {
  const fs::path dir = tempDir();
  const sample::Sample s = sample::makeSample();
  const std::string path = writeSample(dir, s);
  const std::int64_t epoch = sample::sampleConfig().epoch_offset_ns;

  rosbag::Bag bag(path, rosbag::bagmode::Read);
  std::vector<nav_msgs::Path> plans;
  std::vector<nav_msgs::Odometry> setpoints, odometry;
  std::vector<geometry_msgs::PolygonStamped> boxes;
  std::vector<std_msgs::UInt8MultiArray> packets;
  std::vector<tf2_msgs::TFMessage> statics;
  for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
    if (m.getTopic() == topics::kPlan) plans.push_back(*m.instantiate<nav_msgs::Path>());
    if (m.getTopic() == topics::kSetpoint)
      setpoints.push_back(*m.instantiate<nav_msgs::Odometry>());
    if (m.getTopic() == topics::kOdometry) odometry.push_back(*m.instantiate<nav_msgs::Odometry>());
    if (m.getTopic() == topics::kTrackBox)
      boxes.push_back(*m.instantiate<geometry_msgs::PolygonStamped>());
    if (m.getTopic() == topics::kLidarPackets)
      packets.push_back(*m.instantiate<std_msgs::UInt8MultiArray>());
    if (m.getTopic() == topics::kTfStatic) statics.push_back(*m.instantiate<tf2_msgs::TFMessage>());
  }
  // Plan: q0 then the waypoints, stamped t0 + i dt, values exact (float64 fields).
  ASSERT_EQ(plans.size(), s.plans.size());
  for (std::size_t p = 0; p < plans.size(); ++p) {
    const auto& tr = s.plans[p]->trajectory;
    ASSERT_EQ(plans[p].poses.size(), static_cast<std::size_t>(tr.size() + 1));
    EXPECT_BITS(plans[p].poses[0].pose.position.x, s.plans[p]->q0_W.x());
    for (int i = 0; i < tr.size(); ++i) {
      const auto& pose = plans[p].poses[i + 1];
      EXPECT_BITS(pose.pose.position.x, tr.waypoints(i, 0));
      EXPECT_BITS(pose.pose.position.y, tr.waypoints(i, 1));
      EXPECT_BITS(pose.pose.position.z, tr.waypoints(i, 2));
      EXPECT_NEAR(2 * std::atan2(pose.pose.orientation.z, pose.pose.orientation.w), tr.yaw[i],
                  1e-12);
      EXPECT_EQ(static_cast<std::int64_t>(pose.header.stamp.toNSec()),
                bagNanoseconds(tr.t0 + (i + 1) * tr.dt, epoch));
    }
  }
  // Setpoints: hold flag in child_frame_id, velocity and yaw rate in the twist.
  ASSERT_EQ(setpoints.size(), s.setpoints.size());
  for (std::size_t i = 0; i < setpoints.size(); ++i) {
    const auto& sp = s.setpoints[i].second;
    EXPECT_EQ(setpoints[i].child_frame_id, sp.hold ? "setpoint_hold" : "setpoint");
    EXPECT_BITS(setpoints[i].twist.twist.linear.x, sp.velocity_W.x());
    EXPECT_BITS(setpoints[i].twist.twist.angular.z, sp.yaw_rate_radps);
  }
  // Odometry: pose in world, child base_link, header = timestamp_sample.
  ASSERT_EQ(odometry.size(), s.states.size());
  EXPECT_EQ(odometry[0].child_frame_id, "base_link");
  EXPECT_EQ(static_cast<std::int64_t>(odometry[5].header.stamp.toNSec()),
            bagNanoseconds(s.states[5].timestamp_sample, epoch));
  EXPECT_BITS(odometry[5].pose.pose.position.y, s.states[5].position_W.y());
  // Track boxes: 4 corners when tracked, none otherwise.
  ASSERT_EQ(boxes.size(), s.frames.size());
  EXPECT_EQ(boxes[0].polygon.points.size(), 4u);
  EXPECT_EQ(boxes[1].polygon.points.size(), 0u);
  EXPECT_FLOAT_EQ(boxes[0].polygon.points[2].x, 13.f);
  EXPECT_FLOAT_EQ(boxes[0].polygon.points[2].y, 16.f);
  // Raw packets unchanged.
  ASSERT_EQ(packets.size(), static_cast<std::size_t>(s.packets));
  EXPECT_EQ(packets[2].data.size(), 1206u);
  EXPECT_EQ(packets[2].data[100], static_cast<std::uint8_t>(100 * 7 + 2));
  // Static transforms: the configured mounts.
  ASSERT_EQ(statics.size(), 1u);
  ASSERT_EQ(statics[0].transforms.size(), 2u);
  EXPECT_DOUBLE_EQ(statics[0].transforms[0].transform.translation.x, 0.1);
  EXPECT_EQ(statics[0].transforms[1].header.frame_id, "gimbal");
  EXPECT_EQ(statics[0].transforms[1].child_frame_id, "camera");
}

TEST(BagRoundTrip, JpegFramesDecodeCloseToTheOriginal) {
  const fs::path dir = tempDir();
  sample::Sample s = sample::makeSample(20, 1, 3);
  // A smooth image (JPEG of noise is far off by design).
  for (auto& f : s.frames) {
    auto img = std::make_shared<CameraImage>(*f);
    img->bgr = cv::Mat(240, 320, CV_8UC3);
    for (int y = 0; y < 240; ++y)
      for (int x = 0; x < 320; ++x) img->bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(x % 256, y, 128);
    f = img;
  }
  RecorderConfig cfg = sample::sampleConfig();
  cfg.image_format = ImageFormat::kJpeg;
  cfg.jpeg_quality = 95;
  const std::string path = writeSample(dir, s, cfg);
  const BagReplay replay(path);
  auto frames = replay.frameSource();
  const auto b = frames->next(0);
  ASSERT_TRUE(b.has_value());
  cv::Mat diff;
  cv::absdiff(b->bgr, s.frames[0]->bgr, diff);
  EXPECT_LT(cv::mean(diff)[0], 3.0);
  EXPECT_GT(cv::norm(b->bgr, s.frames[0]->bgr, cv::NORM_INF), 0.0);  // lossy indeed
}

TEST(BagRoundTrip, PngFramesAreLosslessToo) {
  const fs::path dir = tempDir();
  const sample::Sample s = sample::makeSample(20, 1, 3);
  RecorderConfig cfg = sample::sampleConfig();
  cfg.image_format = ImageFormat::kPng;
  const std::string path = writeSample(dir, s, cfg);
  const BagReplay replay(path);
  EXPECT_EQ(nlohmann::json::parse(replay.metaJson()).at("image_format"), "png");
  auto frames = replay.frameSource();
  ASSERT_TRUE(frames);
  for (const auto& a : s.frames) {
    const auto b = frames->next(0);
    ASSERT_TRUE(b.has_value());
    ASSERT_EQ(b->bgr.size(), a->bgr.size());
    EXPECT_EQ(cv::norm(b->bgr, a->bgr, cv::NORM_INF), 0.0);
  }
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  std::size_t compressed = 0, raw = 0;
  for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
    if (m.getTopic() == topics::kCameraImage) {
      ++compressed;
      EXPECT_EQ(m.instantiate<sensor_msgs::CompressedImage>()->format, "png");
    }
    if (m.getTopic() == topics::kCameraImageRaw) ++raw;
  }
  EXPECT_EQ(compressed, s.frames.size());
  EXPECT_EQ(raw, 0u);
}

TEST(BagRecorder, OccupancyGridIsListedOnTheWriterThreadAtMostOncePerPeriod) {
  const fs::path dir = tempDir();
  mapping::GridSpec spec;
  spec.origin = Eigen::Vector3d(-4, -3, -1);
  spec.resolution = 0.5;
  spec.size = Eigen::Vector3i(16, 12, 6);
  mapping::OccupancyGrid grid(spec);
  mapping::VoxelChanges changes;
  const std::vector<Eigen::Vector3i> occupied = {{0, 0, 0}, {15, 11, 5}, {3, 7, 2}, {8, 1, 4}};
  for (const Eigen::Vector3i& v : occupied) grid.setValue(v, 200, changes);
  grid.setValue({5, 5, 5}, 20, changes);  // free: not listed
  // What the mapping stage's pass over the grid gives (GridSpec index order).
  std::vector<Eigen::Vector3d> expected;
  for (std::size_t i = 0; i < spec.numVoxels(); ++i) {
    if (grid.stateAtIndex(i) == mapping::VoxelState::Occupied)
      expected.push_back(spec.centre(spec.voxelOfIndex(i)));
  }
  ASSERT_EQ(expected.size(), occupied.size());

  const std::string path = (dir / "occupancy.bag").string();
  {
    RecorderConfig cfg = sample::sampleConfig();
    cfg.map_publish_period_s = 1.0;
    BagRecorder rec(path, cfg);
    auto copy = std::make_shared<const mapping::OccupancyGrid>(grid);
    EXPECT_TRUE(rec.wantsOccupancy(0.5));
    rec.onOccupancy(0.5, copy);
    EXPECT_FALSE(rec.wantsOccupancy(1.2));  // within the period: the caller makes no copy
    rec.onOccupancy(1.2, copy);             // and a call anyway is ignored
    EXPECT_TRUE(rec.wantsOccupancy(1.5));
    rec.onOccupancy(1.5, copy);
    rec.onOccupancy(2.7, nullptr);  // null: ignored
    rec.close();
    EXPECT_FALSE(rec.wantsOccupancy(10.0));  // closed
  }
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  std::vector<double> stamps;
  for (const rosbag::MessageInstance& m :
       rosbag::View(bag, rosbag::TopicQuery(topics::kMapOccupied))) {
    const auto cloud = m.instantiate<sensor_msgs::PointCloud2>();
    ASSERT_TRUE(cloud);
    const std::int64_t ns =
        static_cast<std::int64_t>(m.getTime().sec) * 1000000000LL + m.getTime().nsec;
    stamps.push_back(pipelineSeconds(ns, sample::sampleConfig().epoch_offset_ns));
    EXPECT_EQ(cloud->header.frame_id, "world");
    ASSERT_EQ(cloud->width, expected.size());
    ASSERT_EQ(cloud->point_step, 12u);
    for (std::size_t i = 0; i < expected.size(); ++i) {
      float xyz[3];
      std::memcpy(xyz, cloud->data.data() + 12 * i, 12);
      EXPECT_EQ(Eigen::Vector3f(xyz[0], xyz[1], xyz[2]), expected[i].cast<float>()) << i;
    }
  }
  ASSERT_EQ(stamps.size(), 2u);
  EXPECT_NEAR(stamps[0], 0.5, 1e-9);
  EXPECT_NEAR(stamps[1], 1.5, 1e-9);
}

TEST(BagRecorder, CameraInfoComesFromTheProviderOncePerFrameSize) {
  const fs::path dir = tempDir();
  const std::string path = (dir / "camera_info.bag").string();
  int calls = 0;
  {
    BagRecorder rec(path, sample::sampleConfig());
    // A real camera without calibration: the fallback pinhole at the stream's size.
    rec.setCameraModelProvider([&calls](int w, int h) -> std::optional<CameraModel> {
      ++calls;
      if (w == 64) return CameraModel::fromHorizontalFov(w, h, 80 * M_PI / 180);
      return std::nullopt;  // this size: no camera_info
    });
    auto frame = [](double t, int w, int h) {
      auto f = std::make_shared<CameraImage>();
      f->timestamp = t;
      f->bgr = cv::Mat(h, w, CV_8UC3, cv::Scalar(10, 20, 30));
      return f;
    };
    rec.onFrame(frame(0.1, 64, 48));
    rec.onFrame(frame(0.2, 64, 48));
    rec.onFrame(frame(0.3, 32, 24));
    rec.onFrame(frame(0.4, 64, 48));
    rec.close();
  }
  EXPECT_EQ(calls, 3);  // 64x48, 32x24, 64x48 again: asked when the size changes
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  std::vector<sensor_msgs::CameraInfo> infos;
  for (const rosbag::MessageInstance& m :
       rosbag::View(bag, rosbag::TopicQuery(topics::kCameraInfo)))
    infos.push_back(*m.instantiate<sensor_msgs::CameraInfo>());
  ASSERT_EQ(infos.size(), 3u);
  const CameraModel fallback = CameraModel::fromHorizontalFov(64, 48, 80 * M_PI / 180);
  for (const auto& info : infos) {
    EXPECT_EQ(info.width, 64u);
    EXPECT_EQ(info.height, 48u);
    EXPECT_EQ(info.header.frame_id, "camera");
    EXPECT_BITS(info.K[0], fallback.fx_px);
    EXPECT_BITS(info.K[2], fallback.cx_px);
    EXPECT_BITS(info.K[5], fallback.cy_px);
  }
}

TEST(BagRecorder, FullQueueDropsAndCounts) {
  const fs::path dir = tempDir();
  RecorderConfig cfg = sample::sampleConfig();
  cfg.queue_capacity = 4;
  BagRecorder rec((dir / "drop.bag").string(), cfg);
  LidarScan big;
  big.points_L.assign(200000, Eigen::Vector3f(1, 2, 3));
  big.is_hit.assign(200000, 1);
  for (int i = 0; i < 200; ++i) {
    big.timestamp = big.timestamp_sample = 0.1 * (i + 1);
    rec.onScan(big);
  }
  rec.close();
  const auto st = rec.stats();
  EXPECT_GT(st.dropped, 0u);
  EXPECT_EQ(st.queued + st.dropped, 200u);
  EXPECT_LE(st.queue_high_water, 4u);
  rec.onScan(big);  // after close: dropped, no crash
  EXPECT_EQ(rec.dropped(), st.dropped + 1);
  // block_when_full: nothing lost, the caller waited instead.
  cfg.block_when_full = true;
  {
    BagRecorder blocking((dir / "block.bag").string(), cfg);
    for (int i = 0; i < 50; ++i) {
      big.timestamp = big.timestamp_sample = 0.1 * (i + 1);
      blocking.onScan(big);
    }
    blocking.close();
    EXPECT_EQ(blocking.dropped(), 0u);
    EXPECT_EQ(blocking.stats().queued, 50u);
    EXPECT_LE(blocking.stats().queue_high_water, 4u);
    rosbag::Bag bag((dir / "block.bag").string(), rosbag::bagmode::Read);
    EXPECT_EQ(rosbag::View(bag, rosbag::TopicQuery(topics::kLidarPoints)).size(), 50u);
  }
  ReplayConfig rc;
  rc.require_camera = false;
  // No vehicle pose in this bag: the replay names the missing stream.
  std::string msg;
  EXPECT_EQ(errorKind((dir / "drop.bag").string(), rc, &msg), BagErrorKind::kMissingStream);
  EXPECT_NE(msg.find("vehicle pose"), std::string::npos) << msg;
}

TEST(BagRecorder, BadConfigIsRefused) {
  const fs::path dir = tempDir();
  RecorderConfig c;
  c.jpeg_quality = 101;
  EXPECT_THROW(BagRecorder((dir / "a.bag").string(), c), std::invalid_argument);
  c = {};
  c.queue_capacity = 0;
  EXPECT_THROW(BagRecorder((dir / "a.bag").string(), c), std::invalid_argument);
  c = {};
  c.run_info_json = "[1, 2]";
  EXPECT_THROW(BagRecorder((dir / "a.bag").string(), c), std::invalid_argument);
  EXPECT_THROW(BagRecorder((dir / "no/such/dir/a.bag").string(), RecorderConfig{}),
               std::runtime_error);
}

TEST(BagReplayErrors, MissingFileNotABagAndMissingStreamsAreNamed) {
  const fs::path dir = tempDir();
  std::string msg;
  EXPECT_EQ(errorKind((dir / "absent.bag").string(), {}, &msg), BagErrorKind::kOpenFailed);
  EXPECT_NE(msg.find("absent.bag"), std::string::npos);
  { std::ofstream((dir / "text.bag").string()) << "hello, not a bag\n"; }
  EXPECT_EQ(errorKind((dir / "text.bag").string(), {}, &msg), BagErrorKind::kNotABag);
  EXPECT_NE(msg.find("not a ROS bag"), std::string::npos) << msg;

  struct Case {
    const char* name;
    std::function<void(sample::Sample&)> strip;
    const char* stream;
  };
  const std::vector<Case> cases = {
      {"no_scans", [](sample::Sample& s) { s.scans.clear(); }, "LiDAR points"},
      {"no_frames",
       [](sample::Sample& s) {
         s.frames.clear();
         s.truth_boxes.clear();
       },
       "camera images"},
      {"no_states", [](sample::Sample& s) { s.states.clear(); }, "vehicle pose"},
  };
  for (const Case& c : cases) {
    sample::Sample s = sample::makeSample(30, 3, 3);
    c.strip(s);
    const fs::path sub = dir / c.name;
    fs::create_directories(sub);
    const std::string path = writeSample(sub, s);
    EXPECT_EQ(errorKind(path, {}, &msg), BagErrorKind::kMissingStream) << c.name;
    EXPECT_NE(msg.find(c.stream), std::string::npos) << msg;
    EXPECT_NE(msg.find("topics in the bag"), std::string::npos) << msg;
  }
  // A configured topic of the wrong type.
  sample::Sample s = sample::makeSample(30, 3, 3);
  const std::string path = writeSample(dir, s);
  ReplayConfig wrong;
  wrong.lidar_topic = topics::kCameraImageRaw;
  EXPECT_EQ(errorKind(path, wrong, &msg), BagErrorKind::kWrongType);
  EXPECT_NE(msg.find("sensor_msgs/Image"), std::string::npos) << msg;
  // Not required: the replay opens without that stream.
  ReplayConfig optional;
  optional.lidar_topic = "/nothing/here";
  optional.require_lidar = false;
  const BagReplay replay(path, optional);
  EXPECT_EQ(replay.scanSource(), nullptr);
  EXPECT_NE(replay.frameSource(), nullptr);
}

TEST(BagReplayErrors, TruncatedBagSaysReindexAndReindexRecoversCompleteChunks) {
  const fs::path dir = tempDir();
  sample::Sample s = sample::makeSample(400, 40, 20);
  RecorderConfig cfg = sample::sampleConfig();
  cfg.chunk_threshold_bytes = 32 * 1024;  // each sample scan is ~2-5 kB: many chunks
  const std::string path = writeSample(dir, s, cfg);
  const auto size = fs::file_size(path);
  const std::string cut = (dir / "cut.bag").string();
  fs::copy_file(path, cut);
  fs::resize_file(cut, size * 6 / 10);

  std::string msg;
  EXPECT_EQ(errorKind(cut, {}, &msg), BagErrorKind::kUnindexed);
  EXPECT_NE(msg.find("rosbag reindex"), std::string::npos) << msg;

  if (!haveRosbagCli()) GTEST_SKIP() << "python3-rosbag (/usr/bin/rosbag) not installed";
  ASSERT_EQ(run("/usr/bin/rosbag reindex -q '" + cut + "' > /dev/null 2>&1"), 0);
  ReplayConfig rc;
  rc.require_camera = false;  // whatever the cut kept
  const BagReplay replay(cut, rc);
  auto scans = replay.scanSource();
  ASSERT_TRUE(scans);
  std::size_t n = 0, exact = 0;
  while (auto scan = scans->next(0)) {
    // Recovered scans are the recorded ones, in order and intact.
    ASSERT_LT(n, s.scans.size());
    EXPECT_EQ(scan->points_L.size(), s.scans[n].points_L.size());
    // The exact stamp travels in its own message right after the scan; a cut between the
    // two leaves the nanosecond-rounded stamp.
    EXPECT_NEAR(scan->timestamp, s.scans[n].timestamp, 0.5e-9);
    exact += sameBits(scan->timestamp, s.scans[n].timestamp) ? 1 : 0;
    ++n;
  }
  EXPECT_GE(exact + 1, n);
  EXPECT_GT(n, 0u);
  EXPECT_LT(n, s.scans.size());
  EXPECT_EQ(scans->counters().bad_packets, 0u);
}

// Damaged bags whose record lengths still tile the file (so the top-level walk alone does not
// see it): before, rosbag's BagFormatException ("Error parsing header"), roscpp's
// StreamOverrunException or a multi-GB allocation for a damaged array length escaped the
// constructor (fuzz_bag_replay found the first one). Each is now a BagError(kDamaged) that
// names the file and what is wrong.
TEST(BagReplayErrors, DamagedRecordsAndMessagesAreBagErrors) {
  const fs::path dir = tempDir();
  const std::string good = (dir / "good.bag").string();
  constexpr double kFirstStamp = 1234.5;  // state 0's first value: findable in the file
  const std::string meta_json =
      R"({"format": "cinepilot-bag", "epoch_offset_ns": 1700000000000000000})";
  {
    rosbag::Bag bag(good, rosbag::bagmode::Write);
    std_msgs::String meta;
    meta.data = meta_json;
    bag.write(topics::kMeta, ros::Time(1700000000, 0), meta);
    for (int i = 0; i < 6; ++i) {
      std_msgs::Float64MultiArray a;
      a.data.assign(topics::kVehicleStateSize, 0.0);
      a.data[0] = a.data[1] = kFirstStamp + 0.01 * i;
      a.data[2] = i;
      bag.write(topics::kVehicleState, ros::Time(1700001234, 500000000 + 10000000 * i), a);
    }
  }
  ReplayConfig rc;  // states only
  rc.require_lidar = false;
  rc.require_camera = false;
  {
    const BagReplay replay(good, rc);  // the undamaged bag opens
    ASSERT_EQ(replay.states().size(), 6u);
    EXPECT_TRUE(replay.hasMeta());
  }
  std::string bytes;
  {
    std::ifstream f(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  auto at = [&](const std::string& needle) {
    const std::size_t pos = bytes.find(needle);
    EXPECT_NE(pos, std::string::npos) << "not in the bag: " << needle;
    return pos;
  };
  auto u32 = [](std::uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
  std::string first_stamp(8, '\0');
  std::memcpy(first_stamp.data(), &kFirstStamp, 8);

  struct Case {
    const char* name;
    std::size_t pos;                  // where the patch goes
    std::string patch;                // bytes written there
    std::vector<std::string> expect;  // in the message besides the path
  };
  std::vector<Case> cases = {
      // The meta string's length past the end of the message: StreamOverrunException.
      {"string_overrun",
       at(meta_json) - 4,
       u32(0x7ffffff0u),
       {topics::kMeta, "std_msgs/String", "cannot be read"}},
      // The state array's length 2^32 - 16 doubles (32 GiB): refused before it is allocated.
      {"array_length",
       at(first_stamp) - 4,
       u32(0xfffffff0u),
       {topics::kVehicleState, "at bag time 1700001234.500000000 s", "claims 4294967280 elements"}},
      // A message record's op field length: its header no longer parses (rosbag: "Error
      // parsing header").
      {"record_header",
       at(std::string("op=\x02", 4)) - 4,
       u32(0x00ffffffu),
       {"neither a message nor a connection"}},
      // The file header's index_pos and a chunk info's chunk_pos one byte off: rosbag would
      // parse a record header out of the middle of a record.
      {"index_pos", at("index_pos=") + 10, "", {"index position", "not a record start"}},
      {"chunk_pos", at("chunk_pos=") + 10, "", {"not a chunk record"}},
  };
  for (Case& c : cases) {
    if (c.patch.empty()) {  // the 8-byte position + 1
      std::uint64_t v = 0;
      std::memcpy(&v, bytes.data() + c.pos, 8);
      ++v;
      c.patch.assign(reinterpret_cast<const char*>(&v), 8);
    }
    std::string damaged = bytes;
    damaged.replace(c.pos, c.patch.size(), c.patch);
    const std::string path = (dir / (std::string(c.name) + ".bag")).string();
    {
      std::ofstream f(path, std::ios::binary);
      f.write(damaged.data(), static_cast<std::streamsize>(damaged.size()));
    }
    std::string msg;
    try {
      BagReplay replay(path, rc);
      ADD_FAILURE() << c.name << ": no BagError";
      continue;
    } catch (const BagError& e) {
      msg = e.what();
      EXPECT_EQ(e.kind(), BagErrorKind::kDamaged) << c.name << ": " << msg;
    } catch (const std::exception& e) {
      ADD_FAILURE() << c.name << ": " << typeid(e).name() << " escaped: " << e.what();
      continue;
    }
    EXPECT_NE(msg.find(path), std::string::npos) << c.name << ": " << msg;
    for (const std::string& e : c.expect) {
      EXPECT_NE(msg.find(e), std::string::npos) << c.name << ": '" << e << "' not in: " << msg;
    }
  }
}

TEST(BagReplayErrors, RecordingKilledWithSigkillIsRecoverable) {
  if (!haveRosbagCli()) GTEST_SKIP() << "python3-rosbag (/usr/bin/rosbag) not installed";
  const fs::path dir = tempDir();
  const std::string path = (dir / "killed.bag").string();
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    // Child: record "forever" (states, scans and frames at their rates, sped up).
    RecorderConfig cfg = sample::sampleConfig();
    cfg.chunk_threshold_bytes = 64 * 1024;
    BagRecorder rec(path, cfg);
    sample::Sample s = sample::makeSample(10, 1, 1);
    LidarScan scan = s.scans[0];
    for (int i = 0; i < 1000000; ++i) {
      VehicleState v = s.states[0];
      v.timestamp = v.timestamp_sample = 0.01 * i;
      rec.onVehicleState(v);
      if (i % 10 == 0) {
        scan.timestamp = scan.timestamp_sample = 0.01 * i;
        scan.sequence = static_cast<std::uint64_t>(i / 10);
        rec.onScan(scan);
      }
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    ::_exit(0);
  }
  // Parent: wait until a few chunks are on disk, then kill -9.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline &&
         (!fs::exists(path) || fs::file_size(path) < 400 * 1024)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  ASSERT_GE(fs::file_size(path), 400u * 1024) << "the child did not write in 60 s";

  std::string msg;
  EXPECT_EQ(errorKind(path, {}, &msg), BagErrorKind::kUnindexed);
  ASSERT_EQ(run("/usr/bin/rosbag reindex -q '" + path + "' > /dev/null 2>&1"), 0);
  ReplayConfig rc;
  rc.require_camera = false;
  const BagReplay replay(path, rc);
  EXPECT_GT(replay.states().size(), 100u);
  auto scans = replay.scanSource();
  std::uint64_t expect_seq = 0;
  while (auto scan = scans->next(0)) {
    EXPECT_EQ(scan->sequence, expect_seq++);  // a gap-free prefix
    EXPECT_EQ(scan->points_L.size(), 200u);
  }
  EXPECT_GT(expect_seq, 5u);
}

namespace {

// A bag as another system writes it: no meta, own topic names, poses as the given kind.
std::string writeForeignBag(const fs::path& dir, const std::string& pose_kind, bool raw_images,
                            bool with_gimbal) {
  const std::string path = (dir / ("foreign_" + pose_kind + ".bag")).string();
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  // Stamps from integer nanoseconds: a double near 1.6e9 s resolves only ~0.2 us.
  const std::uint64_t t0_ns = 1600000000ULL * 1000000000ULL;
  auto at = [&](std::uint64_t offset_ns) {
    ros::Time t;
    t.fromNSec(t0_ns + offset_ns);
    return t;
  };
  for (int i = 0; i < 50; ++i) {
    const ros::Time t = at(20000000ULL * i);
    const Eigen::Vector3d p(0.1 * i, 2.0, 5.0);
    geometry_msgs::Pose pose;
    pose.position.x = p.x();
    pose.position.y = p.y();
    pose.position.z = p.z();
    pose.orientation.z = std::sin(0.25);
    pose.orientation.w = std::cos(0.25);  // yaw 0.5 rad
    if (pose_kind == "odometry") {
      nav_msgs::Odometry o;
      o.header.stamp = t;
      o.header.frame_id = "odom";
      o.child_frame_id = "base_link";
      o.pose.pose = pose;
      o.twist.twist.linear.x = 5.0;  // body frame (REP 105)
      bag.write("/odom", t, o);
    } else if (pose_kind == "pose") {
      geometry_msgs::PoseStamped ps;
      ps.header.stamp = t;
      ps.pose = pose;
      bag.write("/pose", t, ps);
    } else {
      tf2_msgs::TFMessage tf;
      geometry_msgs::TransformStamped a;
      a.header.stamp = t;
      a.header.frame_id = "/map";
      a.child_frame_id = "body";
      a.transform.translation.x = p.x();
      a.transform.translation.y = p.y();
      a.transform.translation.z = p.z();
      a.transform.rotation = pose.orientation;
      geometry_msgs::TransformStamped other = a;
      other.child_frame_id = "wheel";
      tf.transforms = {other, a};
      bag.write("/tf", t, tf);
    }
    if (with_gimbal) {
      geometry_msgs::Vector3Stamped g;
      g.header.stamp = t;
      g.vector.y = 0.25;
      bag.write("/gimbal_angles", t, g);
    }
  }
  for (int k = 0; k < 3; ++k) {
    const ros::Time t = at(100000000ULL * (k + 1));
    sensor_msgs::PointCloud2 c;
    c.header.stamp = t;
    c.height = 2;  // organised: 2 x 3, one NaN
    c.width = 3;
    c.point_step = 16;
    c.row_step = 48;
    sensor_msgs::PointField f;
    f.count = 1;
    f.datatype = sensor_msgs::PointField::FLOAT32;
    for (auto [name, off] : {std::pair<const char*, int>{"x", 0}, {"y", 4}, {"z", 8}}) {
      f.name = name;
      f.offset = off;
      c.fields.push_back(f);
    }
    f.name = "intensity";
    f.offset = 12;
    f.datatype = sensor_msgs::PointField::UINT16;
    c.fields.push_back(f);
    c.data.resize(96);
    for (int i = 0; i < 6; ++i) {
      const float xyz[3] = {i == 4 ? NAN : 1.0f + i, 2.0f, 3.0f};
      std::memcpy(c.data.data() + 16 * i, xyz, 12);
      const std::uint16_t inten = static_cast<std::uint16_t>(100 * i);
      std::memcpy(c.data.data() + 16 * i + 12, &inten, 2);
    }
    bag.write("/points", t, c);
  }
  for (int k = 0; k < 4; ++k) {
    const ros::Time t = at(50000000ULL + 100000000ULL * k);
    cv::Mat rgb(8, 10, CV_8UC3, cv::Scalar(10, 20, 30 + k));
    if (raw_images) {
      sensor_msgs::Image im;
      im.header.stamp = t;
      im.encoding = k == 3 ? "mono8" : "rgb8";
      im.width = 10;
      im.height = 8;
      im.step = k == 3 ? 10 : 30;
      if (k == 3) {
        im.data.assign(80, 77);
      } else {
        im.data.assign(rgb.data, rgb.data + 240);
      }
      bag.write("/cam/image", t, im);
    } else {
      sensor_msgs::CompressedImage ci;
      ci.header.stamp = t;
      ci.format = "rgb8; jpeg compressed bgr8";
      cv::imencode(".png", rgb, ci.data);
      bag.write("/cam/image", t, ci);
    }
  }
  bag.close();
  return path;
}

}  // namespace

TEST(BagReplayForeign, OdometryPoseStampedAndTfPosesWithoutGimbalWarn) {
  const fs::path dir = tempDir();
  for (const std::string kind : {"odometry", "pose", "tf"}) {
    SCOPED_TRACE(kind);
    const std::string path = writeForeignBag(dir, kind, kind == "pose", false);
    ReplayConfig rc;
    rc.lidar_topic = "/points";
    rc.camera_topic = "/cam/image";
    rc.pose_topic = kind == "odometry" ? "/odom" : kind == "pose" ? "/pose" : "/not/there";
    rc.tf_world_frame = "map";
    rc.tf_body_frame = "body";
    const BagReplay replay(path, rc);
    EXPECT_FALSE(replay.hasMeta());
    // Rebased: the earliest stamp (the first pose) is pipeline time 0.
    EXPECT_EQ(replay.offsetNanoseconds(), 1600000000LL * 1000000000LL);
    bool gimbal_warning = false;
    for (const auto& w : replay.warnings()) gimbal_warning |= w.find("gimbal") != std::string::npos;
    EXPECT_TRUE(gimbal_warning);
    ASSERT_EQ(replay.states().size(), 50u);
    const VehicleState& st = replay.states()[10];
    EXPECT_NEAR(st.timestamp, 0.2, 1e-9);
    EXPECT_NEAR(st.position_W.x(), 1.0, 1e-12);
    EXPECT_NEAR(st.yaw_rad, 0.5, 1e-12);
    ASSERT_TRUE(st.attitude_W_B.has_value());
    EXPECT_EQ(st.gimbal.pitch_rad, 0.0);
    if (kind == "odometry") {
      // Body-frame twist 5 m/s forward, rotated by the 0.5 rad yaw.
      EXPECT_NEAR(st.velocity_W.x(), 5 * std::cos(0.5), 1e-9);
      EXPECT_NEAR(st.velocity_W.y(), 5 * std::sin(0.5), 1e-9);
    } else {
      EXPECT_NEAR(st.velocity_W.x(), 5.0, 1e-6);  // central difference of 0.1 m / 0.02 s
      EXPECT_NEAR(st.velocity_W.y(), 0.0, 1e-9);
    }
    auto scans = replay.scanSource();
    const auto scan = scans->next(0);
    ASSERT_TRUE(scan.has_value());
    EXPECT_EQ(scan->size(), 5u);  // the NaN point dropped
    EXPECT_TRUE(scan->time_offset_s.empty());
    EXPECT_TRUE(scan->ring.empty());
    ASSERT_EQ(scan->intensity.size(), 5u);
    EXPECT_EQ(scan->intensity[1], 100);
    EXPECT_EQ(scan->intensity[4], 255);  // 500 clamped
    EXPECT_EQ(scan->is_hit, std::vector<std::uint8_t>(5, 1));
    EXPECT_NEAR(scan->timestamp, 0.1, 1e-9);
    auto frames = replay.frameSource();
    int n = 0;
    while (auto f = frames->next(0)) {
      ASSERT_EQ(f->bgr.type(), CV_8UC3);
      const cv::Vec3b px = f->bgr.at<cv::Vec3b>(3, 3);
      if (kind == "pose" && n == 3) {
        EXPECT_EQ(px, cv::Vec3b(77, 77, 77));  // mono8
      } else if (kind == "pose") {
        EXPECT_EQ(px, cv::Vec3b(30 + n, 20, 10));  // rgb8 -> BGR
      } else {
        EXPECT_EQ(px, cv::Vec3b(10, 20, 30 + n));  // PNG decoded as BGR
      }
      ++n;
    }
    EXPECT_EQ(n, 4);
  }
  // With gimbal angles: no warning, the angles are used.
  const std::string path = writeForeignBag(dir, "odometry", false, true);
  ReplayConfig rc;
  rc.lidar_topic = "/points";
  rc.camera_topic = "/cam/image";
  rc.pose_topic = "/odom";
  rc.gimbal_topic = "/gimbal_angles";
  rc.odometry_twist_frame = "world";
  const BagReplay replay(path, rc);
  for (const auto& w : replay.warnings()) EXPECT_EQ(w.find("gimbal"), std::string::npos) << w;
  EXPECT_DOUBLE_EQ(replay.states()[20].gimbal.pitch_rad, 0.25);
  EXPECT_DOUBLE_EQ(replay.states()[20].velocity_W.x(), 5.0);
  // A pose_type that does not match the topic's type.
  rc.pose_type = "pose";
  std::string msg;
  EXPECT_EQ(errorKind(path, rc, &msg), BagErrorKind::kWrongType);
  EXPECT_NE(msg.find("/odom"), std::string::npos) << msg;
}

TEST(ReplayConfigYaml, ReadsTheSectionAndRejectsUnknownKeys) {
  const ReplayConfig c = replayConfigFromYaml(R"(
mapping: {resolution_m: 1}
replay:
  lidar_topic: /velodyne_points
  camera_topic: /camera/image_raw
  camera_type: raw
  pose_topic: /mavros/local_position/pose
  pose_type: pose
  point_time_field: t
  point_time_scale: 1.0e-9
  fixed_gimbal_deg: [0, 30, 0]
  require_camera: false
)");
  EXPECT_EQ(c.lidar_topic, "/velodyne_points");
  EXPECT_EQ(c.camera_type, "raw");
  EXPECT_EQ(c.pose_type, "pose");
  EXPECT_EQ(c.point_time_field, "t");
  EXPECT_DOUBLE_EQ(c.point_time_scale, 1e-9);
  EXPECT_NEAR(c.fixed_gimbal.pitch_rad, M_PI / 6, 1e-15);
  EXPECT_FALSE(c.require_camera);
  EXPECT_EQ(c.gimbal_topic, ReplayConfig{}.gimbal_topic);  // untouched keys keep the base

  ReplayConfig base;
  base.tf_topic = "/tf_custom";
  EXPECT_EQ(replayConfigFromYaml("pose_type: tf\n", base).tf_topic, "/tf_custom");

  auto message = [](const std::string& yaml) {
    try {
      replayConfigFromYaml(yaml);
    } catch (const BagError& e) {
      EXPECT_EQ(e.kind(), BagErrorKind::kBadConfig);
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("replay: {lidar_topik: /x}").find("replay.lidar_topik: unknown key"),
            std::string::npos);
  EXPECT_NE(message("pose_type: gps").find("pose_type"), std::string::npos);
  EXPECT_NE(message("require_lidar: maybe").find("require_lidar"), std::string::npos);
  EXPECT_NE(message("fixed_gimbal_deg: 3").find("fixed_gimbal_deg"), std::string::npos);
  EXPECT_NE(message("point_time_scale: -1").find("point_time_scale"), std::string::npos);
  EXPECT_NE(message("[1, 2").find("not YAML"), std::string::npos);
}

#ifdef CINEPILOT_SHARED_DATA_DIR
TEST(BagReplayForeign, BagWrittenByPythonRosbagFromRealData) {
  const std::string data = CINEPILOT_SHARED_DATA_DIR;
  const std::string pcap = data + "/lidar/vlp16-lidar-utils-velodyne_vlp16.pcap";
  const std::string images = data + "/video/uav123/person12_1/img";
  if (!fs::exists("/usr/bin/python3") ||
      run("/usr/bin/python3 -c 'import rosbag, sensor_msgs.msg, geometry_msgs.msg' 2>/dev/null") !=
          0) {
    GTEST_SKIP()
        << "needs /usr/bin/python3 with python3-rosbag, python3-sensor-msgs, python3-geometry-msgs";
  }
  if (!fs::exists(images)) GTEST_SKIP() << "UAV123 person12_1 not found at " << images;
  const fs::path dir = tempDir();
  const std::string bag = (dir / "external.bag").string();
  std::string cmd = "/usr/bin/python3 tools/bag/make_external_bag.py --out '" + bag +
                    "' --images '" + images + "' --scans 4 --frames 12";
#ifdef CINEPILOT_VLP16_DUMP
  if (fs::exists(pcap) && fs::exists(CINEPILOT_VLP16_DUMP))
    cmd += std::string(" --vlp16-dump '") + CINEPILOT_VLP16_DUMP + "' --pcap '" + pcap + "'";
#endif
  cmd += " > '" + (dir / "summary.json").string() + "'";
  ASSERT_EQ(run(cmd), 0) << cmd;
  nlohmann::json summary;
  std::ifstream((dir / "summary.json").string()) >> summary;

  const ReplayConfig rc = replayConfigFromYaml(R"(
replay:
  lidar_topic: /velodyne_points
  camera_topic: /camera/image_raw/compressed
  pose_topic: /mavros/local_position/pose
  fixed_gimbal_deg: [0, 20, 0]
)");
  const BagReplay replay(bag, rc);
  EXPECT_FALSE(replay.hasMeta());
  EXPECT_EQ(replay.offsetNanoseconds(), summary.at("first_stamp_ns").get<std::int64_t>());
  bool gimbal_warning = false;
  for (const auto& w : replay.warnings()) gimbal_warning |= w.find("gimbal") != std::string::npos;
  EXPECT_TRUE(gimbal_warning);
  // The fixed pose, at 50 Hz.
  ASSERT_EQ(replay.states().size(), summary.at("poses").get<std::size_t>());
  for (const auto& st : replay.states()) {
    EXPECT_DOUBLE_EQ(st.position_W.z(), 3.0);
    EXPECT_NEAR(st.yaw_rad, M_PI / 2, 1e-12);
    EXPECT_NEAR(st.gimbal.pitch_rad, 20 * M_PI / 180, 1e-15);
    EXPECT_NEAR(st.velocity_W.norm(), 0.0, 1e-9);
  }
  // Scans: all points, per-point times rebased to start at 0 and spanning one revolution.
  auto scans = replay.scanSource();
  std::size_t k = 0;
  while (auto scan = scans->next(0)) {
    ASSERT_LT(k, summary.at("points_per_scan").size());
    EXPECT_EQ(scan->size(), summary["points_per_scan"][k].get<std::size_t>());
    ASSERT_EQ(scan->time_offset_s.size(), scan->size());
    const auto [lo, hi] =
        std::minmax_element(scan->time_offset_s.begin(), scan->time_offset_s.end());
    EXPECT_EQ(*lo, 0.0f);
    EXPECT_GT(*hi, 0.05f);
    EXPECT_LT(*hi, 0.15f);
    const double header_s = pipelineSeconds(summary["scan_header_stamps"][k].get<std::int64_t>(),
                                            replay.offsetNanoseconds());
    EXPECT_NEAR(scan->timestamp, header_s, 1e-6);  // the last point = the header stamp
    EXPECT_NEAR(scan->timestamp_sample, header_s - *hi, 1e-6);
    EXPECT_EQ(scan->ring.size(), scan->size());
    EXPECT_LE(*std::max_element(scan->ring.begin(), scan->ring.end()), 15);
    ++k;
  }
  EXPECT_EQ(k, summary["points_per_scan"].size());
  EXPECT_EQ(scans->counters().bad_packets, 0u);
  std::cout << "[ external bag ] LiDAR from " << summary["lidar_source"] << ", " << k << " scans\n";
  // Frames: the JPEG bytes unchanged, so each decodes to exactly cv::imread of its file.
  auto frames = replay.frameSource();
  std::size_t n = 0;
  while (auto f = frames->next(0)) {
    const cv::Mat ref = cv::imread(summary["images"][n].get<std::string>(), cv::IMREAD_COLOR);
    ASSERT_FALSE(ref.empty());
    EXPECT_EQ(cv::norm(f->bgr, ref, cv::NORM_INF), 0.0) << n;
    EXPECT_NEAR(f->timestamp, 0.05 + n / 30.0, 1e-6);
    ++n;
  }
  EXPECT_EQ(n, 12u);
}
#endif
