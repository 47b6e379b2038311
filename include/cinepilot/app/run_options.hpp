#pragma once
/// @file
/// The command line's choices (`cinepilot --help` lists them; docs/architecture.md explains
/// the source flags). Every flag is a field of `runOptionFields()` (the config files' mechanism,
/// config_fields.hpp): the parser reads each value through it, `validate()` checks the same
/// ranges on a struct built in code, and --help / docs/config.md print it. `validate()` also
/// checks every combination before any work starts, so a bad invocation exits 2 within
/// milliseconds with a one-line reason naming the flag.

#include <atomic>
#include <optional>
#include <string>
#include <vector>

#include "cinepilot/core/config_fields.hpp"

namespace cinepilot::app {

struct RunOptions {
  std::string scenario_path;             ///< empty: the built-in default scenario (simulation)
  std::optional<std::string> shot_type;  ///< overrides the scenario's shot preset
  std::optional<double> shot_distance_m; ///< (0, 100]
  std::optional<double> shot_tilt_rad;   ///< [-pi/2, pi/2]
  std::optional<double> duration_s;      ///< (0, 86400]; default: the scenario's, or open-ended
  std::string out_dir = "cinepilot-out";
  bool realtime = false;
  bool ground_truth_map = false;         ///< simulation only
  bool ground_truth_actor = false;       ///< simulation only
  bool hover = false;                    ///< never plan: hold the start, track the actor
  double actor_noise_m = 0.0;            ///< [0, 50] uniform noise amplitude (ground-truth actor)
  std::string detector = "auto";         ///< auto | sim | dnn (auto: sim in simulation, else dnn)
  /// Sources and vehicle (see `--help`):
  ///   lidar:  sim | vlp16:udp://ADDR[:PORT] | vlp16:pcap://PATH | vlp16:raw://PATH
  ///   camera: sim | v4l2:/dev/videoN | gst:PIPELINE | file:PATH
  ///   flight: sim | dji | fixed:X,Y,Z,YAW_DEG
  std::string lidar = "sim";
  std::string camera = "sim";
  std::string flight = "sim";
  double camera_fps = 10.0;              ///< (0, 1000] frame rate of image sequences
  std::string record_path;               ///< --record PATH.bag: the flight recorder
  std::string replay_path;               ///< --replay PATH.bag: the bag is the sources
  /// --record-images: how camera frames are stored. auto = raw in lock-step (lossless, so a
  /// replay reproduces the run bit for bit, and the cheapest to write), jpeg in real time
  /// (a flight's bandwidth); raw | png | jpeg (docs/recording.md, "Images").
  std::string record_images = "auto";
  /// --record-lossless: the same as --record-images png (kept for existing scripts).
  bool record_lossless = false;
  std::vector<std::string> faults;       ///< --fault TYPE@AT[+DURATION] (runtime/faults.hpp)
  bool write_pictures = true;
  bool quiet = false;                    ///< no progress lines
  std::string frames_dir;                ///< if set, annotated camera frames are saved here
  int frames_every = 1;                  ///< [1, 100000] save every k-th frame
  std::string config_path;               ///< --config (read by main before the run)
  std::string log_level = "info";        ///< --log-level (set by main)
  /// Set from the signal handler (SIGTERM, SIGINT, SIGHUP): the run ends at the next step and
  /// the report covers the time flown so far. Borrowed; may be null.
  const std::atomic<bool>* stop_requested = nullptr;

  bool simulated() const { return flight == "sim" && replay_path.empty(); }
  /// @throws std::invalid_argument with a one-line reason for any bad value or combination.
  void validate() const;
};

/// Every flag of the command line as a config field: key = the flag ("--duration"), unit,
/// range or choices, its own rule (a file that exists, a source spec), documentation.
const config::Fields<RunOptions>& runOptionFields();

}  // namespace cinepilot::app
