// PlannerConfig validation and the YAML loader.

#include <cstdio>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "cinepilot/planning/planner_config_yaml.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"

namespace cinepilot::planning {
namespace {

// Expects `f` to throw std::invalid_argument whose message contains `needle`.
template <class F>
void expectThrowsMentioning(F f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one mentioning " << needle;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(PlannerConfig, DefaultIsValid) {
  const PlannerConfig config;
  EXPECT_FALSE(config.validate().has_value());
  EXPECT_FALSE(config.toString().empty());
}

TEST(PlannerConfig, ValidateNamesTheField) {
  auto message = [](auto mutate) {
    PlannerConfig c;
    mutate(c);
    return c.validate().value_or("");
  };
  EXPECT_NE(message([](PlannerConfig& c) { c.n = 2; }).find("PlannerConfig.n "), std::string::npos);
  EXPECT_NE(message([](PlannerConfig& c) { c.dt = 0; }).find("PlannerConfig.dt "), std::string::npos);
  EXPECT_NE(message([](PlannerConfig& c) { c.dt = std::nan(""); }).find("dt"), std::string::npos);
  EXPECT_NE(message([](PlannerConfig& c) { c.alpha[2] = -1; }).find("alpha[2]"), std::string::npos);
  EXPECT_NE(message([](PlannerConfig& c) { c.lambda_shot = 0; }).find("lambda_shot"),
            std::string::npos);
  EXPECT_NE(message([](PlannerConfig& c) { c.epsilon_occlusion_m = -1; }).find("epsilon_occlusion_m"),
            std::string::npos);
  EXPECT_NE(message([](PlannerConfig& c) { c.occlusion_samples = 0; }).find("occlusion_samples"),
            std::string::npos);
  EXPECT_NE(message([](PlannerConfig& c) { c.eta = 0; }).find("eta"), std::string::npos);
  EXPECT_NE(message([](PlannerConfig& c) { c.max_iterations = 0; }).find("max_iterations"),
            std::string::npos);
}

TEST(PlannerConfigYaml, ReadsThePlannerSectionAndKeepsTheRest) {
  const PlannerConfig c = plannerConfigFromYaml(R"(
mapping: {truncation: 5}
planner:
  n: 50
  dt: 0.2
  alpha: [1, 0.5, 0.25]
  lambda_obstacle: 7.5
  occlusion_samples: 8
)");
  EXPECT_EQ(c.n, 50);
  EXPECT_DOUBLE_EQ(c.dt, 0.2);
  EXPECT_DOUBLE_EQ(c.alpha[1], 0.5);
  EXPECT_DOUBLE_EQ(c.alpha[2], 0.25);
  EXPECT_DOUBLE_EQ(c.lambda_obstacle, 7.5);
  EXPECT_EQ(c.occlusion_samples, 8);
  EXPECT_DOUBLE_EQ(c.lambda_shot, PlannerConfig{}.lambda_shot);  // untouched
  // No planner section: the base config.
  EXPECT_EQ(plannerConfigFromYaml("other: 1\n").n, PlannerConfig{}.n);
}

TEST(PlannerConfigYaml, ErrorsNameTheKey) {
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {lambda_shoot: 1}"); },
                         "planner.lambda_shoot");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {n: -4}"); }, "planner.n");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {dt: fast}"); }, "planner.dt");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {alpha: [1, 2]}"); },
                         "planner.alpha");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {max_iterations: 2.5}"); },
                         "planner.max_iterations");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: [1, 2]"); }, "planner");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {n: [}"); }, "malformed");
  expectThrowsMentioning([] { plannerConfigFromYamlFile("/nonexistent/planner.yaml"); },
                         "/nonexistent/planner.yaml");
}

TEST(PlannerConfigYaml, ReadsAFile) {
  const std::string path = ::testing::TempDir() + "planner_config_test.yaml";
  {
    std::ofstream out(path);
    out << "planner:\n  eta: 2\n  relative_tolerance: 0.0001\n";
  }
  const PlannerConfig c = plannerConfigFromYamlFile(path);
  EXPECT_DOUBLE_EQ(c.eta, 2.0);
  EXPECT_DOUBLE_EQ(c.relative_tolerance, 1e-4);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace cinepilot::planning
