#include "cinepilot/sim/simulated_detector.hpp"

#include <algorithm>

namespace cinepilot::sim {

int cocoClassId(ActorKind kind) {
  switch (kind) {
    case ActorKind::kPerson: return static_cast<int>(vision::ActorClass::kPerson);
    case ActorKind::kBicycle: return static_cast<int>(vision::ActorClass::kBicycle);
    case ActorKind::kCar: return static_cast<int>(vision::ActorClass::kCar);
  }
  return 0;
}

SimulatedDetector::SimulatedDetector(const DetectorSpec& spec, std::uint64_t seed) : spec_(spec), rng_(seed) {}

void SimulatedDetector::setTruth(const std::optional<cv::Rect2d>& box_px, int class_id) {
  truth_ = box_px;
  class_id_ = class_id;
}

std::vector<vision::Detection> SimulatedDetector::detect(const cv::Mat& bgr) {
  std::vector<vision::Detection> out;
  const std::optional<cv::Rect2d> truth = truth_;
  truth_.reset();
  if (bgr.empty()) return out;
  const double W = bgr.cols, H = bgr.rows;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  auto clip = [&](cv::Rect2d r) {
    const double x0 = std::clamp(r.x, 0.0, W), y0 = std::clamp(r.y, 0.0, H);
    const double x1 = std::clamp(r.x + r.width, 0.0, W), y1 = std::clamp(r.y + r.height, 0.0, H);
    return cv::Rect2d(x0, y0, x1 - x0, y1 - y0);
  };
  // Draw every random number every frame so that the streams stay aligned between runs
  // whatever happens.
  const double u_miss = unit(rng_), nx = normal(rng_), ny = normal(rng_), nw = normal(rng_),
               nh = normal(rng_), u_score = unit(rng_);
  const double u_fp = unit(rng_), fx = unit(rng_), fy = unit(rng_), fw = unit(rng_), fh = unit(rng_),
               fs = unit(rng_);
  if (truth && truth->width > 0 && truth->height > 0 && u_miss >= spec_.miss_rate) {
    const double cx = truth->x + 0.5 * truth->width + spec_.noise_px * nx;
    const double cy = truth->y + 0.5 * truth->height + spec_.noise_px * ny;
    const double w = truth->width * std::max(0.1, 1.0 + spec_.size_noise * nw);
    const double h = truth->height * std::max(0.1, 1.0 + spec_.size_noise * nh);
    const cv::Rect2d box = clip(cv::Rect2d(cx - 0.5 * w, cy - 0.5 * h, w, h));
    if (box.width >= 1 && box.height >= 1) out.push_back({box, class_id_, 0.6 + 0.35 * u_score});
  }
  if (u_fp < spec_.false_positive_rate) {
    const double w = 20 + 100 * fw, h = 20 + 100 * fh;
    const cv::Rect2d box = clip(cv::Rect2d(fx * std::max(1.0, W - w), fy * std::max(1.0, H - h), w, h));
    if (box.width >= 1 && box.height >= 1) out.push_back({box, class_id_, 0.3 + 0.3 * fs});
  }
  return out;
}

}  // namespace cinepilot::sim
