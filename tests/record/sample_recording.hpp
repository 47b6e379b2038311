#pragma once
// A deterministic synthetic flight (states, scans, frames, plans, vision, setpoints, map,
// packets, truth) and a function that records it through BagRecorder. Shared by the
// round-trip tests and the sample writer the Python check runs.

#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "cinepilot/record/bag_recorder.hpp"

namespace cinepilot::record::sample {

struct SampleTruthBox {
  double timestamp = 0;
  std::optional<cv::Rect2d> box;
  bool detectable = false;
};

struct Sample {
  std::vector<VehicleState> states;
  std::vector<LidarScan> scans;
  std::vector<std::shared_ptr<const CameraImage>> frames;
  std::vector<std::shared_ptr<const PlannedTrajectory>> plans;
  std::vector<std::pair<double, control::Setpoint>> setpoints;
  std::vector<SampleTruthBox> truth_boxes;
  std::vector<double> occupied_calls;  ///< stamps onOccupied is called at (every 0.25 s)
  int packets = 5;
  CameraModel camera;
  // Expected message counts of derived topics.
  int occupied_written = 0;
  int truth_actor = 0;
};

/// Times are accumulated (t += dt), so most are not k * 1e-9: they exercise the exact-stamp
/// side channel rather than the nanosecond mapping.
inline Sample makeSample(int n_states = 120, int n_scans = 6, int n_frames = 9) {
  Sample s;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> uf(-30.f, 30.f);
  std::uniform_real_distribution<double> ud(-1.0, 1.0);
  double t = 0;
  for (int i = 0; i < n_states; ++i) {
    t += 0.01;
    VehicleState v;
    v.timestamp = t;
    v.timestamp_sample = t - 0.0037;
    v.position_W = {ud(rng) * 50, ud(rng) * 50, 10 + ud(rng)};
    v.velocity_W = {ud(rng), ud(rng), ud(rng) * 0.1};
    v.yaw_rad = ud(rng) * 3;
    v.gimbal = {ud(rng), 0.3 + 0.1 * ud(rng), 0.01 * ud(rng)};
    if (i % 3 == 0) {
      v.attitude_W_B = Eigen::Quaterniond(Eigen::AngleAxisd(v.yaw_rad, Eigen::Vector3d::UnitZ()) *
                                          Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()));
    }
    s.states.push_back(v);
  }
  t = 0.0;
  for (int k = 0; k < n_scans; ++k) {
    t += 0.1;
    LidarScan scan;
    scan.timestamp = t + 1e-7 / 3;
    scan.timestamp_sample = t - 0.1 + 1.0 / 3e4;
    scan.sequence = 1000000000000ULL + k;  // > 2^32: the header's seq cannot hold it
    scan.source_packets = 75 + k;
    const int n = 200 + 13 * k;
    const bool full = k != 2;  // scan 2 has no optional fields (the simulator's form)
    for (int i = 0; i < n; ++i) {
      scan.points_L.emplace_back(uf(rng), uf(rng), uf(rng) / 10);
      scan.is_hit.push_back(static_cast<std::uint8_t>(i % 5 != 0));
      if (full) {
        scan.time_offset_s.push_back(static_cast<float>(i) * 0.1f / static_cast<float>(n) + 1e-7f);
        scan.ring.push_back(static_cast<std::uint8_t>(i % 16));
        scan.intensity.push_back(static_cast<std::uint8_t>((i * 37) % 256));
      }
    }
    s.scans.push_back(std::move(scan));
  }
  t = 0.0;
  for (int k = 0; k < n_frames; ++k) {
    t += 1.0 / 15;
    auto img = std::make_shared<CameraImage>();
    img->timestamp = t;
    img->sequence = static_cast<std::uint64_t>(k);
    img->bgr.create(48, 64, CV_8UC3);
    cv::randu(img->bgr, 0, 256);
    s.frames.push_back(img);
    SampleTruthBox b;
    b.timestamp = t;
    if (k % 3 != 1) b.box = cv::Rect2d(10.25 + k, 5.5, 20.125, 30.0625 + k / 7.0);
    b.detectable = k % 3 == 0;
    s.truth_boxes.push_back(b);
  }
  for (int p = 0; p < 2; ++p) {
    auto plan = std::make_shared<PlannedTrajectory>();
    plan->timestamp = 0.2 + 0.35 * p;
    plan->q0_W = {1.0 / 3, 2.0 / 7, 10.0 + p};
    plan->trajectory.t0 = plan->timestamp;
    plan->trajectory.dt = 0.1;
    plan->trajectory.waypoints.resize(5, 3);
    for (int i = 0; i < 5; ++i) {
      plan->trajectory.waypoints.row(i) << i / 3.0, -i / 7.0, 10 + p + i * 0.01;
      plan->trajectory.yaw.push_back(0.1 * i - 0.3);
    }
    s.plans.push_back(plan);
  }
  for (int i = 0; i < 20; ++i) {
    control::Setpoint sp;
    sp.timestamp = 0.05 * (i + 1);
    sp.position_W = {i * 0.5, 1, 10};
    sp.velocity_W = {0.5, 0, 0};
    sp.yaw_rad = 0.01 * i;
    sp.hold = i % 7 == 3;
    sp.yaw_rate_radps = 0.02;
    s.setpoints.emplace_back(sp.timestamp, sp);
  }
  for (double tm = 0.0; tm < 2.3; tm += 0.25) s.occupied_calls.push_back(tm);
  {
    double last = -1e9;
    for (double tm : s.occupied_calls) {
      if (tm >= last + 1.0 - 1e-9) {
        ++s.occupied_written;
        last = tm;
      }
    }
  }
  s.truth_actor = 10;
  s.camera = CameraModel::fromHorizontalFov(64, 48, 1.2);
  s.camera.distortion << 0.1, -0.01, 0.001, 0.002, 0.0001;
  return s;
}

inline void recordSample(const Sample& s, BagRecorder& rec) {
  rec.setCameraModel(s.camera);
  for (const auto& v : s.states) {
    rec.onVehicleState(v);
    rec.onTruthVehicle(v);
  }
  for (const auto& scan : s.scans) rec.onScan(scan);
  for (std::size_t k = 0; k < s.frames.size(); ++k) {
    const auto& f = s.frames[k];
    rec.onFrame(f);
    runtime::FrameRecord r;
    r.timestamp = f->timestamp;
    r.sequence = f->sequence;
    if (k % 2 == 0) r.box_px = cv::Rect2d(3, 4, 10, 12);
    auto est = std::make_shared<ActorEstimate>();
    est->timestamp = f->timestamp;
    est->forecast.t0 = f->timestamp;
    est->forecast.dt = 0.1;
    for (int i = 0; i < 4; ++i) est->forecast.poses.emplace_back(i * 0.5, 1.0, 0.9, 0.2);
    rec.onVision(r, est, GimbalAngles{0.1, 0.2, 0.0});
    rec.onTruthCameraBox(s.truth_boxes[k].timestamp, s.truth_boxes[k].box,
                         s.truth_boxes[k].detectable);
  }
  for (const auto& p : s.plans) rec.onPlan(p);
  for (const auto& [t, sp] : s.setpoints) rec.onSetpoint(t, sp);
  const std::vector<Eigen::Vector3d> occ = {{1, 2, 0.5}, {1, 3, 0.5}, {4, 5, 6}};
  for (double tm : s.occupied_calls) rec.onOccupied(tm, occ);
  std::vector<std::uint8_t> packet(1206);
  for (int i = 0; i < s.packets; ++i) {
    for (std::size_t b = 0; b < packet.size(); ++b)
      packet[b] = static_cast<std::uint8_t>(b * 7 + i);
    rec.onRawPacket(0.001 * (i + 1), packet.data(), packet.size());
  }
  for (int i = 0; i < s.truth_actor; ++i) {
    rec.onTruthActorPose(0.1 * (i + 1), Eigen::Vector3d(i, 2, 0.9), 0.5);
  }
}

/// Recorder config of the sample: the default lossless (raw) images, a fixed epoch, a queue
/// that never drops.
inline RecorderConfig sampleConfig() {
  RecorderConfig c;
  c.epoch_offset_ns = 1700000000LL * 1000000000LL;
  c.queue_capacity = 100000;
  c.T_B_L.translation() = Eigen::Vector3d(0.1, 0, -0.05);
  c.t_B_G_m = Eigen::Vector3d(0.15, 0, -0.1);
  c.run_info_json = R"({"scenario":"synthetic"})";
  return c;
}

}  // namespace cinepilot::record::sample
