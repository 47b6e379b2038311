// cinepilot: parse the command line, load the configuration and the scenario, run the
// pipeline, write the report. Everything else lives in the libraries.
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>

#include "cinepilot/core/log.hpp"
#include "cinepilot/runtime/pipeline.hpp"
#include "cinepilot/runtime/systemd_notify.hpp"
#include "cinepilot/sim/scenario.hpp"

namespace {
// The one piece of global state: a signal handler can only reach a global. SIGTERM (systemd
// stop) and SIGINT (Ctrl-C) end the run at the next simulator step; the report is still
// written.
std::atomic<bool> g_stop_requested{false};
extern "C" void onStopSignal(int) { g_stop_requested.store(true); }
}  // namespace

int main(int argc, char** argv) {
  using namespace cinepilot;
  runtime::RunOptions opt;
  std::string config_path, log_level = "info";
  std::optional<double> tilt_deg;

  CLI::App app{
      "cinepilot: autonomous aerial cinematography. With no arguments it films the built-in "
      "default scenario in simulation and writes report.json, topdown.png and timeline.png to "
      "./cinepilot-out/."};
  app.add_option("--scenario", opt.scenario_path, "scenario YAML (default: built-in default.yaml)")
      ->check(CLI::ExistingFile);
  app.add_option("--shot", opt.shot_type, "shot type: " + ShotSpec::presetNames());
  app.add_option("--shot-distance", opt.shot_distance_m, "shot distance rho [m]");
  app.add_option("--shot-tilt-deg", tilt_deg, "shot elevation above the horizon [deg]");
  app.add_option("--duration", opt.duration_s, "simulated duration [s] (default: the scenario's)");
  app.add_option("--out", opt.out_dir, "output directory")->capture_default_str();
  app.add_flag("--realtime", opt.realtime, "run at wall-clock speed instead of lock-step");
  app.add_flag("--ground-truth-map", opt.ground_truth_map, "plan on the exact world field");
  app.add_flag("--ground-truth-actor", opt.ground_truth_actor, "use true actor poses");
  app.add_option("--actor-noise", opt.actor_noise_m,
                 "uniform noise amplitude added to actor measurements [m]");
  app.add_option("--detector", opt.detector, "sim | dnn")->capture_default_str();
  app.add_option("--config", config_path, "cinepilot YAML config (see config/cinepilot.yaml)")
      ->check(CLI::ExistingFile);
  app.add_option("--flight", opt.flight, "sim | dji")->capture_default_str();
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error|off")->capture_default_str();
  app.add_flag("--no-pictures", [&](std::int64_t) { opt.write_pictures = false; },
               "write report.json only");
  app.add_flag("--quiet", opt.quiet, "no progress lines");
  app.add_option("--save-frames", opt.frames_dir,
                 "save annotated camera frames (true box green, tracked box orange) here");
  app.add_option("--save-frames-every", opt.frames_every, "save every k-th camera frame")
      ->capture_default_str();

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::Error& e) {
    std::fprintf(stderr, "cinepilot: error: %s (see --help)\n", e.what());
    return 2;
  }
  if (!log::setLevel(log_level)) {
    std::fprintf(stderr, "cinepilot: error: --log-level: unknown level '%s'\n", log_level.c_str());
    return 2;
  }
  if (tilt_deg) opt.shot_tilt_rad = *tilt_deg * M_PI / 180.0;
  opt.stop_requested = &g_stop_requested;
  std::signal(SIGTERM, onStopSignal);
  std::signal(SIGINT, onStopSignal);

  try {
    runtime::AppConfig config;
    if (!config_path.empty()) config = runtime::loadAppConfig(config_path);
    const sim::Scenario scenario =
        opt.scenario_path.empty() ? sim::defaultScenario() : sim::loadScenario(opt.scenario_path);
    if (opt.shot_type) ShotSpec::preset(*opt.shot_type);  // fail before any work
    log::info("cinepilot: scenario {} ({:.0f} s), config {}, {} clock, {} map, {} actor",
              scenario.source, opt.duration_s.value_or(scenario.duration_s), config.source,
              opt.realtime ? "real-time" : "lock-step",
              opt.ground_truth_map ? "ground-truth" : "online",
              opt.ground_truth_actor ? "ground-truth" : "vision");
    runtime::notifyStatus("running scenario " + scenario.source);
    runtime::notifyReady();
    runtime::ProgressFn progress;
    if (!opt.quiet) {
      progress = [](double t, double total, std::size_t plans, double cost, double rtf) {
        std::fprintf(stderr, "[cinepilot] t = %6.1f / %.0f s  plans %5zu  cost %9.3f  %.1fx real time\n",
                     t, total, plans, cost, rtf);
      };
    }
    const runtime::RunResult result = runtime::runSimulation(scenario, config, opt, progress);
    runtime::writeReport(result, scenario, config, opt);
    runtime::notifyStopping();
    std::fprintf(stderr,
                 "[cinepilot] done: %zu plans, %d collisions, min clearance %.2f m, %.1fx real "
                 "time; results in %s/\n",
                 result.plans.size(), result.collisions, result.min_clearance_m,
                 result.wall_s > 0 ? result.duration_s / result.wall_s : 0.0, opt.out_dir.c_str());
    return 0;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "cinepilot: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cinepilot: error: %s\n", e.what());
    return 1;
  }
}
