// Runs the real cinepilot executable and checks its exit codes and one-line errors.
#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace {

struct Outcome {
  int exit_code = -1;
  std::string output;
};

Outcome run(const std::string& args) {
  const std::string cmd = std::string(CINEPILOT_EXE) + " " + args + " 2>&1";
  Outcome o;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return o;
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), pipe)) o.output += buf.data();
  const int status = pclose(pipe);
  o.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return o;
}

std::string writeTemp(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / name;
  std::ofstream(path) << text;
  return path.string();
}

TEST(Cli, HelpListsEveryFlag) {
  const Outcome o = run("--help");
  EXPECT_EQ(o.exit_code, 0);
  for (const char* flag : {"--scenario",
                           "--shot",
                           "--shot-distance",
                           "--shot-tilt-deg",
                           "--duration",
                           "--out",
                           "--realtime",
                           "--ground-truth-map",
                           "--ground-truth-actor",
                           "--actor-noise",
                           "--detector",
                           "--config",
                           "--flight",
                           "--log-level",
                           "--lidar",
                           "--camera",
                           "--camera-fps",
                           "vlp16:udp://",
                           "vlp16:pcap://",
                           "v4l2:",
                           "gst:",
                           "file:",
                           "fixed:"})
    EXPECT_NE(o.output.find(flag), std::string::npos) << flag;
}

TEST(Cli, UnknownShotIsOneLineErrorListingValidNames) {
  const Outcome o = run("--shot diagonal --duration 1");
  EXPECT_NE(o.exit_code, 0);
  EXPECT_NE(o.output.find("diagonal"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("left, right, front, back"), std::string::npos) << o.output;
}

TEST(Cli, UnknownFlagFails) {
  const Outcome o = run("--warp-speed");
  EXPECT_NE(o.exit_code, 0);
  EXPECT_NE(o.output.find("warp-speed"), std::string::npos) << o.output;
}

TEST(Cli, MissingScenarioFileFails) {
  const Outcome o = run("--scenario /nonexistent/scene.yaml");
  EXPECT_NE(o.exit_code, 0);
  EXPECT_NE(o.output.find("/nonexistent/scene.yaml"), std::string::npos) << o.output;
}

// The shipped default scenario with one line added, so only that line is wrong.
std::string defaultScenarioWith(const std::string& extra_line) {
  std::ifstream in(std::string(CINEPILOT_SOURCE_DIR) + "/config/scenarios/default.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str() + "\n" + extra_line + "\n";
}

TEST(Cli, ScenarioUnknownKeyIsNamed) {
  const std::string path = writeTemp("cp_bad_key.yaml", defaultScenarioWith("warp: 9"));
  const Outcome o = run("--scenario " + path);
  EXPECT_NE(o.exit_code, 0);
  EXPECT_NE(o.output.find("warp"), std::string::npos) << o.output;
}

TEST(Cli, ScenarioBadValueIsNamed) {
  const std::string path = writeTemp("cp_bad_value.yaml", "duration: -5\n");
  const Outcome o = run("--scenario " + path);
  EXPECT_NE(o.exit_code, 0);
  EXPECT_NE(o.output.find("duration"), std::string::npos) << o.output;
}

TEST(Cli, MalformedConfigIsReported) {
  const std::string path = writeTemp("cp_bad_config.yaml", "planner: {n: [1,\n");
  const Outcome o = run("--config " + path + " --duration 1");
  EXPECT_NE(o.exit_code, 0);
  EXPECT_NE(o.output.find(path), std::string::npos) << o.output;
}

const std::string kShared = std::string(CINEPILOT_SOURCE_DIR) + "/../shared/data";

// --flight dji with real sensors: a build without the SDK says so; a build with it refuses the
// missing credentials (it never gets as far as opening the serial port).
TEST(Cli, DjiFailsClearlyWithoutSdkOrCredentials) {
  const std::string pcap = kShared + "/lidar/vlp16-lidar-utils-velodyne_vlp16.pcap";
  if (!std::filesystem::exists(pcap)) GTEST_SKIP() << "no VLP-16 capture at " << pcap;
  const Outcome o =
      run("--flight dji --realtime --lidar vlp16:pcap://" + pcap + " --camera file:" + kShared +
          "/video/uav123/person12_1/img/%06d.jpg --duration 1 --out " +
          (std::filesystem::temp_directory_path() / "cp_cli_dji").string());
  EXPECT_NE(o.exit_code, 0);
  const bool no_sdk = o.output.find("built without the DJI Onboard-SDK") != std::string::npos;
  const bool no_credentials = o.output.find("dji.app_id") != std::string::npos;
  EXPECT_TRUE(no_sdk || no_credentials) << o.output;
}

// The simulator's vehicle cannot fly on real sensors, and a real vehicle needs real sensors.
TEST(Cli, SourceMismatchIsRefused) {
  Outcome o = run("--lidar vlp16:udp://127.0.0.1:2368 --duration 1");
  EXPECT_EQ(o.exit_code, 2) << o.output;
  EXPECT_NE(o.output.find("--flight sim"), std::string::npos) << o.output;
  o = run("--flight fixed:0,0,1,0 --duration 1");
  EXPECT_EQ(o.exit_code, 2) << o.output;
  o = run("--flight fixed:0,0,1 --lidar vlp16:udp://127.0.0.1:2368 --camera file:x.mp4 --realtime");
  EXPECT_EQ(o.exit_code, 2) << o.output;
  EXPECT_NE(o.output.find("X,Y,Z,YAW_DEG"), std::string::npos) << o.output;
  o = run("--lidar velodyne --duration 1");
  EXPECT_EQ(o.exit_code, 2) << o.output;
}

// Non-finite and absurd values are refused before any work (exit 2, one line).
TEST(Cli, NonFiniteAndAbsurdValuesAreRefused) {
  for (const char* args :
       {"--shot-distance inf", "--shot-distance 1e9", "--shot-tilt-deg nan", "--shot-tilt-deg inf",
        "--actor-noise inf --ground-truth-actor", "--duration inf", "--duration 1e19",
        "--duration -1", "--camera-fps 0"}) {
    const Outcome o = run(std::string(args) + " --out /tmp/cp_cli_bad");
    EXPECT_EQ(o.exit_code, 2) << args << ": " << o.output;
    EXPECT_NE(o.output.find("error"), std::string::npos) << args << ": " << o.output;
  }
}

// Inputs that cannot produce a useful run, or would allocate without bound, are refused before
// any work: exit 2 and exactly one line naming the key (issue 12's bad-input list).
TEST(Cli, UselessOrUnboundedInputsAreRefusedWithOneLine) {
  struct Case {
    const char* config;    // --config text ("" for none)
    const char* scenario;  // appended to the default scenario ("" for none)
    const char* args;
    const char* needle;  // the key the message must name
  };
  const Case cases[] = {
      {"vision: {tracker: {min_template_px: 1e9}}", "", "", "vision.tracker.min_template_px = 1e9"},
      {"mapping: {grid: {resolution: 100}}", "", "", "mapping.grid.resolution = 100"},
      // In range, but leaves the planner's obstacle band beyond the 5 m truncation.
      {"mapping: {grid: {resolution: 4}}", "", "", "mapping.truncation_m = 5"},
      {"mapping: {grid: {origin: [100000, 0, -10]}}", "", "", "outside the map"},
      {"runtime: {map_publish_period_s: .inf}", "", "", "runtime.map_publish_period_s = .inf"},
      {"runtime: {map_publish_period_s: 1e300}", "", "", "runtime.map_publish_period_s = 1e300"},
      {"runtime: {map_publish_period_s: 5, max_map_age_s: 10}", "", "--duration 4",
       "runtime.map_publish_period_s = 5: must be below the run's duration"},
      {"runtime: {map_publish_period_s: 4}", "", "",
       "runtime.map_publish_period_s = 4: must be below runtime.max_map_age_s"},
      // The grid's top is at 90 m; the world is 100 m high.
      {"", "start: [-39, -12.5, 95]", "", "outside the map"},
      {"mapping: {grid: {size: [2047, 2047, 1023]}}", "", "",
       "mapping.grid.size = [2047, 2047, 1023]: must hold at most"},
      {"runtime: {ring_capacity: 1e10}", "", "", "runtime.ring_capacity = 1e10"},
      {"runtime: {ring_capacity: 2.9}", "", "", "runtime.ring_capacity = 2.9: must be an integer"},
      {"runtime: {lockstep_opencv_threads: -1}", "", "",
       "runtime.lockstep_opencv_threads = -1: must be an integer in [0, 64]"},
      {"planner: {max_iterations: 1e9}", "", "", "planner.max_iterations = 1e9"},
      {"planner: {occlusion_samples: 1e8}", "", "", "planner.occlusion_samples = 1e8"},
      {"planner: {n: 10000, occlusion_samples: 1000}", "", "",
       "planner.occlusion_samples = 1000: must be at most"},
      {"planner: {dt: 1e-6}", "", "", "planner.dt = 1e-6"},
      {"runtime: {drone_radius_m: .inf}", "", "", "runtime.drone_radius_m = .inf"},
      {"runtime: {bogus: 1}", "", "", "runtime.bogus: unknown key (known: planner_rate_hz"},
      {"control: {rate_hz: fast}", "", "", "control.rate_hz = fast: must be a finite number"},
      {"camera: {fx: .nan}", "", "", "camera.fx = .nan"},
      {"dji: {baud_rate: 1e300}", "", "", "dji.baud_rate = 1e300"},
      {"replay: {point_time_scale: -1}", "", "", "replay.point_time_scale = -1"},
      {"", "faults: [bogus@1]", "", "faults[0]"},
  };
  const auto dir = std::filesystem::temp_directory_path();
  for (const Case& c : cases) {
    std::string args = std::string(c.args) + " --quiet --out " + (dir / "cp_cli_useless").string();
    if (*c.config) args += " --config " + writeTemp("cp_useless_config.yaml", c.config);
    if (*c.scenario) {
      // A `start:` line replaces the default drone start; anything else is appended.
      std::string text =
          defaultScenarioWith(std::string(c.scenario).rfind("start:", 0) == 0 ? "" : c.scenario);
      if (std::string(c.scenario).rfind("start:", 0) == 0) {
        const std::string from = "start: [-39, -12.5, 3.7]";
        ASSERT_NE(text.find(from), std::string::npos);
        text.replace(text.find(from), from.size(), c.scenario);
      }
      args += " --scenario " + writeTemp("cp_useless_scenario.yaml", text);
    }
    const Outcome o = run(args);
    EXPECT_EQ(o.exit_code, 2) << c.needle << ": " << o.output;
    EXPECT_EQ(std::count(o.output.begin(), o.output.end(), '\n'), 1)
        << c.needle << ": " << o.output;
    EXPECT_EQ(o.output.rfind("cinepilot: error: ", 0), 0u) << c.needle << ": " << o.output;
    EXPECT_NE(o.output.find(c.needle), std::string::npos) << c.needle << ": " << o.output;
  }
}

// --print-config prints a config that cinepilot reads back; --print-config-markdown is the
// committed docs/config.md (regenerate it with the command in its first lines).
TEST(Cli, PrintConfigIsLoadableAndTheReferencePageIsCurrent) {
  const Outcome printed = run("--print-config");
  ASSERT_EQ(printed.exit_code, 0) << printed.output;
  EXPECT_NE(printed.output.find("  resolution: 1  # [m] a finite number in [0.01, 10]"),
            std::string::npos);
  const std::string path = writeTemp("cp_printed.yaml", printed.output);
  const Outcome again = run("--config " + path + " --print-config");
  EXPECT_EQ(again.exit_code, 0) << again.output;
  const Outcome md = run("--print-config-markdown");
  ASSERT_EQ(md.exit_code, 0);
  std::ifstream in(std::string(CINEPILOT_SOURCE_DIR) + "/docs/config.md");
  std::stringstream committed;
  committed << in.rdbuf();
  EXPECT_EQ(committed.str(), md.output) << "docs/config.md is stale: run build/src/app/cinepilot "
                                           "--print-config-markdown > docs/config.md";
}

// A scenario's `faults:` entries are injected like --fault and reported in report.json.
TEST(Cli, ScenarioFaultFiresAndIsReported) {
  const auto out = std::filesystem::temp_directory_path() / "cp_cli_scenario_fault";
  std::filesystem::remove_all(out);
  const std::string path =
      writeTemp("cp_fault_scenario.yaml", defaultScenarioWith("faults: [lidar_stall@1+1]"));
  const Outcome o =
      run("--scenario " + path +
          " --fault camera_stall@2+0.5 --duration 3 --quiet --no-pictures --out " + out.string());
  ASSERT_EQ(o.exit_code, 0) << o.output;
  std::ifstream in(out / "report.json");
  const nlohmann::json report = nlohmann::json::parse(in);
  ASSERT_TRUE(report.contains("faults"));
  std::map<std::string, nlohmann::json> by_spec;
  for (const auto& f : report["faults"]) by_spec[f["fault"].get<std::string>()] = f;
  ASSERT_EQ(by_spec.size(), 2u) << report["faults"].dump();
  ASSERT_TRUE(by_spec.count("lidar_stall@1+1")) << report["faults"].dump();
  EXPECT_TRUE(by_spec["lidar_stall@1+1"]["fired"].get<bool>());
  EXPECT_GT(by_spec["lidar_stall@1+1"]["messages_withheld"].get<long>(), 0);
  EXPECT_FALSE(by_spec["lidar_stall@1+1"]["reaction"].get<std::string>().empty());
  ASSERT_TRUE(by_spec.count("camera_stall@2+0.5")) << report["faults"].dump();
  EXPECT_TRUE(by_spec["camera_stall@2+0.5"]["fired"].get<bool>());
}

// In simulation the planner's speed limit is at most the simulated vehicle's (docs/planning.md),
// and report.json's config.planner is the configuration the run planned with.
TEST(Cli, SimulatedVehiclesSpeedLimitBoundsThePlanner) {
  std::string text = defaultScenarioWith("");
  const std::string from = "max_speed: 12";
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos) << "default.yaml no longer sets drone.max_speed: 12";
  text.replace(at, from.size(), "max_speed: 6");
  const std::string path = writeTemp("cp_slow_drone.yaml", text);
  for (const bool slow : {false, true}) {
    const auto out = std::filesystem::temp_directory_path() / "cp_cli_slow_drone";
    std::filesystem::remove_all(out);
    const std::string scenario = slow ? " --scenario " + path : std::string();
    const Outcome o = run("--duration 1 --quiet --no-pictures --out " + out.string() + scenario);
    ASSERT_EQ(o.exit_code, 0) << o.output;
    std::ifstream in(out / "report.json");
    const nlohmann::json report = nlohmann::json::parse(in);
    const std::string planner = report["config"]["planner"].get<std::string>();
    EXPECT_NE(planner.find(slow ? " max_speed_mps=6 " : " max_speed_mps=12 "), std::string::npos)
        << planner;
  }
}

TEST(Cli, ShortRunWritesReport) {
  const auto out = std::filesystem::temp_directory_path() / "cp_cli_run";
  std::filesystem::remove_all(out);
  const Outcome o = run("--duration 3 --quiet --out " + out.string());
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_TRUE(std::filesystem::exists(out / "report.json"));
  EXPECT_TRUE(std::filesystem::exists(out / "topdown.png"));
  EXPECT_TRUE(std::filesystem::exists(out / "timeline.png"));
}

// report.json's forecast_error_m compares each frame's published forecast with where the actor
// went: on the default scenario's walking person the forecast 1 s ahead is within a metre or
// so, and the error grows with the horizon.
TEST(Cli, ReportMeasuresTheForecastAgainstTheTruth) {
  const auto out = std::filesystem::temp_directory_path() / "cp_cli_forecast";
  std::filesystem::remove_all(out);
  const Outcome o = run("--duration 8 --quiet --no-pictures --out " + out.string());
  ASSERT_EQ(o.exit_code, 0) << o.output;
  std::ifstream in(out / "report.json");
  const nlohmann::json report = nlohmann::json::parse(in);
  ASSERT_TRUE(report.contains("forecast_error_m")) << report.dump().substr(0, 400);
  const auto& f = report["forecast_error_m"];
  for (const char* h : {"1s", "2s", "3s", "5s"}) {
    ASSERT_TRUE(f.contains(h)) << f.dump();
    EXPECT_GT(f[h]["count"].get<long>(), 10) << h;
  }
  EXPECT_LT(f["1s"]["median"].get<double>(), 1.5) << f.dump();
  EXPECT_LT(f["1s"]["median"].get<double>(), f["5s"]["median"].get<double>()) << f.dump();
  // Frames whose horizon lies past the run's end are left out.
  EXPECT_LT(f["5s"]["count"].get<long>(), f["1s"]["count"].get<long>());
}

}  // namespace
