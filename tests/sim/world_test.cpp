#include <random>

#include <gtest/gtest.h>

#include "cinepilot/sim/world.hpp"

using namespace cinepilot;
using namespace cinepilot::sim;

namespace {

Scenario forest(std::uint64_t seed, int count = 120) {
  Scenario s = parseScenario(R"(
world:
  obstacles:
    - {type: box, min: [20, 20, 0], max: [25, 30, 8]}
  random_trees: {count: 120, region: [-40, -40, 40, 40], trunk_radius: [0.2, 0.5], height: [6, 14],
                 canopy_radius: [1.5, 4]}
actor: {path: [[-30, -10], [0, -15], [25, 5], [-5, 25]], at_end: loop}
drone: {start: [-30, -2, 4]}
)");
  s.world.seed = seed;
  s.world.random_trees->count = count;
  return s;
}

bool samePrimitive(const Primitive& a, const Primitive& b) {
  Eigen::Vector3d la, ha, lb, hb;
  bounds(a, &la, &ha);
  bounds(b, &lb, &hb);
  return a.index() == b.index() && la == lb && ha == hb;
}

}  // namespace

TEST(World, DeterministicFromSeed) {
  const World a(forest(7)), b(forest(7)), c(forest(8));
  ASSERT_EQ(a.objects().size(), b.objects().size());
  for (std::size_t i = 0; i < a.objects().size(); ++i) EXPECT_TRUE(samePrimitive(a.objects()[i].shape, b.objects()[i].shape));
  int differ = 0;
  for (std::size_t i = 1; i < std::min(a.objects().size(), c.objects().size()); ++i)
    differ += samePrimitive(a.objects()[i].shape, c.objects()[i].shape) ? 0 : 1;
  EXPECT_GT(differ, 100);
}

TEST(World, TreesKeepClearOfPathAndStart) {
  const Scenario s = forest(3);
  const World w(s);
  EXPECT_EQ(w.treeCount(), 120);
  // Brute force: sample the corridor (path x [0, 2.5] m, with the closing segment) densely.
  std::vector<Eigen::Vector3d> samples;
  std::vector<Eigen::Vector2d> pts = s.actor.path;
  pts.push_back(pts.front());
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const int n = static_cast<int>((pts[i + 1] - pts[i]).norm() / 0.1) + 1;
    for (int k = 0; k <= n; ++k)
      for (double z = 0; z <= 2.5001; z += 0.25)
        samples.emplace_back(pts[i].x() + (pts[i + 1].x() - pts[i].x()) * k / n, pts[i].y() + (pts[i + 1].y() - pts[i].y()) * k / n, z);
  }
  int trees = 0;
  double min_to_path = 1e9, min_to_start = 1e9;
  for (const auto& o : w.objects()) {
    if (o.tree_index < 0) continue;
    ++trees;
    for (const auto& p : samples) min_to_path = std::min(min_to_path, signedDistance(o.shape, p));
    min_to_start = std::min(min_to_start, signedDistance(o.shape, s.drone.start_m));
    if (o.material == Material::kCanopy) {
      const auto& sp = std::get<Sphere>(o.shape);
      EXPECT_GE(sp.center.z() - sp.radius_m, 2.5 - 1e-9);
    }
  }
  EXPECT_EQ(trees, 240);
  EXPECT_GE(min_to_path, 3.0 - 0.01);  // sampling at 0.1 m
  EXPECT_LT(min_to_path, 3.6);         // and the constraint is active (trees do come close)
  EXPECT_GE(min_to_start, 3.0);
}

TEST(World, CorridorDistanceMatchesBruteForce) {
  const std::vector<Eigen::Vector2d> path{{0, 0}, {10, 0}, {10, 10}};
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-5, 15), uz(-3, 6);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), uz(rng));
    double brute = 1e9;
    std::vector<Eigen::Vector2d> closed = path;
    closed.push_back(path.front());
    for (std::size_t s = 0; s + 1 < closed.size(); ++s)
      for (int k = 0; k <= 400; ++k)
        for (int j = 0; j <= 40; ++j) {
          const Eigen::Vector2d q = closed[s] + (closed[s + 1] - closed[s]) * (k / 400.0);
          brute = std::min(brute, (p - Eigen::Vector3d(q.x(), q.y(), 2.0 * j / 40)).norm());
        }
    EXPECT_NEAR(World::corridorDistance(path, true, 2.0, p), brute, 0.04);
  }
}

TEST(World, DroneStartInsideObstacleIsAnError) {
  Scenario s = forest(1, 0);
  s.drone.start_m = Eigen::Vector3d(22, 25, 4);
  try {
    World w(s);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("drone.start"), std::string::npos);
  }
}

TEST(World, CrowdedRegionPlacesFewerTrees) {
  Scenario s = forest(2, 500);
  s.world.random_trees->region = Eigen::Vector4d(-32, -12, -28, -8);  // on the path: nothing fits
  const World w(s);
  EXPECT_EQ(w.requestedTreeCount(), 500);
  EXPECT_EQ(w.treeCount(), 0);
}

TEST(World, FieldIsTheUnionOfObjects) {
  const World w(forest(5));
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-45, 45), uz(0.1, 15);
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), uz(rng));
    double brute = p.z();
    for (const auto& o : w.objects()) brute = std::min(brute, signedDistance(o.shape, p));
    // Exact outside the solids; inside, PrimitiveField only promises a negative value.
    if (brute > 0) {
      EXPECT_NEAR(w.clearance(p), brute, 1e-9);
    } else {
      EXPECT_LE(w.clearance(p), 0.0);
    }
  }
}

TEST(World, ActorPathThroughAnObstacleIsAnError) {
  Scenario s = forest(1, 0);
  s.actor.path = {{0, 25}, {40, 25}};  // through the box [20, 25] x [20, 30]
  try {
    World w(s);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("actor.path: passes through world.obstacles[0]", 0), 0u) << e.what();
  }
  // Under a wire is fine.
  Scenario ok = forest(1, 0);
  ok.world.obstacles.resize(2);
  ok.world.obstacles[1].kind = ObstacleKind::kWire;
  ok.world.obstacles[1].shape = Capsule{Eigen::Vector3d(-10, -20, 4), Eigen::Vector3d(-10, 0, 4), 0.05};
  EXPECT_NO_THROW(World{ok});
}
