// Bad values for every key of every config section and of scenario files, generated from the
// field lists (so a key added to a list is probed without touching this test): each must be
// refused with std::invalid_argument, one line naming the key; in-range values must never
// crash. A second pass runs the cinepilot executable on one bad value per key: exit 2 and one
// line of output naming the key.
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "cinepilot/app/config_print.hpp"
#include "cinepilot/control/dji_vehicle.hpp"
#include "cinepilot/drivers/camera_calibration.hpp"
#include "cinepilot/planning/planner_config_yaml.hpp"
#include "cinepilot/record/bag_replay.hpp"
#include "cinepilot/runtime/app_config.hpp"
#include "cinepilot/sim/scenario.hpp"

namespace cinepilot {
namespace {

using config::FieldInfo;
using config::Kind;

struct Section {
  std::string path;  ///< key prefix in the document ("" for scenario top-level keys)
  const std::vector<FieldInfo>* fields;
  bool scenario;  ///< a scenario file key (else a --config key)
};

std::vector<Section> allSections() {
  return {{"mapping", &mapping::mappingConfigFields().list(), false},
          {"planner", &planning::plannerConfigFields().list(), false},
          {"vision", &vision::visionConfigFields().list(), false},
          {"control", &runtime::controlConfigFields().list(), false},
          {"runtime", &runtime::runtimeConfigFields().list(), false},
          {"camera", &drivers::cameraCalibrationFields().list(), false},
          {"dji", &control::djiConfigFields().list(), false},
          {"replay", &record::replayConfigFields().list(), false},
          {"", &sim::scenarioFields().list(), true},
          {"world.random_trees", &sim::randomTreesFields().list(), true}};
}

std::vector<std::string> split(const std::string& dotted) {
  std::vector<std::string> parts;
  std::string part;
  for (char c : dotted) {
    if (c == '.') {
      parts.push_back(part);
      part.clear();
    } else {
      part += c;
    }
  }
  parts.push_back(part);
  return parts;
}

// `base` with the value at `key` (dotted) replaced by the YAML `value`.
std::string withValue(const std::string& base, const std::string& key, const std::string& value) {
  YAML::Node root = YAML::Load(base);
  if (!root.IsMap()) root = YAML::Node(YAML::NodeType::Map);
  const std::vector<std::string> parts = split(key);
  std::vector<YAML::Node> chain{root};
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node next = chain.back()[parts[i]];
    if (!next.IsMap()) {
      next = YAML::Node(YAML::NodeType::Map);
      chain.back()[parts[i]] = next;
    }
    chain.push_back(chain.back()[parts[i]]);
  }
  chain.back()[parts.back()] = YAML::Load(value);
  YAML::Emitter out;
  out << root;
  return out.c_str();
}

std::string fullKey(const Section& s, const FieldInfo& f) {
  return s.path.empty() ? f.key : s.path + "." + f.key;
}

// The document a key lives in: a config file with only that key, or the default scenario with
// that key replaced (a scenario needs its actor path).
std::string documentWith(const Section& s, const FieldInfo& f, const std::string& value) {
  return withValue(s.scenario ? sim::defaultScenarioYaml() : std::string("{}"), fullKey(s, f),
                   value);
}

// Loads the document as cinepilot does; returns the error message, or "" when accepted.
std::string load(const Section& s, const std::string& text) {
  try {
    if (s.scenario) {
      sim::parseScenario(text);
    } else {
      app::checkAdapterSections(runtime::parseAppConfig(text));
    }
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

bool isNumber(Kind k) { return k == Kind::kReal || k == Kind::kInt; }
bool isList(Kind k) {
  return k == Kind::kRealList || k == Kind::kIntList || k == Kind::kStringList;
}

// Whether a probe value is acceptable for the field on its own (the field's documented rule);
// an empty optional when the field's rule cannot say (lists of names: ids or free text).
std::optional<bool> acceptable(const FieldInfo& f, const std::string& value) {
  const bool list_value = value.front() == '[';
  if (isNumber(f.kind)) {
    if (list_value || value == "a string") return false;
    const double v = value == ".nan"    ? NAN
                     : value == ".inf"  ? INFINITY
                     : value == "-.inf" ? -INFINITY
                                        : std::stod(value);
    return f.range.contains(v) && (f.kind == Kind::kReal || v == std::floor(v));
  }
  if (f.kind == Kind::kBool || f.kind == Kind::kChoice) return false;
  if (f.kind == Kind::kString) return !list_value;
  if (isList(f.kind) && !list_value) return false;
  return std::nullopt;
}

const std::array<const char*, 8> kProbes = {".nan", ".inf", "-.inf",    "1e300",
                                            "-1",   "0",    "a string", "[1, 2]"};

TEST(ConfigProbe, EveryKeyRefusesBadValuesNamingTheKey) {
  int probed = 0, refused = 0;
  for (const Section& s : allSections()) {
    for (const FieldInfo& f : *s.fields) {
      if (f.kind == Kind::kSection || f.kind == Kind::kExternal) continue;
      std::vector<std::string> values(kProbes.begin(), kProbes.end());
      // Lists: also each bad number as the first element of an otherwise well-sized list.
      if (f.kind == Kind::kRealList || f.kind == Kind::kIntList) {
        const std::size_t n = f.size ? f.size : f.min_size;
        for (const char* bad : {".nan", ".inf", "1e300", "word"}) {
          std::string list = std::string("[") + bad;
          for (std::size_t i = 1; i < n; ++i) list += ", 0";
          values.push_back(list + "]");
        }
      }
      for (const std::string& value : values) {
        const std::string key = fullKey(s, f);
        const std::string message = load(s, documentWith(s, f, value));
        ++probed;
        EXPECT_EQ(message.find('\n'), std::string::npos)
            << key << " = " << value << ": " << message;
        // A bad number as a list element is always refused (the fillers may be too).
        const bool element_probe = value.front() == '[' && value != "[1, 2]";
        const auto ok = element_probe ? std::optional<bool>(false) : acceptable(f, value);
        if (ok && !*ok) {
          EXPECT_NE(message.find(key), std::string::npos)
              << key << " = " << value << " was not refused naming the key: '" << message << "'";
          if (!message.empty()) ++refused;
        } else if (!message.empty()) {
          // An acceptable value refused by a rule between keys: that message names its own key.
          EXPECT_NE(message.find(" = "), std::string::npos)
              << key << " = " << value << ": " << message;
        }
      }
    }
  }
  EXPECT_GT(probed, 1500);  // every section contributed (about 240 keys)
  EXPECT_GT(refused, 1000);
}

// The defaults the docs list are valid, and printing the effective config and reading it back
// gives the same printout (the printer and the reader agree on every key).
TEST(ConfigProbe, PrintedConfigReadsBack) {
  const runtime::AppConfig defaults;
  const std::string printed = app::effectiveConfigYaml(defaults, nullptr);
  const runtime::AppConfig back = runtime::parseAppConfig(printed);
  EXPECT_EQ(app::effectiveConfigYaml(back, nullptr), printed);
  EXPECT_FALSE(runtime::checkAppConfig(defaults).has_value());
}

// The hand-written validators of structs built in code (PlannerConfig::validate(),
// TrajectoryFollower::Config::validate(), MappingConfig::validate()) refuse a value just
// beyond each end of every numeric field's range: the field lists and the validators agree.
template <class S, class Validate>
void expectValidatorAgrees(const std::vector<FieldInfo>& fields, const std::string& path,
                           Validate validate, S base) {
  for (const FieldInfo& f : fields) {
    if (!isNumber(f.kind) || !f.alias_of.empty()) continue;
    const double big = std::numeric_limits<double>::max();
    for (int side : {-1, 1}) {
      const double edge = side < 0 ? f.range.lo : f.range.hi;
      if (std::abs(edge) >= big || std::abs(edge) > 1e15) continue;  // unbounded or type-clipped
      // Integer ends that may be the member type's own limit (unsigned 0, uint8 255): the value
      // beyond cannot be stored, so there is nothing to validate.
      if (f.kind == Kind::kInt && ((side < 0 && edge == 0) || edge == 255)) continue;
      const double step = f.kind == Kind::kInt ? 1.0 : std::max(1e-9, std::abs(edge) * 1e-9);
      const bool open_end = side < 0 ? f.range.lo_open : f.range.hi_open;
      const double beyond = open_end ? edge : edge + side * step;
      S c = base;
      f.set(&c, beyond);
      const std::string message = validate(c);
      EXPECT_NE(message.find(path + "." + f.key), std::string::npos)
          << path << "." << f.key << " = " << beyond << " passed the struct's validator: '"
          << message << "'";
    }
  }
}

TEST(ConfigProbe, StructValidatorsAgreeWithTheFieldRanges) {
  expectValidatorAgrees(
      planning::plannerConfigFields().list(), "planner",
      [](const planning::PlannerConfig& c) { return c.validate().value_or(""); },
      runtime::flightPlannerDefaults());
  expectValidatorAgrees(
      runtime::controlConfigFields().list(), "control",
      [](const control::TrajectoryFollower::Config& c) { return c.validate().value_or(""); },
      runtime::flightControlDefaults());
  expectValidatorAgrees(
      mapping::mappingConfigFields().list(), "mapping",
      [](const mapping::MappingConfig& c) { return c.validate(); }, mapping::MappingConfig{});
  expectValidatorAgrees(
      runtime::runtimeConfigFields().list(), "runtime",
      [](const runtime::RuntimeConfig& c) { return c.validate().value_or(""); },
      runtime::RuntimeConfig{});
}

// ---- the executable ---------------------------------------------------------------------------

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

TEST(ConfigProbe, CinepilotExitsTwoWithOneLineForABadValueOfEveryKey) {
  // Per process: two runs of this test at once (two build trees) must not share the file.
  const auto dir = std::filesystem::temp_directory_path() /
                   ("cp_config_probe_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string file = (dir / "probe.yaml").string();
  int runs = 0;
  for (const Section& s : allSections()) {
    for (const FieldInfo& f : *s.fields) {
      if (f.kind == Kind::kSection || f.kind == Kind::kExternal) continue;
      // A value no key accepts: NaN for numbers, a nested list for the others.
      const std::string value = isNumber(f.kind) ? ".nan" : "[[1]]";
      std::ofstream(file) << documentWith(s, f, value);
      const Outcome o = run(std::string(s.scenario ? "--scenario " : "--config ") + file +
                            " --quiet --out " + (dir / "out").string());
      ++runs;
      const std::string key = fullKey(s, f);
      EXPECT_EQ(o.exit_code, 2) << key << ": " << o.output;
      EXPECT_EQ(std::count(o.output.begin(), o.output.end(), '\n'), 1) << key << ": " << o.output;
      EXPECT_NE(o.output.find("cinepilot: error: "), std::string::npos) << key << ": " << o.output;
      // The key itself, or one of its list elements (`key[0] = ...`).
      const bool named = o.output.find(key + " = ") != std::string::npos ||
                         o.output.find(key + "[") != std::string::npos;
      EXPECT_TRUE(named) << key << ": " << o.output;
    }
  }
  EXPECT_GT(runs, 200);
}

}  // namespace
}  // namespace cinepilot
