// fuzz-libs: cinepilot::runtime
// fuzz-seeds: config/*.yaml
// runtime::parseAppConfig on arbitrary text: a whole config/cinepilot.yaml document. Uses only
// the public header (the runtime is being redesigned; this target stays this small).
#include <cstddef>
#include <cstdint>
#include <string>

#include "cinepilot/runtime/app_config.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  cinepilot::fuzz::checkLoader("parseAppConfig", [&] {
    const cinepilot::runtime::AppConfig c = cinepilot::runtime::parseAppConfig(text);
    cinepilot::fuzz::expectValid("parseAppConfig mapping", c.mapping.validate());
    cinepilot::fuzz::expectValid("parseAppConfig planner", c.planner.validate());
    cinepilot::fuzz::expectValid("parseAppConfig control", c.control.validate());
    cinepilot::fuzz::expectValid("parseAppConfig runtime", c.runtime.validate());
  });
  return 0;
}
