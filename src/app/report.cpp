#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iterator>
#include <map>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/app/app.hpp"
#include "cinepilot/core/atomic_file.hpp"
#include "cinepilot/sim/world.hpp"
#include "cinepilot/vision/tracking_metrics.hpp"

namespace cinepilot::app {
namespace {

using nlohmann::json;
using runtime::TimingStats;

json stats(const std::vector<double>& v) {
  const TimingStats s = TimingStats::of(v);
  return json{{"mean", s.mean}, {"median", s.median}, {"p95", s.p95}, {"max", s.max},
              {"count", s.count}};
}

void writeImage(const std::string& path, const cv::Mat& img) {
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", img, png)) throw std::runtime_error("cannot encode " + path);
  writeFileAtomic(path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

// World <-> picture mapping for the top-down view.
struct TopDown {
  double x0, y0, scale;
  int width, height;
  cv::Point px(double x, double y) const {
    return {static_cast<int>(std::lround((x - x0) * scale)),
            static_cast<int>(std::lround(height - (y - y0) * scale))};
  }
};

void drawTopDown(const RunOutcome& o, const sim::World* world, const std::string& path) {
  const runtime::RunResult& r = o.result;
  static const std::vector<TruthSample> kNoTruth;
  const std::vector<TruthSample>& truth = o.evaluation ? o.evaluation->truth : kNoTruth;
  // Frame the actor and drone paths with a margin.
  double xmin = 1e9, xmax = -1e9, ymin = 1e9, ymax = -1e9;
  for (const auto& s : truth) {
    for (const Eigen::Vector3d& p : {s.drone_W, s.actor_W}) {
      xmin = std::min(xmin, p.x());
      xmax = std::max(xmax, p.x());
      ymin = std::min(ymin, p.y());
      ymax = std::max(ymax, p.y());
    }
  }
  if (truth.empty()) {
    // A real run: frame the map and the plans.
    for (const auto& c : o.occupied_cells_W) {
      xmin = std::min(xmin, c.x()), xmax = std::max(xmax, c.x());
      ymin = std::min(ymin, c.y()), ymax = std::max(ymax, c.y());
    }
    if (xmin > xmax) xmin = ymin = -10, xmax = ymax = 10;
  }
  const double margin = 15;
  xmin -= margin, ymin -= margin, xmax += margin, ymax += margin;
  const int W = 1200;
  const double scale = W / (xmax - xmin);
  const int H = std::clamp(static_cast<int>((ymax - ymin) * scale), 300, 2400);
  TopDown td{xmin, ymin, scale, W, H};
  cv::Mat img(H + 60, W, CV_8UC3, cv::Scalar(245, 245, 240));
  cv::Mat canvas = img(cv::Rect(0, 0, W, H));

  // Obstacles (truth): canopies and boxes first, then trunks, poles and wires on top (a
  // canopy hides its trunk from above, but the trunk is what the drone can hit below it).
  std::vector<const sim::WorldObject*> order;
  if (world != nullptr) {
    for (const auto& obj : world->objects())
      if (!std::holds_alternative<Cylinder>(obj.shape) && !std::holds_alternative<Capsule>(obj.shape))
        order.push_back(&obj);
    for (const auto& obj : world->objects())
      if (std::holds_alternative<Cylinder>(obj.shape) || std::holds_alternative<Capsule>(obj.shape))
        order.push_back(&obj);
  }
  for (const sim::WorldObject* objp : order) {
    const sim::WorldObject& obj = *objp;
    std::visit(
        [&](const auto& s) {
          using S = std::decay_t<decltype(s)>;
          if constexpr (std::is_same_v<S, Sphere>) {
            cv::circle(canvas, td.px(s.center.x(), s.center.y()),
                       std::max(1, static_cast<int>(s.radius_m * scale)), cv::Scalar(170, 215, 170),
                       cv::FILLED, cv::LINE_AA);
          } else if constexpr (std::is_same_v<S, Cylinder>) {
            cv::circle(canvas, td.px(s.center.x(), s.center.y()),
                       std::max(2, static_cast<int>(s.radius_m * scale)), cv::Scalar(40, 70, 110),
                       cv::FILLED, cv::LINE_AA);
          } else if constexpr (std::is_same_v<S, Box>) {
            cv::rectangle(canvas, td.px(s.min.x(), s.min.y()), td.px(s.max.x(), s.max.y()),
                          cv::Scalar(150, 150, 150), cv::FILLED);
          } else if constexpr (std::is_same_v<S, Capsule>) {
            cv::line(canvas, td.px(s.from.x(), s.from.y()), td.px(s.to.x(), s.to.y()),
                     cv::Scalar(60, 60, 60), 2, cv::LINE_AA);
          }
        },
        obj.shape);
  }
  // Online map: occupied cells seen by the LiDAR.
  for (const auto& c : o.occupied_cells_W) {
    const cv::Point p = td.px(c.x(), c.y());
    if (p.x >= 0 && p.y >= 0 && p.x < W && p.y < H)
      canvas.at<cv::Vec3b>(p) = cv::Vec3b(30, 30, 200);
  }
  auto polyline = [&](const std::vector<cv::Point>& pts, const cv::Scalar& colour, int thick) {
    if (pts.size() >= 2) cv::polylines(canvas, pts, false, colour, thick, cv::LINE_AA);
  };
  std::vector<cv::Point> actor, drone, ideal;
  for (const auto& s : truth) {
    actor.push_back(td.px(s.actor_W.x(), s.actor_W.y()));
    drone.push_back(td.px(s.drone_W.x(), s.drone_W.y()));
    ideal.push_back(td.px(s.ideal_W.x(), s.ideal_W.y()));
  }
  polyline(ideal, cv::Scalar(200, 120, 230), 1);
  polyline(actor, cv::Scalar(0, 150, 0), 2);
  for (const auto& f : r.frames) {
    if (f.estimate_valid)
      cv::circle(canvas, td.px(f.estimate_W.x(), f.estimate_W.y()), 1, cv::Scalar(200, 80, 0),
                 cv::FILLED);
  }
  std::vector<cv::Point> fc;
  if (r.last_estimate)
    for (const auto& p : r.last_estimate->forecast.poses) fc.push_back(td.px(p.x(), p.y()));
  polyline(fc, cv::Scalar(230, 200, 0), 3);
  for (const auto& tr : r.trajectories) {
    std::vector<cv::Point> pts;
    for (int i = 0; i < tr.size(); ++i) pts.push_back(td.px(tr.waypoints(i, 0), tr.waypoints(i, 1)));
    polyline(pts, cv::Scalar(120, 120, 255), 1);
  }
  polyline(drone, cv::Scalar(0, 0, 220), 2);
  if (!truth.empty()) {
    cv::circle(canvas, drone.front(), 5, cv::Scalar(0, 0, 220), 2);
    cv::circle(canvas, actor.front(), 5, cv::Scalar(0, 150, 0), 2);
  }
  // Scale bar and legend.
  const int bar = static_cast<int>(10 * scale);
  cv::line(img, {20, H + 15}, {20 + bar, H + 15}, cv::Scalar(0, 0, 0), 2);
  cv::putText(img, "10 m", {25 + bar, H + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  int x = 150;
  auto legend = [&](const char* text, const cv::Scalar& c) {
    cv::rectangle(img, {x, H + 8}, {x + 14, H + 22}, c, cv::FILLED);
    cv::putText(img, text, {x + 18, H + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
    x += 18 + 9 * static_cast<int>(std::string(text).size()) + 14;
  };
  legend("actor truth", cv::Scalar(0, 150, 0));
  legend("actor estimate", cv::Scalar(200, 80, 0));
  legend("last forecast", cv::Scalar(230, 200, 0));
  legend("drone", cv::Scalar(0, 0, 220));
  legend("plans", cv::Scalar(120, 120, 255));
  legend("ideal shot", cv::Scalar(200, 120, 230));
  legend("map occupied", cv::Scalar(30, 30, 200));
  legend("trunk/canopy/box", cv::Scalar(40, 70, 110));
  cv::putText(img, "cinepilot top-down view (x right, y up)", {20, H + 48},
              cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1);
  writeImage(path, img);
}

// A small line-chart panel.
void drawPanel(cv::Mat& img, const cv::Rect& area, const std::string& title,
               const std::vector<std::pair<std::string, std::vector<cv::Point2d>>>& series,
               const std::vector<cv::Scalar>& colours, bool log_y) {
  cv::rectangle(img, area, cv::Scalar(255, 255, 255), cv::FILLED);
  cv::rectangle(img, area, cv::Scalar(180, 180, 180), 1);
  double xmax = 1e-9, ymin = 1e300, ymax = -1e300;
  auto tf = [&](double y) { return log_y ? std::log10(std::max(y, 1e-6)) : y; };
  for (const auto& [name, pts] : series)
    for (const auto& p : pts) {
      xmax = std::max(xmax, p.x);
      ymin = std::min(ymin, tf(p.y));
      ymax = std::max(ymax, tf(p.y));
    }
  if (ymin > ymax) ymin = 0, ymax = 1;
  if (ymax - ymin < 1e-9) ymax = ymin + 1;
  const int l = area.x + 60, r = area.x + area.width - 10, t = area.y + 25, b = area.y + area.height - 25;
  auto map = [&](const cv::Point2d& p) {
    return cv::Point(static_cast<int>(l + (r - l) * p.x / xmax),
                     static_cast<int>(b - (b - t) * (tf(p.y) - ymin) / (ymax - ymin)));
  };
  for (std::size_t s = 0; s < series.size(); ++s) {
    std::vector<cv::Point> pts;
    for (const auto& p : series[s].second) pts.push_back(map(p));
    if (pts.size() >= 2) cv::polylines(img, pts, false, colours[s % colours.size()], 1, cv::LINE_AA);
  }
  cv::putText(img, title, {area.x + 8, area.y + 17}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1);
  char buf[64];
  std::snprintf(buf, sizeof buf, log_y ? "1e%.1f" : "%.3g", ymax);
  cv::putText(img, buf, {area.x + 4, t + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1);
  std::snprintf(buf, sizeof buf, log_y ? "1e%.1f" : "%.3g", ymin);
  cv::putText(img, buf, {area.x + 4, b}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1);
  std::snprintf(buf, sizeof buf, "t = %.0f s", xmax);
  cv::putText(img, buf, {r - 70, b + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1);
  int x = area.x + 20 + 10 * static_cast<int>(title.size());
  for (std::size_t s = 0; s < series.size(); ++s) {
    cv::line(img, {x, area.y + 12}, {x + 20, area.y + 12}, colours[s % colours.size()], 2);
    cv::putText(img, series[s].first, {x + 24, area.y + 17}, cv::FONT_HERSHEY_SIMPLEX, 0.42,
                cv::Scalar(0, 0, 0), 1);
    x += 34 + 9 * static_cast<int>(series[s].first.size());
  }
}

void drawTimeline(const RunOutcome& o, const std::string& path) {
  const runtime::RunResult& r = o.result;
  cv::Mat img(900, 1200, CV_8UC3, cv::Scalar(240, 240, 240));
  std::vector<cv::Point2d> smooth, shot, obs, occ, total, plan_ms, grid_ms, dist_ms, det_ms, trk_ms, clr;
  for (const auto& p : r.plans) {
    smooth.emplace_back(p.timestamp, p.smooth);
    shot.emplace_back(p.timestamp, p.shot);
    obs.emplace_back(p.timestamp, p.obstacle);
    occ.emplace_back(p.timestamp, p.occlusion);
    total.emplace_back(p.timestamp, p.total);
    plan_ms.emplace_back(p.timestamp, p.solve_ms);
  }
  for (const auto& s : r.scans) {
    grid_ms.emplace_back(s.timestamp, s.grid_ms);
    dist_ms.emplace_back(s.timestamp, s.distance_ms);
  }
  for (const auto& f : r.frames) {
    if (f.detector_ran) det_ms.emplace_back(f.timestamp, f.detection_ms);
    trk_ms.emplace_back(f.timestamp, f.tracking_ms);
  }
  if (o.evaluation)
    for (const auto& s : o.evaluation->truth) clr.emplace_back(s.t_s, s.clearance_m);
  const std::vector<cv::Scalar> colours{{200, 80, 0}, {0, 150, 0}, {0, 0, 220}, {200, 0, 200}, {0, 0, 0}};
  drawPanel(img, {10, 10, 1180, 280}, "cost terms per plan (log)",
            {{"smooth", smooth}, {"shot", shot}, {"obstacle", obs}, {"occlusion", occ}, {"total", total}},
            colours, true);
  drawPanel(img, {10, 300, 1180, 280}, "module time [ms] (log)",
            {{"planner", plan_ms}, {"grid", grid_ms}, {"distance map", dist_ms}, {"detection", det_ms},
             {"tracking", trk_ms}},
            colours, true);
  drawPanel(img, {10, 590, 1180, 300}, "true clearance of the drone [m]", {{"clearance", clr}},
            colours, false);
  writeImage(path, img);
}

json sourceJson(const runtime::SourceReport& s) {
  return json{{"name", s.name},           {"live", s.live},
              {"messages", s.counters.messages}, {"packets", s.counters.packets},
              {"bad_packets", s.counters.bad_packets}, {"skipped", s.counters.skipped},
              {"last_message_s", s.last_message_s}};
}

json lossJson(const vision::LossSummary& s) {
  return json{{"losses", s.losses},
              {"reacquire_s", s.reacquire_s},
              {"longest_loss_s", s.longest_loss_s},
              {"lost_at_end", s.lost_at_end},
              {"open_loss_s", s.open_loss_s}};
}

// Losses and re-acquisitions: from the tracker's own state (every run), and in simulation from
// the truth (a frame holds the actor when the tracked box overlaps the true box with IoU >=
// kHeldIou; claiming a box with less is following the wrong thing).
json trackingJson(const std::vector<runtime::FrameRecord>& frames, const Evaluation* e,
                  bool vision_chain) {
  constexpr double kHeldIou = 0.1;
  std::vector<vision::TrackFrame> claimed;
  claimed.reserve(frames.size());
  for (const auto& f : frames) claimed.push_back({f.timestamp, f.tracked});
  const vision::LossSummary self = vision::summarizeLosses(claimed);
  json j;
  j["tracker"] = lossJson(self);
  j["tracker"]["claimed_fraction"] =
      self.frames ? static_cast<double>(self.frames_held) / self.frames : 0.0;
  if (!e || !vision_chain) {
    j["truth"] = nullptr;
    return j;
  }
  std::vector<vision::TrackFrame> held;
  std::size_t wrong = 0, in_image = 0, detectable = 0, claimed_n = 0;
  for (const Evaluation::FrameBoxTruth& b : e->box_truth_per_frame) {
    held.push_back({b.t_s, b.iou >= kHeldIou});
    in_image += b.true_box_px.has_value();
    detectable += b.detectable;
  }
  // Claims by stamp (box_truth_per_frame holds only frames joined with the truth).
  std::map<long long, bool> claim_at;
  for (const auto& f : frames) claim_at[std::llround(f.timestamp * 1e6)] = f.tracked;
  for (const Evaluation::FrameBoxTruth& b : e->box_truth_per_frame) {
    const auto it = claim_at.find(std::llround(b.t_s * 1e6));
    if (it == claim_at.end() || !it->second) continue;
    ++claimed_n;
    if (b.iou < kHeldIou) ++wrong;
  }
  const vision::LossSummary t = vision::summarizeLosses(held);
  const double n = static_cast<double>(std::max<std::size_t>(held.size(), 1));
  j["truth"] = lossJson(t);
  j["truth"]["iou_threshold"] = kHeldIou;
  j["truth"]["frames"] = held.size();
  j["truth"]["tracked_fraction"] = t.frames_held / n;
  j["truth"]["wrong_target_fraction"] = wrong / n;
  j["truth"]["wrong_target_frames"] = wrong;
  j["truth"]["actor_in_image_fraction"] = in_image / n;
  j["truth"]["actor_detectable_fraction"] = detectable / n;
  return j;
}

// How far the published forecast was from where the actor went: per horizon of
// FrameRecord::kForecastHorizonsS, over the frames with an estimate whose horizon is inside
// the run (the truth is sampled every 0.1 s; the nearest sample within 0.06 s is used).
json forecastErrorJson(const std::vector<runtime::FrameRecord>& frames,
                       const std::vector<TruthSample>& truth) {
  const auto& horizons = runtime::FrameRecord::kForecastHorizonsS;
  std::vector<std::vector<double>> err(horizons.size());
  for (const auto& f : frames) {
    for (std::size_t k = 0; k < f.forecast_W.size() && k < horizons.size(); ++k) {
      const double t = f.timestamp + horizons[k];
      const auto it = std::lower_bound(truth.begin(), truth.end(), t,
                                       [](const TruthSample& s, double x) { return s.t_s < x; });
      const TruthSample* best = nullptr;
      if (it != truth.end()) best = &*it;
      if (it != truth.begin() && (!best || t - std::prev(it)->t_s < best->t_s - t))
        best = &*std::prev(it);
      if (!best || std::abs(best->t_s - t) > 0.06) continue;
      err[k].push_back((f.forecast_W[k] - best->actor_W.head<2>()).norm());
    }
  }
  json j = json::object();
  for (std::size_t k = 0; k < horizons.size(); ++k)
    j[std::to_string(static_cast<int>(horizons[k])) + "s"] = stats(err[k]);
  return j;
}

}  // namespace

std::string writeReport(const RunOutcome& o, const RunOptions& options,
                        const runtime::AppConfig& config, const sim::World* world) {
  namespace fs = std::filesystem;
  const runtime::RunResult& r = o.result;
  const RunContext& ctx = o.context;
  std::vector<double> plan_ms, det, trk, head, kf, grid, dist, reg, cost;
  double smooth = 0, shot = 0, obs = 0, occ = 0;
  std::size_t certified = 0, escalated = 0;
  for (const auto& p : r.plans) {
    plan_ms.push_back(p.solve_ms);
    if (p.certified_clear) ++certified;
    if (p.obstacle_escalations > 0) ++escalated;
    if (p.status != planning::PlanStatus::InvalidInput) {
      cost.push_back(p.total);
      smooth += p.smooth;
      shot += p.shot;
      obs += p.obstacle;
      occ += p.occlusion;
    }
  }
  const double nplans = static_cast<double>(std::max<std::size_t>(cost.size(), 1));
  std::size_t tracked = 0, no_pose = 0;
  for (const auto& f : r.frames) {
    if (f.detector_ran) det.push_back(f.detection_ms);
    trk.push_back(f.tracking_ms);
    head.push_back(f.heading_ms);
    kf.push_back(f.kf_ms);
    if (f.tracked) ++tracked;
    if (!f.pose_available) ++no_pose;
  }
  std::size_t registered = 0, max_backlog = 0;
  for (const auto& s : r.scans) {
    if (!s.registered) continue;
    ++registered;
    reg.push_back(s.register_ms);
    grid.push_back(s.grid_ms);
    dist.push_back(s.distance_ms);
    max_backlog = std::max(max_backlog, s.distance_backlog);
  }

  json j;
  j["scenario"] = ctx.label;
  j["status"] = std::string(runtime::toString(r.status));
  if (!r.failed_stage.empty()) j["failed_stage"] = r.failed_stage;
  if (!r.message.empty()) j["message"] = r.message;
  j["duration_s"] = r.duration_s;
  j["stopped_early"] = r.status == runtime::RunStatus::kStopped;
  j["shot"] = {{"type", ctx.shot_type}, {"rho_m", ctx.shot.rho}, {"phi_rad", ctx.shot.phi},
               {"theta_rad", ctx.shot.theta}};
  j["mode"] = {{"clock", r.realtime ? "realtime" : "lock-step"},
               {"map", ctx.map_mode},
               {"actor", ctx.actor_mode},
               {"detector", ctx.detector_name},
               {"flight", ctx.flight_name},
               {"simulated", ctx.simulated},
               {"actor_noise_m", ctx.actor_noise_m},
               {"camera_calibration", ctx.camera_calibration_fallback ? "fallback pinhole 80 deg" : "config"}};
  j["plans"] = r.plans.size();
  j["plans_certified_clear"] = certified;
  j["plans_not_certified_clear"] = o.planning.not_certified;
  j["plans_published_prefix"] = o.planning.published_prefix;  // uncertified: certified prefix flown
  j["plans_unstick"] = o.planning.unstick;  // made for the follower's clearance (refusing)
  j["plans_escalated"] = escalated;  // descended again with a heavier obstacle weight
  j["planning_skipped"] = {{"no_estimate", o.planning.no_estimate},
                           {"stale_estimate", o.planning.stale_estimate},
                           {"no_map", o.planning.no_map},
                           {"stale_map", o.planning.stale_map}};
  j["plan_time_ms"] = stats(plan_ms);
  j["modules"] = {{"detection", stats(det)}, {"tracking", stats(trk)}, {"heading", stats(head)},
                  {"kf", stats(kf)},         {"registration", stats(reg)},
                  {"grid", stats(grid)},     {"distance_map", stats(dist)},
                  {"planner", stats(plan_ms)}};
  const TimingStats cs = TimingStats::of(cost);
  j["cost"] = {{"mean", cs.mean}, {"median", cs.median}};
  j["cost_terms"] = {{"smooth", smooth / nplans}, {"shot", shot / nplans},
                     {"obstacle", obs / nplans}, {"occlusion", occ / nplans}};
  j["lidar"] = sourceJson(r.lidar);
  j["lidar"]["revolutions"] = r.lidar.counters.messages;
  j["lidar"]["scans_registered"] = registered;
  j["lidar"]["scans_dropped_no_pose"] =
      o.mapping.dropped_too_old + o.mapping.dropped_too_new + o.mapping.dropped_no_pose;
  j["camera"] = sourceJson(r.camera);
  j["camera"]["frames_without_pose"] = no_pose;
  j["camera_frames"] = r.frames.size();
  j["lidar_scans"] = r.scans.size();
  j["map"] = {{"occupied_voxels", o.occupied_voxels},
              {"resolution_m", config.mapping.grid.resolution},
              {"max_distance_backlog_voxels", std::max(max_backlog, o.mapping.max_backlog_voxels)},
              {"max_distance_backlog_age_scans", o.mapping.max_backlog_age_scans},
              {"distance_budget_voxels", config.mapping.distance_budget.max_voxels},
              {"prefaulted", o.mapping.prefaulted},
              {"prefaulted_mib", double(o.mapping.prefaulted_bytes) / (1024.0 * 1024.0)},
              {"snapshot_buffers", o.mapping.snapshot_buffers},
              {"snapshot_publish_skipped", o.mapping.publish_skipped}};
  j["tracked_fraction"] =
      r.frames.empty() ? 0.0 : static_cast<double>(tracked) / static_cast<double>(r.frames.size());
  j["tracking"] = trackingJson(r.frames, o.evaluation ? &*o.evaluation : nullptr,
                               ctx.actor_mode == "vision");
  if (o.evaluation) j["forecast_error_m"] = forecastErrorJson(r.frames, o.evaluation->truth);
  if (o.evaluation && ctx.actor_mode == "vision") {
    // In simulation a frame counts as tracked only when the tracked box is on the actor (the
    // tracker's own claim is tracking.tracker.claimed_fraction).
    j["tracked_fraction"] = j["tracking"]["truth"]["tracked_fraction"];
  }
  if (o.evaluation) {
    const Evaluation& e = *o.evaluation;
    double shot_err = 0;
    for (const auto& s : e.truth) shot_err += (s.drone_W - s.ideal_W).norm();
    j["min_clearance_m"] = e.min_clearance_m;
    j["collisions"] = e.collisions;
    j["occluded_fraction"] =
        e.frames_joined ? static_cast<double>(e.frames_occluded) / static_cast<double>(e.frames_joined) : 0.0;
    j["actor_position_rmse_m"] = e.actor_rmse_m;
    j["mean_distance_to_ideal_viewpoint_m"] =
        e.truth.empty() ? 0.0 : shot_err / static_cast<double>(e.truth.size());
  } else {
    // No truth on a real run: the report says so rather than inventing numbers.
    j["min_clearance_m"] = nullptr;
    j["collisions"] = nullptr;
    j["occluded_fraction"] = nullptr;
    j["actor_position_rmse_m"] = nullptr;
  }
  json follower;
  for (std::size_t s = 0; s < control::kFollowStatusCount; ++s) {
    const auto status = static_cast<control::FollowStatus>(s);
    follower[std::string(control::toString(status))] = o.follower.count(status);
  }
  j["flight_control"] = {{"updates", o.follower.updates},
                         {"holds", o.follower.holds()},
                         {"speed_limited_by_braking", o.follower.speed_limited},
                         {"by_status", follower},
                         {"guard_interventions", o.follower.guard_interventions},
                         {"guard_no_safe_stop", o.follower.guard_no_safe_stop},
                         {"guard_min_map_clearance_m",
                          std::isfinite(o.follower.guard_min_map_clearance_m)
                              ? json(o.follower.guard_min_map_clearance_m)
                              : json(nullptr)},
                         {"setpoints_sent", r.setpoints_sent},
                         {"setpoints_rejected", r.setpoints_rejected},
                         {"gimbal_commands", r.gimbal_commands}};
  j["dropped"] = {{"frames", r.dropped_frames}, {"scans", r.dropped_scans}, {"ticks", r.skipped_ticks}};
  j["liveness"] = {{"ready_sent", r.ready_sent},
                   {"watchdog_pings", r.watchdog_pings},
                   {"watchdog_withheld", r.watchdog_withheld},
                   {"stalls", r.stall_events}};
  json faults = json::array();
  for (const runtime::FaultReport& f : r.faults) {
    faults.push_back({{"fault", f.fault.spec()},
                      {"type", std::string(runtime::toString(f.fault.type))},
                      {"at_s", f.fault.at_s},
                      {"duration_s", std::isfinite(f.fault.duration_s) ? json(f.fault.duration_s) : json(nullptr)},
                      {"fired", f.fired},
                      {"first_active_s", f.first_active_s},
                      {"messages_withheld", f.messages_withheld},
                      {"points_dropped", f.points_dropped},
                      {"reaction", f.fault.reaction()}});
  }
  j["faults"] = faults;
  if (!o.recording_path.empty()) {
    j["recording"] = {{"path", o.recording_path}, {"dropped_messages", o.recording_dropped}};
  }
  j["wall_time_s"] = r.wall_s;
  j["realtime_factor"] = r.wall_s > 0 ? r.duration_s / r.wall_s : 0.0;
  j["peak_rss_mb"] = runtime::peakRssMb();
  // Time series for the evaluation's plots (docs/evaluation.md).
  json plans_series = json::array(), actor_series = json::array(), drone_series = json::array();
  for (const auto& p : r.plans) {
    plans_series.push_back({{"t", p.timestamp},
                            {"total", p.total},
                            {"solve_ms", p.solve_ms},
                            {"certified", p.certified_clear},
                            {"escalations", p.obstacle_escalations},
                            {"unstick", p.unstick}});
  }
  std::map<long long, Eigen::Vector2d> truth_at;
  std::map<long long, const Evaluation::FrameBoxTruth*> box_truth_at;
  if (o.evaluation) {
    for (const auto& [t, xy] : o.evaluation->actor_truth_per_frame) truth_at[std::llround(t * 1e6)] = xy;
    for (const auto& b : o.evaluation->box_truth_per_frame) box_truth_at[std::llround(b.t_s * 1e6)] = &b;
    for (const auto& s : o.evaluation->truth) {
      drone_series.push_back({{"t", s.t_s}, {"x", s.drone_W.x()}, {"y", s.drone_W.y()},
                              {"z", s.drone_W.z()}, {"actor_x", s.actor_W.x()},
                              {"actor_y", s.actor_W.y()}, {"clearance_m", s.clearance_m}});
    }
  }
  for (const auto& f : r.frames) {
    json a = {{"t", f.timestamp}, {"tracked", f.tracked}, {"valid", f.estimate_valid}};
    if (f.estimate_valid) {
      a["est"] = {f.estimate_W.x(), f.estimate_W.y()};
      a["est_v"] = {f.estimate_velocity_W.x(), f.estimate_velocity_W.y()};
      a["est_yaw"] = f.estimate_yaw_rad;
    }
    if (const auto it = truth_at.find(std::llround(f.timestamp * 1e6)); it != truth_at.end()) {
      a["truth"] = {it->second.x(), it->second.y()};
    }
    if (f.box_px) a["box_px"] = {f.box_px->x, f.box_px->y, f.box_px->width, f.box_px->height};
    if (const auto it = box_truth_at.find(std::llround(f.timestamp * 1e6)); it != box_truth_at.end()) {
      const Evaluation::FrameBoxTruth& b = *it->second;
      if (b.true_box_px) {
        a["true_box_px"] = {b.true_box_px->x, b.true_box_px->y, b.true_box_px->width,
                            b.true_box_px->height};
      }
      a["iou"] = b.iou;
    }
    actor_series.push_back(std::move(a));
  }
  j["series"] = {{"plans", plans_series}, {"actor", actor_series}, {"drone", drone_series}};
  j["options"] = {{"lidar", options.lidar}, {"hover", options.hover}, {"camera", options.camera}, {"flight", options.flight},
                  {"realtime", options.realtime}};
  j["config"] = {{"planner", ctx.planner_config.empty() ? config.planner.toString()
                                                        : ctx.planner_config},
                 {"source", config.source}};

  const std::string text = j.dump(2);
  writeFileAtomic((fs::path(options.out_dir) / "report.json").string(), text + "\n");
  if (options.write_pictures) {
    drawTopDown(o, world, (fs::path(options.out_dir) / "topdown.png").string());
    drawTimeline(o, (fs::path(options.out_dir) / "timeline.png").string());
  }
  return text;
}

}  // namespace cinepilot::app
