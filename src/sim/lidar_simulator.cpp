#include "cinepilot/sim/lidar_simulator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cinepilot::sim {

LidarSimulator::LidarSimulator(const LidarSpec& spec, const World& world, std::uint64_t seed)
    : spec_(spec), world_(world), rng_(seed) {
  if (spec_.beams < 1 || !(spec_.azimuth_step_rad > 0) || !(spec_.max_range_m > 0) ||
      !(spec_.rate_hz > 0) || !(spec_.noise_m >= 0))
    throw std::invalid_argument("LidarSimulator: beams >= 1, azimuth_step > 0, max_range > 0, rate > 0 and noise >= 0 required");
  columns_ = std::max(1, static_cast<int>(std::lround(2 * M_PI / spec_.azimuth_step_rad)));
  directions_L_.reserve(static_cast<std::size_t>(columns_) * spec_.beams);
  column_bin_.resize(columns_);
  for (int a = 0; a < columns_; ++a) {
    const double az = a * spec_.azimuth_step_rad;
    column_bin_[a] = std::clamp(static_cast<int>(az / (2 * M_PI) * bins_), 0, bins_ - 1);
    for (int b = 0; b < spec_.beams; ++b) {
      const double el = spec_.beams == 1 ? spec_.fov_min_rad
                                          : spec_.fov_min_rad + b * (spec_.fov_max_rad - spec_.fov_min_rad) /
                                                                    (spec_.beams - 1);
      directions_L_.emplace_back(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    }
  }
  bin_candidates_.resize(bins_);
}

LidarScan LidarSimulator::scan(const Eigen::Isometry3d& T_W_L, double timestamp,
                               const std::vector<Primitive>& dynamic) {
  LidarScan out;
  out.timestamp = out.timestamp_sample = timestamp;
  if (!T_W_L.matrix().allFinite()) return out;
  const Eigen::Matrix3d R_W_L = T_W_L.linear();
  const Eigen::Matrix3d R_L_W = R_W_L.transpose();
  const Eigen::Vector3d o = T_W_L.translation();
  const double max_r = spec_.max_range_m;
  const auto& objects = world_.objects();
  const int n_static = static_cast<int>(objects.size());
  const int n_all = n_static + static_cast<int>(dynamic.size());
  auto shape = [&](int i) -> const Primitive& { return i < n_static ? objects[i].shape : dynamic[i - n_static]; };

  // Bin every object within range by the azimuth (in L) its bounding box can cover, with the
  // elevation of its bounding sphere checked against the FOV.
  for (auto& bin : bin_candidates_) bin.clear();
  const double el_lo = std::min(spec_.fov_min_rad, spec_.fov_max_rad) - 1e-6;
  const double el_hi = std::max(spec_.fov_min_rad, spec_.fov_max_rad) + 1e-6;
  for (int i = 0; i < n_all; ++i) {
    Eigen::Vector3d lo, hi;
    bounds(shape(i), &lo, &hi);
    const Eigen::Vector3d near_pt = o.cwiseMax(lo).cwiseMin(hi);
    const double near_m = (near_pt - o).norm();
    if (near_m > max_r) continue;
    auto add_range = [&](int b0, int b1) {
      for (int b = b0; b <= b1; ++b)
        bin_candidates_[((b % bins_) + bins_) % bins_].push_back({static_cast<float>(near_m), i});
    };
    if (near_m <= 1e-9) {  // inside the box: everything
      add_range(0, bins_ - 1);
      continue;
    }
    const Eigen::Vector3d c_L = R_L_W * (0.5 * (lo + hi) - o);
    const double rb = 0.5 * (hi - lo).norm();
    const double D = c_L.norm();
    if (D > rb) {
      const double el_c = std::atan2(c_L.z(), c_L.head<2>().norm());
      const double hw = std::asin(std::min(1.0, rb / D));
      if (el_c + hw < el_lo || el_c - hw > el_hi) continue;
    }
    // Azimuth span of the 8 corners around the centre's azimuth; a span >= pi means the
    // box's projection may surround the sensor's axis: take all bins.
    const double az_c = std::atan2(c_L.y(), c_L.x());
    double rel_min = 0, rel_max = 0;
    bool full = c_L.head<2>().norm() < 1e-9;
    for (int k = 0; k < 8 && !full; ++k) {
      const Eigen::Vector3d corner((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(),
                                   (k & 4) ? hi.z() : lo.z());
      const Eigen::Vector3d q = R_L_W * (corner - o);
      if (q.head<2>().norm() < 1e-9) {
        full = true;
        break;
      }
      const double rel = std::remainder(std::atan2(q.y(), q.x()) - az_c, 2 * M_PI);
      rel_min = std::min(rel_min, rel);
      rel_max = std::max(rel_max, rel);
    }
    if (full || rel_max - rel_min >= M_PI - 1e-6) {
      add_range(0, bins_ - 1);
      continue;
    }
    const double scale = bins_ / (2 * M_PI);
    const int b0 = static_cast<int>(std::floor((az_c + rel_min) * scale)) - 1;
    const int b1 = static_cast<int>(std::floor((az_c + rel_max) * scale)) + 1;
    add_range(b0, std::min(b1, b0 + bins_ - 1));
  }
  for (auto& bin : bin_candidates_)
    std::sort(bin.begin(), bin.end(), [](const Candidate& a, const Candidate& b) {
      return a.near_m < b.near_m || (a.near_m == b.near_m && a.index < b.index);
    });

  const auto ground = world_.field().config().ground_z;
  const int n = raysPerScan();
  out.points_L.resize(n);
  out.is_hit.resize(n);
  for (int a = 0; a < columns_; ++a) {
    const auto& cands = bin_candidates_[column_bin_[a]];
    for (int b = 0; b < spec_.beams; ++b) {
      const int idx = a * spec_.beams + b;
      const Eigen::Vector3d& d_L = directions_L_[idx];
      const Eigen::Vector3d d_W = R_W_L * d_L;
      double best = max_r;
      bool hit = false;
      if (ground) {
        if (o.z() <= *ground) {
          best = 0;
          hit = true;
        } else if (d_W.z() < -1e-12) {
          const double t = (*ground - o.z()) / d_W.z();
          if (t <= best) {
            best = t;
            hit = true;
          }
        }
      }
      for (const Candidate& c : cands) {
        if (c.near_m > best) break;
        const auto t = raycast(shape(c.index), o, d_W, best);
        if (t && *t <= best) {
          best = *t;
          hit = true;
        }
      }
      double range = best;
      if (hit && spec_.noise_m > 0) range = std::clamp(best + spec_.noise_m * noise_(rng_), 0.0, max_r);
      out.points_L[idx] = (d_L * range).cast<float>();
      out.is_hit[idx] = hit ? 1 : 0;
    }
  }
  return out;
}

LidarScan LidarSimulator::scanReference(const Eigen::Isometry3d& T_W_L, double timestamp,
                                        const std::vector<Primitive>& dynamic) const {
  LidarScan out;
  out.timestamp = out.timestamp_sample = timestamp;
  if (!T_W_L.matrix().allFinite()) return out;
  const int n = raysPerScan();
  out.points_L.resize(n);
  out.is_hit.resize(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d_W = T_W_L.linear() * directions_L_[i];
    auto t = world_.field().raycast(T_W_L.translation(), d_W, spec_.max_range_m);
    for (const Primitive& shape : dynamic) {
      const auto td = raycast(shape, T_W_L.translation(), d_W, t ? *t : spec_.max_range_m);
      if (td && (!t || *td < *t)) t = td;
    }
    out.points_L[i] = (directions_L_[i] * (t ? *t : spec_.max_range_m)).cast<float>();
    out.is_hit[i] = t ? 1 : 0;
  }
  return out;
}

}  // namespace cinepilot::sim
