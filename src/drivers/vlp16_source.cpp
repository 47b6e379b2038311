#include "cinepilot/drivers/vlp16_source.hpp"

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <thread>

namespace cinepilot::drivers {

Vlp16Uri parseVlp16Uri(const std::string& uri) {
  auto fail = [&](const std::string& why) -> Vlp16Uri {
    throw std::invalid_argument("VLP-16 source URI '" + uri + "': " + why +
                                " (expected vlp16:udp://ADDR[:PORT], vlp16:pcap://PATH or "
                                "vlp16:raw://PATH)");
  };
  const std::string prefix = "vlp16:";
  if (uri.rfind(prefix, 0) != 0) return fail("does not start with 'vlp16:'");
  const std::string rest = uri.substr(prefix.size());
  const std::size_t sep = rest.find("://");
  if (sep == std::string::npos) return fail("no '://' after the scheme");
  const std::string scheme = rest.substr(0, sep);
  const std::string body = rest.substr(sep + 3);
  Vlp16Uri out;
  if (scheme == "udp") {
    out.kind = Vlp16Uri::Kind::kUdp;
    std::string host_port = body;
    if (host_port.empty() || host_port.front() == ':') host_port = "0.0.0.0" + host_port;
    try {
      std::tie(out.address, out.port) = parseHostPort(host_port, kVlp16DataPort);
    } catch (const std::invalid_argument& e) {
      return fail(e.what());
    }
  } else if (scheme == "pcap" || scheme == "raw") {
    out.kind = scheme == "pcap" ? Vlp16Uri::Kind::kPcap : Vlp16Uri::Kind::kRaw;
    if (body.empty()) return fail("empty file path");
    out.path = body;
  } else {
    return fail("unknown scheme '" + scheme + "'");
  }
  return out;
}

Vlp16ScanSource::Vlp16ScanSource(std::string name, UdpReceiver receiver,
                                 const Vlp16Decoder::Config& config, const SourceOptions& options)
    : name_(std::move(name)), options_(options), decoder_(config), receiver_(std::move(receiver)) {}

Vlp16ScanSource::Vlp16ScanSource(std::string name, std::unique_ptr<PayloadReader> reader,
                                 const Vlp16Decoder::Config& config, const SourceOptions& options)
    : name_(std::move(name)), options_(options), decoder_(config), reader_(std::move(reader)) {
  if (!reader_) throw std::invalid_argument("Vlp16ScanSource: null reader");
}

double Vlp16ScanSource::pipelineNow() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - options_.origin).count();
}

std::optional<std::uint16_t> Vlp16ScanSource::boundPort() const {
  if (!receiver_) return std::nullopt;
  return receiver_->port();
}

void Vlp16ScanSource::handlePayload(const std::uint8_t* data, std::size_t size,
                                    std::optional<double> host_time_s) {
  done_scratch_.clear();
  const std::uint64_t jumps_before = decoder_.counters().time_jumps;
  const Vlp16PacketKind kind =
      decoder_.push(std::span<const std::uint8_t>(data, size), &done_scratch_);
  // Revolutions closed by this packet belong to the clock mapping in force before it.
  for (const Vlp16Revolution& revolution : done_scratch_) {
    ready_.push_back(toLidarScan(revolution, offset_s_.value_or(0.0)));
    latest_stamp_s_ =
        std::max(latest_stamp_s_.value_or(ready_.back().timestamp), ready_.back().timestamp);
  }
  if (kind != Vlp16PacketKind::kData) {
    if (tap_)
      tap_(host_time_s && receiver_ ? *host_time_s
                                    : (ready_.empty() ? 0.0 : ready_.back().timestamp),
           data, size);
    return;
  }
  const bool clock_jumped = decoder_.counters().time_jumps != jumps_before;
  if (receiver_) {
    // Receive time - sensor time of the last firing = transport + scheduling delay + clock
    // offset; the delays are >= 0, so the minimum is the best estimate of the offset.
    const double candidate = *host_time_s - *decoder_.lastPacketEndTime();
    if (!offset_s_ || candidate < *offset_s_ || clock_jumped) offset_s_ = candidate;
  } else if (!offset_s_ || clock_jumped) {
    double anchor_s = options_.start_offset_s;
    if (host_time_s && first_capture_time_s_) anchor_s += *host_time_s - *first_capture_time_s_;
    offset_s_ = anchor_s - *decoder_.lastPacketStartTime();
    // After a clock jump the anchor (capture time, or start_offset_s for a raw file) can lie
    // before scans already queued: in a pcap whose packets were all captured within one
    // millisecond, a packet overlapping its predecessor's firings mapped the next revolution
    // 9 ms before the previous one (fuzz_pcap_reader finding); a raw file's restarted at
    // start_offset_s. The stream must stay time-ordered, so the packet starts no earlier than
    // the latest scan.
    if (clock_jumped && latest_stamp_s_) {
      offset_s_ = std::max(*offset_s_, *latest_stamp_s_ - *decoder_.lastPacketStartTime());
    }
  }
  if (tap_) tap_(*decoder_.lastPacketStartTime() + offset_s_.value_or(0.0), data, size);
}

void Vlp16ScanSource::fillQueue() {
  while (ready_.empty() && !file_ended_) {
    std::optional<UdpPayload> payload = reader_->next();
    if (!payload) {
      file_ended_ = true;
      if (std::optional<Vlp16Revolution> last = decoder_.flush()) {
        ready_.push_back(toLidarScan(*last, offset_s_.value_or(0.0)));
        latest_stamp_s_ =
            std::max(latest_stamp_s_.value_or(ready_.back().timestamp), ready_.back().timestamp);
      }
      break;
    }
    if (payload->capture_time_s && !first_capture_time_s_) {
      first_capture_time_s_ = payload->capture_time_s;
    }
    handlePayload(payload->payload.data(), payload->payload.size(), payload->capture_time_s);
  }
}

std::optional<double> Vlp16ScanSource::nextStamp() {
  if (receiver_) return std::nullopt;
  fillQueue();
  if (ready_.empty()) return std::nullopt;
  return ready_.front().timestamp;
}

std::optional<LidarScan> Vlp16ScanSource::next(double timeout_s) {
  using Clock = std::chrono::steady_clock;
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(std::max(0.0, timeout_s)));
  if (reader_) {
    fillQueue();
    if (ready_.empty()) return std::nullopt;
    if (options_.pace_realtime) {
      const auto due =
          options_.origin + std::chrono::duration_cast<Clock::duration>(
                                std::chrono::duration<double>(ready_.front().timestamp));
      if (due > Clock::now()) {
        if (due > deadline) {
          std::this_thread::sleep_until(deadline);
          return std::nullopt;
        }
        std::this_thread::sleep_until(due);
      }
    }
  } else {
    // Live: read datagrams until a revolution completes or the deadline passes. With a zero
    // timeout, drain what is already queued in the socket and return.
    while (ready_.empty()) {
      const double remaining_s = std::chrono::duration<double>(deadline - Clock::now()).count();
      std::optional<ReceivedDatagram> datagram = receiver_->receive(std::max(0.0, remaining_s));
      if (!datagram) {
        if (remaining_s <= 0 || Clock::now() >= deadline) return std::nullopt;
        continue;  // EINTR: try again until the deadline
      }
      if (datagram->truncated) {
        ++truncated_datagrams_;
        continue;
      }
      const double host_time_s =
          std::chrono::duration<double>(datagram->receive_time - options_.origin).count();
      handlePayload(datagram->payload.data(), datagram->payload.size(), host_time_s);
    }
  }
  LidarScan scan = std::move(ready_.front());
  ready_.pop_front();
  ++messages_;
  return scan;
}

bool Vlp16ScanSource::exhausted() const { return reader_ && file_ended_ && ready_.empty(); }

SourceCounters Vlp16ScanSource::counters() const {
  const Vlp16Decoder::Counters& d = decoder_.counters();
  SourceCounters c;
  c.messages = messages_;
  c.packets = d.packets + truncated_datagrams_;
  c.bad_packets = d.bad_packets + truncated_datagrams_ + (reader_ ? reader_->badFrames() : 0);
  c.skipped = d.position_packets + (reader_ ? reader_->skippedFrames() : 0);
  return c;
}

std::unique_ptr<ScanSource> makeVlp16Source(const std::string& uri,
                                            const Vlp16Decoder::Config& config,
                                            const SourceOptions& options) {
  const Vlp16Uri parsed = parseVlp16Uri(uri);
  if (auto err = config.validate()) throw std::invalid_argument(*err);
  if (parsed.kind == Vlp16Uri::Kind::kUdp) {
    UdpReceiver::Config rx;
    rx.address = parsed.address;
    rx.port = parsed.port;
    return std::make_unique<Vlp16ScanSource>(uri, UdpReceiver(rx), config, options);
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(parsed.path, ec)) {
    throw std::invalid_argument("VLP-16 source URI '" + uri + "': no such file '" + parsed.path +
                                "'");
  }
  std::unique_ptr<PayloadReader> reader;
  try {
    if (parsed.kind == Vlp16Uri::Kind::kPcap) {
      reader = std::make_unique<PcapReader>(parsed.path);
    } else {
      reader = std::make_unique<RawPayloadReader>(parsed.path, kVlp16DataPacketBytes);
    }
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument("VLP-16 source URI '" + uri + "': " + e.what());
  }
  return std::make_unique<Vlp16ScanSource>(uri, std::move(reader), config, options);
}

}  // namespace cinepilot::drivers
