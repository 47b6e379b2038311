#include "actor_figure.hpp"

#include <cmath>

namespace cinepilot::sim::detail {
namespace {

// Palette (BGR). The front of every figure is warm red with white stripes, the back yellow:
// an asymmetry a heading network can learn from. Heads carry an orange visor ("nose").
const cv::Vec3b kJerseyFront{40, 40, 205};
const cv::Vec3b kJerseyBack{40, 200, 235};
const cv::Vec3b kJerseySide{50, 60, 185};
const cv::Vec3b kStripe{245, 245, 245};
const cv::Vec3b kJeans{120, 60, 35};
const cv::Vec3b kSkin{140, 175, 225};
const cv::Vec3b kHair{35, 45, 70};
const cv::Vec3b kVisor{0, 140, 255};
const cv::Vec3b kPack{40, 80, 30};
const cv::Vec3b kShoe{30, 30, 30};

std::array<cv::Vec3b, 6> uniform(const cv::Vec3b& c) { return {c, c, c, c, c, c}; }

Eigen::Matrix3d rotY(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }

FigurePart box(const Eigen::Vector3d& c, const Eigen::Vector3d& size, const std::array<cv::Vec3b, 6>& faces,
               const Eigen::Matrix3d& R = Eigen::Matrix3d::Identity()) {
  FigurePart p;
  p.center_A = c;
  p.half_extents = 0.5 * size;
  p.R_A_P = R;
  p.face_bgr = faces;
  return p;
}

// A limb hanging from a joint, swung by `angle` about the y axis.
FigurePart limb(const Eigen::Vector3d& joint, double length, double thickness, double angle,
                const std::array<cv::Vec3b, 6>& faces) {
  const Eigen::Matrix3d R = rotY(angle);
  return box(joint + R * Eigen::Vector3d(0, 0, -0.5 * length), Eigen::Vector3d(thickness, thickness, length), faces, R);
}

void addHead(std::vector<FigurePart>& parts, const Eigen::Vector3d& c, bool helmet) {
  std::array<cv::Vec3b, 6> head{kSkin, kHair, kSkin, kSkin, kHair, kSkin};
  if (helmet) head = {cv::Vec3b(30, 200, 60), cv::Vec3b(30, 120, 40), cv::Vec3b(30, 170, 50),
                      cv::Vec3b(30, 170, 50), cv::Vec3b(30, 200, 60), kSkin};
  parts.push_back(box(c, Eigen::Vector3d(0.22, 0.2, 0.25), head));
  parts.push_back(box(c + Eigen::Vector3d(0.14, 0, 0.05), Eigen::Vector3d(0.1, 0.16, 0.04), uniform(kVisor)));
  parts.push_back(box(c + Eigen::Vector3d(0.125, 0, -0.03), Eigen::Vector3d(0.05, 0.05, 0.06), uniform(kVisor)));
}

std::vector<FigurePart> person(double phase) {
  std::vector<FigurePart> parts;
  const double swing = 0.45 * std::sin(phase);
  const std::array<cv::Vec3b, 6> jeans{kJeans, cv::Vec3b(100, 50, 30), kJeans, kJeans, kJeans, kShoe};
  parts.push_back(limb({0, 0.1, 0.9}, 0.88, 0.14, swing, jeans));
  parts.push_back(limb({0, -0.1, 0.9}, 0.88, 0.14, -swing, jeans));
  FigurePart torso = box({0, 0, 1.2}, {0.26, 0.42, 0.6}, {kJerseyFront, kJerseyBack, kJerseySide, kJerseySide,
                                                         kJerseySide, kJerseySide});
  torso.stripes = 2;
  torso.stripe_bgr = kStripe;
  parts.push_back(torso);
  parts.push_back(box({-0.19, 0, 1.25}, {0.12, 0.3, 0.36}, uniform(kPack)));
  const std::array<cv::Vec3b, 6> sleeve{kJerseySide, kJerseyBack, kJerseySide, kJerseySide, kJerseySide, kSkin};
  parts.push_back(limb({0, 0.27, 1.47}, 0.58, 0.1, -0.8 * swing, sleeve));
  parts.push_back(limb({0, -0.27, 1.47}, 0.58, 0.1, 0.8 * swing, sleeve));
  addHead(parts, {0, 0, 1.66}, false);
  return parts;
}

FigurePart disc(const Eigen::Vector3d& c, double radius, const cv::Vec3b& rim, const cv::Vec3b& hub) {
  FigurePart p;
  p.center_A = c;
  p.half_extents = Eigen::Vector3d(radius, 0.02, radius);
  p.disc = true;
  p.face_bgr = uniform(rim);
  p.hub_bgr = hub;
  return p;
}

std::vector<FigurePart> bicycle(double phase) {
  std::vector<FigurePart> parts;
  const cv::Vec3b tyre{25, 25, 25}, hub{150, 150, 150}, frame{60, 170, 40};
  parts.push_back(disc({0.55, 0, 0.35}, 0.35, tyre, hub));
  parts.push_back(disc({-0.55, 0, 0.35}, 0.35, tyre, hub));
  parts.push_back(box({0.0, 0, 0.62}, {0.95, 0.05, 0.06}, uniform(frame)));                   // top tube
  parts.push_back(box({0.22, 0, 0.5}, {0.75, 0.05, 0.06}, uniform(frame), rotY(0.6)));        // down tube
  parts.push_back(box({-0.12, 0, 0.55}, {0.05, 0.05, 0.45}, uniform(frame), rotY(-0.25)));    // seat tube
  parts.push_back(box({0.55, 0, 0.75}, {0.04, 0.5, 0.04}, uniform(cv::Vec3b(40, 40, 40))));   // handlebar
  // Rider, leaning forward; legs pedal with the wheel phase.
  const double pedal = 0.5 * std::sin(phase * 0.5);
  const std::array<cv::Vec3b, 6> legs{kJeans, cv::Vec3b(100, 50, 30), kJeans, kJeans, kJeans, kShoe};
  parts.push_back(limb({-0.15, 0.1, 0.95}, 0.75, 0.13, 0.35 + pedal, legs));
  parts.push_back(limb({-0.15, -0.1, 0.95}, 0.75, 0.13, 0.35 - pedal, legs));
  FigurePart torso = box({0.05, 0, 1.22}, {0.26, 0.42, 0.6},
                         {kJerseyFront, kJerseyBack, kJerseySide, kJerseySide, kJerseySide, kJerseySide}, rotY(0.55));
  torso.stripes = 2;
  torso.stripe_bgr = kStripe;
  parts.push_back(torso);
  const std::array<cv::Vec3b, 6> sleeve{kJerseySide, kJerseyBack, kJerseySide, kJerseySide, kJerseySide, kSkin};
  parts.push_back(limb({0.18, 0.25, 1.42}, 0.6, 0.09, -0.9, sleeve));
  parts.push_back(limb({0.18, -0.25, 1.42}, 0.6, 0.09, -0.9, sleeve));
  addHead(parts, {0.28, 0, 1.6}, true);
  return parts;
}

std::vector<FigurePart> car(double phase) {
  std::vector<FigurePart> parts;
  const cv::Vec3b paint{150, 80, 20}, paint_dark{120, 60, 15}, glass{70, 45, 35}, roof{170, 95, 30};
  FigurePart body = box({0, 0, 0.55}, {4.2, 1.8, 0.8}, {cv::Vec3b(200, 200, 200), paint_dark, paint, paint, paint, paint_dark});
  body.stripes = 1;
  body.stripe_bgr = kStripe;
  parts.push_back(body);
  parts.push_back(box({-0.25, 0, 1.25}, {2.2, 1.6, 0.6}, {glass, glass, glass, glass, roof, glass}));
  // Headlights (front, +x) and tail lights (back).
  for (double y : {0.6, -0.6}) {
    parts.push_back(box({2.11, y, 0.7}, {0.04, 0.35, 0.15}, uniform(cv::Vec3b(160, 250, 255))));
    parts.push_back(box({-2.11, y, 0.75}, {0.04, 0.35, 0.15}, uniform(cv::Vec3b(20, 20, 230))));
  }
  parts.push_back(box({1.7, 0, 0.98}, {0.7, 1.7, 0.05}, uniform(cv::Vec3b(0, 140, 255))));  // orange bonnet band
  const cv::Vec3b tyre{25, 25, 25};
  const cv::Vec3b hub = (std::fmod(phase, 2 * M_PI) < M_PI) ? cv::Vec3b(170, 170, 170) : cv::Vec3b(130, 130, 130);
  for (double x : {1.3, -1.3})
    for (double y : {0.91, -0.91}) parts.push_back(disc({x, y, 0.33}, 0.33, tyre, hub));
  return parts;
}

}  // namespace

std::vector<FigurePart> buildFigure(ActorKind kind, double phase) {
  switch (kind) {
    case ActorKind::kPerson: return person(phase);
    case ActorKind::kBicycle: return bicycle(phase);
    case ActorKind::kCar: return car(phase);
  }
  return {};
}

}  // namespace cinepilot::sim::detail
