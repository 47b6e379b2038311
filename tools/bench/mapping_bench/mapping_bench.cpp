// mapping_bench: per-scan cost of the occupancy grid and the incremental signed distance map
// on a deterministic synthetic forest and a simulated Velodyne VLP-16, next to OctoMap
// (OcTree::insertPointCloud) and dynamicEDT3D (fed the same border set) on the same stream.
// Prints JSON on stdout, progress on stderr. Not a test: nothing here is asserted.
#include <sys/resource.h>
#include <unistd.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/mapping/distance_map.hpp"
#include "cinepilot/mapping/mapping_config.hpp"
#include "cinepilot/mapping/occupancy_grid.hpp"
#include "cinepilot/msg/lidar_scan.hpp"

#ifdef CINEPILOT_HAVE_OCTOMAP
#include <octomap/octomap.h>
#endif
#ifdef CINEPILOT_HAVE_DYNAMICEDT3D
#include <dynamicEDT3D/dynamicEDT3D.h>
#endif

namespace cm = cinepilot::mapping;
using Clock = std::chrono::steady_clock;

namespace {

double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// CPU time of this thread [ms]: robust to other processes on the shared machine.
double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

double peakRssMb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_maxrss) / 1024.0;  // KiB on Linux
}

nlohmann::json summary(const std::vector<double>& v) {
  if (v.empty()) return nullptr;
  std::vector<double> s = v;
  std::sort(s.begin(), s.end());
  const auto rank = [&](double q) {
    const std::size_t i = std::size_t(std::ceil(q * double(s.size()))) - 1;
    return s[std::min(i, s.size() - 1)];
  };
  double med = s.size() % 2 ? s[s.size() / 2] : 0.5 * (s[s.size() / 2 - 1] + s[s.size() / 2]);
  const std::size_t n10 = std::min<std::size_t>(10, v.size());
  return {{"median", med},
          {"p95", rank(0.95)},
          {"max", s.back()},
          {"first10_max", *std::max_element(v.begin(), v.begin() + long(n10))},
          {"first", v.front()}};
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Flat ground, ~300 trees (trunk + canopy), a few buildings and poles with wires.
cinepilot::PrimitiveField makeForest(unsigned seed) {
  cinepilot::PrimitiveField::Config cfg;
  cfg.ground_z = 0.0;
  cinepilot::PrimitiveField world(cfg);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uxy(-120, 120), ur(0.2, 0.5), uh(6, 16), uc(1.5, 3.5);
  int trees = 0;
  while (trees < 300) {
    const Eigen::Vector2d c(uxy(rng), uxy(rng));
    if (std::abs(c.y()) < 6) continue;  // keep the flight corridor clear
    const double h = uh(rng), cr = uc(rng);
    world.add(cinepilot::Cylinder{c, ur(rng), 0.0, h});
    world.add(cinepilot::Sphere{Eigen::Vector3d(c.x(), c.y(), h), cr});
    ++trees;
  }
  const Eigen::Vector3d buildings[][2] = {{{-80, 20, 0}, {-60, 40, 12}},
                                          {{10, -45, 0}, {35, -25, 18}},
                                          {{60, 15, 0}, {75, 30, 8}},
                                          {{-30, -90, 0}, {-5, -70, 25}}};
  for (const auto& b : buildings) world.add(cinepilot::Box{b[0], b[1]});
  for (int p = 0; p < 6; ++p) {  // a line of poles along y = -10 with wires between them
    const double x = -75 + 30 * p;
    world.add(cinepilot::Cylinder{Eigen::Vector2d(x, -10), 0.15, 0.0, 9.0});
    if (p > 0) {
      world.add(cinepilot::Capsule{Eigen::Vector3d(x - 30, -10, 8.8), Eigen::Vector3d(x, -10, 8.8), 0.05});
    }
  }
  world.finalize();
  return world;
}

// VLP-16: 16 beams over -15..+15 deg, 0.2 deg azimuth steps (1800 x 16 = 28,800 rays per
// revolution at 10 Hz, 288k rays/s), 100 m range; misses reported at max range.
struct Vlp16 {
  double max_range_m = 100;
  std::vector<Eigen::Vector3d> dirs_L;
  Vlp16() {
    for (int a = 0; a < 1800; ++a) {
      const double az = a * 0.2 * M_PI / 180;
      for (int b = 0; b < 16; ++b) {
        const double el = (-15.0 + 2.0 * b) * M_PI / 180;
        dirs_L.emplace_back(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      }
    }
  }
  cinepilot::LidarScan scan(const cinepilot::PrimitiveField& world, const Eigen::Isometry3d& T_W_L,
                            double t) const {
    cinepilot::LidarScan s;
    s.timestamp = s.timestamp_sample = t;
    s.points_L.reserve(dirs_L.size());
    s.is_hit.reserve(dirs_L.size());
    const Eigen::Vector3d o = T_W_L.translation();
    for (const auto& d_L : dirs_L) {
      const auto hit = world.raycast(o, T_W_L.linear() * d_L, max_range_m);
      const double r = hit ? *hit : max_range_m;
      s.points_L.push_back((d_L * r).cast<float>());
      s.is_hit.push_back(hit ? 1 : 0);
    }
    return s;
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cinepilot mapping benchmark (JSON on stdout)"};
  int scans = 200;
  bool skip_peers = false;
  std::string out_path;
  app.add_option("--scans", scans, "number of LiDAR scans (10 Hz)")->check(CLI::PositiveNumber);
  app.add_flag("--skip-peers", skip_peers, "do not run OctoMap / dynamicEDT3D");
  app.add_option("--out", out_path, "also write the JSON to this file");
  double resolution_m = 1.0;
  std::size_t budget_voxels = 0;
  double backlog_share = cm::UpdateBudget{}.backlog_share;
  app.add_option("--resolution", resolution_m, "voxel edge [m]; the volume stays 250 x 250 x 100 m")
      ->check(CLI::PositiveNumber);
  app.add_option("--budget-voxels", budget_voxels,
                 "distance-map work budget per scan (UpdateBudget::max_voxels); default "
                 "150000 at 1 m, scaled by 1 m / resolution");
  bool compact_changes_off = false;
  std::size_t reserve_changes = 0;
  app.add_option("--reserve-changes", reserve_changes,
                 "phase 1: VoxelChanges::reserve(N) at start-up (0: grow on demand)");
  app.add_flag("--full-change-lists", compact_changes_off,
               "phase 1: the grid reports the Unknown neighbours of freed voxels itself (report_unknown_neighbours = true)");
  app.add_option("--backlog-share", backlog_share, "UpdateBudget::backlog_share (0..1)");
  double truncation_m = cm::MappingConfig{}.truncation_m;
  app.add_option("--truncation", truncation_m,
                 "signed-distance truncation [m] (default 5, as mapping.truncation_m)")
      ->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);
  if (budget_voxels == 0) {
    budget_voxels = std::size_t(std::llround(150000.0 / resolution_m));
  }

  cm::MappingConfig config;  // defaults: 250 x 250 x 100 m, 5 m truncation
  config.grid.resolution = resolution_m;
  config.truncation_m = truncation_m;
  config.grid.size = Eigen::Vector3i(int(std::lround(250 / resolution_m)), int(std::lround(250 / resolution_m)),
                                     int(std::lround(100 / resolution_m)));
  if (const std::string e = config.validate(); !e.empty()) {
    std::cerr << "mapping_bench: " << e << "\n";
    return 2;
  }
  const double exact_radius_m = 30.0;  // only for the accuracy check radius
  const cinepilot::PrimitiveField world = makeForest(42);
  const Vlp16 lidar;
  const Eigen::Isometry3d T_B_L = config.T_B_L();
  // The vehicle flies 10 m above the ground along +x at 5 m/s.
  const auto poseAt = [&](int n) {
    const double t = 0.1 * n;
    return cm::OccupancyGrid::lidarPose(
        cinepilot::bodyPose(Eigen::Vector3d(-50 + 5 * t, 0.5, 10.15), 0.0), T_B_L);
  };

  // Max |error| of the map against the definition at sampled voxels within radius_m of p
  // (brute force over the border voxels within the truncation; not timed).
  const auto checkNear = [&](const cm::OccupancyGrid& grid, const cm::DistanceMap& map,
                             const Eigen::Vector3d& p, double radius_m, double sample_step_m) {
    const auto cv = config.grid.voxelAt(p);
    if (!cv) return 0.0;
    const int r = int(std::ceil(config.truncation_m / config.grid.resolution));
    const int R = int(radius_m / config.grid.resolution);
    double worst = 0;
    const int st = std::max(1, int(std::lround(sample_step_m / config.grid.resolution)));
    for (int z = -R; z <= R; z += st)
      for (int y = -R; y <= R; y += st)
        for (int x = -R; x <= R; x += st) {
          const Eigen::Vector3i v = *cv + Eigen::Vector3i(x, y, z);
          if (!config.grid.contains(v) || (config.grid.centre(v) - p).norm() > radius_m) continue;
          double best = config.truncation_m;
          for (int dz = -r; dz <= r; ++dz)
            for (int dy = -r; dy <= r; ++dy)
              for (int dx = -r; dx <= r; ++dx) {
                if (grid.isBorder(v + Eigen::Vector3i(dx, dy, dz))) {
                  best = std::min(best, std::sqrt(double(dx * dx + dy * dy + dz * dz)) *
                                            config.grid.resolution);
                }
              }
          const double ref = grid.state(v) == cm::VoxelState::Free ? best : -best;
          worst = std::max(worst, std::abs(ref - map.distance(v)));
        }
    return worst;
  };

  // Phase 1: ours as deployed (deterministic work budget, nearest-first around the vehicle).
  std::vector<double> grid_ms, dist_ms, gen_ms, grid_cpu_ms, dist_cpu_ms;
  std::vector<double> changed_voxels, border_changes, popped, pending_voxels, pending_age;
  std::vector<double> processed, exact_radius;
  cm::UpdateBudget budget;
  budget.max_voxels = budget_voxels;
  budget.backlog_share = backlog_share;
  std::size_t total_rays = 0;
  double grid_total_ms = 0;
  std::size_t mapping_bytes = 0;
  double near_max_err = 0, final_max_err = 0, snapshot_copy_ms = 0, snapshot_assign_ms = 0;
  {
    cm::OccupancyGrid grid(config.grid, config.occupancy);
    cm::DistanceMap map(config.grid, config.truncation_m);
    cm::VoxelChanges changes;
    // As deployed: the grid leaves the Unknown neighbours of freed voxels to the distance map
    // (a quarter of the list entries on the first scan).
    changes.report_unknown_neighbours = compact_changes_off;
    if (reserve_changes > 0) changes.reserve(reserve_changes);  // start-up, not timed
    for (int n = 0; n < scans; ++n) {
      const Eigen::Isometry3d T_W_L = poseAt(n);
      auto tg = Clock::now();
      const cinepilot::LidarScan scan = lidar.scan(world, T_W_L, 0.1 * n);
      gen_ms.push_back(msSince(tg));

      changes.clear();
      const double c0 = threadCpuMs();
      auto t0 = Clock::now();
      grid.integrateScan(scan, T_W_L, changes);
      grid_ms.push_back(msSince(t0));
      const double c1 = threadCpuMs();
      grid_cpu_ms.push_back(c1 - c0);
      grid_total_ms += grid_ms.back();
      total_rays += scan.points_L.size();
      auto t1 = Clock::now();
      const cm::DistanceMap::UpdateStats ust = map.update(grid, changes, T_W_L.translation(), budget);
      dist_ms.push_back(msSince(t1));
      processed.push_back(double(ust.processed));
      exact_radius.push_back(std::isfinite(ust.exact_radius_m) ? ust.exact_radius_m : 1e9);
      dist_cpu_ms.push_back(threadCpuMs() - c1);
      changed_voxels.push_back(double(changes.became_free.size() + changes.became_border.size() +
                                      changes.stopped_border.size() + changes.left_free.size()));
      const auto& st = map.lastUpdateStats();
      border_changes.push_back(double(st.borders_added + st.borders_removed));
      popped.push_back(double(st.cells_popped));
      const cm::DistanceMap::Pending pend = map.pending();
      pending_voxels.push_back(double(ust.backlog_voxels));
      pending_age.push_back(double(ust.backlog_oldest_age_updates));
      if (n < 3 || n % 25 == 0 || n == scans - 1) {
        // Within the radius the update reports as settled (capped at 30 m for the cost).
        const double r = std::min(exact_radius_m, ust.exact_radius_m);
        if (r > config.grid.resolution) {
          near_max_err = std::max(near_max_err, checkNear(grid, map, T_W_L.translation(), r, 2.0));
        }
      }
      if ((n + 1) % 20 == 0 || n < 3) {
        std::cerr << "[ours] scan " << n + 1 << "/" << scans << " grid " << grid_ms.back()
                  << " ms (cpu " << grid_cpu_ms.back() << "), distance " << dist_ms.back()
                  << " ms (cpu " << dist_cpu_ms.back() << "), border changes "
                  << border_changes.back() << ", pending " << pend.voxels << " (oldest "
                  << pend.oldest_age << " scans, nearest " << pend.nearest_m << " m), processed "
                  << ust.processed << ", settled radius " << ust.exact_radius_m << " m\n";
      }
    }
    mapping_bytes = grid.memoryBytes() + map.memoryBytes() +
                    (changes.became_free.capacity() + changes.became_border.capacity() +
                     changes.stopped_border.capacity() + changes.left_free.capacity()) *
                        sizeof(Eigen::Vector3i);
    {  // cost of a planner snapshot (copy construction), median of 5
      std::vector<double> copy_ms;
      for (int r = 0; r < 5; ++r) {
        auto tc = Clock::now();
        const cm::DistanceMap snapshot(map);
        copy_ms.push_back(msSince(tc));
        if (snapshot.version() != map.version()) std::cerr << "copy mismatch\n";
      }
      snapshot_copy_ms = median(copy_ms);
      // The runtime's pattern: assignment into a recycled buffer (no fresh pages).
      cm::DistanceMap buffer(map);
      copy_ms.clear();
      for (int r = 0; r < 5; ++r) {
        auto tc = Clock::now();
        buffer = map;
        copy_ms.push_back(msSince(tc));
      }
      snapshot_assign_ms = median(copy_ms);
    }
    map.update(grid, cm::VoxelChanges{});  // drain, then check the whole neighbourhood
    final_max_err = checkNear(grid, map, poseAt(scans - 1).translation(), 60.0, 4.0);
  }
  const double ours_peak_rss_mb = peakRssMb();

  // Phase 2: ours, exact update every scan (the fair comparison with dynamicEDT3D). Border
  // changes are streamed to a temporary file for dynamicEDT3D.
  std::FILE* border_log = std::tmpfile();
  std::vector<double> exact_ms, exact_cpu_ms;
  {
    cm::OccupancyGrid grid(config.grid, config.occupancy);
    cm::DistanceMap map(config.grid, config.truncation_m);
    std::vector<std::uint8_t> border_seen(config.grid.numVoxels(), 0);
    cm::VoxelChanges changes;
    std::vector<std::int32_t> diff;
    for (int n = 0; n < scans; ++n) {
      const Eigen::Isometry3d T_W_L = poseAt(n);
      const cinepilot::LidarScan scan = lidar.scan(world, T_W_L, 0.1 * n);
      changes.clear();
      grid.integrateScan(scan, T_W_L, changes);
      const double c1 = threadCpuMs();
      auto t1 = Clock::now();
      map.update(grid, changes);
      exact_ms.push_back(msSince(t1));
      exact_cpu_ms.push_back(threadCpuMs() - c1);
      // Border diff (not timed): +(index+1) added, -(index+1) removed.
      diff.clear();
      const auto consider = [&](const Eigen::Vector3i& v) {
        const auto idx = config.grid.index(v);
        if (!idx) return;
        const bool b = grid.isBorderAtIndex(*idx);
        if (b != bool(border_seen[*idx])) {
          border_seen[*idx] = b;
          diff.push_back(b ? std::int32_t(*idx + 1) : -std::int32_t(*idx + 1));
        }
      };
      for (const auto& v : changes.became_free) consider(v);
      for (const auto& v : changes.became_border) consider(v);
      for (const auto& v : changes.stopped_border) consider(v);
      for (const auto& v : changes.left_free) {
        consider(v);
        for (int a = 0; a < 3; ++a)
          for (int s = -1; s <= 1; s += 2) {
            Eigen::Vector3i nb = v;
            nb[a] += s;
            consider(nb);
          }
      }
      const std::uint64_t count = diff.size();
      std::fwrite(&count, sizeof(count), 1, border_log);
      if (count) std::fwrite(diff.data(), sizeof(std::int32_t), diff.size(), border_log);
      if ((n + 1) % 20 == 0 || n == 0) {
        std::cerr << "[ours exact] scan " << n + 1 << "/" << scans << " distance "
                  << exact_ms.back() << " ms (cpu " << exact_cpu_ms.back() << ")\n";
      }
    }
  }

  const auto maxOf = [](const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); };
  nlohmann::json j;
  j["grid_ms"] = summary(grid_ms);
  j["distance_ms"] = summary(dist_ms);
  j["distance_exact_ms"] = summary(exact_ms);
  j["grid_cpu_ms"] = summary(grid_cpu_ms);
  j["distance_cpu_ms"] = summary(dist_cpu_ms);
  j["distance_exact_cpu_ms"] = summary(exact_cpu_ms);
  j["rays_per_s"] = double(total_rays) / (grid_total_ms / 1000.0);
  j["peak_rss_mb"] = ours_peak_rss_mb;
  j["mapping_memory_mb"] = double(mapping_bytes) / (1024.0 * 1024.0);
  j["snapshot_copy_ms"] = snapshot_copy_ms;
  j["snapshot_assign_ms"] = snapshot_assign_ms;
  j["changed_voxels_per_scan"] = {{"median", median(changed_voxels)}, {"max", maxOf(changed_voxels)},
                                  {"first", changed_voxels.front()}};
  j["border_changes_per_scan"] = {{"median", median(border_changes)}, {"max", maxOf(border_changes)},
                                  {"first", border_changes.front()}};
  j["wavefront_pops_per_scan"] = {{"median", median(popped)}, {"max", maxOf(popped)}};
  const auto minOf = [](const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); };
  j["resolution_m"] = config.grid.resolution;
  j["report_unknown_neighbours"] = compact_changes_off;
  j["grid_size"] = {config.grid.size.x(), config.grid.size.y(), config.grid.size.z()};
  j["truncation_m"] = config.truncation_m;
  j["discretisation_error_bound_m"] = cm::discretisationErrorBound_m(config.grid.resolution);
  j["grid_ms_max"] = maxOf(grid_ms);
  j["distance_ms_max"] = maxOf(dist_ms);
  j["budget"] = {{"max_voxels", budget.max_voxels},
                 {"backlog_share", budget.backlog_share},
                 {"processed_median", median(processed)},
                 {"processed_max", maxOf(processed)},
                 {"backlog_voxels_max", maxOf(pending_voxels)},
                 {"backlog_voxels_median", median(pending_voxels)},
                 {"backlog_voxels_last", pending_voxels.back()},
                 {"backlog_oldest_age_scans_max", maxOf(pending_age)},
                 {"backlog_oldest_age_scans_last", pending_age.back()},
                 {"exact_radius_m_min", minOf(exact_radius)},
                 {"exact_radius_m_median", median(exact_radius)},
                 {"check_max_err_within_settled_radius_m", near_max_err},
                 {"check_max_err_after_drain_60m_m", final_max_err}};
  j["scan_generation_ms"] = summary(gen_ms);
  j["scans"] = scans;
  j["rays_per_scan"] = lidar.dirs_L.size();
  j["octomap_ms"] = nullptr;
  j["dynamicedt3d_ms"] = nullptr;
  j["speedup_grid_vs_octomap"] = nullptr;
  j["speedup_distance_vs_dynamicedt3d"] = nullptr;

#ifdef CINEPILOT_HAVE_OCTOMAP
  if (!skip_peers) {
    std::vector<double> octo_ms;
    octomap::OcTree tree(config.grid.resolution);
    for (int n = 0; n < scans; ++n) {
      const Eigen::Isometry3d T_W_L = poseAt(n);
      const cinepilot::LidarScan scan = lidar.scan(world, T_W_L, 0.1 * n);
      octomap::Pointcloud cloud;
      cloud.reserve(scan.points_L.size());
      for (const auto& p_L : scan.points_L) {
        const Eigen::Vector3d p = T_W_L * p_L.cast<double>();
        cloud.push_back(float(p.x()), float(p.y()), float(p.z()));
      }
      const Eigen::Vector3d o = T_W_L.translation();
      auto t0 = Clock::now();
      // Misses sit at max range: a slightly shorter maxrange makes OctoMap free them only.
      tree.insertPointCloud(cloud, octomap::point3d(float(o.x()), float(o.y()), float(o.z())),
                            lidar.max_range_m - 1e-3);
      octo_ms.push_back(msSince(t0));
      if ((n + 1) % 20 == 0 || n == 0) {
        std::cerr << "[octomap] scan " << n + 1 << "/" << scans << " " << octo_ms.back() << " ms\n";
      }
    }
    j["octomap_ms"] = summary(octo_ms);
    j["speedup_grid_vs_octomap"] = median(octo_ms) / median(grid_ms);
  }
#endif

#ifdef CINEPILOT_HAVE_DYNAMICEDT3D
  if (!skip_peers) {
    std::vector<double> edt_ms;
    const int max_sq = int(std::floor(std::pow(config.truncation_m / config.grid.resolution, 2) + 1e-9));
    DynamicEDT3D edt(max_sq);
    edt.initializeEmpty(config.grid.size.x(), config.grid.size.y(), config.grid.size.z(), true);
    std::rewind(border_log);
    std::vector<std::int32_t> diff;
    for (int n = 0; n < scans; ++n) {
      std::uint64_t count = 0;
      if (std::fread(&count, sizeof(count), 1, border_log) != 1) break;
      diff.resize(count);
      if (count && std::fread(diff.data(), sizeof(std::int32_t), count, border_log) != count) break;
      auto t0 = Clock::now();
      for (const std::int32_t e : diff) {
        const Eigen::Vector3i v = config.grid.voxelOfIndex(std::size_t(std::abs(e) - 1));
        if (e > 0) {
          edt.occupyCell(v.x(), v.y(), v.z());
        } else {
          edt.clearCell(v.x(), v.y(), v.z());
        }
      }
      edt.update(true);
      edt_ms.push_back(msSince(t0));
      if ((n + 1) % 20 == 0 || n == 0) {
        std::cerr << "[dynamicEDT3D] scan " << n + 1 << "/" << scans << " " << edt_ms.back() << " ms\n";
      }
    }
    j["dynamicedt3d_ms"] = summary(edt_ms);
    // Exact vs exact on the same border changes; the budgeted ratio is reported separately.
    j["speedup_distance_vs_dynamicedt3d"] = median(edt_ms) / median(exact_ms);
    j["speedup_budgeted_distance_vs_dynamicedt3d"] = median(edt_ms) / median(dist_ms);
  }
#endif
  std::fclose(border_log);
  j["peak_rss_total_mb"] = peakRssMb();

  const std::string text = j.dump(2);
  std::cout << text << std::endl;
  if (!out_path.empty()) {
    // Atomic: a reader never sees a half-written file; any failure is an error exit.
    const std::string tmp = out_path + ".tmp." + std::to_string(::getpid());
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    bool ok = f != nullptr;
    if (ok) ok = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fputc('\n', f) != EOF;
    if (f != nullptr) ok = (std::fflush(f) == 0) && (::fsync(::fileno(f)) == 0) && ok;
    if (f != nullptr) ok = (std::fclose(f) == 0) && ok;
    if (ok) ok = std::rename(tmp.c_str(), out_path.c_str()) == 0;
    if (!ok) {
      std::perror(("mapping_bench: cannot write " + out_path).c_str());
      std::remove(tmp.c_str());
      return 1;
    }
  }
  return 0;
}
