// PlannerConfig validation and the YAML loader.

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "cinepilot/core/primitive_field.hpp"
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

// validate()'s message for a default config changed by `mutate` ("" when valid).
template <class F>
std::string messageFor(F mutate) {
  PlannerConfig c;
  mutate(c);
  return c.validate().value_or("");
}

TEST(PlannerConfig, ValidateNamesTheFieldInOneFormat) {
  // "planner.<key> = <value>: must be <rule>"
  EXPECT_EQ(messageFor([](PlannerConfig& c) { c.n = 2; }),
            "planner.n = 2: must be an integer in [3, 10000]");
  EXPECT_EQ(messageFor([](PlannerConfig& c) { c.dt = 0; }),
            "planner.dt = 0: must be finite and in [0.01, 10]");
  EXPECT_EQ(messageFor([](PlannerConfig& c) { c.dt = std::nan(""); }),
            "planner.dt = nan: must be finite and in [0.01, 10]");
  EXPECT_EQ(messageFor([](PlannerConfig& c) { c.alpha[2] = -1; }),
            "planner.alpha[2] = -1: must be finite and in [0, 1e+06]");
  EXPECT_EQ(messageFor([](PlannerConfig& c) { c.epsilon_obstacle_m = 0; }),
            "planner.epsilon_obstacle_m = 0: must be finite and in (0, 100]");
  EXPECT_EQ(messageFor([](PlannerConfig& c) { c.restart_probe_iterations = -1; }),
            "planner.restart_probe_iterations = -1: must be an integer in [0, 10000]");
  EXPECT_EQ(messageFor([](PlannerConfig& c) {
              c.cold_starts = {ColdStart::Hover, ColdStart::Hover};
            }),
            "planner.cold_starts[1] = hover: must be distinct (already at index 0)");
  EXPECT_EQ(messageFor([](PlannerConfig& c) { c.cold_starts.clear(); }),
            "planner.cold_starts = 0 entries: must be a list of 1 to 8 distinct starts");
}

// Every field: a value just outside its documented range (or non-finite) is refused with a
// message naming it; the documented bounds themselves are accepted.
TEST(PlannerConfig, EveryFieldHasACheckedRange) {
  struct Case {
    const char* key;
    void (*bad)(PlannerConfig&);
    void (*edge)(PlannerConfig&);  // in range (a bound), or null
  };
  const double inf = std::numeric_limits<double>::infinity();
  static double s_inf;
  s_inf = inf;
  const Case cases[] = {
      {"n", [](PlannerConfig& c) { c.n = 10001; }, [](PlannerConfig& c) { c.n = 3; }},
      {"dt", [](PlannerConfig& c) { c.dt = 1e-6; }, [](PlannerConfig& c) { c.dt = 0.01; }},
      {"dt", [](PlannerConfig& c) { c.dt = 10.5; }, [](PlannerConfig& c) { c.dt = 10; }},
      {"alpha[0]", [](PlannerConfig& c) { c.alpha[0] = s_inf; },
       [](PlannerConfig& c) { c.alpha[0] = 0; }},
      {"lambda_shot", [](PlannerConfig& c) { c.lambda_shot = 0; },
       [](PlannerConfig& c) { c.lambda_shot = 1e6; }},
      {"lambda_obstacle", [](PlannerConfig& c) { c.lambda_obstacle = -1; },
       [](PlannerConfig& c) { c.lambda_obstacle = 0; }},
      {"lambda_occlusion", [](PlannerConfig& c) { c.lambda_occlusion = 2e6; },
       [](PlannerConfig& c) { c.lambda_occlusion = 1e6; }},
      {"epsilon_obstacle_m", [](PlannerConfig& c) { c.epsilon_obstacle_m = -s_inf; },
       [](PlannerConfig& c) { c.epsilon_obstacle_m = 100; }},
      {"obstacle_inflation_m", [](PlannerConfig& c) { c.obstacle_inflation_m = std::nan(""); },
       [](PlannerConfig& c) { c.obstacle_inflation_m = 100; }},
      {"epsilon_occlusion_m", [](PlannerConfig& c) { c.epsilon_occlusion_m = 101; },
       [](PlannerConfig& c) { c.epsilon_occlusion_m = 0.01; }},
      {"obstacle_samples_per_segment", [](PlannerConfig& c) { c.obstacle_samples_per_segment = 0; },
       [](PlannerConfig& c) { c.obstacle_samples_per_segment = 100; }},
      {"occlusion_samples", [](PlannerConfig& c) { c.occlusion_samples = 100000000; },
       [](PlannerConfig& c) { c.occlusion_samples = 1000; }},
      // n (S + K) map samples per evaluation are bounded jointly.
      {"occlusion_samples",
       [](PlannerConfig& c) {
         c.n = 10000;
         c.occlusion_samples = 1000;
       },
       [](PlannerConfig& c) {
         c.n = 10000;
         c.occlusion_samples = 198;
       }},
      {"actor_clearance_m", [](PlannerConfig& c) { c.actor_clearance_m = -0.1; },
       [](PlannerConfig& c) { c.actor_clearance_m = 0; }},
      {"actor_height_offset_m", [](PlannerConfig& c) { c.actor_height_offset_m = s_inf; },
       [](PlannerConfig& c) { c.actor_height_offset_m = -100; }},
      {"eta", [](PlannerConfig& c) { c.eta = 0; }, [](PlannerConfig& c) { c.eta = 1e3; }},
      {"max_iterations", [](PlannerConfig& c) { c.max_iterations = 1000000000; },
       [](PlannerConfig& c) { c.max_iterations = 10000; }},
      {"relative_tolerance", [](PlannerConfig& c) { c.relative_tolerance = 1; },
       [](PlannerConfig& c) { c.relative_tolerance = 1e-15; }},
      {"max_backtracks", [](PlannerConfig& c) { c.max_backtracks = 61; },
       [](PlannerConfig& c) { c.max_backtracks = 0; }},
      {"max_warm_start_age_s", [](PlannerConfig& c) { c.max_warm_start_age_s = 0; },
       [](PlannerConfig& c) { c.max_warm_start_age_s = 3600; }},
      {"restart_probe_iterations", [](PlannerConfig& c) { c.restart_probe_iterations = -1; },
       [](PlannerConfig& c) { c.restart_probe_iterations = 10000; }},
      {"cold_starts", [](PlannerConfig& c) { c.cold_starts.assign(9, ColdStart::Hover); },
       [](PlannerConfig& c) { c.cold_starts = {ColdStart::StraightLine}; }},
      {"cold_starts[0]", [](PlannerConfig& c) { c.cold_starts = {static_cast<ColdStart>(7)}; },
       nullptr},
      {"cold_start_probe_iterations",
       [](PlannerConfig& c) { c.cold_start_probe_iterations = 10001; },
       [](PlannerConfig& c) { c.cold_start_probe_iterations = 0; }},
      {"polish_iterations", [](PlannerConfig& c) { c.polish_iterations = 10001; },
       [](PlannerConfig& c) { c.polish_iterations = 0; }},
      {"polish_memory", [](PlannerConfig& c) { c.polish_memory = 0; },
       [](PlannerConfig& c) { c.polish_memory = 50; }},
      {"polish_relative_tolerance", [](PlannerConfig& c) { c.polish_relative_tolerance = 0; },
       [](PlannerConfig& c) { c.polish_relative_tolerance = 0.5; }},
  };
  for (const Case& k : cases) {
    const std::string message = messageFor(k.bad);
    const std::string prefix = std::string("planner.") + k.key + " = ";
    EXPECT_EQ(message.rfind(prefix, 0), 0u) << k.key << ": " << message;
    EXPECT_NE(message.find(": must be "), std::string::npos) << message;
    if (k.edge != nullptr) {
      EXPECT_EQ(messageFor(k.edge), "") << k.key;
    }
  }
}

TEST(PlannerConfig, HugeOrTinyValuesAreRefusedInsteadOfCrashing) {
  // These used to end in std::bad_alloc (trace and sample buffers) or a CHOLMOD failure.
  for (auto mutate : {+[](PlannerConfig& c) { c.max_iterations = 1000000000; },
                      +[](PlannerConfig& c) { c.occlusion_samples = 100000000; },
                      +[](PlannerConfig& c) { c.dt = 1e-6; }}) {
    PlannerConfig c;
    mutate(c);
    EXPECT_THROW(TrajectoryPlanner{c}, std::invalid_argument);
  }
  // The smallest dt in range still factors and plans.
  PlannerConfig c;
  c.dt = 0.01;
  c.n = 50;
  TrajectoryPlanner planner(c);
  PrimitiveField field;
  field.finalize();
  ActorForecast f;
  f.dt = 0.01;
  for (int i = 0; i <= c.n; ++i) f.poses.emplace_back(0.03 * i, 0, 1, 0);
  const PlanResult r = planner.plan(Eigen::Vector3d(0, 8, 3), f, ShotSpec{}, field);
  EXPECT_NE(r.status, PlanStatus::InvalidInput) << r.message;
  EXPECT_TRUE(r.trajectory.waypoints.allFinite());
  // A combination of in-range values that no Cholesky factor survives is an
  // invalid_argument naming the metric's fields, never a crash or a runtime_error.
  PlannerConfig extreme;
  extreme.dt = 0.01;
  extreme.alpha = {0, 0, 1e6};
  extreme.lambda_shot = 1e-6;
  try {
    TrajectoryPlanner p(extreme);
    // If it factors, the plan must still be finite.
    ActorForecast g = f;
    g.poses.resize(extreme.n + 1, f.poses.back());
    const PlanResult e = p.plan(Eigen::Vector3d(0, 8, 3), g, ShotSpec{}, field);
    EXPECT_TRUE(e.trajectory.waypoints.allFinite());
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("planner.dt = "), std::string::npos) << e.what();
  }
}

TEST(InflationForResolution, DroneRadiusPlusHalfTheVoxelDiagonal) {
  EXPECT_NEAR(inflationForResolution(0.35, 1.0), 0.35 + std::sqrt(3.0) / 2, 1e-15);
  EXPECT_NEAR(inflationForResolution(0.35, 1.0), 1.216, 1e-3);  // the 1.2 m hand-set value
  EXPECT_NEAR(inflationForResolution(0.35, 0.5), 0.35 + std::sqrt(3.0) / 4, 1e-15);
  EXPECT_DOUBLE_EQ(inflationForResolution(0.0, 0.0), 0.0);
  EXPECT_THROW(inflationForResolution(-0.1, 1.0), std::invalid_argument);
  EXPECT_THROW(inflationForResolution(0.35, std::nan("")), std::invalid_argument);
  PlannerConfig c;
  c.obstacle_inflation_m = inflationForResolution(0.35, 0.5);
  EXPECT_FALSE(c.validate().has_value());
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
                         "planner.lambda_shoot: unknown key (known: n, dt, alpha");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {n: -4}"); },
                         "planner.n = -4: must be an integer in [3, 10000]");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {dt: fast}"); },
                         "planner.dt = fast: must be a finite number");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {alpha: [1, 2]}"); },
                         "planner.alpha = [1, 2]: must be a list of 3 finite numbers");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {alpha: [1, .nan, 2]}"); },
                         "planner.alpha[1] = .nan: must be a finite number");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {max_iterations: 2.5}"); },
                         "planner.max_iterations = 2.5: must be an integer");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: [1, 2]"); }, "planner");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {n: [}"); }, "malformed");
  expectThrowsMentioning([] { plannerConfigFromYamlFile("/nonexistent/planner.yaml"); },
                         "/nonexistent/planner.yaml");
}

TEST(PlannerConfigYaml, RefusesNonFiniteValuesAndNonIntegers) {
  for (const char* v : {".inf", "-.inf", ".nan", ".NaN", "+.Inf"})
    expectThrowsMentioning([&] { plannerConfigFromYaml(std::string("planner: {dt: ") + v + "}"); },
                           std::string("planner.dt = ") + v + ": must be a finite number");
  for (const char* v : {"2.5", ".inf", "1e30", "ten", "[1]", "true"})
    expectThrowsMentioning(
        [&] { plannerConfigFromYaml(std::string("planner: {occlusion_samples: ") + v + "}"); },
        "planner.occlusion_samples = ");
  // The examples that used to abort: they are range errors now.
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {max_iterations: 1e9}"); },
                         "planner.max_iterations = 1e9: must be an integer in [1, 10000]");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {occlusion_samples: 1e8}"); },
                         "planner.occlusion_samples = 1e8: must be an integer in [1, 1000]");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {dt: 1e-6}"); },
                         "planner.dt = 1e-6: must be a finite number in [0.01, 10]");
  // Integral spellings of an integer are integers.
  EXPECT_EQ(plannerConfigFromYaml("planner: {max_iterations: 5e1}").max_iterations, 50);
  EXPECT_EQ(plannerConfigFromYaml("planner: {max_iterations: 40.0}").max_iterations, 40);
}

TEST(PlannerConfigYaml, ReadsColdStartsAndPolish) {
  const PlannerConfig c = plannerConfigFromYaml(R"(
planner:
  cold_starts: [straight_line, hover]
  cold_start_probe_iterations: 4
  polish_iterations: 20
  polish_memory: 5
  polish_relative_tolerance: 1e-8
  polish_warm_starts: true
)");
  ASSERT_EQ(c.cold_starts.size(), 2u);
  EXPECT_EQ(c.cold_starts[0], ColdStart::StraightLine);
  EXPECT_EQ(c.cold_starts[1], ColdStart::Hover);
  EXPECT_EQ(c.cold_start_probe_iterations, 4);
  EXPECT_EQ(c.polish_iterations, 20);
  EXPECT_EQ(c.polish_memory, 5);
  EXPECT_DOUBLE_EQ(c.polish_relative_tolerance, 1e-8);
  EXPECT_TRUE(c.polish_warm_starts);
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {cold_starts: [hover, teleport]}"); },
                         "planner.cold_starts[1] = teleport: must be one of hover,");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {cold_starts: [hover, hover]}"); },
                         "planner.cold_starts[1] = hover: must be distinct");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {cold_starts: hover}"); },
                         "planner.cold_starts = hover: must be a list");
  expectThrowsMentioning([] { plannerConfigFromYaml("planner: {polish_warm_starts: 3}"); },
                         "planner.polish_warm_starts = 3: must be true or false");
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
