// vision_bench: per-stage times of the vision pipeline, one thread (cv::setNumThreads(1)):
// detection (NanoDet), tracking (KCF up-scaled / KCF as OpenCV ships it / CSRT), heading,
// ground projection and the filters, on vtest.avi and on frames rendered by the simulator's
// camera. JSON on stdout (median and p95 of wall time, and of this thread's CPU time, which is
// robust to other processes on a shared machine); progress on stderr. Nothing is asserted.
//
//   vision_bench [--video vtest.avi] [--model models/nanodet_m416_coco.onnx] [--frames 100]
//                [--heading-model tools/heading/heading_cnn.onnx]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <random>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cinepilot/core/frames.hpp"
#include "cinepilot/vision/actor_localizer.hpp"

#ifdef CINEPILOT_HAVE_SIM
#include "cinepilot/sim/camera_simulator.hpp"
#include "cinepilot/sim/scenario.hpp"
#include "cinepilot/sim/simulated_detector.hpp"
#include "cinepilot/sim/world.hpp"
#endif

namespace cv_ = cinepilot::vision;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

/// Wall and thread-CPU samples of one stage.
struct Samples {
  std::vector<double> wall, cpu;
  template <class F>
  auto time(F&& f) {
    const auto t0 = Clock::now();
    const double c0 = threadCpuMs();
    if constexpr (std::is_void_v<decltype(f())>) {
      f();
      cpu.push_back(threadCpuMs() - c0);
      wall.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    } else {
      auto r = f();
      cpu.push_back(threadCpuMs() - c0);
      wall.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      return r;
    }
  }
};

json summary(std::vector<double> v) {
  if (v.empty()) return nullptr;
  std::sort(v.begin(), v.end());
  auto q = [&](double p) { return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))]; };
  return {{"median", q(0.5)}, {"p95", q(0.95)}, {"count", v.size()}};
}

json summary(const Samples& s) { return {{"wall_ms", summary(s.wall)}, {"cpu_ms", summary(s.cpu)}}; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"vision per-stage timing (one thread)"};
  std::string video = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";
  std::string model = "models/nanodet_m416_coco.onnx";
  std::string heading_model = "tools/heading/heading_cnn.onnx";
  std::string centernet_model = "models/centernet_mbv3_512_coco.onnx";
  int frames = 100;
  app.add_option("--video", video, "video for detection/tracking");
  app.add_option("--model", model, "NanoDet ONNX");
  app.add_option("--heading-model", heading_model, "heading CNN ONNX (skipped if missing)");
  app.add_option("--centernet-model", centernet_model, "CenterNet ONNX (skipped if missing)");
  app.add_option("--frames", frames, "frames per stage")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  cv::setNumThreads(1);
  json out;
  out["threads"] = cv::getNumThreads();
  out["opencv"] = CV_VERSION;

  // ---------------- vtest: detection + tracking ----------------
  cv::VideoCapture cap(video);
  if (!cap.isOpened()) {
    std::cerr << "vision_bench: cannot open " << video << "\n";
    return 1;
  }
  std::vector<cv::Mat> clip;
  cap.set(cv::CAP_PROP_POS_FRAMES, 100);
  for (int i = 0; i <= frames; ++i) {
    cv::Mat f;
    if (!cap.read(f)) break;
    clip.push_back(f.clone());
  }
  cv_::DnnDetectorConfig dc;
  dc.model_path = model;
  std::unique_ptr<cv_::DnnDetector> det;
  try {
    det = std::make_unique<cv_::DnnDetector>(dc);
  } catch (const std::exception& e) {
    std::cerr << "vision_bench: " << e.what() << "\n";
    return 1;
  }
  std::cerr << "[vision_bench] detection on " << clip.size() << " vtest frames\n";
  Samples detection;
  std::vector<std::vector<cv_::Detection>> dets;
  det->detect(clip[0]);  // warm-up (allocations)
  for (const cv::Mat& f : clip) dets.push_back(detection.time([&] { return det->detect(f); }));
  json vt;
  vt["frame_size"] = {clip[0].cols, clip[0].rows};
  vt["detection"] = summary(detection);
  // The alternative detector on the first 30 frames, if fetched.
  if (std::filesystem::exists(centernet_model)) {
    cv_::CenterNetDetectorConfig cc;
    cc.model_path = centernet_model;
    cv_::CenterNetDetector cn(cc);
    Samples cs;
    cn.detect(clip[0]);
    for (size_t i = 0; i < std::min<size_t>(30, clip.size()); ++i) {
      cs.time([&] { return cn.detect(clip[i]); });
    }
    vt["detection_centernet"] = summary(cs);
    std::cerr << "[vision_bench] centernet\n";
  }

  // Tracking: start on every person of the first frame taller than 50 px, track all frames.
  auto bench_tracker = [&](cv_::TrackerConfig c, const char* name) {
    Samples s;
    int failures = 0, total = 0;
    for (const cv_::Detection& d : dets[0]) {
      if (d.class_id != 0 || d.box_px.height < 50) continue;
      cv_::BoxTracker t(c);
      t.init(clip[0], d.box_px);
      cv::Rect2d last = d.box_px;
      for (size_t i = 1; i < clip.size(); ++i) {
        const auto box = s.time([&] { return t.update(clip[i]); });
        ++total;
        if (box) last = *box;
        if (!box) {
          ++failures;
          // Keep timing a live tracker: restart on this frame's best-overlapping detection.
          cv::Rect2d restart = last;
          double best = 0;
          for (const cv_::Detection& e : dets[i]) {
            const double o = cv_::iou(e.box_px, last);
            if (o > best) best = o, restart = e.box_px;
          }
          t.init(clip[i], restart);
        }
      }
    }
    json j = summary(s);
    // Fraction of updates on which the tracker reported failure (it is then restarted).
    j["reported_failure_fraction"] = total ? static_cast<double>(failures) / total : 0.0;
    std::cerr << "[vision_bench] tracking " << name << "\n";
    return j;
  };
  cv_::TrackerConfig kcf;
  cv_::TrackerConfig kcf_native;
  kcf_native.min_template_px = 1;
  kcf_native.kcf_detect_threshold = 0.5;
  cv_::TrackerConfig csrt;
  csrt.backend = "csrt";
  csrt.min_template_px = 1;
  vt["tracking_kcf_upscaled"] = bench_tracker(kcf, "kcf (up-scaled window)");
  vt["tracking_kcf_opencv_defaults"] = bench_tracker(kcf_native, "kcf (OpenCV defaults)");
  vt["tracking_csrt"] = bench_tracker(csrt, "csrt");

  // Heading: velocity from a filter state; the CNN on vtest person crops if a model exists.
  Samples heading_velocity, heading_cnn;
  cv_::VelocityHeadingEstimator vh;
  cv_::HeadingInput hin;
  hin.velocity_W_mps = Eigen::Vector2d(1.0, 0.4);
  for (int i = 0; i < 1000; ++i) heading_velocity.time([&] { return vh.estimate(hin); });
  vt["heading_velocity"] = summary(heading_velocity);
  if (std::filesystem::exists(heading_model)) {
    cv_::CnnHeadingConfig hc;
    hc.model_path = heading_model;
    cv_::CnnHeadingEstimator cnn(hc);
    for (size_t i = 0; i < clip.size(); ++i) {
      for (const cv_::Detection& d : dets[i]) {
        cv_::HeadingInput in;
        in.bgr = &clip[i];
        in.box_px = d.box_px;
        heading_cnn.time([&] { return cnn.estimate(in); });
      }
    }
    vt["heading_cnn"] = summary(heading_cnn);
  } else {
    vt["heading_cnn"] = "model not found: " + heading_model;
  }
  out["vtest"] = vt;

  // ---------------- ground projection and filters (synthetic) ----------------
  {
    cinepilot::CameraModel cam = cinepilot::CameraModel::fromHorizontalFov(960, 540, 1.4);
    cam.distortion << -0.2, 0.05, 0.0, 0.0, 0.0;
    cv_::GroundProjector gp(cam);
    cinepilot::GimbalAngles g;
    g.pitch_rad = 0.5;
    const Eigen::Isometry3d T = cinepilot::cameraPose(cinepilot::bodyPose({0, 0, 10}, 0.3), g);
    Samples ground;
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> u(0, 1);
    for (int i = 0; i < 5000; ++i) {
      const cv::Rect2d b(u(rng) * 900, 270 + u(rng) * 200, 30, 60);
      ground.time([&] { return gp.projectBox(b, T); });
    }
    Samples kf_cv, kf_ctrv;
    cv_::ActorFilter cvf;
    cv_::ActorFilterConfig cc;
    cc.model = cv_::MotionModel::kCtrv;
    cv_::ActorFilter ctrv(cc);
    std::normal_distribution<double> n(0, 0.5);
    for (int k = 0; k < 5000; ++k) {
      const Eigen::Vector2d z(0.14 * k + n(rng), n(rng));
      const Eigen::Matrix2d R = 0.25 * Eigen::Matrix2d::Identity();
      kf_cv.time([&] { return cvf.updatePosition(0.1 * k, z, R); });
      kf_ctrv.time([&] { return ctrv.updatePosition(0.1 * k, z, R); });
    }
    Samples fc;
    for (int k = 0; k < 1000; ++k) fc.time([&] { return cvf.forecast(100, 0.1); });
    out["ground_projection"] = summary(ground);
    out["kf_cv_update"] = summary(kf_cv);
    out["kf_ctrv_update"] = summary(kf_ctrv);
    out["forecast_100_poses_cv"] = summary(fc);
  }

#ifdef CINEPILOT_HAVE_SIM
  // ---------------- simulated frames: the whole ActorLocalizer ----------------
  {
    namespace sim = cinepilot::sim;
    std::cerr << "[vision_bench] simulated frames\n";
    const sim::Scenario sc = sim::defaultScenario();
    const sim::World world(sc);
    const cinepilot::CameraModel cam = cinepilot::CameraModel::fromHorizontalFov(960, 540, 1.4);
    sim::CameraSimulator camera(cam, world);
    auto run = [&](std::shared_ptr<cinepilot::vision::Detector> detector,
                   sim::SimulatedDetector* simdet) {
      cv_::ActorLocalizerConfig lc;
      cv_::ActorLocalizer loc(lc, cam, detector);
      Samples det_s, trk_s, head_s, kf_s, gp_s, tot_s;
      int valid = 0;
      cv::Mat bgr;
      for (int k = 0; k < frames; ++k) {
        const double t = 0.1 * k;
        sim::ActorState a;
        a.position_W = Eigen::Vector3d(20 + 1.2 * t, -4 + 0.5 * t, 0.9);
        a.yaw_rad = std::atan2(0.5, 1.2);
        a.speed_mps = 1.3;
        a.gait_phase_rad = 4 * t;
        const Eigen::Isometry3d T = sim::CameraSimulator::lookAt(
            Eigen::Vector3d(a.position_W.x() - 14, a.position_W.y() - 6, 8), a.position_W);
        sim::CameraTruth truth;
        camera.render(T, a, sim::ActorKind::kPerson, bgr, &truth);
        if (simdet) simdet->setTruth(truth.detectable ? truth.box_px : std::nullopt, 0);
        const cv_::FrameResult r = loc.process(bgr, t, T);
        valid += r.track.valid;
        if (r.track.detector_ran) det_s.wall.push_back(r.times_ms.detection);
        trk_s.wall.push_back(r.times_ms.tracking);
        head_s.wall.push_back(r.times_ms.heading);
        kf_s.wall.push_back(r.times_ms.kf);
        gp_s.wall.push_back(r.times_ms.ground_projection);
        tot_s.wall.push_back(r.times_ms.total);
      }
      json j;
      j["frames"] = frames;
      j["frames_with_valid_box"] = valid;
      j["detection_ms"] = summary(det_s.wall);
      j["tracking_ms"] = summary(trk_s.wall);
      j["heading_ms"] = summary(head_s.wall);
      j["kf_ms"] = summary(kf_s.wall);
      j["ground_projection_ms"] = summary(gp_s.wall);
      j["total_ms"] = summary(tot_s.wall);
      return j;
    };
    json s;
    s["frame_size"] = {cam.width_px, cam.height_px};
    s["nanodet"] = run(std::shared_ptr<cv_::Detector>(std::move(det)), nullptr);
    auto simdet = std::make_shared<sim::SimulatedDetector>();
    s["simulated_detector"] = run(simdet, simdet.get());
    out["simulated"] = s;
  }
#else
  out["simulated"] = "built without cinepilot::sim";
#endif
  std::cout << out.dump(2) << "\n";
  return 0;
}
