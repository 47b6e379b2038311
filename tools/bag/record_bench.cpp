// record_bench: what recording costs on this machine (a measurement, not a test).
//
//   record_bench [--out DIR] [--image PATH] [--frames N] [--states N] [--scans N]
//
// Prints one JSON object:
//   jpeg_ms / png_ms        cv::imencode per 960x540 frame (quality 90 / PNG level 1), the
//                           writer thread's main cost per camera frame
//   states_per_s            vehicle states the writer sustains (each = 4 bag messages:
//                           odometry, exact state, gimbal, tf), pushed as fast as possible
//   state_call_us           calling-thread cost of one onVehicleState (copy + enqueue)
//   scan_mb_per_s, scans_per_s   VLP-16-sized scans (28800 points, all fields) written
//   scan_call_us            calling-thread cost of one onScan (the shared scan queued)
//   frames_per_s_jpeg       960x540 frames through onFrame (JPEG) to disk
//   frames_per_s_raw        the same, raw sensor_msgs/Image (the lock-step default)
// The image is a real UAV123 frame resized to 960x540 when --image is given (else a
// synthetic gradient with noise). Bags go to --out (default /tmp) and are deleted.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/record/bag_recorder.hpp"

using namespace cinepilot;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

}  // namespace

int main(int argc, char** argv) {
  std::string out = "/tmp", image_path;
  int frames = 60, states = 20000, scans = 50;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--out")
      out = v;
    else if (k == "--image")
      image_path = v;
    else if (k == "--frames")
      frames = std::stoi(v);
    else if (k == "--states")
      states = std::stoi(v);
    else if (k == "--scans")
      scans = std::stoi(v);
    else {
      std::cerr << "unknown option " << k << "\n";
      return 2;
    }
  }
  cv::Mat img;
  if (!image_path.empty()) img = cv::imread(image_path, cv::IMREAD_COLOR);
  if (img.empty()) {
    img.create(540, 960, CV_8UC3);
    for (int y = 0; y < 540; ++y)
      for (int x = 0; x < 960; ++x) img.at<cv::Vec3b>(y, x) = cv::Vec3b(x / 4, y / 3, (x + y) / 6);
    cv::Mat noise(540, 960, CV_8UC3);
    cv::randn(noise, 0, 8);
    img += noise;
  } else {
    cv::resize(img, img, cv::Size(960, 540));
  }

  // 1. Encoding.
  std::vector<std::uint8_t> buf;
  auto t0 = Clock::now();
  for (int i = 0; i < frames; ++i) cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, 90});
  const double jpeg_ms = seconds(t0, Clock::now()) * 1e3 / frames;
  const std::size_t jpeg_bytes = buf.size();
  t0 = Clock::now();
  for (int i = 0; i < frames; ++i) cv::imencode(".png", img, buf, {cv::IMWRITE_PNG_COMPRESSION, 1});
  const double png_ms = seconds(t0, Clock::now()) * 1e3 / frames;
  const std::size_t png_bytes = buf.size();

  record::RecorderConfig cfg;
  cfg.epoch_offset_ns = 1700000000LL * 1000000000LL;

  // 2. States.
  const std::string bag1 = out + "/record_bench_states.bag";
  double states_per_s = 0, state_call_us = 0;
  std::uint64_t dropped_states = 0;
  {
    cfg.queue_capacity = static_cast<std::size_t>(states) + 16;
    record::BagRecorder rec(bag1, cfg);
    VehicleState v;
    t0 = Clock::now();
    for (int i = 0; i < states; ++i) {
      v.timestamp = v.timestamp_sample = 0.01 * i;
      v.position_W.x() = i;
      rec.onVehicleState(v);
    }
    const auto t1 = Clock::now();
    rec.close();
    const auto t2 = Clock::now();
    state_call_us = seconds(t0, t1) * 1e6 / states;
    states_per_s = states / seconds(t0, t2);
    dropped_states = rec.dropped();
  }
  // 3. VLP-16-sized scans.
  const std::string bag2 = out + "/record_bench_scans.bag";
  double scan_mb_per_s = 0, scans_per_s = 0, scan_call_us = 0;
  {
    cfg.queue_capacity = static_cast<std::size_t>(scans) + 16;
    record::BagRecorder rec(bag2, cfg);
    LidarScan s;
    const int n = 28800;  // 16 rings x 1800 azimuths (10 Hz)
    for (int i = 0; i < n; ++i) {
      s.points_L.emplace_back(i * 1e-3f, 1.f, 0.5f);
      s.is_hit.push_back(1);
      s.time_offset_s.push_back(i * 0.1f / n);
      s.ring.push_back(static_cast<std::uint8_t>(i % 16));
      s.intensity.push_back(static_cast<std::uint8_t>(i % 256));
    }
    // The executor hands the recorder the scan the mapping stage reads (shared_ptr): the
    // call only queues the pointer.
    std::vector<std::shared_ptr<const LidarScan>> shared;
    for (int k = 0; k < scans; ++k) {
      s.timestamp = s.timestamp_sample = 0.1 * k;
      shared.push_back(std::make_shared<const LidarScan>(s));
    }
    t0 = Clock::now();
    for (int k = 0; k < scans; ++k) rec.onScan(shared[static_cast<std::size_t>(k)]);
    const auto t1 = Clock::now();
    rec.close();
    const auto t2 = Clock::now();
    scan_call_us = seconds(t0, t1) * 1e6 / scans;
    scans_per_s = scans / seconds(t0, t2);
    scan_mb_per_s = static_cast<double>(std::filesystem::file_size(bag2)) / 1e6 / seconds(t0, t2);
  }
  // 4. Frames to disk, JPEG and raw (the lock-step default).
  const std::string bag3 = out + "/record_bench_frames.bag";
  auto framesPerSecond = [&](record::ImageFormat format) {
    cfg.queue_capacity = static_cast<std::size_t>(frames) + 16;
    cfg.image_format = format;
    record::BagRecorder rec(bag3, cfg);
    t0 = Clock::now();
    for (int k = 0; k < frames; ++k) {
      auto f = std::make_shared<CameraImage>();
      f->timestamp = k / 15.0;
      f->bgr = img;  // shared pixels: onFrame keeps the shared_ptr, not a copy
      rec.onFrame(f);
    }
    rec.close();
    return frames / seconds(t0, Clock::now());
  };
  const double frames_per_s = framesPerSecond(record::ImageFormat::kJpeg);
  const double frames_per_s_raw = framesPerSecond(record::ImageFormat::kRaw);
  std::filesystem::remove(bag1);
  std::filesystem::remove(bag2);
  std::filesystem::remove(bag3);
  std::printf(
      "{\"image\": \"%s\", \"jpeg_ms\": %.2f, \"jpeg_bytes\": %zu, \"png_ms\": %.2f, "
      "\"png_bytes\": %zu, \"states_per_s\": %.0f, \"bag_messages_per_s\": %.0f, "
      "\"state_call_us\": %.2f, \"dropped_states\": %llu, \"scans_per_s\": %.1f, "
      "\"scan_mb_per_s\": %.1f, \"scan_call_us\": %.1f, \"frames_per_s_jpeg\": %.1f, "
      "\"frames_per_s_raw\": %.1f}\n",
      image_path.empty() ? "synthetic" : image_path.c_str(), jpeg_ms, jpeg_bytes, png_ms, png_bytes,
      states_per_s, 4 * states_per_s, state_call_us,
      static_cast<unsigned long long>(dropped_states), scans_per_s, scan_mb_per_s, scan_call_us,
      frames_per_s, frames_per_s_raw);
  return 0;
}
