#include "cinepilot/vision/heading_estimator.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/vision/ground_projector.hpp"

namespace cinepilot::vision {

std::optional<HeadingMeasurement> VelocityHeadingEstimator::estimate(const HeadingInput& input) {
  const Eigen::Vector2d v = input.velocity_W_mps;
  const double speed = v.norm();
  if (!v.allFinite() || !(speed >= config_.min_speed_mps)) return std::nullopt;
  const Eigen::Vector2d n(-v.y() / speed, v.x() / speed);
  double var = (n.transpose() * input.velocity_cov * n)(0) / (speed * speed);
  if (!std::isfinite(var) || var < 0) var = M_PI * M_PI;
  HeadingMeasurement m;
  m.yaw_W_rad = std::atan2(v.y(), v.x());
  m.sigma_rad = std::clamp(std::sqrt(var), config_.min_sigma_rad, M_PI);
  m.image_heading_rad = GroundProjector::worldYawToImageHeading(m.yaw_W_rad, input.T_W_C);
  return m;
}

struct CnnHeadingEstimator::Impl {
  cv::dnn::Net net;
  cv::Mat resized;
};

CnnHeadingEstimator::CnnHeadingEstimator(const CnnHeadingConfig& config)
    : config_(config), impl_(new Impl) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(config_.model_path, ec)) {
    throw std::runtime_error("heading model '" + config_.model_path +
                             "' not found; train it with `/usr/bin/python3 "
                             "tools/heading/train_heading.py` (see docs/vision.md) or disable "
                             "vision.heading.cnn");
  }
  if (config_.input_size_px < 8) throw std::invalid_argument("heading input_size_px must be >= 8");
  try {
    impl_->net = cv::dnn::readNetFromONNX(config_.model_path);
  } catch (const cv::Exception& e) {
    throw std::runtime_error("heading model '" + config_.model_path + "' does not load: " + e.what());
  }
}

CnnHeadingEstimator::~CnnHeadingEstimator() = default;

cv::Rect CnnHeadingEstimator::cropRect(const cv::Rect2d& box_px, double context,
                                       cv::Size image_size) {
  const double side = std::max(box_px.width, box_px.height) * context;
  const double cx = box_px.x + 0.5 * box_px.width, cy = box_px.y + 0.5 * box_px.height;
  cv::Rect r(static_cast<int>(std::lround(cx - 0.5 * side)),
             static_cast<int>(std::lround(cy - 0.5 * side)), static_cast<int>(std::lround(side)),
             static_cast<int>(std::lround(side)));
  return r & cv::Rect(0, 0, image_size.width, image_size.height);
}

std::optional<double> CnnHeadingEstimator::imageHeading(const cv::Mat& crop_bgr) {
  if (crop_bgr.empty() || crop_bgr.type() != CV_8UC3) return std::nullopt;
  const int s = config_.input_size_px;
  cv::resize(crop_bgr, impl_->resized, cv::Size(s, s), 0, 0, cv::INTER_AREA);
  const cv::Mat blob = cv::dnn::blobFromImage(impl_->resized, 1.0 / 255.0, cv::Size(s, s),
                                              cv::Scalar(), false, false, CV_32F);
  impl_->net.setInput(blob);
  const cv::Mat out = impl_->net.forward();
  if (out.total() < 2) return std::nullopt;
  const float* p = out.ptr<float>();
  const double c = p[0], sn = p[1];
  if (!std::isfinite(c) || !std::isfinite(sn) || std::hypot(c, sn) < 0.2) return std::nullopt;
  return std::atan2(sn, c);
}

std::optional<HeadingMeasurement> CnnHeadingEstimator::estimate(const HeadingInput& input) {
  if (!input.bgr || input.bgr->empty() || input.box_px.height < config_.min_box_height_px) {
    return std::nullopt;
  }
  const cv::Rect r = cropRect(input.box_px, config_.context, input.bgr->size());
  if (r.width < 4 || r.height < 4) return std::nullopt;
  const std::optional<double> h = imageHeading((*input.bgr)(r));
  if (!h) return std::nullopt;
  HeadingMeasurement m;
  m.image_heading_rad = *h;
  m.yaw_W_rad = GroundProjector::imageHeadingToWorldYaw(*h, input.T_W_C);
  m.sigma_rad = config_.sigma_rad;
  return m;
}

}  // namespace cinepilot::vision
