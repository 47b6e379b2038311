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
#include <sys/mman.h>
#include <unistd.h>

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

class MemoryFile {
 public:
  MemoryFile(const std::uint8_t* data, std::size_t size) {
    fd_ = memfd_create("fuzz_bag", MFD_CLOEXEC);
    if (fd_ < 0) fail("MemoryFile", "memfd_create failed");
    std::size_t written = 0;
    while (written < size) {
      const ssize_t n = ::write(fd_, data + written, size - written);
      if (n <= 0) fail("MemoryFile", "write failed");
      written += static_cast<std::size_t>(n);
    }
  }
  ~MemoryFile() { ::close(fd_); }
  MemoryFile(const MemoryFile&) = delete;
  MemoryFile& operator=(const MemoryFile&) = delete;
  // Every open of /proc/self/fd/N is a new open file description at offset 0, so the replay
  // and each of its sources can read the bag through their own handle, as with a real file.
  std::string path() const { return "/proc/self/fd/" + std::to_string(fd_); }

 private:
  int fd_ = -1;
};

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

template <class Source, class Check>
void drain(Source& source, const char* what, Check&& check) {
  std::optional<double> previous;
  std::uint64_t delivered = 0;
  // A bag of a few KiB holds at most a few hundred messages; the bound only guards the
  // harness against a source that never ends.
  for (int guard = 0; guard < 100000; ++guard) {
    const std::optional<double> announced = source.nextStamp();
    auto message = source.next(0.0);
    if (!message) {
      if (announced) fail(what, "nextStamp announced a message next() did not return");
      if (!source.exhausted()) fail(what, "no message returned but not exhausted");
      if (source.counters().messages != delivered) fail(what, "messages miscounted");
      return;
    }
    ++delivered;
    if (!std::isfinite(message->timestamp)) fail(what, "non-finite stamp");
    if (!announced || *announced != message->timestamp) {
      fail(what, "nextStamp differs from the delivered message's stamp");
    }
    if (previous && message->timestamp < *previous) {
      fail(what, "out of time order: " + std::to_string(*previous) + " -> " +
                     std::to_string(message->timestamp));
    }
    previous = message->timestamp;
    check(*message);
  }
  fail(what, "source did not end");
}

void checkScan(const LidarScan& scan) {
  if (!std::isfinite(scan.timestamp_sample)) fail("BagScanSource", "non-finite timestamp_sample");
  const std::size_t n = scan.points_L.size();
  if (scan.is_hit.size() != n || (!scan.time_offset_s.empty() && scan.time_offset_s.size() != n) ||
      (!scan.ring.empty() && scan.ring.size() != n) ||
      (!scan.intensity.empty() && scan.intensity.size() != n)) {
    fail("BagScanSource", "per-point vectors differ in length from points_L");
  }
  for (const auto& p : scan.points_L) {
    if (!p.allFinite()) fail("BagScanSource", "non-finite point (drop_non_finite_points is on)");
  }
}

void checkFrame(const CameraImage& image) {
  if (image.bgr.empty() || image.bgr.type() != CV_8UC3) {
    fail("BagFrameSource", "delivered an empty or non-BGR image");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  MemoryFile file(data, size);
  std::unique_ptr<BagReplay> replay;
  try {
    replay = std::make_unique<BagReplay>(file.path());
  } catch (const BagError&) {
    return 0;  // the documented error
  } catch (const std::exception& e) {
    fail("BagReplay",
         std::string("constructor threw a non-BagError ") + typeid(e).name() + ": " + e.what());
  }
  checkStates(*replay);
  try {
    if (auto scans = replay->scanSource()) drain(*scans, "BagScanSource", checkScan);
    if (auto frames = replay->frameSource()) drain(*frames, "BagFrameSource", checkFrame);
  } catch (const BagError&) {
    // A source re-opens the bag; the same bytes opened once already, so this cannot happen
    // unless the reader is not deterministic.
    fail("BagReplay", "a source failed to re-open a bag the replay opened");
  } catch (const std::exception& e) {
    fail("BagReplay", std::string("a source threw ") + typeid(e).name() + ": " + e.what());
  }
  return 0;
}
