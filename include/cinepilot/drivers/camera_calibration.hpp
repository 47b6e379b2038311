#pragma once
/// @file
/// Calibration of a real camera (intrinsics, plumb-bob distortion, mount on the gimbal), its
/// YAML reader for the `camera:` section of config/cinepilot.yaml, the 80 deg pinhole used
/// when no calibration is given, and `Undistorter`, which turns captured (distorted) frames
/// into ideal pinhole frames. docs/sensors.md has an example section and how to produce one.

#include <array>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/core/config_fields.hpp"

namespace cinepilot::drivers {

/// Intrinsics and mount of one camera, at one image size.
///
/// Intrinsics may be absent as a whole (every intrinsic field 0, the default): then
/// `resolveCameraCalibration` substitutes the 80 deg pinhole at the stream's size. Giving some
/// intrinsics but not all is an error that names the first missing key.
///
/// Mount (T_G_C, camera optical frame C to gimbal frame G, frames in core/frames.hpp):
///   R_G_C = R(mount_rpy_rad) * cinepilot::R_G_C(),  R(rpy) = Rz(yaw) Ry(pitch) Rx(roll),
/// i.e. `mount_rpy_rad` is the camera's rotation away from the ideal optical mount (optical
/// axis along the gimbal's x), about the gimbal's FLU axes; all zero for an ideal mount. YAML
/// gives degrees (`mount.rpy_deg`), the same convention as `mapping.lidar_mount`.
/// `mount_xyz_m` is the optical centre in G [m].
struct CameraCalibration {
  int width_px = 0;  ///< image size the intrinsics are for
  int height_px = 0;
  double fx_px = 0;  ///< focal lengths [px]
  double fy_px = 0;
  double cx_px = 0;  ///< principal point [px], OpenCV's convention (pixel centres at
  double cy_px = 0;  ///< integer coordinates, the top-left pixel's centre is (0, 0))
  /// OpenCV's plumb-bob order: k1, k2, p1, p2, k3.
  std::array<double, 5> distortion{0, 0, 0, 0, 0};
  Eigen::Vector3d mount_xyz_m = Eigen::Vector3d::Zero();    ///< [m] optical centre in G
  Eigen::Vector3d mount_rpy_rad = Eigen::Vector3d::Zero();  ///< [rad] roll, pitch, yaw (above)

  /// True when any intrinsic (size, focal length, principal point, distortion) is non-zero.
  bool hasIntrinsics() const;

  /// Empty when valid, else a one-line message naming the key, e.g.
  /// "camera.fx must be finite and > 0 (got -3)". Checks: either no intrinsics at all, or
  /// width, height > 0, fx, fy > 0, cx in [0, width], cy in [0, height]; every number finite.
  std::string validate() const;

  /// The camera with distortion (what the captured frame shows). @pre hasIntrinsics().
  CameraModel distortedModel() const;
  /// The same K without distortion: what `Undistorter` outputs. @pre hasIntrinsics().
  CameraModel undistortedModel() const;
  /// T_G_C from the mount (see the struct comment).
  Eigen::Isometry3d T_G_C() const;
  /// 3x3 K as a CV_64F matrix, and the 5 distortion coefficients as a 1x5 CV_64F matrix.
  cv::Mat cameraMatrix() const;
  cv::Mat distortionCoefficients() const;
};

/// A pinhole with a horizontal field of view `hfov_rad` (default 80 deg) at the given size:
/// square pixels, principal point at the image centre, no distortion, ideal mount:
/// fx = fy = width / (2 tan(hfov / 2)), cx = width / 2, cy = height / 2.
/// @throws std::invalid_argument if the size is not positive or hfov is not in (0, pi).
CameraCalibration fallbackCameraCalibration(int width_px, int height_px,
                                            double hfov_rad = 80.0 * M_PI / 180.0);

/// What the runtime uses for a stream: the configured calibration, or the fallback pinhole.
struct ResolvedCameraCalibration {
  CameraCalibration calibration;
  /// True when `calibration` is the 80 deg fallback: the runtime should warn once that the
  /// camera is uncalibrated (ground projections will be off by the lens's real field of view).
  bool is_fallback = false;
};

/// Picks the calibration for a stream of `stream_width_px` x `stream_height_px`. Without
/// intrinsics in `configured`: the fallback pinhole at the stream size, keeping the configured
/// mount. With intrinsics: `configured` as is.
/// @throws std::invalid_argument when `configured` fails validate() or its size differs from
///         the stream's ("camera: calibration is for 1280x720 but the stream is 640x480"); a
///         calibration is not rescaled because a smaller video mode is often a crop.
ResolvedCameraCalibration resolveCameraCalibration(const CameraCalibration& configured,
                                                   int stream_width_px, int stream_height_px);

/// Reads the value of a `camera:` section (YAML text) over `base`: keys present replace the
/// base's values, absent keys keep them. The text may also be a whole config document with a
/// top-level `camera:` key (its other sections are ignored). Keys: width, height [px]; fx, fy, cx,
/// cy [px]; distortion: [k1, k2, p1, p2, k3] (4 values: k3 = 0); mount: {xyz: [x, y, z] [m],
/// rpy_deg: [roll, pitch, yaw] [deg]}. Empty text or a null section gives `base`.
/// @throws std::invalid_argument "camera.<key> = <value>: must be <rule>" (or "camera.<key>:
///         unknown key (known: ...)") for an unknown key, a value of the wrong type, a
///         non-finite or out-of-range number, malformed YAML, or a result that fails
///         validate().
/// Every key of the `camera:` section with unit, range and meaning (docs/config.md).
const config::Fields<CameraCalibration>& cameraCalibrationFields();

CameraCalibration cameraCalibrationFromYaml(const std::string& camera_section_yaml,
                                            const CameraCalibration& base = {});

/// Reads the file OpenCV's calibration sample (`calibration.cpp`, `opencv_interactive-
/// calibration`) writes with cv::FileStorage: `camera_matrix` / `cameraMatrix`,
/// `distortion_coefficients` / `dist_coeffs` and `image_width` + `image_height` /
/// `cameraResolution`. The mount is taken from `base`.
/// @throws std::invalid_argument naming the file and the missing or bad entry.
CameraCalibration cameraCalibrationFromOpenCvFile(const std::string& path,
                                                  const CameraCalibration& base = {});

/// Removes lens distortion from captured frames: precomputes the remap tables once
/// (cv::initUndistortRectifyMap) and remaps each frame (bilinear). The output keeps the input's
/// K and size (`outputModel()` = `calibration.undistortedModel()`): with barrel distortion the
/// corners of the output are black (pixels that no sensor pixel saw), and a strip of the
/// input's border is cut. With zero distortion `undistort` copies.
///
/// Thread safety: `undistort` is const and may be called from several threads. Copyable (the
/// maps are cv::Mat, shared on copy; they are never written after construction).
class Undistorter {
 public:
  /// @throws std::invalid_argument if `calibration` fails validate() or has no intrinsics.
  explicit Undistorter(const CameraCalibration& calibration);

  /// Undistorts an 8-bit frame of the calibration's size into `*out` (reallocated as needed;
  /// `out` may not alias `distorted`).
  /// @return false (and `*out` untouched) when `distorted` is empty, of another size, or `out`
  ///         is null.
  bool undistort(const cv::Mat& distorted, cv::Mat* out) const;

  /// The pinhole the output images follow (same K, zero distortion).
  const CameraModel& outputModel() const { return output_model_; }
  const CameraCalibration& calibration() const { return calibration_; }

 private:
  CameraCalibration calibration_;
  CameraModel output_model_;
  bool identity_ = false;
  cv::Mat map1_, map2_;  // CV_16SC2 + CV_16UC1 fixed-point maps (fast remap)
};

}  // namespace cinepilot::drivers
