#include "cinepilot/sim/camera_simulator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <variant>

#include <opencv2/imgproc.hpp>

#include "actor_figure.hpp"
#include "cinepilot/core/frames.hpp"
#include "cinepilot/core/log.hpp"

namespace cinepilot::sim {
namespace {

using Vec3 = Eigen::Vector3d;

cv::Scalar toScalar(const cv::Vec3b& c) { return cv::Scalar(c[0], c[1], c[2]); }

cv::Vec3b scale(const cv::Vec3b& c, double f) {
  return cv::Vec3b(cv::saturate_cast<uchar>(c[0] * f), cv::saturate_cast<uchar>(c[1] * f),
                   cv::saturate_cast<uchar>(c[2] * f));
}

uint32_t hash2(int x, int y) {
  uint32_t h = static_cast<uint32_t>(x) * 73856093u ^ static_cast<uint32_t>(y) * 19349663u;
  h *= 0x27d4eb2du;
  h ^= h >> 15;
  h *= 0x85ebca6bu;
  h ^= h >> 13;
  return h;
}

/// Projection, clipping (near plane + guard-banded side planes) and polygon filling.
class Painter {
 public:
  Painter(const CameraModel& K, const Eigen::Isometry3d& T_W_C, cv::Mat& img, double near,
          const Vec3& sun)
      : K_(K), img_(img), near_(near), sun_(sun.normalized()) {
    R_C_W_ = T_W_C.linear().transpose();
    t_C_W_ = -R_C_W_ * T_W_C.translation();
    eye_ = T_W_C.translation();
    const double guard = 0.5 * std::max(K.width_px, K.height_px);
    // Half-spaces a.x * x + a.z * z >= 0 etc. in C.
    planes_ = {Eigen::Vector3d(0, 0, 1),  // z >= near (handled with offset)
               Eigen::Vector3d(1, 0, (K.cx_px + guard) / K.fx_px),
               Eigen::Vector3d(-1, 0, (K.width_px - K.cx_px + guard) / K.fx_px),
               Eigen::Vector3d(0, 1, (K.cy_px + guard) / K.fy_px),
               Eigen::Vector3d(0, -1, (K.height_px - K.cy_px + guard) / K.fy_px)};
  }

  const Vec3& eye() const { return eye_; }
  Vec3 toC(const Vec3& p_W) const { return R_C_W_ * p_W + t_C_W_; }

  double shade(const Vec3& normal_W) const {
    return 0.62 + 0.38 * std::max(0.0, normal_W.dot(sun_));
  }

  /// Fills the convex polygon with corners pts_W (any winding).
  void polygon(const Vec3* pts_W, int n, const cv::Vec3b& colour) {
    buf_a_.clear();
    for (int i = 0; i < n; ++i) buf_a_.push_back(toC(pts_W[i]));
    if (!clip()) return;
    pix_.clear();
    constexpr int kShift = 3;
    constexpr double kScale = 1 << kShift;
    for (const Vec3& p : buf_a_) {
      const double u = K_.fx_px * p.x() / p.z() + K_.cx_px, v = K_.fy_px * p.y() / p.z() + K_.cy_px;
      pix_.emplace_back(static_cast<int>(std::lround(u * kScale)),
                        static_cast<int>(std::lround(v * kScale)));
    }
    cv::fillConvexPoly(img_, pix_.data(), static_cast<int>(pix_.size()), toScalar(colour),
                       cv::LINE_8, kShift);
  }

  /// A thick line (wire) from a to b.
  void line(const Vec3& a_W, const Vec3& b_W, double radius_m, const cv::Vec3b& colour) {
    Vec3 a = toC(a_W), b = toC(b_W);
    if (a.z() < near_ && b.z() < near_) return;
    if (a.z() < near_) a = a + (b - a) * ((near_ - a.z()) / (b.z() - a.z()));
    if (b.z() < near_) b = b + (a - b) * ((near_ - b.z()) / (a.z() - b.z()));
    auto px = [&](const Vec3& p) {
      return cv::Point2d(K_.fx_px * p.x() / p.z() + K_.cx_px, K_.fy_px * p.y() / p.z() + K_.cy_px);
    };
    cv::Point2d pa = px(a), pb = px(b);
    const cv::Rect bounds(-2, -2, img_.cols + 4, img_.rows + 4);
    cv::Point ia(cvRound(std::clamp(pa.x, -1e7, 1e7)), cvRound(std::clamp(pa.y, -1e7, 1e7)));
    cv::Point ib(cvRound(std::clamp(pb.x, -1e7, 1e7)), cvRound(std::clamp(pb.y, -1e7, 1e7)));
    if (!cv::clipLine(bounds, ia, ib)) return;
    const double z = std::max(near_, std::min(a.z(), b.z()));
    const int thickness =
        std::clamp(static_cast<int>(std::lround(K_.fx_px * 2 * radius_m / z)), 1, 60);
    cv::line(img_, ia, ib, toScalar(colour), thickness, cv::LINE_AA);
  }

 private:
  // Sutherland-Hodgman against the near plane and the guard-banded side planes.
  bool clip() {
    for (int k = 0; k < 5; ++k) {
      buf_b_.clear();
      const Eigen::Vector3d& pl = planes_[k];
      auto side = [&](const Vec3& p) {
        return k == 0 ? p.z() - near_ : pl.x() * p.x() + pl.y() * p.y() + pl.z() * p.z();
      };
      const int n = static_cast<int>(buf_a_.size());
      for (int i = 0; i < n; ++i) {
        const Vec3& p = buf_a_[i];
        const Vec3& q = buf_a_[(i + 1) % n];
        const double sp = side(p), sq = side(q);
        if (sp >= 0) buf_b_.push_back(p);
        if ((sp >= 0) != (sq >= 0)) buf_b_.push_back(p + (q - p) * (sp / (sp - sq)));
      }
      std::swap(buf_a_, buf_b_);
      if (buf_a_.size() < 3) return false;
    }
    return true;
  }

  const CameraModel& K_;
  cv::Mat& img_;
  double near_;
  Vec3 sun_;
  Eigen::Matrix3d R_C_W_;
  Vec3 t_C_W_, eye_;
  std::array<Eigen::Vector3d, 5> planes_;
  std::vector<Vec3> buf_a_, buf_b_;
  std::vector<cv::Point> pix_;
};

// ---- World objects -------------------------------------------------------------------------

constexpr int kPrismSides = 12;

cv::Vec3b materialColour(Material m) {
  switch (m) {
    case Material::kBuilding:
      return {150, 155, 165};
    case Material::kPole:
      return {105, 110, 118};
    case Material::kWire:
      return {30, 30, 35};
    case Material::kRock:
      return {120, 125, 130};
    case Material::kTrunk:
      return {40, 65, 95};
    case Material::kCanopy:
      return {45, 120, 55};
  }
  return {128, 128, 128};
}

void drawCylinder(Painter& P, const Cylinder& c, const cv::Vec3b& base, bool bark) {
  const Vec3& eye = P.eye();
  std::array<Vec3, 4> quad;
  for (int k = 0; k < kPrismSides; ++k) {
    const double a0 = 2 * M_PI * k / kPrismSides, a1 = 2 * M_PI * (k + 1) / kPrismSides,
                 am = 0.5 * (a0 + a1);
    const Vec3 n(std::cos(am), std::sin(am), 0);
    const Vec3 mid(c.center.x() + c.radius_m * n.x(), c.center.y() + c.radius_m * n.y(),
                   0.5 * (c.z_min + c.z_max));
    Vec3 to_face = mid - eye;
    to_face.z() = 0;
    if (n.dot(to_face) >= 0) continue;  // back face
    const Vec3 p0(c.center.x() + c.radius_m * std::cos(a0),
                  c.center.y() + c.radius_m * std::sin(a0), 0);
    const Vec3 p1(c.center.x() + c.radius_m * std::cos(a1),
                  c.center.y() + c.radius_m * std::sin(a1), 0);
    quad = {Vec3(p0.x(), p0.y(), c.z_min), Vec3(p1.x(), p1.y(), c.z_min),
            Vec3(p1.x(), p1.y(), c.z_max), Vec3(p0.x(), p0.y(), c.z_max)};
    double f = P.shade(n);
    if (bark && (k % 2)) f *= 0.85;
    P.polygon(quad.data(), 4, scale(base, f));
  }
  const bool top = eye.z() > c.z_max, bottom = eye.z() < c.z_min;
  if (top || bottom) {
    std::array<Vec3, kPrismSides> cap;
    for (int k = 0; k < kPrismSides; ++k) {
      const double a = 2 * M_PI * k / kPrismSides;
      cap[k] = Vec3(c.center.x() + c.radius_m * std::cos(a),
                    c.center.y() + c.radius_m * std::sin(a), top ? c.z_max : c.z_min);
    }
    P.polygon(cap.data(), kPrismSides, scale(base, P.shade(Vec3(0, 0, top ? 1 : -1))));
  }
}

/// The silhouette disc of a sphere (radius `frac` of it, centred `offset` radii towards `dir`).
void sphereDisc(Painter& P, const Sphere& s, double frac, const Vec3& offset_W,
                const cv::Vec3b& colour) {
  const Vec3 to_eye = P.eye() - s.center;
  const double D = to_eye.norm(), r = s.radius_m;
  const Vec3 u = to_eye / D;
  const Vec3 centre = s.center + (r * r / D) * u + offset_W;
  const double rr = frac * r * std::sqrt(std::max(0.0, 1 - r * r / (D * D)));
  Vec3 e1 = u.cross(Vec3::UnitZ());
  if (e1.norm() < 1e-6) e1 = u.cross(Vec3::UnitX());
  e1.normalize();
  const Vec3 e2 = u.cross(e1);
  constexpr int kN = 20;
  std::array<Vec3, kN> pts;
  for (int k = 0; k < kN; ++k) {
    const double a = 2 * M_PI * k / kN;
    pts[k] = centre + rr * (std::cos(a) * e1 + std::sin(a) * e2);
  }
  P.polygon(pts.data(), kN, colour);
}

void drawSphere(Painter& P, const Sphere& s, const cv::Vec3b& base, int seed, cv::Mat& img) {
  const Vec3 to_eye = P.eye() - s.center;
  const double D = to_eye.norm();
  if (D <= s.radius_m * 1.0001) {  // inside: the whole view is this colour
    img.setTo(toScalar(scale(base, 0.5)));
    return;
  }
  const Vec3 u = to_eye / D;
  sphereDisc(P, s, 1.0, Vec3::Zero(), scale(base, 0.7));
  // Highlight towards the sun and a few darker leaf clumps (deterministic per object).
  const Vec3 sun = Vec3(0.45, 0.3, 0.84).normalized();
  const Vec3 sun_perp = (sun - sun.dot(u) * u);
  sphereDisc(P, s, 0.62, 0.3 * s.radius_m * sun_perp, scale(base, 1.05));
  Vec3 e1 = u.cross(Vec3::UnitZ());
  if (e1.norm() < 1e-6) e1 = u.cross(Vec3::UnitX());
  e1.normalize();
  const Vec3 e2 = u.cross(e1);
  for (int k = 0; k < 3; ++k) {
    const uint32_t h = hash2(seed, k);
    const double a = (h & 1023) / 1023.0 * 2 * M_PI,
                 rad = 0.35 + 0.35 * ((h >> 10) & 1023) / 1023.0;
    const Vec3 off = s.radius_m * rad * (std::cos(a) * e1 + std::sin(a) * e2);
    sphereDisc(P, s, 0.28, off, scale(base, k == 0 ? 1.2 : 0.8));
  }
}

void drawBox(Painter& P, const Box& b, const cv::Vec3b& base) {
  const Vec3& eye = P.eye();
  for (int axis = 0; axis < 3; ++axis) {
    for (int sgn = -1; sgn <= 1; sgn += 2) {
      const double coord = sgn > 0 ? b.max(axis) : b.min(axis);
      if (sgn > 0 ? eye(axis) <= coord : eye(axis) >= coord) continue;  // not facing the eye
      const int i1 = (axis + 1) % 3, i2 = (axis + 2) % 3;
      std::array<Vec3, 4> q;
      const double c1[4] = {b.min(i1), b.max(i1), b.max(i1), b.min(i1)};
      const double c2[4] = {b.min(i2), b.min(i2), b.max(i2), b.max(i2)};
      for (int k = 0; k < 4; ++k) {
        q[k](axis) = coord;
        q[k](i1) = c1[k];
        q[k](i2) = c2[k];
      }
      Vec3 n = Vec3::Zero();
      n(axis) = sgn;
      P.polygon(q.data(), 4, scale(base, P.shade(n)));
    }
  }
}

// ---- Actor ---------------------------------------------------------------------------------

struct Face {
  Face() {
    for (auto& p : pts) p.setZero();
  }
  std::array<Vec3, 16> pts;
  int n = 0;
  cv::Vec3b colour;
  double depth = 0;
};

struct PlacedFigure {
  std::vector<detail::FigurePart> parts;
  Eigen::Matrix3d R_W_A;
  Vec3 t_W_A;
  double height_m = 1.8;
};

PlacedFigure placeFigure(const ActorState& actor, ActorKind kind) {
  PlacedFigure f;
  f.parts = detail::buildFigure(kind, actor.gait_phase_rad);
  f.R_W_A = Eigen::AngleAxisd(actor.yaw_rad, Vec3::UnitZ()).toRotationMatrix();
  const double centre_h = kind == ActorKind::kCar ? 0.75 : 1.0;
  f.t_W_A = actor.position_W - Vec3(0, 0, centre_h);
  f.height_m = kind == ActorKind::kCar ? 1.55 : (kind == ActorKind::kBicycle ? 1.75 : 1.8);
  return f;
}

/// Corners (W) of part faces: boxes -> 6 quads; discs -> one 16-gon.
void partGeometry(const PlacedFigure& fig, const detail::FigurePart& part, std::vector<Face>* faces,
                  const Vec3& eye, const Painter* P, std::vector<Vec3>* all_points) {
  const Eigen::Matrix3d R = fig.R_W_A * part.R_A_P;
  const Vec3 c = fig.R_W_A * part.center_A + fig.t_W_A;
  const Vec3& h = part.half_extents;
  if (part.disc) {
    Face f, hub;
    f.n = hub.n = 16;
    for (int k = 0; k < 16; ++k) {
      const double a = 2 * M_PI * k / 16;
      f.pts[k] = c + R * Vec3(h.x() * std::cos(a), 0, h.z() * std::sin(a));
      hub.pts[k] = c + R * Vec3(0.62 * h.x() * std::cos(a), 0, 0.62 * h.z() * std::sin(a));
      if (all_points) all_points->push_back(f.pts[k]);
    }
    if (faces) {
      f.colour = part.face_bgr[0];
      f.depth = (c - eye).norm();
      hub.colour = part.hub_bgr;
      hub.depth = f.depth - 1e-4;
      faces->push_back(f);
      faces->push_back(hub);
    }
    return;
  }
  if (all_points)
    for (int k = 0; k < 8; ++k)
      all_points->push_back(c + R * Vec3((k & 1) ? h.x() : -h.x(), (k & 2) ? h.y() : -h.y(),
                                         (k & 4) ? h.z() : -h.z()));
  if (!faces) return;
  for (int fi = 0; fi < 6; ++fi) {
    const int axis = fi / 2;
    const double sgn = (fi % 2 == 0) ? 1 : -1;
    Vec3 n_P = Vec3::Zero();
    n_P(axis) = sgn;
    const Vec3 n_W = R * n_P;
    const Vec3 centre = c + R * (n_P.cwiseProduct(h));
    if (n_W.dot(centre - eye) >= 0) continue;
    const int i1 = (axis + 1) % 3, i2 = (axis + 2) % 3;
    const double s1[4] = {-1, 1, 1, -1}, s2[4] = {-1, -1, 1, 1};
    Face f;
    f.n = 4;
    for (int k = 0; k < 4; ++k) {
      Vec3 q = n_P.cwiseProduct(h);
      q(i1) = s1[k] * h(i1);
      q(i2) = s2[k] * h(i2);
      f.pts[k] = c + R * q;
    }
    f.colour = scale(part.face_bgr[fi], P ? P->shade(n_W) : 1.0);
    f.depth = (centre - eye).norm();
    faces->push_back(f);
    // Horizontal stripes on the front and side faces (not on top/bottom, not on the back).
    if (part.stripes > 0 && axis != 2 && fi != 1) {
      const int bands = 2 * part.stripes + 1;
      for (int sidx = 1; sidx < bands; sidx += 2) {
        Face st;
        st.n = 4;
        const double z0 = -h.z() + 2 * h.z() * sidx / bands,
                     z1 = -h.z() + 2 * h.z() * (sidx + 1) / bands;
        const int other = axis == 0 ? 1 : 0;  // the horizontal axis of this face
        const double sx[4] = {-1, 1, 1, -1};
        const double zz[4] = {z0, z0, z1, z1};
        for (int k = 0; k < 4; ++k) {
          Vec3 q = n_P.cwiseProduct(h) * 1.001;
          q(other) = sx[k] * h(other);
          q(2) = zz[k];
          st.pts[k] = c + R * q;
        }
        st.colour = scale(part.stripe_bgr, P ? P->shade(n_W) : 1.0);
        st.depth = f.depth - 1e-4;
        faces->push_back(st);
      }
    }
  }
}

// ---- Ground texture ------------------------------------------------------------------------

constexpr int kGrassTexels = 1024;         // texture side [texels], a power of two
constexpr double kGrassTexelM = 1.0 / 16;  // [m] per texel of level 0: the tile is 64 m wide

/// Tileable value noise in [0, 1] with `cells` lattice cells across the texture (smoothstep
/// interpolation, lattice values from hash2 with `salt`).
float tileNoise(int x, int y, int cells, int salt) {
  const float cell = static_cast<float>(kGrassTexels) / cells;
  const float fx = x / cell, fy = y / cell;
  const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
  float tx = fx - ix, ty = fy - iy;
  tx = tx * tx * (3 - 2 * tx);
  ty = ty * ty * (3 - 2 * ty);
  auto v = [&](int a, int b) {
    return static_cast<float>(hash2((a % cells) + salt * 7919, (b % cells) - salt * 104729) &
                              1023) /
           1023.0f;
  };
  const float a = v(ix, iy) + (v(ix + 1, iy) - v(ix, iy)) * tx;
  const float b = v(ix, iy + 1) + (v(ix + 1, iy + 1) - v(ix, iy + 1)) * tx;
  return a + (b - a) * ty;
}

/// A meadow: lush and dry grass in patches of a few metres, darker tufts at 0.5-1 m, blades
/// and soil specks at texel scale, plus bare-earth spots; then its mip pyramid (exact 2 x 2
/// means, so every level tiles). Computed once: an immutable table, like a lookup table.
const std::vector<cv::Mat>& grassTexture() {
  static const std::vector<cv::Mat> levels = [] {
    cv::Mat tex(kGrassTexels, kGrassTexels, CV_8UC3);
    const float lush[3] = {48, 118, 58}, dry[3] = {72, 150, 128}, soil[3] = {62, 98, 120};
    for (int y = 0; y < kGrassTexels; ++y) {
      cv::Vec3b* row = tex.ptr<cv::Vec3b>(y);
      for (int x = 0; x < kGrassTexels; ++x) {
        const float patch =
            0.6f * tileNoise(x, y, 8, 1) + 0.4f * tileNoise(x, y, 32, 2);  // 8 m, 2 m
        const float dryness = std::clamp((patch - 0.35f) * 2.2f, 0.0f, 1.0f);
        const float tuft = tileNoise(x, y, 96, 3);  // ~0.7 m
        const float earth = std::clamp((tileNoise(x, y, 24, 4) - 0.78f) * 6.0f, 0.0f, 1.0f);
        const float blade = static_cast<float>(hash2(x * 3 + 11, y * 5 - 7) & 255) / 255.0f;
        const float shade = 0.78f + 0.3f * tuft + 0.22f * (blade - 0.5f);
        for (int c = 0; c < 3; ++c) {
          float g = lush[c] + (dry[c] - lush[c]) * dryness;
          g += (soil[c] - g) * earth * (0.6f + 0.4f * blade);
          row[x][c] = cv::saturate_cast<uchar>(g * shade);
        }
      }
    }
    std::vector<cv::Mat> out{tex};
    while (out.back().cols > 1) {
      cv::Mat half;
      cv::resize(out.back(), half, cv::Size(out.back().cols / 2, out.back().rows / 2), 0, 0,
                 cv::INTER_AREA);
      out.push_back(half);
    }
    return out;
  }();
  return levels;
}

// ---- Photo billboards ------------------------------------------------------------------------

/// One billboard in W: corners top-left, top-right, bottom-right, bottom-left as seen from the
/// camera, in a vertical plane through the actor's ground point facing the camera.
struct BillboardQuad {
  const detail::BillboardImage* image = nullptr;
  bool mirror = false;
  std::array<Vec3, 4> corners_W;
  Vec3 normal_W = Vec3::UnitX();  // horizontal, towards the camera
};

std::vector<BillboardQuad> billboardQuads(const detail::ActorBillboards& bb, unsigned variant,
                                          const ActorState& actor, ActorKind kind,
                                          const Vec3& eye) {
  const Vec3 g = placeFigure(actor, kind).t_W_A;
  Vec3 n = eye - g;
  n.z() = 0;
  // Straight above the actor: show its side (the plane along its direction of motion).
  if (n.norm() < 1e-6) n = Vec3(-std::sin(actor.yaw_rad), std::cos(actor.yaw_rad), 0);
  n.normalize();
  const Vec3 right = Vec3::UnitZ().cross(n);  // the image's right for a camera without roll
  const double bearing = std::atan2(-n.y(), -n.x());
  std::vector<BillboardQuad> out;
  for (const detail::BillboardLayer& l :
       bb.layers(kind, wrapAngle(actor.yaw_rad - bearing), variant)) {
    BillboardQuad q;
    q.image = l.image;
    q.mirror = l.mirror;
    q.normal_W = n;
    const Vec3 c = g + l.offset_m * right;
    const Vec3 half = 0.5 * l.width_m * right, up = l.height_m * Vec3::UnitZ();
    q.corners_W = {c - half + up, c + half + up, c + half, c - half};
    out.push_back(q);
  }
  return out;
}

/// Draws a soft contact shadow: a dark disc on the ground under the actor, shifted away from
/// the sun, so that the cut-out stands on the ground instead of floating over it.
void drawShadow(cv::Mat& img, const CameraModel& K, const Eigen::Isometry3d& T_C_W,
                const Vec3& ground_W, double radius_m, const Vec3& sun_W, double near_m,
                cv::Mat& scratch) {
  Vec3 away(-sun_W.x(), -sun_W.y(), 0);
  if (away.norm() > 1e-6) away = away.normalized() * (0.3 * radius_m);
  constexpr int kN = 18;
  std::array<cv::Point2f, kN> px;
  for (int k = 0; k < kN; ++k) {
    const double a = 2 * M_PI * k / kN;
    const Vec3 p = T_C_W * (ground_W + away +
                            Vec3(radius_m * std::cos(a), 0.7 * radius_m * std::sin(a), 0.01));
    if (p.z() < near_m) return;
    px[k] = cv::Point2f(static_cast<float>(K.fx_px * p.x() / p.z() + K.cx_px),
                        static_cast<float>(K.fy_px * p.y() / p.z() + K.cy_px));
  }
  const cv::Rect box = cv::boundingRect(std::vector<cv::Point2f>(px.begin(), px.end()));
  const cv::Rect roi =
      (box + cv::Size(4, 4) - cv::Point(2, 2)) & cv::Rect(0, 0, img.cols, img.rows);
  if (roi.area() <= 0 || box.width > 4 * img.cols) return;
  scratch.create(roi.size(), CV_8UC1);
  scratch.setTo(0);
  std::array<cv::Point, kN> ipx;
  for (int k = 0; k < kN; ++k)
    ipx[k] = cv::Point(cvRound((px[k].x - roi.x) * 8), cvRound((px[k].y - roi.y) * 8));
  cv::fillConvexPoly(scratch, ipx.data(), kN, cv::Scalar(255), cv::LINE_AA, 3);
  cv::GaussianBlur(scratch, scratch, cv::Size(5, 5), 0);
  cv::Mat dst = img(roi);
  for (int y = 0; y < roi.height; ++y) {
    const uchar* m = scratch.ptr<uchar>(y);
    uchar* d = dst.ptr<uchar>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (!m[x]) continue;
      const int f = 255 - (m[x] * 100) / 255;  // down to 61 % brightness in the core
      for (int c = 0; c < 3; ++c) d[3 * x + c] = static_cast<uchar>((d[3 * x + c] * f) / 255);
    }
  }
}

/// Warps a cut-out onto its projected quad and composites it (premultiplied alpha), lit by
/// the sun on its camera-facing side and hazed like the ground at that distance. Skipped when
/// a corner is behind the near plane (the camera is inside the actor).
void drawBillboard(cv::Mat& img, const CameraModel& K, const Eigen::Isometry3d& T_C_W,
                   const BillboardQuad& q, double near_m, const Vec3& sun_W, double haze_distance_m,
                   cv::Mat& scratch) {
  std::array<cv::Point2f, 4> dst;
  double dist = 0;
  for (int k = 0; k < 4; ++k) {
    const Vec3 p = T_C_W * q.corners_W[k];
    if (p.z() < near_m) return;
    dist += 0.25 * p.norm();
    const double u = K.fx_px * p.x() / p.z() + K.cx_px, v = K.fy_px * p.y() / p.z() + K.cy_px;
    if (std::abs(u) > 1e6 || std::abs(v) > 1e6) return;
    dst[k] = cv::Point2f(static_cast<float>(u), static_cast<float>(v));
  }
  const cv::Rect box = cv::boundingRect(std::vector<cv::Point2f>(dst.begin(), dst.end()));
  const cv::Rect roi =
      (box + cv::Size(2, 2) - cv::Point(1, 1)) & cv::Rect(0, 0, img.cols, img.rows);
  if (roi.area() <= 0) return;
  // The pyramid level nearest above the size on screen: warping then only magnifies or
  // shrinks by less than 2 (bilinear sampling does not alias).
  const double h_px = std::max(cv::norm(dst[3] - dst[0]), cv::norm(dst[2] - dst[1]));
  size_t level = 0;
  while (level + 1 < q.image->levels.size() && q.image->levels[level + 1].rows >= h_px) ++level;
  const cv::Mat& src = q.image->levels[level];
  const float w = static_cast<float>(src.cols), h = static_cast<float>(src.rows);
  std::array<cv::Point2f, 4> from = {cv::Point2f(0, 0), cv::Point2f(w, 0), cv::Point2f(w, h),
                                     cv::Point2f(0, h)};
  if (q.mirror) {
    std::swap(from[0], from[1]);
    std::swap(from[2], from[3]);
  }
  for (auto& p : from) p -= cv::Point2f(0.5f, 0.5f);  // pixel centres at integer coordinates
  std::array<cv::Point2f, 4> to;
  for (int k = 0; k < 4; ++k)
    to[k] =
        dst[k] - cv::Point2f(static_cast<float>(roi.x) + 0.5f, static_cast<float>(roi.y) + 0.5f);
  const cv::Mat M = cv::getPerspectiveTransform(from.data(), to.data());
  cv::warpPerspective(src, scratch, M, roi.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                      cv::Scalar::all(0));
  const double lambert = std::max(0.0, q.normal_W.dot(sun_W.normalized()));
  const double hz = dist / (dist + haze_distance_m);
  const int gain = static_cast<int>(256 * (0.82 + 0.3 * lambert) * (1 - hz));
  const int haze[3] = {static_cast<int>(215 * hz * 256), static_cast<int>(205 * hz * 256),
                       static_cast<int>(190 * hz * 256)};
  cv::Mat out = img(roi);
  for (int y = 0; y < roi.height; ++y) {
    const cv::Vec4b* s = scratch.ptr<cv::Vec4b>(y);
    uchar* d = out.ptr<uchar>(y);
    for (int x = 0; x < roi.width; ++x) {
      const int a = s[x][3];
      if (!a) continue;
      for (int c = 0; c < 3; ++c) {
        // premultiplied: out = dst (1 - a) + gain * colour + haze * a
        const int v =
            (d[3 * x + c] * (255 - a)) / 255 + ((s[x][c] * gain + (haze[c] * a) / 255) >> 8);
        d[3 * x + c] = static_cast<uchar>(std::min(255, v));
      }
    }
  }
}

}  // namespace

CameraSimulator::CameraSimulator(const CameraModel& model, const World& world, const Config& config)
    : model_(model), world_(world), config_(config), rng_(config.seed) {
  if (model_.distortion.cwiseAbs().maxCoeff() > 0)
    throw std::invalid_argument(
        "CameraSimulator: the renderer is a pinhole; use a camera model without distortion");
  if (model_.width_px < 1 || model_.height_px < 1 || !(model_.fx_px > 0) || !(model_.fy_px > 0))
    throw std::invalid_argument("CameraSimulator: invalid camera model");
  if (config_.photo_actor) {
    try {
      billboards_ = detail::ActorBillboards::load(config_.actor_assets_dir);
    } catch (const std::exception& e) {
      photo_status_ = e.what();
      log::warn(
          "camera simulator: {}; drawing the procedural actor figure instead, which a real COCO "
          "detector "
          "(--detector dnn) recognises in few frames. Install the photos with `bash "
          "tools/setup.sh` "
          "(Debian opencv-doc and darknet, then tools/sim_assets/prepare_actor_assets.py)",
          photo_status_);
    }
  }
  if (config_.pixel_noise > 0) {
    // A noise texture larger than the image, sampled at a random offset per frame.
    noise_.create(model_.height_px + 64, model_.width_px + 64, CV_8UC3);
    cv::RNG r(static_cast<uint64>(config_.seed));
    r.fill(noise_, cv::RNG::NORMAL, cv::Scalar::all(8), cv::Scalar::all(config_.pixel_noise));
  }
}

bool CameraSimulator::rendersPhotos(ActorKind kind) const {
  return billboards_ && billboards_->has(kind);
}

double CameraSimulator::cameraYaw(const Eigen::Matrix3d& R_W_C) {
  const Vec3 z = R_W_C.col(2);
  if (z.head<2>().norm() > 1e-6) return std::atan2(z.y(), z.x());
  const Vec3 up = -R_W_C.col(1);
  return std::atan2(up.y(), up.x());
}

Eigen::Isometry3d CameraSimulator::lookAt(const Vec3& eye, const Vec3& target) {
  Vec3 z = (target - eye).normalized();
  Vec3 x = z.cross(Vec3::UnitZ());
  if (x.norm() < 1e-9) x = Vec3::UnitY().cross(z);
  x.normalize();
  const Vec3 y = z.cross(x);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = eye;
  return T;
}

CameraTruth CameraSimulator::computeTruth(const Eigen::Isometry3d& T_W_C, const ActorState& actor,
                                          ActorKind kind) const {
  CameraTruth t;
  if (!T_W_C.matrix().allFinite() || !actor.position_W.allFinite()) return t;
  const Vec3 eye = T_W_C.translation();
  const Eigen::Isometry3d T_C_W = T_W_C.inverse();
  t.camera_yaw_rad = cameraYaw(T_W_C.linear());
  t.heading_image_rad = wrapAngle(actor.yaw_rad - t.camera_yaw_rad);
  t.distance_m = (actor.position_W - eye).norm();
  if (auto c = model_.project(T_C_W * actor.position_W)) t.centre_px = *c;

  const PlacedFigure fig = placeFigure(actor, kind);
  std::vector<Vec3> pts;
  if (rendersPhotos(kind)) {
    // The cut-outs are cropped to their masks, so the quads' extent is the drawn actor's.
    for (const BillboardQuad& q :
         billboardQuads(*billboards_, config_.actor_variant, actor, kind, eye))
      pts.insert(pts.end(), q.corners_W.begin(), q.corners_W.end());
  } else {
    for (const auto& part : fig.parts) partGeometry(fig, part, nullptr, eye, nullptr, &pts);
  }
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  int in_front = 0;
  for (const Vec3& p_W : pts) {
    const Vec3 p = T_C_W * p_W;
    if (p.z() <= config_.near_plane_m) continue;
    ++in_front;
    const double u = model_.fx_px * p.x() / p.z() + model_.cx_px,
                 v = model_.fy_px * p.y() / p.z() + model_.cy_px;
    x0 = std::min(x0, u);
    x1 = std::max(x1, u);
    y0 = std::min(y0, v);
    y1 = std::max(y1, v);
  }
  if (in_front > 0) {
    const double W = model_.width_px, H = model_.height_px;
    const double cx0 = std::clamp(x0, 0.0, W), cx1 = std::clamp(x1, 0.0, W);
    const double cy0 = std::clamp(y0, 0.0, H), cy1 = std::clamp(y1, 0.0, H);
    if (cx1 - cx0 >= 1 && cy1 - cy0 >= 1) t.box_px = cv::Rect2d(cx0, cy0, cx1 - cx0, cy1 - cy0);
  }
  const PrimitiveField& field = world_.field();
  t.line_of_sight_clear = field.segmentClear(eye, actor.position_W);
  const double fr[5] = {0.12, 0.35, 0.6, 0.78, 0.93};
  int clear = 0;
  for (double f : fr) {
    Vec3 p = fig.t_W_A + Vec3(0, 0, f * fig.height_m);
    if (field.segmentClear(eye, p)) ++clear;
  }
  t.visible_fraction = clear / 5.0;
  t.detectable = t.box_px.has_value() && t.line_of_sight_clear;
  return t;
}

void CameraSimulator::drawGround(const Eigen::Isometry3d& T_W_C, cv::Mat& out) {
  // Drawn at 1/ground_subsample resolution and upscaled (the texture is smooth enough).
  const int sub = std::max(1, config_.ground_subsample);
  cv::Mat& bgr = sub > 1 ? ground_small_ : out;
  if (sub > 1) bgr.create((out.rows + sub - 1) / sub, (out.cols + sub - 1) / sub, CV_8UC3);
  const Eigen::Matrix3f R = T_W_C.linear().cast<float>();
  Eigen::Vector3f o = T_W_C.translation().cast<float>();
  o.z() = std::max(o.z(), 0.02f);
  // Pixel (u, v) of the small image is pixel sub * (u + 0.5) - 0.5 of the full one.
  const float fx = static_cast<float>(model_.fx_px / sub),
              fy = static_cast<float>(model_.fy_px / sub);
  const float cx = static_cast<float>((model_.cx_px + 0.5) / sub - 0.5);
  const float cy = static_cast<float>((model_.cy_px + 0.5) / sub - 0.5);
  const Eigen::Vector3f du = R.col(0) / fx;
  const float inv_checker = static_cast<float>(1.0 / config_.checker_m);
  const float haze_m = static_cast<float>(config_.haze_distance_m);
  const float haze[3] = {215, 205, 190};
  const float sky_h[3] = {235, 222, 200}, sky_z[3] = {205, 140, 70};
  const float grass_a[3] = {62, 150, 92}, grass_b[3] = {50, 122, 74};
  const std::vector<cv::Mat>* grass = config_.grass_texture ? &grassTexture() : nullptr;
  const int max_level = grass ? static_cast<int>(grass->size()) - 1 : 0;
  const float inv_texel = static_cast<float>(1.0 / kGrassTexelM);
  // floor() without a libm call (the x86-64 baseline has no SSE4.1 round instruction).
  auto ifloor = [](float x) {
    const int i = static_cast<int>(x);
    return i - (x < static_cast<float>(i) ? 1 : 0);
  };
  for (int v = 0; v < bgr.rows; ++v) {
    const Eigen::Vector3f base = R.col(1) * ((v - cy) / fy) + R.col(2) - R.col(0) * (cx / fx);
    uchar* row = bgr.ptr<uchar>(v);
    float dx = base.x(), dy = base.y(), dz = base.z();
    for (int u = 0; u < bgr.cols; ++u, dx += du.x(), dy += du.y(), dz += du.z()) {
      const float dn2 = dx * dx + dy * dy + dz * dz;
      const float dn = std::sqrt(dn2);
      float c0, c1, c2;
      if (dz < -1e-5f * dn) {
        const float t = -o.z() / dz;
        const float gx = o.x() + t * dx, gy = o.y() + t * dy;
        const float dist = t * dn;
        // Ground footprint of one pixel [m]: blends texture out before it aliases.
        const float footprint = dist * dn / (fx * -dz);
        const float hz = dist / (dist + haze_m);  // haze share, 0 near .. 1 at the horizon
        if (grass) {
          // The mip level whose texel is about the footprint, sampled bilinearly.
          int level = 0;
          std::frexp(std::max(footprint * inv_texel, 1.0f), &level);
          level = std::min(level - 1, max_level);
          const cv::Mat& L = grass->at(static_cast<size_t>(level));
          const int mask = L.cols - 1;
          const float scale = inv_texel / static_cast<float>(1 << level);
          const float tu = gx * scale - 0.5f, tv = gy * scale - 0.5f;
          const int iu = ifloor(tu), iv = ifloor(tv);
          const float fu = tu - iu, fv = tv - iv;
          const uchar* r0 = L.ptr<uchar>(iv & mask);
          const uchar* r1 = L.ptr<uchar>((iv + 1) & mask);
          const int a = 3 * (iu & mask), b = 3 * ((iu + 1) & mask);
          float g[3];
          for (int c = 0; c < 3; ++c) {
            const float top = r0[a + c] + (r0[b + c] - r0[a + c]) * fu;
            const float bot = r1[a + c] + (r1[b + c] - r1[a + c]) * fu;
            g[c] = top + (bot - top) * fv;
          }
          c0 = g[0] + (haze[0] - g[0]) * hz;
          c1 = g[1] + (haze[1] - g[1]) * hz;
          c2 = g[2] + (haze[2] - g[2]) * hz;
          row[3 * u + 0] = static_cast<uchar>(std::clamp(c0, 0.0f, 255.0f));
          row[3 * u + 1] = static_cast<uchar>(std::clamp(c1, 0.0f, 255.0f));
          row[3 * u + 2] = static_cast<uchar>(std::clamp(c2, 0.0f, 255.0f));
          continue;
        }
        const int ix = ifloor(gx * inv_checker), iy = ifloor(gy * inv_checker);
        const float checker_w = std::clamp(1.5f - footprint * 1.5f, 0.0f, 1.0f);
        const float noise_w = std::clamp(1.5f - footprint * 4.0f, 0.0f, 1.0f);
        const float mix = ((ix + iy) & 1) ? 0.5f + 0.5f * checker_w : 0.5f - 0.5f * checker_w;
        const uint32_t h = hash2(ifloor(gx * 2.0f), ifloor(gy * 2.0f));
        const float n = (static_cast<float>(h & 255) * (1.0f / 255.0f) - 0.5f) * 28.0f * noise_w;
        const float g0 = grass_a[0] + (grass_b[0] - grass_a[0]) * mix + n;
        const float g1 = grass_a[1] + (grass_b[1] - grass_a[1]) * mix + n;
        const float g2 = grass_a[2] + (grass_b[2] - grass_a[2]) * mix + n;
        c0 = g0 + (haze[0] - g0) * hz;
        c1 = g1 + (haze[1] - g1) * hz;
        c2 = g2 + (haze[2] - g2) * hz;
      } else {
        const float e = std::clamp(dz / dn, 0.0f, 1.0f);
        const float w = e * (2.0f - e);
        c0 = sky_h[0] + (sky_z[0] - sky_h[0]) * w;
        c1 = sky_h[1] + (sky_z[1] - sky_h[1]) * w;
        c2 = sky_h[2] + (sky_z[2] - sky_h[2]) * w;
      }
      row[3 * u + 0] = static_cast<uchar>(std::clamp(c0, 0.0f, 255.0f));
      row[3 * u + 1] = static_cast<uchar>(std::clamp(c1, 0.0f, 255.0f));
      row[3 * u + 2] = static_cast<uchar>(std::clamp(c2, 0.0f, 255.0f));
    }
  }
  if (sub > 1) cv::resize(bgr, out, out.size(), 0, 0, cv::INTER_LINEAR);
}

void CameraSimulator::render(const Eigen::Isometry3d& T_W_C, const ActorState& actor,
                             ActorKind kind, cv::Mat& bgr, CameraTruth* truth) {
  bgr.create(model_.height_px, model_.width_px, CV_8UC3);
  if (!T_W_C.matrix().allFinite()) {
    bgr.setTo(cv::Scalar::all(128));
    if (truth) *truth = CameraTruth{};
    return;
  }
  drawGround(T_W_C, bgr);
  Painter P(model_, T_W_C, bgr, config_.near_plane_m, config_.sun_W);
  const Vec3 eye = T_W_C.translation();
  const Eigen::Isometry3d T_C_W = T_W_C.inverse();

  // Visible objects, far to near; the actor (index -1) among them.
  struct Item {
    double depth;
    int index;
  };
  std::vector<Item> items;
  const auto& objects = world_.objects();
  const double W = model_.width_px, H = model_.height_px;
  const double ax0 = -model_.cx_px / model_.fx_px, ax1 = (W - model_.cx_px) / model_.fx_px;
  const double ay0 = -model_.cy_px / model_.fy_px, ay1 = (H - model_.cy_px) / model_.fy_px;
  auto in_frustum = [&](const Vec3& c_W, double r) {
    const Vec3 c = T_C_W * c_W;
    if (c.z() < config_.near_plane_m - r) return false;
    auto outside = [&](double lin, double a) { return (lin - a * c.z()) / std::sqrt(1 + a * a); };
    if (outside(c.x(), ax0) < -r || -outside(c.x(), ax1) < -r) return false;
    if (outside(c.y(), ay0) < -r || -outside(c.y(), ay1) < -r) return false;
    return true;
  };
  for (int i = 0; i < static_cast<int>(objects.size()); ++i) {
    Vec3 lo, hi;
    bounds(objects[i].shape, &lo, &hi);
    const double d = signedDistance(objects[i].shape, eye);
    if (d > config_.max_draw_distance_m) continue;
    if (!in_frustum(0.5 * (lo + hi), 0.5 * (hi - lo).norm())) continue;
    items.push_back({d, i});
  }
  const double actor_depth = (actor.position_W - eye).norm() - 0.6;
  if (actor.position_W.allFinite() && in_frustum(actor.position_W, 2.5))
    items.push_back({actor_depth, -1});
  std::sort(items.begin(), items.end(), [](const Item& a, const Item& b) {
    return a.depth > b.depth || (a.depth == b.depth && a.index < b.index);
  });

  std::vector<Face> faces;
  for (const Item& it : items) {
    if (it.index < 0 && rendersPhotos(kind)) {
      const auto quads = billboardQuads(*billboards_, config_.actor_variant, actor, kind, eye);
      double width_m = 0;
      for (const BillboardQuad& q : quads)
        width_m = std::max(width_m, (q.corners_W[1] - q.corners_W[0]).norm());
      drawShadow(bgr, model_, T_C_W, placeFigure(actor, kind).t_W_A,
                 std::clamp(0.35 * width_m, 0.25, 1.2), config_.sun_W, config_.near_plane_m,
                 shadow_scratch_);
      for (const BillboardQuad& q : quads)
        drawBillboard(bgr, model_, T_C_W, q, config_.near_plane_m, config_.sun_W,
                      config_.haze_distance_m, warp_scratch_);
      continue;
    }
    if (it.index < 0) {
      const PlacedFigure fig = placeFigure(actor, kind);
      faces.clear();
      for (const auto& part : fig.parts) partGeometry(fig, part, &faces, eye, &P, nullptr);
      std::stable_sort(faces.begin(), faces.end(),
                       [](const Face& a, const Face& b) { return a.depth > b.depth; });
      for (const Face& f : faces) P.polygon(f.pts.data(), f.n, f.colour);
      continue;
    }
    const WorldObject& obj = objects[it.index];
    const cv::Vec3b colour = materialColour(obj.material);
    if (const auto* c = std::get_if<Cylinder>(&obj.shape)) {
      drawCylinder(P, *c, colour, obj.material == Material::kTrunk);
    } else if (const auto* s = std::get_if<Sphere>(&obj.shape)) {
      drawSphere(P, *s, colour, it.index, bgr);
    } else if (const auto* b = std::get_if<Box>(&obj.shape)) {
      drawBox(P, *b, colour);
    } else if (const auto* w = std::get_if<Capsule>(&obj.shape)) {
      P.line(w->from, w->to, w->radius_m, colour);
    }
  }

  if (config_.pixel_noise > 0 && !noise_.empty()) {
    std::uniform_int_distribution<int> ox(0, 63), oy(0, 63);
    const int x = ox(rng_), y = oy(rng_);
    const cv::Mat roi = noise_(cv::Rect(x, y, model_.width_px, model_.height_px));
    cv::add(bgr, roi, bgr);
    cv::subtract(bgr, cv::Scalar::all(8), bgr);
  }
  if (truth) *truth = computeTruth(T_W_C, actor, kind);
}

CameraFrame CameraSimulator::render(const Eigen::Isometry3d& T_W_C, const ActorState& actor,
                                    ActorKind kind, double timestamp) {
  CameraFrame f;
  f.timestamp = timestamp;
  f.T_W_C = T_W_C;
  render(T_W_C, actor, kind, f.bgr, &f.truth);
  return f;
}

ActorCrop CameraSimulator::renderActorCrop(ActorKind kind, double heading_image_rad,
                                           double elevation_rad, double distance_m, int size_px,
                                           std::mt19937_64& rng, const World* background) {
  if (!(distance_m > 1) || size_px < 8 || !std::isfinite(heading_image_rad) ||
      !std::isfinite(elevation_rad))
    throw std::invalid_argument(
        "renderActorCrop: needs distance_m > 1, size_px >= 8 and finite angles");
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const World empty;
  const World& world = background ? *background : empty;
  // A camera narrow enough that the actor fills a good part of the frame.
  const int frame_px = std::max(96, 3 * size_px);
  const CameraModel K = CameraModel::fromHorizontalFov(frame_px, frame_px, 40 * M_PI / 180);
  Config cfg;
  cfg.seed = rng();
  cfg.photo_actor = false;    // heading-network crops keep the procedural figure (its labels' look)
  cfg.grass_texture = false;  // and its checker ground: the datasets stay what they were
  CameraSimulator cam(K, world, cfg);
  ActorState actor;
  const double centre_h = kind == ActorKind::kCar ? 0.75 : 1.0;
  actor.position_W = Vec3(0, 0, centre_h);
  actor.gait_phase_rad = 2 * M_PI * unit(rng);
  const double view_yaw = 2 * M_PI * unit(rng);  // camera yaw in W, random
  const double el = std::clamp(elevation_rad, -0.3, 1.45);
  const Vec3 eye =
      actor.position_W - distance_m * Vec3(std::cos(el) * std::cos(view_yaw),
                                           std::cos(el) * std::sin(view_yaw), -std::sin(el));
  const Eigen::Isometry3d T_W_C = lookAt(eye, actor.position_W);
  actor.yaw_rad = wrapAngle(heading_image_rad + cameraYaw(T_W_C.linear()));
  cv::Mat frame;
  CameraTruth truth;
  cam.render(T_W_C, actor, kind, frame, &truth);
  ActorCrop out;
  out.heading_image_rad = truth.heading_image_rad;
  cv::Rect2d box = truth.box_px.value_or(cv::Rect2d(0, 0, frame_px, frame_px));
  const double side = std::max(box.width, box.height) * (1.15 + 0.2 * unit(rng));
  const double cxp = box.x + 0.5 * box.width + (unit(rng) - 0.5) * 0.2 * side;
  const double cyp = box.y + 0.5 * box.height + (unit(rng) - 0.5) * 0.2 * side;
  // Crop with a border so that boxes near the frame edge still give a full square.
  const int border = frame_px;
  cv::Mat padded;
  cv::copyMakeBorder(frame, padded, border, border, border, border, cv::BORDER_REPLICATE);
  const cv::Rect roi(cvRound(cxp - 0.5 * side) + border, cvRound(cyp - 0.5 * side) + border,
                     std::max(1, cvRound(side)), std::max(1, cvRound(side)));
  const cv::Rect safe = roi & cv::Rect(0, 0, padded.cols, padded.rows);
  cv::resize(padded(safe), out.bgr, cv::Size(size_px, size_px), 0, 0, cv::INTER_AREA);
  const double s = size_px / static_cast<double>(safe.width);
  out.box_px = cv::Rect2d((box.x + border - safe.x) * s, (box.y + border - safe.y) * s,
                          box.width * s, box.height * s);
  return out;
}

}  // namespace cinepilot::sim
