#include "cinepilot/drivers/vlp16_decoder.hpp"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace cinepilot::drivers {
namespace {

constexpr int kBlockBytes = 100;
constexpr int kStampOffset = 1200;
constexpr int kReturnModeOffset = 1204;
constexpr int kProductIdOffset = 1205;
constexpr std::int64_t kHourUs = 3'600'000'000LL;
constexpr double kGroupDurationUs = 2 * kVlp16FiringCycleUs;  // two firing sequences
constexpr double kDegToRad = std::numbers::pi / 180.0;

std::uint16_t readU16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::uint32_t readU32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

// Per-laser trigonometry, computed once.
struct LaserTables {
  std::array<double, 16> cos_elevation{};
  std::array<double, 16> sin_elevation{};
  LaserTables() {
    for (int i = 0; i < 16; ++i) {
      cos_elevation[i] = std::cos(kVlp16ElevationDeg[i] * kDegToRad);
      sin_elevation[i] = std::sin(kVlp16ElevationDeg[i] * kDegToRad);
    }
  }
};
const LaserTables& laserTables() {
  static const LaserTables tables;
  return tables;
}

}  // namespace

std::optional<std::string> Vlp16DecoderConfig::validate() const {
  std::ostringstream err;
  if (!(min_range_m >= 0.0)) {
    err << "min_range_m = " << min_range_m << " must be >= 0";
  } else if (!(max_range_m > min_range_m)) {
    err << "max_range_m = " << max_range_m << " must be > min_range_m = " << min_range_m;
  } else if (!(cut_azimuth_deg >= 0.0 && cut_azimuth_deg < 360.0)) {
    err << "cut_azimuth_deg = " << cut_azimuth_deg << " must be in [0, 360)";
  } else if (!(max_block_step_deg > 0.0 && max_block_step_deg < 180.0)) {
    err << "max_block_step_deg = " << max_block_step_deg << " must be in (0, 180)";
  } else if (max_revolution_packets < 2) {
    err << "max_revolution_packets = " << max_revolution_packets << " must be >= 2";
  } else {
    return std::nullopt;
  }
  return "Vlp16Decoder::Config: " + err.str();
}

Vlp16Decoder::Vlp16Decoder(const Config& config) : config_(config) {
  if (auto err = config_.validate()) throw std::invalid_argument(*err);
  cut_cdeg_ = static_cast<int>(std::lround(config_.cut_azimuth_deg * 100.0)) % 36000;
}

void Vlp16Decoder::reset() {
  last_stamp_us_.reset();
  hour_base_us_ = 0;
  last_packet_end_s_.reset();
  last_packet_start_s_.reset();
  current_ = Vlp16Revolution();
  current_open_ = false;
  last_block_azimuth_cdeg_.reset();
}

double Vlp16Decoder::unwrapStamp(std::uint32_t stamp_us) {
  if (last_stamp_us_) {
    const std::int64_t diff =
        static_cast<std::int64_t>(stamp_us) - static_cast<std::int64_t>(*last_stamp_us_);
    if (diff < -kHourUs / 2) {
      hour_base_us_ += kHourUs;
      ++counters_.hour_rollovers;
    }
  }
  last_stamp_us_ = stamp_us;
  return static_cast<double>(hour_base_us_ + static_cast<std::int64_t>(stamp_us)) * 1e-6;
}

bool Vlp16Decoder::crossesCut(int previous_cdeg, int current_cdeg) const {
  const int p = (previous_cdeg - cut_cdeg_ + 36000) % 36000;
  const int q = (current_cdeg - cut_cdeg_ + 36000) % 36000;
  return q < p;
}

void Vlp16Decoder::startRevolution(bool at_cut, double time_s) {
  current_ = Vlp16Revolution();
  current_.sequence = next_sequence_;
  current_.starts_at_cut = at_cut;
  current_.first_block_time_s = time_s;
  current_.last_block_time_s = time_s;
  current_open_ = true;
}

namespace {

// A group of two firing sequences sharing one block azimuth (a block; in dual mode a block
// pair), after decoding: where its points start in the output and when it fired.
struct Group {
  int azimuth_cdeg = 0;
  std::size_t first_point = 0;
  double time_s = 0;
};

}  // namespace

// Shared by decodePacket and push. Returns the kind; on kData appends points to *out and the
// groups to *groups, and sets *time_jump when the stamp went back by more than 1 s.
static Vlp16PacketKind decodeInto(const Vlp16Decoder::Config& config,
                                  Vlp16Decoder::Counters* counters,
                                  std::span<const std::uint8_t> payload,
                                  std::vector<Vlp16Point>* out, std::vector<Group>* groups,
                                  std::uint32_t* stamp_us, bool* dual) {
  ++counters->packets;
  if (payload.size() == kVlp16PositionPacketBytes) {
    ++counters->position_packets;
    return Vlp16PacketKind::kPosition;
  }
  auto bad = [&](std::uint64_t* reason) {
    ++*reason;
    ++counters->bad_packets;
    return Vlp16PacketKind::kBad;
  };
  if (payload.size() != kVlp16DataPacketBytes) return bad(&counters->bad_size);
  const std::uint8_t* p = payload.data();

  const std::uint8_t return_mode = p[kReturnModeOffset];
  const std::uint8_t product = p[kProductIdOffset];
  const std::uint32_t stamp = readU32(p + kStampOffset);
  const bool legacy = product == kVlp16LegacyProductId && config.accept_legacy_product_id;
  if ((return_mode != kVlp16ReturnStrongest && return_mode != kVlp16ReturnLast &&
       return_mode != kVlp16ReturnDual) ||
      (product != kVlp16ProductId && !legacy) || stamp >= 3'600'000'000U) {
    return bad(&counters->bad_factory);
  }

  std::array<int, kVlp16BlocksPerPacket> azimuth{};
  for (int b = 0; b < kVlp16BlocksPerPacket; ++b) {
    const std::uint8_t* block = p + b * kBlockBytes;
    if (block[0] != 0xFF || block[1] != 0xEE) return bad(&counters->bad_flag);
    azimuth[b] = readU16(block + 2);
    if (azimuth[b] >= 36000) return bad(&counters->bad_azimuth);
  }
  const bool is_dual = return_mode == kVlp16ReturnDual;
  const int blocks_per_group = is_dual ? 2 : 1;
  const int n_groups = kVlp16BlocksPerPacket / blocks_per_group;
  std::array<int, kVlp16BlocksPerPacket> group_azimuth{};
  std::array<int, kVlp16BlocksPerPacket> gap{};
  for (int g = 0; g < n_groups; ++g) {
    group_azimuth[g] = azimuth[g * blocks_per_group];
    // Both blocks of a dual-return pair describe the same firings.
    if (is_dual && azimuth[2 * g + 1] != azimuth[2 * g]) return bad(&counters->bad_azimuth);
  }
  const int max_step_cdeg = static_cast<int>(config.max_block_step_deg * 100.0);
  for (int g = 0; g + 1 < n_groups; ++g) {
    gap[g] = (group_azimuth[g + 1] - group_azimuth[g] + 36000) % 36000;
    if (gap[g] > max_step_cdeg) return bad(&counters->bad_azimuth);
  }
  // The last group has no successor inside the packet: assume the same rotation speed.
  gap[n_groups - 1] = gap[n_groups - 2];

  ++counters->data_packets;
  if (legacy) ++counters->legacy_product_packets;
  *stamp_us = stamp;
  *dual = is_dual;

  const LaserTables& tables = laserTables();
  // Which blocks of a group to read: single -> the one block; dual -> per the selection.
  int first_sub = 0, last_sub = 0;
  if (is_dual) {
    switch (config.dual_return) {
      case Vlp16DualReturn::kLast:
        first_sub = last_sub = 0;
        break;
      case Vlp16DualReturn::kStrongest:
        first_sub = last_sub = 1;
        break;
      case Vlp16DualReturn::kBoth:
        first_sub = 0;
        last_sub = 1;
        break;
    }
  }
  for (int g = 0; g < n_groups; ++g) {
    groups->push_back(Group{group_azimuth[g], out->size(), 0.0});
    for (int half = 0; half < 2; ++half) {
      for (int laser = 0; laser < kVlp16LasersPerFiring; ++laser) {
        const double offset_us = kGroupDurationUs * g + vlp16FiringOffsetUs(half, laser);
        const double azimuth_cdeg_f =
            group_azimuth[g] + gap[g] * (vlp16FiringOffsetUs(half, laser) / kGroupDurationUs);
        double azimuth_deg = azimuth_cdeg_f * 0.01;
        if (azimuth_deg >= 360.0) azimuth_deg -= 360.0;
        // Interleave dual returns per firing so point times stay non-decreasing.
        std::uint16_t even_distance = 0;
        std::uint8_t even_intensity = 0;
        for (int sub = first_sub; sub <= last_sub; ++sub) {
          const int b = g * blocks_per_group + sub;
          const std::uint8_t* channel = p + b * kBlockBytes + 4 + (half * 16 + laser) * 3;
          const std::uint16_t distance = readU16(channel);
          const std::uint8_t intensity = channel[2];
          if (sub == 0) {
            even_distance = distance;
            even_intensity = intensity;
          } else if (first_sub == 0 && distance == even_distance && intensity == even_intensity &&
                     distance != 0) {
            ++counters->duplicate_points;
            continue;
          }
          if (distance == 0) {
            ++counters->no_return_points;
            continue;
          }
          const double range_m = distance * kVlp16DistanceUnitM;
          if (range_m < config.min_range_m || range_m > config.max_range_m) {
            ++counters->out_of_range_points;
            continue;
          }
          const double a = azimuth_deg * kDegToRad;
          const double horizontal_m = range_m * tables.cos_elevation[laser];
          double z_m = range_m * tables.sin_elevation[laser];
          if (config.apply_vertical_offsets) z_m += kVlp16VerticalOffsetMm[laser] * 1e-3;
          Vlp16Point point;
          point.x_m = static_cast<float>(horizontal_m * std::sin(a));
          point.y_m = static_cast<float>(horizontal_m * std::cos(a));
          point.z_m = static_cast<float>(z_m);
          point.range_m = static_cast<float>(range_m);
          point.azimuth_deg = static_cast<float>(azimuth_deg);
          point.time_s = offset_us * 1e-6;  // relative for now; made absolute by the caller
          point.intensity = intensity;
          point.laser_id = static_cast<std::uint8_t>(laser);
          point.ring = vlp16Ring(laser);
          point.block = static_cast<std::uint8_t>(b);
          point.firing = static_cast<std::uint8_t>(half);
          out->push_back(point);
          ++counters->points;
        }
      }
    }
  }
  return Vlp16PacketKind::kData;
}

Vlp16PacketKind Vlp16Decoder::decodePacket(std::span<const std::uint8_t> payload,
                                           std::vector<Vlp16Point>* out,
                                           double* packet_start_time_s) {
  std::vector<Group> groups;
  const std::size_t first = out->size();
  std::uint32_t stamp = 0;
  bool dual = false;
  const Vlp16PacketKind kind =
      decodeInto(config_, &counters_, payload, out, &groups, &stamp, &dual);
  if (kind != Vlp16PacketKind::kData) return kind;
  const double start_s = unwrapStamp(stamp);
  for (std::size_t i = first; i < out->size(); ++i) (*out)[i].time_s += start_s;
  last_packet_start_s_ = start_s;
  last_packet_end_s_ = start_s + kGroupDurationUs * 1e-6 * static_cast<double>(groups.size());
  if (packet_start_time_s) *packet_start_time_s = start_s;
  return kind;
}

Vlp16PacketKind Vlp16Decoder::push(std::span<const std::uint8_t> payload,
                                   std::vector<Vlp16Revolution>* done) {
  scratch_.clear();
  std::vector<Group> groups;
  std::uint32_t stamp = 0;
  bool dual = false;
  const Vlp16PacketKind kind =
      decodeInto(config_, &counters_, payload, &scratch_, &groups, &stamp, &dual);
  if (kind != Vlp16PacketKind::kData) return kind;

  const std::optional<double> previous_end_s = last_packet_end_s_;
  const std::optional<double> previous_start_s = last_packet_start_s_;
  const double start_s = unwrapStamp(stamp);
  for (Vlp16Point& point : scratch_) point.time_s += start_s;
  for (std::size_t g = 0; g < groups.size(); ++g) {
    groups[g].time_s = start_s + kGroupDurationUs * static_cast<double>(g) * 1e-6;
  }
  const double group_duration_s = kGroupDurationUs * 1e-6;
  last_packet_start_s_ = start_s;
  last_packet_end_s_ = start_s + group_duration_s * static_cast<double>(groups.size());

  // The sensor clock was reset or re-synchronised backwards (or a stamp is corrupt): close the
  // revolution in progress so that point times within one revolution never go back. Any step
  // back counts, not only large ones: a fuzzed capture with one stamp 4 ms ahead of its
  // neighbours made a revolution's times decrease. A stamp that is later than the previous
  // packet's but earlier than its last firing (packets overlapping in time, which a real
  // sensor never sends: a packet lasts 1.327 ms and the next starts after it) would do the
  // same, so the test is against the revolution's last point as well.
  const bool overlaps_revolution = current_open_ && !current_.points.empty() && !scratch_.empty() &&
                                   scratch_.front().time_s < current_.points.back().time_s;
  if ((previous_end_s && start_s < *previous_end_s - 1.0) ||
      (previous_start_s && start_s < *previous_start_s) || overlaps_revolution) {
    ++counters_.time_jumps;
    if (auto partial = flush()) done->push_back(std::move(*partial));
    last_block_azimuth_cdeg_.reset();
  }

  // No cut for too long (motor stopped, or a cut angle never crossed): bound the memory.
  if (current_open_ && current_.packets >= config_.max_revolution_packets) {
    ++counters_.forced_cuts;
    if (auto partial = flush()) done->push_back(std::move(*partial));
  }

  bool counted = false;
  for (std::size_t g = 0; g < groups.size(); ++g) {
    if (!current_open_) {
      startRevolution(false, groups[g].time_s);
      counted = false;
    } else if (last_block_azimuth_cdeg_ &&
               crossesCut(*last_block_azimuth_cdeg_, groups[g].azimuth_cdeg)) {
      current_.ends_at_cut = true;
      ++counters_.revolutions;
      ++next_sequence_;
      done->push_back(std::move(current_));
      startRevolution(true, groups[g].time_s);
      counted = false;
    }
    const std::size_t end = g + 1 < groups.size() ? groups[g + 1].first_point : scratch_.size();
    current_.points.insert(current_.points.end(), scratch_.begin() + groups[g].first_point,
                           scratch_.begin() + end);
    current_.last_block_time_s = groups[g].time_s + group_duration_s;
    if (!counted) {
      ++current_.packets;
      counted = true;
    }
    last_block_azimuth_cdeg_ = groups[g].azimuth_cdeg;
  }
  return kind;
}

std::optional<Vlp16Revolution> Vlp16Decoder::flush() {
  if (!current_open_) return std::nullopt;
  current_open_ = false;
  if (current_.packets == 0) return std::nullopt;
  current_.ends_at_cut = false;
  ++counters_.revolutions;
  ++next_sequence_;
  Vlp16Revolution out = std::move(current_);
  current_ = Vlp16Revolution();
  return out;
}

LidarScan toLidarScan(const Vlp16Revolution& revolution, double sensor_to_pipeline_offset_s) {
  LidarScan scan;
  const std::size_t n = revolution.points.size();
  const double first_s = n > 0 ? revolution.points.front().time_s : revolution.first_block_time_s;
  const double last_s = n > 0 ? revolution.points.back().time_s : revolution.last_block_time_s;
  scan.timestamp_sample = first_s + sensor_to_pipeline_offset_s;
  scan.timestamp = last_s + sensor_to_pipeline_offset_s;
  scan.sequence = revolution.sequence;
  scan.source_packets = revolution.packets;
  scan.points_L.reserve(n);
  scan.is_hit.assign(n, 1);
  scan.time_offset_s.reserve(n);
  scan.ring.reserve(n);
  scan.intensity.reserve(n);
  for (const Vlp16Point& point : revolution.points) {
    scan.points_L.push_back(toFluFrame(point));
    scan.time_offset_s.push_back(static_cast<float>(point.time_s - first_s));
    scan.ring.push_back(point.ring);
    scan.intensity.push_back(point.intensity);
  }
  return scan;
}

}  // namespace cinepilot::drivers
