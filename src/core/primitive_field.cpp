#include "cinepilot/core/primitive_field.hpp"

#include <algorithm>
#include <cmath>

namespace cinepilot {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

double sdSphere(const Sphere& s, const Eigen::Vector3d& p, Eigen::Vector3d* g) {
  const Eigen::Vector3d d = p - s.center;
  const double n = d.norm();
  if (g) *g = n > 1e-12 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::UnitZ();
  return n - s.radius_m;
}

// Box: the classic "q = |p - c| - h" form, with the gradient of whichever branch is active.
double sdBox(const Box& b, const Eigen::Vector3d& p, Eigen::Vector3d* g) {
  const Eigen::Vector3d c = 0.5 * (b.min + b.max);
  const Eigen::Vector3d h = 0.5 * (b.max - b.min);
  const Eigen::Vector3d rel = p - c;
  const Eigen::Vector3d q = rel.cwiseAbs() - h;
  const Eigen::Vector3d sgn(rel.x() >= 0 ? 1 : -1, rel.y() >= 0 ? 1 : -1, rel.z() >= 0 ? 1 : -1);
  if (q.maxCoeff() > 0) {
    const Eigen::Vector3d out = q.cwiseMax(0.0);
    const double n = out.norm();
    if (g) *g = out.cwiseProduct(sgn) / n;
    return n;
  }
  Eigen::Index axis;
  const double d = q.maxCoeff(&axis);
  if (g) {
    g->setZero();
    (*g)(axis) = sgn(axis);
  }
  return d;
}

// Vertical finite cylinder: a 2-D box in (radial, axial) coordinates.
double sdCylinder(const Cylinder& c, const Eigen::Vector3d& p, Eigen::Vector3d* g) {
  const Eigen::Vector2d rel = p.head<2>() - c.center;
  const double r = rel.norm();
  const Eigen::Vector2d radial_dir = r > 1e-12 ? Eigen::Vector2d(rel / r) : Eigen::Vector2d(1, 0);
  const double zc = 0.5 * (c.z_min + c.z_max), hz = 0.5 * (c.z_max - c.z_min);
  const double dr = r - c.radius_m;
  const double dz = std::abs(p.z() - zc) - hz;
  const double sz = p.z() >= zc ? 1.0 : -1.0;
  if (dr > 0 || dz > 0) {
    const double a = std::max(dr, 0.0), b = std::max(dz, 0.0);
    const double n = std::hypot(a, b);
    if (g) *g = Eigen::Vector3d(radial_dir.x() * a / n, radial_dir.y() * a / n, sz * b / n);
    return n;
  }
  if (dr > dz) {
    if (g) *g = Eigen::Vector3d(radial_dir.x(), radial_dir.y(), 0);
    return dr;
  }
  if (g) *g = Eigen::Vector3d(0, 0, sz);
  return dz;
}

double sdCapsule(const Capsule& c, const Eigen::Vector3d& p, Eigen::Vector3d* g) {
  const Eigen::Vector3d ab = c.to - c.from;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - c.from).dot(ab) / len2, 0.0, 1.0) : 0.0;
  const Eigen::Vector3d d = p - (c.from + t * ab);
  const double n = d.norm();
  if (g) {
    if (n > 1e-12) {
      *g = d / n;
    } else {
      // On the axis: any direction perpendicular to the segment.
      Eigen::Vector3d perp = ab.cross(Eigen::Vector3d::UnitZ());
      if (perp.norm() < 1e-9) perp = ab.cross(Eigen::Vector3d::UnitX());
      *g = perp.normalized();
    }
  }
  return n - c.radius_m;
}

// Ray vs axis-aligned box by slabs; returns [t_enter, t_exit] or empty.
bool slab(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& o,
          const Eigen::Vector3d& d, double* t0, double* t1) {
  double a = 0, b = kInf;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d(i)) < 1e-15) {
      if (o(i) < lo(i) || o(i) > hi(i)) return false;
      continue;
    }
    double ta = (lo(i) - o(i)) / d(i), tb = (hi(i) - o(i)) / d(i);
    if (ta > tb) std::swap(ta, tb);
    a = std::max(a, ta);
    b = std::min(b, tb);
    if (a > b) return false;
  }
  *t0 = a;
  *t1 = b;
  return true;
}

std::optional<double> rcSphere(const Sphere& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                               double max_t) {
  const Eigen::Vector3d oc = o - s.center;
  const double c = oc.squaredNorm() - s.radius_m * s.radius_m;
  if (c <= 0) return 0.0;
  const double b = oc.dot(d);
  const double disc = b * b - c;
  if (disc < 0 || b > 0) return std::nullopt;
  const double t = -b - std::sqrt(disc);
  if (t > max_t) return std::nullopt;
  return std::max(t, 0.0);
}

std::optional<double> rcBox(const Box& bx, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                            double max_t) {
  double t0, t1;
  if (!slab(bx.min, bx.max, o, d, &t0, &t1) || t0 > max_t) return std::nullopt;
  return t0;
}

std::optional<double> rcCylinder(const Cylinder& c, const Eigen::Vector3d& o,
                                 const Eigen::Vector3d& d, double max_t) {
  // Interval where the ray is inside the infinite cylinder, intersected with the z slab.
  const Eigen::Vector2d oc = o.head<2>() - c.center;
  const Eigen::Vector2d dd = d.head<2>();
  const double a = dd.squaredNorm();
  const double b = oc.dot(dd);
  const double cc = oc.squaredNorm() - c.radius_m * c.radius_m;
  double r0, r1;
  if (a < 1e-18) {
    if (cc > 0) return std::nullopt;
    r0 = -kInf;
    r1 = kInf;
  } else {
    const double disc = b * b - a * cc;
    if (disc < 0) return std::nullopt;
    const double sq = std::sqrt(disc);
    r0 = (-b - sq) / a;
    r1 = (-b + sq) / a;
  }
  double z0, z1;
  if (std::abs(d.z()) < 1e-15) {
    if (o.z() < c.z_min || o.z() > c.z_max) return std::nullopt;
    z0 = -kInf;
    z1 = kInf;
  } else {
    z0 = (c.z_min - o.z()) / d.z();
    z1 = (c.z_max - o.z()) / d.z();
    if (z0 > z1) std::swap(z0, z1);
  }
  const double t0 = std::max({r0, z0, 0.0});
  const double t1 = std::min(r1, z1);
  if (t0 > t1 || t0 > max_t) return std::nullopt;
  return t0;
}

// Sphere tracing on the exact capsule distance, inside the capsule's bounding box.
std::optional<double> rcCapsule(const Capsule& c, const Eigen::Vector3d& o,
                                const Eigen::Vector3d& d, double max_t) {
  Eigen::Vector3d lo, hi;
  bounds(c, &lo, &hi);
  double t0, t1;
  if (!slab(lo, hi, o, d, &t0, &t1) || t0 > max_t) return std::nullopt;
  double t = t0;
  const double t_end = std::min(t1, max_t);
  for (int it = 0; it < 256 && t <= t_end; ++it) {
    const double dist = sdCapsule(c, o + t * d, nullptr);
    if (dist < 1e-6) return t;
    t += dist;
  }
  return std::nullopt;
}

}  // namespace

double signedDistance(const Primitive& shape, const Eigen::Vector3d& p, Eigen::Vector3d* g) {
  return std::visit(Overloaded{[&](const Sphere& s) { return sdSphere(s, p, g); },
                               [&](const Box& b) { return sdBox(b, p, g); },
                               [&](const Cylinder& c) { return sdCylinder(c, p, g); },
                               [&](const Capsule& c) { return sdCapsule(c, p, g); }},
                    shape);
}

std::optional<double> raycast(const Primitive& shape, const Eigen::Vector3d& o,
                              const Eigen::Vector3d& d, double max_t) {
  return std::visit(Overloaded{[&](const Sphere& s) { return rcSphere(s, o, d, max_t); },
                               [&](const Box& b) { return rcBox(b, o, d, max_t); },
                               [&](const Cylinder& c) { return rcCylinder(c, o, d, max_t); },
                               [&](const Capsule& c) { return rcCapsule(c, o, d, max_t); }},
                    shape);
}

void bounds(const Primitive& shape, Eigen::Vector3d* lo, Eigen::Vector3d* hi) {
  std::visit(Overloaded{[&](const Sphere& s) {
                          *lo = s.center.array() - s.radius_m;
                          *hi = s.center.array() + s.radius_m;
                        },
                        [&](const Box& b) {
                          *lo = b.min;
                          *hi = b.max;
                        },
                        [&](const Cylinder& c) {
                          *lo = Eigen::Vector3d(c.center.x() - c.radius_m,
                                                c.center.y() - c.radius_m, c.z_min);
                          *hi = Eigen::Vector3d(c.center.x() + c.radius_m,
                                                c.center.y() + c.radius_m, c.z_max);
                        },
                        [&](const Capsule& c) {
                          *lo = c.from.cwiseMin(c.to).array() - c.radius_m;
                          *hi = c.from.cwiseMax(c.to).array() + c.radius_m;
                        }},
             shape);
}

PrimitiveField::PrimitiveField(const Config& config) : config_(config) {}

void PrimitiveField::add(const Primitive& shape) {
  Eigen::Vector3d lo, hi;
  bounds(shape, &lo, &hi);
  shapes_.push_back(shape);
  lo_.push_back(lo);
  hi_.push_back(hi);
  finalized_ = false;
}

void PrimitiveField::finalize() {
  buckets_.clear();
  finalized_ = true;
  if (shapes_.empty()) {
    grid_nx_ = grid_ny_ = 0;
    return;
  }
  Eigen::Vector2d lo(kInf, kInf), hi(-kInf, -kInf);
  for (size_t i = 0; i < shapes_.size(); ++i) {
    lo = lo.cwiseMin(lo_[i].head<2>());
    hi = hi.cwiseMax(hi_[i].head<2>());
  }
  grid_origin_ = lo;
  const double s = config_.bucket_m;
  grid_nx_ = std::max(1, static_cast<int>(std::ceil((hi.x() - lo.x()) / s + 1e-9)));
  grid_ny_ = std::max(1, static_cast<int>(std::ceil((hi.y() - lo.y()) / s + 1e-9)));
  buckets_.assign(static_cast<size_t>(grid_nx_) * grid_ny_, {});
  for (size_t i = 0; i < shapes_.size(); ++i) {
    const int x0 = std::clamp(static_cast<int>((lo_[i].x() - lo.x()) / s), 0, grid_nx_ - 1);
    const int x1 = std::clamp(static_cast<int>((hi_[i].x() - lo.x()) / s), 0, grid_nx_ - 1);
    const int y0 = std::clamp(static_cast<int>((lo_[i].y() - lo.y()) / s), 0, grid_ny_ - 1);
    const int y1 = std::clamp(static_cast<int>((hi_[i].y() - lo.y()) / s), 0, grid_ny_ - 1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) buckets_[y * grid_nx_ + x].push_back(static_cast<int>(i));
  }
}

double PrimitiveField::distanceBounded(const Eigen::Vector3d& p, double bound,
                                       Eigen::Vector3d* gradient) const {
  double best = bound;
  Eigen::Vector3d best_g = Eigen::Vector3d::Zero();
  if (config_.ground_z) {
    const double dz = p.z() - *config_.ground_z;
    if (dz < best) {
      best = dz;
      best_g = Eigen::Vector3d::UnitZ();
    }
  }
  auto consider = [&](int i) {
    // The distance to a shape's bounding box bounds its distance from below.
    const Eigen::Vector3d out = (lo_[i] - p).cwiseMax(p - hi_[i]).cwiseMax(0.0);
    if (out.norm() >= best) return;
    Eigen::Vector3d g;
    const double d = signedDistance(shapes_[i], p, &g);
    if (d < best) {
      best = d;
      best_g = g;
    }
  };
  if (!finalized_ || !std::isfinite(best)) {
    for (size_t i = 0; i < shapes_.size(); ++i) consider(static_cast<int>(i));
  } else if (grid_nx_ > 0) {
    // Only buckets overlapping the square of half-side `best` around p can improve on it.
    const double s = config_.bucket_m;
    const double r = std::max(best, 0.0);
    const int x0 = static_cast<int>(std::floor((p.x() - r - grid_origin_.x()) / s));
    const int x1 = static_cast<int>(std::floor((p.x() + r - grid_origin_.x()) / s));
    const int y0 = static_cast<int>(std::floor((p.y() - r - grid_origin_.y()) / s));
    const int y1 = static_cast<int>(std::floor((p.y() + r - grid_origin_.y()) / s));
    // Points inside a solid have best < 0; the bucket of p itself still holds every shape
    // that contains p, so scanning it (r = 0) is exact.
    for (int y = std::max(y0, 0); y <= std::min(y1, grid_ny_ - 1); ++y)
      for (int x = std::max(x0, 0); x <= std::min(x1, grid_nx_ - 1); ++x)
        for (int i : buckets_[y * grid_nx_ + x]) consider(i);
  }
  if (gradient) *gradient = best_g;
  return best;
}

double PrimitiveField::distance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) const {
  if (!p.allFinite()) {
    if (gradient) gradient->setZero();
    return -config_.truncation_m;
  }
  const double d = distanceBounded(p, config_.truncation_m, gradient);
  if (d >= config_.truncation_m && gradient) gradient->setZero();
  return d;
}

double PrimitiveField::exactDistance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) const {
  // Start from a finite bound so that bucket culling applies: the nearest shape's bounding
  // box distance plus its diagonal would do, but the ground (or a brute pass) is simpler.
  double bound = kInf;
  if (config_.ground_z) bound = std::abs(p.z() - *config_.ground_z) + 1e-9;
  if (!std::isfinite(bound)) return distanceBounded(p, kInf, gradient);
  return distanceBounded(p, bound, gradient);
}

std::optional<double> PrimitiveField::raycast(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                              double max_t) const {
  double best = max_t;
  bool hit = false;
  if (config_.ground_z) {
    const double gz = *config_.ground_z;
    if (o.z() <= gz) return 0.0;
    if (d.z() < -1e-15) {
      const double t = (gz - o.z()) / d.z();
      if (t <= best) {
        best = t;
        hit = true;
      }
    }
  }
  auto test = [&](int i) {
    const auto t = cinepilot::raycast(shapes_[i], o, d, best);
    if (t && *t <= best) {
      best = *t;
      hit = true;
    }
  };
  if (!finalized_ || grid_nx_ == 0) {
    for (size_t i = 0; i < shapes_.size(); ++i) test(static_cast<int>(i));
    return hit ? std::optional<double>(best) : std::nullopt;
  }
  // 2-D DDA over the buckets the ray's xy projection crosses, nearest first; stop once the
  // next bucket starts beyond the best hit so far.
  const double s = config_.bucket_m;
  const Eigen::Vector2d o2 = (o.head<2>() - grid_origin_) / s;
  const Eigen::Vector2d d2 = d.head<2>() / s;
  double t_in = 0, t_out = max_t;
  {
    // Clip to the grid rectangle.
    for (int a = 0; a < 2; ++a) {
      const double n = a == 0 ? grid_nx_ : grid_ny_;
      if (std::abs(d2(a)) < 1e-15) {
        if (o2(a) < 0 || o2(a) > n) return hit ? std::optional<double>(best) : std::nullopt;
        continue;
      }
      double ta = (0 - o2(a)) / d2(a), tb = (n - o2(a)) / d2(a);
      if (ta > tb) std::swap(ta, tb);
      t_in = std::max(t_in, ta);
      t_out = std::min(t_out, tb);
    }
    if (t_in > t_out) return hit ? std::optional<double>(best) : std::nullopt;
  }
  const Eigen::Vector2d start = o2 + t_in * d2;
  int cx = std::clamp(static_cast<int>(std::floor(start.x())), 0, grid_nx_ - 1);
  int cy = std::clamp(static_cast<int>(std::floor(start.y())), 0, grid_ny_ - 1);
  const int sx = d2.x() > 0 ? 1 : -1, sy = d2.y() > 0 ? 1 : -1;
  auto next_t = [&](double pos, double dir, int cell, int step) {
    if (std::abs(dir) < 1e-15) return kInf;
    const double boundary = step > 0 ? cell + 1 : cell;
    return (boundary - pos) / dir;
  };
  double tmx = next_t(o2.x(), d2.x(), cx, sx);
  double tmy = next_t(o2.y(), d2.y(), cy, sy);
  std::vector<char> seen(shapes_.size(), 0);
  double t_cell_start = t_in;
  while (t_cell_start <= best && t_cell_start <= t_out) {
    for (int i : buckets_[cy * grid_nx_ + cx]) {
      if (!seen[i]) {
        seen[i] = 1;
        test(i);
      }
    }
    if (tmx < tmy) {
      t_cell_start = tmx;
      cx += sx;
      tmx += sx / d2.x();
      if (cx < 0 || cx >= grid_nx_) break;
    } else {
      t_cell_start = tmy;
      cy += sy;
      tmy += sy / d2.y();
      if (cy < 0 || cy >= grid_ny_) break;
    }
  }
  return hit ? std::optional<double>(best) : std::nullopt;
}

bool PrimitiveField::segmentClear(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  const Eigen::Vector3d ab = b - a;
  const double len = ab.norm();
  if (len < 1e-12) return distanceBounded(a, kInf, nullptr) > 0;
  const auto t = raycast(a, ab / len, len);
  return !t.has_value() || *t >= len - 1e-9;
}

}  // namespace cinepilot
