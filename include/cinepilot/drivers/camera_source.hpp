#pragma once
/// @file
/// `VideoFrameSource`: camera frames from a V4L2 device, a GStreamer pipeline, a video file or
/// an image sequence, behind the `FrameSource` interface (msg/source.hpp). URIs:
///
///   v4l2:/dev/video0                    live, cv::VideoCapture with CAP_V4L2
///   gst:PIPELINE                        live, CAP_GSTREAMER; PIPELINE must end in `appsink`
///                                       (e.g. `gst:v4l2src ! videoconvert ! appsink`)
///   file:clip.mp4                       not live, CAP_FFMPEG (if FFmpeg refuses it, CAP_ANY's
///                                       other file backends except GPHOTO2, a USB camera probe)
///   file:img/%06d.jpg                   not live, an image sequence (printf pattern, one %d)
///
/// Timestamps (pipeline clock, SourceOptions::origin):
///  - live: `steady_clock::now() - origin` when `grab()` returns, minus
///    `Config::live_latency_s`. The frame was exposed earlier than that by the exposure, the
///    sensor readout and the driver's queue; with the default queue of 1 frame and latency 0
///    the stamp is late by roughly one frame period. Set `live_latency_s` to a measured value
///    (docs/sensors.md) to centre it on the exposure. NOTE(camera): V4L2 buffers carry a
///    driver timestamp (CLOCK_MONOTONIC for most drivers, the steady clock's source on Linux)
///    that OpenCV's V4L2 backend may report as CAP_PROP_POS_MSEC; using it would remove the
///    queue latency, but it is not used until checked on a real device.
///  - files: the container's CAP_PROP_POS_MSEC when it increases frame to frame, else frame
///    index / fps, where fps is the container's (CAP_PROP_FPS) or `Config::fps_hint` (default
///    10 Hz for image sequences and for videos without a rate). Rebased so the first frame is
///    at `SourceOptions::start_offset_s`. With `SourceOptions::pace_realtime` a frame is
///    delivered when `origin + stamp` is reached on the steady clock.
///
/// Counters: `packets` = frames read from the file or device (corrupt ones included),
/// `bad_packets` = frames that failed to grab or decode (skipped), `messages` = frames delivered.
///
/// Thread safety: single-threaded like every Source (one thread calls next()). Not copyable
/// (owns a capture device); movable through unique_ptr only.

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/videoio.hpp>

#include "cinepilot/msg/camera_image.hpp"
#include "cinepilot/msg/source.hpp"

namespace cinepilot::drivers {

class VideoFrameSource : public FrameSource {
 public:
  struct Config {
    /// [Hz] frame rate for stamping files without one (image sequences always; video files
    /// whose container has none). 0: 10 Hz. Set from `--camera-fps`.
    double fps_hint = 0.0;
    /// [s] subtracted from live stamps (capture-to-grab latency, measured for the rig).
    double live_latency_s = 0.0;
    /// Frames the live driver may queue (CAP_PROP_BUFFERSIZE; 1 keeps the newest frame, so
    /// stamps stay close to the exposure). Ignored by backends that do not support it.
    int live_buffer_frames = 1;
    /// Live: consecutive failed grabs after which next() throws (the device is gone).
    int max_consecutive_grab_failures = 5;
    /// Image sequences: file indices scanned for the first frame (OpenCV's CAP_IMAGES scans
    /// a similar range), e.g. `%06d` starting at 000001.
    int max_first_index = 1000;

    /// Empty when valid, else a message naming the field.
    std::string validate() const;
  };

  enum class Kind { kV4l2, kGstreamer, kVideoFile, kImageSequence };

  /// Opens the source.
  /// @throws std::invalid_argument naming the URI for an unknown scheme, a missing file or
  ///         device, an image pattern that matches no file, a pattern with other than one
  ///         integer conversion, `gst:` without GStreamer in OpenCV or without `appsink`, or
  ///         an invalid config.
  /// @throws std::runtime_error naming the URI when an existing device or file cannot be
  ///         opened by OpenCV.
  VideoFrameSource(const std::string& uri, const SourceOptions& options, const Config& config);
  /// Same with a default Config whose `fps_hint` is `fps_hint`.
  VideoFrameSource(const std::string& uri, const SourceOptions& options, double fps_hint = 0.0);
  ~VideoFrameSource() override;

  VideoFrameSource(const VideoFrameSource&) = delete;
  VideoFrameSource& operator=(const VideoFrameSource&) = delete;

  /// Files: stamp of the next frame (reads it ahead, skipping corrupt frames); nullopt at the
  /// end. Live: always nullopt.
  std::optional<double> nextStamp() override;
  /// The next frame (8-bit BGR). Files: nullopt at the end, or when pacing and the frame is
  /// not due within `timeout_s` (the frame is kept for the next call). Live: waits for the
  /// device's next frame; a live grab is not interruptible, so `timeout_s` is only as good as
  /// the backend's own read timeout. A corrupt or unreadable frame is counted in
  /// `bad_packets` and skipped.
  /// @throws std::runtime_error when a live device fails `max_consecutive_grab_failures`
  ///         times in a row.
  std::optional<CameraImage> next(double timeout_s) override;
  bool exhausted() const override { return exhausted_; }
  bool isLive() const override { return kind_ == Kind::kV4l2 || kind_ == Kind::kGstreamer; }
  /// The URI as given, e.g. "file:img/%06d.jpg".
  std::string name() const override { return uri_; }
  SourceCounters counters() const override { return counters_; }

  Kind kind() const { return kind_; }
  /// [Hz] rate used for index-based stamps (files); 0 for live sources.
  double fps() const { return fps_; }
  /// Frames in an image sequence (files present, corrupt ones included) or the container's
  /// frame count for a video; nullopt when unknown (live, or a container without a count).
  std::optional<std::int64_t> frameCount() const { return frame_count_; }
  /// Image size of the first frame read so far (0 x 0 before). For live sources the driver's
  /// configured size after opening.
  int widthPx() const { return width_px_; }
  int heightPx() const { return height_px_; }

 private:
  void openSequence(const std::string& pattern);
  void openVideoFile(const std::string& path);
  void openLive(const std::string& target, int api);
  // Reads the next good frame of a file source into pending_; sets end_ at the end.
  void readAhead();
  std::optional<CameraImage> readSequenceFrame();
  std::optional<CameraImage> readVideoFrame();
  std::optional<CameraImage> grabLive();

  std::string uri_;
  SourceOptions options_;
  Config config_;
  Kind kind_ = Kind::kVideoFile;
  cv::VideoCapture cap_;
  SourceCounters counters_;
  double fps_ = 0;
  std::optional<std::int64_t> frame_count_;
  int width_px_ = 0;
  int height_px_ = 0;
  bool exhausted_ = false;
  bool end_ = false;                    // file: nothing left to read ahead
  std::optional<CameraImage> pending_;  // file: read-ahead frame
  // Image sequence.
  std::string pattern_;
  std::int64_t first_index_ = 0;
  std::int64_t next_index_ = 0;  // file index of the next frame to read
  // Video file.
  std::int64_t video_frame_ = 0;  // frames read so far
  double first_media_s_ = 0;
  double last_media_s_ = 0;
  int use_pos_msec_ = -1;  // -1: undecided, 0: index / fps, 1: POS_MSEC
  // Live.
  int grab_failures_ = 0;
  std::uint64_t live_sequence_ = 0;
};

/// Opens the frame source for `uri` (see VideoFrameSource). `fps_hint` [Hz] is
/// `--camera-fps` (0: the default). @throws as VideoFrameSource's constructor.
std::unique_ptr<FrameSource> makeFrameSource(const std::string& uri, const SourceOptions& options,
                                             double fps_hint);

}  // namespace cinepilot::drivers
