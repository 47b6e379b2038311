// vision_replay: runs the detector + tracker (ActorTracker: detect every N frames or on loss,
// KCF/CSRT in between) over a video file and writes an annotated video and a JSON of boxes
// and per-stage times (median, p95).
//
//   vision_replay VIDEO --out DIR [--config config/vision.yaml] [--start F] [--frames N]
//                       [--every N] [--backend kcf|csrt|none] [--fps 10]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cinepilot/vision/actor_localizer.hpp"

namespace cv_ = cinepilot::vision;
using nlohmann::json;

namespace {

json stats(std::vector<double> v) {
  json j;
  j["count"] = v.size();
  if (v.empty()) return j;
  std::sort(v.begin(), v.end());
  auto q = [&](double p) { return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))]; };
  j["median_ms"] = q(0.5);
  j["p95_ms"] = q(0.95);
  j["max_ms"] = v.back();
  return j;
}

json box(const cv::Rect2d& b) { return {b.x, b.y, b.width, b.height}; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Run detector + tracker over a video; write an annotated video and a JSON"};
  std::string video, out_dir, config_path, backend;
  int start = 0, frames = -1, every = 0;
  double fps = 0;
  app.add_option("video", video, "input video file")->required()->check(CLI::ExistingFile);
  app.add_option("--out", out_dir, "output directory (created)")->required();
  app.add_option("--config", config_path, "YAML with a vision: section");
  app.add_option("--start", start, "first frame index")->check(CLI::NonNegativeNumber);
  app.add_option("--frames", frames, "number of frames (default: to the end)");
  app.add_option("--every", every, "override tracker.detect_every_n_frames")->check(CLI::PositiveNumber);
  app.add_option("--backend", backend, "override tracker.backend (kcf, csrt, none)");
  app.add_option("--fps", fps, "time stamps at this rate (default: the video's, else 10)");
  CLI11_PARSE(app, argc, argv);

  cv_::VisionConfig cfg;
  try {
    if (!config_path.empty()) cfg = cv_::loadVisionConfig(config_path);
    if (every > 0) cfg.localizer.tracker.detect_every_n_frames = every;
    if (!backend.empty()) cfg.localizer.tracker.backend = backend;
    cv_::BoxTracker check(cfg.localizer.tracker);  // validates the tracker config
  } catch (const std::exception& e) {
    std::cerr << "vision_replay: " << e.what() << "\n";
    return 2;
  }
  std::string err;
  std::shared_ptr<cv_::Detector> detector = cv_::makeDetector(cfg.detector, &err);
  if (!detector) {
    std::cerr << "vision_replay: " << err << "\n";
    return 1;
  }
  if (!err.empty()) std::cerr << "vision_replay: warning: " << err << "\n";

  cv::VideoCapture cap(video);
  if (!cap.isOpened()) {
    std::cerr << "vision_replay: cannot open " << video << "\n";
    return 1;
  }
  if (fps <= 0) fps = cap.get(cv::CAP_PROP_FPS);
  if (!(fps > 0 && fps < 1000)) fps = 10;
  if (start > 0) cap.set(cv::CAP_PROP_POS_FRAMES, start);

  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) {
    std::cerr << "vision_replay: cannot create " << out_dir << ": " << ec.message() << "\n";
    return 1;
  }
  const std::string video_out = out_dir + "/annotated.avi";
  cv::VideoWriter writer;

  cv_::ActorTracker tracker(cfg.localizer.tracker, detector);
  json jframes = json::array();
  std::vector<double> det_ms, trk_ms;
  cv::Mat frame;
  int n = 0;
  for (int idx = start; frames < 0 || n < frames; ++idx, ++n) {
    if (!cap.read(frame) || frame.empty()) break;
    const double stamp = n / fps;
    const cv_::TrackOutput out = tracker.update(frame, stamp);
    if (out.detector_ran) det_ms.push_back(out.detection_ms);
    if (out.tracking_ms > 0 || out.state == cv_::TrackState::kTracking) trk_ms.push_back(out.tracking_ms);

    json jf;
    jf["index"] = idx;
    jf["stamp_s"] = stamp;
    jf["detector_ran"] = out.detector_ran;
    jf["state"] = out.state == cv_::TrackState::kTracking   ? "tracking"
                  : out.state == cv_::TrackState::kCoasting ? "coasting"
                                                            : "searching";
    jf["valid"] = out.valid;
    jf["track_id"] = out.track_id;
    if (out.track_id >= 0) {
      jf["box_px"] = box(out.box_px);
      jf["class"] = cv_::cocoClassName(out.class_id);
      jf["score"] = out.score;
    }
    jf["times_ms"] = {{"detection", out.detection_ms}, {"tracking", out.tracking_ms}};
    jframes.push_back(jf);

    // Annotation: the track (green when valid, orange when coasting) and the stage times.
    cv::Mat vis = frame.clone();
    if (out.track_id >= 0) {
      const cv::Scalar colour = out.valid ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 140, 255);
      cv::rectangle(vis, out.box_px, colour, 2);
      char label[96];
      std::snprintf(label, sizeof label, "#%d %s %.2f%s", out.track_id,
                    cv_::cocoClassName(out.class_id).c_str(), out.score, out.associated ? " det" : "");
      cv::putText(vis, label, cv::Point(static_cast<int>(out.box_px.x), std::max(12, static_cast<int>(out.box_px.y) - 4)),
                  cv::FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv::LINE_AA);
    }
    char hud[128];
    std::snprintf(hud, sizeof hud, "frame %d  det %.1f ms  trk %.1f ms  %s", idx, out.detection_ms,
                  out.tracking_ms, detector->name().c_str());
    cv::putText(vis, hud, cv::Point(8, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    if (!writer.isOpened()) {
      writer.open(video_out, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, vis.size());
      if (!writer.isOpened()) {
        std::cerr << "vision_replay: cannot write " << video_out << "\n";
        return 1;
      }
    }
    writer.write(vis);
    if (n % 50 == 0) std::cerr << "[vision_replay] frame " << idx << "\n";
  }
  if (n == 0) {
    std::cerr << "vision_replay: no frames read from " << video << "\n";
    return 1;
  }
  json j;
  j["video"] = video;
  j["detector"] = detector->name();
  j["tracker_backend"] = cfg.localizer.tracker.backend;
  j["detect_every_n_frames"] = cfg.localizer.tracker.detect_every_n_frames;
  j["frames_processed"] = n;
  j["annotated_video"] = video_out;
  j["stage_times"] = {{"detection", stats(det_ms)}, {"tracking", stats(trk_ms)}};
  j["frames"] = jframes;
  std::ofstream(out_dir + "/replay.json") << j.dump(1) << "\n";
  std::cout << json{{"frames_processed", n}, {"stage_times", j["stage_times"]}}.dump(2) << "\n";
  return 0;
}
