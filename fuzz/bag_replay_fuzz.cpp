// fuzz-libs: cinepilot::record
// fuzz-seeds:
// fuzz-max-len: 131072
// record::BagReplay (what `--replay PATH.bag` opens) on an arbitrary file. The input is the
// bag itself, handed over as an in-memory file. Seeds are small complete cinepilot bags that
// fuzz/bag_replay_seeds.cpp writes through BagRecorder at build time (about 86 KiB each, most
// of it the message definitions in the connection records; the input limit is raised to
// 128 KiB so that a seed keeps its index, which sits at the end of the file).
// Oracles, from bag_replay.hpp:
//  - the constructor either succeeds or throws BagError (nothing else: rosbag's own
//    exceptions and deserialisation errors must come out as a typed BagError);
//  - states() is never empty, in time order, with finite stamps, positions and velocities;
//  - the scan and frame sources never throw, deliver what nextStamp() announced, in time
//    order (Source<T> is a time-ordered stream), with finite stamps; scans have per-point
//    vectors of the points' length and finite points; frames are non-empty BGR images;
//  - the replay flight answers state() at, before and after the recorded span.
// rosbag_storage, roscpp_serialization and OpenCV's codecs are system libraries and not
// instrumented: coverage guides through cinepilot's reading code only.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <memory>
#include <string>
#include <typeinfo>

#include "cinepilot/record/bag_replay.hpp"
#include "fuzz_common.hpp"

namespace {
using namespace cinepilot;
using namespace cinepilot::record;
using cinepilot::fuzz::fail;

bool finite(const Eigen::Vector3d& v) { return v.allFinite(); }

void checkStates(const BagReplay& replay) {
  const auto& states = replay.states();
  if (states.empty()) fail("BagReplay", "states() is empty");
  for (std::size_t i = 0; i < states.size(); ++i) {
    const VehicleState& s = states[i];
    if (!std::isfinite(s.timestamp) || !finite(s.position_W) || !finite(s.velocity_W) ||
        !std::isfinite(s.yaw_rad)) {
      fail("BagReplay", "state " + std::to_string(i) + " has a non-finite stamp/position/velocity");
    }
    if (i > 0 && s.timestamp < states[i - 1].timestamp) fail("BagReplay", "states out of order");
  }
  auto flight = replay.flight();
  flight->advanceTo(states.front().timestamp - 1.0);
  (void)flight->state();
  flight->advanceTo(states.back().timestamp + 1.0);
  if (!flight->finished()) fail("ReplayFlight", "not finished past the last state");
  (void)flight->state();
}

void checkScan(const LidarScan& scan) {
  // drop_non_finite_points is on by default: no non-finite point may come out.
  cinepilot::fuzz::checkScanShape("BagScanSource", scan);
}

void checkFrame(const CameraImage& image) {
  if (image.bgr.empty() || image.bgr.type() != CV_8UC3) {
    fail("BagFrameSource", "delivered an empty or non-BGR image");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const cinepilot::fuzz::MemoryFile file("fuzz_bag", data, size);
  std::unique_ptr<BagReplay> replay;
  try {
    replay = std::make_unique<BagReplay>(file.path());
  } catch (const BagError& e) {
    // The documented error; its message names the file.
    if (std::string(e.what()).find(file.path()) == std::string::npos) {
      fail("BagReplay", std::string("BagError does not name the file: ") + e.what());
    }
    return 0;
  } catch (const std::exception& e) {
    fail("BagReplay",
         std::string("constructor threw a non-BagError ") + typeid(e).name() + ": " + e.what());
  } catch (...) {
    fail("BagReplay", "constructor threw something that is not a std::exception");
  }
  checkStates(*replay);
  try {
    if (auto scans = replay->scanSource()) {
      cinepilot::fuzz::drainSource(*scans, "BagScanSource", checkScan);
    }
    if (auto frames = replay->frameSource()) {
      cinepilot::fuzz::drainSource(*frames, "BagFrameSource", checkFrame);
    }
  } catch (const BagError& e) {
    // A source re-opens the bag; the same bytes opened once already, so this cannot happen
    // unless the reader is not deterministic.
    fail("BagReplay",
         std::string("a source failed to re-open a bag the replay opened: ") + e.what());
  } catch (const std::exception& e) {
    // Source<T>::next counts bad input, it does not throw.
    fail("BagReplay", std::string("a source threw ") + typeid(e).name() + ": " + e.what());
  } catch (...) {
    fail("BagReplay", "a source threw something that is not a std::exception");
  }
  return 0;
}
