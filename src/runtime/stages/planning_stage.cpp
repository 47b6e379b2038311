#include "cinepilot/runtime/stages/planning_stage.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "cinepilot/control/trajectory_follower.hpp"
#include "cinepilot/core/frames.hpp"
#include "cinepilot/core/log.hpp"

namespace cinepilot::runtime {

ActorForecast rebaseForecast(const ActorForecast& f, double t_now, int n, double dt) {
  ActorForecast out;
  out.t0 = t_now;
  out.dt = dt;
  const int m = static_cast<int>(f.poses.size());
  if (m == 0 || n < 0 || !(f.dt > 0)) return out;
  out.poses.reserve(n + 1);
  for (int i = 0; i <= n; ++i) {
    const double u = std::max(0.0, (t_now + i * dt - f.t0) / f.dt);
    const int k = std::min(static_cast<int>(std::floor(u)), m - 1);
    if (k >= m - 1) {
      // Extrapolate with the last segment's velocity (the filter's forecast is already
      // model-based; this only covers the few poses a late forecast is short of).
      Eigen::Vector4d p = f.poses.back();
      if (m >= 2) {
        const Eigen::Vector4d v = (f.poses[m - 1] - f.poses[m - 2]) / f.dt;
        p.head<3>() += v.head<3>() * (u - (m - 1)) * f.dt;
      }
      out.poses.push_back(p);
      continue;
    }
    const double a = u - k;
    Eigen::Vector4d p = (1 - a) * f.poses[k] + a * f.poses[k + 1];
    p(3) = wrapAngle(f.poses[k](3) + a * wrapAngle(f.poses[k + 1](3) - f.poses[k](3)));
    out.poses.push_back(p);
  }
  return out;
}

PlanningStage::PlanningStage(const planning::PlannerConfig& planner, const Config& config)
    : config_(config),
      planner_config_(planner),
      unstick_config_(planner),
      planner_(planner),
      certifier_(planning::ObstacleCostConfig{planner.epsilon_obstacle_m,
                                              planner.obstacle_samples_per_segment, planner.dt, 0.0,
                                              planner.obstacle_sample_spacing_m}) {
  if (!(config.unstick_clearance_m >= 0) || !std::isfinite(config.unstick_clearance_m)) {
    throw std::invalid_argument("PlanningStage: unstick_clearance_m must be >= 0, got " +
                                std::to_string(config.unstick_clearance_m));
  }
  if (!(config.unstick_refusal > 0 && config.unstick_refusal <= 1)) {
    throw std::invalid_argument("PlanningStage: unstick_refusal must be in (0, 1], got " +
                                std::to_string(config.unstick_refusal));
  }
  if (!(config.unstick_below_speed_mps > 0)) {
    throw std::invalid_argument("PlanningStage: unstick_below_speed_mps must be > 0, got " +
                                std::to_string(config.unstick_below_speed_mps));
  }
  unstick_config_.escalate_below_clearance_m =
      std::max(planner.escalate_below_clearance_m, config.unstick_clearance_m);
  if (unstick_config_.obstacle_escalations < 1) unstick_config_.obstacle_escalations = 1;
  if (auto err = unstick_config_.validate()) {
    throw std::invalid_argument("PlanningStage: unstick planner config: " + *err);
  }
}

PlanningStage::Output PlanningStage::step(const Input& in) {
  Output out;
  if (!config_.enabled) return out;
  if (!in.estimate || in.estimate->forecast.poses.size() < 2) {
    ++counters_.no_estimate;
    return out;
  }
  if (in.timestamp - in.estimate->timestamp > config_.max_estimate_age_s) {
    ++counters_.stale_estimate;
    return out;
  }
  if (!in.map || !in.map->field) {
    ++counters_.no_map;
    return out;
  }
  if (in.timestamp - in.map->timestamp > config_.max_map_age_s) {
    ++counters_.stale_map;
    return out;
  }
  const ActorForecast f =
      rebaseForecast(in.estimate->forecast, in.timestamp, planner_config_.n, planner_config_.dt);
  // The start velocity (Config::reference_velocity_tolerance_mps). A non-finite velocity
  // estimate plans from rest rather than not at all.
  Eigen::Vector3d v0 =
      in.state.velocity_W.allFinite() ? in.state.velocity_W : Eigen::Vector3d::Zero();
  if (planner_config_.start_velocity_continuity && previous_ && previous_->size() > 0) {
    // The previous plan's velocity now, as the follower samples it (segment velocity).
    const control::TrajectorySample ref = control::sampleTrajectory(
        *previous_, in.timestamp, control::Interpolation::kLinear, &previous_start_W_);
    if (!ref.past_end && ref.velocity_W.allFinite() &&
        (ref.velocity_W - v0).norm() <= config_.reference_velocity_tolerance_mps) {
      v0 = ref.velocity_W;
    }
  }
  // Unsticking (Config::unstick_*): only the escalation keys differ, so the planner keeps its
  // factor of M across the switch.
  const bool unstick = config_.unstick_clearance_m > 0 &&
                       in.follower_refusal >= config_.unstick_refusal &&
                       in.state.velocity_W.norm() < config_.unstick_below_speed_mps;
  if (unstick != unsticking_) {
    planner_.setConfig(unstick ? unstick_config_ : planner_config_);
    unsticking_ = unstick;
  }
  if (unstick) ++counters_.unstick;
  const planning::PlanResult r = planner_.plan(in.state.position_W, f, config_.shot, *in.map->field,
                                               previous_ ? &*previous_ : nullptr, v0);
  PlanRecord rec;
  rec.timestamp = in.timestamp;
  rec.solve_ms = r.solve_ms;
  rec.iterations = r.iterations;
  rec.status = r.status;
  rec.smooth = r.cost.smooth;
  rec.shot = r.cost.shot;
  rec.obstacle = r.cost.obstacle;
  rec.occlusion = r.cost.occlusion;
  rec.total = r.cost.total;
  rec.min_clearance_map_m = r.min_clearance_m;
  rec.obstacle_escalations = r.obstacle_escalations;
  rec.unstick = unstick;
  if (r.status == planning::PlanStatus::InvalidInput) {
    log::warn("planner: {}", r.message);
    ++counters_.invalid_input;
    previous_.reset();
    out.record = rec;
    return out;
  }
  previous_ = r.trajectory;
  previous_start_W_ = in.state.position_W;
  Trajectory flown = r.trajectory;
  if (!r.path_certified_clear) {
    // Never fly a plan that crosses a known obstacle or unknown space, but its certified
    // beginning may be flown: the longest prefix q0 -> q_1 .. q_k that is certified
    // (certification of a prefix is implied by that of a longer one, so bisect).
    const int min_k =
        config_.min_certified_prefix_s > 0
            ? static_cast<int>(std::ceil(config_.min_certified_prefix_s / flown.dt - 1e-9))
            : flown.size() + 1;
    int lo = 0, hi = flown.size();  // prefix lo is certified (0: nothing), hi is not
    if (min_k <= flown.size()) {
      while (hi - lo > 1) {
        const int mid = (lo + hi) / 2;
        if (certifier_.pathCertifiedClear(flown.waypoints.topRows(mid), in.state.position_W,
                                          *in.map->field)) {
          lo = mid;
        } else {
          hi = mid;
        }
      }
    }
    if (lo < min_k) {
      log::debug("planner: not certified at t={:.2f}: q0 d={:.2f} prefix {} (q1 d={:.2f})",
                 in.timestamp, in.map->field->distance(in.state.position_W), lo,
                 in.map->field->distance(flown.waypoints.row(0).transpose()));
      ++counters_.not_certified;
      // Do not warm-start the next plan from one that cannot be flown even in part: near a
      // trunk the warm start kept the planner in the same minimum through the trunk and the
      // drone held there for 50 s (forest_biker); the next plan starts cold.
      previous_.reset();
      out.record = rec;
      return out;
    }
    flown.waypoints.conservativeResize(lo, Eigen::NoChange);
    if (!flown.yaw.empty()) flown.yaw.resize(static_cast<std::size_t>(lo));
    ++counters_.published_prefix;
  }
  rec.certified_clear = r.path_certified_clear;  // a prefix is published, the plan was not
  ++counters_.published;
  out.record = rec;
  auto planned = std::make_shared<PlannedTrajectory>();
  planned->timestamp = in.timestamp;
  planned->trajectory = std::move(flown);
  planned->q0_W = in.state.position_W;
  out.publish = std::move(planned);
  return out;
}

}  // namespace cinepilot::runtime
