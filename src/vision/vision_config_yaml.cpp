// The field list of VisionConfig and the loader of the `vision:` section (yaml-cpp stays in
// this file and core's generic reader).
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "cinepilot/core/config_fields.hpp"

#include "cinepilot/vision/actor_localizer.hpp"

namespace cinepilot::vision {
namespace {

constexpr double kDeg = M_PI / 180.0;

// A COCO class from a name, an id (0..79) or "any" (-1, when `allow_any`).
int classFromName(const std::string& s, bool allow_any) {
  if (allow_any && s == "any") return -1;
  for (int c = 0; c < 80; ++c)
    if (cocoClassName(c) == s) return c;
  char* end = nullptr;
  const long id = std::strtol(s.c_str(), &end, 10);
  if (!s.empty() && *end == '\0' && id >= 0 && id < 80) return int(id);
  throw std::invalid_argument(std::string(allow_any ? "any, " : "") +
                              "a COCO class name (person, bicycle, car, ...) or an id in [0, 79]");
}

std::string className(int c) { return c < 0 ? "any" : cocoClassName(c); }

}  // namespace

const config::Fields<VisionConfig>& visionConfigFields() {
  using config::closed;
  using config::leftOpen;
  using config::Range;
  using V = VisionConfig;
  // An angle is accepted in radians (`*_rad`) and in degrees (`*_deg`); both set one member.
  static const config::Fields<VisionConfig> fields = [] {
    config::Fields<VisionConfig> f;
    const auto angle = [&f](const std::string& key_rad, auto ref, Range rad_range,
                            const std::string& doc) {
      std::string key_deg = key_rad;
      key_deg.replace(key_deg.rfind("_rad"), 4, "_deg");
      const Range deg{rad_range.lo / kDeg, rad_range.hi / kDeg, rad_range.lo_open,
                      rad_range.hi_open};
      f.number(key_rad, ref, "rad", rad_range, doc)
          .number(key_deg, ref, "deg", deg, doc, kDeg)
          .aliasOf(key_rad);
    };
    f.section("detector", "the actor detector");
    f.choice(
         "detector.type", [](V & c) -> auto& { return c.detector.type; },
         std::vector<std::pair<std::string, std::string>>{
             {"nanodet", "nanodet"}, {"centernet", "centernet"}, {"hog", "hog"}},
         "detector network")
        .text(
            "detector.model_path", [](V & c) -> auto& { return c.detector.dnn.model_path; },
            "NanoDet ONNX model")
        .number(
            "detector.input_size_px", [](V & c) -> auto& { return c.detector.dnn.input_size_px; },
            "px", closed(32, 4096), "square network input")
        .number(
            "detector.score_threshold",
            [](V & c) -> auto& { return c.detector.dnn.score_threshold; }, "", closed(0, 1),
            "detections below are dropped")
        .number(
            "detector.nms_iou_threshold",
            [](V & c) -> auto& { return c.detector.dnn.nms_iou_threshold; }, "", closed(0, 1),
            "non-maximum suppression overlap")
        .number(
            "detector.max_detections", [](V & c) -> auto& { return c.detector.dnn.max_detections; },
            "", closed(0, 10000), "most detections per frame")
        .names(
            "detector.classes", 0, 80, {}, "COCO classes kept (names or ids; empty keeps all 80)",
            [](const V& c) {
              std::vector<std::string> out;
              for (int id : c.detector.dnn.class_ids) out.push_back(className(id));
              return out;
            },
            [](V& c, const std::vector<std::string>& names) {
              std::vector<int> ids;
              for (const std::string& n : names) ids.push_back(classFromName(n, false));
              c.detector.dnn.class_ids = ids;
              c.detector.centernet.class_ids = ids;
            })
        .flag(
            "detector.allow_hog_fallback",
            [](V & c) -> auto& { return c.detector.allow_hog_fallback; },
            "no model: fall back to OpenCV's HOG people detector")
        .section("detector.centernet", "MobileNetV3-CenterNet (type: centernet)")
        .text(
            "detector.centernet.model_path",
            [](V & c) -> auto& { return c.detector.centernet.model_path; }, "CenterNet ONNX model")
        .number(
            "detector.centernet.score_threshold",
            [](V & c) -> auto& { return c.detector.centernet.score_threshold; }, "", closed(0, 1),
            "detections below are dropped")
        .number(
            "detector.centernet.nms_iou_threshold",
            [](V & c) -> auto& { return c.detector.centernet.nms_iou_threshold; }, "", closed(0, 1),
            "non-maximum suppression overlap")
        .number(
            "detector.centernet.max_detections",
            [](V & c) -> auto& { return c.detector.centernet.max_detections; }, "",
            closed(0, 10000), "most detections per frame")
        .section("detector.hog", "OpenCV's HOG people detector (type: hog)")
        .number(
            "detector.hog.upscale", [](V & c) -> auto& { return c.detector.hog.upscale; }, "",
            closed(1, 4), "image up-scaling before detection")
        .number(
            "detector.hog.hit_threshold",
            [](V & c) -> auto& { return c.detector.hog.hit_threshold; }, "", closed(-100, 100),
            "SVM margin threshold")
        .number(
            "detector.hog.score_threshold",
            [](V & c) -> auto& { return c.detector.hog.score_threshold; }, "", closed(0, 1),
            "detections below are dropped")
        .number(
            "detector.hog.nms_iou_threshold",
            [](V & c) -> auto& { return c.detector.hog.nms_iou_threshold; }, "", closed(0, 1),
            "non-maximum suppression overlap");

    f.section("tracker", "the box tracker between detections");
    f.choice(
        "tracker.backend", [](V & c) -> auto& { return c.localizer.tracker.backend; },
        std::vector<std::pair<std::string, std::string>>{
            {"csrt", "csrt"}, {"kcf", "kcf"}, {"none", "none"}},
        "tracker (none: the detector every frame)");
    const auto t = [](auto member) {
      return [member](V & c) -> auto& { return c.localizer.tracker.*member; };
    };
    using T = TrackerConfig;
    f.number("tracker.min_template_px", t(&T::min_template_px), "px", leftOpen(0, 1024),
             "kcf: up-scale so the box's short side is at least this")
        .number("tracker.max_upscale", t(&T::max_upscale), "", closed(1, 16),
                "largest up-scaling factor")
        .number("tracker.search_window_scale", t(&T::search_window_scale), "", closed(3, 20),
                "search window in box sizes")
        .number("tracker.kcf_detect_threshold", t(&T::kcf_detect_threshold), "", closed(0, 1),
                "KCF peak response below which it reports failure")
        .number("tracker.csrt_template_size_px", t(&T::csrt_template_size_px), "px",
                closed(16, 1024), "CSRT template size")
        .number("tracker.csrt_max_grid_cells", t(&T::csrt_max_grid_cells), "", closed(8, 200),
                "cap on CSRT's feature grid side")
        .number("tracker.csrt_number_of_scales", t(&T::csrt_number_of_scales), "", closed(1, 100),
                "CSRT scale-filter scales")
        .number("tracker.csrt_scale_step", t(&T::csrt_scale_step), "", Range{1, 2, true, false},
                "ratio between CSRT scales")
        .flag("tracker.csrt_use_segmentation", t(&T::csrt_use_segmentation),
              "CSRT colour-histogram mask")
        .number("tracker.csrt_min_area_px2", t(&T::csrt_min_area_px2), "px^2", closed(0, 1e8),
                "csrt: up-scale boxes smaller than this (0: never)")
        .number("tracker.csrt_min_window_px", t(&T::csrt_min_window_px), "px", leftOpen(0, 4096),
                "smallest CSRT search window")
        .number("tracker.detect_every_n_frames", t(&T::detect_every_n_frames), "", closed(1, 1000),
                "run the detector at least every N frames")
        .flag("tracker.detect_every_frame_while_lost", t(&T::detect_every_frame_while_lost),
              "detector on every frame while the target is lost")
        .number("tracker.min_association_iou", t(&T::min_association_iou), "", closed(0, 1),
                "detection <-> tracked box association gate")
        .number("tracker.reacquire_distance_diagonals", t(&T::reacquire_distance_diagonals), "",
                closed(0, 100), "re-acquisition gate in box diagonals")
        .number("tracker.reacquire_gate_growth_per_s", t(&T::reacquire_gate_growth_per_s), "1/s",
                closed(0, 1000), "gate growth in box diagonals per second lost")
        .number("tracker.reacquire_max_size_ratio", t(&T::reacquire_max_size_ratio), "",
                closed(1, 100), "largest size change of a re-acquired box")
        .number("tracker.reacquire_min_appearance", t(&T::reacquire_min_appearance), "",
                closed(-1, 1), "colour-thumbnail correlation a re-acquired box needs")
        .number("tracker.track_min_appearance", t(&T::track_min_appearance), "", closed(-1, 1),
                "below it the tracker's own box is distrusted")
        .number("tracker.appearance_learning_rate", t(&T::appearance_learning_rate), "",
                closed(0, 1), "thumbnail update per trusted frame")
        .number("tracker.reinit_on_detection_iou", t(&T::reinit_on_detection_iou), "", closed(0, 2),
                "re-initialise on a confirming detection above this IoU (> 1: never)")
        .number("tracker.lost_timeout_s", t(&T::lost_timeout_s), "s", leftOpen(0, 3600),
                "lost this long: the target is dropped")
        .number("tracker.max_unconfirmed_detections", t(&T::max_unconfirmed_detections), "",
                closed(1, 1000), "detections before a new target is confirmed")
        .custom(
            [] {
              config::FieldInfo i;
              i.key = "tracker.target_class";
              i.kind = config::Kind::kString;
              i.doc = "COCO class to acquire: any, a name or an id in [0, 79]";
              return i;
            }(),
            [](const V& c) -> config::Value { return className(c.localizer.tracker.target_class); },
            [](V& c, const config::Value& v) {
              c.localizer.tracker.target_class = classFromName(std::get<std::string>(v), true);
            })
        .number("tracker.switch_after_unconfirmed_detections",
                t(&T::switch_after_unconfirmed_detections), "", closed(0, 1000),
                "unconfirmed runs after which a contradicting detection is a rival anyway")
        .number("tracker.min_target_height_px", t(&T::min_target_height_px), "px", closed(0, 10000),
                "smaller detections are not acquired")
        .flag("tracker.roi_detection", t(&T::roi_detection),
              "detector on a crop around the forecast while a target is held")
        .number("tracker.roi_min_px", t(&T::roi_min_px), "px", closed(32, 4096),
                "smallest detection crop")
        .number("tracker.roi_box_multiple", t(&T::roi_box_multiple), "", closed(1, 100),
                "detection crop in box sizes")
        .flag("tracker.confirm_by_containment", t(&T::confirm_by_containment),
              "a detection centred inside the tracked box confirms it (wrong size)")
        .number("tracker.resize_below_iou", t(&T::resize_below_iou), "", closed(0, 1),
                "confirmations below this IoU count towards re-sizing the box")
        .number("tracker.resize_min_scale_ratio", t(&T::resize_min_scale_ratio), "", closed(1, 100),
                "... if the detection's size differs by this linear factor")
        .number("tracker.resize_after_detections", t(&T::resize_after_detections), "",
                closed(1, 1000), "that many in a row: re-initialise on the detection's box")
        .number("tracker.max_unconfirmed_s", t(&T::max_unconfirmed_s), "s", closed(0, 3600),
                "tracker box not confirmed by a detection this long: lost (0: never)")
        .flag("tracker.learn_appearance_only_when_confirmed",
              t(&T::learn_appearance_only_when_confirmed),
              "learn the thumbnail only on frames a detection confirmed")
        .number("tracker.acquire_confirmations", t(&T::acquire_confirmations), "", closed(1, 1000),
                "detector runs in a row that must see a new, unforecast target")
        .number("tracker.reacquire_gate_sigmas", t(&T::reacquire_gate_sigmas), "", leftOpen(0, 100),
                "re-acquisition gate in forecast sigmas (image)");

    f.section("ground", "ray-casting the box to the ground");
    f.number(
         "ground.ground_z_m", [](V & c) -> auto& { return c.localizer.ground.ground_z_m; }, "m",
         closed(-1e4, 1e4), "ground height in W")
        .number(
            "ground.max_range_m", [](V & c) -> auto& { return c.localizer.ground.max_range_m; },
            "m", leftOpen(0, 10000), "longest ray");
    angle(
        "ground.min_depression_rad",
        [](V & c) -> auto& { return c.localizer.ground.min_depression_rad; },
        Range{0, M_PI / 2, false, true}, "rays flatter than this are not cast");
    f.number(
        "ground.march_step_m", [](V & c) -> auto& { return c.localizer.ground.march_step_m; }, "m",
        leftOpen(0, 100), "ray-march step");

    f.section("filter", "the actor's Kalman filter");
    f.custom(
        [] {
          config::FieldInfo i;
          i.key = "filter.model";
          i.kind = config::Kind::kChoice;
          i.choices = {"auto", "cv", "ctrv"};
          i.doc = "motion model: auto (CV people, CTRV vehicles), cv or ctrv";
          return i;
        }(),
        [](const V& c) -> config::Value {
          if (c.localizer.auto_motion_model) return std::string("auto");
          return std::string(c.localizer.filter.model == MotionModel::kCtrv ? "ctrv" : "cv");
        },
        [](V& c, const config::Value& v) {
          const std::string& m = std::get<std::string>(v);
          c.localizer.auto_motion_model = m == "auto";
          if (m == "cv") c.localizer.filter.model = MotionModel::kConstantVelocity;
          if (m == "ctrv") c.localizer.filter.model = MotionModel::kCtrv;
        });
    const auto k = [](auto member) {
      return [member](V & c) -> auto& { return c.localizer.filter.*member; };
    };
    using F = ActorFilterConfig;
    f.number("filter.cv_accel_sigma_mps2", k(&F::cv_accel_sigma_mps2), "m/s^2", leftOpen(0, 100),
             "CV process noise")
        .number("filter.ctrv_accel_sigma_mps2", k(&F::ctrv_accel_sigma_mps2), "m/s^2",
                leftOpen(0, 100), "CTRV acceleration noise")
        .number("filter.ctrv_yaw_accel_sigma_radps2", k(&F::ctrv_yaw_accel_sigma_radps2), "rad/s^2",
                leftOpen(0, 100), "CTRV yaw acceleration noise")
        .number("filter.init_speed_sigma_mps", k(&F::init_speed_sigma_mps), "m/s", leftOpen(0, 100),
                "initial speed uncertainty");
    angle("filter.init_yaw_sigma_rad", k(&F::init_yaw_sigma_rad), leftOpen(0, 2 * M_PI),
          "initial heading uncertainty");
    f.number("filter.init_yaw_rate_sigma_radps", k(&F::init_yaw_rate_sigma_radps), "rad/s",
             leftOpen(0, 100), "initial yaw rate uncertainty")
        .number("filter.meas_base_sigma_m", k(&F::meas_base_sigma_m), "m", leftOpen(0, 100),
                "measurement noise floor")
        .number("filter.meas_pixel_sigma_px", k(&F::meas_pixel_sigma_px), "px", closed(0, 1000),
                "box pixel noise propagated to the ground")
        .number("filter.meas_max_sigma_m", k(&F::meas_max_sigma_m), "m", leftOpen(0, 1000),
                "largest measurement noise")
        .number("filter.heading_random_walk_radps", k(&F::heading_random_walk_radps), "rad/s",
                closed(0, 100), "heading process noise")
        .number("filter.gate_chi2", k(&F::gate_chi2), "", leftOpen(0, 1e6),
                "Mahalanobis gate of a measurement")
        .number("filter.reset_after_s", k(&F::reset_after_s), "s", leftOpen(0, 3600),
                "no measurement this long: the filter restarts")
        .number("filter.coast_hold_s", k(&F::coast_hold_s), "s", closed(0, 3600),
                "no measurement this long: the unobserved actor's velocity starts to decay")
        .number("filter.coast_velocity_tau_s", k(&F::coast_velocity_tau_s), "s", closed(0, 3600),
                "time constant of that decay (0 = off: constant velocity while lost)")
        .number("filter.gate_max_rejections", k(&F::gate_max_rejections), "", closed(1, 1000),
                "gated out this many times in a row: re-anchor on the next measurement")
        .number("filter.heading_hold_below_mps", k(&F::heading_hold_below_mps), "m/s",
                closed(0, 100), "CTRV: slower than this, the last moving heading is held")
        .number(
            "filter.person_centre_height_m",
            [](V & c) -> auto& { return c.localizer.person_centre_height_m; }, "m", closed(0, 10),
            "forecast z above the ground for people")
        .number(
            "filter.vehicle_centre_height_m",
            [](V & c) -> auto& { return c.localizer.vehicle_centre_height_m; }, "m", closed(0, 10),
            "forecast z above the ground for vehicles")
        .number(
            "reacquire_reach_fraction",
            [](V & c) -> auto& { return c.localizer.reacquire_reach_fraction; }, "", closed(0, 10),
            "re-acquisition gate grows by this share of the distance travelled while unseen")
        .number(
            "measurement_max_unconfirmed_s",
            [](V & c) -> auto& { return c.localizer.measurement_max_unconfirmed_s; }, "s",
            closed(0, 3600),
            "a tracked box no detection confirmed for longer is not used by the filter and the "
            "gimbal (0 = off)")
        .number(
            "measurement_border_px",
            [](V & c) -> auto& { return c.localizer.measurement_border_px; }, "px", closed(0, 1000),
            "a tracked box this close to the image's left, right or bottom edge steers the "
            "gimbal but is not used by the filter (0 = off)")
        .flag(
            "measure_confirming_detection",
            [](V & c) -> auto& { return c.localizer.measure_confirming_detection; },
            "the filter measures the confirming detection's box, not the tracker's, when one "
            "confirmed it this frame");

    f.section("heading", "the actor's heading estimators");
    f.number(
        "heading.velocity_min_speed_mps",
        [](V & c) -> auto& { return c.localizer.velocity_heading.min_speed_mps; }, "m/s",
        closed(0, 100), "slower actors give no velocity heading");
    angle(
        "heading.velocity_min_sigma_rad",
        [](V & c) -> auto& { return c.localizer.velocity_heading.min_sigma_rad; },
        leftOpen(0, 2 * M_PI), "floor of the velocity heading's uncertainty");
    f.flag(
         "heading.cnn", [](V & c) -> auto& { return c.localizer.use_cnn_heading; },
         "the trained heading network")
        .text(
            "heading.cnn_model_path",
            [](V & c) -> auto& { return c.localizer.cnn_heading.model_path; },
            "heading network ONNX model")
        .number(
            "heading.cnn_input_size_px",
            [](V & c) -> auto& { return c.localizer.cnn_heading.input_size_px; }, "px",
            closed(8, 1024), "square crop side fed to the network")
        .number(
            "heading.cnn_context", [](V & c) -> auto& { return c.localizer.cnn_heading.context; },
            "", closed(1, 10), "crop size in box sizes");
    angle(
        "heading.cnn_sigma_rad", [](V & c) -> auto& { return c.localizer.cnn_heading.sigma_rad; },
        leftOpen(0, 2 * M_PI), "uncertainty of a network heading");
    f.number(
        "heading.cnn_min_box_height_px",
        [](V & c) -> auto& { return c.localizer.cnn_heading.min_box_height_px; }, "px",
        closed(0, 10000), "smaller boxes get no network heading");

    f.section("gimbal", "the gimbal's PD controller");
    const auto g = [](auto member) {
      return [member](V & c) -> auto& { return c.localizer.gimbal.*member; };
    };
    using G = GimbalControllerConfig;
    f.number("gimbal.desired_u", g(&G::desired_u), "", closed(0, 1),
             "actor's screen position, share of the width")
        .number("gimbal.desired_v", g(&G::desired_v), "", closed(0, 1),
                "actor's screen position, share of the height")
        .number("gimbal.kp_per_s", g(&G::kp_per_s), "1/s", closed(0, 1000), "proportional gain")
        .number("gimbal.kd", g(&G::kd), "", closed(0, 100), "derivative gain")
        .number("gimbal.max_rate_radps", g(&G::max_rate_radps), "rad/s", leftOpen(0, 60),
                "rate limit")
        .number("gimbal.max_rate_degps", g(&G::max_rate_radps), "deg/s", leftOpen(0, 60 / kDeg),
                "rate limit", kDeg)
        .aliasOf("gimbal.max_rate_radps")
        .number("gimbal.max_accel_radps2", g(&G::max_accel_radps2), "rad/s^2", leftOpen(0, 1000),
                "acceleration limit");
    angle("gimbal.min_pitch_rad", g(&G::min_pitch_rad), closed(-M_PI, M_PI),
          "lowest pitch (below gimbal.max_pitch_rad)");
    angle("gimbal.max_pitch_rad", g(&G::max_pitch_rad), closed(-M_PI, M_PI), "highest pitch");
    angle("gimbal.deadband_rad", g(&G::deadband_rad), closed(0, 1), "no correction inside this");
    f.number("gimbal.search_after_s", g(&G::search_after_s), "s", closed(0, 3600),
             "actor lost this long: the camera sweeps around the estimate");
    angle("gimbal.search_amplitude_rad", g(&G::search_amplitude_rad), closed(0, M_PI),
          "half-width of that yaw sweep (0 = off: stare at the estimate)");
    f.number("gimbal.search_period_s", g(&G::search_period_s), "s", leftOpen(0, 3600),
             "period of the sweep")
        .number("gimbal.search_min_range_m", g(&G::search_min_range_m), "m", closed(0, 10000),
                "the sweep looks at the ground at least this far away");
    return f;
  }();
  return fields;
}

std::optional<std::string> validateVisionConfig(const VisionConfig& c) {
  if (auto e = visionConfigFields().check(c, "vision")) return e;
  const GimbalControllerConfig& g = c.localizer.gimbal;
  if (!(g.min_pitch_rad < g.max_pitch_rad)) {
    return "vision.gimbal.min_pitch_rad = " + config::formatValue(g.min_pitch_rad) +
           ": must be below vision.gimbal.max_pitch_rad = " + config::formatValue(g.max_pitch_rad);
  }
  return std::nullopt;
}

namespace {

VisionConfig parseNode(const YAML::Node& doc, const VisionConfig& base) {
  VisionConfig cfg = base;
  YAML::Node root = doc;
  if (doc && doc.IsMap() && doc["vision"]) {
    root = doc["vision"];
  } else if (doc && doc.IsMap()) {
    // No `vision` key: a stand-alone vision file if it has vision sections, else defaults.
    bool any = false;
    for (const char* k : {"detector", "tracker", "ground", "filter", "heading", "gimbal"}) {
      any = any || static_cast<bool>(doc[k]);
    }
    if (!any) return cfg;
  }
  if (!root || root.IsNull()) return cfg;
  visionConfigFields().read(root, "vision", cfg);
  if (auto e = validateVisionConfig(cfg)) throw std::invalid_argument(*e);
  return cfg;
}

}  // namespace

VisionConfig parseVisionConfig(const std::string& yaml_text, const VisionConfig& base) {
  YAML::Node doc;
  try {
    doc = config::loadYamlDocument(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(std::string("vision: malformed YAML: ") + e.what());
  }
  return parseNode(doc, base);
}

VisionConfig loadVisionConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": cannot read");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return parseVisionConfig(ss.str());
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
}

}  // namespace cinepilot::vision
