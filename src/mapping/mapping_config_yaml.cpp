// The field list of MappingConfig and its YAML loader; yaml-cpp stays in this file and core's
// generic reader (both link it PRIVATE).
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include <yaml-cpp/yaml.h>

#include "cinepilot/core/config_fields.hpp"

#include "cinepilot/mapping/mapping_config.hpp"

namespace cinepilot::mapping {

const config::Fields<MappingConfig>& mappingConfigFields() {
  using config::closed;
  using config::leftOpen;
  using M = MappingConfig;
  static const config::Fields<MappingConfig> fields = [] {
    config::Fields<MappingConfig> f;
    f.section("grid", "the occupancy grid's extent (it never moves)")
        .vector(
            "grid.origin", [](M& c) -> Eigen::Vector3d& { return c.grid.origin; }, 3, "m",
            closed(-1e6, 1e6), "min corner of the grid in the world frame W")
        .number(
            "grid.resolution", [](M& c) -> double& { return c.grid.resolution; }, "m",
            closed(0.01, 10), "voxel edge")
        .vector("grid.size", [](M& c) -> Eigen::Vector3i& { return c.grid.size; }, 3, "voxels",
                closed(1, 2047),
                "voxels per axis x, y, z; the grid and distance map cost about " +
                    std::to_string(MappingConfig::kBytesPerVoxel) + " bytes per voxel, at most " +
                    std::to_string(MappingConfig::kMaxVoxels) + " voxels",
                1.0, {closed(1, 2047), closed(1, 2047), closed(1, 1023)})
        .number(
            "l_free", [](M& c) -> std::uint8_t& { return c.occupancy.l_free; }, "", closed(1, 255),
            "subtracted from a voxel a ray passes through")
        .number(
            "l_occ", [](M& c) -> std::uint8_t& { return c.occupancy.l_occ; }, "", closed(1, 255),
            "added to a voxel a ray ends in")
        .number(
            "free_threshold", [](M& c) -> std::uint8_t& { return c.occupancy.free_threshold; }, "",
            closed(0, 126), "a voxel is free at or below this value (unknown is 127)")
        .number(
            "occupied_threshold",
            [](M& c) -> std::uint8_t& { return c.occupancy.occupied_threshold; }, "",
            closed(128, 255), "a voxel is occupied at or above this value")
        .flag(
            "hit_priority_in_scan", [](M& c) -> bool& { return c.occupancy.hit_priority_in_scan; },
            "a voxel hit in a scan is not cleared by that scan's other rays")
        .number(
            "truncation_m", [](M& c) -> double& { return c.truncation_m; }, "m", leftOpen(0, 100),
            "distance map truncation; at most 127 voxels and at least the planner's and "
            "the stopping guard's reach (checked with the other sections)")
        .section("distance_budget", "per-scan work budget of the distance map update")
        .number(
            "distance_budget.max_voxels",
            [](M& c) -> std::size_t& { return c.distance_budget.max_voxels; }, "", closed(0, 1e9),
            "work units per scan (0 applies nothing)")
        .number(
            "distance_budget.backlog_share",
            [](M& c) -> double& { return c.distance_budget.backlog_share; }, "", closed(0, 1),
            "share of the budget for the oldest pending bricks")
        .choice(
            "prefault", [](M& c) -> M::Prefault& { return c.prefault; },
            std::vector<std::pair<std::string, M::Prefault>>{{"auto", M::Prefault::kAuto},
                                                             {"on", M::Prefault::kOn},
                                                             {"off", M::Prefault::kOff}},
            "commit the grid, distance map and snapshot buffers' full-volume arrays at start-up "
            "(no page faults in flight, flat resident memory); auto: when they total at most "
            "prefault_limit_mib")
        .number(
            "prefault_limit_mib", [](M& c) -> double& { return c.prefault_limit_mib; }, "MiB",
            closed(0, 1e6),
            "largest total that prefault: auto commits (default grid: 136.5 MiB at 1 m, "
            "1017.4 MiB at 0.5 m)")
        .section("lidar_mount", "the LiDAR's pose on the body, T_B_L")
        .vector(
            "lidar_mount.xyz", [](M& c) -> Eigen::Vector3d& { return c.lidar_xyz_m; }, 3, "m",
            closed(-10, 10), "translation")
        .vector(
            "lidar_mount.rpy_deg", [](M& c) -> Eigen::Vector3d& { return c.lidar_rpy_rad; }, 3,
            "deg", closed(-360, 360), "roll, pitch, yaw (R = Rz Ry Rx)", M_PI / 180.0);
    return f;
  }();
  return fields;
}

MappingConfig mappingConfigFromYaml(const YAML::Node& node) {
  MappingConfig c;
  if (!node.IsDefined() || node.IsNull()) return c;
  mappingConfigFields().read(node, "mapping", c);
  if (const std::string e = c.validate(); !e.empty()) throw std::invalid_argument(e);
  return c;
}

MappingConfig mappingConfigFromYamlString(const std::string& yaml_text) {
  YAML::Node root;
  try {
    root = config::loadYamlDocument(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(std::string("mapping config: malformed YAML: ") + e.what());
  }
  if (root.IsNull()) return MappingConfig{};
  if (!root.IsMap()) throw std::invalid_argument("mapping config: the document must be a map");
  return mappingConfigFromYaml(root["mapping"]);
}

MappingConfig loadMappingConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("mapping config: cannot read file '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return mappingConfigFromYamlString(ss.str());
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
}

}  // namespace cinepilot::mapping
