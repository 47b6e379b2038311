// cinepilot: parse the command line, load the configuration, run the composition, report.
// Everything else lives in the libraries (src/app/app.cpp composes them).
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>

#include "cinepilot/app/app.hpp"
#include "cinepilot/app/config_print.hpp"
#include "cinepilot/core/log.hpp"
#include "cinepilot/runtime/systemd_notify.hpp"

namespace {
// The one piece of global state: a signal handler can only reach a global. SIGTERM (systemd
// stop), SIGINT (Ctrl-C) and SIGHUP (the terminal went away) end the run at the next step; the
// report is still written.
std::atomic<bool> g_stop_requested{false};
extern "C" void onStopSignal(int) { g_stop_requested.store(true); }

void installSignalHandlers() {
  struct sigaction sa {};
  sa.sa_handler = onStopSignal;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGTERM, SIGINT, SIGHUP}) sigaction(sig, &sa, nullptr);
  // A closed pipe (a log reader that went away) must not kill a flight: writes then fail with
  // EPIPE and are reported.
  std::signal(SIGPIPE, SIG_IGN);
}
}  // namespace

int main(int argc, char** argv) {
  // Before any work: a SIGTERM that arrives during start-up still ends the run cleanly.
  installSignalHandlers();
  using namespace cinepilot;
  app::RunOptions opt;
  std::string config_path, log_level = "info";
  std::optional<double> tilt_deg;

  CLI::App cli{
      "cinepilot: autonomous aerial cinematography. With no arguments it films the built-in "
      "default scenario in simulation (lock-step) and writes report.json, topdown.png and "
      "timeline.png to ./cinepilot-out/. With real sensors: --lidar vlp16:... --camera ... "
      "--flight fixed:...|dji --realtime (docs/deploy.md)."};
  cli.add_option("--scenario", opt.scenario_path, "scenario YAML (simulation; default: built-in default.yaml)")
      ->check(CLI::ExistingFile);
  cli.add_option("--shot", opt.shot_type, "shot type: " + ShotSpec::presetNames());
  cli.add_option("--shot-distance", opt.shot_distance_m, "shot distance rho [m], 0.5..100");
  cli.add_option("--shot-tilt-deg", tilt_deg, "shot elevation above the horizon [deg], -90..90");
  cli.add_option("--duration", opt.duration_s,
                 "duration [s] (default: the scenario's; real sources: until stopped or the files end)");
  cli.add_option("--out", opt.out_dir, "output directory")->capture_default_str();
  cli.add_flag("--realtime", opt.realtime, "run at wall-clock speed instead of lock-step");
  cli.add_flag("--ground-truth-map", opt.ground_truth_map, "plan on the exact world field (simulation)");
  cli.add_flag("--ground-truth-actor", opt.ground_truth_actor, "use true actor poses (simulation)");
  cli.add_flag("--hover", opt.hover,
               "never plan: the vehicle holds its start while the vision chain tracks the actor");
  cli.add_option("--actor-noise", opt.actor_noise_m,
                 "uniform noise amplitude added to ground-truth actor measurements [m], 0..50");
  cli.add_option("--detector", opt.detector,
                 "auto | sim | dnn (auto: the simulator's detector in simulation, the network otherwise)")
      ->capture_default_str();
  cli.add_option("--lidar", opt.lidar,
                 "LiDAR source: sim | vlp16:udp://ADDR[:PORT] (live, default port 2368) | "
                 "vlp16:pcap://PATH (capture, replayed at its own timestamps) | vlp16:raw://PATH")
      ->capture_default_str();
  cli.add_option("--camera", opt.camera,
                 "camera source: sim | v4l2:/dev/videoN | gst:PIPELINE | file:PATH (video or "
                 "image pattern like img/%06d.jpg)")
      ->capture_default_str();
  cli.add_option("--camera-fps", opt.camera_fps, "frame rate of image sequences [Hz]")
      ->capture_default_str();
  cli.add_option("--flight", opt.flight,
                 "vehicle: sim | dji (DJI Onboard-SDK, needs an SDK build) | fixed:X,Y,Z,YAW_DEG "
                 "(a sensor head held still: reports the pose, logs commands, moves nothing)")
      ->capture_default_str();
  cli.add_option("--record", opt.record_path,
                 "record the flight as a ROS 1 bag (inputs, outputs, TF; truth in simulation; "
                 "docs/recording.md)");
  cli.add_option("--record-images", opt.record_images,
                 "camera frames in the recording: auto (raw in lock-step: a replay reproduces the "
                 "run bit for bit; jpeg in real time) | raw | png | jpeg (lossy, 20x smaller)")
      ->capture_default_str();
  cli.add_flag("--record-lossless", opt.record_lossless, "the same as --record-images png");
  cli.add_option("--replay", opt.replay_path,
                 "replay a bag as the LiDAR, camera and vehicle (config section replay: maps "
                 "other topic names and types)")
      ->check(CLI::ExistingFile);
  cli.add_option("--fault", opt.faults,
                 "inject a fault (repeatable): TYPE@AT[+DURATION] with TYPE lidar_stall | "
                 "camera_stall | telemetry_stall | planner_stall | actor_hidden | "
                 "packet_loss:FRACTION | stage_throw:STAGE (docs/architecture.md)");
  cli.add_option("--config", config_path, "cinepilot YAML config (see config/cinepilot.yaml)")
      ->check(CLI::ExistingFile);
  cli.add_option("--log-level", log_level, "trace|debug|info|warn|error|off")->capture_default_str();
  cli.add_flag("--no-pictures", [&](std::int64_t) { opt.write_pictures = false; },
               "write report.json only");
  cli.add_flag("--quiet", opt.quiet, "no progress lines");
  cli.add_option("--save-frames", opt.frames_dir,
                 "save annotated camera frames (true box green, tracked box orange) here");
  cli.add_option("--save-frames-every", opt.frames_every, "save every k-th camera frame")
      ->capture_default_str();
  bool print_config = false, print_config_markdown = false;
  cli.add_flag("--print-config", print_config,
               "print the effective configuration (--config, --scenario) with units and ranges, "
               "then exit");
  cli.add_flag("--print-config-markdown", print_config_markdown,
               "print the reference of every config and scenario key (docs/config.md), then exit");

  try {
    cli.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return cli.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return cli.exit(e);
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

  try {
    runtime::AppConfig config;
    if (!config_path.empty()) config = runtime::loadAppConfig(config_path);
    if (print_config_markdown) {
      std::fputs(app::configReferenceMarkdown().c_str(), stdout);
      return 0;
    }
    if (print_config) {
      const sim::Scenario scenario = opt.scenario_path.empty()
                                         ? sim::defaultScenario()
                                         : sim::loadScenario(opt.scenario_path);
      std::fputs(app::effectiveConfigYaml(config, &scenario).c_str(), stdout);
      return 0;
    }
    runtime::ProgressFn progress;
    if (!opt.quiet) {
      progress = [](double t, double total, std::size_t plans, double cost, double rtf) {
        if (std::isfinite(total)) {
          std::fprintf(stderr, "[cinepilot] t = %6.1f / %.0f s  plans %5zu  cost %9.3f  %.1fx real time\n",
                       t, total, plans, cost, rtf);
        } else {
          std::fprintf(stderr, "[cinepilot] t = %6.1f s  plans %5zu  cost %9.3f  %.1fx real time\n", t,
                       plans, cost, rtf);
        }
      };
    }
    runtime::notifyStatus("starting");
    // READY=1 only once every source has delivered and every stage has run.
    const auto on_ready = [] {
      runtime::notifyReady();
      runtime::notifyStatus("running");
    };
    const app::RunOutcome outcome = app::runCinepilot(opt, config, progress, on_ready);
    runtime::notifyStopping();
    const runtime::RunResult& r = outcome.result;
    const double rtf = r.wall_s > 0 ? r.duration_s / r.wall_s : 0.0;
    if (runtime::exitCode(r.status) != 0) {
      std::fprintf(stderr, "cinepilot: error: %s '%s' failed: %s (report in %s/)\n",
                   r.status == runtime::RunStatus::kStageFailed ? "stage" : "source",
                   r.failed_stage.c_str(), r.message.c_str(), opt.out_dir.c_str());
      return runtime::exitCode(r.status);
    }
    if (outcome.evaluation) {
      std::fprintf(stderr,
                   "[cinepilot] done (%s): %zu plans, %d collisions, min clearance %.2f m, %.1fx "
                   "real time; results in %s/\n",
                   std::string(runtime::toString(r.status)).c_str(), r.plans.size(),
                   outcome.evaluation->collisions, outcome.evaluation->min_clearance_m, rtf,
                   opt.out_dir.c_str());
    } else {
      std::fprintf(stderr,
                   "[cinepilot] done (%s): %llu revolutions, %zu camera frames, %zu occupied "
                   "voxels, %zu plans, %.1fx real time; results in %s/\n",
                   std::string(runtime::toString(r.status)).c_str(),
                   static_cast<unsigned long long>(r.lidar.counters.messages), r.frames.size(),
                   outcome.occupied_voxels, r.plans.size(), rtf, opt.out_dir.c_str());
    }
    return 0;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "cinepilot: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cinepilot: error: %s\n", e.what());
    return 1;
  }
}
