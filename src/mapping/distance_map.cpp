#include "cinepilot/mapping/distance_map.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace cinepilot::mapping {

DistanceMap::DistanceMap(const GridSpec& spec, double truncation)
    : spec_(spec), truncation_m_(truncation) {
  if (const std::string e = spec.validate(); !e.empty()) throw std::invalid_argument(e);
  if (!std::isfinite(truncation) || truncation <= 0) {
    throw std::invalid_argument("truncation_m must be finite and > 0");
  }
  const double cells = truncation / spec.resolution;
  if (cells > 255) {
    throw std::invalid_argument("truncation_m must be at most 255 voxels (" +
                                std::to_string(255 * spec.resolution) + " m at this resolution)");
  }
  max_sq_ = static_cast<std::uint32_t>(std::floor(cells * cells + 1e-9));
  nx_ = static_cast<std::size_t>(spec.size.x());
  ny_ = static_cast<std::size_t>(spec.size.y());
  nz_ = static_cast<std::size_t>(spec.size.z());
  const std::size_t n = spec.numVoxels();
  nearest_.assign(n, kNone);
  sq_.assign(n, kInfSq);
  flags_.assign(n, 0);
  buckets_.resize(max_sq_ + 1);
}

std::size_t DistanceMap::memoryBytes() const {
  std::size_t bytes = nearest_.capacity() * sizeof(std::uint32_t) +
                      sq_.capacity() * sizeof(std::uint16_t) + flags_.capacity();
  for (const auto& b : buckets_) bytes += b.capacity() * sizeof(std::uint32_t);
  return bytes;
}

void DistanceMap::checkSpec(const OccupancyGrid& grid) const {
  const GridSpec& g = grid.spec();
  if (g.size != spec_.size || g.resolution != spec_.resolution || g.origin != spec_.origin) {
    throw std::invalid_argument("DistanceMap: the grid's GridSpec differs from the map's");
  }
}

double DistanceMap::unsignedDistanceAt(std::size_t index) const {
  const std::uint16_t s = sq_[index];
  if (s == kInfSq) return truncation_m_;
  return std::min(truncation_m_, std::sqrt(double(s)) * spec_.resolution);
}

double DistanceMap::signedDistanceAt(std::size_t index) const {
  const double u = unsignedDistanceAt(index);
  return (flags_[index] & kFree) ? u : -u;
}

double DistanceMap::distance(const Eigen::Vector3i& voxel) const {
  if (!spec_.contains(voxel)) return -truncation_m_;
  return signedDistanceAt(spec_.indexUnchecked(voxel));
}

std::optional<Eigen::Vector3i> DistanceMap::nearestBorder(const Eigen::Vector3i& voxel) const {
  if (!spec_.contains(voxel)) return std::nullopt;
  const std::uint32_t p = nearest_[spec_.indexUnchecked(voxel)];
  if (p == kNone) return std::nullopt;
  return Eigen::Vector3i(int(p & 0x7FFu), int((p >> 11) & 0x7FFu), int(p >> 22));
}

bool DistanceMap::isBorder(const Eigen::Vector3i& voxel) const {
  return spec_.contains(voxel) && (flags_[spec_.indexUnchecked(voxel)] & kBorder);
}

double DistanceMap::interpolate(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) const {
  if (gradient != nullptr) gradient->setZero();
  if (!spec_.voxelAt(p).has_value()) return -truncation_m_;
  const Eigen::Vector3d u = (p - spec_.origin) / spec_.resolution - Eigen::Vector3d::Constant(0.5);
  const Eigen::Vector3d b = u.array().floor();
  const Eigen::Vector3d f = u - b;
  const Eigen::Vector3i base = b.cast<int>();
  double c[2][2][2];
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) c[dx][dy][dz] = distance(Eigen::Vector3i(base + Eigen::Vector3i(dx, dy, dz)));
  const double fx = f.x(), fy = f.y(), fz = f.z();
  // Interpolate along x, then y, then z.
  const double c00 = c[0][0][0] * (1 - fx) + c[1][0][0] * fx;
  const double c10 = c[0][1][0] * (1 - fx) + c[1][1][0] * fx;
  const double c01 = c[0][0][1] * (1 - fx) + c[1][0][1] * fx;
  const double c11 = c[0][1][1] * (1 - fx) + c[1][1][1] * fx;
  const double c0 = c00 * (1 - fy) + c10 * fy;
  const double c1 = c01 * (1 - fy) + c11 * fy;
  const double value = c0 * (1 - fz) + c1 * fz;
  if (gradient != nullptr) {
    const double dz = c1 - c0;
    const double dy = (c10 - c00) * (1 - fz) + (c11 - c01) * fz;
    const double ex00 = c[1][0][0] - c[0][0][0], ex10 = c[1][1][0] - c[0][1][0];
    const double ex01 = c[1][0][1] - c[0][0][1], ex11 = c[1][1][1] - c[0][1][1];
    const double dx = ((ex00 * (1 - fy) + ex10 * fy) * (1 - fz) + (ex01 * (1 - fy) + ex11 * fy) * fz);
    *gradient = Eigen::Vector3d(dx, dy, dz) / spec_.resolution;
  }
  return value;
}

double DistanceMap::distance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) const {
  return interpolate(p, gradient);
}

void DistanceMap::push(std::uint32_t packed, std::uint32_t key) {
  if (key < queue_min_) queue_min_ = key;
  buckets_[key].push_back(packed);
  ++queue_size_;
}

void DistanceMap::recheck(const OccupancyGrid& grid, const Eigen::Vector3i& voxel) {
  if (!spec_.contains(voxel)) return;
  const std::size_t index = spec_.indexUnchecked(voxel);
  std::uint8_t& fl = flags_[index];
  const bool free = grid.isFreeAtIndex(index);
  if (free != bool(fl & kFree)) {
    fl ^= kFree;
    ++stats_.sign_changes;
  }
  const bool border = !free && grid.isBorderAtIndex(index);
  if (border == bool(fl & kBorder)) return;
  const std::uint32_t packed = pack(voxel.x(), voxel.y(), voxel.z());
  if (border) {
    fl = static_cast<std::uint8_t>((fl | kBorder) & ~kRaise);
    nearest_[index] = packed;
    sq_[index] = 0;
    ++stats_.borders_added;
  } else {
    fl = static_cast<std::uint8_t>((fl & ~kBorder) | kRaise);
    nearest_[index] = kNone;
    sq_[index] = kInfSq;
    ++stats_.borders_removed;
  }
  push(packed, 0);
}

namespace {
// 26-neighbourhood offsets.
struct Offsets {
  int d[26][3];
  Offsets() {
    int n = 0;
    for (int z = -1; z <= 1; ++z)
      for (int y = -1; y <= 1; ++y)
        for (int x = -1; x <= 1; ++x)
          if (x != 0 || y != 0 || z != 0) {
            d[n][0] = x;
            d[n][1] = y;
            d[n][2] = z;
            ++n;
          }
  }
};
const Offsets kOffsets;
}  // namespace

void DistanceMap::lower(std::uint32_t packed, std::size_t index) {
  const std::uint32_t obst = nearest_[index];
  if (obst == kNone || !(flags_[indexOfPacked(obst)] & kBorder)) return;
  const int x = int(packed & 0x7FFu), y = int((packed >> 11) & 0x7FFu), z = int(packed >> 22);
  const int ox = int(obst & 0x7FFu), oy = int((obst >> 11) & 0x7FFu), oz = int(obst >> 22);
  const bool interior = x > 0 && y > 0 && z > 0 && x + 1 < int(nx_) && y + 1 < int(ny_) &&
                        z + 1 < int(nz_);
  const std::ptrdiff_t sy = std::ptrdiff_t(nx_), sz = std::ptrdiff_t(nx_ * ny_);
  for (const auto& o : kOffsets.d) {
    const int nxv = x + o[0], nyv = y + o[1], nzv = z + o[2];
    if (!interior && (nxv < 0 || nyv < 0 || nzv < 0 || nxv >= int(nx_) || nyv >= int(ny_) ||
                      nzv >= int(nz_))) {
      continue;
    }
    const std::size_t n = std::size_t(std::ptrdiff_t(index) + o[0] + o[1] * sy + o[2] * sz);
    if (flags_[n] & kRaise) continue;
    const int dx = nxv - ox, dy = nyv - oy, dz = nzv - oz;
    const std::uint32_t d = std::uint32_t(dx * dx + dy * dy + dz * dz);
    if (d <= max_sq_ && d < sq_[n]) {
      sq_[n] = static_cast<std::uint16_t>(d);
      nearest_[n] = obst;
      push(pack(nxv, nyv, nzv), d);
    }
  }
}

void DistanceMap::raise(std::uint32_t packed, std::size_t index) {
  const int x = int(packed & 0x7FFu), y = int((packed >> 11) & 0x7FFu), z = int(packed >> 22);
  const bool interior = x > 0 && y > 0 && z > 0 && x + 1 < int(nx_) && y + 1 < int(ny_) &&
                        z + 1 < int(nz_);
  const std::ptrdiff_t sy = std::ptrdiff_t(nx_), sz = std::ptrdiff_t(nx_ * ny_);
  for (const auto& o : kOffsets.d) {
    const int nxv = x + o[0], nyv = y + o[1], nzv = z + o[2];
    if (!interior && (nxv < 0 || nyv < 0 || nzv < 0 || nxv >= int(nx_) || nyv >= int(ny_) ||
                      nzv >= int(nz_))) {
      continue;
    }
    const std::size_t n = std::size_t(std::ptrdiff_t(index) + o[0] + o[1] * sy + o[2] * sz);
    const std::uint32_t obst = nearest_[n];
    if (obst == kNone || (flags_[n] & kRaise)) continue;
    push(pack(nxv, nyv, nzv), sq_[n]);
    if (!(flags_[indexOfPacked(obst)] & kBorder)) {
      nearest_[n] = kNone;
      sq_[n] = kInfSq;
      flags_[n] |= kRaise;
    }
  }
  flags_[index] &= static_cast<std::uint8_t>(~kRaise);
}

void DistanceMap::processQueue() {
  while (queue_size_ > 0) {
    while (buckets_[queue_min_].empty()) ++queue_min_;
    auto& bucket = buckets_[queue_min_];
    const std::uint32_t key = queue_min_;
    const std::uint32_t packed = bucket.back();
    bucket.pop_back();
    --queue_size_;
    ++stats_.cells_popped;
    const std::size_t index = indexOfPacked(packed);
    if (flags_[index] & kRaise) {
      raise(packed, index);
    } else if (sq_[index] == key) {
      lower(packed, index);
    }
  }
  queue_min_ = 0;
}

void DistanceMap::update(const OccupancyGrid& grid, const VoxelChanges& changes) {
  checkSpec(grid);
  stats_ = UpdateStats{};
  for (const auto& v : changes.became_free) recheck(grid, v);
  for (const auto& v : changes.became_border) recheck(grid, v);
  for (const auto& v : changes.stopped_border) recheck(grid, v);
  for (const auto& v : changes.left_free) {
    recheck(grid, v);
    for (int a = 0; a < 3; ++a) {
      for (int s = -1; s <= 1; s += 2) {
        Eigen::Vector3i n = v;
        n[a] += s;
        recheck(grid, n);
      }
    }
  }
  const bool changed = stats_.borders_added + stats_.borders_removed + stats_.sign_changes > 0;
  processQueue();
  if (changed) ++version_;
}

void DistanceMap::reset(const OccupancyGrid& grid) {
  checkSpec(grid);
  stats_ = UpdateStats{};
  for (auto& b : buckets_) b.clear();
  queue_size_ = 0;
  queue_min_ = 0;
  std::fill(nearest_.begin(), nearest_.end(), kNone);
  std::fill(sq_.begin(), sq_.end(), kInfSq);
  std::fill(flags_.begin(), flags_.end(), std::uint8_t{0});
  for (std::size_t k = 0; k < nz_; ++k)
    for (std::size_t j = 0; j < ny_; ++j)
      for (std::size_t i = 0; i < nx_; ++i) {
        const std::size_t index = i + nx_ * (j + ny_ * k);
        if (grid.isFreeAtIndex(index)) {
          flags_[index] = kFree;
          ++stats_.sign_changes;
        } else if (grid.isBorderAtIndex(index)) {
          flags_[index] = kBorder;
          nearest_[index] = pack(int(i), int(j), int(k));
          sq_[index] = 0;
          ++stats_.borders_added;
          push(nearest_[index], 0);
        }
      }
  processQueue();
  ++version_;
}

}  // namespace cinepilot::mapping
