// fuzz-libs: cinepilot::mapping
// fuzz-seeds: config/*.yaml
// mapping::mappingConfigFromYamlString (the text entry of mappingConfigFromYaml).
#include <cstddef>
#include <cstdint>
#include <string>

#include "cinepilot/mapping/mapping_config.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  cinepilot::fuzz::checkLoader("mappingConfigFromYaml", [&] {
    const cinepilot::mapping::MappingConfig c =
        cinepilot::mapping::mappingConfigFromYamlString(text);
    cinepilot::fuzz::expectValid("mappingConfigFromYaml", c.validate());
  });
  return 0;
}
