#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/sim/actor_simulator.hpp"
#include "cinepilot/sim/lidar_simulator.hpp"

using namespace cinepilot;
using namespace cinepilot::sim;

namespace {

Scenario scene() {
  return parseScenario(R"(
world:
  obstacles:
    - {type: box, min: [8, -3, 0], max: [10, 3, 4]}
    - {type: cylinder, center: [-6, 4], radius: 0.3, height: 9}
    - {type: sphere, center: [0, -9, 3], radius: 1.5}
    - {type: wire, from: [-20, -20, 4.2], to: [20, 20, 4.5], radius: 0.05}
  random_trees: {count: 60, region: [-40, -40, 40, 40]}
actor: {path: [[-30, -30], [-30, 30]]}
drone: {start: [0, 5, 4]}
)");
}

Eigen::Isometry3d pose(const Eigen::Vector3d& p, double yaw, double pitch, double roll) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = p;
  return T;
}

}  // namespace

TEST(Lidar, PatternLayout) {
  const World w(scene());
  LidarSimulator lidar(LidarSpec{}, w);
  EXPECT_EQ(lidar.columns(), 1800);
  EXPECT_EQ(lidar.raysPerScan(), 28800);
  EXPECT_NEAR(std::asin(lidar.directionL(0).z()), -15 * M_PI / 180, 1e-12);
  EXPECT_NEAR(std::asin(lidar.directionL(15).z()), 15 * M_PI / 180, 1e-12);
  // Column 450 is at azimuth 90 deg (+y of L).
  const Eigen::Vector3d& d = lidar.directionL(450 * 16 + 7);
  EXPECT_NEAR(d.x(), 0.0, 1e-9);
  EXPECT_NEAR(d.y(), std::sqrt(1 - d.z() * d.z()), 1e-9);
}

TEST(Lidar, HitsLieOnSurfacesAndMissesAtMaxRange) {
  const World w(scene());
  LidarSpec spec;
  spec.noise_m = 0;
  spec.max_range_m = 60;
  LidarSimulator lidar(spec, w);
  for (const auto& T : {pose({0, 0, 4}, 0.3, 0, 0), pose({-3, 5, 2}, -1.0, 0.4, 0.2), pose({12, 0, 6}, 2.0, -0.3, 0)}) {
    const LidarScan scan = lidar.scan(T, 1.5);
    EXPECT_DOUBLE_EQ(scan.timestamp, 1.5);
    ASSERT_EQ(scan.points_L.size(), 28800u);
    int hits = 0, misses = 0;
    for (std::size_t i = 0; i < scan.points_L.size(); ++i) {
      const Eigen::Vector3d p_L = scan.points_L[i].cast<double>();
      const Eigen::Vector3d p_W = T * p_L;
      if (scan.is_hit[i]) {
        ++hits;
        ASSERT_LT(std::abs(w.field().exactDistance(p_W)), 1e-4) << i;
        // Nothing closer along the ray.
        const double r = p_L.norm();
        ASSERT_FALSE(w.field().raycast(T.translation(), (p_W - T.translation()) / r, r - 1e-3).has_value());
      } else {
        ++misses;
        ASSERT_NEAR(p_L.norm(), 60.0, 1e-4);
        ASSERT_FALSE(w.field().raycast(T.translation(), T.linear() * lidar.directionL(static_cast<int>(i)), 60).has_value());
      }
    }
    EXPECT_GT(hits, 1000);
    EXPECT_GT(misses, 1000);
  }
}

TEST(Lidar, CulledScanEqualsReferenceRaycast) {
  const World w(scene());
  LidarSpec spec;
  spec.noise_m = 0;
  LidarSimulator lidar(spec, w);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-30, 30), a(-M_PI, M_PI), z(0.5, 12);
  for (int k = 0; k < 6; ++k) {
    const Eigen::Isometry3d T = pose({u(rng), u(rng), z(rng)}, a(rng), 0.5 * a(rng), 0.3 * a(rng));
    const LidarScan fast = lidar.scan(T, 0), ref = lidar.scanReference(T, 0);
    for (std::size_t i = 0; i < fast.points_L.size(); ++i) {
      ASSERT_EQ(fast.is_hit[i], ref.is_hit[i]) << k << " " << i;
      ASSERT_LT((fast.points_L[i] - ref.points_L[i]).norm(), 1e-4f) << k << " " << i;
    }
  }
}

TEST(Lidar, RangeNoiseIsGaussianWithConfiguredSigma) {
  const World w(scene());
  LidarSpec spec;
  spec.noise_m = 0.05;
  LidarSimulator noisy(spec, w, 9);
  const Eigen::Isometry3d T = pose({0, 0, 4}, 0.2, 0, 0);
  const LidarScan ref = noisy.scanReference(T, 0);
  const LidarScan scan = noisy.scan(T, 0);
  double sum = 0, sum2 = 0;
  int n = 0;
  for (std::size_t i = 0; i < scan.points_L.size(); ++i) {
    if (!scan.is_hit[i]) continue;
    const double e = scan.points_L[i].norm() - ref.points_L[i].norm();
    sum += e;
    sum2 += e * e;
    ++n;
  }
  ASSERT_GT(n, 5000);
  EXPECT_NEAR(sum / n, 0.0, 0.003);
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.05, 0.003);
  // Seeded: the same seed gives the same scan.
  LidarSimulator again(spec, w, 9);
  const LidarScan scan2 = again.scan(T, 0);
  EXPECT_EQ(scan2.points_L[123], scan.points_L[123]);
}

TEST(Lidar, NonFinitePoseGivesEmptyScan) {
  const World w(scene());
  LidarSimulator lidar(LidarSpec{}, w);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation().x() = std::nan("");
  EXPECT_TRUE(lidar.scan(T, 0).points_L.empty());
}

TEST(Lidar, SeesTheActorBody) {
  const World w(scene());
  LidarSpec spec;
  spec.noise_m = 0;
  LidarSimulator lidar(spec, w);
  ActorState actor;
  actor.position_W = Eigen::Vector3d(6, 5, 1.0);  // 6 m in front of the sensor
  const std::vector<Primitive> body = actorShapes(actor, ActorKind::kPerson);
  ASSERT_EQ(body.size(), 1u);
  const Eigen::Isometry3d T = pose({0, 5, 1.2}, 0.0, 0, 0);
  const LidarScan with = lidar.scan(T, 0, body), without = lidar.scan(T, 0);
  const LidarScan ref = lidar.scanReference(T, 0, body);
  int on_actor = 0;
  for (std::size_t i = 0; i < with.points_L.size(); ++i) {
    ASSERT_EQ(with.is_hit[i], ref.is_hit[i]);
    ASSERT_LT((with.points_L[i] - ref.points_L[i]).norm(), 1e-4f);
    const Eigen::Vector3d p_W = T * with.points_L[i].cast<double>();
    if (with.is_hit[i] && std::abs(signedDistance(body[0], p_W)) < 1e-6) {
      ++on_actor;
      EXPECT_LT(with.points_L[i].norm(), without.points_L[i].norm() + 1e-4f);
    }
  }
  // 0.5 m wide at 6 m: ~4.8 deg = 24 columns, times the beams that cross 1.3 m of height.
  EXPECT_GT(on_actor, 50);
  const std::vector<Primitive> car = actorShapes(actor, ActorKind::kCar);
  EXPECT_TRUE(std::holds_alternative<Box>(car[0]));
}
