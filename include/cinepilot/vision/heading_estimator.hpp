#pragma once
/// @file
/// Actor heading estimation. Image-space heading is wrapAngle(psi_actor_W - psi_camera_W)
/// with psi_camera_W = GroundProjector::cameraYaw(T_W_C) (the yaw of the optical axis), so the
/// world yaw is psi_camera_W + image heading. Implementations: from the filtered velocity
/// (`VelocityHeadingEstimator`) and from the box crop with a small CNN (`CnnHeadingEstimator`).

#include <memory>
#include <optional>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

namespace cinepilot::vision {

/// What an estimator may look at. Fields an estimator does not need may be left default.
struct HeadingInput {
  const cv::Mat* bgr = nullptr;    ///< full frame (CNN); may be null
  cv::Rect2d box_px;               ///< actor box in the frame
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  Eigen::Vector2d velocity_W_mps = Eigen::Vector2d::Zero();   ///< filtered ground velocity
  Eigen::Matrix2d velocity_cov = Eigen::Matrix2d::Identity(); ///< its covariance [m^2/s^2]
};

struct HeadingMeasurement {
  double yaw_W_rad = 0;            ///< heading in W
  double sigma_rad = M_PI;         ///< 1-sigma uncertainty
  double image_heading_rad = 0;    ///< the same heading in image space
};

class HeadingEstimator {
 public:
  virtual ~HeadingEstimator() = default;
  /// Empty when this estimator cannot say anything (actor too slow, no crop, ...).
  virtual std::optional<HeadingMeasurement> estimate(const HeadingInput& input) = 0;
  virtual std::string name() const = 0;
};

struct VelocityHeadingConfig {
  double min_speed_mps = 0.4;      ///< [m/s] slower actors get no estimate
  double min_sigma_rad = 0.05;     ///< [rad] floor of the reported sigma
};

/// Heading = direction of the filtered velocity, sigma from the velocity covariance
/// perpendicular to it (sqrt(n^T P_v n) / |v|).
class VelocityHeadingEstimator : public HeadingEstimator {
 public:
  explicit VelocityHeadingEstimator(const VelocityHeadingConfig& config = {}) : config_(config) {}
  std::optional<HeadingMeasurement> estimate(const HeadingInput& input) override;
  std::string name() const override { return "velocity"; }

 private:
  VelocityHeadingConfig config_;
};

struct CnnHeadingConfig {
  /// Trained by tools/heading/train_heading.py on simulator-rendered crops (docs/vision.md).
  std::string model_path = "tools/heading/heading_cnn.onnx";
  int input_size_px = 32;          ///< square crop side fed to the network (as trained)
  double context = 1.25;           ///< crop = box enlarged by this factor, square, centred
  /// Reported sigma: held-out median error 4 deg, p90 13 deg, 3 % beyond 45 deg (front/back
  /// confusions), docs/vision.md; 0.3 rad keeps those tails from dominating the fusion.
  double sigma_rad = 0.3;
  double min_box_height_px = 16;   ///< smaller boxes get no estimate
};

/// CNN heading: the crop (BGR, resized to input_size_px, scaled to [0, 1], NCHW) -> (cos, sin)
/// of the image-space heading. The network output is normalised; a near-zero norm (< 0.2)
/// means "unsure" and gives no estimate.
class CnnHeadingEstimator : public HeadingEstimator {
 public:
  /// @throws std::runtime_error when the model is missing or does not load.
  explicit CnnHeadingEstimator(const CnnHeadingConfig& config = {});
  ~CnnHeadingEstimator() override;
  std::optional<HeadingMeasurement> estimate(const HeadingInput& input) override;
  std::string name() const override { return "cnn"; }

  /// The network's raw image-space heading for a crop (already cut and any size); empty for an
  /// empty crop or an unsure output.
  std::optional<double> imageHeading(const cv::Mat& crop_bgr);
  /// The square crop the estimator cuts for a box (clipped to the image; may be empty).
  static cv::Rect cropRect(const cv::Rect2d& box_px, double context, cv::Size image_size);

 private:
  struct Impl;
  CnnHeadingConfig config_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cinepilot::vision
