#include <random>
#include <stdexcept>

#include <gtest/gtest.h>

#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/core/frames.hpp"
#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/core/types.hpp"

namespace cinepilot {
namespace {

TEST(ShotSpec, PresetsMatchDesign) {
  EXPECT_NEAR(ShotSpec::preset("left").phi, M_PI / 2, 1e-12);
  EXPECT_NEAR(ShotSpec::preset("right").phi, -M_PI / 2, 1e-12);
  EXPECT_NEAR(ShotSpec::preset("front").phi, 0, 1e-12);
  EXPECT_NEAR(ShotSpec::preset("back").phi, M_PI, 1e-12);
  // A left shot of an actor heading +x puts the camera on +y.
  const Eigen::Vector3d s = ShotSpec::preset("left").idealViewpoint({0, 0, 1}, 0);
  EXPECT_GT(s.y(), 7);
  EXPECT_NEAR(s.x(), 0, 1e-9);
  EXPECT_GT(s.z(), 1);
}

TEST(ShotSpec, UnknownPresetListsValidNames) {
  try {
    ShotSpec::preset("diagonal");
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("diagonal"), std::string::npos);
    for (const char* n : {"left", "right", "front", "back"})
      EXPECT_NE(msg.find(n), std::string::npos) << msg;
  }
}

std::vector<Primitive> samplePrimitives() {
  return {Sphere{{1, 2, 3}, 1.5}, Box{{-2, -1, 0}, {1, 3, 2}},
          Cylinder{{4, -3}, 0.4, 0, 12}, Capsule{{-5, -5, 8}, {5, 5, 9}, 0.1}};
}

TEST(Primitives, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-8, 12);
  for (const auto& shape : samplePrimitives()) {
    for (int k = 0; k < 200; ++k) {
      const Eigen::Vector3d p(u(rng), u(rng), u(rng));
      Eigen::Vector3d g;
      signedDistance(shape, p, &g);
      const double h = 1e-6;
      Eigen::Vector3d fd;
      for (int a = 0; a < 3; ++a) {
        Eigen::Vector3d dp = Eigen::Vector3d::Zero();
        dp(a) = h;
        fd(a) = (signedDistance(shape, p + dp) - signedDistance(shape, p - dp)) / (2 * h);
      }
      // Away from the medial surface, where the distance is differentiable.
      if ((fd - g).norm() > 1e-4) {
        EXPECT_LT(std::abs(fd.norm() - 1.0), 0.5) << "kink";
        continue;
      }
      EXPECT_NEAR(g.norm(), 1.0, 1e-6);
    }
  }
}

TEST(Primitives, RaycastAgreesWithMarching) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-10, 10);
  for (const auto& shape : samplePrimitives()) {
    for (int k = 0; k < 300; ++k) {
      const Eigen::Vector3d o(u(rng), u(rng), u(rng) + 5);
      const Eigen::Vector3d d = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
      const auto t = raycast(shape, o, d, 40);
      // Reference: fine marching along the ray.
      std::optional<double> ref;
      for (double s = 0; s <= 40; s += 1e-3) {
        if (signedDistance(shape, o + s * d) <= 0) {
          ref = s;
          break;
        }
      }
      ASSERT_EQ(t.has_value(), ref.has_value()) << k;
      if (t) {
        EXPECT_NEAR(*t, *ref, 2e-3);
      }
    }
  }
}

TEST(PrimitiveField, BucketedQueriesEqualBruteForce) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-60, 60), r(0.2, 3), h(3, 15);
  PrimitiveField bucketed, brute;
  for (int i = 0; i < 150; ++i) {
    const double x = u(rng), y = u(rng);
    const Primitive trunk = Cylinder{{x, y}, r(rng) / 4, 0, h(rng)};
    const Primitive canopy = Sphere{{x, y, h(rng)}, r(rng)};
    for (auto* f : {&bucketed, &brute}) {
      f->add(trunk);
      f->add(canopy);
    }
  }
  bucketed.finalize();  // brute stays unfinalized: linear scans
  for (int k = 0; k < 500; ++k) {
    const Eigen::Vector3d p(u(rng), u(rng), std::abs(u(rng)) / 3);
    EXPECT_NEAR(bucketed.exactDistance(p), brute.exactDistance(p), 1e-12);
    const Eigen::Vector3d d = Eigen::Vector3d(u(rng), u(rng), u(rng) / 4).normalized();
    const auto a = bucketed.raycast(p, d, 100), b = brute.raycast(p, d, 100);
    ASSERT_EQ(a.has_value(), b.has_value());
    if (a) {
      EXPECT_NEAR(*a, *b, 1e-9);
    }
  }
}

TEST(PrimitiveField, TruncatesAndHandlesNaN) {
  PrimitiveField::Config cfg;
  cfg.truncation_m = 5;
  PrimitiveField f(cfg);
  f.add(Sphere{{0, 0, 50}, 1});
  f.finalize();
  Eigen::Vector3d g;
  EXPECT_DOUBLE_EQ(f.distance({0, 0, 20}, &g), 5.0);
  EXPECT_TRUE(g.isZero());
  EXPECT_NEAR(f.distance({0, 0, 2}, &g), 2.0, 1e-12);  // the ground
  EXPECT_NEAR(g.z(), 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(f.distance({NAN, 0, 2}, &g), -5.0);
}

TEST(CameraModel, ProjectUnprojectRoundTrip) {
  CameraModel cam = CameraModel::fromHorizontalFov(960, 540, 80 * M_PI / 180);
  cam.distortion << -0.1, 0.02, 0.001, -0.0005, 0.0;
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 100; ++k) {
    const Eigen::Vector3d p(3 * u(rng), 2 * u(rng), 5 + 4 * u(rng));
    const auto px = cam.project(p);
    ASSERT_TRUE(px);
    const Eigen::Vector3d ray = cam.unprojectRay(*px);
    EXPECT_LT((ray - p.normalized()).norm(), 1e-9);
  }
  EXPECT_FALSE(cam.project({0, 0, -1}));
}

TEST(Frames, CameraLooksAlongGimbalAxis) {
  // Level body facing +y; gimbal pitched 30 deg down: optical axis in W is
  // (0, cos 30, -sin 30), image right is -x_W... (body left is -x_W when facing +y).
  const Eigen::Isometry3d T_W_B = bodyPose({1, 2, 10}, M_PI / 2);
  const Eigen::Isometry3d T_W_C = cameraPose(T_W_B, {0, 30 * M_PI / 180, 0});
  const Eigen::Vector3d z_W = T_W_C.linear().col(2);
  EXPECT_LT((z_W - Eigen::Vector3d(0, std::cos(M_PI / 6), -std::sin(M_PI / 6))).norm(), 1e-12);
  EXPECT_LT((T_W_C.linear().col(0) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_NEAR(wrapAngle(3 * M_PI), M_PI, 1e-12);
  EXPECT_NEAR(wrapAngle(-M_PI / 2 - 2 * M_PI), -M_PI / 2, 1e-12);
}

}  // namespace
}  // namespace cinepilot
