#include "cinepilot/app/evaluation.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <utility>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/core/atomic_file.hpp"
#include "cinepilot/core/log.hpp"
#include "cinepilot/vision/dnn_detector.hpp"

namespace cinepilot::app {

SimEvaluator::SimEvaluator(sim::SimulatedWorld& world, const ShotSpec& shot, double drone_radius_m,
                           std::shared_ptr<const MapSnapshot> fixed_map)
    : world_(world), shot_(shot), drone_radius_m_(drone_radius_m), fixed_map_(std::move(fixed_map)) {
  // The truth samples (every 0.1 s) of the planned flight are allocated and committed now, so
  // they do not grow the run's resident memory in flight (docs/testing.md, Soak).
  const double samples = 1.1 * world_.scenario().duration_s / 0.1 + 16;
  if (std::isfinite(samples) && samples * sizeof(TruthSample) <= 64.0 * 1024 * 1024) {
    eval_.truth.resize(static_cast<std::size_t>(samples));
    eval_.truth.clear();
  }
}

void SimEvaluator::onStep(double t_s, const VehicleState& state,
                          const std::shared_ptr<const MapSnapshot>& map) {
  const Eigen::Vector3d p = state.position_W;
  const double clearance = world_.world().clearance(p);
  eval_.min_clearance_m = std::min(eval_.min_clearance_m, clearance);
  const bool now_inside = clearance < drone_radius_m_;
  if (now_inside && !inside_) {
    ++eval_.collisions;
    const double map_reading = map && map->field ? map->field->distance(p) : -1.0;
    log::warn("collision at t = {:.2f} s: drone at ({:.2f}, {:.2f}, {:.2f}), true clearance "
              "{:.2f} m; the planner's map reads {:.2f} m there",
              t_s, p.x(), p.y(), p.z(), clearance, map_reading);
  }
  inside_ = now_inside;
  if (write_truth_) write_truth_(t_s, world_.vehicleTruth(), world_.actorTruth(), world_.frameTruth(t_s));
  if (t_s + 1e-9 >= next_truth_) {
    next_truth_ += 0.1;
    const sim::ActorState& actor = world_.actorTruth();
    TruthSample s;
    s.t_s = t_s;
    s.drone_W = p;
    s.actor_W = actor.position_W;
    s.actor_yaw_rad = actor.yaw_rad;
    s.clearance_m = clearance;
    s.ideal_W = shot_.idealViewpoint(actor.position_W, actor.yaw_rad);
    eval_.truth.push_back(s);
  }
}

Evaluation SimEvaluator::finish(const std::vector<runtime::FrameRecord>& frames) {
  // The simulator stamps frames with its own step times; the stages keep those stamps.
  std::map<long long, sim::FrameTruth> by_stamp;
  for (const sim::FrameTruth& t : world_.frameTruthLog()) by_stamp[std::llround(t.timestamp * 1e6)] = t;
  double se = 0;
  std::size_t est_n = 0;
  for (const runtime::FrameRecord& f : frames) {
    const auto it = by_stamp.find(std::llround(f.timestamp * 1e6));
    if (it == by_stamp.end()) continue;
    const sim::FrameTruth& truth = it->second;
    ++eval_.frames_joined;
    if (!truth.line_of_sight_clear) ++eval_.frames_occluded;
    if (truth.box_px) ++eval_.frames_actor_in_image;
    eval_.actor_truth_per_frame.emplace_back(f.timestamp, truth.actor_W.head<2>());
    Evaluation::FrameBoxTruth b;
    b.t_s = f.timestamp;
    b.true_box_px = truth.box_px;
    b.detectable = truth.detectable;
    if (f.tracked && f.box_px && truth.box_px) b.iou = vision::iou(*f.box_px, *truth.box_px);
    eval_.box_truth_per_frame.push_back(b);
    if (f.estimate_valid) {
      se += (f.estimate_W - truth.actor_W.head<2>()).squaredNorm();
      ++est_n;
    }
  }
  eval_.actor_rmse_m = est_n ? std::sqrt(se / static_cast<double>(est_n)) : -1.0;
  return eval_;
}

OracleActorStage::OracleActorStage(const sim::SimulatedWorld& world,
                                   const vision::ActorFilterConfig& filter, double noise_m,
                                   std::uint64_t seed, int forecast_n, double forecast_dt_s,
                                   const runtime::CameraMount& mount)
    : world_(world),
      filter_(filter),
      noise_m_(noise_m),
      rng_(seed),
      forecast_n_(forecast_n),
      forecast_dt_s_(forecast_dt_s),
      mount_(mount) {}

runtime::ActorStageOutput OracleActorStage::step(const CameraImage& image,
                                                 const std::optional<VehicleState>& state) {
  runtime::ActorStageOutput out;
  runtime::FrameRecord& rec = out.record;
  rec.timestamp = image.timestamp;
  rec.sequence = image.sequence;
  const std::optional<sim::FrameTruth> truth = world_.frameTruth(image.timestamp);
  if (!truth || !state) {
    rec.pose_available = state.has_value();
    return out;
  }
  const auto t0 = std::chrono::steady_clock::now();
  Eigen::Vector2d z = truth->actor_W.head<2>();
  if (noise_m_ > 0) z += noise_m_ * Eigen::Vector2d(uniform_(rng_), uniform_(rng_));
  // Uniform noise of amplitude a has variance a^2/3; keep a floor for a noiseless run.
  const double var = std::max(noise_m_ * noise_m_ / 3.0, 1e-4);
  filter_.updatePosition(image.timestamp, z, var * Eigen::Matrix2d::Identity(), 0.0);
  filter_.updateHeading(image.timestamp, truth->actor_yaw_rad, 0.05);
  rec.kf_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  rec.estimate_valid = filter_.initialised();
  rec.estimate_W = filter_.state().position_W;
  rec.estimate_velocity_W = filter_.state().velocity_W;
  rec.estimate_yaw_rad = filter_.state().yaw_rad;
  rec.tracked = true;
  if (filter_.initialised()) {
    auto e = std::make_shared<ActorEstimate>();
    e->timestamp = image.timestamp;
    e->forecast = filter_.forecast(forecast_n_, forecast_dt_s_);
    rec.forecast_W =
        runtime::forecastSamples(e->forecast, runtime::FrameRecord::kForecastHorizonsS);
    e->tracked_in_image = true;
    out.estimate = std::move(e);
  }
  out.gimbal_command = gimbalPointingAt(mount_.cameraPose(*state).translation(),
                                              truth->actor_W, state->yaw_rad);
  return out;
}

FrameSaver::FrameSaver(runtime::ActorStage& inner, std::string dir, int every,
                       const sim::SimulatedWorld* world)
    : inner_(inner), dir_(std::move(dir)), every_(std::max(every, 1)), world_(world) {}

runtime::ActorStageOutput FrameSaver::step(const CameraImage& image,
                                           const std::optional<VehicleState>& state) {
  runtime::ActorStageOutput out = inner_.step(image, state);
  if (count_++ % static_cast<std::size_t>(every_) != 0 || image.bgr.empty()) return out;
  cv::Mat img = image.bgr.clone();
  if (world_ != nullptr) {
    if (const auto truth = world_->frameTruth(image.timestamp); truth && truth->box_px) {
      cv::rectangle(img, *truth->box_px, cv::Scalar(0, 200, 0), 1);
    }
  }
  if (out.record.box_px) cv::rectangle(img, *out.record.box_px, cv::Scalar(0, 140, 255), 2);
  char text[128];
  std::snprintf(text, sizeof text, "t=%.2f s  %s", image.timestamp,
                out.record.tracked ? "tracking" : "lost");
  cv::putText(img, text, {10, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.7, cv::Scalar(255, 255, 255), 2);
  char name[64];
  std::snprintf(name, sizeof name, "/frame_%05zu.jpg", count_ - 1);
  std::vector<unsigned char> jpg;
  if (!cv::imencode(".jpg", img, jpg)) throw std::runtime_error("cannot encode a camera frame");
  writeFileAtomic(dir_ + name, std::string_view(reinterpret_cast<const char*>(jpg.data()), jpg.size()));
  return out;
}

}  // namespace cinepilot::app
