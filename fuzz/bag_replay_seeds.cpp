// Writes the seed corpus of fuzz_bag_replay into the directory named on the command line:
// small, complete cinepilot bags written through BagRecorder (about 86 KiB each, mostly the
// 26 connection records' message definitions; below the target's 128 KiB max_len, so the
// index at the end of the file survives), plus byte-patched copies that take the replay's
// other branches. Run by fuzz/CMakeLists.txt after fuzz_bag_replay is built, so
// no binary seed is committed.
//   seed-png.bag        lossless frames (PNG), exact states and stamps, meta, truth
//   seed-jpeg.bag       JPEG frames, several small chunks (chunk_threshold_bytes = 1 KiB)
//   seed-odometry.bag   seed-png with the exact state topic renamed: poses from nav_msgs/Odometry
//   seed-foreign.bag    also without /cinepilot/meta: stamps rebased to the first message
// The renames keep the name's length, so record headers and the index stay consistent.
#include <cstdio>
#include <exception>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "cinepilot/record/bag_recorder.hpp"

namespace {
using namespace cinepilot;
using namespace cinepilot::record;

void writeBag(const std::string& path, bool lossless, std::uint32_t chunk_bytes) {
  RecorderConfig config;
  config.image_format = lossless ? ImageFormat::kPng : ImageFormat::kJpeg;
  config.jpeg_quality = 50;
  config.block_when_full = true;
  config.chunk_threshold_bytes = chunk_bytes;
  config.epoch_offset_ns = 1700000000LL * 1000000000LL;  // fixed: identical seeds every build
  BagRecorder rec(path, config);
  rec.setCameraModel(CameraModel::fromHorizontalFov(8, 6, 1.2));
  for (int i = 0; i < 6; ++i) {
    VehicleState s;
    s.timestamp = 0.01 * (i + 1);
    s.timestamp_sample = s.timestamp - 0.002;
    s.position_W = {0.5 * i, 1.0, 10.0};
    s.velocity_W = {0.5, 0.0, 0.0};
    s.yaw_rad = 0.1 * i;
    s.gimbal = {0.0, 0.3, 0.0};
    rec.onVehicleState(s);
    rec.onTruthVehicle(s);
  }
  for (int k = 0; k < 2; ++k) {
    LidarScan scan;
    scan.timestamp_sample = 0.01 + 0.02 * k;
    scan.timestamp = scan.timestamp_sample + 0.015;
    scan.sequence = static_cast<std::uint64_t>(k);
    scan.source_packets = 3;
    for (int i = 0; i < 8; ++i) {
      scan.points_L.emplace_back(1.0f + i, 0.5f * i, -0.25f);
      scan.is_hit.push_back(static_cast<std::uint8_t>(i % 4 != 0));
      if (k == 0) {  // the second scan has no optional fields (the simulator's form)
        scan.time_offset_s.push_back(0.002f * static_cast<float>(i));
        scan.ring.push_back(static_cast<std::uint8_t>(i % 16));
        scan.intensity.push_back(static_cast<std::uint8_t>(30 * i));
      }
    }
    rec.onScan(scan);
  }
  for (int k = 0; k < 2; ++k) {
    auto image = std::make_shared<CameraImage>();
    image->timestamp = 0.02 + 0.03 * k;
    image->sequence = static_cast<std::uint64_t>(k);
    image->bgr = cv::Mat(6, 8, CV_8UC3, cv::Scalar(40 * k, 120, 200));
    rec.onFrame(image);
    rec.onTruthCameraBox(image->timestamp, cv::Rect2d(1, 1, 3, 4), k == 0);
  }
  rec.onOccupied(0.05, {{1.0, 2.0, 0.5}});
  rec.close();
}

std::string readAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

void replaceAll(std::string* bytes, const std::string& from, const std::string& to) {
  for (std::size_t at = bytes->find(from); at != std::string::npos;
       at = bytes->find(from, at + to.size())) {
    bytes->replace(at, from.size(), to);
  }
}

void writeFile(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw std::runtime_error("cannot write " + path);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  try {
    const std::string dir = argv[1];
    writeBag(dir + "/seed-png.bag", true, 1u << 20);
    writeBag(dir + "/seed-jpeg.bag", false, 1024);
    std::string bytes = readAll(dir + "/seed-png.bag");
    replaceAll(&bytes, "/cinepilot/vehicle/state", "/cinepilot/vehicle/stat_");
    writeFile(dir + "/seed-odometry.bag", bytes);
    replaceAll(&bytes, "/cinepilot/meta", "/cinepilot/met_");
    writeFile(dir + "/seed-foreign.bag", bytes);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bag_replay_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
