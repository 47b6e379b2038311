#include "cinepilot/sim/actor_simulator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "cinepilot/core/frames.hpp"

namespace cinepilot::sim {

ActorSimulator::ActorSimulator(const ActorSpec& spec, const Config& config) : spec_(spec), config_(config) {
  if (spec_.path.size() < 2) throw std::invalid_argument("actor.path: needs at least 2 points");
  if (!(spec_.speed_mps > 0) || !std::isfinite(spec_.speed_mps))
    throw std::invalid_argument("actor.speed: must be > 0");
  pts_ = spec_.path;
  if (spec_.loop) pts_.push_back(spec_.path.front());
  cumulative_.assign(1, 0.0);
  for (std::size_t i = 1; i < pts_.size(); ++i) cumulative_.push_back(cumulative_.back() + (pts_[i] - pts_[i - 1]).norm());
  if (!(cumulative_.back() > 1e-6)) throw std::invalid_argument("actor.path: has zero length");
  const Eigen::Vector2d d = pathDirection(0);
  state_.position_W = Eigen::Vector3d(pts_[0].x(), pts_[0].y(), centreHeightM());
  state_.yaw_rad = std::atan2(d.y(), d.x());
  state_.speed_mps = spec_.speed_mps;
  state_.velocity_W = Eigen::Vector3d(d.x(), d.y(), 0) * spec_.speed_mps;
}

double ActorSimulator::centreHeightM() const {
  switch (spec_.kind) {
    case ActorKind::kPerson: return config_.person_centre_height_m;
    case ActorKind::kBicycle: return config_.bicycle_centre_height_m;
    case ActorKind::kCar: return config_.car_centre_height_m;
  }
  return 1.0;
}

double ActorSimulator::wrapS(double s) const {
  const double L = cumulative_.back();
  if (spec_.loop) {
    s = std::fmod(s, L);
    if (s < 0) s += L;
    return s;
  }
  return std::clamp(s, 0.0, L);
}

Eigen::Vector2d ActorSimulator::pathPoint(double s) const {
  s = wrapS(s);
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), s);
  const std::size_t i = std::min<std::size_t>(std::max<std::ptrdiff_t>(it - cumulative_.begin(), 1), pts_.size() - 1);
  const double seg = cumulative_[i] - cumulative_[i - 1];
  const double u = seg > 0 ? (s - cumulative_[i - 1]) / seg : 0.0;
  return pts_[i - 1] + std::clamp(u, 0.0, 1.0) * (pts_[i] - pts_[i - 1]);
}

Eigen::Vector2d ActorSimulator::pathDirection(double s) const {
  s = wrapS(s);
  auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), s);
  std::size_t i = std::min<std::size_t>(std::max<std::ptrdiff_t>(it - cumulative_.begin(), 1), pts_.size() - 1);
  while (i + 1 < pts_.size() && (pts_[i] - pts_[i - 1]).norm() < 1e-9) ++i;
  return (pts_[i] - pts_[i - 1]).normalized();
}

double ActorSimulator::closestArcLength(const Eigen::Vector2d& p) const {
  double best_d = std::numeric_limits<double>::infinity(), best_s = 0;
  for (std::size_t i = 1; i < pts_.size(); ++i) {
    const Eigen::Vector2d ab = pts_[i] - pts_[i - 1];
    const double len2 = ab.squaredNorm();
    const double u = len2 > 0 ? std::clamp((p - pts_[i - 1]).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double d = (p - (pts_[i - 1] + u * ab)).norm();
    if (d < best_d) {
      best_d = d;
      best_s = cumulative_[i - 1] + u * std::sqrt(len2);
    }
  }
  return best_s;
}

void ActorSimulator::step(double dt) {
  if (!(dt > 0) || !std::isfinite(dt)) return;
  const int n = std::max(1, static_cast<int>(std::ceil(dt / config_.max_substep_s - 1e-9)));
  for (int i = 0; i < n; ++i) substep(dt / n);
  state_.time_s += dt;
}

void ActorSimulator::substep(double dt) {
  const double L = cumulative_.back();
  const double v_cruise = spec_.speed_mps;
  ActorState& st = state_;
  const Eigen::Vector2d p_prev = st.position_W.head<2>();

  if (spec_.kind == ActorKind::kPerson) {
    // Exactly on the polyline; brake near the end of an open path.
    double v = v_cruise;
    if (!spec_.loop) {
      const double remaining = L - s_;
      v = std::min(v, std::sqrt(std::max(0.0, 2 * config_.max_longitudinal_accel_mps2 * remaining)));
      if (remaining <= 1e-6) v = 0;
    }
    s_ = spec_.loop ? s_ + v * dt : std::min(L, s_ + v * dt);
    const Eigen::Vector2d p = pathPoint(s_);
    st.position_W.head<2>() = p;
    const Eigen::Vector2d vel = (p - p_prev) / dt;
    st.speed_mps = vel.norm();
    if (st.speed_mps > 1e-3) {
      const double target = std::atan2(vel.y(), vel.x());
      const double alpha = 1.0 - std::exp(-dt / config_.person_heading_tau_s);
      const double dyaw = alpha * wrapAngle(target - st.yaw_rad);
      st.yaw_rad = wrapAngle(st.yaw_rad + dyaw);
      st.yaw_rate_radps = dyaw / dt;
    } else {
      st.yaw_rate_radps = 0;
    }
    st.velocity_W = Eigen::Vector3d(vel.x(), vel.y(), 0);
    st.finished = !spec_.loop && s_ >= L - 1e-6;
    st.gait_phase_rad = std::fmod(st.gait_phase_rad + dt * st.speed_mps / 0.75 * M_PI, 2 * M_PI);
    return;
  }

  // Vehicles: pure pursuit on a unicycle.
  const double max_rate = spec_.kind == ActorKind::kCar ? config_.car_max_yaw_rate_radps
                                                        : config_.bicycle_max_yaw_rate_radps;
  // Progress: closest point in a window ahead of the current progress (no jumps across loops).
  {
    double best_d = std::numeric_limits<double>::infinity(), best_s = s_;
    const double window = std::max(5.0, 3 * v_cruise * dt + 2.0);
    const int samples = 40;
    for (int k = 0; k <= samples; ++k) {
      const double s = s_ - 1.0 + (window + 1.0) * k / samples;
      if (!spec_.loop && (s < 0 || s > L)) continue;
      const double d = (pathPoint(s) - p_prev).norm();
      if (d < best_d) {
        best_d = d;
        best_s = s;
      }
    }
    s_ = std::max(s_, best_s);
  }
  const double look = std::max(config_.lookahead_min_m, config_.lookahead_s * v_cruise);
  const double remaining = spec_.loop ? std::numeric_limits<double>::infinity() : L - s_;
  Eigen::Vector2d target = pathPoint(s_ + look);
  if (!spec_.loop && remaining < look) target = pts_.back();
  const Eigen::Vector2d to_target = target - p_prev;
  const double dist = to_target.norm();
  double curvature = 0;
  if (dist > 1e-6) {
    const double alpha = wrapAngle(std::atan2(to_target.y(), to_target.x()) - st.yaw_rad);
    curvature = 2 * std::sin(alpha) / std::max(dist, 1e-3);
  }
  // Speed: cruise, limited by lateral acceleration in the curve and by braking to the end.
  double v_target = v_cruise;
  if (std::abs(curvature) > 1e-6) v_target = std::min(v_target, std::sqrt(config_.max_lateral_accel_mps2 / std::abs(curvature)));
  if (!spec_.loop) {
    const double end_dist = (pts_.back() - p_prev).norm();
    v_target = std::min(v_target, std::sqrt(2 * config_.max_longitudinal_accel_mps2 * std::max(0.0, end_dist - 0.05)));
    if (remaining < 0.1 && end_dist < 0.3) v_target = 0;
  }
  v_target = std::max(v_target, 0.0);
  const double dv = std::clamp(v_target - st.speed_mps, -config_.max_longitudinal_accel_mps2 * dt,
                               config_.max_longitudinal_accel_mps2 * dt);
  st.speed_mps = std::max(0.0, st.speed_mps + dv);
  const double rate = std::clamp(st.speed_mps * curvature, -max_rate, max_rate);
  st.yaw_rad = wrapAngle(st.yaw_rad + rate * dt);
  st.yaw_rate_radps = rate;
  const Eigen::Vector2d dir(std::cos(st.yaw_rad), std::sin(st.yaw_rad));
  st.position_W.head<2>() = p_prev + dir * st.speed_mps * dt;
  st.velocity_W = Eigen::Vector3d(dir.x(), dir.y(), 0) * st.speed_mps;
  st.finished = !spec_.loop && st.speed_mps < 1e-3 && (pts_.back() - st.position_W.head<2>()).norm() < 0.5;
  const double wheel_radius = spec_.kind == ActorKind::kCar ? 0.33 : 0.35;
  st.gait_phase_rad = std::fmod(st.gait_phase_rad + dt * st.speed_mps / wheel_radius, 2 * M_PI);
}

std::vector<Primitive> actorShapes(const ActorState& state, ActorKind kind) {
  const Eigen::Vector3d& c = state.position_W;
  if (!c.allFinite()) return {};
  if (kind == ActorKind::kPerson) {
    const double ground = c.z() - 1.0;
    return {Capsule{Eigen::Vector3d(c.x(), c.y(), ground + 0.25), Eigen::Vector3d(c.x(), c.y(), ground + 1.55), 0.25}};
  }
  const bool car = kind == ActorKind::kCar;
  const double half_len = car ? 2.1 : 0.9, half_wid = car ? 0.9 : 0.3, height = car ? 1.5 : 1.8;
  const double ground = c.z() - (car ? 0.75 : 1.0);
  const double cy = std::abs(std::cos(state.yaw_rad)), sy = std::abs(std::sin(state.yaw_rad));
  const double ex = half_len * cy + half_wid * sy, ey = half_len * sy + half_wid * cy;
  return {Box{Eigen::Vector3d(c.x() - ex, c.y() - ey, ground + 0.02), Eigen::Vector3d(c.x() + ex, c.y() + ey, ground + height)}};
}

}  // namespace cinepilot::sim
