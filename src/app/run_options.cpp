// The command line's field list (run_options.hpp): one entry per flag, feeding the parser
// (main.cpp), RunOptions::validate() and the flag reference (--help, docs/config.md).
#include "cinepilot/app/run_options.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "cinepilot/core/types.hpp"
#include "cinepilot/runtime/faults.hpp"

namespace cinepilot::app {
namespace {

using config::Value;

bool startsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

const std::string& text(const Value& v) { return std::get<std::string>(v); }

// A file a loader can read: exists, is a regular file, is readable.
std::optional<std::string> readableFile(const Value& v) {
  const std::string& path = text(v);
  if (path.empty()) return std::nullopt;  // unset
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    return "an existing file (" + std::string(std::strerror(errno)) + ")";
  if (S_ISDIR(st.st_mode)) return std::string("a file, not a directory");
  if (!S_ISREG(st.st_mode)) return std::string("a regular file, not a device, pipe or socket");
  if (::access(path.c_str(), R_OK) != 0)
    return "a readable file (" + std::string(std::strerror(errno)) + ")";
  return std::nullopt;
}

// A folder the run creates or writes into: not an existing file, and its nearest existing
// ancestor is a directory (create_directories would fail on a file in the path).
std::optional<std::string> folderPath(const Value& v) {
  namespace fs = std::filesystem;
  const std::string& path = text(v);
  if (path.empty()) return std::nullopt;
  std::error_code ec;
  fs::path p = fs::absolute(path, ec);
  if (ec) return "a folder path (" + ec.message() + ")";
  if (fs::exists(p, ec) && !fs::is_directory(p, ec))
    return std::string("a folder, not an existing file");
  for (fs::path a = p.parent_path(); !a.empty(); a = a.parent_path()) {
    if (fs::exists(a, ec)) {
      if (!fs::is_directory(a, ec)) return "a folder path (" + a.string() + " is a file)";
      break;
    }
    if (a == a.parent_path()) break;
  }
  return std::nullopt;
}

// A file the run writes (--record): its folder exists, and it is not a directory.
std::optional<std::string> outputFile(const Value& v) {
  namespace fs = std::filesystem;
  const std::string& path = text(v);
  if (path.empty()) return std::nullopt;
  std::error_code ec;
  const fs::path p = fs::absolute(path, ec);
  if (ec) return "a file path (" + ec.message() + ")";
  if (fs::is_directory(p, ec)) return std::string("a file path, not a directory");
  if (!fs::is_directory(p.parent_path(), ec))
    return "a file in an existing folder (" + p.parent_path().string() + " is not one)";
  if (::access(p.parent_path().c_str(), W_OK) != 0)
    return "a file in a writable folder (" + std::string(std::strerror(errno)) + ")";
  return std::nullopt;
}

// --flight fixed:X,Y,Z,YAW_DEG[,TILT_DEG]: finite, inside the coordinate range every scenario
// and map key uses, angles within a turn.
std::optional<std::string> fixedPose(const std::string& spec) {
  const std::string form =
      "fixed:X,Y,Z,YAW_DEG[,TILT_DEG] with X, Y, Z in [-1000000, 1000000] m, YAW_DEG in "
      "[-360, 360], TILT_DEG in [-90, 90]";
  std::vector<double> xs;
  std::stringstream ss(spec);
  for (std::string item; std::getline(ss, item, ',');) {
    // Blanks around a number are fine (fixed:0, 0, 1.5, 90), as FixedPoseFlight reads them.
    const std::size_t b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    item = b == std::string::npos ? "" : item.substr(b, e - b + 1);
    char* end = nullptr;
    errno = 0;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || errno == ERANGE || !std::isfinite(x) ||
        item.find_first_of("xXnNiI") != std::string::npos)
      return form;
    xs.push_back(x);
  }
  if (!spec.empty() && spec.back() == ',') return form;
  if (xs.size() != 4 && xs.size() != 5) return form;
  for (int i = 0; i < 3; ++i)
    if (std::abs(xs[i]) > 1e6) return form;
  if (std::abs(xs[3]) > 360) return form;
  if (xs.size() == 5 && std::abs(xs[4]) > 90) return form;
  return std::nullopt;
}

std::vector<std::string> splitNames(const std::string& comma_separated) {
  std::vector<std::string> out;
  std::stringstream ss(comma_separated);
  for (std::string item; std::getline(ss, item, ',');) {
    const std::size_t b = item.find_first_not_of(' ');
    out.push_back(b == std::string::npos ? "" : item.substr(b));
  }
  return out;
}

config::Fields<RunOptions> buildFields() {
  config::Fields<RunOptions> f;
  using config::closed;
  // ---- what to fly -------------------------------------------------------------------------
  {
    config::FieldInfo fi;
    fi.key = "--scenario";
    fi.kind = config::Kind::kString;
    fi.non_empty = true;
    fi.doc = "scenario YAML (simulation; default: the built-in config/scenarios/default.yaml)";
    fi.unset_text = "built-in default";
    fi.present = [](const void* o) { return !static_cast<const RunOptions*>(o)->scenario_path.empty(); };
    f.custom(
        fi, [](const RunOptions& o) -> Value { return o.scenario_path; },
        [](RunOptions& o, const Value& v) { o.scenario_path = text(v); });
    f.check("an existing readable file", readableFile);
  }
  {
    config::FieldInfo fi;
    fi.key = "--config";
    fi.kind = config::Kind::kString;
    fi.non_empty = true;
    fi.doc = "cinepilot YAML config (config/cinepilot.yaml lists every key)";
    fi.unset_text = "built-in defaults";
    fi.present = [](const void* o) { return !static_cast<const RunOptions*>(o)->config_path.empty(); };
    f.custom(
        fi, [](const RunOptions& o) -> Value { return o.config_path; },
        [](RunOptions& o, const Value& v) { o.config_path = text(v); });
    f.check("an existing readable file", readableFile);
  }
  {
    config::FieldInfo fi;
    fi.key = "--shot";
    fi.kind = config::Kind::kChoice;
    fi.choices = splitNames(ShotSpec::presetNames());
    fi.doc = "shot type (overrides the scenario's)";
    fi.unset_text = "the scenario's";
    fi.present = [](const void* o) { return static_cast<const RunOptions*>(o)->shot_type.has_value(); };
    f.custom(
        fi, [](const RunOptions& o) -> Value { return o.shot_type.value_or(""); },
        [](RunOptions& o, const Value& v) { o.shot_type = text(v); });
  }
  f.optionalNumber(
      "--shot-distance", [](RunOptions& o) -> auto& { return o.shot_distance_m; }, "m",
      closed(0.5, 100), "shot distance rho from the actor", "the scenario's");
  f.optionalNumber(
      "--shot-tilt-deg", [](RunOptions& o) -> auto& { return o.shot_tilt_rad; }, "deg",
      closed(-90, 90), "shot elevation above the horizon", "the scenario's", M_PI / 180.0);
  f.optionalNumber(
      "--duration", [](RunOptions& o) -> auto& { return o.duration_s; }, "s", closed(1e-3, 86400),
      "run length", "the scenario's; real sources: until stopped or the files end");
  // ---- how ---------------------------------------------------------------------------------
  f.flag("--realtime", [](RunOptions& o) -> bool& { return o.realtime; },
         "run at wall-clock speed instead of lock-step");
  f.flag("--ground-truth-map", [](RunOptions& o) -> bool& { return o.ground_truth_map; },
         "plan on the exact world field (simulation)");
  f.flag("--ground-truth-actor", [](RunOptions& o) -> bool& { return o.ground_truth_actor; },
         "use true actor poses (simulation)");
  f.flag("--hover", [](RunOptions& o) -> bool& { return o.hover; },
         "never plan: the vehicle holds its start while the vision chain tracks the actor");
  f.number("--actor-noise", [](RunOptions& o) -> double& { return o.actor_noise_m; }, "m",
           closed(0, 50),
           "uniform noise amplitude added to ground-truth actor measurements (needs "
           "--ground-truth-actor)");
  f.choice("--detector", [](RunOptions& o) -> std::string& { return o.detector; },
           std::vector<std::pair<std::string, std::string>>{
               {"auto", "auto"}, {"sim", "sim"}, {"dnn", "dnn"}},
           "actor detector (auto: the simulator's in simulation and on a replay with recorded "
           "truth, the network (vision.detector) otherwise)");
  // ---- sources -----------------------------------------------------------------------------
  f.text("--lidar", [](RunOptions& o) -> std::string& { return o.lidar; },
         "LiDAR source: sim | vlp16:udp://ADDR[:PORT] (live, default port 2368) | "
         "vlp16:pcap://PATH (capture, replayed at its own timestamps) | vlp16:raw://PATH",
         true);
  f.check("sim, vlp16:udp://ADDR[:PORT], vlp16:pcap://PATH or vlp16:raw://PATH",
          [](const Value& v) -> std::optional<std::string> {
    const std::string& s = text(v);
    for (const char* p : {"vlp16:udp://", "vlp16:pcap://", "vlp16:raw://"})
      if (startsWith(s, p) && s.size() > std::strlen(p)) return std::nullopt;
    if (s == "sim") return std::nullopt;
    return std::string("sim, vlp16:udp://ADDR[:PORT], vlp16:pcap://PATH or vlp16:raw://PATH");
  });
  f.text("--camera", [](RunOptions& o) -> std::string& { return o.camera; },
         "camera source: sim | v4l2:/dev/videoN | gst:PIPELINE | file:PATH (video or image "
         "pattern like img/%06d.jpg)",
         true);
  f.check("sim, v4l2:/dev/videoN, gst:PIPELINE or file:PATH",
          [](const Value& v) -> std::optional<std::string> {
    const std::string& s = text(v);
    for (const char* p : {"v4l2:", "gst:", "file:"})
      if (startsWith(s, p) && s.size() > std::strlen(p)) return std::nullopt;
    if (s == "sim") return std::nullopt;
    return std::string("sim, v4l2:/dev/videoN, gst:PIPELINE or file:PATH");
  });
  f.number("--camera-fps", [](RunOptions& o) -> double& { return o.camera_fps; }, "Hz",
           closed(1e-3, 1000), "frame rate of image sequences without their own");
  f.text("--flight", [](RunOptions& o) -> std::string& { return o.flight; },
         "vehicle: sim | dji (DJI Onboard-SDK, needs an SDK build and --realtime) | "
         "fixed:X,Y,Z,YAW_DEG[,TILT_DEG] (a sensor head held still: reports the pose, logs "
         "commands, moves nothing)",
         true);
  f.check("sim, dji or fixed:X,Y,Z,YAW_DEG[,TILT_DEG] (X, Y, Z in [-1000000, 1000000] m, YAW_DEG "
          "in [-360, 360], TILT_DEG in [-90, 90])",
          [](const Value& v) -> std::optional<std::string> {
    const std::string& s = text(v);
    if (s == "sim" || s == "dji") return std::nullopt;
    if (startsWith(s, "fixed:")) return fixedPose(s.substr(6));
    return std::string("sim, dji or fixed:X,Y,Z,YAW_DEG[,TILT_DEG]");
  });
  {
    config::FieldInfo fi;
    fi.key = "--replay";
    fi.kind = config::Kind::kString;
    fi.non_empty = true;
    fi.doc = "replay a bag as the LiDAR, camera and vehicle (config section replay: maps other "
             "topic names and types)";
    fi.unset_text = "none";
    fi.present = [](const void* o) { return !static_cast<const RunOptions*>(o)->replay_path.empty(); };
    f.custom(
        fi, [](const RunOptions& o) -> Value { return o.replay_path; },
        [](RunOptions& o, const Value& v) { o.replay_path = text(v); });
    f.check("an existing readable file", readableFile);
  }
  {
    config::FieldInfo fi;
    fi.key = "--fault";
    fi.kind = config::Kind::kStringList;
    fi.min_size = 0;
    fi.max_size = 1000;
    fi.doc = "inject a fault (repeatable): TYPE@AT[+DURATION] with TYPE lidar_stall | "
             "camera_stall | telemetry_stall | planner_stall | actor_hidden | "
             "packet_loss:FRACTION | stage_throw:STAGE, AT and DURATION in [0, 86400] s "
             "(docs/architecture.md)";
    f.custom(
        fi, [](const RunOptions& o) -> Value { return o.faults; },
        [](RunOptions& o, const Value& v) { o.faults = std::get<std::vector<std::string>>(v); });
    f.check("faults TYPE@AT[+DURATION], at most 1000",
            [](const Value& v) -> std::optional<std::string> {
      for (const std::string& spec : std::get<std::vector<std::string>>(v)) {
        try {
          runtime::parseFault(spec);
        } catch (const std::invalid_argument& e) {
          // parseFault's message starts with "--fault 'SPEC': "; keep the reason.
          std::string reason = e.what();
          const std::size_t colon = reason.find("': ");
          if (colon != std::string::npos) reason = reason.substr(colon + 3);
          return "a fault TYPE@AT[+DURATION] (" + reason + ")";
        }
      }
      return std::nullopt;
    });
  }
  // ---- outputs -----------------------------------------------------------------------------
  f.text("--out", [](RunOptions& o) -> std::string& { return o.out_dir; },
         "output folder (created; report.json, topdown.png, timeline.png)", true);
  f.check("a folder path (created when missing; not a file)", folderPath);
  {
    config::FieldInfo fi;
    fi.key = "--record";
    fi.kind = config::Kind::kString;
    fi.non_empty = true;
    fi.doc = "record the flight as a ROS 1 bag (inputs, outputs, TF; truth in simulation; "
             "docs/recording.md)";
    fi.unset_text = "none";
    fi.present = [](const void* o) { return !static_cast<const RunOptions*>(o)->record_path.empty(); };
    f.custom(
        fi, [](const RunOptions& o) -> Value { return o.record_path; },
        [](RunOptions& o, const Value& v) { o.record_path = text(v); });
    f.check("a file in an existing writable folder", outputFile);
  }
  f.choice("--record-images", [](RunOptions& o) -> std::string& { return o.record_images; },
           std::vector<std::pair<std::string, std::string>>{
               {"auto", "auto"}, {"raw", "raw"}, {"png", "png"}, {"jpeg", "jpeg"}},
           "camera frames in the recording: auto (raw in lock-step: a replay reproduces the run "
           "bit for bit; jpeg in real time) | raw | png | jpeg (lossy, 20x smaller); needs "
           "--record");
  f.flag("--record-lossless", [](RunOptions& o) -> bool& { return o.record_lossless; },
         "the same as --record-images png");
  {
    config::FieldInfo fi;
    fi.key = "--no-pictures";
    fi.kind = config::Kind::kBool;
    fi.doc = "write report.json only (no topdown.png, timeline.png)";
    f.custom(
        fi, [](const RunOptions& o) -> Value { return !o.write_pictures; },
        [](RunOptions& o, const Value& v) { o.write_pictures = !std::get<bool>(v); });
  }
  f.flag("--quiet", [](RunOptions& o) -> bool& { return o.quiet; }, "no progress lines");
  f.choice("--log-level", [](RunOptions& o) -> std::string& { return o.log_level; },
           std::vector<std::pair<std::string, std::string>>{{"trace", "trace"},
                                                            {"debug", "debug"},
                                                            {"info", "info"},
                                                            {"warn", "warn"},
                                                            {"warning", "warning"},
                                                            {"error", "error"},
                                                            {"off", "off"}},
           "log level on stderr");
  {
    config::FieldInfo fi;
    fi.key = "--save-frames";
    fi.kind = config::Kind::kString;
    fi.non_empty = true;
    fi.doc = "save annotated camera frames (true box green, tracked box orange) into this folder";
    fi.unset_text = "none";
    fi.present = [](const void* o) { return !static_cast<const RunOptions*>(o)->frames_dir.empty(); };
    f.custom(
        fi, [](const RunOptions& o) -> Value { return o.frames_dir; },
        [](RunOptions& o, const Value& v) { o.frames_dir = text(v); });
    f.check("a folder path (created when missing; not a file)", folderPath);
  }
  f.number("--save-frames-every", [](RunOptions& o) -> int& { return o.frames_every; }, "",
           closed(1, 100000), "save every k-th camera frame (with --save-frames)");
  return f;
}

}  // namespace

const config::Fields<RunOptions>& runOptionFields() {
  static const config::Fields<RunOptions> fields = buildFields();
  return fields;
}

}  // namespace cinepilot::app
