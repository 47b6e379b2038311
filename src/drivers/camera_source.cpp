#include "cinepilot/drivers/camera_source.hpp"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <system_error>
#include <thread>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio/registry.hpp>

namespace cinepilot::drivers {
namespace {

constexpr double kDefaultFileFps = 10.0;

bool isRegularFile(const std::string& path) {
  std::error_code ec;
  return std::filesystem::is_regular_file(path, ec);
}

bool exists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::exists(path, ec);
}

bool startsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

// Checks that `pattern` has exactly one integer conversion of the form %d, %0Nd or %Nd (N up
// to 2 digits) and no other '%' except "%%", so it is safe to hand to snprintf.
bool validSequencePattern(const std::string& pattern) {
  int conversions = 0;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') continue;
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    if (j < pattern.size() && pattern[j] == '0') ++j;
    std::size_t digits = 0;
    while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j]))) {
      ++j;
      ++digits;
    }
    if (digits > 2 || j >= pattern.size() || pattern[j] != 'd') return false;
    ++conversions;
    i = j;
  }
  return conversions == 1;
}

std::string formatIndex(const std::string& pattern, std::int64_t index) {
  char buf[4096];
  const int n = std::snprintf(buf, sizeof(buf), pattern.c_str(), static_cast<int>(index));
  if (n < 0 || n >= static_cast<int>(sizeof(buf))) return {};
  return std::string(buf, static_cast<std::size_t>(n));
}

// 8-bit BGR from whatever the decoder gave; false for formats the pipeline cannot use.
bool toBgr8(cv::Mat* frame) {
  if (frame->empty()) return false;
  cv::Mat m = *frame;
  if (m.depth() == CV_16U) {
    m.convertTo(m, CV_8U, 1.0 / 256.0);
  } else if (m.depth() != CV_8U) {
    return false;
  }
  if (m.channels() == 1) {
    cv::cvtColor(m, m, cv::COLOR_GRAY2BGR);
  } else if (m.channels() == 4) {
    cv::cvtColor(m, m, cv::COLOR_BGRA2BGR);
  } else if (m.channels() != 3) {
    return false;
  }
  *frame = m;
  return true;
}

}  // namespace

std::string VideoFrameSource::Config::validate() const {
  if (!std::isfinite(fps_hint) || fps_hint < 0 || fps_hint > 1000) {
    return "camera.fps_hint must be in [0, 1000] Hz (0: default)";
  }
  if (!std::isfinite(live_latency_s) || live_latency_s < 0 || live_latency_s > 10) {
    return "camera.live_latency_s must be in [0, 10] s";
  }
  if (live_buffer_frames < 1) return "camera.live_buffer_frames must be >= 1";
  if (max_consecutive_grab_failures < 1) return "camera.max_consecutive_grab_failures must be >= 1";
  if (max_first_index < 0) return "camera.max_first_index must be >= 0";
  return {};
}

VideoFrameSource::VideoFrameSource(const std::string& uri, const SourceOptions& options,
                                   double fps_hint)
    : VideoFrameSource(uri, options, [fps_hint] {
        Config c;
        c.fps_hint = fps_hint;
        return c;
      }()) {}

VideoFrameSource::VideoFrameSource(const std::string& uri, const SourceOptions& options,
                                   const Config& config)
    : uri_(uri), options_(options), config_(config) {
  if (const std::string e = config_.validate(); !e.empty()) {
    throw std::invalid_argument("camera source '" + uri + "': " + e);
  }
  if (startsWith(uri, "v4l2:")) {
    kind_ = Kind::kV4l2;
    openLive(uri.substr(5), cv::CAP_V4L2);
  } else if (startsWith(uri, "gst:")) {
    kind_ = Kind::kGstreamer;
    openLive(uri.substr(4), cv::CAP_GSTREAMER);
  } else if (startsWith(uri, "file:")) {
    const std::string path = uri.substr(5);
    if (path.empty()) throw std::invalid_argument("camera source '" + uri + "': empty path");
    if (path.find('%') != std::string::npos) {
      kind_ = Kind::kImageSequence;
      openSequence(path);
    } else {
      kind_ = Kind::kVideoFile;
      openVideoFile(path);
    }
  } else {
    throw std::invalid_argument("camera source '" + uri +
                                "': unknown scheme (use v4l2:/dev/videoN, gst:PIPELINE or "
                                "file:PATH)");
  }
}

VideoFrameSource::~VideoFrameSource() = default;

void VideoFrameSource::openSequence(const std::string& pattern) {
  if (!validSequencePattern(pattern)) {
    throw std::invalid_argument("camera source '" + uri_ +
                                "': an image pattern needs exactly one %d, %0Nd or %Nd "
                                "conversion");
  }
  pattern_ = pattern;
  bool found = false;
  for (std::int64_t i = 0; i <= config_.max_first_index; ++i) {
    if (isRegularFile(formatIndex(pattern_, i))) {
      first_index_ = i;
      found = true;
      break;
    }
  }
  if (!found) {
    throw std::invalid_argument("camera source '" + uri_ + "': the pattern matches no file (" +
                                formatIndex(pattern_, 0) + " .. " +
                                formatIndex(pattern_, config_.max_first_index) + ")");
  }
  // The sequence is the run of consecutive indices that exist; a corrupt file inside it is
  // skipped at read time, a missing one ends it (as OpenCV's CAP_IMAGES does).
  std::int64_t count = 0;
  while (isRegularFile(formatIndex(pattern_, first_index_ + count))) ++count;
  frame_count_ = count;
  next_index_ = first_index_;
  fps_ = config_.fps_hint > 0 ? config_.fps_hint : kDefaultFileFps;
}

void VideoFrameSource::openVideoFile(const std::string& path) {
  if (!isRegularFile(path)) {
    throw std::invalid_argument("camera source '" + uri_ + "': no such file");
  }
  // FFmpeg first, then OpenCV's other file backends in CAP_ANY's order, except GPHOTO2: it reads
  // no file (it takes the path as a camera name and runs libgphoto2's camera autodetection over
  // every USB device), and that autodetection leaks libusb's device lists from a libgphoto2_port
  // plugin unloaded before exit, so LeakSanitizer cannot even name it for a suppression (a
  // garbage file under ASan, BadInput.EveryCaseExitsTwoWithOneLineBeforeAnyWork).
  bool opened = cap_.open(path, cv::CAP_FFMPEG);
  for (const cv::VideoCaptureAPIs api : cv::videoio_registry::getStreamBackends()) {
    if (opened) break;
    if (api != cv::CAP_FFMPEG && api != cv::CAP_GPHOTO2) opened = cap_.open(path, api);
  }
  if (!opened) {
    throw std::runtime_error("camera source '" + uri_ + "': OpenCV cannot open the video");
  }
  const double container_fps = cap_.get(cv::CAP_PROP_FPS);
  if (std::isfinite(container_fps) && container_fps > 0 && container_fps <= 1000) {
    fps_ = container_fps;
  } else {
    fps_ = config_.fps_hint > 0 ? config_.fps_hint : kDefaultFileFps;
  }
  const double n = cap_.get(cv::CAP_PROP_FRAME_COUNT);
  if (std::isfinite(n) && n > 0) frame_count_ = static_cast<std::int64_t>(n);
  width_px_ = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_WIDTH));
  height_px_ = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_HEIGHT));
}

void VideoFrameSource::openLive(const std::string& target, int api) {
  if (target.empty()) throw std::invalid_argument("camera source '" + uri_ + "': empty target");
  if (api == cv::CAP_V4L2) {
    if (!exists(target)) {
      throw std::invalid_argument("camera source '" + uri_ + "': no such device");
    }
  } else {
    if (!cv::videoio_registry::hasBackend(cv::CAP_GSTREAMER)) {
      throw std::invalid_argument("camera source '" + uri_ +
                                  "': this OpenCV was built without GStreamer "
                                  "(cv::getBuildInformation(), 'Video I/O')");
    }
    if (target.find("appsink") == std::string::npos) {
      throw std::invalid_argument("camera source '" + uri_ +
                                  "': the pipeline must end in appsink (e.g. '... ! "
                                  "videoconvert ! appsink')");
    }
  }
  if (!cap_.open(target, api)) {
    throw std::runtime_error("camera source '" + uri_ + "': OpenCV cannot open it");
  }
  cap_.set(cv::CAP_PROP_BUFFERSIZE, config_.live_buffer_frames);  // ignored where unsupported
  width_px_ = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_WIDTH));
  height_px_ = static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_HEIGHT));
}

std::optional<CameraImage> VideoFrameSource::readSequenceFrame() {
  while (next_index_ < first_index_ + *frame_count_) {
    const std::int64_t index = next_index_++;
    ++counters_.packets;
    cv::Mat frame = cv::imread(formatIndex(pattern_, index), cv::IMREAD_COLOR);
    if (!toBgr8(&frame)) {
      ++counters_.bad_packets;  // unreadable or corrupt (libjpeg refuses truncated files)
      continue;
    }
    CameraImage img;
    img.sequence = static_cast<std::uint64_t>(index - first_index_);
    img.timestamp = options_.start_offset_s + static_cast<double>(index - first_index_) / fps_;
    img.bgr = std::move(frame);
    return img;
  }
  return std::nullopt;
}

std::optional<CameraImage> VideoFrameSource::readVideoFrame() {
  int consecutive_bad = 0;
  while (true) {
    cv::Mat frame;
    const bool ok = cap_.read(frame);
    const std::int64_t k = video_frame_;
    if (ok) ++counters_.packets;
    if (!ok || !toBgr8(&frame)) {
      // A failed read before the container's last frame is a bad frame, not the end; give up
      // after a few in a row (a truncated file).
      if (frame_count_ && k + 1 < *frame_count_ && consecutive_bad < 10) {
        if (!ok) ++counters_.packets;
        ++counters_.bad_packets;
        ++consecutive_bad;
        ++video_frame_;
        continue;
      }
      return std::nullopt;
    }
    ++video_frame_;
    const double pos_s = cap_.get(cv::CAP_PROP_POS_MSEC) / 1000.0;
    double rel_s = static_cast<double>(k) / fps_;
    if (k == 0) {
      first_media_s_ = std::isfinite(pos_s) ? pos_s : 0.0;
      rel_s = 0.0;
    } else {
      if (use_pos_msec_ < 0) use_pos_msec_ = (std::isfinite(pos_s) && pos_s > first_media_s_);
      if (use_pos_msec_ == 1) {
        // Container time, kept strictly increasing (a repeated pts gets one frame period).
        rel_s = pos_s - first_media_s_;
        if (!(rel_s > last_media_s_)) rel_s = last_media_s_ + 1.0 / fps_;
      }
    }
    last_media_s_ = rel_s;
    CameraImage img;
    img.sequence = static_cast<std::uint64_t>(k);
    img.timestamp = options_.start_offset_s + rel_s;
    img.bgr = std::move(frame);
    if (width_px_ == 0) {
      width_px_ = img.bgr.cols;
      height_px_ = img.bgr.rows;
    }
    return img;
  }
}

void VideoFrameSource::readAhead() {
  if (pending_ || end_) return;
  pending_ = kind_ == Kind::kImageSequence ? readSequenceFrame() : readVideoFrame();
  if (!pending_) {
    end_ = true;
  } else if (width_px_ == 0) {
    width_px_ = pending_->bgr.cols;
    height_px_ = pending_->bgr.rows;
  }
}

std::optional<CameraImage> VideoFrameSource::grabLive() {
  if (!cap_.grab()) {
    ++counters_.packets;
    ++counters_.bad_packets;
    if (++grab_failures_ >= config_.max_consecutive_grab_failures) {
      throw std::runtime_error("camera source '" + uri_ + "': " + std::to_string(grab_failures_) +
                               " grabs failed in a row (device gone or stream ended)");
    }
    return std::nullopt;
  }
  // Stamp first: retrieve() decodes/converts and would add its own time to the latency.
  const auto grabbed = std::chrono::steady_clock::now();
  ++counters_.packets;
  cv::Mat frame;
  if (!cap_.retrieve(frame) || !toBgr8(&frame)) {
    ++counters_.bad_packets;
    ++grab_failures_;
    return std::nullopt;
  }
  grab_failures_ = 0;
  CameraImage img;
  img.timestamp =
      std::chrono::duration<double>(grabbed - options_.origin).count() - config_.live_latency_s;
  img.sequence = live_sequence_++;
  img.bgr = std::move(frame);
  width_px_ = img.bgr.cols;
  height_px_ = img.bgr.rows;
  ++counters_.messages;
  return img;
}

std::optional<double> VideoFrameSource::nextStamp() {
  if (isLive()) return std::nullopt;
  readAhead();
  if (!pending_) return std::nullopt;
  return pending_->timestamp;
}

std::optional<CameraImage> VideoFrameSource::next(double timeout_s) {
  if (isLive()) return grabLive();
  readAhead();
  if (!pending_) {
    exhausted_ = true;
    return std::nullopt;
  }
  if (options_.pace_realtime) {
    const auto due =
        options_.origin + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                              std::chrono::duration<double>(pending_->timestamp));
    const auto now = std::chrono::steady_clock::now();
    if (due > now) {
      const double wait_s = std::chrono::duration<double>(due - now).count();
      const double budget_s = std::isfinite(timeout_s) && timeout_s > 0 ? timeout_s : 0.0;
      if (wait_s > budget_s) {
        if (budget_s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(budget_s));
        return std::nullopt;
      }
      std::this_thread::sleep_until(due);
    }
  }
  CameraImage out = std::move(*pending_);
  pending_.reset();
  ++counters_.messages;
  // Read the following frame now so that exhausted() turns true right after the last frame.
  readAhead();
  if (!pending_) exhausted_ = true;
  return out;
}

std::unique_ptr<FrameSource> makeFrameSource(const std::string& uri, const SourceOptions& options,
                                             double fps_hint) {
  return std::make_unique<VideoFrameSource>(uri, options, fps_hint);
}

}  // namespace cinepilot::drivers
