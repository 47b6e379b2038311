#include "cinepilot/mapping/distance_map.hpp"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>
#include <string>

namespace cinepilot::mapping {

DistanceMap::DistanceMap(const GridSpec& spec, double truncation)
    : spec_(spec), truncation_m_(truncation) {
  if (const std::string e = spec.validate(); !e.empty()) throw std::invalid_argument(e);
  if (!std::isfinite(truncation) || truncation <= 0) {
    throw std::invalid_argument("truncation_m must be finite and > 0");
  }
  const double cells = truncation / spec.resolution;
  if (cells > 127) {
    throw std::invalid_argument("truncation_m must be at most 127 voxels (" +
                                std::to_string(127 * spec.resolution) + " m at this resolution)");
  }
  max_sq_ = static_cast<std::uint32_t>(std::floor(cells * cells + 1e-9));
  nx_ = static_cast<std::size_t>(spec.size.x());
  ny_ = static_cast<std::size_t>(spec.size.y());
  nz_ = static_cast<std::size_t>(spec.size.z());
  bx_ = (nx_ + 7) / 8;
  by_ = (ny_ + 7) / 8;
  bz_ = (nz_ + 7) / 8;
  x_off_.resize(nx_);
  y_off_.resize(ny_);
  z_off_.resize(nz_);
  for (std::size_t i = 0; i < nx_; ++i) x_off_[i] = std::uint32_t((i >> 3) * 512 + (i & 7));
  for (std::size_t j = 0; j < ny_; ++j) y_off_[j] = std::uint32_t((j >> 3) * 512 * bx_ + ((j & 7) << 3));
  for (std::size_t k = 0; k < nz_; ++k) z_off_[k] = std::uint32_t((k >> 3) * 512 * bx_ * by_ + ((k & 7) << 6));
  const std::size_t bricks = bx_ * by_ * bz_;
  cells_ = LazyZeroArray<Cell>(512 * bricks);
  touched_.assign(bricks, 0);
  buckets_.resize(max_sq_ + 1);
  pending_mask_.assign(8 * bricks, 0);
  pending_count_.assign(bricks, 0);
  unsettled_.assign(bricks, 0);
  brick_since_.assign(bricks, 0);
  // A voxel's value depends on the border voxels within the truncation, and the cells its
  // wavefront passes through point at border voxels within another truncation: a pending
  // change can influence voxels up to 2 * truncation away (plus one voxel of neighbourhood).
  influence_bricks_ = int(std::ceil((2 * cells + 1) / 8.0));
}

DistanceMap::DistanceMap(const DistanceMap& o)
    : spec_(o.spec_),
      truncation_m_(o.truncation_m_),
      max_sq_(o.max_sq_),
      nx_(o.nx_), ny_(o.ny_), nz_(o.nz_),
      bx_(o.bx_), by_(o.by_), bz_(o.bz_),
      influence_bricks_(o.influence_bricks_),
      x_off_(o.x_off_), y_off_(o.y_off_), z_off_(o.z_off_),
      cells_(o.cells_.size()),
      touched_(o.touched_.size(), 0) {
  *this = o;
}

DistanceMap& DistanceMap::operator=(const DistanceMap& o) {
  if (this == &o) return *this;
  if (cells_.size() != o.cells_.size()) {
    cells_ = LazyZeroArray<Cell>(o.cells_.size());
    touched_.assign(o.touched_.size(), 0);
  }
  // Only bricks ever written differ from zero: copy those, clear ours that the source lacks.
  Cell* dst = cells_.data();
  const Cell* src = o.cells_.data();
  for (std::size_t b = 0; b < o.touched_.size(); ++b) {
    if (o.touched_[b]) {
      std::memcpy(dst + 512 * b, src + 512 * b, 512 * sizeof(Cell));
    } else if (touched_[b]) {
      std::memset(static_cast<void*>(dst + 512 * b), 0, 512 * sizeof(Cell));
    }
  }
  touched_ = o.touched_;
  spec_ = o.spec_;
  truncation_m_ = o.truncation_m_;
  max_sq_ = o.max_sq_;
  nx_ = o.nx_; ny_ = o.ny_; nz_ = o.nz_;
  bx_ = o.bx_; by_ = o.by_; bz_ = o.bz_;
  influence_bricks_ = o.influence_bricks_;
  x_off_ = o.x_off_; y_off_ = o.y_off_; z_off_ = o.z_off_;
  buckets_ = o.buckets_;
  raise_stack_ = o.raise_stack_;
  cleared_ = o.cleared_;
  pending_mask_ = o.pending_mask_;
  pending_count_ = o.pending_count_;
  unsettled_ = o.unsettled_;
  brick_since_ = o.brick_since_;
  pending_bricks_ = o.pending_bricks_;
  pending_voxels_ = o.pending_voxels_;
  pending_brick_count_ = o.pending_brick_count_;
  update_count_ = o.update_count_;
  last_centre_ = o.last_centre_;
  queue_min_ = o.queue_min_;
  queue_size_ = o.queue_size_;
  version_ = o.version_;
  stats_ = o.stats_;
  return *this;
}

std::size_t DistanceMap::memoryBytes() const {
  std::size_t touched = 0;
  for (const std::uint8_t t : touched_) touched += t;
  std::size_t bytes = touched * 512 * sizeof(Cell) +
                      (raise_stack_.capacity() + cleared_.capacity()) * sizeof(std::uint32_t);
  for (const auto& b : buckets_) bytes += b.capacity() * sizeof(std::uint32_t);
  bytes += touched_.capacity() + pending_mask_.capacity() * sizeof(std::uint64_t) +
           (pending_count_.capacity() + unsettled_.capacity()) * sizeof(std::uint16_t) +
           brick_since_.capacity() * sizeof(std::uint64_t) +
           pending_bricks_.capacity() * sizeof(std::uint32_t) +
           (x_off_.capacity() + y_off_.capacity() + z_off_.capacity()) * sizeof(std::uint32_t);
  return bytes;
}

std::size_t DistanceMap::prefault() { return cells_.commit(); }

void DistanceMap::checkSpec(const OccupancyGrid& grid) const {
  const GridSpec& g = grid.spec();
  if (g.size != spec_.size || g.resolution != spec_.resolution || g.origin != spec_.origin) {
    throw std::invalid_argument("DistanceMap: the grid's GridSpec differs from the map's");
  }
}

double DistanceMap::unsignedDistanceAt(std::size_t cell) const {
  const std::uint32_t s = sqOf(cells_[cell]);
  if (s == 0xFFFFFFFFu) return truncation_m_;
  return std::min(truncation_m_, std::sqrt(double(s)) * spec_.resolution);
}

double DistanceMap::signedDistanceAt(std::size_t cell) const {
  if (unsettled_[cell >> 9] != 0) return -truncation_m_;  // pending space reads unknown
  const double u = unsignedDistanceAt(cell);
  return (cells_[cell].flags & kFree) ? u : -u;
}

double DistanceMap::distance(const Eigen::Vector3i& voxel) const {
  if (!spec_.contains(voxel)) return -truncation_m_;
  return signedDistanceAt(cellIndex(voxel));
}

bool DistanceMap::isSettled(const Eigen::Vector3i& voxel) const {
  if (!spec_.contains(voxel)) return true;
  return unsettled_[cellIndex(voxel) >> 9] == 0;
}

bool DistanceMap::isUnknownOrOccupied(const Eigen::Vector3d& p_W) const {
  const auto v = spec_.voxelAt(p_W);
  if (!v) return true;
  const std::size_t c = cellIndex(*v);
  return unsettled_[c >> 9] != 0 || !(cells_[c].flags & kFree);
}

std::optional<Eigen::Vector3i> DistanceMap::nearestBorder(const Eigen::Vector3i& voxel) const {
  if (!spec_.contains(voxel)) return std::nullopt;
  const Cell& c = cells_[cellIndex(voxel)];
  if (!(c.flags & kHasOffset)) return std::nullopt;
  return Eigen::Vector3i(voxel.x() + c.dx, voxel.y() + c.dy, voxel.z() + c.dz);
}

bool DistanceMap::isBorder(const Eigen::Vector3i& voxel) const {
  return spec_.contains(voxel) && (cells_[cellIndex(voxel)].flags & kBorder);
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
      for (int dx = 0; dx < 2; ++dx) {
        c[dx][dy][dz] = distance(Eigen::Vector3i(base + Eigen::Vector3i(dx, dy, dz)));
      }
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
    const double gz = c1 - c0;
    const double gy = (c10 - c00) * (1 - fz) + (c11 - c01) * fz;
    const double ex00 = c[1][0][0] - c[0][0][0], ex10 = c[1][1][0] - c[0][1][0];
    const double ex01 = c[1][0][1] - c[0][0][1], ex11 = c[1][1][1] - c[0][1][1];
    const double gx = (ex00 * (1 - fy) + ex10 * fy) * (1 - fz) + (ex01 * (1 - fy) + ex11 * fy) * fz;
    *gradient = Eigen::Vector3d(gx, gy, gz) / spec_.resolution;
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
  ++stats_.rechecked;
  const std::size_t index = cellIndex(voxel);
  const bool free = grid.isFreeUnchecked(voxel);
  const bool border = !free && grid.isBorderUnchecked(voxel);
  const std::uint8_t flags = cells_[index].flags;
  if (free == bool(flags & kFree) && border == bool(flags & kBorder)) return;
  Cell& cell = writeCell(index);
  if (free != bool(cell.flags & kFree)) {
    cell.flags ^= kFree;
    ++stats_.sign_changes;
  }
  if (border == bool(cell.flags & kBorder)) return;
  const std::uint32_t packed = pack(voxel.x(), voxel.y(), voxel.z());
  if (border) {
    cell.flags = static_cast<std::uint8_t>((cell.flags | kBorder | kQueued | kHasOffset) & ~kRaise);
    cell.dx = cell.dy = cell.dz = 0;
    push(packed, 0);
    ++stats_.borders_added;
  } else {
    // Clear it; runRaise() clears every cell that pointed at it.
    cell.flags = static_cast<std::uint8_t>((cell.flags & ~(kBorder | kQueued | kHasOffset)) | kRaise);
    raise_stack_.push_back(packed);
    cleared_.push_back(packed);
    ++stats_.borders_removed;
  }
}

// Calls f(n, vx, vy, vz) for every in-grid 26-neighbour (cell n, voxel (vx, vy, vz)) of the
// voxel packed in `packed`. The wavefronts use the 26-neighbourhood: 6- and
// 18-neighbourhoods were measured to exceed the 0.5 voxel error bound; 26 keeps it.
template <class F>
inline void DistanceMap::forEachNeighbour(std::uint32_t packed, F&& f) const {
  const int x = int(packed & 0x7FFu), y = int((packed >> 11) & 0x7FFu), z = int(packed >> 22);
  const int X = int(nx_), Y = int(ny_), Z = int(nz_);
  // Offsets of the three x (y, z) layers; a missing layer (grid edge) is skipped.
  std::uint32_t xo[3], yo[3], zo[3];
  bool xv[3], yv[3], zv[3];
  for (int d = 0; d < 3; ++d) {
    const int a = x + d - 1, b = y + d - 1, c = z + d - 1;
    xv[d] = a >= 0 && a < X;
    yv[d] = b >= 0 && b < Y;
    zv[d] = c >= 0 && c < Z;
    xo[d] = xv[d] ? x_off_[std::size_t(a)] : 0;
    yo[d] = yv[d] ? y_off_[std::size_t(b)] : 0;
    zo[d] = zv[d] ? z_off_[std::size_t(c)] : 0;
  }
  for (int dz = 0; dz < 3; ++dz) {
    if (!zv[dz]) continue;
    for (int dy = 0; dy < 3; ++dy) {
      if (!yv[dy]) continue;
      const std::uint32_t yz = yo[dy] + zo[dz];
      for (int dx = 0; dx < 3; ++dx) {
        if (!xv[dx] || (dx == 1 && dy == 1 && dz == 1)) continue;
        f(std::size_t(xo[dx] + yz), x + dx - 1, y + dy - 1, z + dz - 1);
      }
    }
  }
}

void DistanceMap::runRaise() {
  // 1. Clear every cell whose nearest border voxel is no longer border. Such cells are
  //    connected to the removed voxel through cells pointing at it, so a flood fill finds
  //    them all.
  while (!raise_stack_.empty()) {
    const std::uint32_t packed = raise_stack_.back();
    raise_stack_.pop_back();
    forEachNeighbour(packed, [&](std::size_t n, int vx, int vy, int vz) {
      const Cell& c = cells_[n];
      if (!(c.flags & kHasOffset) || (c.flags & kRaise)) return;
      if (cells_[cellIndex(vx + c.dx, vy + c.dy, vz + c.dz)].flags & kBorder) return;
      Cell& w = writeCell(n);
      w.flags = static_cast<std::uint8_t>((w.flags & ~(kQueued | kHasOffset)) | kRaise);
      const std::uint32_t np = pack(vx, vy, vz);
      raise_stack_.push_back(np);
      cleared_.push_back(np);
    });
  }
  stats_.cells_raised += cleared_.size();
  // 2. Each cleared cell pulls the best valid candidate among its neighbours' nearest border
  //    voxels and enters the lower wavefront, which settles the rest.
  for (const std::uint32_t packed : cleared_) {
    const int x = int(packed & 0x7FFu), y = int((packed >> 11) & 0x7FFu), z = int(packed >> 22);
    std::uint32_t best = max_sq_ + 1;
    int bx = 0, by = 0, bz = 0;
    forEachNeighbour(packed, [&](std::size_t n, int vx, int vy, int vz) {
      const Cell& c = cells_[n];
      if (!(c.flags & kHasOffset)) return;
      const int ox = vx + c.dx, oy = vy + c.dy, oz = vz + c.dz;
      const int dx = ox - x, dy = oy - y, dz = oz - z;
      const std::uint32_t d = std::uint32_t(dx * dx + dy * dy + dz * dz);
      if (d < best && (cells_[cellIndex(ox, oy, oz)].flags & kBorder)) {
        best = d;
        bx = dx;
        by = dy;
        bz = dz;
      }
    });
    Cell& c = cells_[cellIndex(x, y, z)];  // already touched when it was cleared
    c.flags &= static_cast<std::uint8_t>(~kRaise);
    if (best <= max_sq_ && best < sqOf(c)) {
      c.dx = std::int8_t(bx);
      c.dy = std::int8_t(by);
      c.dz = std::int8_t(bz);
      c.flags |= kQueued | kHasOffset;
      push(packed, best);
    }
  }
  cleared_.clear();
}

void DistanceMap::lower(std::uint32_t packed, std::size_t cell) {
  const Cell& s = cells_[cell];
  if (!(s.flags & kHasOffset)) return;
  const int ox = int(packed & 0x7FFu) + s.dx, oy = int((packed >> 11) & 0x7FFu) + s.dy,
            oz = int(packed >> 22) + s.dz;
  forEachNeighbour(packed, [&](std::size_t n, int vx, int vy, int vz) {
    const int dx = ox - vx, dy = oy - vy, dz = oz - vz;
    const std::uint32_t d = std::uint32_t(dx * dx + dy * dy + dz * dz);
    if (d <= max_sq_ && d < sqOf(cells_[n])) {
      Cell& c = writeCell(n);
      c.dx = std::int8_t(dx);
      c.dy = std::int8_t(dy);
      c.dz = std::int8_t(dz);
      c.flags |= kQueued | kHasOffset;
      ++stats_.cells_improved;
      push(pack(vx, vy, vz), d);
    }
  });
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
    Cell& cell = cells_[index];  // queued cells were touched when queued
    // Stale entries (the cell was lowered again, or already spread at this key) are skipped.
    if ((cell.flags & kQueued) && sqOf(cell) == key) {
      cell.flags &= static_cast<std::uint8_t>(~kQueued);
      ++stats_.cells_lowered;
      lower(packed, index);
    }
  }
  queue_min_ = 0;
}

template <class F>
void DistanceMap::forEachCandidate(const VoxelChanges& changes, F&& f) const {
  const auto faceNeighbours = [&](const Eigen::Vector3i& v) {
    for (int a = 0; a < 3; ++a) {
      for (int s = -1; s <= 1; s += 2) {
        Eigen::Vector3i n = v;
        n[a] += s;
        f(n);
      }
    }
  };
  for (const auto& v : changes.became_free) {
    f(v);
    // The grid left the Unknown face neighbours (new border candidates) to us.
    if (!changes.report_unknown_neighbours) faceNeighbours(v);
  }
  for (const auto& v : changes.became_border) f(v);
  for (const auto& v : changes.stopped_border) f(v);
  for (const auto& v : changes.left_free) {
    f(v);
    faceNeighbours(v);
  }
}

void DistanceMap::markUnsettled(std::size_t brick, int delta) {
  const int bx = int(brick % bx_), by = int((brick / bx_) % by_), bz = int(brick / (bx_ * by_));
  const int r = influence_bricks_;
  const int x0 = std::max(0, bx - r), x1 = std::min(int(bx_) - 1, bx + r);
  const int y0 = std::max(0, by - r), y1 = std::min(int(by_) - 1, by + r);
  const int z0 = std::max(0, bz - r), z1 = std::min(int(bz_) - 1, bz + r);
  for (int z = z0; z <= z1; ++z)
    for (int y = y0; y <= y1; ++y) {
      std::uint16_t* row = unsettled_.data() + bx_ * (std::size_t(y) + by_ * std::size_t(z));
      for (int x = x0; x <= x1; ++x) row[x] = std::uint16_t(int(row[x]) + delta);
    }
}

void DistanceMap::addPending(const Eigen::Vector3i& v) {
  if (!spec_.contains(v)) return;
  const std::size_t ci = cellIndex(v);
  const std::size_t brick = ci >> 9, local = ci & 511;
  std::uint64_t& word = pending_mask_[8 * brick + (local >> 6)];
  const std::uint64_t bit = std::uint64_t(1) << (local & 63);
  if (word & bit) return;
  word |= bit;
  ++pending_voxels_;
  if (pending_count_[brick]++ == 0) {
    brick_since_[brick] = update_count_;
    pending_bricks_.push_back(std::uint32_t(brick));
    ++pending_brick_count_;
    markUnsettled(brick, +1);
  }
}

void DistanceMap::fileChanges(const VoxelChanges& changes) {
  forEachCandidate(changes, [&](const Eigen::Vector3i& v) { addPending(v); });
}

void DistanceMap::applyBrick(const OccupancyGrid& grid, std::size_t brick) {
  if (pending_count_[brick] == 0) return;
  const int ox = int(brick % bx_) * 8, oy = int((brick / bx_) % by_) * 8,
            oz = int(brick / (bx_ * by_)) * 8;
  for (int w = 0; w < 8; ++w) {
    std::uint64_t bits = pending_mask_[8 * brick + std::size_t(w)];
    pending_mask_[8 * brick + std::size_t(w)] = 0;
    while (bits != 0) {
      const int local = w * 64 + __builtin_ctzll(bits);
      bits &= bits - 1;
      recheck(grid, Eigen::Vector3i(ox + (local & 7), oy + ((local >> 3) & 7), oz + (local >> 6)));
    }
  }
  // Space unsettled by an earlier call becomes readable: readers must see a new version.
  if (brick_since_[brick] != update_count_) settled_earlier_ = true;
  pending_voxels_ -= pending_count_[brick];
  pending_count_[brick] = 0;
  --pending_brick_count_;
  markUnsettled(brick, -1);
}

void DistanceMap::compactPendingList() {
  std::size_t n = 0;
  for (const std::uint32_t b : pending_bricks_)
    if (pending_count_[b] != 0) pending_bricks_[n++] = b;
  pending_bricks_.resize(n);
}

double DistanceMap::brickDistance(std::size_t brick, const Eigen::Vector3d& p_W,
                                  int grow_bricks) const {
  // Distance from p to the box of the brick grown by `grow_bricks` bricks on every side,
  // clipped to the grid (voxels outside do not exist).
  const Eigen::Vector3d u = (p_W - spec_.origin) / spec_.resolution;
  const std::size_t b[3] = {brick % bx_, (brick / bx_) % by_, brick / (bx_ * by_)};
  const double n[3] = {double(nx_), double(ny_), double(nz_)};
  double sq = 0;
  for (int a = 0; a < 3; ++a) {
    const double lo = std::max(0.0, double(int(b[a]) - grow_bricks) * 8);
    const double hi = std::min(n[a], double(int(b[a]) + 1 + grow_bricks) * 8);
    const double d = std::max({lo - u[a], 0.0, u[a] - hi});
    sq += d * d;
  }
  return std::sqrt(sq) * spec_.resolution;
}

std::vector<std::pair<double, std::uint32_t>> DistanceMap::orderPending(
    const Eigen::Vector3d& centre_W, bool oldest_first) const {
  std::vector<std::pair<double, std::uint32_t>> order;
  order.reserve(pending_brick_count_);
  for (const std::uint32_t b : pending_bricks_) {
    if (pending_count_[b] == 0) continue;
    // Oldest first: age dominates (1e6 m per update), distance breaks ties.
    const double age = oldest_first ? 1e6 * double(update_count_ - brick_since_[b]) : 0.0;
    order.emplace_back(brickDistance(b, centre_W, 0) - age, b);
  }
  std::sort(order.begin(), order.end());
  return order;
}

void DistanceMap::finishStats(const Eigen::Vector3d& centre_W, bool changed_before) {
  compactPendingList();
  stats_.processed = stats_.rechecked + stats_.cells_popped + stats_.cells_raised;
  stats_.backlog_voxels = stats_.deferred = pending_voxels_;
  stats_.backlog_bricks = pending_brick_count_;
  stats_.backlog_oldest_age_updates = 0;
  stats_.exact_radius_m = std::numeric_limits<double>::infinity();
  const bool centre_ok = centre_W.allFinite();
  for (const std::uint32_t b : pending_bricks_) {
    stats_.backlog_oldest_age_updates =
        std::max(stats_.backlog_oldest_age_updates, update_count_ - brick_since_[b]);
    if (centre_ok) {
      stats_.exact_radius_m =
          std::min(stats_.exact_radius_m, brickDistance(b, centre_W, influence_bricks_));
    }
  }
  if (!centre_ok && pending_brick_count_ > 0) stats_.exact_radius_m = 0;
  // Settling pending space changes what readers see even without a border change.
  if (changed_before || settled_earlier_ ||
      stats_.borders_added + stats_.borders_removed + stats_.sign_changes > 0) {
    ++version_;
  }
  settled_earlier_ = false;
}

const DistanceMap::UpdateStats& DistanceMap::update(const OccupancyGrid& grid,
                                                    const VoxelChanges& changes) {
  checkSpec(grid);
  stats_ = UpdateStats{};
  ++update_count_;
  fileChanges(changes);
  // Brick order: good locality, and the same result as any other order (all changes are
  // applied before the wavefronts run).
  std::sort(pending_bricks_.begin(), pending_bricks_.end());
  for (const std::uint32_t b : pending_bricks_) applyBrick(grid, b);
  runRaise();
  processQueue();
  finishStats(last_centre_, false);
  return stats_;
}

DistanceMap::UpdateStats DistanceMap::update(const OccupancyGrid& grid, const VoxelChanges& changes,
                                             const Eigen::Vector3d& centre_W,
                                             const UpdateBudget& budget) {
  if (!centre_W.allFinite() || !std::isfinite(budget.backlog_share)) {
    return update(grid, changes);  // no usable centre: everything, exactly
  }
  checkSpec(grid);
  stats_ = UpdateStats{};
  ++update_count_;
  last_centre_ = centre_W;
  fileChanges(changes);
  const double share = std::clamp(budget.backlog_share, 0.0, 1.0);
  const std::size_t near_limit =
      budget.max_voxels - std::size_t(std::llround(share * double(budget.max_voxels)));
  const auto work = [&] { return stats_.rechecked + stats_.cells_popped + stats_.cells_raised; };
  // Nearest first, then the oldest, each up to its limit; the second pass also takes what
  // the first left unused. One brick at a time, each with its complete wavefront, so the map
  // never holds a half-propagated front and the work between checks is bounded.
  for (const bool oldest : {false, true}) {
    const std::size_t limit = oldest ? budget.max_voxels : near_limit;
    if (work() >= limit) continue;
    for (const auto& entry : orderPending(centre_W, oldest)) {
      if (work() >= limit) break;
      if (pending_count_[entry.second] == 0) continue;
      applyBrick(grid, entry.second);
      runRaise();
      processQueue();
    }
  }
  finishStats(centre_W, false);
  return stats_;
}

void DistanceMap::updateBudgeted(const OccupancyGrid& grid, const VoxelChanges& changes,
                                 const Eigen::Vector3d& focus_W, double budget_ms,
                                 double exact_radius_m) {
  if (!focus_W.allFinite() || !std::isfinite(exact_radius_m)) {
    update(grid, changes);  // no usable focus: everything, exactly
    return;
  }
  checkSpec(grid);
  const auto t0 = std::chrono::steady_clock::now();
  stats_ = UpdateStats{};
  ++update_count_;
  last_centre_ = focus_W;
  fileChanges(changes);
  const auto order = orderPending(focus_W, false);
  // Mandatory: every brick whose influence range reaches within exact_radius_m.
  std::size_t next = 0;
  for (; next < order.size(); ++next) {
    if (brickDistance(order[next].second, focus_W, influence_bricks_) > exact_radius_m) break;
    applyBrick(grid, order[next].second);
  }
  // Bricks are ordered by their own distance; a later one may still be mandatory.
  for (std::size_t n = next; n < order.size(); ++n) {
    if (brickDistance(order[n].second, focus_W, influence_bricks_) <= exact_radius_m) {
      applyBrick(grid, order[n].second);
    }
  }
  runRaise();
  processQueue();
  const auto elapsed = [&] {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  };
  // At least a third of the budget goes to the rest even when the mandatory part used it
  // all, so that the backlog keeps draining.
  const double far_until_ms = std::max(budget_ms, elapsed() + budget_ms / 3);
  for (std::size_t n = next; n < order.size(); ++n) {
    if (elapsed() >= far_until_ms) break;
    if (pending_count_[order[n].second] == 0) continue;
    applyBrick(grid, order[n].second);
    runRaise();
    processQueue();
  }
  finishStats(focus_W, false);
}

DistanceMap::Pending DistanceMap::pending() const {
  Pending p;
  p.voxels = pending_voxels_;
  p.nearest_m = std::numeric_limits<double>::infinity();
  for (const std::uint32_t b : pending_bricks_) {
    if (pending_count_[b] == 0) continue;
    ++p.bricks;
    p.oldest_age = std::max(p.oldest_age, update_count_ - brick_since_[b]);
    p.nearest_m = std::min(p.nearest_m, brickDistance(b, last_centre_, 0));
  }
  return p;
}

void DistanceMap::reset(const OccupancyGrid& grid) {
  checkSpec(grid);
  stats_ = UpdateStats{};
  for (auto& b : buckets_) b.clear();
  queue_size_ = 0;
  queue_min_ = 0;
  raise_stack_.clear();
  cleared_.clear();
  std::fill(pending_mask_.begin(), pending_mask_.end(), 0);
  std::fill(pending_count_.begin(), pending_count_.end(), 0);
  std::fill(unsettled_.begin(), unsettled_.end(), 0);
  pending_bricks_.clear();
  pending_voxels_ = pending_brick_count_ = 0;
  for (std::size_t b = 0; b < touched_.size(); ++b) {
    if (touched_[b]) std::memset(static_cast<void*>(cells_.data() + 512 * b), 0, 512 * sizeof(Cell));
  }
  for (std::size_t k = 0; k < nz_; ++k)
    for (std::size_t j = 0; j < ny_; ++j)
      for (std::size_t i = 0; i < nx_; ++i) {
        const Eigen::Vector3i v{static_cast<int>(i), static_cast<int>(j), static_cast<int>(k)};
        if (grid.isFreeUnchecked(v)) {
          writeCell(cellIndex(v)).flags = kFree;
          ++stats_.sign_changes;
        } else if (grid.isBorderUnchecked(v)) {
          Cell& c = writeCell(cellIndex(v));
          c.flags = kBorder | kQueued | kHasOffset;
          c.dx = c.dy = c.dz = 0;
          ++stats_.borders_added;
          push(pack(int(i), int(j), int(k)), 0);
        }
      }
  processQueue();
  stats_.processed = stats_.cells_popped;
  ++version_;
}

}  // namespace cinepilot::mapping
