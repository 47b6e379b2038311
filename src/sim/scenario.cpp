#include "cinepilot/sim/scenario.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

namespace cinepilot::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

[[noreturn]] void fail(const std::string& key, const std::string& what) {
  throw std::invalid_argument(key + ": " + what);
}

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// A mapping node with its key path; remembers which keys were read so that `finish()` can
/// reject the rest as unknown.
class Section {
 public:
  Section(const YAML::Node& node, std::string path) : node_(node), path_(std::move(path)) {
    if (!node_.IsMap()) fail(path_.empty() ? "<root>" : path_, "must be a mapping");
  }

  std::string key(const std::string& name) const { return path_.empty() ? name : path_ + "." + name; }

  bool has(const std::string& name) {
    allowed_.insert(name);
    return static_cast<bool>(constNode()[name]);
  }

  YAML::Node get(const std::string& name) {
    allowed_.insert(name);
    return constNode()[name];
  }

  double number(const std::string& name, double fallback) {
    return has(name) ? toNumber(get(name), key(name)) : fallback;
  }
  double requiredNumber(const std::string& name) {
    if (!has(name)) fail(key(name), "required key is missing");
    return toNumber(get(name), key(name));
  }
  int integer(const std::string& name, int fallback) {
    return has(name) ? toInt(get(name), key(name)) : fallback;
  }
  std::string string(const std::string& name, const std::string& fallback) {
    if (!has(name)) return fallback;
    const YAML::Node n = get(name);
    if (!n.IsScalar()) fail(key(name), "must be a string");
    return n.Scalar();
  }

  /// Rejects keys nobody asked about.
  void finish() const {
    for (const auto& kv : node_) {
      const std::string k = kv.first.Scalar();
      if (!allowed_.count(k)) {
        std::string valid;
        for (const auto& a : allowed_) valid += (valid.empty() ? "" : ", ") + a;
        fail(key(k), "unknown key (valid here: " + valid + ")");
      }
    }
  }

  static double toNumber(const YAML::Node& n, const std::string& key) {
    if (!n.IsScalar()) fail(key, "must be a number");
    double v;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(key, "must be a number, got '" + n.Scalar() + "'");
    }
    if (!std::isfinite(v)) fail(key, "must be finite");
    return v;
  }
  static int toInt(const YAML::Node& n, const std::string& key) {
    const double v = toNumber(n, key);
    if (v != std::floor(v) || std::abs(v) > 2e9) fail(key, "must be an integer");
    return static_cast<int>(v);
  }

  const std::string& path() const { return path_; }

 private:
  // Const lookups never insert keys into the node.
  const YAML::Node& constNode() const { return node_; }

  YAML::Node node_;
  std::string path_;
  std::set<std::string> allowed_;
};

template <int N>
Eigen::Matrix<double, N, 1> vec(const YAML::Node& n, const std::string& key) {
  if (!n.IsSequence() || static_cast<int>(n.size()) != N)
    fail(key, "must be a list of " + std::to_string(N) + " numbers");
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v(i) = Section::toNumber(n[i], key + "[" + std::to_string(i) + "]");
  return v;
}

void requirePositive(double v, const std::string& key) {
  if (!(v > 0)) fail(key, "must be > 0, got " + fmt(v));
}
void requireRange(double v, double lo, double hi, const std::string& key) {
  if (!(v >= lo && v <= hi)) fail(key, "must be in [" + fmt(lo) + ", " + fmt(hi) + "], got " + fmt(v));
}

Eigen::Vector2d positiveRange(const YAML::Node& n, const std::string& key) {
  const Eigen::Vector2d r = vec<2>(n, key);
  if (!(r(0) > 0)) fail(key + "[0]", "must be > 0, got " + fmt(r(0)));
  if (!(r(1) >= r(0))) fail(key, "must be [min, max] with min <= max");
  return r;
}

ObstacleSpec parseObstacle(const YAML::Node& node, const std::string& path) {
  Section s(node, path);
  const std::string type = s.string("type", "");
  if (type.empty()) fail(s.key("type"), "required key is missing (box, cylinder, sphere, wire)");
  ObstacleSpec o;
  if (type == "box") {
    if (!s.has("min")) fail(s.key("min"), "required key is missing");
    if (!s.has("max")) fail(s.key("max"), "required key is missing");
    Box b;
    b.min = vec<3>(s.get("min"), s.key("min"));
    b.max = vec<3>(s.get("max"), s.key("max"));
    for (int i = 0; i < 3; ++i)
      if (!(b.max(i) > b.min(i))) fail(s.key("max"), "must exceed min on every axis");
    o.kind = ObstacleKind::kBox;
    o.shape = b;
  } else if (type == "cylinder") {
    if (!s.has("center")) fail(s.key("center"), "required key is missing");
    Cylinder c;
    c.center = vec<2>(s.get("center"), s.key("center"));
    c.radius_m = s.requiredNumber("radius");
    requirePositive(c.radius_m, s.key("radius"));
    const double h = s.requiredNumber("height");
    requirePositive(h, s.key("height"));
    c.z_min = s.number("base", 0.0);  // optional: height of the bottom above z = 0
    c.z_max = c.z_min + h;
    o.kind = ObstacleKind::kCylinder;
    o.shape = c;
  } else if (type == "sphere") {
    if (!s.has("center")) fail(s.key("center"), "required key is missing");
    Sphere sp;
    sp.center = vec<3>(s.get("center"), s.key("center"));
    sp.radius_m = s.requiredNumber("radius");
    requirePositive(sp.radius_m, s.key("radius"));
    o.kind = ObstacleKind::kSphere;
    o.shape = sp;
  } else if (type == "wire") {
    if (!s.has("from")) fail(s.key("from"), "required key is missing");
    if (!s.has("to")) fail(s.key("to"), "required key is missing");
    Capsule c;
    c.from = vec<3>(s.get("from"), s.key("from"));
    c.to = vec<3>(s.get("to"), s.key("to"));
    if ((c.to - c.from).norm() < 1e-6) fail(s.key("to"), "must differ from 'from'");
    c.radius_m = s.requiredNumber("radius");
    requirePositive(c.radius_m, s.key("radius"));
    o.kind = ObstacleKind::kWire;
    o.shape = c;
  } else {
    fail(s.key("type"), "unknown obstacle type '" + type + "' (valid: box, cylinder, sphere, wire)");
  }
  s.finish();
  return o;
}

WorldSpec parseWorld(const YAML::Node& node) {
  Section s(node, "world");
  WorldSpec w;
  if (s.has("size")) w.size_m = vec<3>(s.get("size"), s.key("size"));
  for (int i = 0; i < 3; ++i) requirePositive(w.size_m(i), s.key("size") + "[" + std::to_string(i) + "]");
  if (s.has("origin")) w.origin_m = vec<3>(s.get("origin"), s.key("origin"));
  if (s.has("seed")) {
    const double seed = Section::toNumber(s.get("seed"), s.key("seed"));
    if (seed < 0 || seed != std::floor(seed) || seed > 9.0e15) fail(s.key("seed"), "must be a non-negative integer");
    w.seed = static_cast<std::uint64_t>(seed);
  }
  if (s.has("obstacles")) {
    const YAML::Node list = s.get("obstacles");
    if (!list.IsSequence()) fail(s.key("obstacles"), "must be a list");
    for (std::size_t i = 0; i < list.size(); ++i)
      w.obstacles.push_back(parseObstacle(list[i], s.key("obstacles") + "[" + std::to_string(i) + "]"));
  }
  if (s.has("random_trees")) {
    Section t(s.get("random_trees"), s.key("random_trees"));
    RandomTreesSpec r;
    r.count = t.integer("count", r.count);
    requireRange(r.count, 0, 100000, t.key("count"));
    if (t.has("region")) r.region = vec<4>(t.get("region"), t.key("region"));
    if (!(r.region(2) > r.region(0)) || !(r.region(3) > r.region(1)))
      fail(t.key("region"), "must be [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax");
    if (t.has("trunk_radius")) r.trunk_radius_m = positiveRange(t.get("trunk_radius"), t.key("trunk_radius"));
    if (t.has("height")) r.height_m = positiveRange(t.get("height"), t.key("height"));
    if (t.has("canopy_radius"))
      r.canopy_radius_m = positiveRange(t.get("canopy_radius"), t.key("canopy_radius"));
    r.clearance_m = t.number("clearance", r.clearance_m);
    requireRange(r.clearance_m, 3.0, 100.0, t.key("clearance"));
    t.finish();
    w.random_trees = r;
  }
  s.finish();
  return w;
}

ActorSpec parseActor(const YAML::Node& node) {
  Section s(node, "actor");
  ActorSpec a;
  const std::string kind = s.string("kind", "person");
  if (kind == "person") a.kind = ActorKind::kPerson;
  else if (kind == "bicycle") a.kind = ActorKind::kBicycle;
  else if (kind == "car") a.kind = ActorKind::kCar;
  else fail(s.key("kind"), "unknown actor kind '" + kind + "' (valid: person, bicycle, car)");
  a.speed_mps = s.number("speed", a.speed_mps);
  requireRange(a.speed_mps, 0.01, 40.0, s.key("speed"));
  if (!s.has("path")) fail(s.key("path"), "required key is missing");
  const YAML::Node path = s.get("path");
  if (!path.IsSequence() || path.size() < 2) fail(s.key("path"), "must be a list of at least 2 [x, y] points");
  for (std::size_t i = 0; i < path.size(); ++i) {
    const std::string k = s.key("path") + "[" + std::to_string(i) + "]";
    const Eigen::Vector2d p = vec<2>(path[i], k);
    if (!a.path.empty() && (p - a.path.back()).norm() < 1e-3) fail(k, "repeats the previous point");
    a.path.push_back(p);
  }
  const std::string end = s.string("at_end", "stop");
  if (end == "loop") a.loop = true;
  else if (end == "stop") a.loop = false;
  else fail(s.key("at_end"), "must be 'stop' or 'loop', got '" + end + "'");
  if (a.loop && (a.path.front() - a.path.back()).norm() < 1e-3)
    a.path.pop_back();  // a closed polyline: the closing segment is implicit
  if (a.path.size() < 2) fail(s.key("path"), "must have at least 2 distinct points");
  s.finish();
  return a;
}

DroneSpec parseDrone(const YAML::Node& node) {
  Section s(node, "drone");
  DroneSpec d;
  if (s.has("start")) d.start_m = vec<3>(s.get("start"), s.key("start"));
  if (!(d.start_m.z() > 0)) fail(s.key("start") + "[2]", "must be above the ground (> 0)");
  d.max_speed_mps = s.number("max_speed", d.max_speed_mps);
  requireRange(d.max_speed_mps, 0.1, 50.0, s.key("max_speed"));
  d.max_acceleration_mps2 = s.number("max_acceleration", d.max_acceleration_mps2);
  requireRange(d.max_acceleration_mps2, 0.1, 50.0, s.key("max_acceleration"));
  s.finish();
  return d;
}

ShotSection parseShot(const YAML::Node& node) {
  Section s(node, "shot");
  ShotSection shot;
  shot.type = s.string("type", shot.type);
  try {
    shot.spec = ShotSpec::preset(shot.type);
  } catch (const std::invalid_argument& e) {
    fail(s.key("type"), e.what());
  }
  shot.spec.rho = s.number("distance", shot.spec.rho);
  requireRange(shot.spec.rho, 1.0, 100.0, s.key("distance"));
  const double tilt_deg = s.number("tilt_deg", shot.spec.theta / kDeg);
  requireRange(tilt_deg, -30.0, 89.0, s.key("tilt_deg"));
  shot.spec.theta = tilt_deg * kDeg;
  s.finish();
  return shot;
}

SensorsSpec parseSensors(const YAML::Node& node) {
  Section s(node, "sensors");
  SensorsSpec out;
  if (s.has("lidar")) {
    Section l(s.get("lidar"), s.key("lidar"));
    LidarSpec& L = out.lidar;
    L.rate_hz = l.number("rate_hz", L.rate_hz);
    requireRange(L.rate_hz, 0.1, 100.0, l.key("rate_hz"));
    L.beams = l.integer("beams", L.beams);
    requireRange(L.beams, 1, 128, l.key("beams"));
    if (l.has("fov_deg")) {
      const Eigen::Vector2d fov = vec<2>(l.get("fov_deg"), l.key("fov_deg"));
      requireRange(fov(0), -90, 90, l.key("fov_deg") + "[0]");
      requireRange(fov(1), -90, 90, l.key("fov_deg") + "[1]");
      if (!(fov(1) >= fov(0))) fail(l.key("fov_deg"), "must be [min, max] with min <= max");
      if (L.beams > 1 && fov(1) == fov(0)) fail(l.key("fov_deg"), "must span a range for more than one beam");
      L.fov_min_rad = fov(0) * kDeg;
      L.fov_max_rad = fov(1) * kDeg;
    }
    const double step_deg = l.number("azimuth_step_deg", L.azimuth_step_rad / kDeg);
    requireRange(step_deg, 0.01, 90.0, l.key("azimuth_step_deg"));
    L.azimuth_step_rad = step_deg * kDeg;
    L.max_range_m = l.number("max_range", L.max_range_m);
    requireRange(L.max_range_m, 0.5, 1000.0, l.key("max_range"));
    L.noise_m = l.number("noise_m", L.noise_m);
    requireRange(L.noise_m, 0.0, 1.0, l.key("noise_m"));
    l.finish();
  }
  if (s.has("camera")) {
    Section c(s.get("camera"), s.key("camera"));
    CameraSpec& C = out.camera;
    C.rate_hz = c.number("rate_hz", C.rate_hz);
    requireRange(C.rate_hz, 0.1, 120.0, c.key("rate_hz"));
    C.width_px = c.integer("width", C.width_px);
    requireRange(C.width_px, 16, 8192, c.key("width"));
    C.height_px = c.integer("height", C.height_px);
    requireRange(C.height_px, 16, 8192, c.key("height"));
    const double hfov_deg = c.number("hfov_deg", C.hfov_rad / kDeg);
    requireRange(hfov_deg, 1.0, 170.0, c.key("hfov_deg"));
    C.hfov_rad = hfov_deg * kDeg;
    c.finish();
  }
  if (s.has("detector")) {
    Section d(s.get("detector"), s.key("detector"));
    DetectorSpec& D = out.detector;
    D.noise_px = d.number("noise_px", D.noise_px);
    requireRange(D.noise_px, 0.0, 100.0, d.key("noise_px"));
    D.size_noise = d.number("size_noise", D.size_noise);
    requireRange(D.size_noise, 0.0, 0.5, d.key("size_noise"));
    D.miss_rate = d.number("miss_rate", D.miss_rate);
    requireRange(D.miss_rate, 0.0, 1.0, d.key("miss_rate"));
    D.false_positive_rate = d.number("false_positive_rate", D.false_positive_rate);
    requireRange(D.false_positive_rate, 0.0, 1.0, d.key("false_positive_rate"));
    d.finish();
  }
  s.finish();
  return out;
}

Scenario parseRoot(const YAML::Node& root) {
  if (!root || root.IsNull()) fail("<root>", "empty scenario (needs at least 'actor.path')");
  Section s(root, "");
  Scenario sc;
  sc.duration_s = s.number("duration", sc.duration_s);
  requireRange(sc.duration_s, 0.1, 1e6, "duration");
  if (s.has("world")) sc.world = parseWorld(s.get("world"));
  if (!s.has("actor")) fail("actor", "required section is missing");
  sc.actor = parseActor(s.get("actor"));
  if (s.has("drone")) sc.drone = parseDrone(s.get("drone"));
  if (s.has("shot")) sc.shot = parseShot(s.get("shot"));
  if (s.has("sensors")) sc.sensors = parseSensors(s.get("sensors"));
  s.finish();
  // The drone must start inside the world box.
  const Eigen::Vector3d lo = sc.world.origin_m, hi = sc.world.origin_m + sc.world.size_m;
  for (int i = 0; i < 3; ++i)
    if (sc.drone.start_m(i) < lo(i) || sc.drone.start_m(i) > hi(i))
      fail("drone.start", "lies outside the world box (world.origin .. world.origin + world.size)");
  return sc;
}

YAML::Node parseYaml(const std::string& text) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument("YAML syntax error at line " + std::to_string(e.mark.line + 1) +
                                ", column " + std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
}

}  // namespace

const char* actorKindName(ActorKind kind) {
  switch (kind) {
    case ActorKind::kPerson: return "person";
    case ActorKind::kBicycle: return "bicycle";
    case ActorKind::kCar: return "car";
  }
  return "?";
}

Scenario parseScenario(const std::string& yaml_text) {
  Scenario sc = parseRoot(parseYaml(yaml_text));
  sc.source = "<string>";
  return sc;
}

Scenario loadScenario(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": cannot open scenario file");
  std::stringstream buf;
  buf << in.rdbuf();
  try {
    Scenario sc = parseRoot(parseYaml(buf.str()));
    sc.source = path;
    return sc;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
}

Scenario defaultScenario() { return parseScenario(defaultScenarioYaml()); }

}  // namespace cinepilot::sim
