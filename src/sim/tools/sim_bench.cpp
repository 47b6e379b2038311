// sim_bench: times the LiDAR and camera simulators on a scenario and optionally writes a few
// rendered frames. Usage: sim_bench [scenario.yaml] [frames] [out_dir]
// The drone flies the shot's ideal viewpoint of the actor along the scenario (no planner).
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/core/camera_model.hpp"
#include "cinepilot/core/frames.hpp"
#include "cinepilot/sim/actor_simulator.hpp"
#include "cinepilot/sim/camera_simulator.hpp"
#include "cinepilot/sim/lidar_simulator.hpp"
#include "cinepilot/sim/scenario.hpp"
#include "cinepilot/sim/world.hpp"

using namespace cinepilot;
using Clock = std::chrono::steady_clock;

// Thread CPU time [ms]: robust against other processes sharing the cores.
static double cpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

namespace {
double ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }
void report(const char* what, std::vector<double> v) {
  std::sort(v.begin(), v.end());
  double sum = 0;
  for (double x : v) sum += x;
  std::printf("%-22s n=%zu mean=%.2f ms median=%.2f ms p95=%.2f ms max=%.2f ms\n", what, v.size(), sum / v.size(),
              v[v.size() / 2], v[std::min(v.size() - 1, v.size() * 95 / 100)], v.back());
}
}  // namespace

int main(int argc, char** argv) {
  try {
    const sim::Scenario sc = argc > 1 ? sim::loadScenario(argv[1]) : sim::defaultScenario();
    const int frames = argc > 2 ? std::max(1, std::stoi(argv[2])) : 100;
    const std::string out = argc > 3 ? argv[3] : "";
    auto t0 = Clock::now();
    const sim::World world(sc);
    std::printf("%s: world built in %.1f ms, %zu objects, %d/%d trees\n", sc.source.c_str(), ms(t0, Clock::now()),
                world.objects().size(), world.treeCount(), world.requestedTreeCount());
    sim::ActorSimulator actor(sc.actor);
    sim::LidarSimulator lidar(sc.sensors.lidar, world, 1);
    const CameraModel K = CameraModel::fromHorizontalFov(sc.sensors.camera.width_px, sc.sensors.camera.height_px,
                                                         sc.sensors.camera.hfov_rad);
    sim::CameraSimulator camera(K, world);
    std::vector<double> lidar_ms, render_ms, truth_ms, lidar_cpu, render_cpu;
    cv::Mat img;
    int hits = 0, rays = 0, visible = 0, tight = 0;
    double min_clearance = 1e9;
    const double dt = sc.duration_s / frames;
    for (int i = 0; i < frames; ++i) {
      actor.step(dt);
      const auto& a = actor.state();
      const Eigen::Vector3d eye = sc.shot.spec.idealViewpoint(a.position_W, a.yaw_rad);
      const Eigen::Vector3d to = a.position_W - eye;
      const Eigen::Isometry3d T_W_B = bodyPose(eye, std::atan2(to.y(), to.x()));
      GimbalAngles g;
      g.pitch_rad = std::atan2(-to.z(), to.head<2>().norm());
      const Eigen::Isometry3d T_W_C = cameraPose(T_W_B, g);
      Eigen::Isometry3d T_W_L = T_W_B;
      T_W_L.translation() += Eigen::Vector3d(0, 0, -0.15);
      auto a0 = Clock::now();
      const double c0 = cpuMs();
      const LidarScan scan = lidar.scan(T_W_L, a.time_s, sim::actorShapes(a, sc.actor.kind));
      const double c1 = cpuMs();
      auto a1 = Clock::now();
      sim::CameraTruth truth;
      camera.render(T_W_C, a, sc.actor.kind, img, &truth);
      const double c2 = cpuMs();
      auto a2 = Clock::now();
      lidar_cpu.push_back(c1 - c0);
      render_cpu.push_back(c2 - c1);
      const sim::CameraTruth truth2 = camera.computeTruth(T_W_C, a, sc.actor.kind);
      auto a3 = Clock::now();
      lidar_ms.push_back(ms(a0, a1));
      render_ms.push_back(ms(a1, a2));
      truth_ms.push_back(ms(a2, a3));
      for (auto h : scan.is_hit) hits += h;
      rays += static_cast<int>(scan.is_hit.size());
      visible += truth2.line_of_sight_clear ? 1 : 0;
      const double clearance = world.clearance(eye);
      min_clearance = std::min(min_clearance, clearance);
      tight += clearance < 1.5 ? 1 : 0;
      if (!out.empty() && i % std::max(1, frames / 8) == 0) {
        cv::Mat shown = img.clone();
        if (truth.box_px) cv::rectangle(shown, *truth.box_px, cv::Scalar(0, 255, 255), 1);
        cv::imwrite(out + "/frame_" + std::to_string(i) + ".png", shown);
      }
    }
    report("lidar scan (wall)", lidar_ms);
    report("lidar scan (cpu)", lidar_cpu);
    report("render+truth (wall)", render_ms);
    report("render+truth (cpu)", render_cpu);
    report("camera truth only", truth_ms);
    std::printf("rays/scan=%zu hit share=%.3f line of sight clear in %d/%d frames\n",
                static_cast<size_t>(lidar.raysPerScan()), rays ? double(hits) / rays : 0.0, visible, frames);
    std::printf("ideal viewpoint: min clearance %.2f m, closer than 1.5 m in %d/%d frames\n", min_clearance, tight,
                frames);
    if (!out.empty()) {
      std::mt19937_64 rng(1);
      for (int k = 0; k < 8; ++k) {
        const auto crop = sim::CameraSimulator::renderActorCrop(sc.actor.kind, -M_PI + k * M_PI / 4, 0.3, 8.0, 96, rng, &world);
        cv::imwrite(out + "/crop_" + std::to_string(k) + ".png", crop.bgr);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sim_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
