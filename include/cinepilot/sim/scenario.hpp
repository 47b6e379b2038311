#pragma once
/// @file
/// Scenario files (docs/design.md section 7): plain structs and a strict YAML loader. Every unknown
/// key, wrong type and out-of-range value is a `std::invalid_argument` whose message starts
/// with the key path, e.g. `world.obstacles[2].radius: must be > 0`. Degrees in the file
/// (`*_deg`) are radians in the structs.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "cinepilot/core/config_fields.hpp"
#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/core/types.hpp"

namespace cinepilot::sim {

/// `world.random_trees`: `count` trees, each a trunk cylinder from the ground plus a canopy
/// sphere, drawn uniformly in `region` (xy) from the world seed. Ranges are [min, max].
struct RandomTreesSpec {
  int count = 0;
  Eigen::Vector4d region = Eigen::Vector4d(-50, -50, 50, 50);  ///< [m] xmin, ymin, xmax, ymax
  Eigen::Vector2d trunk_radius_m = Eigen::Vector2d(0.2, 0.5);
  Eigen::Vector2d height_m = Eigen::Vector2d(6, 18);  ///< trunk top above ground
  Eigen::Vector2d canopy_radius_m = Eigen::Vector2d(1.5, 4);
  /// [m] minimum distance from any tree surface to the actor's path corridor and to the
  /// drone's start (docs/design.md: at least 3 m). Key `clearance`.
  double clearance_m = 3.0;
};

/// One explicit obstacle of `world.obstacles`; `kind` tells the renderer how to colour it.
enum class ObstacleKind { kBox, kCylinder, kSphere, kWire };
struct ObstacleSpec {
  ObstacleKind kind = ObstacleKind::kBox;
  Primitive shape;
};

struct WorldSpec {
  Eigen::Vector3d size_m = Eigen::Vector3d(250, 250, 100);
  Eigen::Vector3d origin_m = Eigen::Vector3d(-125, -125, 0);  ///< min corner
  std::uint64_t seed = 7;
  std::vector<ObstacleSpec> obstacles;
  std::optional<RandomTreesSpec> random_trees;
};

enum class ActorKind { kPerson, kBicycle, kCar };
/// "person", "bicycle", "car".
const char* actorKindName(ActorKind kind);

struct ActorSpec {
  ActorKind kind = ActorKind::kPerson;
  double speed_mps = 2.5;             ///< cruise speed along the path (key `speed`)
  std::vector<Eigen::Vector2d> path;  ///< [m] polyline in W, at least 2 points
  /// Key `at_end: stop|loop`. loop: after the last point the actor rides straight back to the
  /// first and starts over (the closing segment is part of the path); stop: it brakes and
  /// stands at the last point.
  bool loop = false;
};

struct DroneSpec {
  Eigen::Vector3d start_m = Eigen::Vector3d(0, 0, 3);  ///< key `start`
  double max_speed_mps = 12;                           ///< key `max_speed`
  double max_acceleration_mps2 = 6;                    ///< key `max_acceleration`
};

struct ShotSection {
  std::string type = "left";  ///< a ShotSpec preset name
  ShotSpec spec;              ///< preset phi + `distance` (rho) + `tilt_deg` (theta)
};

struct LidarSpec {
  double rate_hz = 10;
  int beams = 16;
  double fov_min_rad = -15 * M_PI / 180;  ///< key `fov_deg: [min, max]` (elevation)
  double fov_max_rad = 15 * M_PI / 180;
  double azimuth_step_rad = 0.2 * M_PI / 180;  ///< key `azimuth_step_deg`
  double max_range_m = 100;                    ///< key `max_range`
  double noise_m = 0.02;                       ///< gaussian range noise std-dev
};

struct CameraSpec {
  double rate_hz = 15;
  int width_px = 960;                 ///< key `width`
  int height_px = 540;                ///< key `height`
  double hfov_rad = 80 * M_PI / 180;  ///< key `hfov_deg`
};

/// Optional `sensors.detector` section: the simulated detector's error model.
struct DetectorSpec {
  double noise_px = 2.0;              ///< std-dev of box centre noise [px] (key `noise_px`)
  double size_noise = 0.03;           ///< relative std-dev of box width/height (`size_noise`)
  double miss_rate = 0.05;            ///< probability a visible actor is not detected
  double false_positive_rate = 0.02;  ///< probability of one spurious box per frame
};

struct SensorsSpec {
  LidarSpec lidar;
  CameraSpec camera;
  DetectorSpec detector;
};

struct Scenario {
  double duration_s = 60;  ///< key `duration`
  WorldSpec world;
  ActorSpec actor;
  DroneSpec drone;
  ShotSection shot;
  SensorsSpec sensors;
  /// Key `faults`: fault specs as `--fault` takes them (TYPE@AT[+DURATION], runtime/faults.hpp),
  /// injected in simulated runs together with the command line's. Checked by the app, which
  /// parses them (the simulator does not know the runtime's fault types).
  std::vector<std::string> faults;
  std::string source;  ///< file path, or "<string>"
};

/// Every scalar key of a scenario file with unit, range and meaning (docs/config.md); the
/// record lists (world.obstacles, actor.path, world.random_trees) are read by the loader with
/// their own field lists.
const config::Fields<Scenario>& scenarioFields();
/// The keys of `world.random_trees`.
const config::Fields<RandomTreesSpec>& randomTreesFields();

/// Loads and validates a scenario file.
/// @throws std::invalid_argument "<path>: cannot open scenario file" when missing/unreadable,
///         "<path>: YAML syntax error ..." when malformed, and "<key.path>: <problem>" for
///         unknown keys, wrong types and out-of-range values (prefixed with the file path).
Scenario loadScenario(const std::string& path);

/// Same as `loadScenario` on YAML text (tests, built-in defaults). Messages are not prefixed.
Scenario parseScenario(const std::string& yaml_text);

/// The built-in default scenario (used when no file is given): same as
/// config/scenarios/default.yaml.
Scenario defaultScenario();

/// The built-in default scenario as YAML text.
const std::string& defaultScenarioYaml();

}  // namespace cinepilot::sim
