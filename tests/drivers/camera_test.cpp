// Camera driver tests: calibration reader, fallback pinhole, undistorter, file frame sources
// (real UAV123 sequence, generated sequences and videos), URI errors, a GStreamer pipeline.
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/drivers/camera_calibration.hpp"
#include "cinepilot/drivers/camera_source.hpp"

namespace cinepilot::drivers {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = M_PI / 180.0;

const std::string kPerson12Pattern =
    std::string(CINEPILOT_SHARED_DATA_DIR) + "/video/uav123/person12_1/img/%06d.jpg";

// A fresh directory under the system temp dir, removed at the end of the test.
class TempDir {
 public:
  explicit TempDir(const std::string& tag) {
    path_ =
        fs::temp_directory_path() / ("cinepilot_camera_" + tag + "_" + std::to_string(::getpid()));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<no std::invalid_argument>";
}

// ---------------------------------------------------------------------------------------------
// Calibration

constexpr const char* kGoodYaml = R"(
camera:
  width: 1280
  height: 720
  fx: 910.5
  fy: 908.25
  cx: 641.2
  cy: 359.8
  distortion: [-0.28, 0.09, 0.0012, -0.0007, -0.012]
  mount:
    xyz: [0.05, 0.0, -0.02]
    rpy_deg: [0.0, 1.5, -0.5]
)";

TEST(CameraCalibrationTest, DefaultIsValidAndHasNoIntrinsics) {
  const CameraCalibration c;
  EXPECT_EQ(c.validate(), "");
  EXPECT_FALSE(c.hasIntrinsics());
}

TEST(CameraCalibrationTest, ReadsAGoodSection) {
  const CameraCalibration c = cameraCalibrationFromYaml(kGoodYaml);
  EXPECT_EQ(c.width_px, 1280);
  EXPECT_EQ(c.height_px, 720);
  EXPECT_DOUBLE_EQ(c.fx_px, 910.5);
  EXPECT_DOUBLE_EQ(c.fy_px, 908.25);
  EXPECT_DOUBLE_EQ(c.cx_px, 641.2);
  EXPECT_DOUBLE_EQ(c.cy_px, 359.8);
  EXPECT_DOUBLE_EQ(c.distortion[0], -0.28);
  EXPECT_DOUBLE_EQ(c.distortion[3], -0.0007);
  EXPECT_DOUBLE_EQ(c.distortion[4], -0.012);
  EXPECT_NEAR(c.mount_rpy_rad.y(), 1.5 * kDeg, 1e-15);
  EXPECT_NEAR(c.mount_xyz_m.x(), 0.05, 1e-15);
  EXPECT_TRUE(c.hasIntrinsics());
  // Zero mount angles give exactly the nominal optical mount of core/frames.hpp.
  CameraCalibration ideal = c;
  ideal.mount_rpy_rad.setZero();
  EXPECT_TRUE(ideal.T_G_C().linear().isApprox(cinepilot::R_G_C(), 1e-15));
  // The section value without the `camera:` wrapper, over a base: absent keys keep the base.
  const CameraCalibration d = cameraCalibrationFromYaml("fx: 1000\nfy: 1001\n", c);
  EXPECT_DOUBLE_EQ(d.fx_px, 1000);
  EXPECT_DOUBLE_EQ(d.cx_px, 641.2);
  EXPECT_DOUBLE_EQ(d.distortion[0], -0.28);
  // Four coefficients: k3 = 0.
  const CameraCalibration e = cameraCalibrationFromYaml("distortion: [0.1, 0.01, 0, 0]", c);
  EXPECT_DOUBLE_EQ(e.distortion[4], 0.0);
  // A whole config document: only its camera section is read.
  const CameraCalibration f =
      cameraCalibrationFromYaml("mapping:\n  truncation_m: 5\ncamera:\n  fx: 1200\n", c);
  EXPECT_DOUBLE_EQ(f.fx_px, 1200);
  // Empty text gives the base.
  EXPECT_DOUBLE_EQ(cameraCalibrationFromYaml("", c).fy_px, 908.25);
}

TEST(CameraCalibrationTest, UnknownKeysAreRejectedNamingTheKey) {
  const std::string top = errorOf([] { cameraCalibrationFromYaml("camera:\n  focal: 3\n"); });
  EXPECT_NE(top.find("camera.focal: unknown key"), std::string::npos) << top;
  EXPECT_NE(top.find("(known: width, height, fx"), std::string::npos) << top;
  const std::string nested = errorOf(
      [] { cameraCalibrationFromYaml("mount:\n  xyz: [0, 0, 0]\n  quat: [1, 0, 0, 0]\n"); });
  EXPECT_NE(nested.find("camera.mount.quat: unknown key (known: xyz, rpy_deg)"), std::string::npos) << nested;
}

TEST(CameraCalibrationTest, NonFiniteAndWrongTypesAreRefused) {
  const std::string nan = errorOf([] {
    cameraCalibrationFromYaml("width: 640\nheight: 480\nfx: .nan\nfy: 500\ncx: 320\ncy: 240\n");
  });
  EXPECT_NE(nan.find("camera.fx = .nan: "), std::string::npos) << nan;
  EXPECT_NE(nan.find("finite"), std::string::npos) << nan;
  const std::string inf =
      errorOf([] { cameraCalibrationFromYaml("distortion: [0, .inf, 0, 0, 0]"); });
  EXPECT_NE(inf.find("camera.distortion[1] = .inf: must be a finite number"), std::string::npos) << inf;
  const std::string word = errorOf([] { cameraCalibrationFromYaml("cy: middle"); });
  EXPECT_NE(word.find("camera.cy = middle: must be a finite number"), std::string::npos) << word;
  const std::string frac = errorOf([] { cameraCalibrationFromYaml("width: 640.5"); });
  EXPECT_NE(frac.find("camera.width = 640.5: must be an integer"), std::string::npos) << frac;
  const std::string bad_yaml = errorOf([] { cameraCalibrationFromYaml("fx: [1, 2"); });
  EXPECT_NE(bad_yaml.find("malformed YAML"), std::string::npos) << bad_yaml;
}

TEST(CameraCalibrationTest, PartialIntrinsicsNameTheMissingKey) {
  const std::string e = errorOf([] { cameraCalibrationFromYaml("width: 640\nheight: 480\n"); });
  EXPECT_NE(e.find("camera.fx"), std::string::npos) << e;
  const std::string cx = errorOf([] {
    cameraCalibrationFromYaml("width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 700\ncy: 240\n");
  });
  EXPECT_NE(cx.find("camera.cx"), std::string::npos) << cx;
  // A mount alone is fine: the intrinsics come from the fallback later.
  const CameraCalibration m = cameraCalibrationFromYaml("mount:\n  xyz: [0.1, 0, 0]\n");
  EXPECT_FALSE(m.hasIntrinsics());
  EXPECT_EQ(m.validate(), "");
}

TEST(CameraCalibrationTest, ReadsOpenCvCalibrationSampleOutput) {
  TempDir dir("cvfile");
  const std::string path = dir.file("out_camera_data.yml");
  {
    // What OpenCV's calibration sample writes (samples/cpp/calibration.cpp, saveCameraParams).
    cv::FileStorage out(path, cv::FileStorage::WRITE);
    out << "image_width" << 640 << "image_height" << 480;
    out << "camera_matrix" << (cv::Mat_<double>(3, 3) << 500, 0, 321, 0, 502, 239, 0, 0, 1);
    out << "distortion_coefficients" << (cv::Mat_<double>(5, 1) << -0.2, 0.05, 0.001, 0, 0.01);
  }
  const CameraCalibration c = cameraCalibrationFromOpenCvFile(path);
  EXPECT_EQ(c.width_px, 640);
  EXPECT_DOUBLE_EQ(c.fy_px, 502);
  EXPECT_DOUBLE_EQ(c.cx_px, 321);
  EXPECT_DOUBLE_EQ(c.distortion[4], 0.01);
  // opencv_interactive-calibration's names.
  const std::string path2 = dir.file("cameraParameters.xml");
  {
    cv::FileStorage out(path2, cv::FileStorage::WRITE);
    out << "cameraResolution" << cv::Size(1280, 720);
    out << "cameraMatrix" << (cv::Mat_<double>(3, 3) << 900, 0, 640, 0, 900, 360, 0, 0, 1);
    out << "dist_coeffs" << (cv::Mat_<double>(1, 5) << 0.1, 0, 0, 0, 0);
  }
  const CameraCalibration d = cameraCalibrationFromOpenCvFile(path2);
  EXPECT_EQ(d.width_px, 1280);
  EXPECT_EQ(d.height_px, 720);
  EXPECT_DOUBLE_EQ(d.distortion[0], 0.1);
  EXPECT_THROW(cameraCalibrationFromOpenCvFile(dir.file("missing.yml")), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Fallback pinhole

TEST(FallbackPinholeTest, EightyDegreesAtTheStreamSize) {
  const ResolvedCameraCalibration r = resolveCameraCalibration(CameraCalibration{}, 1280, 720);
  EXPECT_TRUE(r.is_fallback);
  const CameraCalibration& c = r.calibration;
  EXPECT_EQ(c.width_px, 1280);
  EXPECT_EQ(c.height_px, 720);
  // fx = (W / 2) / tan(HFOV / 2) = 640 / tan(40 deg) = 762.7 px.
  EXPECT_NEAR(c.fx_px, 640.0 / std::tan(40 * kDeg), 1e-9);
  EXPECT_NEAR(c.fx_px, 762.72, 0.01);
  EXPECT_DOUBLE_EQ(c.fy_px, c.fx_px);
  EXPECT_DOUBLE_EQ(c.cx_px, 640);
  EXPECT_DOUBLE_EQ(c.cy_px, 360);
  // The image's left and right edges are 40 deg either side of the optical axis.
  const CameraModel m = c.undistortedModel();
  const Eigen::Vector3d left = m.unprojectRay({0.0, 360.0});
  const Eigen::Vector3d right = m.unprojectRay({1280.0, 360.0});
  EXPECT_NEAR(std::acos(left.dot(right)), 80 * kDeg, 1e-9);
  // Another stream size, another pinhole; the configured mount is kept.
  CameraCalibration mount_only;
  mount_only.mount_xyz_m = {0.1, 0, 0};
  const auto small = resolveCameraCalibration(mount_only, 640, 480);
  EXPECT_NEAR(small.calibration.fx_px, 320.0 / std::tan(40 * kDeg), 1e-9);
  EXPECT_DOUBLE_EQ(small.calibration.mount_xyz_m.x(), 0.1);
  EXPECT_THROW(fallbackCameraCalibration(0, 480), std::invalid_argument);
}

TEST(FallbackPinholeTest, ConfiguredCalibrationIsUsedAndMustMatchTheStream) {
  const CameraCalibration c = cameraCalibrationFromYaml(kGoodYaml);
  const auto r = resolveCameraCalibration(c, 1280, 720);
  EXPECT_FALSE(r.is_fallback);
  EXPECT_DOUBLE_EQ(r.calibration.fx_px, 910.5);
  const std::string e = errorOf([&] { resolveCameraCalibration(c, 640, 480); });
  EXPECT_NE(e.find("1280x720"), std::string::npos) << e;
  EXPECT_NE(e.find("640x480"), std::string::npos) << e;
}

// ---------------------------------------------------------------------------------------------
// Undistorter

// Renders Gaussian dots at `centres` (distorted pixel positions) into a gray BGR image.
cv::Mat renderDots(const cv::Size& size, const std::vector<cv::Point2d>& centres) {
  cv::Mat img(size, CV_32F, cv::Scalar(20));
  constexpr double kSigma = 2.0;
  for (const auto& c : centres) {
    for (int v = int(c.y) - 8; v <= int(c.y) + 8; ++v) {
      for (int u = int(c.x) - 8; u <= int(c.x) + 8; ++u) {
        if (u < 0 || v < 0 || u >= size.width || v >= size.height) continue;
        const double r2 = (u - c.x) * (u - c.x) + (v - c.y) * (v - c.y);
        img.at<float>(v, u) += float(220 * std::exp(-r2 / (2 * kSigma * kSigma)));
      }
    }
  }
  cv::Mat out8, bgr;
  img.convertTo(out8, CV_8U);
  cv::cvtColor(out8, bgr, cv::COLOR_GRAY2BGR);
  return bgr;
}

// Intensity-weighted centroid above the background in a window around `guess`.
cv::Point2d centroid(const cv::Mat& bgr, const cv::Point2d& guess) {
  cv::Mat gray;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  double sw = 0, su = 0, sv = 0;
  for (int v = int(std::round(guess.y)) - 7; v <= int(std::round(guess.y)) + 7; ++v) {
    for (int u = int(std::round(guess.x)) - 7; u <= int(std::round(guess.x)) + 7; ++u) {
      const double w = std::max(0.0, double(gray.at<std::uint8_t>(v, u)) - 20.0);
      sw += w;
      su += w * u;
      sv += w * v;
    }
  }
  return sw > 0 ? cv::Point2d(su / sw, sv / sw) : cv::Point2d(-1, -1);
}

TEST(UndistorterTest, DistortedDotsComeBackToThePinholePositions) {
  const CameraCalibration calib = cameraCalibrationFromYaml(kGoodYaml);
  const Undistorter und(calib);
  const CameraModel& pinhole = und.outputModel();
  EXPECT_TRUE(pinhole.distortion.isZero());
  EXPECT_DOUBLE_EQ(pinhole.fx_px, calib.fx_px);

  // Ideal pinhole positions on a 9 x 5 grid reaching 100 px from the borders (where the
  // barrel distortion is largest), their 3-D rays, and the distorted pixels from projectPoints.
  std::vector<cv::Point2d> ideal;
  std::vector<cv::Point3d> rays;
  for (int j = 0; j < 5; ++j) {
    for (int i = 0; i < 9; ++i) {
      const cv::Point2d p(100 + i * (1080.0 / 8), 100 + j * (520.0 / 4));
      ideal.push_back(p);
      rays.emplace_back((p.x - calib.cx_px) / calib.fx_px, (p.y - calib.cy_px) / calib.fy_px, 1);
    }
  }
  std::vector<cv::Point2d> distorted;
  cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), calib.cameraMatrix(),
                    calib.distortionCoefficients(), distorted);
  double max_shift_px = 0;
  for (std::size_t k = 0; k < ideal.size(); ++k) {
    max_shift_px = std::max(max_shift_px, cv::norm(distorted[k] - ideal[k]));
    // The library's own model agrees with OpenCV's on where the lens puts the ray.
    const auto px = calib.distortedModel().project({rays[k].x, rays[k].y, rays[k].z});
    ASSERT_TRUE(px);
    EXPECT_NEAR(px->x(), distorted[k].x, 1e-6);
  }
  ASSERT_GT(max_shift_px, 20.0) << "the test lens must distort noticeably";

  const cv::Mat captured = renderDots(cv::Size(calib.width_px, calib.height_px), distorted);
  cv::Mat fixed;
  ASSERT_TRUE(und.undistort(captured, &fixed));
  ASSERT_EQ(fixed.size(), captured.size());
  double max_err_px = 0;
  for (std::size_t k = 0; k < ideal.size(); ++k) {
    const cv::Point2d c = centroid(fixed, ideal[k]);
    max_err_px = std::max(max_err_px, cv::norm(c - ideal[k]));
  }
  EXPECT_LT(max_err_px, 0.5) << "largest lens shift " << max_shift_px << " px";
  RecordProperty("max_lens_shift_px", std::to_string(max_shift_px));
  RecordProperty("max_undistorted_error_px", std::to_string(max_err_px));
}

TEST(UndistorterTest, RefusesWrongInputAndCopiesWithoutDistortion) {
  const Undistorter und(cameraCalibrationFromYaml(kGoodYaml));
  cv::Mat out;
  EXPECT_FALSE(und.undistort(cv::Mat(), &out));
  EXPECT_FALSE(und.undistort(cv::Mat(480, 640, CV_8UC3, cv::Scalar(1, 2, 3)), &out));
  EXPECT_FALSE(und.undistort(cv::Mat(720, 1280, CV_8UC3), nullptr));
  EXPECT_TRUE(out.empty());
  const Undistorter plain(fallbackCameraCalibration(64, 48));
  const cv::Mat img(48, 64, CV_8UC3, cv::Scalar(7, 8, 9));
  ASSERT_TRUE(plain.undistort(img, &out));
  EXPECT_EQ(cv::norm(img, out, cv::NORM_INF), 0.0);
  EXPECT_THROW(Undistorter{CameraCalibration{}}, std::invalid_argument);
}

// Largest distance of a chessboard row's corners from their best-fit line, averaged over rows.
double rowBend(const std::vector<cv::Point2f>& corners, int cols, int rows) {
  double sum = 0;
  for (int r = 0; r < rows; ++r) {
    std::vector<cv::Point2f> row(corners.begin() + r * cols, corners.begin() + (r + 1) * cols);
    cv::Vec4f line;
    cv::fitLine(row, line, cv::DIST_L2, 0, 0.01, 0.01);
    double worst = 0;
    for (const auto& p : row) {
      worst =
          std::max(worst, double(std::abs((p.x - line[2]) * line[1] - (p.y - line[3]) * line[0])));
    }
    sum += worst;
  }
  return sum / rows;
}

TEST(UndistorterTest, RealCalibrationStraightensARealChessboard) {
  // OpenCV's sample calibration of its sample images (Debian opencv-doc).
  const std::string dir = "/usr/share/doc/opencv-doc/examples/data/";
  if (!fs::exists(dir + "left_intrinsics.yml") || !fs::exists(dir + "left01.jpg")) {
    GTEST_SKIP() << "opencv-doc sample data not installed (" << dir << ")";
  }
  const CameraCalibration calib = cameraCalibrationFromOpenCvFile(dir + "left_intrinsics.yml");
  EXPECT_EQ(calib.width_px, 640);
  EXPECT_NEAR(calib.fx_px, 535.9, 0.1);
  EXPECT_NEAR(calib.distortion[0], -0.266, 0.001);
  const cv::Mat raw = cv::imread(dir + "left01.jpg", cv::IMREAD_COLOR);
  ASSERT_FALSE(raw.empty());
  cv::Mat fixed;
  ASSERT_TRUE(Undistorter(calib).undistort(raw, &fixed));
  const cv::Size board(9, 6);
  std::vector<cv::Point2f> before, after;
  ASSERT_TRUE(cv::findChessboardCorners(raw, board, before));
  ASSERT_TRUE(cv::findChessboardCorners(fixed, board, after));
  cv::Mat g0, g1;
  cv::cvtColor(raw, g0, cv::COLOR_BGR2GRAY);
  cv::cvtColor(fixed, g1, cv::COLOR_BGR2GRAY);
  const auto crit = cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01);
  cv::cornerSubPix(g0, before, cv::Size(11, 11), cv::Size(-1, -1), crit);
  cv::cornerSubPix(g1, after, cv::Size(11, 11), cv::Size(-1, -1), crit);
  const double bend_before = rowBend(before, 9, 6), bend_after = rowBend(after, 9, 6);
  EXPECT_LT(bend_after, 0.5 * bend_before) << bend_before << " px -> " << bend_after << " px";
  RecordProperty("row_bend_raw_px", std::to_string(bend_before));
  RecordProperty("row_bend_undistorted_px", std::to_string(bend_after));
}

// ---------------------------------------------------------------------------------------------
// File frame sources

TEST(VideoFrameSourceTest, Uav123SequenceAtTenHz) {
  if (!fs::exists(fs::path(kPerson12Pattern).parent_path())) {
    GTEST_SKIP() << "UAV123 person12_1 not found beside the checkout (" << kPerson12Pattern
                 << "): the shared data folder is absent";
  }
  SourceOptions opt;
  opt.start_offset_s = 2.5;
  VideoFrameSource src("file:" + kPerson12Pattern, opt, 0.0);
  EXPECT_FALSE(src.isLive());
  EXPECT_EQ(src.kind(), VideoFrameSource::Kind::kImageSequence);
  EXPECT_DOUBLE_EQ(src.fps(), 10.0);  // the default for image sequences
  ASSERT_TRUE(src.frameCount());
  EXPECT_EQ(*src.frameCount(), 201);
  int n = 0;
  double last = -1;
  while (true) {
    const std::optional<double> due = src.nextStamp();
    auto img = src.next(0);
    if (!img) break;
    ASSERT_TRUE(due);
    EXPECT_DOUBLE_EQ(*due, img->timestamp);
    EXPECT_EQ(img->sequence, std::uint64_t(n));
    EXPECT_NEAR(img->timestamp, 2.5 + n / 10.0, 1e-9);
    EXPECT_GT(img->timestamp, last);
    last = img->timestamp;
    EXPECT_EQ(img->bgr.type(), CV_8UC3);
    EXPECT_EQ(img->bgr.cols, 1280);
    EXPECT_EQ(img->bgr.rows, 720);
    ++n;
  }
  EXPECT_EQ(n, 201);
  EXPECT_TRUE(src.exhausted());
  EXPECT_FALSE(src.nextStamp());
  EXPECT_EQ(src.counters().messages, 201u);
  EXPECT_EQ(src.counters().bad_packets, 0u);
  EXPECT_EQ(src.widthPx(), 1280);
}

TEST(VideoFrameSourceTest, CorruptFramesInASequenceAreCountedAndSkipped) {
  TempDir dir("seq");
  constexpr int kFrames = 8;
  for (int i = 0; i < kFrames; ++i) {
    cv::Mat img(48, 64, CV_8UC3, cv::Scalar(10 * i, 100, 200));
    ASSERT_TRUE(cv::imwrite(dir.file(cv::format("f_%03d.jpg", i)), img));
  }
  // Frame 3: not a JPEG at all. Frame 5: truncated half-way (a partial write).
  { std::ofstream(dir.file("f_003.jpg"), std::ios::binary) << "definitely not a jpeg"; }
  {
    std::ifstream in(dir.file("f_005.jpg"), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(dir.file("f_005.jpg"), std::ios::binary | std::ios::trunc)
        << bytes.substr(0, bytes.size() / 2);
  }
  VideoFrameSource src("file:" + dir.file("f_%03d.jpg"), SourceOptions{}, 25.0);
  EXPECT_EQ(*src.frameCount(), kFrames);
  std::vector<std::uint64_t> seq;
  std::vector<double> stamps;
  while (auto img = src.next(0)) {
    seq.push_back(img->sequence);
    stamps.push_back(img->timestamp);
  }
  EXPECT_EQ(seq, (std::vector<std::uint64_t>{0, 1, 2, 4, 6, 7}));
  for (std::size_t k = 0; k < seq.size(); ++k) EXPECT_NEAR(stamps[k], seq[k] / 25.0, 1e-12);
  EXPECT_EQ(src.counters().bad_packets, 2u);
  EXPECT_EQ(src.counters().messages, 6u);
  EXPECT_TRUE(src.exhausted());
}

TEST(VideoFrameSourceTest, VideoFileUsesTheContainerRate) {
  TempDir dir("video");
  const std::string path = dir.file("clip.avi");
  constexpr double kFps = 15.0;
  constexpr int kFrames = 12;
  {
    cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), kFps, cv::Size(64, 48));
    if (!w.isOpened()) GTEST_SKIP() << "OpenCV cannot write MJPG AVI here";
    for (int i = 0; i < kFrames; ++i) w.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(i * 20, 0, 0)));
  }
  SourceOptions opt;
  opt.start_offset_s = 1.0;
  VideoFrameSource src("file:" + path, opt, 99.0);  // the container's rate wins over the hint
  EXPECT_NEAR(src.fps(), kFps, 1e-6);
  int n = 0;
  while (auto img = src.next(0)) {
    EXPECT_NEAR(img->timestamp, 1.0 + n / kFps, 1e-3) << "frame " << n;
    ++n;
  }
  EXPECT_EQ(n, kFrames);
  EXPECT_TRUE(src.exhausted());
}

TEST(VideoFrameSourceTest, PacedFileWaitsForItsStamp) {
  TempDir dir("pace");
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(cv::imwrite(dir.file(cv::format("%d.png", i)), cv::Mat(8, 8, CV_8UC3)));
  }
  SourceOptions opt;
  opt.pace_realtime = true;
  opt.start_offset_s = 1000.0;  // due in 1000 s
  VideoFrameSource later("file:" + dir.file("%d.png"), opt, 0.0);
  EXPECT_FALSE(later.next(0));  // not due: nothing, and the frame is kept
  EXPECT_FALSE(later.exhausted());
  EXPECT_DOUBLE_EQ(*later.nextStamp(), 1000.0);
  opt.origin = std::chrono::steady_clock::now() - std::chrono::seconds(2000);  // long overdue
  VideoFrameSource overdue("file:" + dir.file("%d.png"), opt, 0.0);
  EXPECT_TRUE(overdue.next(0));
  EXPECT_TRUE(overdue.next(0));
  EXPECT_FALSE(overdue.next(0));
}

TEST(VideoFrameSourceTest, BadUrisAreClearErrorsAtConstruction) {
  TempDir dir("bad");
  const auto err = [](const std::string& uri) {
    return errorOf([&] { VideoFrameSource s(uri, SourceOptions{}, 0.0); });
  };
  const std::string missing = "file:" + dir.file("nope.mp4");
  EXPECT_NE(err(missing).find(missing), std::string::npos) << err(missing);
  const std::string nothing = "file:" + dir.file("img/%06d.jpg");
  EXPECT_NE(err(nothing).find("matches no file"), std::string::npos) << err(nothing);
  EXPECT_NE(err(nothing).find(nothing), std::string::npos);
  EXPECT_NE(err("file:" + dir.file("%s.jpg")).find("%d"), std::string::npos);
  EXPECT_NE(err("file:" + dir.file("%d_%d.jpg")).find("exactly one"), std::string::npos);
  EXPECT_NE(err("rtsp://cam").find("unknown scheme"), std::string::npos);
  EXPECT_NE(err("v4l2:/dev/video_cinepilot_none").find("no such device"), std::string::npos);
  EXPECT_NE(err("gst:videotestsrc").find("appsink"), std::string::npos);
  EXPECT_NE(err("file:").find("empty path"), std::string::npos);
  EXPECT_THROW(makeFrameSource(missing, SourceOptions{}, 10.0), std::invalid_argument);
}

// A file no backend reads is a runtime_error naming the URI. The fallback after FFmpeg skips
// OpenCV's GPHOTO2 backend (a USB camera autodetection, not a file reader), whose libgphoto2
// leaks libusb device lists: under tools/check_sanitizers.sh address this test fails at exit
// with LeakSanitizer's report when the fallback is plain CAP_ANY.
TEST(VideoFrameSourceTest, UnreadableVideoFileIsAnErrorWithoutTheUsbCameraProbe) {
  TempDir dir("garbage");
  const std::string path = dir.file("garbage.bin");
  {
    std::mt19937 rng(12);
    std::string bytes(4096, '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
    std::ofstream(path, std::ios::binary) << bytes;
  }
  try {
    VideoFrameSource s("file:" + path, SourceOptions{}, 0.0);
    ADD_FAILURE() << "opened 4 KiB of random bytes as a video";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open the video"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(VideoFrameSourceTest, GStreamerPipelineIsLive) {
  const std::string uri =
      "gst:videotestsrc num-buffers=3 ! video/x-raw,width=64,height=48 ! videoconvert ! "
      "appsink";
  std::unique_ptr<FrameSource> src;
  try {
    src = makeFrameSource(uri, SourceOptions{}, 0.0);
  } catch (const std::exception& e) {
    GTEST_SKIP() << "GStreamer pipeline unavailable (needs gstreamer1.0-plugins-base): "
                 << e.what();
  }
  EXPECT_TRUE(src->isLive());
  EXPECT_FALSE(src->nextStamp());
  double last = -1;
  int frames = 0;
  try {
    for (int i = 0; i < 20; ++i) {
      if (auto img = src->next(1.0)) {
        EXPECT_EQ(img->bgr.cols, 64);
        EXPECT_GE(img->timestamp, last);  // steady clock since origin
        last = img->timestamp;
        ++frames;
      }
    }
    ADD_FAILURE() << "an ended pipeline must throw after repeated failed grabs";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("in a row"), std::string::npos) << e.what();
  }
  EXPECT_EQ(frames, 3);
}

}  // namespace
}  // namespace cinepilot::drivers
