#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "cinepilot/mapping/occupancy_grid.hpp"

namespace cm = cinepilot::mapping;
using cm::VoxelState;
using V3i = Eigen::Vector3i;

namespace {

cm::GridSpec smallSpec(int n = 24) {
  cm::GridSpec s;
  s.origin = Eigen::Vector3d::Zero();
  s.resolution = 1.0;
  s.size = V3i::Constant(n);
  return s;
}

using Key = std::tuple<int, int, int>;
Key key(const V3i& v) { return {v.x(), v.y(), v.z()}; }
std::multiset<Key> bag(const std::vector<V3i>& vs) {
  std::multiset<Key> b;
  for (const auto& v : vs) b.insert(key(v));
  return b;
}
std::set<Key> uniq(const std::vector<V3i>& vs) {
  std::set<Key> b;
  for (const auto& v : vs) b.insert(key(v));
  return b;
}

// Voxels whose closed cube the segment a-b crosses with positive length (brute force).
std::set<Key> bruteTraversal(const cm::GridSpec& spec, const Eigen::Vector3d& a,
                             const Eigen::Vector3d& b) {
  std::set<Key> out;
  const Eigen::Vector3d d = b - a;
  for (int k = 0; k < spec.size.z(); ++k)
    for (int j = 0; j < spec.size.y(); ++j)
      for (int i = 0; i < spec.size.x(); ++i) {
        const Eigen::Vector3d lo = spec.origin + Eigen::Vector3d(i, j, k) * spec.resolution;
        const Eigen::Vector3d hi = lo + Eigen::Vector3d::Constant(spec.resolution);
        double t0 = 0, t1 = 1;
        bool ok = true;
        for (int ax = 0; ax < 3 && ok; ++ax) {
          if (d[ax] == 0) {
            ok = a[ax] >= lo[ax] && a[ax] < hi[ax];
            continue;
          }
          double ta = (lo[ax] - a[ax]) / d[ax], tb = (hi[ax] - a[ax]) / d[ax];
          if (ta > tb) std::swap(ta, tb);
          t0 = std::max(t0, ta);
          t1 = std::min(t1, tb);
        }
        if (ok && t1 - t0 > 1e-9) out.insert({i, j, k});
      }
  return out;
}

}  // namespace

TEST(GridSpec, ConversionsAndChecks) {
  cm::GridSpec s = smallSpec();
  s.origin = Eigen::Vector3d(-12, -12, -2);
  s.resolution = 0.5;
  EXPECT_EQ(s.numVoxels(), 24u * 24u * 24u);
  EXPECT_TRUE(s.validate().empty());
  const V3i v(3, 4, 5);
  EXPECT_TRUE(s.centre(v).isApprox(Eigen::Vector3d(-12 + 1.75, -12 + 2.25, -2 + 2.75)));
  ASSERT_TRUE(s.voxelAt(s.centre(v)).has_value());
  EXPECT_EQ(*s.voxelAt(s.centre(v)), v);
  EXPECT_EQ(s.voxelOfIndex(s.indexUnchecked(v)), v);
  EXPECT_FALSE(s.voxelAt(Eigen::Vector3d(-12.01, 0, 0)).has_value());
  EXPECT_FALSE(s.voxelAt(s.maxCorner()).has_value());  // max face is outside (half-open)
  EXPECT_FALSE(s.voxelAt(Eigen::Vector3d(NAN, 0, 0)).has_value());
  EXPECT_FALSE(s.voxelAt(Eigen::Vector3d(1e300, 0, 0)).has_value());
  EXPECT_FALSE(s.index(V3i(24, 0, 0)).has_value());
  EXPECT_FALSE(s.centreChecked(V3i(-1, 0, 0)).has_value());
  cm::GridSpec bad = s;
  bad.resolution = 0;
  EXPECT_NE(bad.validate().find("resolution"), std::string::npos);
  bad = s;
  bad.size.y() = 0;
  EXPECT_NE(bad.validate().find("size[1]"), std::string::npos);
  EXPECT_THROW(cm::OccupancyGrid{bad}, std::invalid_argument);
}

TEST(OccupancyGrid, StartsUnknown) {
  cm::OccupancyGrid g(smallSpec());
  EXPECT_EQ(g.value(V3i(3, 3, 3)), 127);
  EXPECT_EQ(g.state(V3i(3, 3, 3)), VoxelState::Unknown);
  EXPECT_FALSE(g.isBorder(V3i(3, 3, 3)));
  EXPECT_EQ(g.state(V3i(-1, 3, 3)), VoxelState::Unknown);
  EXPECT_EQ(g.value(V3i(99, 3, 3)), 127);
}

TEST(OccupancyGrid, SingleHitChangeListsExactlyAsDefined) {
  cm::OccupancyGrid g(smallSpec());
  cm::VoxelChanges c;
  g.integrateRay({2.5, 2.5, 2.5}, {10.5, 2.5, 2.5}, true, c);
  std::vector<V3i> free, border;
  for (int x = 2; x <= 9; ++x) {
    free.emplace_back(x, 2, 2);
    if (x == 2) border.emplace_back(1, 2, 2);
    border.emplace_back(x + 1, 2, 2);  // still unknown when x is freed (incl. the endpoint)
    border.emplace_back(x, 1, 2);
    border.emplace_back(x, 3, 2);
    border.emplace_back(x, 2, 1);
    border.emplace_back(x, 2, 3);
  }
  border.emplace_back(10, 2, 2);  // the hit became Occupied
  EXPECT_EQ(c.became_free, free);  // in ray order
  EXPECT_EQ(bag(c.became_border), bag(border));
  EXPECT_TRUE(c.stopped_border.empty());
  EXPECT_TRUE(c.left_free.empty());
  EXPECT_EQ(g.value(V3i(10, 2, 2)), 127 + 60);
  EXPECT_EQ(g.state(V3i(10, 2, 2)), VoxelState::Occupied);
  for (int x = 2; x <= 9; ++x) EXPECT_EQ(g.value(V3i(x, 2, 2)), 107);
  EXPECT_EQ(g.value(V3i(11, 2, 2)), 127);
  EXPECT_EQ(g.value(V3i(1, 2, 2)), 127);
  EXPECT_EQ(c.rays_integrated, 1u);
  EXPECT_EQ(c.voxels_traversed, 9u);
  EXPECT_TRUE(g.isBorder(V3i(10, 2, 2)));
  EXPECT_TRUE(g.isBorder(V3i(5, 3, 2)));
  EXPECT_FALSE(g.isBorder(V3i(5, 2, 2)));
  EXPECT_FALSE(g.isBorder(V3i(5, 4, 2)));
}

TEST(OccupancyGrid, SingleMissLeavesEndpoint) {
  cm::OccupancyGrid g(smallSpec());
  cm::VoxelChanges c;
  g.integrateRay({2.5, 2.5, 2.5}, {10.5, 2.5, 2.5}, false, c);
  EXPECT_EQ(c.became_free.size(), 8u);
  EXPECT_EQ(g.value(V3i(10, 2, 2)), 127);
  // Border candidates are unknown now, or were unknown when listed and freed later on the ray.
  const auto freed = uniq(c.became_free);
  for (const auto& v : c.became_border) {
    EXPECT_TRUE(g.state(v) == VoxelState::Unknown || freed.count(key(v)) == 1);
  }
}

TEST(OccupancyGrid, SensorAndEndpointInOneVoxel) {
  cm::OccupancyGrid g(smallSpec());
  cm::VoxelChanges c;
  g.integrateRay({2.2, 2.5, 2.5}, {2.8, 2.5, 2.5}, true, c);
  EXPECT_TRUE(c.became_free.empty());
  EXPECT_EQ(c.became_border, std::vector<V3i>{V3i(2, 2, 2)});
  EXPECT_EQ(g.state(V3i(2, 2, 2)), VoxelState::Occupied);
}

TEST(OccupancyGrid, RayThroughPreviouslyOccupiedVoxelClearsItStepByStep) {
  cm::OccupancyGrid g(smallSpec());
  cm::VoxelChanges c;
  g.integrateRay({2.5, 2.5, 2.5}, {6.5, 2.5, 2.5}, true, c);
  const V3i occ(6, 2, 2);
  ASSERT_EQ(g.value(occ), 187);
  // 187 -> 167 -> 147 (still occupied) -> 127 (unknown: stopped border) -> 107 (free).
  const int expected_values[] = {167, 147, 127, 107, 87};
  for (int pass = 0; pass < 5; ++pass) {
    c.clear();
    g.integrateRay({2.5, 2.5, 2.5}, {12.5, 2.5, 2.5}, false, c);
    EXPECT_EQ(g.value(occ), expected_values[pass]) << pass;
    const auto sb = uniq(c.stopped_border);
    const auto bf = uniq(c.became_free);
    EXPECT_EQ(sb.count(key(occ)), pass == 2 ? 1u : 0u) << pass;
    EXPECT_EQ(bf.count(key(occ)), pass == 3 ? 1u : 0u) << pass;
    if (pass == 3) {
      // Unknown face neighbours of the freed voxel are border candidates; (7,2,2) was freed on
      // the first pass so it is not one of them.
      std::vector<V3i> expect_nb{V3i(6, 1, 2), V3i(6, 3, 2), V3i(6, 2, 1), V3i(6, 2, 3)};
      for (const auto& v : expect_nb) EXPECT_EQ(uniq(c.became_border).count(key(v)), 1u);
      EXPECT_EQ(uniq(c.became_border).count(key(V3i(7, 2, 2))), 0u);
    }
  }
  EXPECT_FALSE(g.isBorder(occ));
}

TEST(OccupancyGrid, HitOnFreeVoxelIsLeftFree) {
  cm::OccupancyGrid g(smallSpec());
  cm::VoxelChanges c;
  g.integrateRay({2.5, 2.5, 2.5}, {12.5, 2.5, 2.5}, false, c);  // (6,2,2) -> 107 free
  c.clear();
  g.integrateRay({2.5, 2.5, 2.5}, {6.5, 2.5, 2.5}, true, c);  // 107 + 60 = 167 occupied
  EXPECT_EQ(c.left_free, std::vector<V3i>{V3i(6, 2, 2)});
  EXPECT_EQ(uniq(c.became_border).count(key(V3i(6, 2, 2))), 1u);
  EXPECT_EQ(g.state(V3i(6, 2, 2)), VoxelState::Occupied);
}

TEST(OccupancyGrid, Saturation) {
  cm::OccupancyGrid g(smallSpec());
  cm::VoxelChanges c;
  for (int n = 0; n < 10; ++n) g.integrateRay({2.5, 2.5, 2.5}, {6.5, 2.5, 2.5}, true, c);
  EXPECT_EQ(g.value(V3i(6, 2, 2)), 255);
  EXPECT_EQ(g.value(V3i(4, 2, 2)), 0);
}

TEST(OccupancyGrid, RaysLeavingTheGridAreClipped) {
  cm::OccupancyGrid g(smallSpec());
  cm::VoxelChanges c;
  g.integrateRay({2.5, 2.5, 2.5}, {40.5, 2.5, 2.5}, true, c);  // ends outside: no endpoint
  EXPECT_EQ(c.became_free.size(), 22u);                       // x = 2 .. 23
  EXPECT_EQ(g.state(V3i(23, 2, 2)), VoxelState::Free);
  EXPECT_EQ(c.rays_integrated, 1u);

  c.clear();
  g.integrateRay({-5.0, 7.5, 7.5}, {5.5, 7.5, 7.5}, true, c);  // starts outside
  EXPECT_EQ(c.became_free.size(), 5u);                          // x = 0 .. 4
  EXPECT_EQ(g.state(V3i(0, 7, 7)), VoxelState::Free);
  EXPECT_EQ(g.state(V3i(5, 7, 7)), VoxelState::Occupied);

  c.clear();
  g.integrateRay({7.5, -10.0, 9.5}, {7.5, 50.0, 9.5}, true, c);  // crosses the whole grid
  EXPECT_EQ(c.became_free.size(), 24u);

  c.clear();
  g.integrateRay({-5.0, -5.0, -5.0}, {-1.0, 30.0, 3.0}, true, c);  // misses the grid
  EXPECT_EQ(c.rays_outside, 1u);
  EXPECT_TRUE(c.empty());

  c.clear();  // parallel to an axis, outside on that axis
  g.integrateRay({3.5, 3.5, 30.0}, {10.5, 3.5, 30.0}, true, c);
  EXPECT_EQ(c.rays_outside, 1u);
  EXPECT_TRUE(c.empty());

  c.clear();  // huge coordinates must not overflow
  g.integrateRay({12.3, 12.1, 12.2}, {1e12, -3e11, 5e11}, false, c);
  EXPECT_EQ(c.rays_integrated, 1u);
}

TEST(OccupancyGrid, NonFiniteAndZeroLengthRaysAreSkippedAndCounted) {
  cm::OccupancyGrid g(smallSpec());
  cm::VoxelChanges c;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  g.integrateRay({nan, 2, 2}, {5, 5, 5}, true, c);
  g.integrateRay({2, 2, 2}, {5, inf, 5}, true, c);
  g.integrateRay({2, 2, 2}, {-inf, 5, 5}, false, c);
  EXPECT_EQ(c.rays_nonfinite, 3u);
  g.integrateRay({2.5, 2.5, 2.5}, {2.5, 2.5, 2.5}, true, c);
  EXPECT_EQ(c.rays_zero_length, 1u);
  EXPECT_TRUE(c.empty());
  EXPECT_EQ(c.rays_integrated, 0u);
  for (std::uint8_t v : g.values()) ASSERT_EQ(v, 127);
}

TEST(OccupancyGrid, TraversalMatchesBruteForce) {
  const cm::GridSpec spec = [] {
    cm::GridSpec s = smallSpec(12);
    s.origin = Eigen::Vector3d(-3, -3, -3);
    s.resolution = 0.5;
    return s;
  }();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-5, 5);
  for (int trial = 0; trial < 300; ++trial) {
    cm::OccupancyGrid g(spec);
    cm::VoxelChanges c;
    const Eigen::Vector3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
    g.integrateRay(a, b, false, c);
    std::set<Key> expected = bruteTraversal(spec, a, b);
    if (const auto ev = spec.voxelAt(b)) expected.erase(key(*ev));  // endpoint untouched
    EXPECT_EQ(uniq(c.became_free), expected) << "trial " << trial;
    EXPECT_EQ(c.became_free.size(), expected.size()) << "each voxel visited once";
  }
}

TEST(OccupancyGrid, ChangeListsCoverEveryBorderChange) {
  // Random rays on a random grid: the lists match the per-voxel before/after states exactly,
  // and every voxel whose border status flipped is named (or is next to a left_free voxel).
  const cm::GridSpec spec = smallSpec(16);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-2, 18);
  std::uniform_int_distribution<int> val(0, 255);
  cm::OccupancyGrid g(spec);
  cm::VoxelChanges scratch;
  for (int k = 0; k < 16; ++k)
    for (int j = 0; j < 16; ++j)
      for (int i = 0; i < 16; ++i) g.setValue(V3i(i, j, k), std::uint8_t(val(rng)), scratch);
  for (int trial = 0; trial < 400; ++trial) {
    std::vector<std::uint8_t> before(spec.numVoxels());
    for (std::size_t n = 0; n < before.size(); ++n) before[n] = g.value(spec.voxelOfIndex(n));
    std::vector<bool> border_before(before.size());
    for (std::size_t n = 0; n < before.size(); ++n) border_before[n] = g.isBorderAtIndex(n);
    cm::VoxelChanges c;
    g.integrateRay({u(rng), u(rng), u(rng)}, {u(rng), u(rng), u(rng)}, trial % 3 != 0, c);
    std::set<Key> free_exp, occ_exp, stop_exp, left_exp;
    for (std::size_t n = 0; n < before.size(); ++n) {
      const auto s0 = g.stateOfValue(before[n]), s1 = g.stateAtIndex(n);
      const Key kk = key(spec.voxelOfIndex(n));
      if (s0 != VoxelState::Free && s1 == VoxelState::Free) free_exp.insert(kk);
      if (s0 != VoxelState::Occupied && s1 == VoxelState::Occupied) occ_exp.insert(kk);
      if (s0 == VoxelState::Occupied && s1 != VoxelState::Occupied) stop_exp.insert(kk);
      if (s0 == VoxelState::Free && s1 != VoxelState::Free) left_exp.insert(kk);
    }
    EXPECT_EQ(uniq(c.became_free), free_exp);
    EXPECT_EQ(c.became_free.size(), free_exp.size());
    EXPECT_EQ(uniq(c.stopped_border), stop_exp);
    EXPECT_EQ(uniq(c.left_free), left_exp);
    // became_border = newly occupied + face neighbours of newly freed voxels that were unknown
    // at that moment (before or after the ray, depending on the traversal order).
    std::set<Key> border_list = uniq(c.became_border);
    for (const Key& kk : occ_exp) EXPECT_EQ(border_list.count(kk), 1u);
    for (const Key& kk : border_list) {
      const V3i v(std::get<0>(kk), std::get<1>(kk), std::get<2>(kk));
      if (occ_exp.count(kk)) continue;
      bool next_to_freed = false;
      for (int a = 0; a < 3; ++a)
        for (int s = -1; s <= 1; s += 2) {
          V3i n = v;
          n[a] += s;
          next_to_freed = next_to_freed || free_exp.count(key(n));
        }
      EXPECT_TRUE(next_to_freed);
      const std::size_t idx = spec.indexUnchecked(v);
      EXPECT_TRUE(g.stateOfValue(before[idx]) == VoxelState::Unknown ||
                  g.stateAtIndex(idx) == VoxelState::Unknown);
    }
    std::set<Key> covered = uniq(c.became_free);
    for (const auto& v : c.became_border) covered.insert(key(v));
    for (const auto& v : c.stopped_border) covered.insert(key(v));
    for (const auto& v : c.left_free) {
      covered.insert(key(v));
      for (int a = 0; a < 3; ++a)
        for (int s = -1; s <= 1; s += 2) {
          V3i n = v;
          n[a] += s;
          covered.insert(key(n));
        }
    }
    for (std::size_t n = 0; n < before.size(); ++n) {
      if (g.isBorderAtIndex(n) != border_before[n]) {
        EXPECT_EQ(covered.count(key(spec.voxelOfIndex(n))), 1u) << "trial " << trial;
      }
    }
  }
}

TEST(OccupancyGrid, IntegrateScanUsesVehiclePoseAndMount) {
  cm::OccupancyGrid g(smallSpec());
  Eigen::Isometry3d T_W_B = Eigen::Isometry3d::Identity();
  T_W_B.translation() = Eigen::Vector3d(10.5, 10.5, 12.0);
  T_W_B.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Eigen::Isometry3d T_B_L = Eigen::Isometry3d::Identity();
  T_B_L.translation() = Eigen::Vector3d(0, 0, -1.0);
  const Eigen::Isometry3d T_W_L = cm::OccupancyGrid::lidarPose(T_W_B, T_B_L);
  EXPECT_TRUE(T_W_L.translation().isApprox(Eigen::Vector3d(10.5, 10.5, 11.0)));

  cinepilot::LidarScan scan;
  scan.points_L = {Eigen::Vector3f(5, 0, 0), Eigen::Vector3f(0, 3, 0),
                   Eigen::Vector3f(NAN, 0, 0), Eigen::Vector3f(0, 0, -6)};
  scan.is_hit = {1, 0, 1};  // the last point has no flag: a hit
  cm::VoxelChanges c;
  g.integrateScan(scan, T_W_L, c);
  EXPECT_EQ(c.rays_nonfinite, 1u);
  EXPECT_EQ(c.rays_integrated, 3u);
  // x_L forward = +y_W after the 90 deg yaw: hit at (10.5, 15.5, 11).
  EXPECT_EQ(g.state(V3i(10, 15, 11)), VoxelState::Occupied);
  EXPECT_EQ(g.state(V3i(10, 14, 11)), VoxelState::Free);
  // y_L = -x_W: a miss towards (7.5, 10.5, 11): endpoint untouched.
  EXPECT_EQ(g.state(V3i(7, 10, 11)), VoxelState::Unknown);
  EXPECT_EQ(g.state(V3i(8, 10, 11)), VoxelState::Free);
  EXPECT_EQ(g.state(V3i(10, 10, 5)), VoxelState::Occupied);

  cm::VoxelChanges c2;
  Eigen::Isometry3d bad = T_W_L;
  bad.translation().x() = NAN;
  g.integrateScan(scan, bad, c2);
  EXPECT_EQ(c2.rays_nonfinite, 4u);
  EXPECT_TRUE(c2.empty());
}

TEST(OccupancyGrid, ConfigValidation) {
  cm::OccupancyGrid::Config cfg;
  EXPECT_TRUE(cfg.validate().empty());
  cfg.l_free = 0;
  EXPECT_NE(cfg.validate().find("l_free"), std::string::npos);
  cfg = {};
  cfg.free_threshold = 130;
  EXPECT_NE(cfg.validate().find("free_threshold"), std::string::npos);
  EXPECT_THROW(cm::OccupancyGrid(smallSpec(), cfg), std::invalid_argument);
  cfg = {};
  cfg.occupied_threshold = 120;
  EXPECT_NE(cfg.validate().find("occupied_threshold"), std::string::npos);
}
