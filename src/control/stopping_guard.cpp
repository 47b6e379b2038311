#include "cinepilot/control/stopping_guard.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace cinepilot::control {

namespace {

// Below this speed the direction of motion is meaningless; the stop is then a small ball.
constexpr double kMinSpeedMps = 1e-6;

}  // namespace

std::optional<std::string> StoppingGuardConfig::validate() const {
  std::ostringstream msg;
  if (!(map_resolution_m >= 0.0 && map_resolution_m <= 5.0)) {
    msg << "control.guard.map_resolution_m = " << map_resolution_m << ": must be in [0, 5] m";
  } else if (!(drone_radius_m >= 0.0 && drone_radius_m <= 5.0)) {
    msg << "control.guard.drone_radius_m = " << drone_radius_m << ": must be in [0, 5] m";
  } else if (!(max_accel_mps2 > 0.0 && max_accel_mps2 <= 50.0)) {
    msg << "control.guard.max_accel_mps2 = " << max_accel_mps2 << ": must be in (0, 50] m/s^2";
  } else if (!(decel_mps2 > 0.0 && decel_mps2 <= max_accel_mps2)) {
    msg << "control.guard.decel_mps2 = " << decel_mps2
        << ": must be in (0, max_accel_mps2 = " << max_accel_mps2 << "] m/s^2";
  } else if (!(latency_s >= 0.0 && latency_s <= 1.0)) {
    msg << "control.guard.latency_s = " << latency_s << ": must be in [0, 1] s";
  } else if (max_samples < 16 || max_samples > 100000) {
    msg << "control.guard.max_samples = " << max_samples << ": must be in [16, 100000]";
  } else {
    return std::nullopt;
  }
  return msg.str();
}

std::string StoppingGuardConfig::toString() const {
  std::ostringstream s;
  s << "guard.enabled=" << (enabled ? "true" : "false")
    << " guard.map_resolution_m=" << map_resolution_m << " guard.drone_radius_m=" << drone_radius_m
    << " guard.decel_mps2=" << decel_mps2 << " guard.max_accel_mps2=" << max_accel_mps2
    << " guard.latency_s=" << latency_s << " guard.max_samples=" << max_samples;
  return s.str();
}

StoppingGuard::StoppingGuard(const Config& config) : config_(config) {
  if (const auto error = config_.validate()) {
    throw std::invalid_argument("StoppingGuard: " + *error);
  }
}

double StoppingGuard::mapErrorBound() const {
  // Surface side: the nearest border voxel centre is at most h (half a voxel diagonal) from
  // the surface point inside that voxel. Query side: the field at a point between voxel
  // centres is the trilinear mean of the centres' distances, which exceeds the distance to
  // the nearest centre set by at most sum_i w_i |c_i - q|^2 / (2 f) <= 3 res^2 / (8 f)
  // (and never by more than h); only points with f >= r + h matter (others cannot pass), so
  // the term is taken there. Measured: 0.90 m at 1 m, where h alone is 0.87 m.
  const double res = config_.map_resolution_m;
  if (!(res > 0)) return 0.0;
  const double h = 0.5 * std::sqrt(3.0) * res;
  return h + std::min(h, 3.0 * res * res / (8.0 * (config_.drone_radius_m + h)));
}

StopCheck StoppingGuard::check(const Eigen::Vector3d& p, const Eigen::Vector3d& v,
                               double delay_s, const SignedDistanceField& map,
                               std::optional<double> decel_mps2,
                               const Eigen::Vector3d* slow_direction_W) const {
  StopCheck out;
  const double a_b = decel_mps2.value_or(config_.decel_mps2);
  if (!p.allFinite() || !v.allFinite() || !std::isfinite(delay_s) || delay_s < 0 ||
      !(a_b > 0) || !std::isfinite(a_b)) {
    out.stop_point_W = p.allFinite() ? p : Eigen::Vector3d::Zero();
    out.worst_margin_m = -std::numeric_limits<double>::infinity();
    return out;
  }
  const double a_max = config_.max_accel_mps2;
  const double u = v.norm();
  const double dv = a_max * delay_s;
  Eigen::Vector3d dir = u > kMinSpeedMps ? Eigen::Vector3d(v / u) : Eigen::Vector3d::UnitX();
  // Too slow for the velocity to say where the vehicle goes: look where it is sent.
  if (u <= dv && slow_direction_W != nullptr && slow_direction_W->allFinite() &&
      slow_direction_W->norm() > kMinSpeedMps) {
    dir = slow_direction_W->normalized();
  }

  // Worst case over the delay: |a| <= a_max in any direction. The position then deviates
  // from constant velocity by at most rho, the speed grows by at most a_max * delay and the
  // direction turns by at most theta (sin theta = a_max delay / u). `chord` = |d' - dir| for
  // any such direction d'; 2 when the vehicle is so slow that it may end up going anywhere.
  const double rho = 0.5 * a_max * delay_s * delay_s;
  const double chord = u > dv ? std::sqrt(2.0 * (1.0 - std::sqrt(1.0 - (dv / u) * (dv / u))))
                              : 2.0;
  const double coast = u * delay_s;
  const double u_onset = u + dv;
  const double brake_len = u_onset * u_onset / (2.0 * a_b);
  out.length_m = coast + brake_len;
  out.stop_point_W = p + v * delay_s + dir * (u * u / (2.0 * a_b));
  // Tube radius around the nominal line at arc length s: rho over the coast, then widening
  // with the possible change of direction (every point of any feasible stop is within w(s)
  // of the nominal point at s, see the file comment).
  auto width = [&](double s) { return rho + std::max(0.0, s - coast) * chord; };

  const double required = requiredClearance();
  const double res = config_.map_resolution_m;
  // Smallest step: a ball smaller than this is not worth another query; treated as a
  // violation in the normal mode (it raises the kept clearance by at most this).
  const double floor_m = std::max(0.02 * res, 0.01);
  const double slope = 1.0 + chord;

  const double d0 = map.distance(p);
  if (!std::isfinite(d0)) {
    out.samples = 1;
    out.worst_margin_m = -std::numeric_limits<double>::infinity();
    out.violation_at_m = 0;
    return out;
  }
  // Recovery is a relative test, not a proof: sample at least every quarter voxel there.
  const double recovery_step = std::max(0.25 * res, 0.05);
  const bool start_known = map.isKnownFree(p);

  // One walk along the nominal line; `recovery` selects the rule (see the header).
  auto walk = [&](bool recovery) {
    StopCheck w = out;
    w.recovery = recovery;
    const double base = recovery ? d0 : required;
    double s = 0;
    double d = d0;
    for (int i = 0;; ++i) {
      if (i > 0) d = map.distance(p + dir * s);
      ++w.samples;
      const Eigen::Vector3d q = p + dir * s;
      const double margin = recovery ? d - base : d - base - width(s);
      if (std::isfinite(d)) w.min_map_clearance_m = std::min(w.min_map_clearance_m, d);
      w.worst_margin_m = std::min(
          w.worst_margin_m, std::isfinite(d) ? margin : -std::numeric_limits<double>::infinity());
      // Unknown space is an obstacle. In recovery from a start the field itself does not call
      // known free (the vehicle inside a freshly seen border voxel), only the distance rule
      // applies.
      const bool known = std::isfinite(d) && (map.isKnownFree(q) || (recovery && !start_known));
      const bool sample_ok = recovery ? margin >= 0 : margin >= floor_m * slope;
      if (!known || !sample_ok) {
        w.violation_at_m = s;
        return w;
      }
      if (s >= w.length_m) break;
      double step = margin / slope;
      if (recovery) step = std::max(step, recovery_step);
      s = std::min(s + step, w.length_m);
      if (w.samples >= config_.max_samples) {  // not proven within the budget: unsafe
        w.violation_at_m = s;
        return w;
      }
    }
    w.safe = true;
    return w;
  };

  if (d0 - rho < required + floor_m * slope) {
    // Already inside the requirement (a new obstacle, a drift): allow a stop whose nominal
    // line never gets closer than the start, so the vehicle can move out instead of being
    // frozen in place. No tolerance: any slack would let it ratchet inwards tick by tick.
    return walk(true);
  }
  StopCheck proof = walk(false);
  // A vehicle near rest may end up going anywhere (chord 2), so its short stop is a ball that
  // grows at `slope` per metre: no stop can be proven from a start closer to the requirement
  // than that ball needs (at most slope * (coast + (2 dv)^2 / (2 a_b)), 0.2 m at 50 Hz). From
  // such a start a failed proof falls back to the recovery rule, else a vehicle that came to
  // rest just outside the requirement is braked on every tick for good (forest_biker.yaml at
  // t = 40 s: at rest 0.07 m outside it, 2500 brakes, and no slide, whose stop failed the
  // same way). Starts the proof accepts are unchanged.
  const double band = u <= dv ? slope * out.length_m : 0.0;
  if (!proof.safe && d0 - rho < required + floor_m * slope + band) {
    StopCheck relative = walk(true);
    relative.samples += proof.samples;
    return relative;
  }
  return proof;
}

Setpoint StoppingGuard::brakeSetpoint(const StopCheck& stop, double timestamp_s, double yaw_rad,
                                      double yaw_rate_radps) {
  Setpoint sp;
  sp.timestamp = timestamp_s;
  sp.position_W = stop.stop_point_W;
  sp.velocity_W.setZero();
  sp.yaw_rad = yaw_rad;
  sp.yaw_rate_radps = yaw_rate_radps;
  sp.hold = false;
  return sp;
}

}  // namespace cinepilot::control
