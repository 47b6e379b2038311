// Issue 12's bad-input bar, probed on the cinepilot executable: a table of bad command lines,
// config files, scenario files, bags and output folders. Each must end the run before any
// work with exit code 2 and exactly one line of output (`cinepilot: error: ...`) naming what
// is wrong. Every case runs under `timeout 20` (times the sanitizer builds' timeout scale), so
// a case that starts a flight or hangs fails with the timeout's exit code instead of blocking
// the suite. A few valid edge values must still run (exit 0).
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "cinepilot/core/config_fields.hpp"

namespace {

namespace fs = std::filesystem;
namespace config = cinepilot::config;

struct Outcome {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

Outcome run(const std::string& args) {
  // 20 s per case, times the sanitizer builds' slow-down (a TSan process needs more than 20 s
  // just to start a valid flight; tools/check_sanitizers.sh --timeout-scale).
  const std::string cmd = "timeout -k 5 " + std::to_string(20 * CINEPILOT_TEST_TIMEOUT_SCALE) +
                          " " + std::string(CINEPILOT_EXE) + " " + args + " 2>&1";
  Outcome o;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return o;
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), pipe)) o.output += buf.data();
  const int status = pclose(pipe);
  o.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return o;
}

fs::path dir() { return fs::temp_directory_path() / ("cp_bad_input_" + std::to_string(getpid())); }

std::string write(const std::string& name, const std::string& text) {
  const fs::path p = dir() / name;
  std::ofstream(p, std::ios::binary) << text;
  return p.string();
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string defaultScenario() {
  return slurp(std::string(CINEPILOT_SOURCE_DIR) + "/config/scenarios/default.yaml");
}

// The default scenario with `from` replaced by `to` (or `to` appended when `from` is empty).
std::string patched(const std::string& from, const std::string& to) {
  std::string s = defaultScenario();
  if (from.empty()) return s + "\n" + to + "\n";
  const std::size_t at = s.find(from);
  if (at == std::string::npos) return "";  // the test below fails on an empty scenario text
  return s.replace(at, from.size(), to);
}

struct Fixtures {
  std::string empty, garbage, high_bytes, a_dir, a_file, bag_garbage, bag_header, bag_truncated,
      model_garbage, scenario_ok, deep_nesting;
};

const Fixtures& fixtures() {
  static const Fixtures f = [] {
    fs::create_directories(dir());
    Fixtures x;
    x.empty = write("empty.yaml", "");
    std::mt19937 rng(12);
    std::string bytes(4096, '\0'), high(4096, '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
    for (char& c : high) c = static_cast<char>(0x80 | (rng() & 0x7f));  // no NUL, not UTF-8
    x.garbage = write("garbage.bin", bytes);
    x.high_bytes = write("high_bytes.yaml", high);
    x.a_dir = (dir() / "a_dir").string();
    fs::create_directories(x.a_dir);
    x.a_file = write("a_file.txt", "x\n");
    x.bag_garbage = write("garbage.bag", bytes);
    x.bag_header = write("header_only.bag", "#ROSBAG V2.0\n" + bytes.substr(0, 100));
    x.model_garbage = write("garbage.onnx", bytes);
    x.scenario_ok = write("ok.yaml", defaultScenario());
    x.deep_nesting = write("deep.yaml", "mapping: " + std::string(20000, '[') + "\n");
    // A real recording cut in half: a bag whose index and later records are gone.
    const std::string bag = (dir() / "short.bag").string();
    run("--duration 1 --quiet --no-pictures --record " + bag + " --out " +
        (dir() / "rec_out").string());
    const std::string whole = slurp(bag);
    x.bag_truncated = write("truncated.bag", whole.substr(0, whole.size() / 2));
    return x;
  }();
  return f;
}

struct Case {
  std::string what;    // the case, for failure messages
  std::string args;    // command line (without --out / --quiet)
  std::string needle;  // the message must contain this (the flag, key or reason)
};

std::vector<Case> cases() {
  const Fixtures& fx = fixtures();
  std::vector<Case> c;
  const auto cfg = [&](const std::string& name, const std::string& yaml) {
    return "--config " + write(name + ".yaml", yaml);
  };
  const auto scen = [&](const std::string& name, const std::string& yaml) {
    return "--scenario " + write(name + ".scenario.yaml", yaml);
  };
  // ---- every numeric flag with non-finite, out-of-range, garbage and empty values ----------
  struct Numeric {
    const char* flag;
    const char* context;  // what makes the flag meaningful
    const char* below;    // a value just below its range
  };
  const Numeric numeric[] = {{"--shot-distance", "", "0.49"},
                             {"--shot-tilt-deg", "", "-90.5"},
                             {"--duration", "", "0"},
                             {"--actor-noise", "--ground-truth-actor", "-0.1"},
                             {"--camera-fps", "", "0"},
                             {"--save-frames-every", "--save-frames FRAMES", "0"}};
  for (const Numeric& n : numeric) {
    for (const std::string& v : std::vector<std::string>{"nan", "NaN", "inf", "-inf", "1e30", "1e999", "abc", "''", "0x10", "5s", "' 5'", "1,5", "1e-400",
          std::string(n.below)}) {
      std::string context = n.context;
      const std::size_t at = context.find("FRAMES");
      if (at != std::string::npos) context.replace(at, 6, (dir() / "frames").string());
      c.push_back({std::string(n.flag) + " " + v, context + " " + n.flag + " " + v, n.flag});
    }
  }
  c.push_back({"--save-frames-every 2.5", "--save-frames " + (dir() / "frames").string() +
                                              " --save-frames-every 2.5",
               "--save-frames-every"});
  c.push_back({"--shot-distance 100.5", "--shot-distance 100.5", "--shot-distance"});
  c.push_back({"--duration 86401", "--duration 86401", "--duration"});
  c.push_back({"--actor-noise 51", "--ground-truth-actor --actor-noise 51", "--actor-noise"});
  c.push_back({"--camera-fps 1001", "--camera-fps 1001", "--camera-fps"});
  c.push_back({"--duration with no value", "--duration", "--duration"});
  // ---- names and sources ----------------------------------------------------------------------
  c.push_back({"unknown shot", "--shot diagonal", "--shot"});
  c.push_back({"empty shot", "--shot ''", "--shot"});
  c.push_back({"unknown detector", "--detector yolo", "--detector"});
  c.push_back({"unknown log level", "--log-level loud", "--log-level"});
  c.push_back({"unknown record format", "--record " + (dir() / "r.bag").string() +
                                            " --record-images tiff",
               "--record-images"});
  c.push_back({"unknown lidar", "--lidar velodyne", "--lidar"});
  c.push_back({"lidar without address", "--lidar vlp16:udp://", "--lidar"});
  c.push_back({"unknown camera", "--camera webcam", "--camera"});
  c.push_back({"unknown flight", "--flight plane", "--flight"});
  const std::string real = " --lidar vlp16:udp://127.0.0.1:2368 --camera file:x.mp4 --realtime";
  c.push_back({"fixed pose, 3 numbers", "--flight fixed:0,0,1" + real, "--flight"});
  c.push_back({"fixed pose, NaN", "--flight fixed:0,0,nan,0" + real, "--flight"});
  c.push_back({"fixed pose, 1e300", "--flight fixed:0,0,1e300,0" + real, "--flight"});
  c.push_back({"fixed pose, tilt 91", "--flight fixed:0,0,1,0,91" + real, "--flight"});
  c.push_back({"unknown flag", "--warp-speed", "warp-speed"});
  c.push_back({"a value for a switch", "--realtime=maybe", "realtime"});
  c.push_back({"a positional argument", "fly", "fly"});
  // ---- conflicting flags ------------------------------------------------------------------------
  c.push_back({"scalar flag twice", "--duration 1 --duration 2", "--duration"});
  c.push_back({"noise without the true actor", "--actor-noise 1", "--actor-noise"});
  c.push_back({"replay with a lidar", "--replay " + fx.bag_garbage + " --lidar vlp16:udp://1.2.3.4",
               "--replay"});
  c.push_back({"replay with ground truth", "--replay " + fx.bag_garbage + " --ground-truth-map",
               "--ground-truth-map"});
  c.push_back({"lossless without record", "--record-lossless", "--record-lossless"});
  c.push_back({"record format without record", "--record-images png", "--record-images"});
  c.push_back({"lossless against jpeg", "--record " + (dir() / "r.bag").string() +
                                            " --record-lossless --record-images jpeg",
               "--record-lossless"});
  c.push_back({"dji without --realtime", "--flight dji --lidar vlp16:udp://1.2.3.4 --camera file:x",
               "--realtime"});
  c.push_back({"simulated sensors on a real vehicle", "--flight fixed:0,0,1,0", "--flight"});
  c.push_back({"real lidar on the simulator", "--lidar vlp16:udp://1.2.3.4", "--flight sim"});
  c.push_back({"ground truth on real sensors", "--flight fixed:0,0,1,0 --ground-truth-map" + real,
               "--ground-truth-map"});
  c.push_back({"sim detector on real sensors", "--flight fixed:0,0,1,0 --detector sim" + real,
               "--detector sim"});
  c.push_back({"scenario on real sensors", "--flight fixed:0,0,1,0 --scenario " + fx.scenario_ok + real,
               "--scenario"});
  c.push_back({"hidden actor on real sensors",
               "--flight fixed:0,0,1,0 --fault actor_hidden@1" + real, "actor_hidden"});
  c.push_back({"frame interval without frames", "--save-frames-every 3", "--save-frames"});
  c.push_back({"record over the replayed bag",
               "--replay " + fx.bag_garbage + " --record " + fx.bag_garbage, "--record"});
  // ---- faults -----------------------------------------------------------------------------------
  for (const char* f :
       {"bogus@1", "lidar_stall", "lidar_stall@-1", "lidar_stall@1+0", "lidar_stall@nan",
        "lidar_stall@1e999", "lidar_stall@1+-2", "lidar_stall@100000", "packet_loss:1.5@1",
        "packet_loss:0@1", "packet_loss:abc@1", "packet_loss@1", "stage_throw:warp@1",
        "stage_throw@1", "camera_stall:3@1", "''"})
    c.push_back({std::string("--fault ") + f, std::string("--fault ") + f, "--fault"});
  // ---- files given as flags ---------------------------------------------------------------------
  for (const char* flag : {"--scenario", "--config", "--replay"}) {
    const std::string fl = flag;
    c.push_back({fl + " missing", fl + " /nonexistent/x.yaml", fl});
    c.push_back({fl + " a directory", fl + " " + fx.a_dir, fl});
    c.push_back({fl + " /dev/zero", fl + " /dev/zero", fl});
    c.push_back({fl + " empty path", fl + " ''", fl});
  }
  c.push_back({"config /proc/self/mem (read error)", "--config /proc/self/mem", "/proc/self/mem"});
  c.push_back({"scenario /proc/self/mem (read error)", "--scenario /proc/self/mem",
               "/proc/self/mem"});
  c.push_back({"config binary garbage", "--config " + fx.garbage, fx.garbage});
  c.push_back({"config non-UTF-8 bytes", "--config " + fx.high_bytes, fx.high_bytes});
  c.push_back({"scenario binary garbage", "--scenario " + fx.garbage, fx.garbage});
  c.push_back({"scenario non-UTF-8 bytes", "--scenario " + fx.high_bytes, fx.high_bytes});
  c.push_back({"config empty file", "--config " + fx.empty, fx.empty});
  c.push_back({"scenario empty file", "--scenario " + fx.empty, fx.empty});
  c.push_back({"config nested 20000 deep", "--config " + fx.deep_nesting, fx.deep_nesting});
  if (geteuid() != 0) {  // root reads a mode-000 file anyway
    const std::string locked = write("locked.yaml", "runtime: {}\n");
    chmod(locked.c_str(), 0);
    c.push_back({"config unreadable file", "--config " + locked, "--config"});
  }
  // ---- bags -------------------------------------------------------------------------------------
  c.push_back({"replay of garbage", "--replay " + fx.bag_garbage, "--replay"});
  c.push_back({"replay of a bag header only", "--replay " + fx.bag_header, "--replay"});
  c.push_back({"replay of a truncated bag", "--replay " + fx.bag_truncated, "--replay"});
  c.push_back({"replay of a YAML file", "--replay " + fx.scenario_ok, "--replay"});
  // ---- output folders ---------------------------------------------------------------------------
  c.push_back({"--out is a file", "--out " + fx.a_file, "--out"});
  c.push_back({"--out below a file", "--out " + fx.a_file + "/sub", "--out"});
  c.push_back({"--out below /dev/null", "--out /dev/null/x", "--out"});
  c.push_back({"--out on a read-only file system", "--out /proc/cinepilot-out", "--out"});
  c.push_back({"--out empty", "--out ''", "--out"});
  c.push_back({"--record into a missing folder", "--record /nonexistent/run.bag", "--record"});
  c.push_back({"--record is a directory", "--record " + fx.a_dir, "--record"});
  c.push_back({"--save-frames is a file", "--save-frames " + fx.a_file, "--save-frames"});
  // ---- the detector model -----------------------------------------------------------------------
  c.push_back({"dnn without its model",
               "--detector dnn " + cfg("no_model", "vision: {detector: {model_path: /nonexistent/m.onnx}}"),
               "model_path"});
  c.push_back({"dnn with a garbage model",
               "--detector dnn " + cfg("bad_model", "vision: {detector: {model_path: " +
                                                         fx.model_garbage + "}}"),
               "--detector dnn"});
  c.push_back({"centernet without its model",
               "--detector dnn " +
                   cfg("no_cn_model", "vision: {detector: {type: centernet, centernet: {model_path: "
                                      "/nonexistent/c.onnx}}}"),
               "centernet.model_path"});
  // ---- config keys: every section, wrong shapes, huge sizes, bad periods, duplicates -------------
  struct Key {
    const char* name;
    const char* yaml;
    const char* needle;
  };
  // ---- real sensors that cannot be opened (HOG needs no model file) ----------------------------
  const std::string hog = cfg("hog", "vision: {detector: {type: hog}}");
  const std::string fixed = " --flight fixed:0,0,1.5,90 --realtime --duration 1 " + hog;
  const std::string cam = " --camera file:" + fx.scenario_ok;
  const std::string lid = " --lidar vlp16:udp://127.0.0.1:0";
  const Key sensors[] = {
      {"pcap missing", "--lidar vlp16:pcap:///nonexistent/x.pcap", "/nonexistent/x.pcap"},
      {"raw missing", "--lidar vlp16:raw:///nonexistent/x.bin", "/nonexistent/x.bin"},
      {"pcap of garbage", "--lidar vlp16:pcap://GARBAGE", "vlp16:pcap://"},
      {"udp address 999.1.1.1", "--lidar vlp16:udp://999.1.1.1:2368", "999.1.1.1"},
      {"udp port 99999", "--lidar vlp16:udp://127.0.0.1:99999", "99999"},
      {"udp port abc", "--lidar vlp16:udp://127.0.0.1:abc", "abc"},
  };
  for (const Key& k : sensors) {
    std::string args = k.yaml;
    const std::size_t at = args.find("GARBAGE");
    if (at != std::string::npos) args.replace(at, 7, fx.garbage);
    c.push_back({std::string("lidar: ") + k.name, args + cam + fixed, k.needle});
  }
  c.push_back({"camera file missing", lid + " --camera file:/nonexistent/v.mp4" + fixed,
               "/nonexistent/v.mp4"});
  c.push_back({"camera file of garbage", lid + " --camera file:" + fx.garbage + fixed, "camera source"});
  c.push_back({"camera device missing", lid + " --camera v4l2:/dev/video99" + fixed, "/dev/video99"});
  c.push_back({"camera pipeline without appsink", lid + " --camera gst:videotestsrc" + fixed,
               "appsink"});
  c.push_back({"--record on /proc", "--record /proc/cinepilot.bag", "--record"});
  const std::string long_number = "runtime: {sim_step_s: " + std::string(100000, '1') + "}\n";
  const Key keys[] = {
      {"grid resolution a list", "mapping: {grid: {resolution: [1, 2]}}", "mapping.grid.resolution"},
      {"grid resolution a map", "mapping: {grid: {resolution: {a: 1}}}", "mapping.grid.resolution"},
      {"grid size 1e6^3", "mapping: {grid: {size: [1000000, 1000000, 1000]}}", "mapping.grid.size"},
      {"grid size negative", "mapping: {grid: {size: [-1, 10, 10]}}", "mapping.grid.size"},
      {"grid size 2 numbers", "mapping: {grid: {size: [10, 10]}}", "mapping.grid.size"},
      {"grid origin NaN", "mapping: {grid: {origin: [.nan, 0, 0]}}", "mapping.grid.origin"},
      {"mapping section a scalar", "mapping: 5", "mapping"},
      {"mapping section a list", "mapping: [1, 2]", "mapping"},
      {"planner n 1e9", "planner: {n: 1e9}", "planner.n"},
      {"planner n a string", "planner: {n: many}", "planner.n"},
      {"planner dt 0", "planner: {dt: 0}", "planner.dt"},
      {"planner dt -1", "planner: {dt: -1}", "planner.dt"},
      {"planner iterations 1e12", "planner: {max_iterations: 1e12}", "planner.max_iterations"},
      {"vision tracker huge template", "vision: {tracker: {min_template_px: 1e9}}",
       "vision.tracker.min_template_px"},
      {"vision unknown key", "vision: {warp: 1}", "vision.warp"},
      {"vision detector type", "vision: {detector: {type: yolo}}", "vision.detector.type"},
      {"control rate 0", "control: {rate_hz: 0}", "control.rate_hz"},
      {"control rate -10", "control: {rate_hz: -10}", "control.rate_hz"},
      {"control rate inf", "control: {rate_hz: .inf}", "control.rate_hz"},
      {"runtime step 0", "runtime: {sim_step_s: 0}", "runtime.sim_step_s"},
      {"runtime step -0.01", "runtime: {sim_step_s: -0.01}", "runtime.sim_step_s"},
      {"runtime step NaN", "runtime: {sim_step_s: .nan}", "runtime.sim_step_s"},
      {"runtime planner rate 0", "runtime: {planner_rate_hz: 0}", "runtime.planner_rate_hz"},
      {"runtime map period 0", "runtime: {map_publish_period_s: 0}", "runtime.map_publish_period_s"},
      {"runtime ring 1e10", "runtime: {ring_capacity: 1e10}", "runtime.ring_capacity"},
      {"runtime ring a list", "runtime: {ring_capacity: [3]}", "runtime.ring_capacity"},
      {"runtime progress 0", "runtime: {progress_period_s: 0}", "runtime.progress_period_s"},
      {"camera fx -1", "camera: {fx: -1}", "camera.fx"},
      {"camera section a list", "camera: [1]", "camera"},
      {"dji baud 1e300", "dji: {baud_rate: 1e300}", "dji.baud_rate"},
      {"replay scale NaN", "replay: {point_time_scale: .nan}", "replay.point_time_scale"},
      {"unknown section", "warp: {x: 1}", "warp"},
      {"unknown runtime key", "runtime: {bogus: 1}", "runtime.bogus"},
      {"duplicated key", "runtime:\n  sim_step_s: 0.01\n  sim_step_s: 0.02\n", "sim_step_s"},
      {"duplicated section", "runtime: {sim_step_s: 0.01}\nruntime: {sim_step_s: 0.02}\n",
       "runtime"},
      {"top level a list", "- mapping\n- planner\n", "top level"},
      {"top level a scalar", "hello\n", "top level"},
      {"YAML syntax error", "planner: {n: [1,\n", "YAML"},
      {"tab indentation", "runtime:\n\tsim_step_s: 0.01\n", "cfg_tab"},
      {"comments only", "# nothing here\n", "empty"},
      {"two YAML documents", "runtime: {sim_step_s: 0.01}\n---\nplanner: {n: 10}\n",
       "second YAML document"},
      // yaml-cpp 0.7's LoadAll never returned on these (fuzz_app_config); Load read them as empty.
      {"a stray comma", ",\n", "cannot place"},
      {"a stray comma after the document end", "runtime: {sim_step_s: 0.01}\n...\n,\n",
       "cannot place"},
      {"alias expansion (billion laughs)",
       "camera: {a: &a [1,1,1,1,1,1,1,1,1,1], b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a], c: &c "
       "[*b,*b,*b,*b,*b,*b,*b,*b,*b,*b], d: [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c]}\n",
       "camera.a"},
      {"a 100000-digit number", long_number.c_str(),
       "runtime.sim_step_s"},
      {"grid of 0.01 m voxels", "mapping: {grid: {resolution: 0.01}}", "mapping.truncation_m"},
  };
  int i = 0;
  for (const Key& k : keys) {
    std::string needle = k.needle;
    if (needle == "cfg_tab") needle = "cfg_" + std::to_string(i);
    c.push_back({std::string("config: ") + k.name, cfg("cfg_" + std::to_string(i++), k.yaml), needle});
  }
  c.push_back({"map never published", "--duration 5 " + cfg("never", "runtime: {map_publish_period_s: 9, max_map_age_s: 30}"),
               "runtime.map_publish_period_s = 9: must be below the run's duration"});
  c.push_back({"grid far from the world", cfg("far", "mapping: {grid: {origin: [100000, 0, -10]}}"),
               "outside the map"});
  // ---- scenario files ---------------------------------------------------------------------------
  const std::string path =
      "path: [[-40, -20], [0, -25], [30, -10], [35, 20], [10, 35], [-25, 30], [-45, 5]]";
  const std::string start = "start: [-39, -12.5, 3.7]";
  const std::string box = "{type: box, min: [45, -5, 0], max: [55, 12, 6]}";
  struct Patch {
    const char* name;
    std::string from, to;
    const char* needle;
  };
  const Patch patches[] = {
      {"actor path outside the map", path, "path: [[0, 0], [500, 0]]", "the actor's path leaves the map"},
      {"empty actor path", path, "path: []", "actor.path"},
      {"one-point actor path", path, "path: [[0, 0]]", "actor.path"},
      {"NaN waypoint", path, "path: [[0, 0], [.nan, 1]]", "actor.path"},
      {"waypoint of strings", path, "path: [[a, b], [c, d]]", "actor.path"},
      {"waypoint 1e300", path, "path: [[0, 0], [1e300, 0]]", "actor.path"},
      {"waypoint of 3 numbers", path, "path: [[0, 0, 0], [1, 1, 1]]", "actor.path"},
      {"path a scalar", path, "path: here", "actor.path"},
      {"drone start above the grid", start, "start: [-39, -12.5, 95]", "outside the map"},
      {"drone start outside the world", start, "start: [5000, 0, 3]", "drone.start"},
      {"drone start NaN", start, "start: [.nan, 0, 3]", "drone.start"},
      {"drone start 2 numbers", start, "start: [0, 3]", "drone.start"},
      {"faults unknown type", "", "faults: [bogus@1]", "faults[0]"},
      {"faults negative time", "", "faults: [lidar_stall@-1]", "faults[0]"},
      {"faults fraction above 1", "", "faults: [packet_loss:1.5@1]", "faults[0]"},
      {"faults unknown stage", "", "faults: [stage_throw:warp@1]", "faults[0]"},
      {"faults zero duration", "", "faults: [camera_stall@1+0]", "faults[0]"},
      {"faults a scalar", "", "faults: lidar_stall@1", "faults"},
      {"faults a map", "", "faults: {a: 1}", "faults"},
      {"faults nested lists", "", "faults: [[lidar_stall@1]]", "faults"},
      {"duration 0", "duration: 90 ", "duration: 0 ", "duration"},
      {"duration -5", "duration: 90 ", "duration: -5 ", "duration"},
      {"duration NaN", "duration: 90 ", "duration: .nan ", "duration"},
      {"duration a list", "duration: 90 ", "duration: [1] ", "duration"},
      {"duration twice", "", "duration: 30", "duration"},
      {"unknown key", "", "warp: 9", "warp"},
      {"camera 1e9 px wide", "width: 960", "width: 1e9", "sensors.camera.width"},
      {"camera 0 px high", "height: 540", "height: 0", "sensors.camera.height"},
      {"lidar 1e9 beams", "beams: 16", "beams: 1e9", "sensors.lidar.beams"},
      {"lidar rate 0", "lidar: {rate_hz: 10", "lidar: {rate_hz: 0", "sensors.lidar.rate_hz"},
      {"camera rate 0", "camera: {rate_hz: 15", "camera: {rate_hz: 0", "sensors.camera.rate_hz"},
      {"1e9 random trees", "count: 80", "count: 1e9", "world.random_trees.count"},
      {"world 1e9 m wide", "size: [250, 250, 100]", "size: [1e9, 1e9, 100]", "world.size"},
      {"obstacle of unknown type", box, "{type: blob, min: [45, -5, 0], max: [55, 12, 6]}",
       "obstacles"},
      {"box max below min", box, "{type: box, min: [45, -5, 0], max: [40, 12, 6]}", "obstacles"},
      {"sphere radius -2", "radius: 2.0", "radius: -2", "obstacles"},
      {"actor kind unknown", "kind: person", "kind: dragon", "actor.kind"},
      {"actor speed 0", "speed: 2.5", "speed: 0", "actor.speed"},
      {"shot type unknown", "type: left", "type: diagonal", "shot.type"},
      {"tab indentation", "  seed: 7", "\tseed: 7", "YAML"},
      {"two YAML documents", "", "---\nduration: 20", "second YAML document"},
      {"a stray comma after the document end", "", "...\n,", "cannot place"},
  };
  for (const Patch& pt : patches) {
    const std::string text = patched(pt.from, pt.to);
    c.push_back({std::string("scenario: ") + pt.name,
                 text.empty() ? std::string("--scenario /missing-patch-target")
                              : scen("s_" + std::to_string(i++), text),
                 text.empty() ? std::string("patch target not in default.yaml") : pt.needle});
  }
  return c;
}

TEST(BadInput, EveryCaseExitsTwoWithOneLineBeforeAnyWork) {
  const std::vector<Case> all = cases();
  const std::string out = (dir() / "out").string();
  // The cases are independent: two at a time (each is a process start and a parse).
  std::vector<Outcome> outcomes(all.size());
  std::atomic<std::size_t> next{0};
  std::vector<std::thread> workers;
  for (int w = 0; w < 2; ++w) {
    workers.emplace_back([&] {
      for (std::size_t k; (k = next++) < all.size();) {
        const Case& c = all[k];
        // A case with its own --out gets no default one (CLI11 refuses a flag given twice).
        const bool own_out = c.args.find("--out ") != std::string::npos;
        outcomes[k] = run(c.args + " --quiet" + (own_out ? "" : " --out " + out));
      }
    });
  }
  for (std::thread& t : workers) t.join();
  int failed = 0;
  for (std::size_t k = 0; k < all.size(); ++k) {
    const Case& c = all[k];
    const Outcome& o = outcomes[k];
    const long lines = std::count(o.output.begin(), o.output.end(), '\n');
    const bool ok = o.exit_code == 2 && lines == 1 &&
                    o.output.rfind("cinepilot: error: ", 0) == 0 &&
                    o.output.find(c.needle) != std::string::npos;
    if (!ok) ++failed;
    // CINEPILOT_PROBE_VERBOSE=1 lists every case with its message (to read them all).
    if (std::getenv("CINEPILOT_PROBE_VERBOSE"))
      std::printf("%-40s exit %d: %s", c.what.c_str(), o.exit_code, o.output.c_str());
    EXPECT_TRUE(ok) << c.what << " [" << c.args << "]: exit " << o.exit_code << ", " << lines
                    << " lines, expected '" << c.needle << "': " << o.output;
  }
  // Printed so the count in docs/testing.md can be checked against a run.
  std::printf("bad-input probe: %zu cases, %d failed\n", all.size(), failed);
  EXPECT_GE(all.size(), 200u);
}

// The text reader behind every flag: what a number may look like, and the message.
TEST(BadInput, FlagTextReaderIsStrict) {
  struct S {
    double x = 1;
    int n = 1;
  };
  config::Fields<S> fields;
  fields.number("--x", [](S& s) -> double& { return s.x; }, "m", config::closed(-10, 10), "x")
      .number("--n", [](S& s) -> int& { return s.n; }, "", config::closed(1, 100), "n");
  const config::FieldInfo& x = fields.list()[0];
  const config::FieldInfo& n = fields.list()[1];
  S s;
  for (const char* good : {"0", "-10", "10", "2.5", "+3", "1e1", "-1E-3", ".5"}) {
    EXPECT_NO_THROW(config::setFromText(x, good, &s)) << good;
    EXPECT_DOUBLE_EQ(s.x, std::stod(good)) << good;
  }
  for (const char* bad : {"", " 1", "1 ", "nan", "inf", "-inf", "infinity", "0x1", "1e999",
                          "1e-400", "5s", "1,5", "--", "e", "10.0001", "-11", "1e308"}) {
    try {
      config::setFromText(x, bad, &s);
      ADD_FAILURE() << "'" << bad << "' was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind("--x = ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find("must be a finite number in [-10, 10]"),
                std::string::npos)
          << e.what();
    }
  }
  EXPECT_NO_THROW(config::setFromText(n, "1e2", &s));
  EXPECT_EQ(s.n, 100);
  for (const char* bad : {"2.5", "0", "101", "1e10"})
    EXPECT_THROW(config::setFromText(n, bad, &s), std::invalid_argument) << bad;
}

// Valid values at the ends of the documented ranges still run (exit 0, a report).
TEST(BadInput, EdgeValuesStillRun) {
  const fs::path out = dir() / "edge_out";
  const std::string frames = (dir() / "edge_frames").string();
  const std::vector<std::string> runs = {
      "--duration 0.001 --ground-truth-map --shot-tilt-deg 90 --shot-distance 100 "
      "--camera-fps 1000 --save-frames " + frames + " --save-frames-every 100000 "
      "--fault packet_loss:1@0 --no-pictures --log-level off",
      "--duration 0.3 --shot-tilt-deg -90 --shot-distance 0.5 --ground-truth-actor "
      "--actor-noise 50 --fault lidar_stall@0+86400 --fault stage_throw:control@86400 "
      "--no-pictures --shot back --detector sim --log-level error",
      "--duration 0.3 --hover --camera-fps 0.001 --actor-noise 0 --no-pictures --log-level warn "
      "--scenario " + fixtures().scenario_ok,
  };
  for (const std::string& args : runs) {
    fs::remove_all(out);
    const Outcome o = run(args + " --quiet --out " + out.string());
    EXPECT_EQ(o.exit_code, 0) << args << ": " << o.output;
    EXPECT_TRUE(fs::exists(out / "report.json")) << args;
  }
}

}  // namespace
