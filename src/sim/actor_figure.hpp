#pragma once
// Private: the actor as a set of coloured 3-D parts in its own frame A (x forward, y left,
// z up, origin on the ground under the actor's centre), for the camera simulator.

#include <array>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "cinepilot/sim/scenario.hpp"

namespace cinepilot::sim::detail {

/// An oriented box (or a disc when `disc` is set: radius half_extents.x(), normal along the
/// part's y axis) with one colour per face: +x, -x, +y, -y, +z, -z (BGR).
struct FigurePart {
  Eigen::Vector3d center_A = Eigen::Vector3d::Zero();
  Eigen::Vector3d half_extents = Eigen::Vector3d::Constant(0.1);
  Eigen::Matrix3d R_A_P = Eigen::Matrix3d::Identity();
  std::array<cv::Vec3b, 6> face_bgr{};
  /// Horizontal stripes (count, colour) painted over the +x, +y and -y faces.
  int stripes = 0;
  cv::Vec3b stripe_bgr{255, 255, 255};
  bool disc = false;
  cv::Vec3b hub_bgr{128, 128, 128};  ///< inner disc colour (discs only)
};

/// The parts of an actor for a gait phase (legs/pedals/wheels animate with it).
std::vector<FigurePart> buildFigure(ActorKind kind, double gait_phase_rad);

}  // namespace cinepilot::sim::detail
