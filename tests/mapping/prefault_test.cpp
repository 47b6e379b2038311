// mapping.prefault (docs/mapping.md): committing the full-volume arrays up front must make
// them resident, must not change a single value or query, and the mapping stage must apply
// it exactly when the config says so.
#include <unistd.h>

#include <cstdint>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "cinepilot/mapping/distance_map.hpp"
#include "cinepilot/mapping/lazy_array.hpp"
#include "cinepilot/mapping/mapping_config.hpp"
#include "cinepilot/mapping/occupancy_grid.hpp"
#include "cinepilot/runtime/stages/mapping_stage.hpp"

namespace cm = cinepilot::mapping;
using V3i = Eigen::Vector3i;

namespace {

std::size_t pageSize() { return std::size_t(sysconf(_SC_PAGESIZE)); }

cm::GridSpec smallSpec() {
  cm::GridSpec s;
  s.origin = Eigen::Vector3d(-20, -20, -4);
  s.resolution = 1.0;
  s.size = V3i(40, 40, 16);
  return s;
}

// Random rays from a few sensor positions: hits inside the grid, some misses leaving it.
void randomScan(std::mt19937& rng, const cm::GridSpec& s, cm::OccupancyGrid& g,
                cm::VoxelChanges& c) {
  std::uniform_real_distribution<double> u(0.1, 0.9);
  const Eigen::Vector3d extent = s.size.cast<double>() * s.resolution;
  const Eigen::Vector3d sensor =
      s.origin + Eigen::Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(extent);
  for (int r = 0; r < 400; ++r) {
    const Eigen::Vector3d end =
        s.origin + Eigen::Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(extent);
    g.integrateRay(sensor, end, r % 5 != 0, c);
  }
}

}  // namespace

TEST(Prefault, CommitMakesEveryPageResidentAndKeepsTheContent) {
  const std::size_t ps = pageSize();
  cm::LazyZeroArray<std::uint32_t> a(64 * ps / sizeof(std::uint32_t));  // 64 pages
  a[5] = 7;
  a[a.size() - 1] = 9;
  // Two pages written: the rest is not committed yet (what prefault is for).
  ASSERT_LT(a.residentBytes(), 8 * ps);
  EXPECT_EQ(a.commit(), a.capacityBytes());
  EXPECT_EQ(a.residentBytes(), a.capacityBytes());
  EXPECT_EQ(a[5], 7u);
  EXPECT_EQ(a[a.size() - 1], 9u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (i != 5 && i != a.size() - 1) {
      ASSERT_EQ(a[i], 0u) << i;
    }
  }
  cm::LazyZeroArray<std::uint8_t> empty;
  EXPECT_EQ(empty.commit(), 0u);
}

TEST(Prefault, GridAndDistanceMapGiveTheSameQueriesPrefaultedOrNot) {
  const cm::GridSpec s = smallSpec();
  cm::OccupancyGrid lazy_grid(s), pf_grid(s);
  cm::DistanceMap lazy_map(s, 4.0), pf_map(s, 4.0);
  ASSERT_EQ(pf_grid.prefault(), pf_grid.voxelStorageBytes());
  ASSERT_EQ(pf_map.prefault(), pf_map.cellStorageBytes());
  // The grid reports resident pages: all of them now, a fraction for the lazy one.
  EXPECT_GE(pf_grid.memoryBytes(), pf_grid.voxelStorageBytes());
  EXPECT_LT(lazy_grid.memoryBytes(), lazy_grid.voxelStorageBytes());
  // Prefaulting writes no brick: the map's accounting (and what a copy copies) is unchanged.
  EXPECT_EQ(pf_map.memoryBytes(), lazy_map.memoryBytes());

  std::mt19937 rng_a(7), rng_b(7);
  const cm::UpdateBudget budget{20000, 0.25};
  for (int step = 0; step < 8; ++step) {
    cm::VoxelChanges ca, cb;
    randomScan(rng_a, s, lazy_grid, ca);
    randomScan(rng_b, s, pf_grid, cb);
    const Eigen::Vector3d centre(2.0 * step - 8, 0, 2);
    lazy_map.update(lazy_grid, ca, centre, budget);
    pf_map.update(pf_grid, cb, centre, budget);
    if (step == 3) pf_map.prefault();  // again, mid-flight: still no value may change
  }
  ASSERT_EQ(lazy_grid.values(), pf_grid.values());
  EXPECT_EQ(pf_map.memoryBytes(), lazy_map.memoryBytes());
  EXPECT_EQ(pf_map.version(), lazy_map.version());
  EXPECT_EQ(pf_map.pending().voxels, lazy_map.pending().voxels);
  // A prefaulted snapshot buffer assigned from the prefaulted map reads the same too.
  cm::DistanceMap pf_copy(s, 4.0);
  pf_copy.prefault();
  pf_copy = pf_map;
  std::size_t free_voxels = 0, borders = 0;
  for (int k = 0; k < s.size.z(); ++k)
    for (int j = 0; j < s.size.y(); ++j)
      for (int i = 0; i < s.size.x(); ++i) {
        const V3i v(i, j, k);
        ASSERT_EQ(lazy_map.distance(v), pf_map.distance(v)) << v.transpose();
        ASSERT_EQ(lazy_map.distance(v), pf_copy.distance(v)) << v.transpose();
        ASSERT_EQ(lazy_map.isSettled(v), pf_map.isSettled(v)) << v.transpose();
        ASSERT_EQ(lazy_map.isBorder(v), pf_map.isBorder(v)) << v.transpose();
        ASSERT_EQ(lazy_map.nearestBorder(v), pf_map.nearestBorder(v)) << v.transpose();
        free_voxels += lazy_grid.state(v) == cm::VoxelState::Free;
        borders += lazy_map.isBorder(v);
      }
  // The scans observed something, so the comparison above is not between two empty maps.
  EXPECT_GT(free_voxels, 1000u);
  EXPECT_GT(borders, 100u);
  const Eigen::Vector3d p(0.3, -1.7, 2.2);
  Eigen::Vector3d ga, gb;
  EXPECT_EQ(lazy_map.interpolate(p, &ga), pf_map.interpolate(p, &gb));
  EXPECT_EQ(ga, gb);
}

TEST(Prefault, MappingStageAppliesTheConfiguredPolicy) {
  using P = cm::MappingConfig::Prefault;
  using cinepilot::runtime::MappingStage;
  cm::MappingConfig m;
  m.grid = smallSpec();
  const cm::OccupancyGrid g(m.grid);
  const cm::DistanceMap d(m.grid, m.truncation_m);
  MappingStage::Config sc;
  const std::size_t full =
      g.voxelStorageBytes() + (1 + sc.prefault_snapshot_buffers) * d.cellStorageBytes();
  struct Case {
    P mode;
    double limit_mib;
    bool expect;
  };
  const double full_mib = double(full) / (1024.0 * 1024.0);
  for (const Case& c :
       {Case{P::kAuto, 512, true}, Case{P::kAuto, 0.5 * full_mib, false},
        Case{P::kAuto, full_mib, true}, Case{P::kOn, 0, true}, Case{P::kOff, 512, false}}) {
    m.prefault = c.mode;
    m.prefault_limit_mib = c.limit_mib;
    const MappingStage stage(m, sc);
    EXPECT_EQ(stage.counters().prefaulted, c.expect) << int(c.mode) << " " << c.limit_mib;
    EXPECT_EQ(stage.counters().prefaulted_bytes, c.expect ? full : 0u);
    EXPECT_EQ(stage.counters().snapshot_buffers, c.expect ? sc.prefault_snapshot_buffers : 0u);
    if (c.expect) {
      EXPECT_GE(stage.grid().memoryBytes(), g.voxelStorageBytes());
    }
  }
  // A stage that does not publish makes no snapshot buffers.
  sc.publish = false;
  m.prefault = P::kOn;
  const MappingStage quiet(m, sc);
  EXPECT_EQ(quiet.counters().snapshot_buffers, 0u);
  EXPECT_EQ(quiet.counters().prefaulted_bytes, g.voxelStorageBytes() + d.cellStorageBytes());
}

TEST(Prefault, ConfigKeysAreReadAndChecked) {
  EXPECT_EQ(cm::mappingConfigFromYamlString("mapping: {prefault: off}").prefault,
            cm::MappingConfig::Prefault::kOff);
  EXPECT_EQ(cm::mappingConfigFromYamlString("mapping: {prefault: on}").prefault,
            cm::MappingConfig::Prefault::kOn);
  EXPECT_EQ(cm::MappingConfig{}.prefault, cm::MappingConfig::Prefault::kAuto);
  EXPECT_EQ(cm::mappingConfigFromYamlString("mapping: {prefault_limit_mib: 64}").prefault_limit_mib,
            64.0);
  EXPECT_THROW(cm::mappingConfigFromYamlString("mapping: {prefault: sometimes}"),
               std::invalid_argument);
  EXPECT_THROW(cm::mappingConfigFromYamlString("mapping: {prefault_limit_mib: -1}"),
               std::invalid_argument);
}

TEST(Prefault, FixedSnapshotPoolSkipsAPublishRatherThanCopying) {
  cm::MappingConfig m;
  m.grid = smallSpec();
  m.prefault = cm::MappingConfig::Prefault::kOn;
  cinepilot::runtime::MappingStage::Config sc;
  sc.publish_period_s = 0.1;
  cinepilot::runtime::MappingStage stage(m, sc);
  ASSERT_EQ(stage.counters().snapshot_buffers, sc.prefault_snapshot_buffers);
  cinepilot::PoseBuffer poses;
  cinepilot::VehicleState s;
  for (int i = 0; i <= 400; ++i) {
    s.timestamp = s.timestamp_sample = 0.01 * i;
    poses.insert(s);
  }
  cinepilot::LidarScan scan;
  for (int y = -20; y <= 20; ++y) {
    scan.points_L.emplace_back(6.0f, 0.25f * y, 0.0f);
    scan.is_hit.push_back(1);
  }
  // A reader that never lets go: every buffer ends up held, then publishes are skipped (and
  // no buffer is added); once one is released, the next scan publishes into it.
  std::vector<std::shared_ptr<const cinepilot::MapSnapshot>> held;
  std::size_t published = 0;
  for (int k = 0; k < 8; ++k) {
    scan.timestamp = scan.timestamp_sample = 0.5 + 0.1 * k;
    auto out = stage.step(scan, poses);
    ASSERT_TRUE(out.record.registered);
    if (out.snapshot) {
      ++published;
      held.push_back(out.snapshot);
    }
  }
  EXPECT_EQ(published, sc.prefault_snapshot_buffers);
  EXPECT_EQ(stage.counters().publish_skipped, 8 - sc.prefault_snapshot_buffers);
  EXPECT_EQ(stage.counters().snapshot_buffers, sc.prefault_snapshot_buffers);
  held.erase(held.begin());
  scan.timestamp = scan.timestamp_sample = 1.4;
  const auto out = stage.step(scan, poses);
  ASSERT_TRUE(out.snapshot);
  EXPECT_EQ(stage.counters().snapshot_buffers, sc.prefault_snapshot_buffers);
  // The recycled buffer (the first snapshot's) now holds the live map, wall included.
  for (const double x : {2.0, 4.0, 5.5, 6.0, 7.0}) {
    const Eigen::Vector3d p(x, 0.3, -0.15);
    EXPECT_EQ(out.snapshot->field->distance(p), stage.distanceMap().interpolate(p)) << x;
  }
  EXPECT_TRUE(stage.distanceMap().isBorder(*m.grid.voxelAt(Eigen::Vector3d(6.0, 0.3, -0.15))));
}
