#include <string>

#include <gtest/gtest.h>

#include "cinepilot/runtime/pipeline.hpp"
#include "cinepilot/sim/scenario.hpp"

namespace cinepilot::runtime {
namespace {

const std::string kScenarioDir = std::string(CINEPILOT_SOURCE_DIR) + "/config/scenarios/";

RunOptions quietOptions(double duration_s) {
  RunOptions o;
  o.duration_s = duration_s;
  o.write_pictures = false;
  o.quiet = true;
  return o;
}

// Lock-step mode: the same scenario and seed give the same run, bit for bit, although five
// threads take part.
TEST(Pipeline, LockStepRunsAreDeterministic) {
  const sim::Scenario scenario = sim::loadScenario(kScenarioDir + "default.yaml");
  const AppConfig config;
  const RunResult a = runSimulation(scenario, config, quietOptions(6.0));
  const RunResult b = runSimulation(scenario, config, quietOptions(6.0));
  ASSERT_EQ(a.truth.size(), b.truth.size());
  ASSERT_GT(a.plans.size(), 10u);
  ASSERT_EQ(a.plans.size(), b.plans.size());
  for (std::size_t i = 0; i < a.truth.size(); ++i) {
    EXPECT_EQ(a.truth[i].drone_W, b.truth[i].drone_W) << "sample " << i;
  }
  for (std::size_t i = 0; i < a.plans.size(); ++i) {
    EXPECT_EQ(a.plans[i].total, b.plans[i].total) << "plan " << i;
    EXPECT_EQ(a.plans[i].iterations, b.plans[i].iterations) << "plan " << i;
  }
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (std::size_t i = 0; i < a.frames.size(); ++i) {
    EXPECT_EQ(a.frames[i].estimate_W, b.frames[i].estimate_W) << "frame " << i;
  }
}

// The integration bar: 20 s of default.yaml on the online map and the vision chain
// (simulated detector, real KCF, ray casting, Kalman filter).
TEST(Pipeline, DefaultScenarioFilmsSafely) {
  const sim::Scenario scenario = sim::loadScenario(kScenarioDir + "default.yaml");
  const RunResult r = runSimulation(scenario, AppConfig{}, quietOptions(20.0));
  EXPECT_EQ(r.collisions, 0);
  EXPECT_GT(r.min_clearance_m, 0.5);
  ASSERT_FALSE(r.truth.empty());
  double err = 0;
  for (const auto& s : r.truth) err += (s.drone_W - s.ideal_W).norm();
  err /= r.truth.size();
  EXPECT_LT(err, 3.0) << "mean distance to the shot's ideal viewpoint";
  EXPECT_GE(r.plans.size(), 90u);  // >= 5 Hz over 20 s, minus the first plan's wait
  EXPECT_EQ(r.dropped_scans, 0u);
}

TEST(Pipeline, BadOptionsAreRejectedBeforeStarting) {
  const sim::Scenario scenario = sim::defaultScenario();
  RunOptions o = quietOptions(1.0);
  o.shot_type = "diagonal";
  EXPECT_THROW(runSimulation(scenario, AppConfig{}, o), std::invalid_argument);
  o = quietOptions(1.0);
  o.detector = "magic";
  EXPECT_THROW(runSimulation(scenario, AppConfig{}, o), std::invalid_argument);
  o = quietOptions(-1.0);
  EXPECT_THROW(runSimulation(scenario, AppConfig{}, o), std::invalid_argument);
  o = quietOptions(1.0);
  o.flight = "dji";
  EXPECT_THROW(runSimulation(scenario, AppConfig{}, o), std::runtime_error);
}

TEST(AppConfig, ErrorsNameTheKey) {
  try {
    parseAppConfig("runtime:\n  planner_rate_hz: 0.1\n");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("planner_rate_hz"), std::string::npos) << e.what();
  }
  try {
    parseAppConfig("runtimes:\n  x: 1\n");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("runtimes"), std::string::npos) << e.what();
  }
  try {
    parseAppConfig("control: {safety_margin_m: [1, 2]}\n");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("control.safety_margin_m"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parseAppConfig("planner: {n: [oops\n"), std::invalid_argument);
  EXPECT_NO_THROW(parseAppConfig(""));
}

TEST(AppConfig, ShippedConfigLoads) {
  const AppConfig c = loadAppConfig(std::string(CINEPILOT_SOURCE_DIR) + "/config/cinepilot.yaml");
  EXPECT_EQ(c.planner.n, 100);
  EXPECT_EQ(c.vision.localizer.tracker.detect_every_n_frames, 2);
  EXPECT_DOUBLE_EQ(c.planner.obstacle_inflation_m, 1.2);
  EXPECT_DOUBLE_EQ(c.control.safety_margin_m, 1.0);
  // A partial vision section keeps the flight defaults it does not name.
  EXPECT_EQ(parseAppConfig("vision:\n  gimbal:\n    kp_per_s: 3.0\n")
                .vision.localizer.tracker.detect_every_n_frames,
            2);
  EXPECT_FALSE(c.runtime.validate().has_value());
}

TEST(Timing, StatsOfKnownSamples) {
  const TimingStats s = TimingStats::of({4, 1, 3, 2, 5});
  EXPECT_DOUBLE_EQ(s.mean, 3);
  EXPECT_DOUBLE_EQ(s.median, 3);
  EXPECT_DOUBLE_EQ(s.max, 5);
  EXPECT_NEAR(s.p95, 4.8, 1e-12);
}

}  // namespace
}  // namespace cinepilot::runtime
