// render_heading_crops: writes a heading-network dataset rendered by the simulator's camera
// (sim::CameraSimulator::renderActorCrop): N square BGR crops of a person / bicycle / car with
// the true image-space heading (wrapAngle(psi_actor_W - psi_camera_W)).
//
//   render_heading_crops OUT_DIR [--count 12000] [--size 64] [--seed 1]
// Writes OUT_DIR/images.u8 (N x size x size x 3, BGR, row-major) and OUT_DIR/labels.csv
// (index,heading_rad,kind,elevation_rad,distance_m,background).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>

#include <CLI/CLI.hpp>

#include "cinepilot/sim/camera_simulator.hpp"
#include "cinepilot/sim/scenario.hpp"
#include "cinepilot/sim/world.hpp"

namespace sim = cinepilot::sim;

int main(int argc, char** argv) {
  CLI::App app{"Render heading-network training crops with the simulator"};
  std::string out_dir;
  int count = 12000, size = 64;
  std::uint64_t seed = 1;
  app.add_option("out_dir", out_dir)->required();
  app.add_option("--count", count)->check(CLI::PositiveNumber);
  app.add_option("--size", size)->check(CLI::Range(8, 512));
  app.add_option("--seed", seed);
  CLI11_PARSE(app, argc, argv);

  std::filesystem::create_directories(out_dir);
  std::ofstream images(out_dir + "/images.u8", std::ios::binary);
  std::ofstream labels(out_dir + "/labels.csv");
  if (!images || !labels) {
    std::cerr << "render_heading_crops: cannot write into " << out_dir << "\n";
    return 1;
  }
  labels << "index,heading_rad,kind,elevation_rad,distance_m,background\n";
  const sim::World world(sim::defaultScenario());
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> heading(-M_PI, M_PI);
  std::uniform_real_distribution<double> elevation(5 * M_PI / 180, 60 * M_PI / 180);
  std::uniform_real_distribution<double> log_distance(std::log(5.0), std::log(40.0));
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < count; ++i) {
    // 60 % people (the default actor), 20 % bicycles, 20 % cars.
    const double r = u(rng);
    const sim::ActorKind kind = r < 0.6 ? sim::ActorKind::kPerson
                                : r < 0.8 ? sim::ActorKind::kBicycle
                                          : sim::ActorKind::kCar;
    const double h = heading(rng), el = elevation(rng), d = std::exp(log_distance(rng));
    const bool background = u(rng) < 0.5;
    const sim::ActorCrop crop = sim::CameraSimulator::renderActorCrop(
        kind, h, el, d, size, rng, background ? &world : nullptr);
    if (crop.bgr.rows != size || crop.bgr.cols != size || crop.bgr.type() != CV_8UC3) {
      std::cerr << "render_heading_crops: unexpected crop\n";
      return 1;
    }
    const cv::Mat c = crop.bgr.isContinuous() ? crop.bgr : crop.bgr.clone();
    images.write(reinterpret_cast<const char*>(c.data), static_cast<std::streamsize>(c.total() * 3));
    labels << i << ',' << crop.heading_image_rad << ',' << sim::actorKindName(kind) << ',' << el << ','
           << d << ',' << background << '\n';
    if ((i + 1) % 2000 == 0) std::cerr << "[render_heading_crops] " << i + 1 << "/" << count << "\n";
  }
  return 0;
}
