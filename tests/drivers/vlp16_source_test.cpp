// Vlp16ScanSource: URI parsing, file sources (pcap, raw) against the decoder, read-ahead
// stamps, pacing, and the live path over loopback UDP.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "cinepilot/drivers/vlp16_source.hpp"
#include "vlp16_test_util.hpp"

namespace cinepilot::drivers {
namespace {

using test::PacketBuilder;

TEST(Vlp16Uri, ParsesTheThreeModes) {
  Vlp16Uri u = parseVlp16Uri("vlp16:udp://192.168.1.77:2369");
  EXPECT_EQ(u.kind, Vlp16Uri::Kind::kUdp);
  EXPECT_EQ(u.address, "192.168.1.77");
  EXPECT_EQ(u.port, 2369);
  u = parseVlp16Uri("vlp16:udp://0.0.0.0");
  EXPECT_EQ(u.port, 2368);
  u = parseVlp16Uri("vlp16:udp://:2370");
  EXPECT_EQ(u.address, "0.0.0.0");
  EXPECT_EQ(u.port, 2370);
  u = parseVlp16Uri("vlp16:pcap:///data/run 1.pcap");
  EXPECT_EQ(u.kind, Vlp16Uri::Kind::kPcap);
  EXPECT_EQ(u.path, "/data/run 1.pcap");
  u = parseVlp16Uri("vlp16:raw://rel/x.bin");
  EXPECT_EQ(u.kind, Vlp16Uri::Kind::kRaw);
  EXPECT_EQ(u.path, "rel/x.bin");
}

TEST(Vlp16Uri, MalformedUrisThrowWithTheUri) {
  for (const char* bad :
       {"", "vlp16", "udp://0.0.0.0:2368", "vlp16:udp:0.0.0.0", "vlp16:tcp://x",
        "vlp16:udp://localhost:2368", "vlp16:udp://1.2.3.4:70000",
        "vlp16:udp://1.2.3.4:", "vlp16:udp://1.2.3.4:12a", "vlp16:pcap://", "vlp16:raw://"}) {
    try {
      parseVlp16Uri(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("'") + bad + "'"), std::string::npos)
          << e.what();
    }
  }
}

TEST(Vlp16Source, MissingFileAndBadConfigAreInvalidArgument) {
  EXPECT_THROW(makeVlp16Source("vlp16:pcap:///nonexistent/x.pcap"), std::invalid_argument);
  EXPECT_THROW(makeVlp16Source("vlp16:raw:///nonexistent/x.bin"), std::invalid_argument);
  try {
    makeVlp16Source("vlp16:pcap:///nonexistent/x.pcap");
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.pcap"), std::string::npos);
  }
  // A file that is not a capture.
  const std::string path = ::testing::TempDir() + "/not_a_capture.pcap";
  std::ofstream(path) << "hello";
  EXPECT_THROW(makeVlp16Source("vlp16:pcap://" + path), std::invalid_argument);
  Vlp16Decoder::Config bad;
  bad.max_range_m = -1;
  EXPECT_THROW(makeVlp16Source("vlp16:raw://" + path, bad), std::invalid_argument);
}

TEST(Vlp16Source, PcapFileStampsCountersAndFrame) {
  CINEPILOT_REQUIRE_LIDAR_DATA();
  SourceOptions options;
  options.start_offset_s = 50.0;
  auto source = makeVlp16Source("vlp16:pcap://" + test::vlp16Pcap(), {}, options);
  EXPECT_FALSE(source->isLive());
  EXPECT_EQ(source->name(), "vlp16:pcap://" + test::vlp16Pcap());

  // The same capture through the bare decoder, for the expected points.
  PcapReader reader(test::vlp16Pcap());
  Vlp16Decoder decoder;
  std::vector<Vlp16Revolution> expected;
  std::optional<double> first_capture, first_data_capture;
  while (auto p = reader.next()) {
    if (!first_capture) first_capture = p->capture_time_s;
    if (decoder.push(p->payload, &expected) == Vlp16PacketKind::kData && !first_data_capture) {
      first_data_capture = p->capture_time_s;
    }
  }
  if (auto last = decoder.flush()) expected.push_back(std::move(*last));
  ASSERT_EQ(expected.size(), 2u);

  double previous_stamp = -1;
  for (std::size_t k = 0; k < expected.size(); ++k) {
    const std::optional<double> stamp = source->nextStamp();
    ASSERT_TRUE(stamp);
    EXPECT_EQ(source->nextStamp(), stamp);  // idempotent
    std::optional<LidarScan> scan = source->next(0);
    ASSERT_TRUE(scan);
    EXPECT_DOUBLE_EQ(scan->timestamp, *stamp);
    EXPECT_GT(scan->timestamp, previous_stamp);
    previous_stamp = scan->timestamp;
    EXPECT_EQ(scan->sequence, k);
    EXPECT_EQ(scan->source_packets, expected[k].packets);
    ASSERT_EQ(scan->size(), expected[k].points.size());
    ASSERT_EQ(scan->time_offset_s.size(), scan->size());
    ASSERT_EQ(scan->ring.size(), scan->size());
    ASSERT_EQ(scan->intensity.size(), scan->size());
    for (std::size_t i = 0; i < scan->size(); ++i) {
      const Vlp16Point& p = expected[k].points[i];
      ASSERT_FLOAT_EQ(scan->points_L[i].x(), p.y_m);   // forward
      ASSERT_FLOAT_EQ(scan->points_L[i].y(), -p.x_m);  // left
      ASSERT_FLOAT_EQ(scan->points_L[i].z(), p.z_m);
      ASSERT_GE(scan->time_offset_s[i], 0.0f);
      if (i > 0) {
        ASSERT_GE(scan->time_offset_s[i], scan->time_offset_s[i - 1]);
      }
      ASSERT_EQ(scan->is_hit[i], 1);
    }
    if (k == 0) {
      // The first point lands on its packet's capture time, relative to the first frame.
      EXPECT_NEAR(scan->timestamp_sample, 50.0 + (*first_data_capture - *first_capture), 1e-6);
    }
    // Per-point pipeline times follow the sensor clock.
    EXPECT_NEAR(scan->pointTime(scan->size() - 1) - scan->timestamp_sample,
                expected[k].points.back().time_s - expected[k].points.front().time_s, 1e-5);
  }
  EXPECT_FALSE(source->nextStamp());
  EXPECT_FALSE(source->next(0));
  EXPECT_TRUE(source->exhausted());
  const SourceCounters c = source->counters();
  EXPECT_EQ(c.messages, 2u);
  EXPECT_EQ(c.packets, 100u);
  EXPECT_EQ(c.skipped, 16u);  // position packets
  EXPECT_EQ(c.bad_packets, 0u);
}

TEST(Vlp16Source, RawFileFromPacketStamps) {
  CINEPILOT_REQUIRE_LIDAR_DATA();
  SourceOptions options;
  options.start_offset_s = 3.0;
  auto source = makeVlp16Source("vlp16:raw://" + test::einrideRaw(), {}, options);
  std::size_t n = 0;
  double previous_end = 0;
  while (auto scan = source->next(0)) {
    if (n == 0) {
      EXPECT_NEAR(scan->timestamp_sample, 3.0, 1e-3);  // first return of packet 0
    } else {
      EXPECT_GT(scan->timestamp_sample, previous_end);
    }
    previous_end = scan->timestamp;
    ++n;
  }
  EXPECT_TRUE(source->exhausted());
  EXPECT_EQ(n, source->counters().messages);
  EXPECT_EQ(source->counters().packets, 1000u);
  EXPECT_EQ(source->counters().bad_packets, 0u);
  EXPECT_EQ(n, 14u);  // 13 azimuth wraps in the recording (tests/drivers/vlp16_capture_test)
  // The last scan ends at the recording's last return, on the packets' own clock.
  RawPayloadReader reader(test::einrideRaw());
  Vlp16Decoder decoder;
  std::vector<Vlp16Point> points;
  std::optional<double> first_packet_s;
  while (auto p = reader.next()) {
    double start_s = 0;
    decoder.decodePacket(p->payload, &points, &start_s);
    if (!first_packet_s) first_packet_s = start_s;  // the stamp mapped to start_offset_s
    if (points.size() > 1) points.erase(points.begin(), points.end() - 1);
  }
  ASSERT_TRUE(first_packet_s);
  EXPECT_NEAR(previous_end - 3.0, points.back().time_s - *first_packet_s, 1e-6);
}

// Regression for a fuzz_pcap_reader finding: a sensor stamp that steps back closes the
// revolution and re-anchors the file's clock; the re-anchored scan must not be stamped before
// the one already delivered (a raw file re-anchored to start_offset_s, a pcap to a capture
// time within the same millisecond, both went back in time).
TEST(Vlp16Source, ClockStepBackKeepsScansInTimeOrder) {
  const std::string path =
      (std::filesystem::temp_directory_path() / "cinepilot-vlp16-step-back.bin").string();
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    // Two packets 1327 us apart, then one stamped 4 ms before the second.
    const std::uint32_t stamps_us[] = {1'000'000U, 1'001'327U, 997'327U};
    int azimuth = 100;
    for (std::uint32_t stamp : stamps_us) {
      PacketBuilder p(stamp);
      p.azimuths(azimuth, 40).allChannels(2500);
      azimuth += 480;
      const auto bytes = p.vec();
      out.write(reinterpret_cast<const char*>(bytes.data()),
                static_cast<std::streamsize>(bytes.size()));
    }
  }
  SourceOptions options;
  options.start_offset_s = 5.0;
  auto source = makeVlp16Source("vlp16:raw://" + path, {}, options);
  auto first = source->next(0);
  auto second = source->next(0);
  ASSERT_TRUE(first && second);
  EXPECT_FALSE(source->next(0));
  EXPECT_NEAR(first->timestamp_sample, 5.0, 1e-3);
  EXPECT_GE(second->timestamp_sample, first->timestamp);
  EXPECT_GE(second->timestamp, first->timestamp);
  EXPECT_EQ(static_cast<const Vlp16ScanSource&>(*source).decoderCounters().time_jumps, 1u);
  std::filesystem::remove(path);
}

TEST(Vlp16Source, PacedFileWaitsForTheStamp) {
  CINEPILOT_REQUIRE_LIDAR_DATA();
  SourceOptions options;
  options.pace_realtime = true;
  options.start_offset_s = 30.0;  // far in the future of `origin`
  auto source = makeVlp16Source("vlp16:raw://" + test::einrideRaw(), {}, options);
  EXPECT_FALSE(source->next(0.0));
  EXPECT_FALSE(source->next(0.01));
  EXPECT_FALSE(source->exhausted());
  ASSERT_TRUE(source->nextStamp());
  EXPECT_GT(*source->nextStamp(), 30.0);

  SourceOptions now;
  now.pace_realtime = true;
  now.origin = std::chrono::steady_clock::now() - std::chrono::seconds(100);
  auto due = makeVlp16Source("vlp16:raw://" + test::einrideRaw(), {}, now);
  EXPECT_TRUE(due->next(0.0));  // stamp ~0.07 s is long past
}

// ---- live path over loopback ----

int udpSender() { return ::socket(AF_INET, SOCK_DGRAM, 0); }
void sendTo(int fd, std::uint16_t port, const std::vector<std::uint8_t>& payload) {
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(port);
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::sendto(fd, payload.data(), payload.size(), 0, reinterpret_cast<sockaddr*>(&addr),
                     sizeof(addr)),
            static_cast<ssize_t>(payload.size()));
}

TEST(UdpReceiver, BindFailureNamesTheAddress) {
  UdpReceiver::Config config;
  config.address = "203.0.113.7";  // TEST-NET-3: not on this host
  config.port = 0;
  try {
    UdpReceiver rx(config);
    ADD_FAILURE() << "bound a foreign address";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("203.0.113.7"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("errno"), std::string::npos) << e.what();
  }
  config.address = "not-an-ip";
  EXPECT_THROW(UdpReceiver{config}, std::invalid_argument);
}

TEST(UdpReceiver, ReceivesWithTimeout) {
  UdpReceiver::Config config;
  config.address = "127.0.0.1";
  config.port = 0;
  UdpReceiver rx(config);
  ASSERT_NE(rx.port(), 0);
  EXPECT_GT(rx.receiveBufferBytes(), 0);
  EXPECT_FALSE(rx.receive(0.0));
  EXPECT_FALSE(rx.receive(0.02));
  const int fd = udpSender();
  sendTo(fd, rx.port(), std::vector<std::uint8_t>(1206, 7));
  auto d = rx.receive(1.0);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->payload.size(), 1206u);
  EXPECT_EQ(d->payload[10], 7);
  EXPECT_FALSE(d->truncated);
  EXPECT_EQ(d->src_addr, INADDR_LOOPBACK);
  sendTo(fd, rx.port(), std::vector<std::uint8_t>(3000, 1));  // larger than max_datagram_bytes
  d = rx.receive(1.0);
  ASSERT_TRUE(d);
  EXPECT_TRUE(d->truncated);
  ::close(fd);
}

TEST(Vlp16Source, LiveLoopbackDeliversRevolutions) {
  SourceOptions options;
  auto source = makeVlp16Source("vlp16:udp://127.0.0.1:0", {}, options);
  auto* live = dynamic_cast<Vlp16ScanSource*>(source.get());
  ASSERT_NE(live, nullptr);
  ASSERT_TRUE(live->boundPort());
  EXPECT_TRUE(source->isLive());
  EXPECT_FALSE(source->nextStamp());
  EXPECT_FALSE(source->next(0.0));

  // One and a half synthetic turns at 10 Hz starting at 300 deg, sensor clock at 20 min past
  // the hour; a corrupt packet and a position packet in between.
  const int fd = udpSender();
  int azimuth = 30000;
  std::uint32_t stamp = 1'200'000'000U;
  std::size_t sent = 0;
  std::vector<LidarScan> scans;
  for (int i = 0; i < 113; ++i) {
    PacketBuilder packet(stamp);
    packet.azimuths(azimuth, 40).allChannels(2500);
    sendTo(fd, *live->boundPort(), packet.vec());
    ++sent;
    if (i == 40) {
      auto corrupt = packet;
      corrupt.bytes[0] = 0;
      sendTo(fd, *live->boundPort(), corrupt.vec());
      sendTo(fd, *live->boundPort(), std::vector<std::uint8_t>(512, 0));
    }
    azimuth = (azimuth + 480) % 36000;
    stamp += 1327;
    // Read as we go so the socket buffer never overflows.
    while (auto scan = source->next(0.0)) scans.push_back(std::move(*scan));
  }
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (scans.size() < 2 && std::chrono::steady_clock::now() < give_up) {
    if (auto scan = source->next(0.2)) scans.push_back(std::move(*scan));
  }
  ::close(fd);
  ASSERT_EQ(scans.size(), 2u);  // the partial first turn, then the full one
  EXPECT_EQ(scans[0].size(), 150u * 32u);
  EXPECT_EQ(scans[1].size(), 900u * 32u);
  EXPECT_EQ(scans[1].source_packets, 76u);
  const SourceCounters c = source->counters();
  EXPECT_EQ(c.messages, 2u);
  EXPECT_EQ(c.packets, sent + 2);
  EXPECT_EQ(c.bad_packets, 1u);
  EXPECT_EQ(c.skipped, 1u);
  // Stamps on the pipeline clock: sensor time + the smallest observed (receive - sensor), so
  // within the test's run time of now, and never after the receive time.
  const double now_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - options.origin).count();
  EXPECT_LE(scans[1].timestamp, now_s);
  EXPECT_GT(scans[1].timestamp, now_s - 10.0);
  ASSERT_TRUE(live->sensorToPipelineOffset());
  // 900 blocks at 110.592 us (sensor clock), whatever the sending pace was.
  EXPECT_NEAR(scans[1].timestamp - scans[1].timestamp_sample, 900 * 110.592e-6, 2e-3);
}

}  // namespace
}  // namespace cinepilot::drivers
