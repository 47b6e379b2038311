// fuzz-libs: cinepilot::sim
// fuzz-seeds: config/scenarios/*.yaml
// sim::parseScenario. Besides "no crash, only std::invalid_argument", a parsed scenario must
// respect the ranges docs/sim.md documents for the fields checked below.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "cinepilot/sim/scenario.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  cinepilot::fuzz::checkLoader("parseScenario", [&] {
    const cinepilot::sim::Scenario s = cinepilot::sim::parseScenario(text);
    using cinepilot::fuzz::fail;
    if (!(s.duration_s >= 0.1 && s.duration_s <= 1e6))
      fail("parseScenario", "duration out of range");
    if (s.actor.path.size() < 2) fail("parseScenario", "actor.path has fewer than 2 points");
    for (const auto& p : s.actor.path) {
      if (!p.allFinite()) fail("parseScenario", "non-finite actor.path point");
    }
    if (!(s.actor.speed_mps >= 0.01 && s.actor.speed_mps <= 40))
      fail("parseScenario", "actor.speed out of range");
    if (!s.drone.start_m.allFinite()) fail("parseScenario", "non-finite drone.start");
    if (!(s.sensors.lidar.beams >= 1 && s.sensors.lidar.beams <= 128))
      fail("parseScenario", "lidar.beams out of range");
    if (!(s.sensors.camera.width_px >= 16 && s.sensors.camera.width_px <= 8192 &&
          s.sensors.camera.height_px >= 16 && s.sensors.camera.height_px <= 8192)) {
      fail("parseScenario", "camera size out of range");
    }
    if (s.world.random_trees &&
        !(s.world.random_trees->count >= 0 && s.world.random_trees->count <= 100000)) {
      fail("parseScenario", "random_trees.count out of range");
    }
  });
  return 0;
}
