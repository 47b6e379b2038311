#pragma once
/// @file
/// Velodyne VLP-16 (Puck) data-packet decoder and revolution assembler.
///
/// Packet format (VLP-16 user manual 63-9243, ch. 9; the UDP payload, without the 42 bytes of
/// Ethernet/IP/UDP header):
///
///   12 data blocks x 100 bytes:  uint16 flag 0xFFEE | uint16 azimuth [0.01 deg, 0..35999] |
///                                2 firing sequences x 16 channels x (uint16 distance [2 mm],
///                                uint8 calibrated reflectivity)
///   uint32 timestamp [us past the top of the hour, 0..3'599'999'999]
///   uint8  return mode  (0x37 strongest, 0x38 last, 0x39 dual)
///   uint8  product id   (0x22 VLP-16 / Puck LITE)
///
/// All fields are little endian. Channel i of a firing sequence is laser ID i, whose elevation
/// is `kVlp16ElevationDeg[i]` (-15, 1, -13, 3, ..., -1, 15: the firing order hops to avoid
/// cross-talk). Position packets (512 bytes, UDP port 8308) are recognised and skipped.
///
/// Conventions (also in docs/lidar.md):
///  - **Sensor frame S** (the VLP-16's own, manual section 9.1): origin at the optical centre,
///    y forward (azimuth 0), x right, z up along the spin axis; azimuth a grows clockwise seen
///    from above. A return at range r, elevation w, azimuth a is
///      x_S = r cos(w) sin(a),  y_S = r cos(w) cos(a),  z_S = r sin(w).
///    `Vlp16Point` carries S coordinates; `vlp16_dump` writes them unchanged.
///  - **LiDAR frame L** (cinepilot's, FLU as in core/frames.hpp): x forward, y left, z up.
///      x_L = y_S,  y_L = -x_S,  z_L = z_S   (a -90 deg rotation about z; `toFluFrame`).
///    Every `LidarScan` (points_L) is in L.
///  - **Ring**: the laser index sorted by elevation, 0 = -15 deg ... 15 = +15 deg
///    (`ring = laser_id / 2 + (laser_id odd ? 8 : 0)`).
///  - **Time**: the packet stamp is the time of the first firing of block 0. Point time =
///    stamp + 55.296 us * firing sequence + 2.304 us * laser ID (16 firings of 2.304 us, then
///    an 18.432 us recharge). In dual-return mode block pairs (0,1), (2,3), ... are the same
///    two firing sequences. The stamp's hour rollover is unwrapped into a monotonic sensor
///    time (`Vlp16Point::time_s`, seconds since the top of the first hour seen).
///  - **Azimuth of a firing**: the block azimuth, interpolated linearly in time towards the
///    next *distinct* block azimuth (next block; in dual mode the next block pair):
///      a = a_block + gap * (55.296 us * seq + 2.304 us * laser) / 110.592 us.
///    The last block (pair) of a packet uses the gap before it. The manual's vertical offsets
///    (a few mm per laser) are not applied by default (`Config::apply_vertical_offsets`).
///
/// Revolutions: a revolution ends where the block azimuth crosses `Config::cut_azimuth_deg`
/// (0 by default: the wrap from 359.99 to 0 deg) and the first block past it starts the next.
/// A capture normally starts and ends mid-revolution; those partial revolutions are emitted too
/// and flagged (`Vlp16Revolution::complete()` is false).
///
/// Example:
/// @code
///   drivers::Vlp16Decoder decoder;                   // manual's range limits, strongest return
///   std::vector<drivers::Vlp16Revolution> done;
///   while (auto payload = reader.next()) decoder.push(payload->payload, &done);
///   if (auto last = decoder.flush()) done.push_back(std::move(*last));
/// @endcode
///
/// Not thread-safe: one thread feeds one decoder. Copyable and movable (plain state).

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "cinepilot/msg/lidar_scan.hpp"

namespace cinepilot::drivers {

inline constexpr std::size_t kVlp16DataPacketBytes = 1206;
inline constexpr std::size_t kVlp16PositionPacketBytes = 512;
inline constexpr std::uint16_t kVlp16DataPort = 2368;
inline constexpr std::uint16_t kVlp16PositionPort = 8308;
inline constexpr int kVlp16BlocksPerPacket = 12;
inline constexpr int kVlp16LasersPerFiring = 16;
inline constexpr double kVlp16LaserCycleUs = 2.304;    ///< [us] between two laser firings
inline constexpr double kVlp16FiringCycleUs = 55.296;  ///< [us] 16 firings + 18.432 us recharge
inline constexpr double kVlp16RechargeUs = 18.432;     ///< [us] idle time after the 16th laser
inline constexpr double kVlp16DistanceUnitM = 0.002;   ///< [m] per distance count
inline constexpr std::uint8_t kVlp16ReturnStrongest = 0x37;
inline constexpr std::uint8_t kVlp16ReturnLast = 0x38;
inline constexpr std::uint8_t kVlp16ReturnDual = 0x39;
inline constexpr std::uint8_t kVlp16ProductId = 0x22;
/// Seen in VLP-16 captures from 2014 firmware (the lidar-utils test file): the HDL-32E code, on
/// a packet that is laid out as a VLP-16's. Accepted when `Config::accept_legacy_product_id`.
inline constexpr std::uint8_t kVlp16LegacyProductId = 0x21;

/// Elevation [deg] of laser ID 0..15 (manual table 9-1, VLP-16 and Puck LITE).
inline constexpr std::array<double, 16> kVlp16ElevationDeg = {-15, 1, -13, 3,  -11, 5,  -9, 7,
                                                              -7,  9, -5,  11, -3,  13, -1, 15};
/// Vertical offset [mm] of laser ID 0..15 from the sensor origin (manual table 9-1), added to
/// z_S when `Config::apply_vertical_offsets`.
inline constexpr std::array<double, 16> kVlp16VerticalOffsetMm = {
    11.2, -0.7, 9.7, -2.2, 8.1, -3.7, 6.6, -5.1, 5.1, -6.6, 3.7, -8.1, 2.2, -9.7, 0.7, -11.2};

/// Ring (elevation order, 0 = -15 deg) of a laser ID 0..15.
constexpr std::uint8_t vlp16Ring(int laser_id) {
  return static_cast<std::uint8_t>(laser_id / 2 + (laser_id % 2 == 1 ? 8 : 0));
}

/// Timing offset [us] of (firing sequence in the packet, laser ID) after the packet stamp.
/// Single return: sequence 0..23 (= 2 * block + half); dual: 0..11 (= 2 * (block / 2) + half).
constexpr double vlp16FiringOffsetUs(int sequence, int laser_id) {
  return kVlp16FiringCycleUs * sequence + kVlp16LaserCycleUs * laser_id;
}

/// One decoded return, in the sensor frame S (see the file comment).
struct Vlp16Point {
  float x_m = 0;               ///< [m] S: right
  float y_m = 0;               ///< [m] S: forward
  float z_m = 0;               ///< [m] S: up
  float range_m = 0;           ///< [m] measured distance
  float azimuth_deg = 0;       ///< [deg, 0..360) interpolated azimuth of the firing, clockwise
  double time_s = 0;           ///< [s, monotonic sensor clock] time of the firing
  std::uint8_t intensity = 0;  ///< calibrated reflectivity 0..255
  std::uint8_t laser_id = 0;   ///< 0..15, position in the firing sequence
  std::uint8_t ring = 0;       ///< 0..15, elevation order
  std::uint8_t block = 0;      ///< 0..11, data block in its packet
  std::uint8_t firing = 0;     ///< 0..1, firing sequence within its block
};

/// S -> L (FLU): x_L = y_S, y_L = -x_S, z_L = z_S.
inline Eigen::Vector3f toFluFrame(const Vlp16Point& p) { return {p.y_m, -p.x_m, p.z_m}; }

/// Points of one revolution (or of a partial one at the start / end of the data).
struct Vlp16Revolution {
  std::vector<Vlp16Point> points;  ///< in firing order; times non-decreasing
  std::uint32_t packets = 0;       ///< data packets that contributed (a packet split by the
                                   ///< cut counts in both revolutions)
  std::uint64_t sequence = 0;      ///< 0, 1, ... in the order the decoder emitted them
  bool starts_at_cut = false;      ///< began at a cut (not at the start of the data / a reset)
  bool ends_at_cut = false;        ///< ended at a cut (not flushed at the end of the data)
  double first_block_time_s = 0;   ///< [s, sensor] time of its first firing, hit or not
  double last_block_time_s = 0;    ///< [s, sensor] time of its last firing, hit or not
  /// True for a full turn from cut to cut.
  bool complete() const { return starts_at_cut && ends_at_cut; }
};

/// What `Vlp16Decoder::decodePacket` made of a payload.
enum class Vlp16PacketKind {
  kData,      ///< a valid data packet, decoded
  kPosition,  ///< a 512-byte position (GPS / PPS) packet, skipped
  kBad,       ///< wrong size or corrupt, dropped (see `Vlp16Decoder::Counters`)
};

/// Which returns to keep when the sensor runs in dual-return mode (0x39). Single-return
/// packets always yield their one return.
enum class Vlp16DualReturn {
  kStrongest,  ///< odd blocks (strongest, or second strongest when it equals the last)
  kLast,       ///< even blocks
  kBoth,       ///< both; an odd-block return equal to its even-block twin is dropped once
};

struct Vlp16DecoderConfig {
  /// [m] returns closer than this are dropped (counted in `out_of_range_points`). The
  /// manual states a range of 1 m to 100 m.
  double min_range_m = 1.0;
  /// [m] returns farther than this are dropped. The manual's 100 m.
  double max_range_m = 100.0;
  Vlp16DualReturn dual_return = Vlp16DualReturn::kStrongest;
  /// [deg, 0..360) revolutions are cut where the block azimuth crosses this angle.
  double cut_azimuth_deg = 0.0;
  /// Add the manual's per-laser vertical offset (+-11.2 mm) to z_S. Off by default: the
  /// manual's x, y, z formula (and most decoders) leave it out.
  bool apply_vertical_offsets = false;
  /// Accept product id 0x21 (2014 VLP-16 firmware) as a VLP-16. Any other id but 0x22 is
  /// a bad packet.
  bool accept_legacy_product_id = true;
  /// [deg] a block-to-block azimuth step larger than this marks the packet corrupt (a VLP-16
  /// turns at most 0.8 deg per block, at 20 Hz).
  double max_block_step_deg = 10.0;
  /// A revolution that reaches this many packets without a cut is emitted as a partial one
  /// (`forced_cuts`): a sensor whose motor is stopped keeps sending one azimuth, and memory
  /// must stay bounded. A turn at the slowest setting (300 RPM) takes 151 packets.
  std::uint32_t max_revolution_packets = 1000;

  /// nullopt when valid, else a message naming the field, its value and the rule.
  std::optional<std::string> validate() const;
};

class Vlp16Decoder {
 public:
  using DualReturn = Vlp16DualReturn;
  using Config = Vlp16DecoderConfig;

  struct Counters {
    std::uint64_t packets = 0;                 ///< payloads offered (all kinds)
    std::uint64_t data_packets = 0;            ///< valid data packets decoded
    std::uint64_t position_packets = 0;        ///< position packets skipped
    std::uint64_t bad_packets = 0;             ///< sum of the four reasons below
    std::uint64_t bad_size = 0;                ///< neither 1206 nor 512 bytes
    std::uint64_t bad_flag = 0;                ///< a block flag other than 0xFFEE
    std::uint64_t bad_azimuth = 0;             ///< azimuth >= 36000, or a step > max_block_step_deg
    std::uint64_t bad_factory = 0;             ///< unknown return mode / product id, stamp >= 1 h
    std::uint64_t legacy_product_packets = 0;  ///< data packets accepted with product id 0x21
    std::uint64_t points = 0;                  ///< returns kept
    std::uint64_t no_return_points = 0;        ///< distance 0: no return, skipped
    std::uint64_t out_of_range_points = 0;     ///< outside [min_range_m, max_range_m]
    std::uint64_t duplicate_points = 0;        ///< dual kBoth: second copy of one return
    std::uint64_t revolutions = 0;             ///< revolutions emitted (push + flush)
    std::uint64_t hour_rollovers = 0;          ///< stamp wrapped past the top of the hour
    std::uint64_t forced_cuts = 0;  ///< revolutions closed by `max_revolution_packets`
    /// Packets whose stamp went back (not an hour rollover): earlier than the previous
    /// packet's stamp, or earlier than the revolution's last point (overlapping packets).
    /// The revolution in progress is closed there and a new one starts with the packet, so
    /// point times within a revolution never decrease.
    std::uint64_t time_jumps = 0;
  };

  /// @throws std::invalid_argument when `config.validate()` fails.
  explicit Vlp16Decoder(const Config& config = Config());

  const Config& config() const { return config_; }
  const Counters& counters() const { return counters_; }

  /// Decodes one UDP payload into `*out` (appends, sensor frame S), without the revolution
  /// assembler. Never throws on bad input: a bad packet appends nothing and is counted.
  /// Updates the sensor-clock unwrapping (call it in arrival order).
  /// @param packet_start_time_s when non-null and kData: the packet stamp on the monotonic
  ///        sensor clock [s].
  Vlp16PacketKind decodePacket(std::span<const std::uint8_t> payload, std::vector<Vlp16Point>* out,
                               double* packet_start_time_s = nullptr);

  /// Decodes a payload and feeds the revolution assembler; every revolution completed by this
  /// packet is appended to `*done` (at most one for a sane stream).
  /// @return the packet's kind.
  Vlp16PacketKind push(std::span<const std::uint8_t> payload, std::vector<Vlp16Revolution>* done);

  /// The revolution in progress (partial: `ends_at_cut` false), if it has any packet; the
  /// assembler starts empty again. Call at the end of the data.
  std::optional<Vlp16Revolution> flush();

  /// Forgets the revolution in progress and the clock unwrapping (a new stream). Counters stay.
  void reset();

  /// Sensor time [s] of the last valid data packet's last firing (its stamp + packet
  /// duration); nullopt before the first one.
  std::optional<double> lastPacketEndTime() const { return last_packet_end_s_; }
  /// Sensor time [s] of the last valid data packet's stamp (its first firing); nullopt before
  /// the first one.
  std::optional<double> lastPacketStartTime() const { return last_packet_start_s_; }

 private:
  // One block of a packet after validation, kept for interpolation and cutting.
  struct BlockInfo {
    int azimuth_cdeg = 0;  // [0.01 deg]
    int gap_cdeg = 0;      // [0.01 deg] to the next distinct azimuth
  };

  double unwrapStamp(std::uint32_t stamp_us);
  bool crossesCut(int previous_cdeg, int current_cdeg) const;
  void startRevolution(bool at_cut, double time_s);

  Config config_;
  Counters counters_;
  int cut_cdeg_ = 0;

  // Clock unwrapping.
  std::optional<std::uint32_t> last_stamp_us_;
  std::int64_t hour_base_us_ = 0;
  std::optional<double> last_packet_end_s_;
  std::optional<double> last_packet_start_s_;

  // Revolution in progress.
  Vlp16Revolution current_;
  bool current_open_ = false;
  std::optional<int> last_block_azimuth_cdeg_;
  std::uint64_t next_sequence_ = 0;

  // Scratch, reused across packets.
  std::vector<Vlp16Point> scratch_;
};

/// Converts a revolution to the pipeline message: points in L (FLU), `timestamp_sample` = its
/// first point's time, `timestamp` = its last point's time, both `sensor time + offset_s`;
/// `time_offset_s`, `ring`, `intensity` per point, `is_hit` all 1.
/// An empty revolution gives an empty scan stamped with its first / last block times.
LidarScan toLidarScan(const Vlp16Revolution& revolution, double sensor_to_pipeline_offset_s);

}  // namespace cinepilot::drivers
