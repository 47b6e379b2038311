#include "cinepilot/vision/tracker.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <opencv2/imgproc.hpp>
#include <opencv2/tracking.hpp>

#include "cinepilot/vision/dnn_detector.hpp"

namespace cinepilot::vision {

namespace {
double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void validate(const TrackerConfig& c) {
  if (c.backend != "kcf" && c.backend != "csrt" && c.backend != "none") {
    throw std::invalid_argument("tracker.backend must be kcf, csrt or none, got '" + c.backend +
                                "'");
  }
  if (!(c.min_template_px > 0)) throw std::invalid_argument("tracker.min_template_px must be > 0");
  if (!(c.max_upscale >= 1)) throw std::invalid_argument("tracker.max_upscale must be >= 1");
  if (!(c.search_window_scale >= 3)) {
    throw std::invalid_argument("tracker.search_window_scale must be >= 3");
  }
  if (c.detect_every_n_frames < 1) {
    throw std::invalid_argument("tracker.detect_every_n_frames must be >= 1");
  }
  if (!(c.min_association_iou >= 0 && c.min_association_iou <= 1)) {
    throw std::invalid_argument("tracker.min_association_iou must be in [0, 1]");
  }
  if (!(c.lost_timeout_s > 0)) throw std::invalid_argument("tracker.lost_timeout_s must be > 0");
  if (c.acquire_confirmations < 1) {
    throw std::invalid_argument("tracker.acquire_confirmations must be >= 1");
  }
  if (c.switch_after_unconfirmed_detections < 0) {
    throw std::invalid_argument("tracker.switch_after_unconfirmed_detections must be >= 0");
  }
  if (c.max_unconfirmed_detections < 1) {
    throw std::invalid_argument("tracker.max_unconfirmed_detections must be >= 1");
  }
  if (!(c.csrt_template_size_px >= 16)) {
    throw std::invalid_argument("tracker.csrt_template_size_px must be >= 16");
  }
  if (c.csrt_number_of_scales < 1) {
    throw std::invalid_argument("tracker.csrt_number_of_scales must be >= 1");
  }
  if (!(c.csrt_scale_step > 1)) throw std::invalid_argument("tracker.csrt_scale_step must be > 1");
  if (!(c.reacquire_gate_growth_per_s >= 0)) {
    throw std::invalid_argument("tracker.reacquire_gate_growth_per_s must be >= 0");
  }
  if (!(c.reacquire_max_size_ratio >= 1)) {
    throw std::invalid_argument("tracker.reacquire_max_size_ratio must be >= 1");
  }
  if (!(c.reacquire_min_appearance >= -1 && c.reacquire_min_appearance <= 1)) {
    throw std::invalid_argument("tracker.reacquire_min_appearance must be in [-1, 1]");
  }
  if (!(c.track_min_appearance >= -1 && c.track_min_appearance <= 1)) {
    throw std::invalid_argument("tracker.track_min_appearance must be in [-1, 1]");
  }
  if (!(c.appearance_learning_rate >= 0 && c.appearance_learning_rate <= 1)) {
    throw std::invalid_argument("tracker.appearance_learning_rate must be in [0, 1]");
  }
  if (!(c.reinit_on_detection_iou >= 0)) {
    throw std::invalid_argument("tracker.reinit_on_detection_iou must be >= 0");
  }
  if (!(c.csrt_min_area_px2 >= 0)) {
    throw std::invalid_argument("tracker.csrt_min_area_px2 must be >= 0");
  }
  if (!(c.csrt_max_grid_cells >= 8)) {
    throw std::invalid_argument("tracker.csrt_max_grid_cells must be >= 8");
  }
  if (!(c.csrt_min_window_px > 0)) {
    throw std::invalid_argument("tracker.csrt_min_window_px must be > 0");
  }
  if (!(c.resize_below_iou >= 0 && c.resize_below_iou <= 1)) {
    throw std::invalid_argument("tracker.resize_below_iou must be in [0, 1]");
  }
  if (!(c.resize_min_scale_ratio >= 1 && std::isfinite(c.resize_min_scale_ratio))) {
    throw std::invalid_argument("tracker.resize_min_scale_ratio must be a finite number >= 1");
  }
  if (c.resize_after_detections < 1) {
    throw std::invalid_argument("tracker.resize_after_detections must be >= 1");
  }
  if (!(c.max_unconfirmed_s >= 0))
    throw std::invalid_argument("tracker.max_unconfirmed_s must be >= 0");
  if (!(c.reacquire_gate_sigmas > 0)) {
    throw std::invalid_argument("tracker.reacquire_gate_sigmas must be > 0");
  }
  if (!(c.roi_min_px >= 32)) throw std::invalid_argument("tracker.roi_min_px must be >= 32");
  if (!(c.roi_box_multiple >= 1))
    throw std::invalid_argument("tracker.roi_box_multiple must be >= 1");
}
}  // namespace

// ------------------------------------------------------------------------------------------
// BoxTracker
// ------------------------------------------------------------------------------------------

struct BoxTracker::Impl {
  TrackerConfig config;
  cv::Ptr<cv::Tracker> tracker;
  cv::Rect window;     // crop in full-image pixels (fixed between re-anchors)
  double scale = 1.0;  // crop -> tracker image scale
  cv::Size box_size;   // tracked box size in tracker pixels
  cv::Rect2d box_px;   // last box in full-image pixels
  cv::Mat crop;
  bool initialised = false;

  cv::Ptr<cv::Tracker> create(const cv::Size& box) const {
    if (config.backend == "csrt") {
      cv::TrackerCSRT::Params p;
      // CSRT's feature cell is ceil(area / 400) px, 1..4, and its cost grows with the feature
      // grid (template / cell)^2: cap the grid so small boxes (cell 1-3) cost no more than
      // large ones.
      const double cell = std::clamp(std::ceil(box.area() / 400.0), 1.0, 4.0);
      p.template_size = static_cast<float>(
          std::min(config.csrt_template_size_px, config.csrt_max_grid_cells * cell));
      p.number_of_scales = config.csrt_number_of_scales;
      p.scale_step = static_cast<float>(config.csrt_scale_step);
      p.use_segmentation = config.csrt_use_segmentation;
      return cv::TrackerCSRT::create(p);
    }
    cv::TrackerKCF::Params p;
    p.detect_thresh = static_cast<float>(config.kcf_detect_threshold);
    return cv::TrackerKCF::create(p);
  }

  const cv::Mat& prepare(const cv::Mat& bgr) {
    if (scale == 1.0) {
      crop = bgr(window);
    } else {
      cv::resize(bgr(window), crop, cv::Size(), scale, scale, cv::INTER_LINEAR);
    }
    return crop;
  }

  bool start(const cv::Mat& bgr, const cv::Rect2d& box) {
    if (config.backend == "none") {  // no visual tracker: the policy re-detects every frame
      box_px = box;
      initialised = true;
      return true;
    }
    const cv::Rect2d image(0, 0, bgr.cols, bgr.rows);
    const cv::Rect2d b = box & image;
    if (b.width < 2 || b.height < 2) return false;
    // CSRT resamples its input to its template size itself; up-scaling the crop first would
    // only make that resampling more expensive.
    // only make that resampling more expensive. Tiny targets are the exception: CSRT's
    // feature cell is ceil(area / 400) px (1..4), so a 14x11 px box is tracked on a per-pixel
    // grid that costs ~2x a 4-px grid of a larger box; up-scaling it to csrt_min_area_px2
    // gives the 4-px cell. Without up-scaling CSRT gets the whole frame: it cuts its own
    // search patch, and no crop means no re-anchoring (which would reset its learned model).
    double ww = 0, wh = 0;
    if (config.backend == "csrt") {
      scale = config.csrt_min_area_px2 > 0
                  ? std::clamp(std::sqrt(config.csrt_min_area_px2 / (b.width * b.height)), 1.0,
                               config.max_upscale)
                  : 1.0;
      if (scale <= 1.0 + 1e-9) {
        scale = 1.0;
        window = cv::Rect(0, 0, bgr.cols, bgr.rows);
      }
      ww = std::max(b.width * config.search_window_scale, config.csrt_min_window_px);
      wh = std::max(b.height * config.search_window_scale, config.csrt_min_window_px);
    } else {
      scale =
          std::clamp(config.min_template_px / std::min(b.width, b.height), 1.0, config.max_upscale);
      ww = b.width * config.search_window_scale;
      wh = b.height * config.search_window_scale;
    }
    if (config.backend == "csrt" && scale == 1.0) {
      // whole frame (set above)
    } else {
      const cv::Point2d c(b.x + 0.5 * b.width, b.y + 0.5 * b.height);
      cv::Rect2d w(c.x - 0.5 * ww, c.y - 0.5 * wh, ww, wh);
      w &= image;
      window =
          cv::Rect(static_cast<int>(std::floor(w.x)), static_cast<int>(std::floor(w.y)),
                   static_cast<int>(std::ceil(w.width)), static_cast<int>(std::ceil(w.height)));
      window &= cv::Rect(0, 0, bgr.cols, bgr.rows);
    }
    if (window.width < 4 || window.height < 4) return false;
    const cv::Rect local(static_cast<int>(std::lround((b.x - window.x) * scale)),
                         static_cast<int>(std::lround((b.y - window.y) * scale)),
                         std::max(2, static_cast<int>(std::lround(b.width * scale))),
                         std::max(2, static_cast<int>(std::lround(b.height * scale))));
    tracker = create(local.size());
    const cv::Mat& img = prepare(bgr);
    tracker->init(img, local & cv::Rect(0, 0, img.cols, img.rows));
    box_size = local.size();
    box_px = b;
    initialised = true;
    return true;
  }
};

BoxTracker::BoxTracker(const TrackerConfig& config) : impl_(new Impl) {
  validate(config);
  impl_->config = config;
}
BoxTracker::~BoxTracker() = default;
BoxTracker::BoxTracker(BoxTracker&&) noexcept = default;
BoxTracker& BoxTracker::operator=(BoxTracker&&) noexcept = default;

bool BoxTracker::init(const cv::Mat& bgr, const cv::Rect2d& box_px) {
  impl_->initialised = false;
  if ((bgr.empty() && impl_->config.backend != "none") || !(box_px.width > 0) ||
      !(box_px.height > 0) || !std::isfinite(box_px.x) || !std::isfinite(box_px.y)) {
    return false;
  }
  return impl_->start(bgr, box_px);
}

std::optional<cv::Rect2d> BoxTracker::update(const cv::Mat& bgr) {
  Impl& m = *impl_;
  if (!m.initialised || bgr.empty() || m.config.backend == "none") return std::nullopt;
  if (m.window.br().x > bgr.cols || m.window.br().y > bgr.rows) {  // image size changed
    m.initialised = false;
    return std::nullopt;
  }
  cv::Rect local;
  if (!m.tracker->update(m.prepare(bgr), local)) return std::nullopt;
  const cv::Rect2d box(m.window.x + local.x / m.scale, m.window.y + local.y / m.scale,
                       local.width / m.scale, local.height / m.scale);
  m.box_px = box;
  // Re-anchor the window when the box nears its border (the tracker cannot see past it).
  const double margin_x = 0.5 * box.width, margin_y = 0.5 * box.height;
  const bool near_edge = (box.x - m.window.x < margin_x && m.window.x > 0) ||
                         (box.y - m.window.y < margin_y && m.window.y > 0) ||
                         (m.window.br().x - box.br().x < margin_x && m.window.br().x < bgr.cols) ||
                         (m.window.br().y - box.br().y < margin_y && m.window.br().y < bgr.rows);
  if (near_edge) m.start(bgr, box);
  return box;
}

bool BoxTracker::initialised() const { return impl_->initialised; }
double BoxTracker::scale() const { return impl_->scale; }

// ------------------------------------------------------------------------------------------
// ActorTracker
// ------------------------------------------------------------------------------------------

namespace {

constexpr int kThumbPx = 16;  // appearance thumbnail side (colour, 16 x 16 x 3 values)

cv::Point2d centreOf(const cv::Rect2d& b) { return {b.x + 0.5 * b.width, b.y + 0.5 * b.height}; }

/// Colour thumbnail of `box`, zero mean and unit norm, or empty when the box is outside the
/// image or has no texture (nothing to compare).
cv::Mat thumbnail(const cv::Mat& bgr, const cv::Rect2d& box) {
  if (bgr.empty()) return {};
  const cv::Rect r =
      cv::Rect(static_cast<int>(std::floor(box.x)), static_cast<int>(std::floor(box.y)),
               static_cast<int>(std::ceil(box.width)), static_cast<int>(std::ceil(box.height))) &
      cv::Rect(0, 0, bgr.cols, bgr.rows);
  if (r.width < 2 || r.height < 2) return {};
  cv::Mat small, f;
  cv::resize(bgr(r), small, cv::Size(kThumbPx, kThumbPx), 0, 0, cv::INTER_AREA);
  small.reshape(1, 1).convertTo(f, CV_32F);
  f -= cv::mean(f)[0];
  const double n = cv::norm(f);
  if (n < 1e-3 * f.cols) return {};  // uniform patch: cannot be judged
  return f / n;
}

}  // namespace

struct ActorTracker::Candidate {
  const Detection* det = nullptr;
  double cost = 0;
  double appearance = 0;
};

ActorTracker::ActorTracker(const TrackerConfig& config, std::shared_ptr<Detector> detector)
    : config_(config), detector_(std::move(detector)), box_tracker_(config) {}

ActorTracker::~ActorTracker() = default;

void ActorTracker::reset() {
  has_target_ = false;
  lost_ = false;
  frames_lost_ = 0;
  contradictions_ = 0;
  last_rival_box_.reset();
  size_disagreements_ = 0;
  detector_runs_unconfirmed_ = 0;
  frames_since_detection_ = 0;
  detector_runs_while_lost_ = 0;
  has_velocity_ = false;
  velocity_pxps_ = {0, 0};
  thumbnail_.release();
  class_id_ = -1;
  score_ = 0;
}

std::optional<double> ActorTracker::lostSince() const {
  if (has_target_ && lost_) return lost_since_s_;
  return std::nullopt;
}

bool ActorTracker::classMatches(int class_id) const {
  if (class_id_ < 0) {
    return config_.target_class < 0 || class_id == config_.target_class;
  }
  return class_id == class_id_;
}

double ActorTracker::appearanceOf(const cv::Mat& bgr, const cv::Rect2d& box) const {
  if (thumbnail_.empty()) return 1.0;
  const cv::Mat t = thumbnail(bgr, box);
  if (t.empty()) return 1.0;
  return thumbnail_.dot(t);
}

void ActorTracker::learnAppearance(const cv::Mat& bgr, const cv::Rect2d& box, double rate) {
  const cv::Mat t = thumbnail(bgr, box);
  if (t.empty()) return;
  if (thumbnail_.empty() || rate >= 1) {
    thumbnail_ = t.clone();
    return;
  }
  cv::Mat m = (1 - rate) * thumbnail_ + rate * t;
  m -= cv::mean(m)[0];
  const double n = cv::norm(m);
  if (n > 0) thumbnail_ = m / n;
}

cv::Point2d ActorTracker::imageForecast(double stamp_s) const {
  const cv::Point2d c = centreOf(last_box_);
  if (!has_velocity_) return c;
  // Constant velocity, but not for ever: after a second the forecast is no better than the
  // last position (people stop and turn), and the growing gate covers the rest.
  const double dt = std::clamp(stamp_s - last_box_stamp_s_, 0.0, 1.0);
  return c + dt * velocity_pxps_;
}

void ActorTracker::noteTracked(const cv::Rect2d& box, double stamp_s) {
  const double dt = stamp_s - last_box_stamp_s_;
  if (dt > 1e-6 && dt < 1.0) {
    const cv::Point2d v = (centreOf(box) - centreOf(last_box_)) * (1.0 / dt);
    // Smoothed: box jitter (KCF, detector refits) would otherwise dominate the forecast.
    velocity_pxps_ = has_velocity_ ? 0.6 * velocity_pxps_ + 0.4 * v : v;
    has_velocity_ = true;
  } else if (dt >= 1.0) {
    has_velocity_ = false;
    velocity_pxps_ = {0, 0};
  }
  last_box_ = box;
  last_box_stamp_s_ = stamp_s;
}

bool ActorTracker::startBox(const cv::Mat& bgr, const cv::Rect2d& box) {
  if (config_.backend == "none") return box_tracker_.init(bgr, box);
  return box_tracker_.init(bgr, box);
}

void ActorTracker::setTarget(const cv::Mat& bgr, const Detection& target, double stamp_s) {
  reset();
  if (startBox(bgr, target.box_px)) {
    has_target_ = true;
    last_box_ = target.box_px;
    last_box_stamp_s_ = stamp_s;
    class_id_ = target.class_id;
    score_ = target.score;
    last_stamp_s_ = stamp_s;
    last_confirmed_s_ = stamp_s;
    learnAppearance(bgr, target.box_px, 1.0);
    ++track_id_;
  }
}

bool ActorTracker::acquire(const cv::Mat& bgr, const std::vector<Detection>& dets, double stamp_s,
                           const std::optional<cv::Point2d>& near_px, double gate_px) {
  // With a forecast (the same actor, dropped after a loss): only inside its gate, closest
  // first; without one: the most confident detection.
  const Detection* best = nullptr;
  double best_key = 0;
  for (const Detection& d : dets) {
    if (config_.target_class >= 0 && d.class_id != config_.target_class) continue;
    if (d.box_px.height < config_.min_target_height_px) continue;
    double key = -d.score;
    if (near_px) {
      const cv::Point2d c = centreOf(d.box_px);
      const double dist = std::hypot(c.x - near_px->x, c.y - near_px->y);
      if (dist > gate_px) {
        ++stats_.rejected_far;
        continue;
      }
      key = dist / std::max(gate_px, 1e-9) - d.score;
    }
    if (!best || key < best_key) best = &d, best_key = key;
  }
  if (!best) {
    pending_.reset();
    pending_runs_ = 0;
    return false;
  }
  if (!near_px && config_.acquire_confirmations > 1) {
    // Nothing to check it against: it must be there again on the next detector runs.
    const bool same =
        pending_ && (iou(pending_->box_px, best->box_px) >= config_.min_association_iou);
    pending_runs_ = same ? pending_runs_ + 1 : 1;
    pending_ = *best;
    if (pending_runs_ < config_.acquire_confirmations) return false;
  }
  pending_.reset();
  pending_runs_ = 0;
  const Detection chosen = *best;
  setTarget(bgr, chosen, stamp_s);
  return has_target_;
}

TrackOutput ActorTracker::update(const cv::Mat& bgr, double stamp_s,
                                 const std::optional<cv::Point2d>& predicted_centre_px,
                                 std::optional<double> predicted_sigma_px) {
  // An unusable sigma (or none) falls back to the gate's growth per second.
  const double sigma_px = predicted_sigma_px.value_or(-1.0);
  const bool have_sigma =
      predicted_centre_px.has_value() && std::isfinite(sigma_px) && sigma_px >= 0;
  TrackOutput out;
  auto finish = [&](bool valid) {
    out.track_id = track_id_;
    out.box_px = last_box_;
    out.class_id = class_id_;
    out.score = score_;
    out.valid = valid && has_target_;
    out.lost = has_target_ && lost_;
    if (!has_target_ && pending_) out.candidate_px = pending_->box_px;
    if (!has_target_) {
      out.state = TrackState::kSearching;
    } else if (out.valid) {
      out.state = TrackState::kTracking;
    } else {
      out.state = TrackState::kLost;
    }
    if (out.lost) {
      out.lost_since_s = lost_since_s_;
      out.time_lost_s = std::isfinite(stamp_s) ? stamp_s - lost_since_s_ : 0;
    }
    out.detect_next_frame =
        detector_ && (!has_target_ || (out.lost && config_.detect_every_frame_while_lost) ||
                      frames_since_detection_ + 1 >= config_.detect_every_n_frames);
    return out;
  };
  if ((bgr.empty() && config_.backend != "none") || !std::isfinite(stamp_s)) {
    return finish(false);
  }
  if (stamp_s < last_stamp_s_) {
    reset();
    box_tracker_ = BoxTracker(config_);
  }
  last_stamp_s_ = stamp_s;
  ++frames_since_detection_;
  ++stats_.frames;

  // 1. Visual tracker.
  bool tracked = false;
  cv::Rect2d tracked_box;
  std::optional<cv::Rect2d> distrusted_box;  // the tracker's box, distrusted on appearance
  if (has_target_ && !lost_ && box_tracker_.initialised()) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::optional<cv::Rect2d> box = box_tracker_.update(bgr);
    if (box) {
      out.appearance = appearanceOf(bgr, *box);
      if (out.appearance < config_.track_min_appearance) {
        distrusted_box = *box;  // the detector runs this frame and may vouch for it (below)
      } else if (config_.max_unconfirmed_s > 0 && detector_runs_unconfirmed_ >= 2 &&
                 stamp_s - last_confirmed_s_ > config_.max_unconfirmed_s) {
        // The detector has looked and not found the target where the tracker says it is:
        // the tracker is following something else (or the actor is hidden). Stop feeding its
        // box to the filter; the loss policy (forecast, detector every frame) takes over.
        ++stats_.unconfirmed_losses;
      } else {
        tracked = true;
        tracked_box = *box;
      }
    }
    out.tracking_ms += msSince(t0);
  }
  // Without a visual tracker (backend none) every frame is a re-acquisition by the detector;
  // with one, a failure this frame triggers the detector this frame.
  const bool visual = config_.backend != "none";
  const bool failed_now = has_target_ && !lost_ && !tracked;
  if (has_target_) {
    out.forecast_centre_px = tracked ? centreOf(tracked_box) : imageForecast(stamp_s);
  }

  // 2. Detector: on schedule, while lost (every frame), or when there is no target.
  const bool need_detection =
      detector_ &&
      (!has_target_ || !visual || failed_now || (lost_ && config_.detect_every_frame_while_lost) ||
       frames_since_detection_ >= config_.detect_every_n_frames);
  if (need_detection) {
    const cv::Rect image(0, 0, bgr.cols, bgr.rows);
    // Crop around the forecast while a target is held: small targets keep their pixels in the
    // network input; while lost, every other run sees the whole frame in case the forecast is
    // wrong.
    cv::Rect roi = image;
    const bool use_roi = config_.roi_detection && detector_->acceptsCrops() && has_target_ &&
                         !bgr.empty() && (!lost_ || detector_runs_while_lost_ % 2 == 0);
    if (use_roi) {
      const cv::Point2d c = out.forecast_centre_px.value_or(centreOf(last_box_));
      const double side =
          std::max(config_.roi_min_px,
                   config_.roi_box_multiple * std::max(last_box_.width, last_box_.height));
      const int s = static_cast<int>(std::min<double>(side, std::min(bgr.cols, bgr.rows)));
      const int x = std::clamp(static_cast<int>(std::lround(c.x - 0.5 * s)), 0, bgr.cols - s);
      const int y = std::clamp(static_cast<int>(std::lround(c.y - 0.5 * s)), 0, bgr.rows - s);
      roi = cv::Rect(x, y, s, s);
    }
    const bool on_roi = use_roi && roi != image;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<Detection> dets =
        on_roi ? detector_->detect(bgr(roi), stamp_s) : detector_->detect(bgr, stamp_s);
    if (on_roi) {
      for (Detection& d : dets) {
        d.box_px.x += roi.x;
        d.box_px.y += roi.y;
      }
    }
    out.detection_ms = msSince(t0);
    out.detector_ran = true;
    out.detector_on_roi = on_roi;
    out.detector_roi_px = roi;
    ++stats_.detector_runs;
    stats_.roi_detector_runs += on_roi;
    if (lost_) ++detector_runs_while_lost_;
    frames_since_detection_ = 0;

    const auto t1 = std::chrono::steady_clock::now();
    if (!has_target_) {
      // A dropped target whose world forecast is still alive is looked for inside the
      // forecast's gate only (no jump to another person or car).
      double gate_px = 0;
      if (have_sigma) {
        gate_px =
            std::max(config_.reacquire_gate_sigmas * sigma_px,
                     config_.reacquire_distance_diagonals * 2.0 * config_.min_target_height_px);
        out.gate_px = gate_px;
      }
      const std::optional<cv::Point2d> near =
          have_sigma ? predicted_centre_px : std::optional<cv::Point2d>{};
      if (acquire(bgr, dets, stamp_s, near, gate_px)) {
        tracked = true;
        tracked_box = last_box_;
        out.associated = true;
        out.acquired_near_forecast = near.has_value();
        stats_.gated_acquisitions += near.has_value();
      }
    } else {
      // Gate: around the forecast(s), growing with the time lost.
      const double diag = std::hypot(last_box_.width, last_box_.height);
      const double t_lost = lost_ ? std::max(0.0, stamp_s - lost_since_s_) : 0.0;
      double gate_px = diag * (config_.reacquire_distance_diagonals +
                               config_.reacquire_gate_growth_per_s * t_lost);
      if (have_sigma) {
        // The forecast knows how uncertain it is: its covariance, projected into the image.
        gate_px = std::max(diag * config_.reacquire_distance_diagonals,
                           config_.reacquire_gate_sigmas * sigma_px);
      }
      out.gate_px = gate_px;
      const cv::Point2d fc = out.forecast_centre_px.value_or(centreOf(last_box_));
      auto distance = [&](const Detection& d) {
        const cv::Point2d c = centreOf(d.box_px);
        double dist = std::hypot(c.x - fc.x, c.y - fc.y);
        if (predicted_centre_px) {
          dist = std::min(dist,
                          std::hypot(c.x - predicted_centre_px->x, c.y - predicted_centre_px->y));
        }
        return dist;
      };
      auto size_ok = [&](const Detection& d) {
        const double rw = d.box_px.width / last_box_.width, rh = d.box_px.height / last_box_.height;
        const double k = config_.reacquire_max_size_ratio;
        return rw <= k && rw >= 1 / k && rh <= k && rh >= 1 / k;
      };
      if (distrusted_box) {
        // The thumbnail is the weaker witness: it turns when something covers the target (a
        // sign, a passer-by in front), and the re-acquisition below would then reject the
        // target's own detection on that same thumbnail and take whoever looks more alike
        // nearby (vtest: a walker behind a sign, thumbnail -0.11, detected on the tracker's box
        // with IoU 0.31; a man 63 px away, 0.43, taken instead). The appearance gate is there
        // to catch a tracker on background; a detection of the target's class on its box says
        // it is not, so the box stays tracked and is confirmed below like any other.
        for (const Detection& d : dets) {
          if (classMatches(d.class_id) &&
              iou(d.box_px, *distrusted_box) >= config_.min_association_iou) {
            tracked = true;
            tracked_box = *distrusted_box;
            distrusted_box.reset();
            break;
          }
        }
      }
      if (tracked) {
        // Confirmation: the best-overlapping detection of the target's class. Counted: how
        // many detections would confirm the box (see `ambiguous` below).
        const Detection* best = nullptr;
        double best_iou = config_.min_association_iou;
        int confirming = 0;
        for (const Detection& d : dets) {
          if (!classMatches(d.class_id)) continue;
          const double o = iou(d.box_px, tracked_box);
          confirming += o >= config_.min_association_iou;
          if (o >= best_iou) best_iou = o, best = &d;
        }
        if (!best && config_.confirm_by_containment) {
          // The right target at the wrong size: the detection's centre inside the tracked
          // box (the best-overlapping such detection).
          double best_o = -1;
          for (const Detection& d : dets) {
            if (!classMatches(d.class_id) || !tracked_box.contains(centreOf(d.box_px))) continue;
            ++confirming;
            const double o = iou(d.box_px, tracked_box);
            if (o > best_o) best_o = o, best = &d;
          }
          if (best) best_iou = std::max(best_o, 0.0);
        }
        // Two or more detections confirm the box: people crossing or walking close, seen as
        // each one and as a merged box of both. The best IoU says little about which one is
        // the target then (vtest: 0.42 for a passer-by walking the other way against 0.39 for
        // the target merged with her, while the tracker's own box was on the target), so the
        // target counts as seen but the tracker keeps its box: no re-initialisation or re-size
        // onto the detection, and no detection to measure.
        const bool ambiguous = confirming >= 2;
        if (best) {
          contradictions_ = 0;
          out.associated = true;
          score_ = best->score;
          last_confirmed_s_ = stamp_s;
          detector_runs_unconfirmed_ = 0;
          if (class_id_ < 0) class_id_ = best->class_id;
          const double area_ratio = best->box_px.area() / std::max(tracked_box.area(), 1e-9);
          const double scale_ratio =
              std::sqrt(std::max(area_ratio, 1.0 / std::max(area_ratio, 1e-18)));
          const bool size_wrong =
              best_iou < config_.resize_below_iou && scale_ratio >= config_.resize_min_scale_ratio;
          size_disagreements_ = size_wrong && !ambiguous ? size_disagreements_ + 1 : 0;
          const bool resize = size_disagreements_ >= config_.resize_after_detections;
          if (!ambiguous) out.confirming_box_px = best->box_px;
          if (!ambiguous && (best_iou >= config_.reinit_on_detection_iou || resize) &&
              startBox(bgr, best->box_px)) {
            tracked_box = best->box_px;
            out.confirming_box_px.reset();
            if (resize) {
              ++stats_.resizes;
              size_disagreements_ = 0;
            }
          }
        } else {
          ++detector_runs_unconfirmed_;
          // The tracked box no longer looks like the target, and a detection inside the gate
          // does: the tracker may have slid onto background. Several in a row -> switch. (Only
          // when the tracked box itself looks wrong: a neighbour walking beside the target can
          // look as much like it as the target does; but once the detector has not confirmed
          // the tracked box switch_after_unconfirmed_detections times in a row, a rival is
          // taken whatever the tracked box's thumbnail says.)
          const double tracked_app = out.appearance;
          const bool persistently_unconfirmed =
              config_.switch_after_unconfirmed_detections > 0 &&
              detector_runs_unconfirmed_ >= config_.switch_after_unconfirmed_detections;
          const bool tracked_looks_wrong = tracked_app < config_.reacquire_min_appearance;
          // A tracker that has been sliding for a while is far from the target by now: the
          // gate grows with the time unconfirmed as it does with the time lost.
          const double rival_gate_px =
              persistently_unconfirmed
                  ? std::max(gate_px, diag * (config_.reacquire_distance_diagonals +
                                              config_.reacquire_gate_growth_per_s *
                                                  std::max(0.0, stamp_s - last_confirmed_s_)))
                  : gate_px;
          const Detection* rival = nullptr;
          double rival_cost = 0;
          for (const Detection& d : dets) {
            if (!classMatches(d.class_id) || iou(d.box_px, tracked_box) > 0 || !size_ok(d))
              continue;
            const double dist = distance(d);
            if (dist > rival_gate_px) continue;
            const double a = appearanceOf(bgr, d.box_px);
            double cost = 0;
            if (tracked_looks_wrong && a >= config_.reacquire_min_appearance &&
                a > tracked_app + 0.1) {
              cost = -a;  // looks more like the target than the tracked box: best look first
            } else if (persistently_unconfirmed && last_rival_box_ &&
                       std::hypot(centreOf(d.box_px).x - centreOf(*last_rival_box_).x,
                                  centreOf(d.box_px).y - centreOf(*last_rival_box_).y) <=
                           std::hypot(last_rival_box_->width, last_rival_box_->height)) {
              // The colour thumbnail cannot tell the target from the ground it is on (on
              // drone footage the box's thumbnail is mostly background): what speaks for the
              // detection is that it is there run after run, where the track was, while the
              // tracked box is never confirmed. Nearest first, after any good-looking one.
              cost = dist / std::max(rival_gate_px, 1e-9);
            } else if (persistently_unconfirmed) {
              cost = 1 + dist / std::max(rival_gate_px, 1e-9);  // a first sighting: not yet
            } else {
              continue;
            }
            if (!rival || cost < rival_cost) rival = &d, rival_cost = cost;
          }
          // Consecutive runs with a rival; one that has only persistence for it (not its
          // look) must be the same detection chained run to run (centre within its diagonal of
          // the last one), else it starts the count again.
          const bool chained = rival && rival_cost < 1;
          contradictions_ = chained ? contradictions_ + 1 : (rival ? 1 : 0);
          last_rival_box_ = rival ? std::optional<cv::Rect2d>(rival->box_px) : std::nullopt;
          if (rival && contradictions_ >= config_.max_unconfirmed_detections &&
              startBox(bgr, rival->box_px)) {
            tracked_box = rival->box_px;
            last_confirmed_s_ = stamp_s;
            detector_runs_unconfirmed_ = 0;
            score_ = rival->score;
            if (class_id_ < 0) class_id_ = rival->class_id;
            out.associated = true;
            contradictions_ = 0;
            ++stats_.switches_to_detection;
          }
        }
      } else {
        // Re-acquisition: near the forecast, plausible size, looks like the target.
        std::optional<Candidate> best;
        for (const Detection& d : dets) {
          if (!classMatches(d.class_id)) continue;
          const double dist = distance(d);
          if (dist > gate_px) {
            ++stats_.rejected_far;
            continue;
          }
          if (!size_ok(d)) {
            ++stats_.rejected_size;
            continue;
          }
          const double a = appearanceOf(bgr, d.box_px);
          if (a < config_.reacquire_min_appearance) {
            ++stats_.rejected_appearance;
            continue;
          }
          const double cost = dist / std::max(gate_px, 1e-9) - a;
          if (!best || cost < best->cost) best = Candidate{&d, cost, a};
        }
        if (best && startBox(bgr, best->det->box_px)) {
          tracked = true;
          last_confirmed_s_ = stamp_s;
          detector_runs_unconfirmed_ = 0;
          size_disagreements_ = 0;
          tracked_box = best->det->box_px;
          score_ = best->det->score;
          if (class_id_ < 0) class_id_ = best->det->class_id;
          out.associated = true;
          out.appearance = best->appearance;
        }
      }
    }
    out.tracking_ms += msSince(t1);
  }

  stats_.appearance_losses += distrusted_box.has_value();  // no detection vouched for it
  if (has_target_ && !tracked && !lost_) {
    lost_ = true;
    lost_since_s_ = stamp_s;
    frames_lost_ = 0;
    detector_runs_while_lost_ = 0;
    ++stats_.losses;
  }
  if (has_target_ && tracked) {
    if (lost_) {
      reacquisitions_.push_back({lost_since_s_, stamp_s, frames_lost_});
      ++stats_.reacquisitions;
      out.reacquired = true;
      lost_ = false;
      contradictions_ = 0;
    }
    noteTracked(tracked_box, stamp_s);
    if (!config_.learn_appearance_only_when_confirmed || out.associated) {
      learnAppearance(bgr, tracked_box, config_.appearance_learning_rate);
    }
  } else if (has_target_ && lost_) {
    ++frames_lost_;
    if (stamp_s - lost_since_s_ > config_.lost_timeout_s) {
      ++stats_.drops;
      reset();
    }
  }
  return finish(tracked);
}

}  // namespace cinepilot::vision
