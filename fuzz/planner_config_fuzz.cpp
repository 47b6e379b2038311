// fuzz-libs: cinepilot::planning
// fuzz-seeds: config/*.yaml
// planning::plannerConfigFromYaml.
#include <cstddef>
#include <cstdint>
#include <string>

#include "cinepilot/planning/planner_config_yaml.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  cinepilot::fuzz::checkLoader("plannerConfigFromYaml", [&] {
    const cinepilot::planning::PlannerConfig c = cinepilot::planning::plannerConfigFromYaml(text);
    cinepilot::fuzz::expectValid("plannerConfigFromYaml", c.validate());
  });
  return 0;
}
