#include "actor_figure.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/core/frames.hpp"

namespace cinepilot::sim::detail {
namespace {

// Palette (BGR). The front of every figure is warm red with white stripes, the back yellow:
// an asymmetry a heading network can learn from. Heads carry an orange visor ("nose").
const cv::Vec3b kJerseyFront{40, 40, 205};
const cv::Vec3b kJerseyBack{40, 200, 235};
const cv::Vec3b kJerseySide{50, 60, 185};
const cv::Vec3b kStripe{245, 245, 245};
const cv::Vec3b kJeans{120, 60, 35};
const cv::Vec3b kSkin{140, 175, 225};
const cv::Vec3b kHair{35, 45, 70};
const cv::Vec3b kVisor{0, 140, 255};
const cv::Vec3b kPack{40, 80, 30};
const cv::Vec3b kShoe{30, 30, 30};

std::array<cv::Vec3b, 6> uniform(const cv::Vec3b& c) { return {c, c, c, c, c, c}; }

Eigen::Matrix3d rotY(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

FigurePart box(const Eigen::Vector3d& c, const Eigen::Vector3d& size,
               const std::array<cv::Vec3b, 6>& faces,
               const Eigen::Matrix3d& R = Eigen::Matrix3d::Identity()) {
  FigurePart p;
  p.center_A = c;
  p.half_extents = 0.5 * size;
  p.R_A_P = R;
  p.face_bgr = faces;
  return p;
}

// A limb hanging from a joint, swung by `angle` about the y axis.
FigurePart limb(const Eigen::Vector3d& joint, double length, double thickness, double angle,
                const std::array<cv::Vec3b, 6>& faces) {
  const Eigen::Matrix3d R = rotY(angle);
  return box(joint + R * Eigen::Vector3d(0, 0, -0.5 * length),
             Eigen::Vector3d(thickness, thickness, length), faces, R);
}

void addHead(std::vector<FigurePart>& parts, const Eigen::Vector3d& c, bool helmet) {
  std::array<cv::Vec3b, 6> head{kSkin, kHair, kSkin, kSkin, kHair, kSkin};
  if (helmet)
    head = {cv::Vec3b(30, 200, 60), cv::Vec3b(30, 120, 40), cv::Vec3b(30, 170, 50),
            cv::Vec3b(30, 170, 50), cv::Vec3b(30, 200, 60), kSkin};
  parts.push_back(box(c, Eigen::Vector3d(0.22, 0.2, 0.25), head));
  parts.push_back(
      box(c + Eigen::Vector3d(0.14, 0, 0.05), Eigen::Vector3d(0.1, 0.16, 0.04), uniform(kVisor)));
  parts.push_back(box(c + Eigen::Vector3d(0.125, 0, -0.03), Eigen::Vector3d(0.05, 0.05, 0.06),
                      uniform(kVisor)));
}

std::vector<FigurePart> person(double phase) {
  std::vector<FigurePart> parts;
  const double swing = 0.45 * std::sin(phase);
  const std::array<cv::Vec3b, 6> jeans{kJeans, cv::Vec3b(100, 50, 30), kJeans, kJeans, kJeans,
                                       kShoe};
  parts.push_back(limb({0, 0.1, 0.9}, 0.88, 0.14, swing, jeans));
  parts.push_back(limb({0, -0.1, 0.9}, 0.88, 0.14, -swing, jeans));
  FigurePart torso =
      box({0, 0, 1.2}, {0.26, 0.42, 0.6},
          {kJerseyFront, kJerseyBack, kJerseySide, kJerseySide, kJerseySide, kJerseySide});
  torso.stripes = 2;
  torso.stripe_bgr = kStripe;
  parts.push_back(torso);
  parts.push_back(box({-0.19, 0, 1.25}, {0.12, 0.3, 0.36}, uniform(kPack)));
  const std::array<cv::Vec3b, 6> sleeve{kJerseySide, kJerseyBack, kJerseySide,
                                        kJerseySide, kJerseySide, kSkin};
  parts.push_back(limb({0, 0.27, 1.47}, 0.58, 0.1, -0.8 * swing, sleeve));
  parts.push_back(limb({0, -0.27, 1.47}, 0.58, 0.1, 0.8 * swing, sleeve));
  addHead(parts, {0, 0, 1.66}, false);
  return parts;
}

FigurePart disc(const Eigen::Vector3d& c, double radius, const cv::Vec3b& rim,
                const cv::Vec3b& hub) {
  FigurePart p;
  p.center_A = c;
  p.half_extents = Eigen::Vector3d(radius, 0.02, radius);
  p.disc = true;
  p.face_bgr = uniform(rim);
  p.hub_bgr = hub;
  return p;
}

std::vector<FigurePart> bicycle(double phase) {
  std::vector<FigurePart> parts;
  const cv::Vec3b tyre{25, 25, 25}, hub{150, 150, 150}, frame{60, 170, 40};
  parts.push_back(disc({0.55, 0, 0.35}, 0.35, tyre, hub));
  parts.push_back(disc({-0.55, 0, 0.35}, 0.35, tyre, hub));
  parts.push_back(box({0.0, 0, 0.62}, {0.95, 0.05, 0.06}, uniform(frame)));             // top tube
  parts.push_back(box({0.22, 0, 0.5}, {0.75, 0.05, 0.06}, uniform(frame), rotY(0.6)));  // down tube
  parts.push_back(
      box({-0.12, 0, 0.55}, {0.05, 0.05, 0.45}, uniform(frame), rotY(-0.25)));  // seat tube
  parts.push_back(
      box({0.55, 0, 0.75}, {0.04, 0.5, 0.04}, uniform(cv::Vec3b(40, 40, 40))));  // handlebar
  // Rider, leaning forward; legs pedal with the wheel phase.
  const double pedal = 0.5 * std::sin(phase * 0.5);
  const std::array<cv::Vec3b, 6> legs{kJeans, cv::Vec3b(100, 50, 30), kJeans, kJeans, kJeans,
                                      kShoe};
  parts.push_back(limb({-0.15, 0.1, 0.95}, 0.75, 0.13, 0.35 + pedal, legs));
  parts.push_back(limb({-0.15, -0.1, 0.95}, 0.75, 0.13, 0.35 - pedal, legs));
  FigurePart torso = box(
      {0.05, 0, 1.22}, {0.26, 0.42, 0.6},
      {kJerseyFront, kJerseyBack, kJerseySide, kJerseySide, kJerseySide, kJerseySide}, rotY(0.55));
  torso.stripes = 2;
  torso.stripe_bgr = kStripe;
  parts.push_back(torso);
  const std::array<cv::Vec3b, 6> sleeve{kJerseySide, kJerseyBack, kJerseySide,
                                        kJerseySide, kJerseySide, kSkin};
  parts.push_back(limb({0.18, 0.25, 1.42}, 0.6, 0.09, -0.9, sleeve));
  parts.push_back(limb({0.18, -0.25, 1.42}, 0.6, 0.09, -0.9, sleeve));
  addHead(parts, {0.28, 0, 1.6}, true);
  return parts;
}

std::vector<FigurePart> car(double phase) {
  std::vector<FigurePart> parts;
  const cv::Vec3b paint{150, 80, 20}, paint_dark{120, 60, 15}, glass{70, 45, 35}, roof{170, 95, 30};
  FigurePart body = box({0, 0, 0.55}, {4.2, 1.8, 0.8},
                        {cv::Vec3b(200, 200, 200), paint_dark, paint, paint, paint, paint_dark});
  body.stripes = 1;
  body.stripe_bgr = kStripe;
  parts.push_back(body);
  parts.push_back(
      box({-0.25, 0, 1.25}, {2.2, 1.6, 0.6}, {glass, glass, glass, glass, roof, glass}));
  // Headlights (front, +x) and tail lights (back).
  for (double y : {0.6, -0.6}) {
    parts.push_back(box({2.11, y, 0.7}, {0.04, 0.35, 0.15}, uniform(cv::Vec3b(160, 250, 255))));
    parts.push_back(box({-2.11, y, 0.75}, {0.04, 0.35, 0.15}, uniform(cv::Vec3b(20, 20, 230))));
  }
  parts.push_back(box({1.7, 0, 0.98}, {0.7, 1.7, 0.05},
                      uniform(cv::Vec3b(0, 140, 255))));  // orange bonnet band
  const cv::Vec3b tyre{25, 25, 25};
  const cv::Vec3b hub =
      (std::fmod(phase, 2 * M_PI) < M_PI) ? cv::Vec3b(170, 170, 170) : cv::Vec3b(130, 130, 130);
  for (double x : {1.3, -1.3})
    for (double y : {0.91, -0.91}) parts.push_back(disc({x, y, 0.33}, 0.33, tyre, hub));
  return parts;
}

}  // namespace

std::vector<FigurePart> buildFigure(ActorKind kind, double phase) {
  switch (kind) {
    case ActorKind::kPerson:
      return person(phase);
    case ActorKind::kBicycle:
      return bicycle(phase);
    case ActorKind::kCar:
      return car(phase);
  }
  return {};
}

// ---- Photo billboards ------------------------------------------------------------------------

namespace {

bool parseKind(const std::string& s, ActorKind* k) {
  if (s == "person")
    *k = ActorKind::kPerson;
  else if (s == "bicycle")
    *k = ActorKind::kBicycle;
  else if (s == "car")
    *k = ActorKind::kCar;
  else
    return false;
  return true;
}

bool parseView(const std::string& s, BillboardView* v) {
  if (s == "back")
    *v = BillboardView::kBack;
  else if (s == "front")
    *v = BillboardView::kFront;
  else if (s == "left")
    *v = BillboardView::kLeft;
  else if (s == "right")
    *v = BillboardView::kRight;
  else
    return false;
  return true;
}

BillboardView opposite(BillboardView v) {
  switch (v) {
    case BillboardView::kBack:
      return BillboardView::kFront;
    case BillboardView::kFront:
      return BillboardView::kBack;
    case BillboardView::kLeft:
      return BillboardView::kRight;
    case BillboardView::kRight:
      return BillboardView::kLeft;
  }
  return v;
}

bool isSide(BillboardView v) { return v == BillboardView::kLeft || v == BillboardView::kRight; }

}  // namespace

std::shared_ptr<const ActorBillboards> ActorBillboards::load(const std::string& dir) {
  namespace fs = std::filesystem;
  const fs::path manifest = fs::path(dir) / "actors.txt";
  std::ifstream in(manifest);
  if (!in) throw std::runtime_error("no actor photo manifest '" + manifest.string() + "'");
  auto out = std::make_shared<ActorBillboards>();
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    std::string kind, view, file;
    BillboardImage img;
    ss >> kind >> view >> img.height_m >> file;
    const std::string where = manifest.string() + ":" + std::to_string(line_no) + ": ";
    if (!ss || !parseKind(kind, &img.kind) || !parseView(view, &img.view))
      throw std::runtime_error(
          where + "expected 'person|bicycle|car back|front|left|right height_m file', got '" +
          line + "'");
    if (!(img.height_m >= 0.2 && img.height_m <= 10))
      throw std::runtime_error(where + "height_m must be in [0.2, 10] m");
    double anchor = 0.5;
    if (ss >> anchor) {
      if (!(anchor >= 0 && anchor <= 1))
        throw std::runtime_error(where + "anchor_x must be in [0, 1]");
      img.anchor_x = anchor;
    }
    img.file = (fs::path(dir) / file).string();
    cv::Mat bgra = cv::imread(img.file, cv::IMREAD_UNCHANGED);
    if (bgra.empty()) throw std::runtime_error(where + "cannot read '" + img.file + "'");
    if (bgra.type() != CV_8UC4 || bgra.cols < 4 || bgra.rows < 4)
      throw std::runtime_error(where + "'" + img.file +
                               "' is not an RGBA image of at least 4 x 4 px");
    img.aspect = static_cast<double>(bgra.cols) / bgra.rows;
    // Premultiplied colour: bilinear sampling at the mask's edge then mixes colour and
    // coverage consistently (no dark or bright fringe).
    for (int y = 0; y < bgra.rows; ++y) {
      cv::Vec4b* row = bgra.ptr<cv::Vec4b>(y);
      for (int x = 0; x < bgra.cols; ++x) {
        const int a = row[x][3];
        for (int c = 0; c < 3; ++c) row[x][c] = static_cast<uchar>((row[x][c] * a + 127) / 255);
      }
    }
    img.levels.push_back(bgra);
    while (img.levels.back().rows >= 16 && img.levels.back().cols >= 8) {
      cv::Mat half;
      cv::pyrDown(img.levels.back(), half);
      img.levels.push_back(half);
    }
    out->images_.push_back(std::move(img));
  }
  if (out->images_.empty())
    throw std::runtime_error("actor photo manifest '" + manifest.string() + "' lists no cut-outs");
  return out;
}

bool ActorBillboards::has(ActorKind kind) const {
  for (const auto& im : images_)
    if (im.kind == kind) return true;
  return false;
}

std::vector<BillboardLayer> ActorBillboards::layers(ActorKind kind, double view_heading_rad,
                                                    unsigned variant) const {
  const double h = wrapAngle(view_heading_rad);
  BillboardView bucket = BillboardView::kLeft;
  if (std::abs(h) <= M_PI / 4)
    bucket = BillboardView::kBack;
  else if (std::abs(h) >= 3 * M_PI / 4)
    bucket = BillboardView::kFront;
  else
    bucket = h > 0 ? BillboardView::kLeft : BillboardView::kRight;
  const BillboardView side = h >= 0 ? BillboardView::kLeft : BillboardView::kRight;

  struct Pick {
    const BillboardImage* image = nullptr;
    bool mirror = false;
    bool squeezed = false;  // a side view standing in for a front/back one
  };
  // The cut-outs showing view `v` of `k`: native ones, then mirrored ones of the opposite
  // side (a person walking right mirrored walks left); for front/back with none, a side view
  // narrowed by the foreshortening of the body seen end-on.
  auto pick = [&](ActorKind k, BillboardView v) {
    std::vector<Pick> c;
    for (const auto& im : images_)
      if (im.kind == k && im.view == v) c.push_back({&im, false, false});
    if (isSide(v))
      for (const auto& im : images_)
        if (im.kind == k && im.view == opposite(v)) c.push_back({&im, true, false});
    if (c.empty() && !isSide(v))
      for (const auto& im : images_)
        if (im.kind == k && im.view == opposite(v)) c.push_back({&im, true, false});
    if (c.empty())
      for (const auto& im : images_)
        if (im.kind == k && isSide(im.view)) c.push_back({&im, im.view != side, true});
    return c.empty() ? Pick{} : c[variant % c.size()];
  };
  const double squeeze = std::max(0.35, std::abs(std::sin(h)));
  auto layer = [&](const Pick& p, double extra_scale) {
    BillboardLayer l;
    l.image = p.image;
    l.mirror = p.mirror;
    l.height_m = p.image->height_m;
    l.width_m = p.image->height_m * p.image->aspect * (p.squeezed ? squeeze : 1.0) * extra_scale;
    return l;
  };
  std::vector<BillboardLayer> out;
  if (kind != ActorKind::kBicycle) {
    const Pick p = pick(kind, bucket);
    if (p.image) out.push_back(layer(p, 1.0));
    return out;
  }
  // A cyclist: the bicycle (always its side view, narrowed when seen obliquely) drawn over a
  // rider standing astride it at the saddle, so the frame crosses the rider's legs.
  Pick bike;
  for (const auto& im : images_)
    if (im.kind == ActorKind::kBicycle && !bike.image) bike = {&im, im.view != side, false};
  if (!bike.image) return out;
  BillboardLayer b = layer(bike, squeeze);  // a bicycle is long and thin: its width is L |sin h|
  const double anchor = bike.mirror ? 1 - bike.image->anchor_x : bike.image->anchor_x;
  const Pick rider = pick(ActorKind::kPerson, bucket);
  if (rider.image) {
    BillboardLayer r = layer(rider, 1.0);
    r.offset_m = (anchor - 0.5) * b.width_m;
    out.push_back(r);
  }
  out.push_back(b);
  return out;
}

}  // namespace cinepilot::sim::detail
