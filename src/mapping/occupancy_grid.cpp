#include "cinepilot/mapping/occupancy_grid.hpp"

#include <algorithm>
#include <array>
#include <limits>
#include <stdexcept>
#include <type_traits>

namespace cinepilot::mapping {

std::size_t GridSpec::numVoxels() const {
  if ((size.array() <= 0).any()) return 0;
  return static_cast<std::size_t>(size.x()) * static_cast<std::size_t>(size.y()) *
         static_cast<std::size_t>(size.z());
}

std::string GridSpec::validate() const {
  if (!std::isfinite(resolution) || resolution <= 0)
    return "grid.resolution must be finite and > 0";
  if (!origin.allFinite()) return "grid.origin must be finite";
  if (size.x() < 1 || size.x() > 2047) return "grid.size[0] (x) must be in [1, 2047]";
  if (size.y() < 1 || size.y() > 2047) return "grid.size[1] (y) must be in [1, 2047]";
  if (size.z() < 1 || size.z() > 1023) return "grid.size[2] (z) must be in [1, 1023]";
  return {};
}

std::optional<Eigen::Vector3i> GridSpec::voxelAt(const Eigen::Vector3d& p_W) const {
  if (!p_W.allFinite()) return std::nullopt;
  const Eigen::Vector3d u = (p_W - origin) / resolution;
  // Reject before the int conversion so huge coordinates cannot overflow.
  if ((u.array() < 0).any() || (u.array() >= size.cast<double>().array()).any()) {
    return std::nullopt;
  }
  Eigen::Vector3i v(static_cast<int>(std::floor(u.x())), static_cast<int>(std::floor(u.y())),
                    static_cast<int>(std::floor(u.z())));
  if (!contains(v)) return std::nullopt;  // rounding at the max face
  return v;
}

void VoxelChanges::clear() {
  became_free.clear();
  became_border.clear();
  stopped_border.clear();
  left_free.clear();
  rays_integrated = rays_nonfinite = rays_zero_length = rays_outside = voxels_traversed = 0;
}

void VoxelChanges::reserve(std::size_t voxels) {
  const auto prefault = [](std::vector<Eigen::Vector3i>& v, std::size_t n) {
    if (v.capacity() >= n) return;
    const std::size_t keep = v.size();
    v.reserve(n);
    v.resize(n, Eigen::Vector3i::Zero());  // touch every page now
    v.resize(keep);
  };
  prefault(became_free, voxels);
  prefault(became_border, voxels);
  prefault(stopped_border, voxels / 8);
  prefault(left_free, voxels / 8);
}

std::string OccupancyGrid::Config::validate() const {
  if (l_free == 0) return "l_free must be > 0";
  if (l_occ == 0) return "l_occ must be > 0";
  if (free_threshold >= initial_value)
    return "free_threshold must be < initial_value (" + std::to_string(initial_value) + ")";
  if (occupied_threshold <= initial_value)
    return "occupied_threshold must be > initial_value (" + std::to_string(initial_value) + ")";
  return {};
}

OccupancyGrid::OccupancyGrid(const GridSpec& spec) : OccupancyGrid(spec, Config{}) {}

OccupancyGrid::OccupancyGrid(const GridSpec& spec, const Config& config)
    : spec_(spec), config_(config) {
  if (const std::string e = spec.validate(); !e.empty()) throw std::invalid_argument(e);
  if (const std::string e = config.validate(); !e.empty()) throw std::invalid_argument(e);
  const std::size_t nx = std::size_t(spec_.size.x()), ny = std::size_t(spec_.size.y()),
                    nz = std::size_t(spec_.size.z());
  const std::size_t bx = (nx + 7) / 8, by = (ny + 7) / 8, bz = (nz + 7) / 8;
  x_off_.resize(nx);
  y_off_.resize(ny);
  z_off_.resize(nz);
  for (std::size_t i = 0; i < nx; ++i) x_off_[i] = std::uint32_t((i >> 3) * 512 + (i & 7));
  for (std::size_t j = 0; j < ny; ++j)
    y_off_[j] = std::uint32_t((j >> 3) * 512 * bx + ((j & 7) << 3));
  for (std::size_t k = 0; k < nz; ++k) {
    z_off_[k] = std::uint32_t((k >> 3) * 512 * bx * by + ((k & 7) << 6));
  }
  values_ = LazyZeroArray<std::uint8_t>(512 * bx * by * bz);  // all initial_value
  // Dense bit per voxel (0.8 MiB at the default size), allocated now so the first scan does
  // not pay its page faults.
  if (config_.hit_priority_in_scan) scan_hit_mark_.assign((values_.size() + 63) / 64, 0);
}

std::vector<std::uint8_t> OccupancyGrid::values() const {
  std::vector<std::uint8_t> out(values_.size());
  for (std::size_t n = 0; n < out.size(); ++n) out[n] = get(n);
  return out;
}

std::size_t OccupancyGrid::memoryBytes() const {
  return values_.residentBytes() + scan_hit_mark_.capacity() * sizeof(std::uint64_t) +
         scan_hit_list_.capacity() * sizeof(std::size_t) +
         (x_off_.capacity() + y_off_.capacity() + z_off_.capacity()) * sizeof(std::uint32_t);
}

VoxelState OccupancyGrid::state(const Eigen::Vector3i& voxel) const {
  if (!spec_.contains(voxel)) return VoxelState::Unknown;
  return stateOfValue(get(storageIndex(voxel)));
}

std::uint8_t OccupancyGrid::value(const Eigen::Vector3i& voxel) const {
  if (!spec_.contains(voxel)) return config_.initial_value;
  return get(storageIndex(voxel));
}

bool OccupancyGrid::isBorder(const Eigen::Vector3i& voxel) const {
  if (!spec_.contains(voxel)) return false;
  return isBorderUnchecked(voxel);
}

void OccupancyGrid::appendUnknownNeighbours(std::size_t /*index*/, int i, int j, int k,
                                            VoxelChanges& changes) {
  const std::uint8_t f = config_.free_threshold;
  const std::uint8_t o = config_.occupied_threshold;
  const auto unknown = [&](std::size_t idx) {
    const std::uint8_t v = get(idx);
    return v > f && v < o;
  };
  const std::size_t yz = y_off_[std::size_t(j)] + z_off_[std::size_t(k)];
  const std::size_t xz = x_off_[std::size_t(i)] + z_off_[std::size_t(k)];
  const std::size_t xy = x_off_[std::size_t(i)] + y_off_[std::size_t(j)];
  if (i > 0 && unknown(yz + x_off_[std::size_t(i - 1)]))
    changes.became_border.emplace_back(i - 1, j, k);
  if (i + 1 < spec_.size.x() && unknown(yz + x_off_[std::size_t(i + 1)])) {
    changes.became_border.emplace_back(i + 1, j, k);
  }
  if (j > 0 && unknown(xz + y_off_[std::size_t(j - 1)]))
    changes.became_border.emplace_back(i, j - 1, k);
  if (j + 1 < spec_.size.y() && unknown(xz + y_off_[std::size_t(j + 1)])) {
    changes.became_border.emplace_back(i, j + 1, k);
  }
  if (k > 0 && unknown(xy + z_off_[std::size_t(k - 1)]))
    changes.became_border.emplace_back(i, j, k - 1);
  if (k + 1 < spec_.size.z() && unknown(xy + z_off_[std::size_t(k + 1)])) {
    changes.became_border.emplace_back(i, j, k + 1);
  }
}

void OccupancyGrid::setValue(const Eigen::Vector3i& voxel, std::uint8_t value,
                             VoxelChanges& changes) {
  if (!spec_.contains(voxel)) return;
  const std::size_t index = storageIndex(voxel);
  const VoxelState os = stateOfValue(get(index));
  put(index, value);
  const VoxelState ns = stateOfValue(value);
  if (os == ns) return;
  if (ns == VoxelState::Free) {
    changes.became_free.push_back(voxel);
    if (changes.report_unknown_neighbours) {
      appendUnknownNeighbours(index, voxel.x(), voxel.y(), voxel.z(), changes);
    }
  }
  if (ns == VoxelState::Occupied) changes.became_border.push_back(voxel);
  if (os == VoxelState::Occupied) changes.stopped_border.push_back(voxel);
  if (os == VoxelState::Free) changes.left_free.push_back(voxel);
}

inline void OccupancyGrid::updateVoxel(std::size_t index, int i, int j, int k, bool hit,
                                       VoxelChanges& changes) {
  const std::uint8_t old = get(index);
  if (!hit && old <= config_.free_threshold) {
    // Free stays free under a free update (the common case): no state change to report.
    put(index, old > config_.l_free ? std::uint8_t(old - config_.l_free) : std::uint8_t(0));
    return;
  }
  std::uint8_t nv;
  if (hit) {
    nv = static_cast<std::uint8_t>(std::min(255, int(old) + int(config_.l_occ)));
  } else {
    nv = static_cast<std::uint8_t>(std::max(0, int(old) - int(config_.l_free)));
  }
  put(index, nv);
  const VoxelState os = stateOfValue(old);
  const VoxelState ns = stateOfValue(nv);
  if (os == ns) return;
  if (ns == VoxelState::Free) {
    changes.became_free.emplace_back(i, j, k);
    if (changes.report_unknown_neighbours) appendUnknownNeighbours(index, i, j, k, changes);
  }
  if (ns == VoxelState::Occupied) changes.became_border.emplace_back(i, j, k);
  if (os == VoxelState::Occupied) changes.stopped_border.emplace_back(i, j, k);
  if (os == VoxelState::Free) changes.left_free.emplace_back(i, j, k);
}

void OccupancyGrid::integrateRay(const Eigen::Vector3d& sensor, const Eigen::Vector3d& point,
                                 bool is_hit, VoxelChanges& changes) {
  if (!sensor.allFinite() || !point.allFinite()) {
    ++changes.rays_nonfinite;
    return;
  }
  const Eigen::Vector3d d = point - sensor;
  if (d.x() == 0 && d.y() == 0 && d.z() == 0) {
    ++changes.rays_zero_length;
    return;
  }
  const double res = spec_.resolution;
  const Eigen::Vector3d lo = spec_.origin;
  const Eigen::Vector3d hi = spec_.maxCorner();
  // One division per axis and ray; the slab test, the first crossings and the steps below
  // multiply by the reciprocal (divisions were a tenth of a scan's cost).
  const Eigen::Vector3d inv_d(1.0 / d.x(), 1.0 / d.y(), 1.0 / d.z());

  // Clip the parametric segment sensor + t d, t in [0, 1], to the grid box (slab method).
  double t0 = 0, t1 = 1;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0) {
      if (sensor[a] < lo[a] || sensor[a] >= hi[a]) {
        ++changes.rays_outside;
        return;
      }
      continue;
    }
    double ta = (lo[a] - sensor[a]) * inv_d[a];
    double tb = (hi[a] - sensor[a]) * inv_d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1) {
    ++changes.rays_outside;
    return;
  }
  ++changes.rays_integrated;

  const auto clampedVoxel = [&](const Eigen::Vector3d& p) {
    Eigen::Vector3i v;
    for (int a = 0; a < 3; ++a) {
      const double u = std::floor((p[a] - lo[a]) / res);
      v[a] = static_cast<int>(std::clamp(u, 0.0, double(spec_.size[a] - 1)));
    }
    return v;
  };
  const std::optional<Eigen::Vector3i> end_voxel = spec_.voxelAt(point);
  const bool endpoint_inside = end_voxel.has_value();
  Eigen::Vector3i v0;
  if (t0 <= 0) {
    const Eigen::Vector3i s_voxel = spec_.voxelAtUnchecked(sensor);
    v0 = spec_.contains(s_voxel) ? s_voxel : clampedVoxel(sensor + t0 * d);
  } else {
    v0 = clampedVoxel(sensor + t0 * d);
  }
  Eigen::Vector3i v1 = endpoint_inside ? *end_voxel : clampedVoxel(sensor + t1 * d);

  // Amanatides-Woo. The number of steps is fixed up front (the L1 distance between the first
  // and last voxel), so rounding can never make the walk overshoot or loop.
  std::array<int, 3> step{}, remaining{};
  std::array<double, 3> t_max{}, t_delta{};
  int n_steps = 0;
  for (int a = 0; a < 3; ++a) {
    if (d[a] > 0) {
      step[a] = 1;
      v1[a] = std::max(v1[a], v0[a]);
      t_max[a] = (lo[a] + (v0[a] + 1) * res - sensor[a]) * inv_d[a];
      t_delta[a] = res * inv_d[a];
    } else if (d[a] < 0) {
      step[a] = -1;
      v1[a] = std::min(v1[a], v0[a]);
      t_max[a] = (lo[a] + v0[a] * res - sensor[a]) * inv_d[a];
      t_delta[a] = -res * inv_d[a];
    } else {
      v1[a] = v0[a];
      t_max[a] = std::numeric_limits<double>::infinity();
      t_delta[a] = std::numeric_limits<double>::infinity();
    }
    remaining[a] = std::abs(v1[a] - v0[a]);
    n_steps += remaining[a];
  }

  std::size_t index = storageIndex(v0);
  changes.voxels_traversed += static_cast<std::size_t>(n_steps) + 1;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // Scalar copies so the loop state stays in registers; exhausted axes are never chosen.
  double tx = remaining[0] ? t_max[0] : kInf, ty = remaining[1] ? t_max[1] : kInf,
         tz = remaining[2] ? t_max[2] : kInf;
  const double dtx = t_delta[0], dty = t_delta[1], dtz = t_delta[2];
  int rx = remaining[0], ry = remaining[1], rz = remaining[2];
  int i = v0.x(), j = v0.y(), k = v0.z();
  const int sx = step[0], sy = step[1], sz = step[2];
  const std::uint32_t* const xo = x_off_.data();
  const std::uint32_t* const yo = y_off_.data();
  const std::uint32_t* const zo = z_off_.data();
  const std::uint8_t enc = config_.initial_value;
  const std::uint8_t free_threshold = config_.free_threshold;
  const std::uint8_t l_free = config_.l_free;
  const std::uint64_t* const protect = protected_;
  std::uint8_t* const raw = values_.data();
  const auto isProtected = [protect](std::size_t idx) {
    return protect != nullptr && ((protect[idx >> 6] >> (idx & 63)) & 1u) != 0;
  };
  // The walk, instantiated twice: with deferred hits the protected voxels hold a stand-in
  // Occupied value, so the free-space branch (nearly every step) needs no protection test.
  const auto walk = [&](auto deferred) {
    for (int s = 0; s < n_steps; ++s) {
      const std::uint8_t v = std::uint8_t(raw[index] ^ enc);  // stored bytes are value ^ initial
      if (v <= free_threshold) {
        if (decltype(deferred)::value || !isProtected(index)) {
          // Free stays free under a free update (the common case): nothing to report.
          raw[index] =
              std::uint8_t((v > l_free ? std::uint8_t(v - l_free) : std::uint8_t(0)) ^ enc);
        }
      } else if (!isProtected(index)) {
        // (A protected voxel holds a hit of this scan: the hit takes precedence.)
        updateVoxel(index, i, j, k, false, changes);
      }
      // Branches, not conditional moves: along one ray the axis pattern is regular enough for
      // the predictor, and a branch-free step (measured) was slower: its compare/select chain
      // is loop-carried.
      if (tx <= ty && tx <= tz) {
        tx = --rx == 0 ? kInf : tx + dtx;
        index = index - xo[i] + xo[i + sx];
        i += sx;
      } else if (ty <= tz) {
        ty = --ry == 0 ? kInf : ty + dty;
        index = index - yo[j] + yo[j + sy];
        j += sy;
      } else {
        tz = --rz == 0 ? kInf : tz + dtz;
        index = index - zo[k] + zo[k + sz];
        k += sz;
      }
    }
  };
  if (defer_hits_) {
    walk(std::true_type{});
  } else {
    walk(std::false_type{});
  }
  // Last voxel: the endpoint (hit: occupied update; miss: untouched) or the exit voxel, which
  // a hit of this scan also protects.
  if (endpoint_inside) {
    if (is_hit) {
      if (defer_hits_ && isProtected(index)) {
        deferred_hits_.push_back({index, i, j, k});
      } else {
        updateVoxel(index, i, j, k, true, changes);
      }
    }
  } else if (!isProtected(index)) {
    updateVoxel(index, i, j, k, false, changes);
  }
}

template <class PointAt>
void OccupancyGrid::integratePoints(std::size_t n, const PointAt& point_at,
                                    const std::vector<std::uint8_t>& is_hit,
                                    VoxelChanges& changes) {
  const auto isHit = [&](std::size_t r) { return r < is_hit.size() ? is_hit[r] != 0 : true; };
  if (config_.hit_priority_in_scan) {
    for (std::size_t r = 0; r < n; ++r) {
      if (!isHit(r)) continue;
      const auto [sensor, p_W] = point_at(r);
      if (!p_W.allFinite() || !sensor.allFinite()) continue;
      if (const auto v = spec_.voxelAt(p_W)) {
        const std::size_t idx = storageIndex(*v);
        const std::uint64_t bit = std::uint64_t(1) << (idx & 63);
        if (!(scan_hit_mark_[idx >> 6] & bit)) {
          scan_hit_mark_[idx >> 6] |= bit;
          scan_hit_list_.push_back(idx);
        }
      }
    }
    protected_ = scan_hit_mark_.data();
    // The stand-in needs no neighbour reads of protected voxels: with
    // report_unknown_neighbours the grid reads neighbour states mid-scan, so it tests marks.
    defer_hits_ = !changes.report_unknown_neighbours;
    if (defer_hits_) {
      scan_hit_saved_.resize(scan_hit_list_.size());
      const std::uint8_t stand_in = std::uint8_t(0xFF ^ config_.initial_value);  // value 255
      for (std::size_t h = 0; h < scan_hit_list_.size(); ++h) {
        scan_hit_saved_[h] = values_[scan_hit_list_[h]];
        values_[scan_hit_list_[h]] = stand_in;
      }
    }
  }
  for (std::size_t r = 0; r < n; ++r) {
    const auto [sensor, p_W] = point_at(r);
    integrateRay(sensor, p_W, isHit(r), changes);
  }
  if (defer_hits_) {
    for (std::size_t h = 0; h < scan_hit_list_.size(); ++h) {
      values_[scan_hit_list_[h]] = scan_hit_saved_[h];
    }
    for (const DeferredHit& hit : deferred_hits_) {
      updateVoxel(hit.index, hit.i, hit.j, hit.k, true, changes);
    }
    deferred_hits_.clear();
    defer_hits_ = false;
  }
  protected_ = nullptr;
  for (const std::size_t idx : scan_hit_list_) scan_hit_mark_[idx >> 6] = 0;
  scan_hit_list_.clear();
}

void OccupancyGrid::integrateScan(const LidarScan& scan, const Eigen::Isometry3d& T_W_L,
                                  VoxelChanges& changes) {
  if (!T_W_L.matrix().allFinite()) {
    changes.rays_nonfinite += scan.points_L.size();
    return;
  }
  const Eigen::Vector3d sensor = T_W_L.translation();
  const Eigen::Matrix3d R = T_W_L.linear();
  integratePoints(
      scan.points_L.size(),
      [&](std::size_t r) {
        return std::pair<Eigen::Vector3d, Eigen::Vector3d>(
            sensor, R * scan.points_L[r].cast<double>() + sensor);
      },
      scan.is_hit, changes);
}

void OccupancyGrid::integrateScanWorld(const std::vector<Eigen::Vector3f>& points_W,
                                       const std::vector<std::uint8_t>& is_hit,
                                       const std::vector<Eigen::Vector3d>& origins_W,
                                       VoxelChanges& changes) {
  if (origins_W.empty() || (origins_W.size() != 1 && origins_W.size() != points_W.size())) {
    changes.rays_nonfinite += points_W.size();
    return;
  }
  const bool one = origins_W.size() == 1;
  integratePoints(
      points_W.size(),
      [&](std::size_t r) {
        return std::pair<Eigen::Vector3d, Eigen::Vector3d>(one ? origins_W[0] : origins_W[r],
                                                           points_W[r].cast<double>());
      },
      is_hit, changes);
}

}  // namespace cinepilot::mapping
