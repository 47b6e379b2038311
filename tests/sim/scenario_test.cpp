#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "cinepilot/sim/scenario.hpp"
#include "cinepilot/sim/world.hpp"

using namespace cinepilot;
using namespace cinepilot::sim;

namespace {

const char* kMinimal = "actor: {path: [[0, 0], [10, 0]]}\n";

// The message of the std::invalid_argument that parsing `yaml` throws ("" if none).
std::string errorOf(const std::string& yaml) {
  try {
    parseScenario(yaml);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

bool startsWith(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

}  // namespace

TEST(Scenario, MinimalUsesDefaults) {
  const Scenario s = parseScenario(kMinimal);
  EXPECT_DOUBLE_EQ(s.duration_s, 60);
  EXPECT_EQ(s.actor.kind, ActorKind::kPerson);
  EXPECT_DOUBLE_EQ(s.actor.speed_mps, 2.5);
  EXPECT_FALSE(s.actor.loop);
  EXPECT_EQ(s.shot.type, "left");
  EXPECT_NEAR(s.shot.spec.phi, M_PI / 2, 1e-12);
  EXPECT_EQ(s.sensors.lidar.beams, 16);
  EXPECT_EQ(s.sensors.camera.width_px, 960);
  EXPECT_FALSE(s.world.random_trees.has_value());
}

TEST(Scenario, ParsesEveryField) {
  const Scenario s = parseScenario(R"(
duration: 42
world:
  size: [100, 120, 50]
  origin: [-50, -60, 0]
  seed: 99
  obstacles:
    - {type: box, min: [1, 2, 0], max: [3, 4, 5]}
    - {type: cylinder, center: [5, 6], radius: 0.3, height: 7, base: 1}
    - {type: sphere, center: [1, 1, 9], radius: 2}
    - {type: wire, from: [0, 0, 5], to: [10, 0, 6], radius: 0.05}
  random_trees: {count: 5, region: [-40, -40, 40, 40], trunk_radius: [0.2, 0.3], height: [6, 8],
                 canopy_radius: [1, 2], clearance: 4}
actor: {kind: car, speed: 8, path: [[0, -20], [30, -20], [30, 20]], at_end: loop}
drone: {start: [-10, -30, 4], max_speed: 10, max_acceleration: 5}
shot: {type: back, distance: 12, tilt_deg: 30}
sensors:
  lidar: {rate_hz: 5, beams: 32, fov_deg: [-30, 10], azimuth_step_deg: 0.4, max_range: 80, noise_m: 0.05}
  camera: {rate_hz: 30, width: 640, height: 480, hfov_deg: 90}
  detector: {noise_px: 4, size_noise: 0.1, miss_rate: 0.2, false_positive_rate: 0.1}
)");
  EXPECT_DOUBLE_EQ(s.duration_s, 42);
  EXPECT_EQ(s.world.seed, 99u);
  ASSERT_EQ(s.world.obstacles.size(), 4u);
  const auto& cyl = std::get<Cylinder>(s.world.obstacles[1].shape);
  EXPECT_DOUBLE_EQ(cyl.z_min, 1);
  EXPECT_DOUBLE_EQ(cyl.z_max, 8);
  EXPECT_EQ(s.world.obstacles[3].kind, ObstacleKind::kWire);
  ASSERT_TRUE(s.world.random_trees);
  EXPECT_EQ(s.world.random_trees->count, 5);
  EXPECT_DOUBLE_EQ(s.world.random_trees->clearance_m, 4);
  EXPECT_EQ(s.actor.kind, ActorKind::kCar);
  EXPECT_TRUE(s.actor.loop);
  EXPECT_EQ(s.actor.path.size(), 3u);
  EXPECT_NEAR(s.shot.spec.phi, M_PI, 1e-12);
  EXPECT_DOUBLE_EQ(s.shot.spec.rho, 12);
  EXPECT_NEAR(s.shot.spec.theta, 30 * M_PI / 180, 1e-12);
  EXPECT_EQ(s.sensors.lidar.beams, 32);
  EXPECT_NEAR(s.sensors.lidar.fov_min_rad, -30 * M_PI / 180, 1e-12);
  EXPECT_NEAR(s.sensors.lidar.azimuth_step_rad, 0.4 * M_PI / 180, 1e-12);
  EXPECT_NEAR(s.sensors.camera.hfov_rad, M_PI / 2, 1e-12);
  EXPECT_DOUBLE_EQ(s.sensors.detector.miss_rate, 0.2);
}

TEST(Scenario, ErrorsNameTheKey) {
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "bogus: 1\n"), "bogus: unknown key")) << errorOf("bogus: 1");
  EXPECT_TRUE(startsWith(errorOf("actor: {path: [[0, 0], [1, 0]], sped: 3}"), "actor.sped: unknown key"));
  EXPECT_TRUE(startsWith(
      errorOf(std::string(kMinimal) +
              "world: {obstacles: [{type: sphere, center: [0,0,5], radius: 1}, {type: box, min: [0,0,0], max: [1,1,1]},"
              " {type: cylinder, center: [0, 0], radius: -1, height: 3}]}"),
      "world.obstacles[2].radius = -1: must be a finite number in (0, 1000]"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: {obstacles: [{type: sphere, center: [0,0,5], radiuss: 1}]}"),
                         "world.obstacles[0].radius"));  // the required key is missing
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: {obstacles: [{type: sphere, center: [0,0,5], radius: 1, color: red}]}"),
                         "world.obstacles[0].color: unknown key"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: {obstacles: [{type: cone}]}"), "world.obstacles[0].type"));
  EXPECT_TRUE(startsWith(errorOf("actor: {speed: fast, path: [[0, 0], [1, 0]]}"), "actor.speed = fast: must be a finite number"));
  EXPECT_TRUE(startsWith(errorOf("actor: {speed: -2, path: [[0, 0], [1, 0]]}"), "actor.speed = -2: must be a finite number in [0.01, 40]"));
  EXPECT_TRUE(startsWith(errorOf("actor: {kind: horse, path: [[0, 0], [1, 0]]}"), "actor.kind"));
  EXPECT_TRUE(startsWith(errorOf("actor: {path: [[0, 0]]}"), "actor.path"));
  EXPECT_TRUE(startsWith(errorOf("actor: {path: [[0, 0], [1, 0, 3]]}"), "actor.path[1]"));
  EXPECT_TRUE(startsWith(errorOf("actor: {path: [[0, 0], [1, 0]], at_end: bounce}"), "actor.at_end"));
  EXPECT_TRUE(startsWith(errorOf("duration: 10"), "actor: required"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "duration: 0"), "duration = 0: must be a finite number in"));
  const std::string shot = errorOf(std::string(kMinimal) + "shot: {type: sideways}");
  EXPECT_TRUE(startsWith(shot, "shot.type = sideways: must be one of")) << shot;
  EXPECT_NE(shot.find("left, right, front, back"), std::string::npos) << shot;
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "shot: {tilt_deg: 120}"), "shot.tilt_deg"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "sensors: {lidar: {fov_deg: [-100, 15]}}"), "sensors.lidar.fov_deg[0]"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "sensors: {lidar: {beams: 0}}"), "sensors.lidar.beams"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "sensors: {camera: {width: 12.5}}"), "sensors.camera.width = 12.5: must be an integer"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "sensors: {radar: {}}"), "sensors.radar: unknown key"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: {random_trees: {count: 5, height: [8, 6]}}"), "world.random_trees.height"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: {random_trees: {clearance: 1}}"), "world.random_trees.clearance"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "drone: {start: [0, 0, -1]}"), "drone.start[2]"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "drone: {start: [500, 0, 3]}"), "drone.start"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: {size: [10, 0, 10]}"), "world.size[1]"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: {seed: -3}"), "world.seed"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: {obstacles: [{type: wire, from: [0,0,1], to: [0,0,1], radius: 0.1}]}"),
                         "world.obstacles[0].to"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: {obstacles: [{type: box, min: [0,0,0], max: [1,-1,1]}]}"),
                         "world.obstacles[0].max"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "world: [1, 2]"), "world = [1, 2]: must be a map"));
  EXPECT_TRUE(startsWith(errorOf(std::string(kMinimal) + "duration: .nan"), "duration = .nan: must be a finite number"));
}

TEST(Scenario, MalformedYamlAndEmptyInput) {
  EXPECT_NE(errorOf("actor: {path: [[0, 0], [1, 0]]").find("YAML syntax error"), std::string::npos);
  EXPECT_FALSE(errorOf("").empty());
}

TEST(Scenario, MissingFileNamesThePath) {
  try {
    loadScenario("/nonexistent/dir/scenario.yaml");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/scenario.yaml: cannot open"), std::string::npos) << e.what();
  }
}

TEST(Scenario, FileErrorsArePrefixedWithThePath) {
  const std::string path = testing::TempDir() + "/bad_scenario.yaml";
  {
    std::ofstream out(path);
    out << kMinimal << "drone: {max_speed: 0}\n";
  }
  try {
    loadScenario(path);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_TRUE(startsWith(e.what(), path + ": drone.max_speed")) << e.what();
  }
  std::remove(path.c_str());
}

TEST(Scenario, DefaultIsTheEmbeddedDefaultFile) {
  const Scenario file = loadScenario("config/scenarios/default.yaml");
  const Scenario builtin = defaultScenario();
  EXPECT_EQ(file.actor.path.size(), builtin.actor.path.size());
  EXPECT_EQ(file.world.obstacles.size(), builtin.world.obstacles.size());
  EXPECT_DOUBLE_EQ(file.duration_s, builtin.duration_s);
  EXPECT_EQ(file.actor.kind, ActorKind::kPerson);
  EXPECT_EQ(file.shot.type, "left");
}

// Every shipped scenario loads, lasts >= 60 s, and gives a valid world: the drone starts clear
// of every object and the actor's corridor (path x [0.1, 1.8] m) crosses no solid.
class ShippedScenario : public testing::TestWithParam<std::string> {};

TEST_P(ShippedScenario, LoadsAndIsValid) {
  const Scenario s = loadScenario("config/scenarios/" + GetParam());
  EXPECT_GE(s.duration_s, 60);
  const World world(s);
  EXPECT_EQ(world.treeCount(), world.requestedTreeCount());
  double start_clearance = 1e9;
  for (const auto& o : world.objects()) start_clearance = std::min(start_clearance, signedDistance(o.shape, s.drone.start_m));
  EXPECT_GT(start_clearance, 1.0);
  std::vector<Eigen::Vector2d> pts = s.actor.path;
  if (s.actor.loop) pts.push_back(pts.front());
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const int n = static_cast<int>((pts[i + 1] - pts[i]).norm() / 0.25) + 1;
    for (int k = 0; k <= n; ++k) {
      const Eigen::Vector2d p = pts[i] + (pts[i + 1] - pts[i]) * (double(k) / n);
      for (double z : {0.1, 0.9, 1.8}) {
        double d = 1e9;
        for (const auto& o : world.objects()) d = std::min(d, signedDistance(o.shape, Eigen::Vector3d(p.x(), p.y(), z)));
        ASSERT_GT(d, 0.5) << GetParam() << " path point " << p.transpose() << " z " << z;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(All, ShippedScenario,
                         testing::Values("default.yaml", "forest_biker.yaml", "poles_and_wires.yaml",
                                         "open_field_runner.yaml"));

TEST(Scenario, ClosedLoopPathDropsTheRepeatedPoint) {
  const Scenario s = parseScenario("actor: {path: [[0, 0], [10, 0], [10, 10], [0, 0]], at_end: loop}");
  EXPECT_TRUE(s.actor.loop);
  EXPECT_EQ(s.actor.path.size(), 3u);
  EXPECT_TRUE(startsWith(errorOf("actor: {path: [[0, 0], [0, 0]]}"), "actor.path[1]: repeats"));
}
