// fuzz-libs: cinepilot::drivers
// fuzz-seeds: ../shared/data/lidar/*.pcap
// drivers::PcapReader and the `vlp16:pcap://` scan source on an arbitrary capture file. The
// input is the file itself (classic pcap or pcapng; libpcap parses the container, the reader
// parses each frame's link, IPv4 and UDP headers), handed over through an in-memory file so no
// disk is touched. Two passes over the same bytes:
//  1. PcapReader alone: next() never throws for bad frames; every payload fits the UDP length
//     field (<= 65535 - 8 bytes); capture times are finite; the counters add up
//     (frames = udp + non_udp + truncated, plus at most one truncated record at the end).
//  2. Vlp16ScanSource over a second reader (what `--lidar vlp16:pcap://PATH` runs): nextStamp
//     agrees with next(); scans come out in time order (Source<T> is a time-ordered stream);
//     every stamp and point is finite; per-point times lie within the scan's
//     [timestamp_sample, timestamp]; the per-point vectors have the points' length.
// libpcap itself is a system library and not instrumented: coverage guides through
// cinepilot's frame parsing, decoder and source, not through libpcap's record reader.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include "cinepilot/drivers/pcap_reader.hpp"
#include "cinepilot/drivers/vlp16_source.hpp"
#include "fuzz_common.hpp"

namespace {
using namespace cinepilot;
using namespace cinepilot::drivers;
using cinepilot::fuzz::fail;

// Opening may fail with std::runtime_error (not a capture, unsupported link type): that is
// the documented error, not a finding.
std::unique_ptr<PcapReader> open(const std::string& path) {
  try {
    return std::make_unique<PcapReader>(path);
  } catch (const std::runtime_error&) {
    return nullptr;
  }
}

void readerPass(const std::string& path) {
  std::unique_ptr<PcapReader> reader = open(path);
  if (!reader) return;
  std::uint64_t returned = 0;
  while (std::optional<UdpPayload> p = reader->next()) {
    ++returned;
    if (p->payload.size() > 65535 - 8) fail("PcapReader", "payload larger than a UDP datagram");
    if (!p->capture_time_s || !std::isfinite(*p->capture_time_s)) {
      fail("PcapReader", "capture time missing or not finite");
    }
  }
  const PcapReader::Counters& c = reader->counters();
  if (c.udp != returned) fail("PcapReader", "counters().udp != payloads returned");
  const std::uint64_t accounted = c.udp + c.non_udp + c.truncated;
  // A damaged record header ends the file and counts as one truncated frame without a frame.
  if (accounted != c.frames && accounted != c.frames + 1) {
    fail("PcapReader", "frames (" + std::to_string(c.frames) + ") != udp + non_udp + truncated (" +
                           std::to_string(accounted) + ")");
  }
  if (reader->skippedFrames() != c.non_udp || reader->badFrames() != c.truncated) {
    fail("PcapReader", "skippedFrames/badFrames disagree with counters()");
  }
}

void checkScan(const LidarScan& scan) {
  cinepilot::fuzz::checkScanShape("Vlp16ScanSource", scan);
  if (scan.timestamp_sample > scan.timestamp) {
    fail("Vlp16ScanSource", "timestamp_sample after timestamp");
  }
  // Offsets are floats relative to timestamp_sample: allow float rounding of the span.
  const double span_s = scan.timestamp - scan.timestamp_sample;
  const double slack_s = 1e-6 + 1e-6 * span_s;
  for (const float dt : scan.time_offset_s) {
    if (!std::isfinite(dt) || dt < 0.0f || dt > span_s + slack_s) {
      fail("Vlp16ScanSource", "point time outside [timestamp_sample, timestamp]: offset " +
                                  std::to_string(dt) + " s, span " + std::to_string(span_s) + " s");
    }
  }
}

void sourcePass(const std::string& path) {
  std::unique_ptr<PcapReader> reader = open(path);
  if (!reader) return;
  SourceOptions options;
  options.pace_realtime = false;
  Vlp16ScanSource source("fuzz", std::move(reader), Vlp16DecoderConfig{}, options);
  cinepilot::fuzz::drainSource(source, "Vlp16ScanSource", checkScan);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const cinepilot::fuzz::MemoryFile file("fuzz_pcap", data, size);
  readerPass(file.path());
  sourcePass(file.path());
  return 0;
}
