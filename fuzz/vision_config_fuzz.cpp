// fuzz-libs: cinepilot::vision
// fuzz-seeds: config/*.yaml
// vision::parseVisionConfig (VisionConfig has no validate(); the oracle is "no crash, only
// std::invalid_argument").
#include <cstddef>
#include <cstdint>
#include <string>

#include "cinepilot/vision/actor_localizer.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  cinepilot::fuzz::checkLoader("parseVisionConfig",
                               [&] { (void)cinepilot::vision::parseVisionConfig(text); });
  return 0;
}
