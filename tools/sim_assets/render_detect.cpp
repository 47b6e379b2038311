// render_detect: how often the real detector (NanoDet through OpenCV DNN) finds the actor the
// camera simulator renders, over distance, camera tilt, actor heading and class.
//
// The actor stands on points of the scenario's path (so the background is that world's ground,
// trees and buildings); the camera is `distance` from the actor's centre at `tilt` above the
// horizon and looks at it; the actor's heading relative to the camera's bearing takes 8 values.
// Frames with the line of sight blocked are skipped (counted). A frame is a hit when a
// detection of an actor class (person, bicycle, car, motorcycle) overlaps the true box with
// IoU >= 0.3; "class hit" also needs the actor's own class (a cyclist: person or bicycle).
//
// Usage: render_detect [--scenario FILE] [--figure] [--model FILE] [--assets DIR]
//                      [--kinds person,bicycle,car] [--json FILE] [--save DIR]
//   --figure  render the procedural figure instead of the photo cut-outs (the "before")
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/core/frames.hpp"
#include "cinepilot/sim/camera_simulator.hpp"
#include "cinepilot/sim/scenario.hpp"
#include "cinepilot/sim/simulated_detector.hpp"
#include "cinepilot/sim/world.hpp"
#include "cinepilot/vision/dnn_detector.hpp"

using namespace cinepilot;

namespace {

struct Tally {
  int frames = 0, hits = 0, class_hits = 0;
  double iou_sum = 0;
  void add(bool hit, bool class_hit, double iou) {
    ++frames;
    hits += hit;
    class_hits += class_hit;
    if (hit) iou_sum += iou;
  }
  nlohmann::json json() const {
    return {{"frames", frames},
            {"hits", hits},
            {"class_hits", class_hits},
            {"hit_rate", frames ? double(hits) / frames : 0.0},
            {"mean_iou_of_hits", hits ? iou_sum / hits : 0.0}};
  }
};

const char* kindName(sim::ActorKind k) {
  return k == sim::ActorKind::kPerson    ? "person"
         : k == sim::ActorKind::kBicycle ? "bicycle"
                                         : "car";
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_path, model = "models/nanodet_m416_coco.onnx", assets = "models/sim_assets",
                             json_out, save_dir;
  std::string kinds_arg = "person,bicycle,car";
  bool figure = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "render_detect: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--scenario")
      scenario_path = next();
    else if (a == "--figure")
      figure = true;
    else if (a == "--model")
      model = next();
    else if (a == "--assets")
      assets = next();
    else if (a == "--kinds")
      kinds_arg = next();
    else if (a == "--json")
      json_out = next();
    else if (a == "--save")
      save_dir = next();
    else {
      std::fprintf(
          stderr,
          "usage: render_detect [--scenario FILE] [--figure] [--model FILE] [--assets DIR] "
          "[--kinds person,bicycle,car] [--json FILE] [--save DIR]\n");
      return 2;
    }
  }
  std::vector<sim::ActorKind> kinds;
  {
    std::stringstream ss(kinds_arg);
    std::string k;
    while (std::getline(ss, k, ',')) {
      if (k == "person")
        kinds.push_back(sim::ActorKind::kPerson);
      else if (k == "bicycle")
        kinds.push_back(sim::ActorKind::kBicycle);
      else if (k == "car")
        kinds.push_back(sim::ActorKind::kCar);
      else {
        std::fprintf(stderr, "render_detect: unknown kind '%s'\n", k.c_str());
        return 2;
      }
    }
  }
  try {
    const sim::Scenario sc =
        scenario_path.empty() ? sim::defaultScenario() : sim::loadScenario(scenario_path);
    const sim::World world(sc);
    const CameraModel K = CameraModel::fromHorizontalFov(
        sc.sensors.camera.width_px, sc.sensors.camera.height_px, sc.sensors.camera.hfov_rad);
    sim::CameraSimulator::Config cfg;
    cfg.photo_actor = !figure;
    cfg.actor_assets_dir = assets;
    sim::CameraSimulator cam(K, world, cfg);
    if (!figure && !cam.photoStatus().empty()) {
      std::fprintf(stderr, "render_detect: photo cut-outs unavailable: %s\n",
                   cam.photoStatus().c_str());
      return 3;
    }
    vision::DnnDetectorConfig dc;
    dc.model_path = model;
    vision::DnnDetector det(dc);

    const std::vector<double> distances = {5, 8, 12, 20, 30};
    const std::vector<double> tilts_deg = {10, 20, 35, 50};
    const int headings = 8;
    // Actor positions: points spread along the path (different backgrounds).
    std::vector<Eigen::Vector2d> spots;
    const auto& path = sc.actor.path;
    for (size_t i = 0; i < path.size(); ++i) {
      const Eigen::Vector2d a = path[i], b = path[(i + 1) % path.size()];
      spots.push_back(a + 0.5 * (b - a));
    }
    std::map<std::string, Tally> by_kind, by_distance, by_tilt, by_heading;
    Tally total;
    int skipped = 0, n = 0, saved = 0;
    cv::Mat frame;
    for (sim::ActorKind kind : kinds) {
      for (double d : distances)
        for (double tilt_deg : tilts_deg)
          for (int h = 0; h < headings; ++h) {
            const Eigen::Vector2d spot = spots[n++ % spots.size()];
            sim::ActorState actor;
            const double centre_h = kind == sim::ActorKind::kCar ? 0.75 : 1.0;
            actor.position_W = Eigen::Vector3d(spot.x(), spot.y(), centre_h);
            actor.gait_phase_rad = 0.7 * n;
            const double bearing = 2 * M_PI * ((n * 37) % 100) / 100.0;  // camera's view direction
            const double el = tilt_deg * M_PI / 180;
            const Eigen::Vector3d eye =
                actor.position_W - d * Eigen::Vector3d(std::cos(el) * std::cos(bearing),
                                                       std::cos(el) * std::sin(bearing),
                                                       -std::sin(el));
            const double rel = 2 * M_PI * h / headings;
            actor.yaw_rad = wrapAngle(bearing + rel);
            const Eigen::Isometry3d T_W_C = sim::CameraSimulator::lookAt(eye, actor.position_W);
            sim::CameraTruth truth;
            cam.render(T_W_C, actor, kind, frame, &truth);
            if (!truth.detectable || world.clearance(eye) < 0.3) {
              ++skipped;
              continue;
            }
            double best = 0;
            bool class_hit = false;
            for (const vision::Detection& det_i : det.detect(frame)) {
              const double o = vision::iou(det_i.box_px, *truth.box_px);
              best = std::max(best, o);
              const bool right_class = det_i.class_id == sim::cocoClassId(kind) ||
                                       (kind == sim::ActorKind::kBicycle && det_i.class_id == 0);
              if (o >= 0.3 && right_class) class_hit = true;
            }
            const bool hit = best >= 0.3;
            char key[64];
            total.add(hit, class_hit, best);
            by_kind[kindName(kind)].add(hit, class_hit, best);
            std::snprintf(key, sizeof key, "%s %4.0f m", kindName(kind), d);
            by_distance[key].add(hit, class_hit, best);
            std::snprintf(key, sizeof key, "%s %2.0f deg", kindName(kind), tilt_deg);
            by_tilt[key].add(hit, class_hit, best);
            std::snprintf(key, sizeof key, "%s %3d deg", kindName(kind), h * 360 / headings);
            by_heading[key].add(hit, class_hit, best);
            if (!save_dir.empty() && (n % 16 == 0) && saved < 40) {
              cv::rectangle(frame, *truth.box_px,
                            hit ? cv::Scalar(0, 255, 0) : cv::Scalar(0, 0, 255), 1);
              char file[256];
              std::snprintf(file, sizeof file, "%s/%s_%02.0fm_%02.0fdeg_h%03d.png",
                            save_dir.c_str(), kindName(kind), d, tilt_deg, h * 360 / headings);
              cv::imwrite(file, frame);
              ++saved;
            }
          }
    }
    auto print = [](const char* title, const std::map<std::string, Tally>& m) {
      std::printf("%s\n", title);
      for (const auto& [k, t] : m)
        std::printf("  %-18s %3d / %3d hits (%5.1f %%), right class %3d, mean IoU of hits %.2f\n",
                    k.c_str(), t.hits, t.frames, t.frames ? 100.0 * t.hits / t.frames : 0.0,
                    t.class_hits, t.hits ? t.iou_sum / t.hits : 0.0);
    };
    std::printf(
        "render_detect: %s actor, %d frames rendered and detected (%d skipped: line of sight "
        "blocked)\n",
        figure ? "procedural figure" : "photo billboard", total.frames, skipped);
    print("by class", by_kind);
    print("by distance", by_distance);
    print("by tilt", by_tilt);
    print("by heading (0 = moving away from the camera)", by_heading);
    std::printf("total: %d / %d hits (%.1f %%)\n", total.hits, total.frames,
                total.frames ? 100.0 * total.hits / total.frames : 0.0);
    if (!json_out.empty()) {
      nlohmann::json j;
      j["actor"] = figure ? "figure" : "photo";
      j["total"] = total.json();
      j["skipped"] = skipped;
      const std::pair<const char*, const std::map<std::string, Tally>*> groups[] = {
          {"by_kind", &by_kind},
          {"by_distance", &by_distance},
          {"by_tilt", &by_tilt},
          {"by_heading", &by_heading}};
      for (const auto& [name, m] : groups)
        for (const auto& [k, t] : *m) j[name][k] = t.json();
      std::ofstream(json_out) << j.dump(2) << "\n";
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "render_detect: %s\n", e.what());
    return 1;
  }
  return 0;
}
