#pragma once
/// @file
/// Renders the gimbal camera's view of the World and the actor, with the truth the report and
/// the simulated detector need (box, visibility, image-space heading).

#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/sim/actor_simulator.hpp"
#include "cinepilot/sim/world.hpp"

namespace cinepilot::sim {

namespace detail {
class ActorBillboards;
}

/// Truth for one camera frame.
struct CameraTruth {
  /// Bounding box [px] of the actor figure, clipped to the image; empty when the actor is
  /// behind the camera or entirely off-screen (occlusion does not empty it: see below).
  std::optional<cv::Rect2d> box_px;
  /// Pixel of the actor's centre point (ActorState::position_W), when in front of the camera.
  std::optional<Eigen::Vector2d> centre_px;
  /// The segment from the camera centre to the actor's centre touches no World solid (ground
  /// included): the report's `occluded_fraction` counts frames where this is false.
  bool line_of_sight_clear = false;
  /// Share of 5 body points (feet, centre, chest, head) with a clear line of sight.
  double visible_fraction = 0;
  /// True when box_px is set and the line of sight is clear (what a detector could see).
  bool detectable = false;
  /// wrapAngle(psi_actor_W - psi_camera_W), psi_camera_W = yaw of the optical axis in W
  /// (of the image-up axis when the camera looks straight down). 0: the actor moves away
  /// from the camera (we see its back); pi: it faces the camera; +pi/2: it moves to the left
  /// of the image.
  double heading_image_rad = 0;
  double camera_yaw_rad = 0;  ///< psi_camera_W
  double distance_m = 0;      ///< camera centre to actor centre
};

struct CameraFrame {
  double timestamp = 0;
  cv::Mat bgr;  ///< CV_8UC3, width x height of the camera model
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  CameraTruth truth;
};

/// One crop for heading-network datasets (see `CameraSimulator::renderActorCrop`).
struct ActorCrop {
  cv::Mat bgr;                   ///< size_px x size_px
  double heading_image_rad = 0;  ///< label: image-space heading as defined in CameraTruth
  cv::Rect2d box_px;             ///< the actor's box inside the crop
};

/// Rasterising renderer (no per-pixel ray casting): per-pixel sky and ground (2 m checker
/// plus 0.5 m noise tiles, fading with distance and haze), then obstacles and the actor drawn
/// far to near (painter's order by each object's nearest-surface distance), clipped at a near
/// plane. The actor is drawn as billboards cut from real photographs (Config::photo_actor,
/// see docs/sim.md) so that a real COCO detector recognises it, or, when those cut-outs are
/// not installed, as a procedural figure of shaded boxes (faces sorted among themselves).
/// Trunks/poles are 12-sided prisms, spheres their silhouette disc with a highlight, boxes
/// their visible faces, wires anti-aliased lines at least 1 px wide. The pinhole model is
/// used; a CameraModel with non-zero distortion is rejected (std::invalid_argument).
/// Painter's order can misorder intersecting objects; the truth flags come from exact
/// geometry, not from the picture.
///
/// Holds a reference to the World, which must outlive it. Not thread-safe (scratch buffers).
class CameraSimulator {
 public:
  struct Config {
    double max_draw_distance_m = 250;  ///< objects farther than this are not drawn
    double near_plane_m = 0.1;
    /// Ground: a procedural meadow texture (grass patches, tufts, bare earth; 64 m tile,
    /// mip-mapped) when true, else the 2 m checker of two greens with 0.5 m noise tiles. Off by
    /// default: with the meadow the vision chain lost the actor of the default scenario at 29 s
    /// with --detector dnn (tracked 72 % of a 40 s run, with the checker 99 %), see docs/sim.md.
    bool grass_texture = false;
    double checker_m = 2.0;                                    ///< ground checker square side
    double haze_distance_m = 220;                              ///< e-folding distance of the haze
    Eigen::Vector3d sun_W = Eigen::Vector3d(0.45, 0.3, 0.84);  ///< towards the sun
    double pixel_noise = 2.0;  ///< std-dev of additive per-pixel noise [grey levels]; 0 = off
    std::uint64_t seed = 5;    ///< pixel noise seed
    int ground_subsample = 2;  ///< sky/ground drawn at 1/n resolution, then upscaled
    /// Draw the actor as billboards cut from real photos (written by
    /// tools/sim_assets/prepare_actor_assets.py, which tools/setup.sh runs). When the directory
    /// holds no usable cut-outs the procedural figure is drawn and a warning says why.
    bool photo_actor = true;
    /// Where the cut-outs and their `actors.txt` are; relative paths are relative to the
    /// working directory (like the detector model's default path).
    std::string actor_assets_dir = "models/sim_assets";
    unsigned actor_variant = 0;  ///< which cut-out among several showing the same side
  };

  CameraSimulator(const CameraModel& model, const World& world)
      : CameraSimulator(model, world, Config{}) {}
  CameraSimulator(const CameraModel& model, const World& world, const Config& config);

  /// Renders the frame seen from T_W_C (the camera's optical frame C in W, e.g.
  /// `cameraPose(bodyPose(p, yaw), gimbal)`) with the actor in `actor` state, and its truth.
  /// A non-finite pose gives a grey frame and empty truth.
  CameraFrame render(const Eigen::Isometry3d& T_W_C, const ActorState& actor, ActorKind kind,
                     double timestamp);

  /// Same, into a caller-owned image (re-used when it has the right size and type).
  void render(const Eigen::Isometry3d& T_W_C, const ActorState& actor, ActorKind kind, cv::Mat& bgr,
              CameraTruth* truth);

  /// Truth only (no pixels): the box, visibility and heading of `render`.
  CameraTruth computeTruth(const Eigen::Isometry3d& T_W_C, const ActorState& actor,
                           ActorKind kind) const;

  const CameraModel& model() const { return model_; }

  /// True when an actor of `kind` is drawn from photo cut-outs (else the procedural figure).
  bool rendersPhotos(ActorKind kind) const;
  /// Why the photo cut-outs are not used ("" when they are, or when photo_actor is off).
  const std::string& photoStatus() const { return photo_status_; }

  /// Image-space heading and camera yaw for a camera orientation (see CameraTruth).
  static double cameraYaw(const Eigen::Matrix3d& R_W_C);

  /// A camera pose at `eye_W` looking at `target_W`, image x level (no roll).
  static Eigen::Isometry3d lookAt(const Eigen::Vector3d& eye_W, const Eigen::Vector3d& target_W);

  /// Renders one square crop of an actor for heading-network training. The actor stands at
  /// the origin of `background` (nullptr: an empty field) with a random gait phase; the camera
  /// is `distance_m` from the actor's centre at `elevation_rad` above the horizon, looking at
  /// it, so that the label equals `heading_image_rad`. The crop is the actor's box made square,
  /// enlarged by 15-35% and shifted by up to 10% of its side (random), resized to size_px.
  /// @pre distance_m > 1, size_px >= 8.
  static ActorCrop renderActorCrop(ActorKind kind, double heading_image_rad, double elevation_rad,
                                   double distance_m, int size_px, std::mt19937_64& rng,
                                   const World* background = nullptr);

 private:
  void drawGround(const Eigen::Isometry3d& T_W_C, cv::Mat& bgr);

  CameraModel model_;
  const World& world_;
  Config config_;
  std::mt19937_64 rng_;
  cv::Mat noise_;                                              // pixel noise texture
  cv::Mat ground_small_;                                       // scratch
  std::shared_ptr<const detail::ActorBillboards> billboards_;  // null: procedural figure
  std::string photo_status_;
  cv::Mat warp_scratch_, shadow_scratch_;
};

}  // namespace cinepilot::sim
