// Runs the real cinepilot executable and checks its exit codes and one-line errors.
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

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
  for (const char* flag : {"--scenario", "--shot", "--shot-distance", "--shot-tilt-deg", "--duration",
                           "--out", "--realtime", "--ground-truth-map", "--ground-truth-actor",
                           "--actor-noise", "--detector", "--config", "--flight", "--log-level"})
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

TEST(Cli, DjiWithoutSdkFailsClearly) {
  const Outcome o = run("--flight dji --duration 1");
  EXPECT_NE(o.exit_code, 0);
  EXPECT_NE(o.output.find("DJI"), std::string::npos) << o.output;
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

}  // namespace
