#pragma once
// Shared by the fuzz targets.
//  - Text loaders (configs, scenarios): the contract is "return a valid config or throw
//    std::invalid_argument naming the key". checkLoader() runs one and turns anything else
//    escaping (another exception type) into a reported finding; a returned config that fails
//    its own validate() is one too (expectValid).
//  - File readers (pcap, bag): MemoryFile hands the input over as a file; drainSource() reads
//    a Source<T> to the end and checks the stream contract of cinepilot/msg/source.hpp;
//    checkScanShape() the per-point vectors of a LidarScan.
// A crash or a sanitizer report is a finding without any help from here.

#include <sys/mman.h>
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <optional>
#include <stdexcept>
#include <string>
#include <typeinfo>

namespace cinepilot::fuzz {

/// Reports a broken invariant and aborts, so libFuzzer saves the input as a crash.
[[noreturn]] inline void fail(const char* what, const std::string& detail) {
  std::fprintf(stderr, "cinepilot fuzz invariant broken: %s: %s\n", what, detail.c_str());
  std::abort();
}

inline void expectValid(const char* what, const std::string& message) {
  if (!message.empty()) fail(what, "loader returned a config that fails validate(): " + message);
}
inline void expectValid(const char* what, const std::optional<std::string>& message) {
  if (message) expectValid(what, *message);
}

/// Runs `load` (which parses and checks its result): std::invalid_argument is the documented
/// outcome for bad input; any other exception is a finding, reported with its dynamic type
/// (an uncaught one would only say "deadly signal").
template <class Load>
void checkLoader(const char* what, Load&& load) {
  try {
    load();
  } catch (const std::invalid_argument&) {
  } catch (const std::exception& e) {
    fail(what, std::string("threw ") + typeid(e).name() +
                   " instead of std::invalid_argument: " + e.what());
  } catch (...) {
    fail(what, "threw something that is not a std::exception");
  }
}

/// The input as a file a library can open by path: an anonymous memory file (memfd), closed
/// on scope exit; no disk is touched.
class MemoryFile {
 public:
  MemoryFile(const char* name, const std::uint8_t* data, std::size_t size) {
    fd_ = memfd_create(name, MFD_CLOEXEC);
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
  // Every open of /proc/self/fd/N is a new open file description at offset 0, so a reader
  // and each of its sources read through their own handle, as with a real file.
  std::string path() const { return "/proc/self/fd/" + std::to_string(fd_); }

 private:
  int fd_ = -1;
};

/// Reads `source` (a Source<T>, not paced) to the end. Checks: next() delivers what
/// nextStamp() announced; stamps are finite and in time order (Source<T> is a time-ordered
/// stream); at the end nextStamp() is nullopt, exhausted() is true and counters().messages
/// is the number delivered. `check` sees every message. Returns the number delivered.
template <class Source, class Check>
std::uint64_t drainSource(Source& source, const char* what, Check&& check) {
  std::optional<double> previous;
  std::uint64_t delivered = 0;
  // Inputs are at most 128 KiB: far fewer messages than this; the bound only guards the
  // harness against a source that never ends.
  for (int guard = 0; guard < 1000000; ++guard) {
    const std::optional<double> announced = source.nextStamp();
    auto message = source.next(0.0);
    if (!message) {
      if (announced) fail(what, "nextStamp announced a message next() did not return");
      if (!source.exhausted()) fail(what, "no message returned but not exhausted");
      if (source.counters().messages != delivered) fail(what, "messages miscounted");
      return delivered;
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

/// A LidarScan's shape (msg/lidar_scan.hpp): finite timestamp_sample; is_hit as long as
/// points_L; the optional per-point vectors empty or as long as points_L; every point finite.
template <class Scan>
void checkScanShape(const char* what, const Scan& scan) {
  if (!std::isfinite(scan.timestamp_sample)) fail(what, "non-finite timestamp_sample");
  const std::size_t n = scan.points_L.size();
  if (scan.is_hit.size() != n || (!scan.time_offset_s.empty() && scan.time_offset_s.size() != n) ||
      (!scan.ring.empty() && scan.ring.size() != n) ||
      (!scan.intensity.empty() && scan.intensity.size() != n)) {
    fail(what, "per-point vectors differ in length from points_L");
  }
  for (const auto& p : scan.points_L) {
    if (!p.allFinite()) fail(what, "non-finite point");
  }
}

}  // namespace cinepilot::fuzz
