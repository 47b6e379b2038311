#pragma once
// Private: the actor as a set of coloured 3-D parts in its own frame A (x forward, y left,
// z up, origin on the ground under the actor's centre), for the camera simulator.

#include <array>
#include <memory>
#include <string>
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

// ---- Photo billboards ------------------------------------------------------------------------

/// Which side of the object a cut-out shows, named by the image-space heading it is seen at
/// (CameraTruth::heading_image_rad): back 0, front pi, left +pi/2 (it moves to the image's
/// left), right -pi/2.
enum class BillboardView { kBack, kFront, kLeft, kRight };

/// One cut-out of a real photograph (tools/sim_assets/prepare_actor_assets.py).
struct BillboardImage {
  ActorKind kind = ActorKind::kPerson;
  BillboardView view = BillboardView::kLeft;
  double height_m = 1.75;  ///< real height of the cut-out's top edge above its bottom edge
  double aspect = 0.5;     ///< width / height of the cut-out
  /// Where a rider sits on a bicycle cut-out, as a fraction of its width from the left edge
  /// (the saddle); 0.5 for other cut-outs.
  double anchor_x = 0.5;
  std::string file;
  /// BGRA with colour premultiplied by alpha, halved per level (level 0 = the file), so that a
  /// billboard far away is drawn from a level near its size on screen (no aliasing).
  std::vector<cv::Mat> levels;
};

/// One billboard to draw: the cut-out, mirrored or not, `width_m` x `height_m` in a vertical
/// plane facing the camera, its centre `offset_m` along the plane's image-right axis from the
/// actor's ground point.
struct BillboardLayer {
  const BillboardImage* image = nullptr;
  bool mirror = false;
  double width_m = 0, height_m = 0, offset_m = 0;
};

/// The cut-outs of a directory with an `actors.txt` manifest (lines `kind view height_m file
/// [anchor_x]`, `#` comments). Immutable after loading; shared between camera simulators.
class ActorBillboards {
 public:
  /// Loads all cut-outs or throws std::runtime_error naming the problem (missing manifest,
  /// bad line, unreadable image, image without alpha).
  static std::shared_ptr<const ActorBillboards> load(const std::string& dir);

  /// Whether there is at least one cut-out for `kind` (else the procedural figure is drawn).
  bool has(ActorKind kind) const;
  /// Layers, back to front, for an actor of `kind` seen at `view_heading_rad` (the heading
  /// relative to the bearing from the camera: 0 = moving away). `variant` picks among several
  /// cut-outs of the same view. Empty when there is no cut-out for the kind.
  std::vector<BillboardLayer> layers(ActorKind kind, double view_heading_rad,
                                     unsigned variant) const;
  std::size_t size() const { return images_.size(); }

 private:
  std::vector<BillboardImage> images_;
};

}  // namespace cinepilot::sim::detail
