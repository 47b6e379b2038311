#include "cinepilot/sim/scenario.hpp"

#include <cmath>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "cinepilot/core/config_fields.hpp"

namespace cinepilot::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

[[noreturn]] void fail(const std::string& key, const std::string& what) {
  throw std::invalid_argument(key + ": " + what);
}

// Every explicit obstacle's possible keys; the field list of its `type` says which apply.
struct ObstacleDraft {
  std::string type;
  Eigen::Vector3d min = Eigen::Vector3d::Zero(), max = Eigen::Vector3d::Zero();
  Eigen::Vector2d center2 = Eigen::Vector2d::Zero();
  Eigen::Vector3d center3 = Eigen::Vector3d::Zero();
  Eigen::Vector3d from = Eigen::Vector3d::Zero(), to = Eigen::Vector3d::Zero();
  double radius = 0, height = 0, base = 0;
};

const config::Range kCoord = config::closed(-1e6, 1e6);

const config::Fields<ObstacleDraft>& obstacleFields(const std::string& type) {
  using config::closed;
  using config::leftOpen;
  using O = ObstacleDraft;
  const auto make = [](const std::string& t) {
    config::Fields<ObstacleDraft> f;
    f.external("type", "box, cylinder, sphere or wire");
    if (t == "box") {
      f.vector(
           "min", [](O & o) -> auto& { return o.min; }, 3, "m", kCoord, "min corner (required)")
          .vector(
              "max", [](O & o) -> auto& { return o.max; }, 3, "m", kCoord,
              "max corner, above min on every axis (required)");
    } else if (t == "cylinder") {
      f.vector(
           "center", [](O & o) -> auto& { return o.center2; }, 2, "m", kCoord,
           "axis position x, y (required)")
          .number(
              "radius", [](O & o) -> auto& { return o.radius; }, "m", leftOpen(0, 1000),
              "(required)")
          .number(
              "height", [](O & o) -> auto& { return o.height; }, "m", leftOpen(0, 1e4),
              "(required)")
          .number(
              "base", [](O & o) -> auto& { return o.base; }, "m", closed(-1e4, 1e4),
              "height of the bottom above z = 0");
    } else if (t == "sphere") {
      f.vector(
           "center", [](O & o) -> auto& { return o.center3; }, 3, "m", kCoord, "(required)")
          .number(
              "radius", [](O & o) -> auto& { return o.radius; }, "m", leftOpen(0, 1000),
              "(required)");
    } else {
      f.vector(
           "from", [](O & o) -> auto& { return o.from; }, 3, "m", kCoord, "(required)")
          .vector(
              "to", [](O & o) -> auto& { return o.to; }, 3, "m", kCoord,
              "(required, differs from from)")
          .number(
              "radius", [](O & o) -> auto& { return o.radius; }, "m", leftOpen(0, 1000),
              "(required)");
    }
    return f;
  };
  static const config::Fields<ObstacleDraft> box = make("box"), cylinder = make("cylinder"),
                                             sphere = make("sphere"), wire = make("wire");
  if (type == "box") return box;
  if (type == "cylinder") return cylinder;
  if (type == "sphere") return sphere;
  return wire;
}

void requireKeys(const YAML::Node& node, const std::string& path,
                 std::initializer_list<const char*> keys) {
  for (const char* k : keys)
    if (!node[k]) fail(path + "." + k, "required key is missing");
}

ObstacleSpec parseObstacle(const YAML::Node& node, const std::string& path) {
  if (!node.IsMap()) fail(path, "must be a map with a type (box, cylinder, sphere, wire)");
  const YAML::Node t = node["type"];
  if (!t) fail(path + ".type", "required key is missing (box, cylinder, sphere, wire)");
  const std::string type = t.IsScalar() ? t.Scalar() : "";
  if (type != "box" && type != "cylinder" && type != "sphere" && type != "wire")
    fail(path + ".type",
         "unknown obstacle type '" + type + "' (valid: box, cylinder, sphere, wire)");
  ObstacleDraft d;
  obstacleFields(type).read(node, path, d);
  ObstacleSpec o;
  if (type == "box") {
    requireKeys(node, path, {"min", "max"});
    for (int i = 0; i < 3; ++i)
      if (!(d.max(i) > d.min(i))) fail(path + ".max", "must exceed min on every axis");
    o.kind = ObstacleKind::kBox;
    o.shape = Box{d.min, d.max};
  } else if (type == "cylinder") {
    requireKeys(node, path, {"center", "radius", "height"});
    Cylinder c;
    c.center = d.center2;
    c.radius_m = d.radius;
    c.z_min = d.base;
    c.z_max = d.base + d.height;
    o.kind = ObstacleKind::kCylinder;
    o.shape = c;
  } else if (type == "sphere") {
    requireKeys(node, path, {"center", "radius"});
    o.kind = ObstacleKind::kSphere;
    o.shape = Sphere{d.center3, d.radius};
  } else {
    requireKeys(node, path, {"from", "to", "radius"});
    if ((d.to - d.from).norm() < 1e-6) fail(path + ".to", "must differ from 'from'");
    o.kind = ObstacleKind::kWire;
    o.shape = Capsule{d.from, d.to, d.radius};
  }
  return o;
}

// [min, max] with 0 < min <= max.
void checkSpan(const Eigen::Vector2d& r, const std::string& key) {
  if (!(r(1) >= r(0))) fail(key, "must be [min, max] with min <= max");
}

}  // namespace

const config::Fields<RandomTreesSpec>& randomTreesFields() {
  using config::closed;
  using config::leftOpen;
  using T = RandomTreesSpec;
  static const config::Fields<RandomTreesSpec> fields = [] {
    config::Fields<RandomTreesSpec> f;
    f.number(
         "count", [](T & t) -> auto& { return t.count; }, "", closed(0, 100000), "trees")
        .vector(
            "region", [](T & t) -> auto& { return t.region; }, 4, "m", config::closed(-1e5, 1e5),
            "xmin, ymin, xmax, ymax (xmin < xmax, ymin < ymax)")
        .vector(
            "trunk_radius", [](T & t) -> auto& { return t.trunk_radius_m; }, 2, "m",
            leftOpen(0, 100), "[min, max] trunk radius")
        .vector(
            "height", [](T & t) -> auto& { return t.height_m; }, 2, "m", leftOpen(0, 1000),
            "[min, max] trunk top above the ground")
        .vector(
            "canopy_radius", [](T & t) -> auto& { return t.canopy_radius_m; }, 2, "m",
            leftOpen(0, 100), "[min, max] canopy sphere radius")
        .number(
            "clearance", [](T & t) -> auto& { return t.clearance_m; }, "m", closed(3, 100),
            "tree surfaces keep this from the actor's path and the drone's start");
    return f;
  }();
  return fields;
}

const config::Fields<Scenario>& scenarioFields() {
  using config::closed;
  using config::leftOpen;
  using S = Scenario;
  static const config::Fields<Scenario> fields = [] {
    config::Fields<Scenario> f;
    std::vector<std::pair<std::string, std::string>> shots;
    std::stringstream names(ShotSpec::presetNames());
    for (std::string n; std::getline(names, n, ',');) {
      n.erase(0, n.find_first_not_of(' '));
      shots.emplace_back(n, n);
    }
    f.number(
         "duration", [](S & s) -> auto& { return s.duration_s; }, "s", closed(0.1, 1e6),
         "simulated time (--duration overrides)")
        .section("world", "the simulated world box and its obstacles")
        .vector(
            "world.size", [](S & s) -> auto& { return s.world.size_m; }, 3, "m", leftOpen(0, 1e5),
            "extent x, y, z")
        .vector(
            "world.origin", [](S & s) -> auto& { return s.world.origin_m; }, 3, "m", kCoord,
            "min corner")
        .number(
            "world.seed", [](S & s) -> auto& { return s.world.seed; }, "", closed(0, 9e15),
            "random seed of trees, sensor noise and the detector")
        .external("world.obstacles",
                  "list of {type: box, min, max} | {type: cylinder, center: [x, y], radius, "
                  "height, base} | {type: sphere, center, radius} | {type: wire, from, to, "
                  "radius} (see below)")
        .external("world.random_trees", "a forest drawn from the seed (keys below)")
        .section("actor", "the filmed actor (required)")
        .choice(
            "actor.kind", [](S & s) -> auto& { return s.actor.kind; },
            std::vector<std::pair<std::string, ActorKind>>{{"person", ActorKind::kPerson},
                                                           {"bicycle", ActorKind::kBicycle},
                                                           {"car", ActorKind::kCar}},
            "what it is (sets the simulated figure and the motion model)")
        .number(
            "actor.speed", [](S & s) -> auto& { return s.actor.speed_mps; }, "m/s",
            closed(0.01, 40), "cruise speed along the path")
        .external("actor.path",
                  "required: list of at least 2 distinct [x, y] points [m] in W, inside the map")
        .choice(
            "actor.at_end", [](S & s) -> auto& { return s.actor.loop; },
            std::vector<std::pair<std::string, bool>>{{"stop", false}, {"loop", true}},
            "after the last point: stop there, or ride back to the first and loop")
        .section("drone", "the simulated vehicle")
        .vector(
            "drone.start", [](S & s) -> auto& { return s.drone.start_m; }, 3, "m", kCoord,
            "start position, above the ground and inside the world and the map")
        .number(
            "drone.max_speed", [](S & s) -> auto& { return s.drone.max_speed_mps; }, "m/s",
            closed(0.1, 50), "speed limit")
        .number(
            "drone.max_acceleration", [](S & s) -> auto& { return s.drone.max_acceleration_mps2; },
            "m/s^2", closed(0.1, 50), "acceleration limit")
        .section("shot", "the shot (--shot, --shot-distance, --shot-tilt-deg override)")
        .custom(
            [&shots] {
              config::FieldInfo i;
              i.key = "shot.type";
              i.kind = config::Kind::kChoice;
              for (const auto& [n, v] : shots) i.choices.push_back(n);
              i.doc = "preset: the actor-relative azimuth";
              return i;
            }(),
            [](const S& s) -> config::Value { return s.shot.type; },
            [](S& s, const config::Value& v) {
              s.shot.type = std::get<std::string>(v);
              s.shot.spec.phi = ShotSpec::preset(s.shot.type).phi;
            })
        .number(
            "shot.distance", [](S & s) -> auto& { return s.shot.spec.rho; }, "m", closed(1, 100),
            "distance to the actor")
        .number(
            "shot.tilt_deg", [](S & s) -> auto& { return s.shot.spec.theta; }, "deg",
            closed(-30, 89), "elevation above the horizon", kDeg)
        .section("sensors", "the simulated sensors")
        .number(
            "sensors.lidar.rate_hz", [](S & s) -> auto& { return s.sensors.lidar.rate_hz; }, "Hz",
            closed(0.1, 100), "revolutions per second")
        .number(
            "sensors.lidar.beams", [](S & s) -> auto& { return s.sensors.lidar.beams; }, "",
            closed(1, 128), "laser rings")
        .custom(
            [] {
              config::FieldInfo i;
              i.key = "sensors.lidar.fov_deg";
              i.kind = config::Kind::kRealList;
              i.size = 2;
              i.unit = "deg";
              i.range = config::closed(-90, 90);
              i.doc = "[min, max] elevation of the beams (a span for more than one beam)";
              return i;
            }(),
            [](const S& s) -> config::Value {
              return std::vector<double>{s.sensors.lidar.fov_min_rad / kDeg,
                                         s.sensors.lidar.fov_max_rad / kDeg};
            },
            [](S& s, const config::Value& v) {
              const auto& d = std::get<std::vector<double>>(v);
              if (!(d[1] >= d[0])) throw std::invalid_argument("[min, max] with min <= max");
              s.sensors.lidar.fov_min_rad = d[0] * kDeg;
              s.sensors.lidar.fov_max_rad = d[1] * kDeg;
            })
        .number(
            "sensors.lidar.azimuth_step_deg",
            [](S & s) -> auto& { return s.sensors.lidar.azimuth_step_rad; }, "deg",
            closed(0.01, 90), "horizontal step between firings", kDeg)
        .number(
            "sensors.lidar.max_range", [](S & s) -> auto& { return s.sensors.lidar.max_range_m; },
            "m", closed(0.5, 1000), "longest return")
        .number(
            "sensors.lidar.noise_m", [](S & s) -> auto& { return s.sensors.lidar.noise_m; }, "m",
            closed(0, 1), "range noise std-dev")
        .number(
            "sensors.camera.rate_hz", [](S & s) -> auto& { return s.sensors.camera.rate_hz; }, "Hz",
            closed(0.1, 120), "frames per second")
        .number(
            "sensors.camera.width", [](S & s) -> auto& { return s.sensors.camera.width_px; }, "px",
            closed(16, 8192), "image width")
        .number(
            "sensors.camera.height", [](S & s) -> auto& { return s.sensors.camera.height_px; },
            "px", closed(16, 8192), "image height")
        .number(
            "sensors.camera.hfov_deg", [](S & s) -> auto& { return s.sensors.camera.hfov_rad; },
            "deg", closed(1, 170), "horizontal field of view", kDeg)
        .number(
            "sensors.detector.noise_px", [](S & s) -> auto& { return s.sensors.detector.noise_px; },
            "px", closed(0, 100), "simulated detector: box centre noise std-dev")
        .number(
            "sensors.detector.size_noise",
            [](S & s) -> auto& { return s.sensors.detector.size_noise; }, "", closed(0, 0.5),
            "relative box size noise std-dev")
        .number(
            "sensors.detector.miss_rate",
            [](S & s) -> auto& { return s.sensors.detector.miss_rate; }, "", closed(0, 1),
            "probability a visible actor is not detected")
        .number(
            "sensors.detector.false_positive_rate",
            [](S & s) -> auto& { return s.sensors.detector.false_positive_rate; }, "", closed(0, 1),
            "probability of one spurious box per frame")
        .names(
            "faults", 0, 64, {},
            "faults injected in the run, as --fault TYPE@AT[+DURATION] (merged with the "
            "command line's; simulation only)",
            [](const S& s) { return s.faults; },
            [](S& s, const std::vector<std::string>& v) { s.faults = v; });
    return f;
  }();
  return fields;
}

namespace {

Scenario parseRoot(const YAML::Node& root) {
  if (!root || root.IsNull()) fail("<root>", "empty scenario (needs at least 'actor.path')");
  if (!root.IsMap()) fail("<root>", "must be a mapping");
  Scenario sc;
  scenarioFields().read(root, "", sc);
  if (!root["actor"]) fail("actor", "required section is missing");
  // The lists of records (external fields).
  const YAML::Node world = root["world"];
  if (world && world.IsMap()) {
    if (const YAML::Node list = world["obstacles"]) {
      if (!list.IsSequence()) fail("world.obstacles", "must be a list");
      for (std::size_t i = 0; i < list.size(); ++i)
        sc.world.obstacles.push_back(
            parseObstacle(list[i], "world.obstacles[" + std::to_string(i) + "]"));
    }
    if (const YAML::Node trees = world["random_trees"]) {
      RandomTreesSpec r;
      randomTreesFields().read(trees, "world.random_trees", r);
      if (!(r.region(2) > r.region(0)) || !(r.region(3) > r.region(1)))
        fail("world.random_trees.region",
             "must be [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax");
      checkSpan(r.trunk_radius_m, "world.random_trees.trunk_radius");
      checkSpan(r.height_m, "world.random_trees.height");
      checkSpan(r.canopy_radius_m, "world.random_trees.canopy_radius");
      sc.world.random_trees = r;
    }
  }
  const YAML::Node actor = root["actor"];
  if (!actor.IsMap() || !actor["path"]) fail("actor.path", "required key is missing");
  const YAML::Node path = actor["path"];
  if (!path.IsSequence() || path.size() < 2)
    fail("actor.path", "must be a list of at least 2 [x, y] points");
  if (path.size() > 100000) fail("actor.path", "must have at most 100000 points");
  for (std::size_t i = 0; i < path.size(); ++i) {
    const std::string k = "actor.path[" + std::to_string(i) + "]";
    const YAML::Node pt = path[i];
    if (!pt.IsSequence() || pt.size() != 2) fail(k, "must be a list of 2 numbers");
    Eigen::Vector2d p;
    for (int a = 0; a < 2; ++a) {
      const std::string ka = k + "[" + std::to_string(a) + "]";
      double v = 0;
      try {
        v = pt[a].as<double>();
      } catch (const YAML::Exception&) {
        fail(ka, "must be a finite number in [-1000000, 1000000], got '" + pt[a].Scalar() + "'");
      }
      if (!kCoord.contains(v))
        fail(ka, "must be a finite number in [-1000000, 1000000], got " + pt[a].Scalar());
      p(a) = v;
    }
    if (!sc.actor.path.empty() && (p - sc.actor.path.back()).norm() < 1e-3)
      fail(k, "repeats the previous point");
    sc.actor.path.push_back(p);
  }
  if (sc.actor.loop && (sc.actor.path.front() - sc.actor.path.back()).norm() < 1e-3)
    sc.actor.path.pop_back();  // a closed polyline: the closing segment is implicit
  if (sc.actor.path.size() < 2) fail("actor.path", "must have at least 2 distinct points");
  // Rules between keys.
  if (!(sc.drone.start_m.z() > 0)) fail("drone.start[2]", "must be above the ground (> 0)");
  const SensorsSpec& sn = sc.sensors;
  if (sn.lidar.beams > 1 && sn.lidar.fov_max_rad == sn.lidar.fov_min_rad)
    fail("sensors.lidar.fov_deg", "must span a range for more than one beam");
  // The drone must start inside the world box.
  const Eigen::Vector3d lo = sc.world.origin_m, hi = sc.world.origin_m + sc.world.size_m;
  for (int i = 0; i < 3; ++i)
    if (sc.drone.start_m(i) < lo(i) || sc.drone.start_m(i) > hi(i))
      fail("drone.start", "lies outside the world box (world.origin .. world.origin + world.size)");
  return sc;
}

YAML::Node parseYaml(const std::string& text) {
  try {
    // One document, bounded (a second one, after `---`, is refused; config_fields.hpp).
    return config::loadYamlDocument(text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument("YAML syntax error at line " + std::to_string(e.mark.line + 1) +
                                ", column " + std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
}

}  // namespace

const char* actorKindName(ActorKind kind) {
  switch (kind) {
    case ActorKind::kPerson:
      return "person";
    case ActorKind::kBicycle:
      return "bicycle";
    case ActorKind::kCar:
      return "car";
  }
  return "?";
}

Scenario parseScenario(const std::string& yaml_text) {
  Scenario sc = parseRoot(parseYaml(yaml_text));
  sc.source = "<string>";
  return sc;
}

Scenario loadScenario(const std::string& path) {
  // Refuses a directory, a device, an unreadable or oversized file and binary data first.
  const std::string text = config::readTextFile(path, "scenario file");
  try {
    Scenario sc = parseRoot(parseYaml(text));
    sc.source = path;
    return sc;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
}

Scenario defaultScenario() { return parseScenario(defaultScenarioYaml()); }

}  // namespace cinepilot::sim
