#pragma once
/// @file
/// `Vlp16ScanSource`: a `cinepilot::ScanSource` that delivers one `LidarScan` per VLP-16
/// revolution (points in L, FLU; see vlp16_decoder.hpp for the frame, ring and time
/// conventions), from a live sensor or a recording. Build it with `makeVlp16Source(uri, ...)`:
///
///   vlp16:udp://ADDR[:PORT]  live sensor; binds ADDR:PORT (port 2368 by default). `isLive()`.
///                            Sensor time is mapped to the pipeline clock by an offset
///                            estimated from the host receive times: the smallest
///                            (host receive time - sensor time of the packet's last firing)
///                            seen so far, so network and scheduling delays, which only ever
///                            add, do not move it. A backwards change of the sensor clock of
///                            more than 1 s (re-synchronisation) restarts the estimate.
///   vlp16:pcap://PATH        tcpdump / Wireshark capture (pcap or pcapng). Pipeline time of
///                            a point = its sensor time + a fixed offset chosen so that the
///                            first data packet's stamp maps to (its capture time - the first
///                            frame's capture time + SourceOptions::start_offset_s).
///   vlp16:raw://PATH         back-to-back 1206-byte payloads (no capture times): the first
///                            packet's stamp maps to SourceOptions::start_offset_s.
///
/// Files: `nextStamp()` reads ahead to the end of the next revolution and returns its
/// `timestamp` (the time of its last point). With `SourceOptions::pace_realtime`, `next()`
/// delivers a revolution once `origin + timestamp` has passed on the steady clock (waiting
/// at most `timeout_s`). The partial revolutions at the start and at the end of a recording
/// are delivered too (`LidarScan::source_packets` tells how much of a turn they hold). A live
/// source never sees an end: the revolution in progress when packets stop is not delivered.
///
/// Counters: `packets` = UDP payloads read (data + position + bad), `bad_packets` = payloads
/// dropped as corrupt or wrong-size plus truncated capture frames, `skipped` = position
/// packets plus capture frames that are not IPv4/UDP, `messages` = revolutions delivered.
///
/// Single-threaded like every Source. Not copyable.

#include <chrono>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "cinepilot/drivers/pcap_reader.hpp"
#include "cinepilot/drivers/udp_receiver.hpp"
#include "cinepilot/drivers/vlp16_decoder.hpp"
#include "cinepilot/msg/lidar_scan.hpp"
#include "cinepilot/msg/source.hpp"

namespace cinepilot::drivers {

/// A parsed `vlp16:` URI.
struct Vlp16Uri {
  enum class Kind { kUdp, kPcap, kRaw };
  Kind kind = Kind::kUdp;
  std::string address = "0.0.0.0";      ///< kUdp
  std::uint16_t port = kVlp16DataPort;  ///< kUdp
  std::string path;                     ///< kPcap, kRaw
};

/// Parses `vlp16:udp://ADDR[:PORT]`, `vlp16:pcap://PATH` or `vlp16:raw://PATH`.
/// @throws std::invalid_argument naming the URI and what is wrong with it.
Vlp16Uri parseVlp16Uri(const std::string& uri);

class Vlp16ScanSource final : public ScanSource {
 public:
  /// Live source on an already-bound receiver.
  Vlp16ScanSource(std::string name, UdpReceiver receiver, const Vlp16Decoder::Config& config,
                  const SourceOptions& options);
  /// File source over an opened reader (PcapReader or RawPayloadReader).
  Vlp16ScanSource(std::string name, std::unique_ptr<PayloadReader> reader,
                  const Vlp16Decoder::Config& config, const SourceOptions& options);
  Vlp16ScanSource(const Vlp16ScanSource&) = delete;
  Vlp16ScanSource& operator=(const Vlp16ScanSource&) = delete;

  std::optional<double> nextStamp() override;
  std::optional<LidarScan> next(double timeout_s) override;
  bool exhausted() const override;
  bool isLive() const override { return receiver_.has_value(); }
  std::string name() const override { return name_; }
  SourceCounters counters() const override;

  /// Every payload read (data, position or bad), with its pipeline-clock stamp (a data
  /// packet's first firing; other payloads: the time it was read), e.g. for the flight
  /// recorder's `/cinepilot/lidar/packets` so the decoder can be re-run. Called on the thread
  /// that calls next(); must not block.
  using PacketTap = std::function<void(double stamp_s, const std::uint8_t* data, std::size_t size)>;
  void setPacketTap(PacketTap tap) { tap_ = std::move(tap); }

  /// The decoder's detailed counters (reasons for bad packets, points without return, ...).
  const Vlp16Decoder::Counters& decoderCounters() const { return decoder_.counters(); }
  /// [s] current sensor-to-pipeline offset; nullopt before the first data packet.
  std::optional<double> sensorToPipelineOffset() const { return offset_s_; }
  /// Live only: the bound UDP port (useful when the URI asked for port 0).
  std::optional<std::uint16_t> boundPort() const;

 private:
  // Files: reads until a revolution is queued or the file ends.
  void fillQueue();
  void handlePayload(const std::uint8_t* data, std::size_t size, std::optional<double> host_time_s);
  double pipelineNow() const;

  std::string name_;
  SourceOptions options_;
  Vlp16Decoder decoder_;
  std::optional<UdpReceiver> receiver_;
  std::unique_ptr<PayloadReader> reader_;
  bool file_ended_ = false;
  std::optional<double> first_capture_time_s_;
  std::optional<double> offset_s_;
  // The latest scan stamp queued so far: a file's clock re-anchored after a sensor clock
  // jump never maps a scan before one already delivered (Source<T> is time-ordered).
  std::optional<double> latest_stamp_s_;
  std::deque<LidarScan> ready_;
  std::vector<Vlp16Revolution> done_scratch_;
  std::uint64_t messages_ = 0;
  std::uint64_t truncated_datagrams_ = 0;  // live: larger than the receive buffer
  PacketTap tap_;
};

/// Builds a VLP-16 scan source from a URI (see the file comment).
/// @throws std::invalid_argument for a malformed URI, a missing / unreadable file, a file
///         that is not a capture, or an invalid decoder config;
/// @throws std::runtime_error when the UDP socket cannot be bound.
std::unique_ptr<ScanSource> makeVlp16Source(const std::string& uri,
                                            const Vlp16DecoderConfig& config = {},
                                            const SourceOptions& options = {});

}  // namespace cinepilot::drivers
