#include "cinepilot/control/trajectory_follower.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "cinepilot/core/frames.hpp"

namespace cinepilot::control {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Slack on the path check so a vehicle sliding along an obstacle at constant distance is not
// refused for rounding noise.
constexpr double kPathToleranceM = 1e-6;

// Knot k of the trajectory (k = 0..n): q_0 = start, q_k = waypoints.row(k-1). Indices outside
// [0, n] are extrapolated linearly from the two nearest knots.
struct Knots {
  const Trajectory& trajectory;
  Eigen::Vector3d q0;
  int n;

  Eigen::Vector3d at(int k) const {
    if (k < 0) return 2.0 * at(0) - at(1);
    if (k > n) return 2.0 * at(n) - at(n - 1);
    if (k == 0) return q0;
    return trajectory.waypoints.row(k - 1).transpose();
  }
};

double yawKnot(const Trajectory& trajectory, int k) {
  return trajectory.yaw[static_cast<std::size_t>(std::max(k, 1) - 1)];
}

bool finite(const Eigen::Vector3d& v) { return v.allFinite(); }

}  // namespace

std::string_view toString(FollowStatus status) {
  switch (status) {
    case FollowStatus::kTracking: return "tracking";
    case FollowStatus::kEndOfTrajectory: return "end_of_trajectory";
    case FollowStatus::kHoldNoTrajectory: return "hold_no_trajectory";
    case FollowStatus::kHoldStale: return "hold_stale";
    case FollowStatus::kHoldInvalidTrajectory: return "hold_invalid_trajectory";
    case FollowStatus::kHoldInvalidInput: return "hold_invalid_input";
    case FollowStatus::kHoldNoMap: return "hold_no_map";
    case FollowStatus::kHoldUnsafeSetpoint: return "hold_unsafe_setpoint";
    case FollowStatus::kHoldUnsafePath: return "hold_unsafe_path";
    case FollowStatus::kGuardBrake: return "guard_brake";
    case FollowStatus::kGuardSlide: return "guard_slide";
    case FollowStatus::kCount: return "count";
  }
  return "unknown";
}

TrajectorySample sampleTrajectory(const Trajectory& trajectory, double t_s,
                                  Interpolation interpolation, const Eigen::Vector3d* q0_W) {
  const int n = trajectory.size();
  TrajectorySample out;
  if (n <= 0 || !(trajectory.dt > 0)) {
    return out;
  }
  Eigen::Vector3d q0;
  if (q0_W != nullptr) {
    q0 = *q0_W;
  } else if (n >= 2) {
    q0 = 2.0 * trajectory.waypoints.row(0).transpose() - trajectory.waypoints.row(1).transpose();
  } else {
    q0 = trajectory.waypoints.row(0).transpose();
  }
  const Knots knots{trajectory, q0, n};
  out.has_yaw = !trajectory.yaw.empty();

  const double dt = trajectory.dt;
  const double s = std::isfinite(t_s) ? (t_s - trajectory.t0) / dt : 0.0;
  if (s > n) {
    out.position_W = knots.at(n);
    out.velocity_W.setZero();
    out.past_end = true;
    if (out.has_yaw) out.yaw_rad = wrapAngle(yawKnot(trajectory, n));
    return out;
  }
  const double s_clamped = std::max(s, 0.0);
  const int k = std::min(static_cast<int>(std::floor(s_clamped)), n - 1);
  const double u = s_clamped - k;

  const Eigen::Vector3d p1 = knots.at(k);
  const Eigen::Vector3d p2 = knots.at(k + 1);
  if (interpolation == Interpolation::kLinear) {
    out.position_W = p1 + u * (p2 - p1);
    out.velocity_W = (p2 - p1) / dt;
  } else {
    // Cubic Hermite on the unit interval with Catmull-Rom tangents (per unit of u).
    const Eigen::Vector3d m1 = 0.5 * (p2 - knots.at(k - 1));
    const Eigen::Vector3d m2 = 0.5 * (knots.at(k + 2) - p1);
    const double u2 = u * u, u3 = u2 * u;
    out.position_W = (2 * u3 - 3 * u2 + 1) * p1 + (u3 - 2 * u2 + u) * m1 +
                     (-2 * u3 + 3 * u2) * p2 + (u3 - u2) * m2;
    out.velocity_W = ((6 * u2 - 6 * u) * p1 + (3 * u2 - 4 * u + 1) * m1 +
                      (-6 * u2 + 6 * u) * p2 + (3 * u2 - 2 * u) * m2) /
                     dt;
  }
  if (out.has_yaw) {
    const double y1 = yawKnot(trajectory, k);
    const double dy = wrapAngle(yawKnot(trajectory, k + 1) - y1);
    out.yaw_rad = wrapAngle(y1 + u * dy);
    out.yaw_rate_radps = dy / dt;
  }
  return out;
}

std::optional<std::string> TrajectoryFollower::Config::validate() const {
  std::ostringstream msg;
  if (!(rate_hz >= 20.0 && rate_hz <= 1000.0)) {
    msg << "control.rate_hz = " << rate_hz << " must be in [20, 1000] Hz";
  } else if (!(safety_margin_m > 0.0 && safety_margin_m <= 10.0)) {
    msg << "control.safety_margin_m = " << safety_margin_m << " must be in (0, 10] m";
  } else if (!(stale_timeout_s > 0.0 && stale_timeout_s <= 10.0)) {
    msg << "control.stale_timeout_s = " << stale_timeout_s << " must be in (0, 10] s";
  } else if (interpolation != Interpolation::kLinear && interpolation != Interpolation::kCubic) {
    msg << "control.interpolation = " << static_cast<int>(interpolation)
        << " must be linear or cubic";
  } else if (min_segment_samples < 1 || min_segment_samples > 1000) {
    msg << "control.min_segment_samples = " << min_segment_samples << " must be in [1, 1000]";
  } else if (max_segment_samples < min_segment_samples || max_segment_samples > 10000) {
    msg << "control.max_segment_samples = " << max_segment_samples
        << " must be in [min_segment_samples = " << min_segment_samples << ", 10000]";
  } else if (!(braking_decel_mps2 >= 0.0 && braking_decel_mps2 <= 50.0)) {
    msg << "control.braking_decel_mps2 = " << braking_decel_mps2 << ": must be in [0, 50]";
  } else if (!(braking_step_m > 0.0 && braking_step_m <= 5.0)) {
    msg << "control.braking_step_m = " << braking_step_m << ": must be in (0, 5]";
  } else if (!(max_feedforward_speed_mps > 0.0 && max_feedforward_speed_mps <= 50.0)) {
    msg << "control.max_feedforward_speed_mps = " << max_feedforward_speed_mps
        << " must be in (0, 50] m/s";
  } else if (!(slide_speed_mps >= 0.0 && slide_speed_mps <= 5.0)) {
    msg << "control.slide_speed_mps = " << slide_speed_mps << ": must be in [0, 5] m/s";
  } else if (!(slide_step_m > 0.0 && slide_step_m <= 5.0)) {
    msg << "control.slide_step_m = " << slide_step_m << ": must be in (0, 5] m";
  } else if (!(slide_after_hold_s >= 0.0 && slide_after_hold_s <= 60.0)) {
    msg << "control.slide_after_hold_s = " << slide_after_hold_s << ": must be in [0, 60] s";
  } else if (auto guard_error = guard.validate()) {
    return guard_error;
  } else {
    return std::nullopt;
  }
  return msg.str();
}

std::string TrajectoryFollower::Config::toString() const {
  std::ostringstream s;
  s << "control: rate_hz=" << rate_hz << " safety_margin_m=" << safety_margin_m
    << " stale_timeout_s=" << stale_timeout_s
    << " interpolation=" << (interpolation == Interpolation::kLinear ? "linear" : "cubic")
    << " require_map=" << (require_map ? "true" : "false") << " segment_samples=["
    << min_segment_samples << ", " << max_segment_samples << "]"
    << " max_feedforward_speed_mps=" << max_feedforward_speed_mps
    << " braking_decel_mps2=" << braking_decel_mps2 << " braking_step_m=" << braking_step_m
    << " slide_speed_mps=" << slide_speed_mps << " slide_step_m=" << slide_step_m
    << " slide_after_hold_s=" << slide_after_hold_s << " " << guard.toString();
  return s.str();
}

std::uint64_t TrajectoryFollower::Stats::holds() const {
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < kFollowStatusCount; ++i) {
    if (isHold(static_cast<FollowStatus>(i))) total += by_status[i];
  }
  return total;
}

namespace {
const TrajectoryFollower::Config& checked(const TrajectoryFollower::Config& config) {
  if (const auto error = config.validate()) {
    throw std::invalid_argument("TrajectoryFollower: " + *error);
  }
  return config;
}
}  // namespace

TrajectoryFollower::TrajectoryFollower(const Config& config)
    : config_(checked(config)), guard_(config_.guard) {
  resetStats();
}

void TrajectoryFollower::resetStats() {
  stats_ = Stats{};
  stats_.min_setpoint_clearance_m = std::numeric_limits<double>::infinity();
  stats_.guard_min_map_clearance_m = std::numeric_limits<double>::infinity();
}

TrajectoryFollower::Result TrajectoryFollower::hold(FollowStatus status, double now_s,
                                                    const VehicleState& state,
                                                    double clearance_m) {
  brake_point_W_.reset();
  if (!holding_) {
    holding_ = true;
    // Latch where we are; if the estimate is unusable keep the previous latch (or zero:
    // Setpoint::hold tells the vehicle to ignore the position anyway).
    if (finite(state.position_W)) hold_position_W_ = state.position_W;
    if (std::isfinite(state.yaw_rad)) hold_yaw_rad_ = wrapAngle(state.yaw_rad);
  }
  if (!std::isfinite(held_since_s_) && std::isfinite(now_s)) held_since_s_ = now_s;
  Result r;
  r.status = status;
  r.setpoint_clearance_m = clearance_m;
  r.guard_map_clearance_m = kNaN;
  r.setpoint.timestamp = std::isfinite(now_s) ? now_s : state.timestamp;
  r.setpoint.hold = true;
  r.setpoint.position_W = hold_position_W_;
  r.setpoint.velocity_W.setZero();
  r.setpoint.yaw_rad = hold_yaw_rad_;
  r.setpoint.yaw_rate_radps = 0;
  ++stats_.updates;
  ++stats_.by_status[static_cast<std::size_t>(status)];
  last_status_ = status;
  return r;
}

FollowStatus TrajectoryFollower::checkPath(const Eigen::Vector3d& from_W,
                                           const Eigen::Vector3d& to_W,
                                           const SignedDistanceField& map) const {
  const double length = (to_W - from_W).norm();
  if (length < 1e-9) {
    return FollowStatus::kTracking;
  }
  const double d_vehicle = map.distance(from_W);
  const double required = std::isfinite(d_vehicle)
                              ? std::min(config_.safety_margin_m, d_vehicle)
                              : config_.safety_margin_m;
  const double spacing =
      std::min(length / config_.min_segment_samples, config_.safety_margin_m);
  const int samples = std::clamp(static_cast<int>(std::ceil(length / spacing)),
                                 config_.min_segment_samples, config_.max_segment_samples);
  // j = samples is the setpoint itself, already checked by the caller.
  for (int j = 1; j < samples; ++j) {
    const double f = static_cast<double>(j) / samples;
    const double d = map.distance(from_W + f * (to_W - from_W));
    if (!std::isfinite(d) || d < required - kPathToleranceM) {
      return FollowStatus::kHoldUnsafePath;
    }
  }
  return FollowStatus::kTracking;
}

TrajectoryFollower::Result TrajectoryFollower::update(double now_s, const VehicleState& state,
                                                      const Trajectory* trajectory,
                                                      const SignedDistanceField* map,
                                                      const Eigen::Vector3d* q0_W) {
  const bool guard_on = config_.guard.enabled && map != nullptr;
  if (!std::isfinite(now_s) || !finite(state.position_W) || !std::isfinite(state.yaw_rad) ||
      (guard_on && !finite(state.velocity_W))) {
    return hold(FollowStatus::kHoldInvalidInput, now_s, state, kNaN);
  }
  if (trajectory == nullptr || trajectory->size() == 0) {
    return hold(FollowStatus::kHoldNoTrajectory, now_s, state, kNaN);
  }
  const Trajectory& traj = *trajectory;
  const bool yaw_ok = traj.yaw.empty() || traj.yaw.size() == static_cast<std::size_t>(traj.size());
  bool values_ok = std::isfinite(traj.t0) && std::isfinite(traj.dt) && traj.dt > 0 &&
                   traj.waypoints.allFinite() && (q0_W == nullptr || finite(*q0_W));
  for (const double y : traj.yaw) values_ok = values_ok && std::isfinite(y);
  if (!yaw_ok || !values_ok) {
    return hold(FollowStatus::kHoldInvalidTrajectory, now_s, state, kNaN);
  }
  const double age_s = now_s - traj.t0;
  if (age_s > config_.stale_timeout_s || -age_s > config_.stale_timeout_s) {
    return hold(FollowStatus::kHoldStale, now_s, state, kNaN);
  }
  if (map == nullptr && config_.require_map) {
    return hold(FollowStatus::kHoldNoMap, now_s, state, kNaN);
  }

  const TrajectorySample sample = sampleTrajectory(traj, now_s, config_.interpolation, q0_W);
  double clearance = kNaN;
  if (map != nullptr) {
    clearance = map->distance(sample.position_W);
    const FollowStatus refused = !std::isfinite(clearance) || clearance < config_.safety_margin_m
                                     ? FollowStatus::kHoldUnsafeSetpoint
                                     : checkPath(state.position_W, sample.position_W, *map);
    if (refused != FollowStatus::kTracking) {
      // Held in place for slide_after_hold_s by a refused plan: slide out until a plan passes
      // (a slide is not a hold, and only a tracked plan ends the run of held ticks).
      const bool held_long =
          std::isfinite(held_since_s_) && now_s - held_since_s_ >= config_.slide_after_hold_s;
      if (guard_on && held_long) {
        if (auto out = slideOut(now_s, state, sample, *map, clearance)) {
          brake_point_W_.reset();
          return *out;
        }
      }
      return hold(refused, now_s, state, clearance);
    }
  }

  holding_ = false;
  held_since_s_ = kNaN;
  Result r;
  r.status = sample.past_end ? FollowStatus::kEndOfTrajectory : FollowStatus::kTracking;
  r.setpoint_clearance_m = clearance;
  r.setpoint = plannedSetpoint(now_s, state, sample);
  const double speed = r.setpoint.velocity_W.norm();
  if (speed > config_.max_feedforward_speed_mps) {
    r.setpoint.velocity_W *= config_.max_feedforward_speed_mps / speed;
  }
  if (map != nullptr && config_.braking_decel_mps2 > 0) limitForBraking(state, *map, &r.setpoint);
  r.guard_map_clearance_m = kNaN;
  if (guard_on) guard(state, *map, &r);
  if (r.status != FollowStatus::kGuardBrake) brake_point_W_.reset();
  ++stats_.updates;
  ++stats_.by_status[static_cast<std::size_t>(r.status)];
  if (std::isfinite(clearance) && r.status != FollowStatus::kGuardBrake) {
    stats_.min_setpoint_clearance_m = std::min(stats_.min_setpoint_clearance_m, clearance);
  }
  last_status_ = r.status;
  return r;
}

void TrajectoryFollower::limitForBraking(const VehicleState& state, const SignedDistanceField& map,
                                         Setpoint* sp) {
  const Eigen::Vector3d v = state.velocity_W;
  const double speed = v.norm();
  if (!(speed > 0.5) || !finite(v)) return;
  const Eigen::Vector3d dir = v / speed;
  const double a = config_.braking_decel_mps2;
  // March along the direction of motion as far as the stopping distance of the faster of the
  // vehicle and the setpoint, and find where the map stops being clear by the margin.
  const double v_cmd = std::max(speed, sp->velocity_W.dot(dir));
  const double reach = v_cmd * v_cmd / (2 * a) + config_.braking_step_m;
  double free_m = reach;
  for (double s = config_.braking_step_m; s <= reach; s += config_.braking_step_m) {
    const double d = map.distance(state.position_W + s * dir);
    if (!std::isfinite(d) || d < config_.safety_margin_m) {
      free_m = s - config_.braking_step_m;
      break;
    }
  }
  double v_allowed = std::sqrt(2 * a * std::max(free_m, 0.0));
  if (config_.guard.enabled)
    v_allowed = std::min(v_allowed, guardSpeedLimit(state, map, dir, v_cmd));
  const double along = sp->velocity_W.dot(dir);
  if (along <= v_allowed) return;
  // Cut the velocity and the position lead along `dir` only: turning away stays allowed.
  sp->velocity_W -= (along - v_allowed) * dir;
  const double lead = (sp->position_W - state.position_W).dot(dir);
  const double lead_allowed = std::max(0.0, std::min(lead, v_allowed * 0.25));
  if (lead > lead_allowed) sp->position_W -= (lead - lead_allowed) * dir;
  ++stats_.speed_limited;
}

double TrajectoryFollower::guardSpeedLimit(const VehicleState& state,
                                           const SignedDistanceField& map,
                                           const Eigen::Vector3d& dir, double v_max) const {
  // The fastest speed along `dir` at which braking could still wait two more control periods:
  // one more than the guard's own test (step 5), so the governor slows the vehicle before the
  // guard has to stop it. The guard's stop is a straight line along the velocity, so a plan
  // that curves past a trunk at speed would otherwise run into a guard brake that ends at rest
  // in front of the trunk (forest_biker.yaml: 3-5 s stuck at each of four trees); cutting only
  // the speed along the motion leaves the turn, and the vehicle leaves the trunk's line slower.
  const double delay = config_.guard.latency_s + 2 * config_.period_s();
  auto safe = [&](double u) { return guard_.check(state.position_W, u * dir, delay, map).safe; };
  if (safe(v_max)) return v_max;
  double lo = 0, hi = v_max;  // hi is unsafe; lo is the answer when nothing is proven safe
  for (int i = 0; i < 10 && hi - lo > 0.05; ++i) {
    const double mid = 0.5 * (lo + hi);
    (safe(mid) ? lo : hi) = mid;
  }
  return lo;
}

}  // namespace cinepilot::control

namespace cinepilot::control {

bool TrajectoryFollower::guard(const VehicleState& state, const SignedDistanceField& map,
                               Result* r) {
  // May braking wait until the next tick? The next setpoint acts latency + period from now.
  const double latency = config_.guard.latency_s;
  const Eigen::Vector3d toward = r->setpoint.position_W - state.position_W;
  const StopCheck later = guard_.check(state.position_W, state.velocity_W,
                                       latency + config_.period_s(), map, std::nullopt, &toward);
  double seen = later.min_map_clearance_m;
  bool replaced = false;
  if (!later.safe) {
    // Brake now: the stop that starts when this setpoint acts.
    StopCheck stop =
        guard_.check(state.position_W, state.velocity_W, latency, map, std::nullopt, &toward);
    if (!stop.safe) {
      // The planned deceleration is not enough: the hardest stop the vehicle can do, if it
      // is better (safe, or violating later / by less).
      const StopCheck hard = guard_.check(state.position_W, state.velocity_W, latency, map,
                                          config_.guard.max_accel_mps2, &toward);
      seen = std::min(seen, hard.min_map_clearance_m);
      if (hard.safe || hard.worst_margin_m > stop.worst_margin_m) stop = hard;
      if (!stop.safe) ++stats_.guard_no_safe_stop;
    }
    seen = std::min(seen, stop.min_map_clearance_m);
    // Brake onto the rest point of the brake in progress unless this stop's lies nearer
    // along the velocity (brake_point_W_'s comment: a rest point recomputed every tick
    // recedes, and the vehicle does not slow down).
    if (brake_point_W_) {
      const double speed = state.velocity_W.norm();
      const Eigen::Vector3d dir =
          speed > 1e-3 ? Eigen::Vector3d(state.velocity_W / speed) : Eigen::Vector3d::Zero();
      if ((*brake_point_W_ - state.position_W).dot(dir) <=
          (stop.stop_point_W - state.position_W).dot(dir)) {
        stop.stop_point_W = *brake_point_W_;
      }
    }
    const Setpoint planned = r->setpoint;
    r->setpoint = StoppingGuard::brakeSetpoint(stop, planned.timestamp, planned.yaw_rad,
                                               planned.yaw_rate_radps);
    brake_point_W_ = stop.stop_point_W;
    r->status = FollowStatus::kGuardBrake;
    ++stats_.guard_interventions;
    replaced = true;
    if (slide(state, map, toward, later.recovery, planned, &r->setpoint)) {
      r->status = FollowStatus::kGuardSlide;
      ++stats_.guard_slides;
    }
  }
  r->guard_map_clearance_m = seen;
  if (std::isfinite(seen)) {
    stats_.guard_min_map_clearance_m = std::min(stats_.guard_min_map_clearance_m, seen);
  }
  return replaced;
}

}  // namespace cinepilot::control

namespace cinepilot::control {

bool TrajectoryFollower::slide(const VehicleState& state, const SignedDistanceField& map,
                               const Eigen::Vector3d& toward_W, bool inside,
                               const Setpoint& planned, Setpoint* out, bool push_away) const {
  // Only from (near) rest: a moving vehicle's stop follows its velocity, and the brake sent
  // instead brings it to rest first. "Near" = the speed the vehicle can change within the
  // latency, below which the guard judges the stop by the commanded direction.
  const double latency = config_.guard.latency_s + config_.period_s();
  const double dv = config_.guard.max_accel_mps2 * latency;
  if (!(config_.slide_speed_mps > 0) || state.velocity_W.norm() > dv || !toward_W.allFinite()) {
    return false;
  }
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  const double d0 = map.distance(state.position_W, &g);
  const double g_norm = g.norm();
  if (!std::isfinite(d0) || !g.allFinite() || g_norm < 0.2) return false;  // no clear "away"
  const Eigen::Vector3d away = g / g_norm;
  // The planned direction without its component into the obstacle; inside the required
  // clearance, plus a push away from it so the vehicle leaves that zone first.
  Eigen::Vector3d along = toward_W;
  const double into = along.dot(away);
  if (into < 0) along -= into * away;
  const double along_norm = along.norm();
  Eigen::Vector3d dir = along_norm > 1e-6 ? Eigen::Vector3d(along / along_norm)
                                          : Eigen::Vector3d::Zero();
  // A plan pointing straight at the obstacle has nothing to slide along: braking is the
  // answer (backing out alone would only oscillate against the plan's pull).
  if (along_norm < 0.1 * std::max(toward_W.norm(), 1e-9)) return false;
  if (inside && push_away) dir += away;
  if (dir.norm() < 1e-6) return false;
  dir.normalize();
  // The slide must pass the same guard as any motion (its stop, judged along `dir`) ...
  const Eigen::Vector3d v_cmd = dir * config_.slide_speed_mps;
  const StopCheck check = guard_.check(state.position_W, state.velocity_W, latency, map,
                                       std::nullopt, &v_cmd);
  if (!check.safe) return false;
  // ... and its whole segment must stay known free and keep the guard's clearance (inside
  // it: never get closer than the start), sampled at a quarter voxel at most.
  const double required = guard_.requiredClearance();
  const double base = inside ? d0 : required;
  const double step = config_.slide_step_m;
  const double spacing = std::max(0.05, 0.25 * std::max(config_.guard.map_resolution_m, 0.2));
  const int samples = std::max(2, static_cast<int>(std::ceil(step / spacing)));
  for (int i = 1; i <= samples; ++i) {
    const Eigen::Vector3d q = state.position_W + dir * (step * i / samples);
    const double d = map.distance(q);
    if (!std::isfinite(d) || d < base || !map.isKnownFree(q)) return false;
  }
  Setpoint sp = planned;
  sp.position_W = state.position_W + dir * step;
  sp.velocity_W = v_cmd;
  sp.hold = false;
  *out = sp;
  return true;
}

Setpoint TrajectoryFollower::plannedSetpoint(double now_s, const VehicleState& state,
                                             const TrajectorySample& sample) {
  Setpoint sp;
  sp.timestamp = now_s;
  sp.hold = false;
  sp.position_W = sample.position_W;
  sp.velocity_W = sample.velocity_W;
  sp.yaw_rad = sample.has_yaw ? sample.yaw_rad : wrapAngle(state.yaw_rad);
  sp.yaw_rate_radps = sample.has_yaw ? sample.yaw_rate_radps : 0.0;
  return sp;
}

std::optional<TrajectoryFollower::Result> TrajectoryFollower::slideOut(
    double now_s, const VehicleState& state, const TrajectorySample& sample,
    const SignedDistanceField& map, double setpoint_clearance_m) {
  // A vehicle inside the guard's required clearance whose plan the gate refuses (the setpoint
  // or the segment to it dips below the margin) would hold there for good when nothing it can
  // see changes: e.g. hovering at start-up in a one-voxel layer of known free space above
  // ground the LiDAR has not seen, where a plan 2 cm lower reads as "closer". The slide moves
  // it along the plan's direction without the part into the obstacle, plus away from it,
  // checked like the guard's own slide (never closer than the start, known free, its stop
  // proven by the guard).
  const double d_vehicle = map.distance(state.position_W);
  if (!std::isfinite(d_vehicle) || d_vehicle >= guard_.requiredClearance()) return std::nullopt;
  const Setpoint planned = plannedSetpoint(now_s, state, sample);
  // Away from the obstacle first; if that leaves known free space (the layer is one voxel
  // thick, unknown above and below), along the level set: the field must not drop either way.
  Result r;
  const Eigen::Vector3d toward = sample.position_W - state.position_W;
  if (!slide(state, map, toward, true, planned, &r.setpoint, true) &&
      !slide(state, map, toward, true, planned, &r.setpoint, false)) {
    return std::nullopt;
  }
  holding_ = false;
  r.status = FollowStatus::kGuardSlide;
  r.setpoint_clearance_m = setpoint_clearance_m;
  r.guard_map_clearance_m = d_vehicle;
  ++stats_.guard_interventions;
  ++stats_.guard_slides;
  stats_.guard_min_map_clearance_m = std::min(stats_.guard_min_map_clearance_m, d_vehicle);
  ++stats_.updates;
  ++stats_.by_status[static_cast<std::size_t>(r.status)];
  last_status_ = r.status;
  return r;
}

}  // namespace cinepilot::control
