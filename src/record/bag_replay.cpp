#include "cinepilot/record/bag_replay.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/Vector3Stamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/exception.h>
#include <ros/serialization.h>
#include <rosbag/bag.h>
#include <rosbag/exceptions.h>
#include <rosbag/query.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_msgs/String.h>
#include <tf2_msgs/TFMessage.h>
#include <boost/make_shared.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/record/bag_time.hpp"
#include "cinepilot/record/topics.hpp"
#include "ros_conversions.hpp"

namespace cinepilot::record {

namespace {

constexpr const char* kPointCloud2 = "sensor_msgs/PointCloud2";
constexpr const char* kCompressedImage = "sensor_msgs/CompressedImage";
constexpr const char* kImage = "sensor_msgs/Image";
constexpr const char* kOdometry = "nav_msgs/Odometry";
constexpr const char* kPoseStamped = "geometry_msgs/PoseStamped";
constexpr const char* kTfMessage = "tf2_msgs/TFMessage";
constexpr const char* kFloat64Array = "std_msgs/Float64MultiArray";
constexpr const char* kVector3Stamped = "geometry_msgs/Vector3Stamped";

std::string stripSlash(const std::string& frame) {
  return (!frame.empty() && frame.front() == '/') ? frame.substr(1) : frame;
}

/// Exact double stamps of one scan or frame (from /cinepilot/exact_stamps).
struct ExactStamp {
  std::uint64_t sequence = 0;
  double timestamp = 0, timestamp_sample = 0;
  std::uint32_t source_packets = 0;
};
/// Keyed by (stream, bag time [ns] of the message).
using ExactMap = std::map<std::pair<int, std::int64_t>, ExactStamp>;

BagError damaged(const std::string& path, const std::string& what) {
  return BagError(BagErrorKind::kDamaged, "replay: '" + path + "' is damaged: " + what);
}

/// A record header's fields (field_len, "name=value" ...); nullopt when they do not tile it.
std::optional<std::map<std::string, std::string>> parseFields(const std::string& header) {
  std::map<std::string, std::string> fields;
  for (std::size_t at = 0; at < header.size();) {
    std::uint32_t len = 0;
    if (header.size() - at < 4) return std::nullopt;
    std::memcpy(&len, header.data() + at, 4);
    at += 4;
    if (len > header.size() - at) return std::nullopt;
    const std::string field = header.substr(at, len);
    const std::size_t eq = field.find('=');
    if (eq == std::string::npos) return std::nullopt;
    fields[field.substr(0, eq)] = field.substr(eq + 1);
    at += len;
  }
  return fields;
}

template <class T>
std::optional<T> fieldAs(const std::map<std::string, std::string>& fields, const char* name) {
  const auto it = fields.find(name);
  if (it == fields.end() || it->second.size() != sizeof(T)) return std::nullopt;
  T value;
  std::memcpy(&value, it->second.data(), sizeof(T));
  return value;
}

/// Walks the bag's records before rosbag reads them. rosbag trusts every length and offset it
/// reads: a damaged length field makes it allocate whatever the file claims (a fuzzed bag
/// asked for 2.3 GB), and an index entry or chunk position that does not point at a record
/// start makes it parse a header out of arbitrary bytes, past the end of its buffer. Checked:
///  - the top-level records (header_len, header, data_len, data) tile the file, the first is
///    the file header, and its index_pos is a record start (or 0: unindexed);
///  - inside an uncompressed chunk, the records tile the chunk's data;
///  - every index entry (the index data records after a chunk) points at a record start of
///    that chunk, and the entry count matches the record's length;
///  - every chunk info record (the index) names a chunk record.
/// Compressed chunks (bz2, lz4; cinepilot writes none) are checked from the outside only: their
/// contents exist after rosbag's decompression.
/// A bag whose process was killed has no index (index_pos = 0) and a last record cut short:
/// that keeps rosbag's "no index" diagnosis (and its advice to reindex).
void checkStructure(const std::string& path) {
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  const std::uint64_t size = static_cast<std::uint64_t>(f.tellg());
  auto readAt = [&](std::uint64_t pos, void* out, std::size_t n) {
    f.seekg(static_cast<std::streamoff>(pos));
    return static_cast<bool>(f.read(static_cast<char*>(out), static_cast<std::streamsize>(n)));
  };
  auto readString = [&](std::uint64_t pos, std::uint32_t n) {
    std::string s(n, '\0');
    if (!readAt(pos, s.data(), n)) s.clear();
    return s;
  };
  // Records: header at pos + 4 (header_len bytes), data at data_pos (data_len bytes).
  struct Chunk {
    bool compressed = false;
    // Offsets of the message records in the chunk's data (uncompressed chunks only).
    std::vector<std::uint32_t> starts;
  };
  std::map<std::uint64_t, Chunk> chunks;  // by file position of the chunk record
  std::set<std::uint64_t> starts;         // every top-level record start
  std::uint64_t index_pos = 1;
  std::string problem;  // the first structural problem seen
  const Chunk* last_chunk = nullptr;
  std::vector<std::uint64_t> chunk_infos;  // chunk_pos of each chunk info record
  std::uint64_t pos = 13;
  bool cut = false;
  while (pos < size) {
    std::uint32_t header_len = 0, data_len = 0;
    if (size - pos < 4 || !readAt(pos, &header_len, 4) || header_len > size - pos - 4) {
      cut = true;
      break;
    }
    const std::string header = readString(pos + 4, header_len);
    const std::uint64_t data_len_pos = pos + 4 + header_len;
    if (size - data_len_pos < 4 || !readAt(data_len_pos, &data_len, 4) ||
        data_len > size - data_len_pos - 4) {
      cut = true;
      break;
    }
    const std::uint64_t data_pos = data_len_pos + 4;
    starts.insert(pos);
    const auto fields = parseFields(header);
    const std::optional<std::uint8_t> op =
        fields ? fieldAs<std::uint8_t>(*fields, "op") : std::nullopt;
    if (problem.empty()) {
      if (!op) {
        problem = "the record at byte " + std::to_string(pos) + " has no valid header";
      } else if ((pos == 13) != (*op == 0x03)) {
        problem = pos == 13 ? "the first record is not the file header"
                            : "a second file header at byte " + std::to_string(pos);
      }
    }
    if (op && *op == 0x03 && pos == 13) {
      if (const auto ip = fieldAs<std::uint64_t>(*fields, "index_pos")) index_pos = *ip;
    } else if (op && *op == 0x05) {  // chunk
      Chunk& chunk = chunks[pos];
      const auto compression = fields->find("compression");
      chunk.compressed = compression == fields->end() || compression->second != "none";
      if (!chunk.compressed && fieldAs<std::uint32_t>(*fields, "size") != data_len &&
          problem.empty()) {
        // rosbag asserts that an uncompressed chunk's size is its data's length.
        problem = "the uncompressed chunk at byte " + std::to_string(pos) +
                  " does not have the size its header gives";
      }
      if (!chunk.compressed) {
        // Inner records: header_len, header, data_len, data, tiling data_len bytes. The
        // chunk is read whole, as rosbag will (data_len is within the file: checked above).
        const std::string data = readString(data_pos, data_len);
        auto u32 = [&](std::uint64_t at) {
          std::uint32_t v = 0;
          std::memcpy(&v, data.data() + at, 4);
          return v;
        };
        std::uint64_t at = 0;
        while (at < data.size()) {
          const std::uint64_t left = data.size() - at;
          const std::uint32_t h = left >= 4 ? u32(at) : 0;
          const std::uint32_t d =
              left >= 4 && h <= left - 4 && left - 4 - h >= 4 ? u32(at + 4 + h) : 0;
          if (left < 4 || h > left - 4 || left - 4 - h < 4 || d > left - 8 - h) {
            if (problem.empty()) {
              problem = "a record inside the chunk at byte " + std::to_string(pos) +
                        " runs past the chunk's end";
            }
            break;
          }
          // Message data (op 2; what the index points at) or a connection record (op 7).
          const auto inner = parseFields(data.substr(at + 4, h));
          const auto inner_op = inner ? fieldAs<std::uint8_t>(*inner, "op") : std::nullopt;
          if (inner_op != std::uint8_t{0x02} && inner_op != std::uint8_t{0x07}) {
            if (problem.empty()) {
              problem = "the record at byte " + std::to_string(at) + " of the chunk at byte " +
                        std::to_string(pos) + " is neither a message nor a connection";
            }
            break;
          }
          if (inner_op == std::uint8_t{0x02})
            chunk.starts.push_back(static_cast<std::uint32_t>(at));
          at += 8 + std::uint64_t(h) + d;
        }
      }
      last_chunk = &chunk;
    } else if (op && *op == 0x04) {  // index data: count x (sec, nsec, offset) into last_chunk
      const auto count = fieldAs<std::uint32_t>(*fields, "count");
      if (problem.empty()) {
        if (!count || std::uint64_t(*count) * 12 != data_len) {
          problem = "the index record at byte " + std::to_string(pos) +
                    " does not hold the entries it counts";
        } else if (!last_chunk) {
          problem = "the index record at byte " + std::to_string(pos) + " follows no chunk";
        } else if (!last_chunk->compressed) {
          const std::string entries = readString(data_pos, data_len);
          for (std::uint32_t i = 0; i < *count && problem.empty(); ++i) {
            std::uint32_t offset = 0;
            std::memcpy(&offset, entries.data() + 12 * i + 8, 4);
            if (!std::binary_search(last_chunk->starts.begin(), last_chunk->starts.end(), offset)) {
              problem = "index entry " + std::to_string(i) + " of the record at byte " +
                        std::to_string(pos) + " does not point at a message record of its chunk";
            }
          }
        }
      }
    } else if (op && *op == 0x06) {  // chunk info
      const auto chunk_pos = fieldAs<std::uint64_t>(*fields, "chunk_pos");
      if (!chunk_pos && problem.empty()) {
        problem = "the chunk info record at byte " + std::to_string(pos) + " has no chunk_pos";
      }
      if (chunk_pos) chunk_infos.push_back(*chunk_pos);
    }
    pos = data_pos + data_len;
  }
  if (index_pos == 0) return;  // unindexed: rosbag says so (BagUnindexedException)
  if (cut || pos != size) {
    throw BagError(BagErrorKind::kUnindexed,
                   "replay: '" + path +
                       "' is damaged or truncated (a record runs past the end "
                       "of the file); try `rosbag reindex " +
                       path + "`");
  }
  if (problem.empty() && starts.count(index_pos) == 0) {
    problem = "its index position " + std::to_string(index_pos) + " is not a record start";
  }
  for (const std::uint64_t chunk_pos : chunk_infos) {
    if (problem.empty() && chunks.count(chunk_pos) == 0) {
      problem = "the index names a chunk at byte " + std::to_string(chunk_pos) +
                " that is not a chunk record";
    }
  }
  if (!problem.empty()) throw damaged(path, problem);
}

void openBag(rosbag::Bag& bag, const std::string& path) {
  {
    std::ifstream f(path, std::ios::binary);
    if (!f) {
      throw BagError(BagErrorKind::kOpenFailed,
                     "replay: cannot open '" + path + "' (missing or unreadable)");
    }
    char head[13] = {};
    f.read(head, sizeof head);
    if (f.gcount() != 13 || std::memcmp(head, "#ROSBAG V2.0\n", 13) != 0) {
      throw BagError(BagErrorKind::kNotABag,
                     "replay: '" + path +
                         "' is not a ROS bag (format 2.0): it does not start "
                         "with '#ROSBAG V2.0'");
    }
  }
  checkStructure(path);
  try {
    bag.open(path, rosbag::bagmode::Read);
  } catch (const rosbag::BagUnindexedException&) {
    throw BagError(BagErrorKind::kUnindexed,
                   "replay: '" + path +
                       "' has no index (the recording was truncated or its "
                       "process killed before close); recover it with `rosbag reindex " +
                       path + "`");
  } catch (const std::exception& e) {
    throw BagError(BagErrorKind::kUnindexed, "replay: '" + path + "' is damaged or truncated (" +
                                                 e.what() + "); try `rosbag reindex " + path + "`");
  }
}

/// roscpp's deserialiser resizes a vector to the length the message claims before it checks
/// that the bytes are there, so a damaged length field asks for up to 4 G elements (tens of
/// GB). This stream checks each array's length against the bytes left in the message first
/// (every element takes at least one byte); the generated serialisers call `stream.next()`
/// for every field, at every depth, so the check sees every array.
class BoundedIStream : public ros::serialization::IStream {
 public:
  BoundedIStream(std::uint8_t* data, std::uint32_t count) : IStream(data, count) {}
  template <class T>
  void next(T& t) {
    ros::serialization::deserialize(*this, t);
  }
  template <class T, class A>
  void next(std::vector<T, A>& v) {
    std::uint32_t len = 0;
    if (getLength() >= 4) std::memcpy(&len, getData(), 4);
    if (getLength() < 4 || len > getLength() - 4) {
      throw ros::serialization::StreamOverrunException(
          "an array claims " + std::to_string(len) + " elements with " +
          std::to_string(getLength() < 4 ? 0 : getLength() - 4) + " bytes left in the message");
    }
    ros::serialization::deserialize(*this, v);
  }
  template <class T>
  BoundedIStream& operator>>(T& t) {
    next(t);
    return *this;
  }
};

/// MessageInstance::instantiate<M>() with BoundedIStream: nullptr when the connection's type
/// is not M; throws ros::Exception (rosbag::BagException, StreamOverrunException) when the
/// message cannot be read. The record's length was checked against its chunk (checkStructure).
template <class M>
boost::shared_ptr<M> readMessage(const rosbag::MessageInstance& m) {
  if (!m.isType<M>()) return nullptr;
  const std::uint32_t size = m.size();
  std::vector<std::uint8_t> bytes(std::max<std::uint32_t>(size, 1));
  ros::serialization::OStream out(bytes.data(), size);
  m.write(out);
  auto msg = boost::make_shared<M>();
  BoundedIStream in(bytes.data(), size);
  ros::serialization::deserialize(in, *msg);
  return msg;
}

/// readMessage for the constructor, where a message that cannot be read is a BagError naming
/// the file, the topic, the message's type and time, and what rosbag or roscpp said.
template <class M>
boost::shared_ptr<M> readOrThrow(const std::string& path, const rosbag::MessageInstance& m) {
  try {
    return readMessage<M>(m);
  } catch (const ros::Exception& e) {
    const ros::Time t = m.getTime();
    char stamp[32];
    std::snprintf(stamp, sizeof stamp, "%u.%09u", t.sec, t.nsec);  // nsec zero-padded
    throw damaged(path, "the " + m.getDataType() + " message on " + m.getTopic() + " at bag time " +
                            stamp + " s cannot be read (" + e.what() + ")");
  }
}

double secondsOf(const ros::Time& t, std::int64_t offset_ns) {
  return pipelineSeconds(detail::nanoseconds(t), offset_ns);
}

// Waits for a paced file source: true when the stamp is due, false on timeout.
bool waitUntilDue(const SourceOptions& opt, double stamp_s, double timeout_s) {
  if (!opt.pace_realtime) return true;
  const auto due = opt.origin + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                    std::chrono::duration<double>(stamp_s));
  const auto now = std::chrono::steady_clock::now();
  if (now >= due) return true;
  const auto limit = now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                               std::chrono::duration<double>(std::max(0.0, timeout_s)));
  std::this_thread::sleep_until(std::min(due, limit));
  return std::chrono::steady_clock::now() >= due;
}

}  // namespace

// ----------------------------------------------------------------------------------------
struct detail::ReplayData {
  std::string path;
  ReplayConfig config;
  std::int64_t offset_ns = 0;
  bool has_meta = false;
  std::string meta_json;
  std::vector<VehicleState> states;
  std::vector<TruthBox> truth;
  std::optional<CameraModel> camera_model;
  std::vector<std::string> warnings;
  std::vector<std::string> streams;
  bool have_lidar = false, have_camera = false;
  bool camera_compressed = true;
  std::size_t scans = 0, frames = 0;
  std::shared_ptr<const ExactMap> exact;
};

namespace {

// ------------------------------------------------------------------ scan source
class BagScanSource final : public ScanSource {
 public:
  BagScanSource(std::shared_ptr<const detail::ReplayData> replay, const SourceOptions& options)
      : r_(std::move(replay)), options_(options) {
    openBag(bag_, r_->path);
    try {
      view_ = std::make_unique<rosbag::View>(bag_, rosbag::TopicQuery(r_->config.lidar_topic));
      it_ = view_->begin();
    } catch (const ros::Exception& e) {
      throw damaged(r_->path, std::string("reading its index failed (") + e.what() + ")");
    }
    names_.time = r_->config.point_time_field;
    names_.time_scale = r_->config.point_time_scale;
    names_.ring = r_->config.point_ring_field;
    names_.intensity = r_->config.point_intensity_field;
    names_.hit = r_->config.point_hit_field;
    names_.drop_non_finite = r_->config.drop_non_finite_points;
  }

  std::optional<double> nextStamp() override {
    fill();
    if (!pending_) return std::nullopt;
    return pending_->timestamp;
  }

  std::optional<LidarScan> next(double timeout_s) override {
    fill();
    if (!pending_) return std::nullopt;
    if (!waitUntilDue(options_, pending_->timestamp, timeout_s)) return std::nullopt;
    std::optional<LidarScan> out = std::move(pending_);
    pending_.reset();
    ++counters_.messages;
    return out;
  }

  bool exhausted() const override { return !pending_ && it_ == view_->end(); }
  bool isLive() const override { return false; }
  std::string name() const override { return "bag:" + r_->path + "#" + r_->config.lidar_topic; }
  SourceCounters counters() const override { return counters_; }

 private:
  void fill() {
    while (!pending_ && it_ != view_->end()) {
      const rosbag::MessageInstance& m = *it_;
      const std::int64_t bag_ns = detail::nanoseconds(m.getTime());
      sensor_msgs::PointCloud2::ConstPtr cloud;
      try {
        cloud = readMessage<sensor_msgs::PointCloud2>(m);
      } catch (const std::exception&) {
        cloud.reset();
      }
      ++it_;
      LidarScan scan;
      std::string error;
      if (!cloud || !detail::cloudToScan(*cloud, names_, &scan, &error)) {
        ++counters_.bad_packets;
        continue;
      }
      const double header_s = secondsOf(cloud->header.stamp, r_->offset_ns);
      if (r_->has_meta) {
        // cinepilot bag: bag time = revolution complete, header = first point.
        scan.timestamp = pipelineSeconds(bag_ns, r_->offset_ns);
        scan.timestamp_sample = header_s;
        const auto e = r_->exact->find({topics::kExactStreamLidar, bag_ns});
        if (e != r_->exact->end() &&
            static_cast<std::uint32_t>(e->second.sequence) == cloud->header.seq) {
          scan.timestamp = e->second.timestamp;
          scan.timestamp_sample = e->second.timestamp_sample;
          scan.sequence = e->second.sequence;
          scan.source_packets = e->second.source_packets;
        }
      } else {
        // Foreign bag: the header stamps the scan; per-point times may be negative (e.g.
        // velodyne_pointcloud stamps the last packet): rebase so they start at 0.
        double min_t = 0, max_t = 0;
        if (!scan.time_offset_s.empty()) {
          const auto [lo, hi] =
              std::minmax_element(scan.time_offset_s.begin(), scan.time_offset_s.end());
          min_t = *lo;
          max_t = *hi;
        }
        if (min_t < 0) {
          for (float& t : scan.time_offset_s) t = static_cast<float>(t - min_t);
        }
        scan.timestamp_sample = header_s + std::min(0.0, min_t);
        scan.timestamp = header_s + std::max(0.0, max_t);
        scan.sequence = seq_;
      }
      ++seq_;
      scan.timestamp += options_.start_offset_s;
      scan.timestamp_sample += options_.start_offset_s;
      pending_ = std::move(scan);
    }
  }

  std::shared_ptr<const detail::ReplayData> r_;
  SourceOptions options_;
  rosbag::Bag bag_;
  std::unique_ptr<rosbag::View> view_;
  rosbag::View::iterator it_;
  detail::CloudFieldNames names_;
  std::optional<LidarScan> pending_;
  SourceCounters counters_;
  std::uint64_t seq_ = 0;
};

// ------------------------------------------------------------------ frame source
bool imageToBgr(const sensor_msgs::Image& img, cv::Mat* out) {
  int type = 0;
  int code = -1;  // cvtColor code, -1: copy
  if (img.encoding == "bgr8" || img.encoding == "8UC3") {
    type = CV_8UC3;
  } else if (img.encoding == "rgb8") {
    type = CV_8UC3;
    code = cv::COLOR_RGB2BGR;
  } else if (img.encoding == "mono8" || img.encoding == "8UC1") {
    type = CV_8UC1;
    code = cv::COLOR_GRAY2BGR;
  } else {
    return false;
  }
  const std::size_t channels = type == CV_8UC3 ? 3 : 1;
  if (img.width == 0 || img.height == 0 || img.step < img.width * channels ||
      static_cast<std::size_t>(img.step) * img.height > img.data.size()) {
    return false;
  }
  const cv::Mat view(static_cast<int>(img.height), static_cast<int>(img.width), type,
                     const_cast<std::uint8_t*>(img.data.data()), img.step);
  if (code < 0) {
    view.copyTo(*out);
  } else {
    cv::cvtColor(view, *out, code);
  }
  return true;
}

class BagFrameSource final : public FrameSource {
 public:
  BagFrameSource(std::shared_ptr<const detail::ReplayData> replay, const SourceOptions& options)
      : r_(std::move(replay)), options_(options) {
    openBag(bag_, r_->path);
    try {
      view_ = std::make_unique<rosbag::View>(bag_, rosbag::TopicQuery(r_->config.camera_topic));
      it_ = view_->begin();
    } catch (const ros::Exception& e) {
      throw damaged(r_->path, std::string("reading its index failed (") + e.what() + ")");
    }
  }

  std::optional<double> nextStamp() override {
    fill();
    if (!pending_) return std::nullopt;
    return pending_->timestamp;
  }

  std::optional<CameraImage> next(double timeout_s) override {
    fill();
    if (!pending_) return std::nullopt;
    if (!waitUntilDue(options_, pending_->timestamp, timeout_s)) return std::nullopt;
    std::optional<CameraImage> out = std::move(pending_);
    pending_.reset();
    ++counters_.messages;
    return out;
  }

  bool exhausted() const override { return !pending_ && it_ == view_->end(); }
  bool isLive() const override { return false; }
  std::string name() const override { return "bag:" + r_->path + "#" + r_->config.camera_topic; }
  SourceCounters counters() const override { return counters_; }

 private:
  void fill() {
    while (!pending_ && it_ != view_->end()) {
      const rosbag::MessageInstance& m = *it_;
      const std::int64_t bag_ns = detail::nanoseconds(m.getTime());
      CameraImage image;
      std::uint32_t header_seq = 0;
      ros::Time header_stamp;
      bool ok = false;
      try {
        if (r_->camera_compressed) {
          auto msg = readMessage<sensor_msgs::CompressedImage>(m);
          if (msg && !msg->data.empty()) {
            image.bgr = cv::imdecode(msg->data, cv::IMREAD_COLOR);
            ok = !image.bgr.empty();
            header_seq = msg->header.seq;
            header_stamp = msg->header.stamp;
          }
        } else {
          auto msg = readMessage<sensor_msgs::Image>(m);
          if (msg) {
            ok = imageToBgr(*msg, &image.bgr);
            header_seq = msg->header.seq;
            header_stamp = msg->header.stamp;
          }
        }
      } catch (const std::exception&) {
        ok = false;
      }
      ++it_;
      if (!ok) {
        ++counters_.bad_packets;
        continue;
      }
      image.timestamp = secondsOf(header_stamp, r_->offset_ns);
      image.sequence = seq_;
      if (r_->has_meta) {
        image.sequence = header_seq;
        const auto e = r_->exact->find({topics::kExactStreamCamera, bag_ns});
        if (e != r_->exact->end() && static_cast<std::uint32_t>(e->second.sequence) == header_seq) {
          image.timestamp = e->second.timestamp;
          image.sequence = e->second.sequence;
        }
      }
      ++seq_;
      image.timestamp += options_.start_offset_s;
      pending_ = std::move(image);
    }
  }

  std::shared_ptr<const detail::ReplayData> r_;
  SourceOptions options_;
  rosbag::Bag bag_;
  std::unique_ptr<rosbag::View> view_;
  rosbag::View::iterator it_;
  std::optional<CameraImage> pending_;
  SourceCounters counters_;
  std::uint64_t seq_ = 0;
};

// ------------------------------------------------------------------ pose reading
struct RawPose {
  std::int64_t stamp_ns = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  std::optional<Eigen::Vector3d> twist_linear;  // as stored (frame per config)
};

Eigen::Vector3d vec(const geometry_msgs::Point& p) { return {p.x, p.y, p.z}; }
Eigen::Vector3d vec(const geometry_msgs::Vector3& p) { return {p.x, p.y, p.z}; }

}  // namespace

// ----------------------------------------------------------------------------------------
// A function-try-block: whatever rosbag throws while the constructor walks the index (views,
// counts) comes out as a BagError; messages that cannot be read are named by readOrThrow.
BagReplay::BagReplay(const std::string& path, const ReplayConfig& config) try {
  auto d = std::make_shared<detail::ReplayData>();
  d->path = path;
  d->config = config;
  rosbag::Bag bag;
  openBag(bag, path);

  // Topic -> datatype, message count.
  std::map<std::string, std::string> types;
  std::map<std::string, std::size_t> counts;
  {
    rosbag::View all(bag);
    for (const rosbag::ConnectionInfo* c : all.getConnections()) types[c->topic] = c->datatype;
  }
  for (const auto& [topic, type] : types) {
    rosbag::View v(bag, rosbag::TopicQuery(topic));
    counts[topic] = v.size();
  }
  auto has = [&](const std::string& topic) {
    return !topic.empty() && types.count(topic) != 0 && counts[topic] > 0;
  };
  auto topicList = [&] {
    std::string s;
    for (const auto& [topic, type] : types) {
      s += (s.empty() ? "" : ", ") + topic + " (" + type + ", " + std::to_string(counts[topic]) +
           ")";
    }
    return s.empty() ? std::string("none") : s;
  };
  auto missing = [&](const std::string& what, const std::string& tried) {
    return BagError(BagErrorKind::kMissingStream, "replay: '" + path + "' has no " + what + ": " +
                                                      tried +
                                                      "; topics in the bag: " + topicList());
  };
  auto wrongType = [&](const std::string& topic, const std::string& expected) {
    return BagError(BagErrorKind::kWrongType, "replay: '" + path + "' topic " + topic + " is " +
                                                  types[topic] + ", expected " + expected);
  };
  auto forEach = [&](const std::string& topic, auto&& fn) {
    rosbag::View v(bag, rosbag::TopicQuery(topic));
    for (const rosbag::MessageInstance& m : v) fn(m);
  };

  // Meta: the epoch offset.
  if (has(config.meta_topic) && types[config.meta_topic] == "std_msgs/String") {
    forEach(config.meta_topic, [&](const rosbag::MessageInstance& m) {
      if (d->has_meta) return;
      auto s = readOrThrow<std_msgs::String>(path, m);
      if (!s) return;
      try {
        const auto j = nlohmann::json::parse(s->data);
        if (j.value("format", "") == "cinepilot-bag" && j.contains("epoch_offset_ns")) {
          d->offset_ns = j.at("epoch_offset_ns").get<std::int64_t>();
          d->has_meta = true;
          d->meta_json = s->data;
        }
      } catch (const std::exception& e) {
        d->warnings.push_back("meta message on " + config.meta_topic + " is not cinepilot JSON (" +
                              e.what() + "); stamps rebased to the first message");
      }
    });
  }

  // Required streams.
  if (has(config.lidar_topic)) {
    if (types[config.lidar_topic] != kPointCloud2)
      throw wrongType(config.lidar_topic, kPointCloud2);
    d->have_lidar = true;
    d->scans = counts[config.lidar_topic];
    d->streams.push_back("lidar: " + config.lidar_topic + " (" + std::to_string(d->scans) + ")");
  } else if (config.require_lidar) {
    throw missing("LiDAR points",
                  "topic " + config.lidar_topic + " (" + kPointCloud2 + ") not found");
  }
  // A default cinepilot recording stores frames raw (sensor_msgs/Image) on
  // /cinepilot/camera/image, a png or jpeg one on the compressed topic the config defaults to.
  if (!has(config.camera_topic) && config.camera_topic == topics::kCameraImage &&
      has(topics::kCameraImageRaw)) {
    d->config.camera_topic = topics::kCameraImageRaw;
  }
  const std::string camera_topic = d->config.camera_topic;
  if (has(camera_topic)) {
    const std::string& t = types[camera_topic];
    const bool compressed = t == kCompressedImage, raw = t == kImage;
    if ((!compressed && !raw) || (config.camera_type == "compressed" && !compressed) ||
        (config.camera_type == "raw" && !raw)) {
      throw wrongType(camera_topic, config.camera_type == "compressed"
                                        ? std::string(kCompressedImage)
                                    : config.camera_type == "raw"
                                        ? std::string(kImage)
                                        : std::string(kCompressedImage) + " or " + kImage);
    }
    d->have_camera = true;
    d->camera_compressed = compressed;
    d->frames = counts[camera_topic];
    d->streams.push_back("camera: " + camera_topic + " (" + std::to_string(d->frames) + ")");
  } else if (config.require_camera) {
    throw missing("camera images", "topic " + camera_topic + " (" + kCompressedImage + " or " +
                                       kImage + ") not found");
  }

  // Vehicle pose.
  std::vector<RawPose> raw;
  bool exact_states = false;
  std::string twist_frame = config.odometry_twist_frame;
  if (twist_frame == "auto") twist_frame = d->has_meta ? "world" : "child";
  if (config.pose_type == "auto" && has(config.vehicle_state_topic) &&
      types[config.vehicle_state_topic] == kFloat64Array) {
    forEach(config.vehicle_state_topic, [&](const rosbag::MessageInstance& m) {
      auto a = readOrThrow<std_msgs::Float64MultiArray>(path, m);
      if (!a || a->data.size() != static_cast<std::size_t>(topics::kVehicleStateSize)) return;
      const auto& v = a->data;
      VehicleState s;
      s.timestamp = v[0];
      s.timestamp_sample = v[1];
      s.position_W = {v[2], v[3], v[4]};
      s.velocity_W = {v[5], v[6], v[7]};
      s.yaw_rad = v[8];
      s.gimbal.yaw_rad = v[9];
      s.gimbal.pitch_rad = v[10];
      s.gimbal.roll_rad = v[11];
      if (v[12] != 0) s.attitude_W_B = Eigen::Quaterniond(v[13], v[14], v[15], v[16]);
      d->states.push_back(s);
    });
    exact_states = !d->states.empty();
    if (exact_states) {
      d->streams.push_back("pose: " + config.vehicle_state_topic + " (exact, " +
                           std::to_string(d->states.size()) + ")");
    }
  }
  if (!exact_states) {
    std::string pose_topic;
    std::string kind;
    if (has(config.pose_topic)) {
      const std::string& t = types[config.pose_topic];
      kind = t == kOdometry ? "odometry" : t == kPoseStamped ? "pose" : t == kTfMessage ? "tf" : "";
      if (kind.empty() || (config.pose_type != "auto" && config.pose_type != kind)) {
        throw wrongType(config.pose_topic,
                        config.pose_type == "auto"
                            ? std::string(kOdometry) + ", " + kPoseStamped + " or " + kTfMessage
                            : config.pose_type);
      }
      pose_topic = config.pose_topic;
    } else if ((config.pose_type == "auto" || config.pose_type == "tf") && has(config.tf_topic) &&
               types[config.tf_topic] == kTfMessage) {
      pose_topic = config.tf_topic;
      kind = "tf";
    }
    if (!pose_topic.empty()) {
      const std::string world = stripSlash(config.tf_world_frame);
      const std::string body = stripSlash(config.tf_body_frame);
      // A message that cannot be read is a BagError (readOrThrow), as on every stream read
      // here; only the scan and frame sources skip bad messages (and count them).
      forEach(pose_topic, [&](const rosbag::MessageInstance& m) {
        if (kind == "odometry") {
          auto o = readOrThrow<nav_msgs::Odometry>(path, m);
          if (!o) return;
          RawPose p;
          p.stamp_ns = detail::nanoseconds(o->header.stamp);
          p.position = vec(o->pose.pose.position);
          p.q = detail::fromMsg(o->pose.pose.orientation);
          p.twist_linear = vec(o->twist.twist.linear);
          raw.push_back(p);
        } else if (kind == "pose") {
          auto o = readOrThrow<geometry_msgs::PoseStamped>(path, m);
          if (!o) return;
          RawPose p;
          p.stamp_ns = detail::nanoseconds(o->header.stamp);
          p.position = vec(o->pose.position);
          p.q = detail::fromMsg(o->pose.orientation);
          raw.push_back(p);
        } else {
          auto tf = readOrThrow<tf2_msgs::TFMessage>(path, m);
          if (!tf) return;
          for (const auto& t : tf->transforms) {
            if (stripSlash(t.header.frame_id) != world || stripSlash(t.child_frame_id) != body)
              continue;
            RawPose p;
            p.stamp_ns = detail::nanoseconds(t.header.stamp);
            p.position = vec(t.transform.translation);
            p.q = detail::fromMsg(t.transform.rotation);
            raw.push_back(p);
          }
        }
      });
      d->streams.push_back("pose: " + pose_topic + " (" + kind + ", " + std::to_string(raw.size()) +
                           ")");
    }
    if (raw.empty()) {
      throw missing("vehicle pose", "tried " + config.vehicle_state_topic +
                                        " (cinepilot exact state), " + config.pose_topic + " (" +
                                        kOdometry + " or " + kPoseStamped + "), " +
                                        config.tf_topic + " (" + config.tf_world_frame + " -> " +
                                        config.tf_body_frame + ")");
    }
    std::stable_sort(raw.begin(), raw.end(),
                     [](const RawPose& a, const RawPose& b) { return a.stamp_ns < b.stamp_ns; });
  }

  // Offset without meta: the earliest stamp of the replayed streams becomes 0.
  if (!d->has_meta) {
    std::int64_t first = std::numeric_limits<std::int64_t>::max();
    if (!raw.empty()) first = raw.front().stamp_ns;
    auto firstHeader = [&](const std::string& topic, auto tag) {
      using M = typename decltype(tag)::type;
      rosbag::View v(bag, rosbag::TopicQuery(topic));
      for (const rosbag::MessageInstance& m : v) {
        // A message that cannot be read is skipped, as the scan and frame sources skip it.
        try {
          auto msg = readMessage<M>(m);
          if (msg) {
            first = std::min(first, detail::nanoseconds(msg->header.stamp));
            return;
          }
        } catch (const ros::Exception&) {
        }
      }
    };
    struct CloudTag {
      using type = sensor_msgs::PointCloud2;
    };
    struct CompressedTag {
      using type = sensor_msgs::CompressedImage;
    };
    struct ImageTag {
      using type = sensor_msgs::Image;
    };
    if (d->have_lidar) firstHeader(config.lidar_topic, CloudTag{});
    if (d->have_camera) {
      if (d->camera_compressed)
        firstHeader(camera_topic, CompressedTag{});
      else
        firstHeader(camera_topic, ImageTag{});
    }
    d->offset_ns = first == std::numeric_limits<std::int64_t>::max() ? 0 : first;
  }

  // Gimbal angles for non-exact poses.
  if (!exact_states) {
    std::vector<std::pair<std::int64_t, GimbalAngles>> gimbal;
    if (has(config.gimbal_topic)) {
      if (types[config.gimbal_topic] != kVector3Stamped)
        throw wrongType(config.gimbal_topic, kVector3Stamped);
      forEach(config.gimbal_topic, [&](const rosbag::MessageInstance& m) {
        auto g = readOrThrow<geometry_msgs::Vector3Stamped>(path, m);
        if (!g) return;
        GimbalAngles a;
        a.roll_rad = g->vector.x;
        a.pitch_rad = g->vector.y;
        a.yaw_rad = g->vector.z;
        gimbal.emplace_back(detail::nanoseconds(g->header.stamp), a);
      });
      std::stable_sort(gimbal.begin(), gimbal.end(),
                       [](const auto& a, const auto& b) { return a.first < b.first; });
    }
    if (gimbal.empty()) {
      d->warnings.push_back("no gimbal angles (topic " + config.gimbal_topic +
                            " absent): the camera is taken as fixed to the body (fixed_gimbal)");
    }
    const bool twist_world = twist_frame == "world";
    for (std::size_t i = 0; i < raw.size(); ++i) {
      const RawPose& p = raw[i];
      VehicleState s;
      s.timestamp = s.timestamp_sample = pipelineSeconds(p.stamp_ns, d->offset_ns);
      s.position_W = p.position;
      s.attitude_W_B = p.q;
      s.yaw_rad = detail::yawOf(p.q);
      if (p.twist_linear) {
        s.velocity_W = twist_world ? *p.twist_linear : Eigen::Vector3d(p.q * *p.twist_linear);
      } else if (raw.size() > 1) {
        // No twist in the message: central difference of the positions.
        const RawPose& a = raw[i == 0 ? 0 : i - 1];
        const RawPose& b = raw[i + 1 < raw.size() ? i + 1 : i];
        const double dt = static_cast<double>(b.stamp_ns - a.stamp_ns) * 1e-9;
        if (dt > 0) s.velocity_W = (b.position - a.position) / dt;
      }
      s.gimbal = config.fixed_gimbal;
      if (!gimbal.empty()) {
        // Latest angles at or before the pose (the first ones before them).
        auto it = std::upper_bound(gimbal.begin(), gimbal.end(), p.stamp_ns,
                                   [](std::int64_t t, const auto& g) { return t < g.first; });
        s.gimbal = (it == gimbal.begin() ? *it : *std::prev(it)).second;
      }
      d->states.push_back(s);
    }
    if (raw.size() > 0 && !raw.front().twist_linear) {
      d->warnings.push_back("pose stream has no velocity: velocities are central differences");
    }
    if (raw.front().twist_linear && config.odometry_twist_frame == "auto" && !d->has_meta) {
      d->warnings.push_back(
          "odometry twist taken in the child (body) frame (REP 105); set "
          "odometry_twist_frame: world if the bag stores it in the world frame");
    }
  }
  std::stable_sort(
      d->states.begin(), d->states.end(),
      [](const VehicleState& a, const VehicleState& b) { return a.timestamp < b.timestamp; });

  // Exact stamps of scans and frames (cinepilot bags).
  auto exact = std::make_shared<ExactMap>();
  if (d->has_meta && has(config.exact_stamps_topic) &&
      types[config.exact_stamps_topic] == kFloat64Array) {
    forEach(config.exact_stamps_topic, [&](const rosbag::MessageInstance& m) {
      auto a = readOrThrow<std_msgs::Float64MultiArray>(path, m);
      if (!a || a->data.size() != 5) return;
      ExactStamp e;
      e.sequence = static_cast<std::uint64_t>(a->data[1]);
      e.timestamp = a->data[2];
      e.timestamp_sample = a->data[3];
      e.source_packets = static_cast<std::uint32_t>(a->data[4]);
      (*exact)[{static_cast<int>(a->data[0]), detail::nanoseconds(m.getTime())}] = e;
    });
  }
  d->exact = exact;

  // Truth boxes.
  if (has(config.truth_box_topic) && types[config.truth_box_topic] == kFloat64Array) {
    forEach(config.truth_box_topic, [&](const rosbag::MessageInstance& m) {
      auto a = readOrThrow<std_msgs::Float64MultiArray>(path, m);
      if (!a || a->data.size() != static_cast<std::size_t>(topics::kTruthBoxSize)) return;
      TruthBox b;
      b.timestamp = d->has_meta ? a->data[0] : secondsOf(m.getTime(), d->offset_ns);
      if (a->data[1] != 0) b.box_px = cv::Rect2d(a->data[3], a->data[4], a->data[5], a->data[6]);
      b.detectable = a->data[2] != 0;
      d->truth.push_back(b);
    });
    std::stable_sort(d->truth.begin(), d->truth.end(), [](const TruthBox& a, const TruthBox& b) {
      return a.timestamp < b.timestamp;
    });
  }

  // Camera model.
  if (has(config.camera_info_topic) &&
      types[config.camera_info_topic] == "sensor_msgs/CameraInfo") {
    rosbag::View v(bag, rosbag::TopicQuery(config.camera_info_topic));
    for (const rosbag::MessageInstance& m : v) {
      auto info = readOrThrow<sensor_msgs::CameraInfo>(path, m);
      if (info) d->camera_model = detail::fromCameraInfo(*info);
      break;
    }
  }
  impl_ = std::move(d);
} catch (const ros::Exception& e) {
  throw damaged(path, std::string("reading its index failed (") + e.what() + ")");
}

BagReplay::~BagReplay() = default;

std::unique_ptr<ScanSource> BagReplay::scanSource(const SourceOptions& options) const {
  if (!impl_->have_lidar) return nullptr;
  return std::make_unique<BagScanSource>(impl_, options);
}

std::unique_ptr<FrameSource> BagReplay::frameSource(const SourceOptions& options) const {
  if (!impl_->have_camera) return nullptr;
  return std::make_unique<BagFrameSource>(impl_, options);
}

const std::vector<VehicleState>& BagReplay::states() const { return impl_->states; }
std::unique_ptr<ReplayFlight> BagReplay::flight() const {
  return std::make_unique<ReplayFlight>(impl_->states);
}
std::optional<CameraModel> BagReplay::cameraModel() const { return impl_->camera_model; }
const std::vector<TruthBox>& BagReplay::truthBoxes() const { return impl_->truth; }

std::optional<TruthBox> BagReplay::truthBoxAt(double frame_stamp_s, double tolerance_s) const {
  const auto& v = impl_->truth;
  auto it = std::lower_bound(v.begin(), v.end(), frame_stamp_s - tolerance_s,
                             [](const TruthBox& b, double t) { return b.timestamp < t; });
  if (it != v.end() && std::abs(it->timestamp - frame_stamp_s) <= tolerance_s) return *it;
  return std::nullopt;
}

const std::vector<std::string>& BagReplay::warnings() const { return impl_->warnings; }
std::int64_t BagReplay::offsetNanoseconds() const { return impl_->offset_ns; }
bool BagReplay::hasMeta() const { return impl_->has_meta; }
const std::string& BagReplay::metaJson() const { return impl_->meta_json; }
std::size_t BagReplay::scanCount() const { return impl_->scans; }
std::size_t BagReplay::frameCount() const { return impl_->frames; }
const std::vector<std::string>& BagReplay::streams() const { return impl_->streams; }
const std::string& BagReplay::path() const { return impl_->path; }

// ----------------------------------------------------------------------------------------
struct ReplayFlight::Impl {
  std::vector<VehicleState> states;
  mutable std::mutex mutex;
  double t_s = 0;
  bool started = false;
  std::uint64_t setpoints = 0, gimbal_commands = 0;
};

ReplayFlight::ReplayFlight(std::vector<VehicleState> states) : impl_(std::make_shared<Impl>()) {
  if (states.empty()) throw std::invalid_argument("ReplayFlight: no recorded states");
  impl_->states = std::move(states);
  impl_->t_s = impl_->states.front().timestamp;
}

void ReplayFlight::advanceTo(double t_s) {
  if (!std::isfinite(t_s)) return;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->t_s = t_s;
}

double ReplayFlight::time() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->t_s;
}

bool ReplayFlight::start(std::string* /*error*/) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->started = true;
  return true;
}

VehicleState ReplayFlight::state() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  const auto& v = impl_->states;
  // 1 us of slack: a replay time accumulated step by step (t += dt) can land an ulp before
  // the recorded stamp k * dt of the same step; recorded states are >= 1 ms apart.
  const double t = impl_->t_s + 1e-6;
  auto it = std::upper_bound(v.begin(), v.end(), t,
                             [](double a, const VehicleState& s) { return a < s.timestamp; });
  return it == v.begin() ? v.front() : *std::prev(it);
}

bool ReplayFlight::sendSetpoint(const control::Setpoint& /*setpoint*/) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  ++impl_->setpoints;
  return true;
}

bool ReplayFlight::sendGimbal(const GimbalAngles& /*gimbal*/) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  ++impl_->gimbal_commands;
  return true;
}

std::uint64_t ReplayFlight::setpoints() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->setpoints;
}

std::uint64_t ReplayFlight::gimbalCommands() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->gimbal_commands;
}

bool ReplayFlight::finished() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->t_s > impl_->states.back().timestamp;
}

}  // namespace cinepilot::record
