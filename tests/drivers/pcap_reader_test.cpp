// PcapReader / parseUdpFrame on frames and files built byte by byte in the test: classic pcap
// and pcapng, VLAN tags, Linux cooked capture, non-UDP, fragments, truncation.
#include <pcap/dlt.h>

#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "cinepilot/drivers/pcap_reader.hpp"

namespace cinepilot::drivers {
namespace {

using Bytes = std::vector<std::uint8_t>;

void put16be(Bytes* b, std::uint16_t v) {
  b->push_back(static_cast<std::uint8_t>(v >> 8));
  b->push_back(static_cast<std::uint8_t>(v));
}
void put32le(Bytes* b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b->push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void put16le(Bytes* b, std::uint16_t v) {
  b->push_back(static_cast<std::uint8_t>(v));
  b->push_back(static_cast<std::uint8_t>(v >> 8));
}

// IPv4 + UDP around `payload` (checksums zero: not verified by readers of captures).
Bytes ipUdp(const Bytes& payload, std::uint16_t sport, std::uint16_t dport, std::uint8_t proto = 17,
            std::uint16_t frag = 0x4000, int ip_total_delta = 0) {
  Bytes b;
  const std::uint16_t total = static_cast<std::uint16_t>(20 + 8 + payload.size() + ip_total_delta);
  b.push_back(0x45);
  b.push_back(0);
  put16be(&b, total);
  put16be(&b, 0x1234);
  put16be(&b, frag);
  b.push_back(64);
  b.push_back(proto);
  put16be(&b, 0);
  for (std::uint8_t x : {192, 168, 1, 201}) b.push_back(x);
  for (std::uint8_t x : {255, 255, 255, 255}) b.push_back(x);
  put16be(&b, sport);
  put16be(&b, dport);
  put16be(&b, static_cast<std::uint16_t>(8 + payload.size()));
  put16be(&b, 0);
  b.insert(b.end(), payload.begin(), payload.end());
  return b;
}

Bytes ethernet(const Bytes& ip, std::uint16_t ether_type = 0x0800, int vlan_tags = 0) {
  Bytes b(12, 0xAB);
  for (int i = 0; i < vlan_tags; ++i) {
    put16be(&b, 0x8100);
    put16be(&b, 42);
  }
  put16be(&b, ether_type);
  b.insert(b.end(), ip.begin(), ip.end());
  return b;
}

Bytes payload(std::size_t n, std::uint8_t fill = 0x5A) { return Bytes(n, fill); }

std::optional<UdpPayload> parse(int dlt, const Bytes& frame, bool* not_udp, bool* truncated,
                                std::size_t caplen = SIZE_MAX) {
  return parseUdpFrame(dlt, frame.data(), std::min(caplen, frame.size()), not_udp, truncated);
}

TEST(ParseUdpFrame, EthernetIpv4Udp) {
  bool not_udp = false, truncated = false;
  auto p = parse(DLT_EN10MB, ethernet(ipUdp(payload(1206), 2368, 2368)), &not_udp, &truncated);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->payload.size(), 1206u);
  EXPECT_EQ(p->dst_port, 2368);
  EXPECT_EQ(p->src_addr, (192u << 24) | (168u << 16) | (1u << 8) | 201u);
  // Ethernet padding after a short datagram is not payload.
  Bytes padded = ethernet(ipUdp(payload(4), 1, 2));
  padded.resize(60, 0);
  p = parse(DLT_EN10MB, padded, &not_udp, &truncated);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->payload.size(), 4u);
}

TEST(ParseUdpFrame, VlanTagsAndCookedCapture) {
  bool not_udp = false, truncated = false;
  for (int tags : {1, 2}) {
    auto p = parse(DLT_EN10MB, ethernet(ipUdp(payload(512), 8308, 8308), 0x0800, tags), &not_udp,
                   &truncated);
    ASSERT_TRUE(p) << tags;
    EXPECT_EQ(p->payload.size(), 512u);
  }
  Bytes sll(14, 0);
  put16be(&sll, 0x0800);
  const Bytes ip = ipUdp(payload(100), 5, 2368);
  sll.insert(sll.end(), ip.begin(), ip.end());
  auto p = parse(DLT_LINUX_SLL, sll, &not_udp, &truncated);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->payload.size(), 100u);
  p = parse(DLT_RAW, ip, &not_udp, &truncated);
  ASSERT_TRUE(p);
}

TEST(ParseUdpFrame, BogusIpTotalLengthOfVlp16PositionPackets) {
  // VLP-16 firmware writes 1234 as the IPv4 total length of its 540-byte position datagrams.
  bool not_udp = false, truncated = false;
  auto p = parse(DLT_EN10MB, ethernet(ipUdp(payload(512), 8308, 8308, 17, 0x4000, 1234 - 540)),
                 &not_udp, &truncated);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->payload.size(), 512u);
}

TEST(ParseUdpFrame, NonUdpAndTruncatedAreFlagged) {
  bool not_udp = false, truncated = false;
  EXPECT_FALSE(parse(DLT_EN10MB, ethernet(ipUdp(payload(10), 1, 2), 0x0806), &not_udp, &truncated));
  EXPECT_TRUE(not_udp);  // ARP
  EXPECT_FALSE(parse(DLT_EN10MB, ethernet(ipUdp(payload(10), 1, 2, 6)), &not_udp, &truncated));
  EXPECT_TRUE(not_udp);  // TCP
  EXPECT_FALSE(
      parse(DLT_EN10MB, ethernet(ipUdp(payload(10), 1, 2, 17, 0x2000)), &not_udp, &truncated));
  EXPECT_TRUE(not_udp);  // first fragment
  const Bytes full = ethernet(ipUdp(payload(1206), 2368, 2368));
  for (std::size_t cut : {0u, 5u, 13u, 20u, 33u, 41u, 42u, 600u, 1247u}) {
    EXPECT_FALSE(parse(DLT_EN10MB, full, &not_udp, &truncated, cut)) << cut;
    EXPECT_TRUE(truncated) << cut;
  }
  Bytes bad_udp_len = ethernet(ipUdp(payload(100), 1, 2));
  bad_udp_len[14 + 24] = 0xFF;  // UDP length high byte: longer than the frame
  EXPECT_FALSE(parse(DLT_EN10MB, bad_udp_len, &not_udp, &truncated));
  EXPECT_TRUE(truncated);
  Bytes bad_ihl = ethernet(ipUdp(payload(100), 1, 2));
  bad_ihl[14] = 0x41;  // IHL 4 words < 20 bytes
  EXPECT_FALSE(parse(DLT_EN10MB, bad_ihl, &not_udp, &truncated));
  EXPECT_TRUE(truncated);
  EXPECT_FALSE(parse(DLT_EN10MB + 1000, full, &not_udp, &truncated));
  EXPECT_TRUE(not_udp);
}

// A classic little-endian pcap (microsecond stamps) with the given frames.
std::string writeClassicPcap(const std::string& name, const std::vector<Bytes>& frames,
                             std::uint32_t snaplen = 65535, bool cut_last_record = false) {
  Bytes f;
  put32le(&f, 0xA1B2C3D4);
  put16le(&f, 2);
  put16le(&f, 4);
  put32le(&f, 0);
  put32le(&f, 0);
  put32le(&f, snaplen);
  put32le(&f, DLT_EN10MB);
  std::uint32_t usec = 0;
  for (const Bytes& frame : frames) {
    const std::uint32_t caplen =
        std::min<std::uint32_t>(snaplen, static_cast<std::uint32_t>(frame.size()));
    put32le(&f, 1'700'000'000U);
    put32le(&f, usec);
    put32le(&f, caplen);
    put32le(&f, static_cast<std::uint32_t>(frame.size()));
    f.insert(f.end(), frame.begin(), frame.begin() + caplen);
    usec += 1327;
  }
  // erase, not resize(size() - 100): GCC 12 with -fsanitize=address,undefined cannot see that
  // the file is longer than 100 bytes and warns (-Wstringop-overflow) about resize's zero-fill.
  if (cut_last_record) f.erase(f.end() - 100, f.end());
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
  return path;
}

TEST(PcapReader, ClassicPcapCountsAndTimes) {
  const std::vector<Bytes> frames = {
      ethernet(ipUdp(payload(1206), 2368, 2368)),
      ethernet(ipUdp(payload(10), 1, 2), 0x86DD),  // IPv6 ethertype: skipped
      ethernet(ipUdp(payload(512), 8308, 8308)),
      ethernet(ipUdp(payload(1206), 2368, 2368)),
  };
  const std::string path = writeClassicPcap("classic.pcap", frames);
  PcapReader reader(path);
  EXPECT_EQ(reader.linkType(), DLT_EN10MB);
  std::vector<UdpPayload> got;
  while (auto p = reader.next()) got.push_back(std::move(*p));
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0].payload.size(), 1206u);
  EXPECT_EQ(got[1].payload.size(), 512u);
  ASSERT_TRUE(got[2].capture_time_s);
  // A double at 1.7e9 s resolves ~0.24 us.
  EXPECT_NEAR(*got[2].capture_time_s - *got[0].capture_time_s, 3 * 1327e-6, 1e-6);
  EXPECT_EQ(reader.counters().frames, 4u);
  EXPECT_EQ(reader.counters().non_udp, 1u);
  EXPECT_EQ(reader.counters().truncated, 0u);
}

TEST(PcapReader, SnapLengthAndCutFileAreTruncated) {
  const std::vector<Bytes> frames = {ethernet(ipUdp(payload(1206), 2368, 2368)),
                                     ethernet(ipUdp(payload(1206), 2368, 2368))};
  PcapReader snapped(writeClassicPcap("snapped.pcap", frames, 200));
  EXPECT_FALSE(snapped.next());
  EXPECT_EQ(snapped.counters().truncated, 2u);
  PcapReader cut(writeClassicPcap("cut.pcap", frames, 65535, true));
  EXPECT_TRUE(cut.next());
  EXPECT_FALSE(cut.next());  // the last record is cut short: end of data, counted
  EXPECT_EQ(cut.counters().truncated, 1u);
}

TEST(PcapReader, PcapNg) {
  // Section header, interface description (Ethernet), two enhanced packet blocks.
  Bytes f;
  auto block = [&](std::uint32_t type, const Bytes& body) {
    const std::uint32_t len = static_cast<std::uint32_t>(12 + (body.size() + 3) / 4 * 4);
    put32le(&f, type);
    put32le(&f, len);
    f.insert(f.end(), body.begin(), body.end());
    f.resize(f.size() + ((4 - body.size() % 4) % 4), 0);
    put32le(&f, len);
  };
  Bytes shb;
  put32le(&shb, 0x1A2B3C4D);
  put16le(&shb, 1);
  put16le(&shb, 0);
  put32le(&shb, 0xFFFFFFFF);
  put32le(&shb, 0xFFFFFFFF);
  block(0x0A0D0D0A, shb);
  Bytes idb;
  put16le(&idb, DLT_EN10MB);
  put16le(&idb, 0);
  put32le(&idb, 65535);
  block(1, idb);
  for (int i = 0; i < 2; ++i) {
    const Bytes frame = ethernet(ipUdp(payload(1206, static_cast<std::uint8_t>(i)), 2368, 2368));
    Bytes epb;
    const std::uint64_t ts_us = 1'700'000'000'000'000ULL + 1327ULL * i;  // default: microseconds
    put32le(&epb, 0);
    put32le(&epb, static_cast<std::uint32_t>(ts_us >> 32));
    put32le(&epb, static_cast<std::uint32_t>(ts_us));
    put32le(&epb, static_cast<std::uint32_t>(frame.size()));
    put32le(&epb, static_cast<std::uint32_t>(frame.size()));
    epb.insert(epb.end(), frame.begin(), frame.end());
    block(6, epb);
  }
  const std::string path = ::testing::TempDir() + "/two.pcapng";
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
  PcapReader reader(path);
  auto a = reader.next();
  auto b = reader.next();
  ASSERT_TRUE(a && b);
  EXPECT_FALSE(reader.next());
  EXPECT_EQ(a->payload.size(), 1206u);
  EXPECT_EQ(b->payload[0], 1);
  EXPECT_NEAR(*b->capture_time_s - *a->capture_time_s, 1327e-6, 1e-6);
  EXPECT_NEAR(*a->capture_time_s, 1.7e9, 1.0);
}

TEST(PcapReader, NotACaptureThrows) {
  const std::string path = ::testing::TempDir() + "/garbage.pcap";
  std::ofstream(path) << "definitely not a capture file";
  EXPECT_THROW(PcapReader{path}, std::runtime_error);
  EXPECT_THROW(PcapReader{"/nonexistent/file.pcap"}, std::runtime_error);
}

}  // namespace
}  // namespace cinepilot::drivers
