// Vlp16Decoder on packets built in the test: exact coordinates and times from the manual's
// formulas, dual-return selection, revolution cuts, hour rollover, and bad input.
#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "cinepilot/drivers/vlp16_decoder.hpp"
#include "vlp16_test_util.hpp"

namespace cinepilot::drivers {
namespace {

using test::PacketBuilder;

constexpr double kDeg = std::numbers::pi / 180.0;
// The manual's table 9-1, in firing order: written out here again on purpose.
constexpr double kElevationDeg[16] = {-15, 1, -13, 3, -11, 5, -9, 7, -7, 9, -5, 11, -3, 13, -1, 15};

// Closed form from the manual: azimuth interpolated by time within the block's 110.592 us.
double expectedAzimuthDeg(int block_azimuth_cdeg, int gap_cdeg, int firing, int laser) {
  const double t_us = 55.296 * firing + 2.304 * laser;
  return std::fmod((block_azimuth_cdeg + gap_cdeg * t_us / 110.592) / 100.0, 360.0);
}

TEST(Vlp16DecoderConfig, DefaultIsValid) { EXPECT_FALSE(Vlp16Decoder::Config().validate()); }

TEST(Vlp16DecoderConfig, InvalidFieldsNamed) {
  Vlp16Decoder::Config c;
  c.min_range_m = 5;
  c.max_range_m = 2;
  ASSERT_TRUE(c.validate());
  EXPECT_NE(c.validate()->find("max_range_m"), std::string::npos);
  EXPECT_THROW(Vlp16Decoder{c}, std::invalid_argument);
  c = Vlp16Decoder::Config();
  c.cut_azimuth_deg = 360;
  ASSERT_TRUE(c.validate());
  EXPECT_NE(c.validate()->find("cut_azimuth_deg"), std::string::npos);
}

TEST(Vlp16Decoder, TablesMatchManual) {
  for (int i = 0; i < 16; ++i) {
    EXPECT_EQ(kVlp16ElevationDeg[i], kElevationDeg[i]) << i;
    // Ring = rank of the elevation.
    int rank = 0;
    for (int j = 0; j < 16; ++j) rank += kElevationDeg[j] < kElevationDeg[i];
    EXPECT_EQ(vlp16Ring(i), rank) << i;
  }
  EXPECT_DOUBLE_EQ(16 * kVlp16LaserCycleUs + kVlp16RechargeUs, kVlp16FiringCycleUs);
}

TEST(Vlp16Decoder, SyntheticPacketExactCoordinatesAndTimes) {
  constexpr std::uint32_t kStampUs = 1'234'567;
  constexpr int kStart = 9000;  // 90.00 deg
  constexpr int kStep = 40;     // 0.4 deg per block: 10 Hz
  PacketBuilder packet(kStampUs);
  packet.azimuths(kStart, kStep);
  // A few channels with known distances; everything else 0 (no return).
  struct Channel {
    int block, firing, laser;
    std::uint16_t distance;
    std::uint8_t refl;
  };
  const Channel channels[] = {
      {0, 0, 0, 5000, 10},     // 10 m, -15 deg, first firing of the packet
      {0, 1, 15, 2500, 20},    // 5 m, +15 deg, second firing sequence of block 0
      {5, 0, 7, 12345, 30},    // 24.69 m
      {11, 1, 14, 40000, 40},  // 80 m, last block: extrapolated azimuth step
  };
  for (const Channel& c : channels) packet.channel(c.block, c.firing, c.laser, c.distance, c.refl);

  Vlp16Decoder decoder;
  std::vector<Vlp16Point> points;
  double start_s = 0;
  ASSERT_EQ(decoder.decodePacket(packet.vec(), &points, &start_s), Vlp16PacketKind::kData);
  EXPECT_DOUBLE_EQ(start_s, kStampUs * 1e-6);
  ASSERT_EQ(points.size(), 4u);
  EXPECT_EQ(decoder.counters().no_return_points, 12u * 32u - 4u);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Channel& c = channels[i];
    const Vlp16Point& p = points[i];
    const double r = c.distance * 0.002;
    const double a = expectedAzimuthDeg(kStart + kStep * c.block, kStep, c.firing, c.laser) * kDeg;
    const double w = kElevationDeg[c.laser] * kDeg;
    EXPECT_NEAR(p.x_m, r * std::cos(w) * std::sin(a), 1e-5) << i;
    EXPECT_NEAR(p.y_m, r * std::cos(w) * std::cos(a), 1e-5) << i;
    EXPECT_NEAR(p.z_m, r * std::sin(w), 1e-5) << i;
    EXPECT_NEAR(p.range_m, r, 1e-6);
    EXPECT_EQ(p.intensity, c.refl);
    EXPECT_EQ(p.laser_id, c.laser);
    EXPECT_EQ(p.ring, vlp16Ring(c.laser));
    const double t_us = kStampUs + 55.296 * (2 * c.block + c.firing) + 2.304 * c.laser;
    EXPECT_NEAR(p.time_s * 1e6, t_us, 1e-3) << i;
  }
  // The first point: azimuth exactly the block's, 10 m at -15 deg.
  EXPECT_NEAR(points[0].azimuth_deg, 90.0, 1e-6);
  EXPECT_NEAR(points[0].x_m, 10 * std::cos(15 * kDeg), 1e-5);
  EXPECT_NEAR(points[0].y_m, 0.0, 1e-5);
  // The second: half a block later (55.296 + 15 * 2.304 us of 110.592 us).
  EXPECT_NEAR(points[1].azimuth_deg, 90.0 + 0.4 * (55.296 + 34.56) / 110.592, 1e-5);

  // FLU conversion in the pipeline message.
  Vlp16Revolution revolution;
  revolution.points = points;
  const LidarScan scan = toLidarScan(revolution, 100.0);
  ASSERT_EQ(scan.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_FLOAT_EQ(scan.points_L[i].x(), points[i].y_m);
    EXPECT_FLOAT_EQ(scan.points_L[i].y(), -points[i].x_m);
    EXPECT_FLOAT_EQ(scan.points_L[i].z(), points[i].z_m);
    EXPECT_EQ(scan.is_hit[i], 1);
    EXPECT_NEAR(scan.pointTime(i), points[i].time_s + 100.0, 1e-9);
  }
  EXPECT_NEAR(scan.timestamp_sample, kStampUs * 1e-6 + 100.0, 1e-9);
  EXPECT_FLOAT_EQ(scan.time_offset_s[0], 0.0f);
}

TEST(Vlp16Decoder, VerticalOffsetsOptional) {
  PacketBuilder packet;
  packet.azimuths(0, 40).channel(0, 0, 0, 5000, 1);
  Vlp16Decoder::Config config;
  config.apply_vertical_offsets = true;
  Vlp16Decoder with(config), without;
  std::vector<Vlp16Point> a, b;
  with.decodePacket(packet.vec(), &a);
  without.decodePacket(packet.vec(), &b);
  ASSERT_EQ(a.size(), 1u);
  EXPECT_NEAR(a[0].z_m - b[0].z_m, 0.0112, 1e-6);
}

TEST(Vlp16Decoder, AzimuthWrapInsidePacketInterpolatesModulo360) {
  PacketBuilder packet;
  packet.azimuths(35980, 40).allChannels(5000);  // 359.80, 0.20, 0.60, ...
  Vlp16Decoder decoder;
  std::vector<Vlp16Point> points;
  ASSERT_EQ(decoder.decodePacket(packet.vec(), &points), Vlp16PacketKind::kData);
  for (const Vlp16Point& p : points) {
    ASSERT_GE(p.azimuth_deg, 0.0f);
    ASSERT_LT(p.azimuth_deg, 360.0f);
  }
  // Block 0, second firing, laser 0: 359.80 + 0.2 = 360.00 -> 0.
  const Vlp16Point& p = points[16];
  EXPECT_EQ(p.block, 0);
  EXPECT_EQ(p.firing, 1);
  EXPECT_NEAR(std::fmod(p.azimuth_deg + 180.0, 360.0) - 180.0, 0.0, 1e-4);
}

TEST(Vlp16Decoder, DualReturnSelectionAndNextDistinctAzimuth) {
  PacketBuilder packet(0, kVlp16ReturnDual);
  packet.azimuths(1000, 40, /*dual=*/true);  // pairs: 10.00, 10.00, 10.40, 10.40, ...
  for (int b = 0; b < 12; ++b) {
    // even block = last return (20 m), odd block = strongest (10 m)
    packet.channel(b, 1, 0, b % 2 == 0 ? 10000 : 5000, static_cast<std::uint8_t>(b));
  }
  auto decode = [&](Vlp16DualReturn which) {
    Vlp16Decoder::Config config;
    config.dual_return = which;
    Vlp16Decoder decoder(config);
    std::vector<Vlp16Point> points;
    EXPECT_EQ(decoder.decodePacket(packet.vec(), &points), Vlp16PacketKind::kData);
    return points;
  };
  const auto strongest = decode(Vlp16DualReturn::kStrongest);
  const auto last = decode(Vlp16DualReturn::kLast);
  const auto both = decode(Vlp16DualReturn::kBoth);
  ASSERT_EQ(strongest.size(), 6u);
  ASSERT_EQ(last.size(), 6u);
  ASSERT_EQ(both.size(), 12u);
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(strongest[k].range_m, 10.0, 1e-6);
    EXPECT_EQ(strongest[k].block, 2 * k + 1);
    EXPECT_NEAR(last[k].range_m, 20.0, 1e-6);
    // Firing 1, laser 0 of pair k: half-way to the next distinct azimuth (+0.2 deg), not to
    // the twin block's identical one.
    EXPECT_NEAR(strongest[k].azimuth_deg, 10.0 + 0.4 * k + 0.2, 1e-5) << k;
    // Dual mode: the packet holds 12 firing sequences (pairs share them).
    EXPECT_NEAR(strongest[k].time_s * 1e6, 55.296 * (2 * k + 1), 1e-3);
    EXPECT_DOUBLE_EQ(strongest[k].time_s, last[k].time_s);
  }
  for (std::size_t i = 1; i < both.size(); ++i) EXPECT_GE(both[i].time_s, both[i - 1].time_s);
}

TEST(Vlp16Decoder, RevolutionsCutAtAzimuthWrap) {
  Vlp16Decoder decoder;
  std::vector<Vlp16Revolution> done;
  // 10 Hz: 0.4 deg per block, 4.8 deg per packet, 1327.104 us per packet. Start at 300 deg,
  // go 1.5 turns.
  constexpr int kPackets = 113;  // 113 * 4.8 = 542.4 deg
  int azimuth = 30000;
  double stamp_us = 1000;
  for (int i = 0; i < kPackets; ++i) {
    PacketBuilder packet(static_cast<std::uint32_t>(stamp_us));
    packet.azimuths(azimuth, 40).allChannels(2500);
    ASSERT_EQ(decoder.push(packet.vec(), &done), Vlp16PacketKind::kData);
    azimuth = (azimuth + 480) % 36000;
    stamp_us += 12 * 110.592;
  }
  // 300 -> 360: 60 deg = 12.5 packets; then 360 deg = 75 packets; then the rest.
  ASSERT_EQ(done.size(), 2u);
  EXPECT_FALSE(done[0].starts_at_cut);
  EXPECT_TRUE(done[0].ends_at_cut);
  EXPECT_TRUE(done[1].complete());
  EXPECT_EQ(done[0].points.size(), 150u * 32u);  // 60 deg / 0.4 deg per block
  EXPECT_EQ(done[1].points.size(), 900u * 32u);  // one full turn: 900 blocks
  EXPECT_EQ(done[1].packets, 76u);               // 75 packets' worth, split over 76 packets
  for (const Vlp16Revolution& r : done) {
    for (std::size_t i = 1; i < r.points.size(); ++i) {
      ASSERT_GE(r.points[i].time_s, r.points[i - 1].time_s);
    }
  }
  // The last point of revolution 0 precedes the first of revolution 1.
  EXPECT_LT(done[0].points.back().time_s, done[1].points.front().time_s);
  auto last = decoder.flush();
  ASSERT_TRUE(last);
  EXPECT_FALSE(last->ends_at_cut);
  EXPECT_TRUE(last->starts_at_cut);
  EXPECT_EQ(done[0].points.size() + done[1].points.size() + last->points.size(),
            static_cast<std::size_t>(kPackets) * 384u);
  EXPECT_EQ(decoder.counters().revolutions, 3u);
  EXPECT_EQ(last->sequence, 2u);
  EXPECT_FALSE(decoder.flush());
}

TEST(Vlp16Decoder, CutAzimuthConfigurable) {
  Vlp16Decoder::Config config;
  config.cut_azimuth_deg = 180.0;
  Vlp16Decoder decoder(config);
  std::vector<Vlp16Revolution> done;
  int azimuth = 17000;
  for (int i = 0; i < 5; ++i) {
    PacketBuilder packet(static_cast<std::uint32_t>(i * 1327));
    packet.azimuths(azimuth, 40).allChannels(2500);
    decoder.push(packet.vec(), &done);
    azimuth += 480;
  }
  ASSERT_EQ(done.size(), 1u);
  EXPECT_NEAR(done[0].points.back().azimuth_deg, 179.96, 0.5);
}

TEST(Vlp16Decoder, StoppedMotorRevolutionsStayBounded) {
  Vlp16Decoder::Config config;
  config.max_revolution_packets = 50;
  Vlp16Decoder decoder(config);
  std::vector<Vlp16Revolution> done;
  for (int i = 0; i < 120; ++i) {
    PacketBuilder packet(static_cast<std::uint32_t>(i * 1327));
    packet.azimuths(12345, 0).allChannels(2500);  // one azimuth: the head does not turn
    decoder.push(packet.vec(), &done);
  }
  ASSERT_EQ(done.size(), 2u);
  EXPECT_EQ(done[0].packets, 50u);
  EXPECT_FALSE(done[0].complete());
  EXPECT_EQ(decoder.counters().forced_cuts, 2u);
  auto rest = decoder.flush();
  ASSERT_TRUE(rest);
  EXPECT_EQ(rest->packets, 20u);
}

TEST(Vlp16Decoder, HourRolloverIsMonotonic) {
  Vlp16Decoder decoder;
  std::vector<Vlp16Point> points;
  double t0 = 0, t1 = 0;
  PacketBuilder a(3'599'999'500U), b(827U);
  a.azimuths(100, 40).allChannels(2500);
  b.azimuths(580, 40).allChannels(2500);
  decoder.decodePacket(a.vec(), &points, &t0);
  decoder.decodePacket(b.vec(), &points, &t1);
  EXPECT_EQ(decoder.counters().hour_rollovers, 1u);
  EXPECT_NEAR(t1 - t0, (500 + 827) * 1e-6, 1e-9);
  for (std::size_t i = 1; i < points.size(); ++i) ASSERT_GE(points[i].time_s, points[i - 1].time_s);
}

TEST(Vlp16Decoder, ClockJumpBackClosesRevolution) {
  Vlp16Decoder decoder;
  std::vector<Vlp16Revolution> done;
  PacketBuilder a(600'000'000U), b(100'000'000U);
  a.azimuths(100, 40).allChannels(2500);
  b.azimuths(580, 40).allChannels(2500);
  decoder.push(a.vec(), &done);
  decoder.push(b.vec(), &done);
  EXPECT_EQ(decoder.counters().time_jumps, 1u);
  ASSERT_EQ(done.size(), 1u);
  EXPECT_FALSE(done[0].ends_at_cut);
}

// Regression for the fuzz_vlp16_decoder finding: a stamp that goes back by milliseconds (a
// corrupt stamp 4 ms ahead of its successor, far below the old 1 s threshold) or that lands
// inside the previous packet's firings must close the revolution, never interleave times.
void expectTimesNonDecreasing(const std::vector<Vlp16Revolution>& revolutions) {
  for (const Vlp16Revolution& r : revolutions) {
    for (std::size_t i = 1; i < r.points.size(); ++i) {
      ASSERT_GE(r.points[i].time_s, r.points[i - 1].time_s) << "revolution " << r.sequence;
    }
  }
}

TEST(Vlp16Decoder, SmallStepBackClosesRevolution) {
  Vlp16Decoder decoder;
  std::vector<Vlp16Revolution> done;
  // b, c continue a normally (1327 us apart); d's stamp is 4 ms before c's.
  PacketBuilder a(1'000'000U), b(1'001'327U), c(1'002'654U), d(998'654U);
  a.azimuths(100, 40).allChannels(2500);
  b.azimuths(580, 40).allChannels(2500);
  c.azimuths(1060, 40).allChannels(2500);
  d.azimuths(1540, 40).allChannels(2500);
  for (const auto* p : {&a, &b, &c, &d}) decoder.push(p->vec(), &done);
  EXPECT_EQ(decoder.counters().time_jumps, 1u);
  ASSERT_EQ(done.size(), 1u);  // a, b, c closed at d
  EXPECT_EQ(done[0].packets, 3u);
  auto rest = decoder.flush();
  ASSERT_TRUE(rest);
  EXPECT_EQ(rest->packets, 1u);  // d starts the next revolution: kept, not dropped
  done.push_back(std::move(*rest));
  expectTimesNonDecreasing(done);
}

TEST(Vlp16Decoder, OverlappingStampClosesRevolution) {
  Vlp16Decoder decoder;
  std::vector<Vlp16Revolution> done;
  // b starts 500 us after a, inside a's 1.3 ms of firings: a later stamp, yet b's first
  // points are earlier than a's last ones.
  PacketBuilder a(2'000'000U), b(2'000'500U);
  a.azimuths(100, 40).allChannels(2500);
  b.azimuths(580, 40).allChannels(2500);
  decoder.push(a.vec(), &done);
  decoder.push(b.vec(), &done);
  EXPECT_EQ(decoder.counters().time_jumps, 1u);
  ASSERT_EQ(done.size(), 1u);
  auto rest = decoder.flush();
  ASSERT_TRUE(rest);
  done.push_back(std::move(*rest));
  expectTimesNonDecreasing(done);
}

TEST(Vlp16Decoder, BackToBackPacketsAreNoTimeJump) {
  // The normal spacing (one packet duration, 1327 us, rounded down to whole microseconds)
  // must not count as overlapping.
  Vlp16Decoder decoder;
  std::vector<Vlp16Revolution> done;
  for (int k = 0; k < 5; ++k) {
    PacketBuilder p(3'000'000U + 1327U * static_cast<std::uint32_t>(k));
    p.azimuths(100 + 480 * k, 40).allChannels(2500);
    decoder.push(p.vec(), &done);
  }
  EXPECT_EQ(decoder.counters().time_jumps, 0u);
  EXPECT_TRUE(done.empty());
}

TEST(Vlp16Decoder, RangeLimitsAndNoReturn) {
  PacketBuilder packet;
  packet.azimuths(0, 40);
  packet.channel(0, 0, 0, 0, 0);      // no return
  packet.channel(0, 0, 1, 400, 1);    // 0.8 m < 1 m
  packet.channel(0, 0, 2, 500, 1);    // 1.0 m: kept (limit inclusive)
  packet.channel(0, 0, 3, 50000, 1);  // 100 m: kept
  packet.channel(0, 0, 4, 50001, 1);  // 100.002 m: dropped
  Vlp16Decoder decoder;
  std::vector<Vlp16Point> points;
  decoder.decodePacket(packet.vec(), &points);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[0].laser_id, 2);
  EXPECT_EQ(points[1].laser_id, 3);
  EXPECT_EQ(decoder.counters().out_of_range_points, 2u);
  EXPECT_EQ(decoder.counters().no_return_points, 384u - 4u);
}

TEST(Vlp16Decoder, BadPacketsCountedAndDropped) {
  Vlp16Decoder decoder;
  std::vector<Vlp16Revolution> done;
  const PacketBuilder good = PacketBuilder().azimuths(0, 40).allChannels(2500);

  auto bad_flag = good;
  bad_flag.bytes[7 * 100 + 1] = 0xDD;  // the HDL-64 lower-bank flag
  auto bad_azimuth = good;
  bad_azimuth.azimuth(3, 36000);
  auto bad_jump = good;
  bad_jump.azimuth(6, 20000);  // 200 deg step inside a packet
  auto bad_mode = good;
  bad_mode.bytes[1204] = 0x00;
  auto bad_product = good;
  bad_product.bytes[1205] = 0x28;  // VLP-32C
  auto bad_stamp = good;
  bad_stamp.stamp(3'600'000'000U);
  auto bad_dual = PacketBuilder(0, kVlp16ReturnDual).azimuths(0, 40, false);  // pairs differ

  EXPECT_EQ(decoder.push(bad_flag.vec(), &done), Vlp16PacketKind::kBad);
  EXPECT_EQ(decoder.push(bad_azimuth.vec(), &done), Vlp16PacketKind::kBad);
  EXPECT_EQ(decoder.push(bad_jump.vec(), &done), Vlp16PacketKind::kBad);
  EXPECT_EQ(decoder.push(bad_mode.vec(), &done), Vlp16PacketKind::kBad);
  EXPECT_EQ(decoder.push(bad_product.vec(), &done), Vlp16PacketKind::kBad);
  EXPECT_EQ(decoder.push(bad_stamp.vec(), &done), Vlp16PacketKind::kBad);
  EXPECT_EQ(decoder.push(bad_dual.vec(), &done), Vlp16PacketKind::kBad);
  for (std::size_t size : {0u, 1u, 100u, 511u, 513u, 1205u, 1207u, 1248u, 4000u}) {
    std::vector<std::uint8_t> payload(size, 0xFF);
    EXPECT_EQ(decoder.push(payload, &done), Vlp16PacketKind::kBad) << size;
  }
  std::vector<std::uint8_t> position(512, 0);
  EXPECT_EQ(decoder.push(position, &done), Vlp16PacketKind::kPosition);

  const auto& c = decoder.counters();
  EXPECT_EQ(c.bad_flag, 1u);
  EXPECT_EQ(c.bad_azimuth, 3u);
  EXPECT_EQ(c.bad_factory, 3u);
  EXPECT_EQ(c.bad_size, 9u);
  EXPECT_EQ(c.bad_packets, 16u);
  EXPECT_EQ(c.position_packets, 1u);
  EXPECT_EQ(c.data_packets, 0u);
  EXPECT_EQ(c.points, 0u);
  EXPECT_TRUE(done.empty());
  EXPECT_FALSE(decoder.flush());

  // The legacy product id is accepted by default and refused on request.
  auto legacy = good;
  legacy.bytes[1205] = kVlp16LegacyProductId;
  EXPECT_EQ(decoder.push(legacy.vec(), &done), Vlp16PacketKind::kData);
  Vlp16Decoder::Config strict;
  strict.accept_legacy_product_id = false;
  Vlp16Decoder strict_decoder(strict);
  EXPECT_EQ(strict_decoder.push(legacy.vec(), &done), Vlp16PacketKind::kBad);
}

TEST(Vlp16Decoder, RandomAndMutatedPacketsNeverCrash) {
  std::mt19937 rng(20261215);
  std::uniform_int_distribution<int> byte(0, 255);
  Vlp16Decoder decoder;
  std::vector<Vlp16Revolution> done;
  const PacketBuilder good = PacketBuilder().azimuths(0, 40).allChannels(2500);
  std::uint64_t offered = 0;
  for (int i = 0; i < 3000; ++i) {
    // Random sizes around the real ones, random content.
    std::vector<std::uint8_t> payload(
        static_cast<std::size_t>(std::uniform_int_distribution<int>(0, 1300)(rng)));
    for (auto& b : payload) b = static_cast<std::uint8_t>(byte(rng));
    decoder.push(payload, &done);
    // A good packet with a few random bytes flipped (distances, flags, azimuths, stamp).
    auto mutated = good;
    for (int k = 0; k < 3; ++k) {
      mutated.bytes[std::uniform_int_distribution<int>(0, 1205)(rng)] =
          static_cast<std::uint8_t>(byte(rng));
    }
    decoder.push(mutated.vec(), &done);
    offered += 2;
  }
  if (auto last = decoder.flush()) done.push_back(std::move(*last));
  const auto& c = decoder.counters();
  EXPECT_EQ(c.packets, offered);
  EXPECT_EQ(c.data_packets + c.position_packets + c.bad_packets, offered);
  EXPECT_GT(c.bad_packets, 3000u);  // nearly every random payload
  EXPECT_GT(c.data_packets, 0u);    // mutations that only touched distances
  for (const Vlp16Revolution& r : done) {
    for (const Vlp16Point& p : r.points) {
      ASSERT_TRUE(std::isfinite(p.x_m) && std::isfinite(p.y_m) && std::isfinite(p.z_m));
      ASSERT_GE(p.range_m, 1.0f);
      ASSERT_LE(p.range_m, 100.0f);
    }
  }
}

}  // namespace
}  // namespace cinepilot::drivers
