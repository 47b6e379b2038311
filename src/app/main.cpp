// cinepilot: parse the command line, load the configuration, run the composition, report.
// Everything else lives in the libraries (src/app/app.cpp composes them).
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <exception>
#include <map>
#include <string>
#include <utility>
#include <vector>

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

  CLI::App cli{
      "cinepilot: autonomous aerial cinematography. With no arguments it films the built-in "
      "default scenario in simulation (lock-step) and writes report.json, topdown.png and "
      "timeline.png to ./cinepilot-out/. With real sensors: --lidar vlp16:... --camera ... "
      "--flight fixed:...|dji --realtime (docs/deploy.md). Every flag's range: docs/config.md."};
  // Every flag comes from the one field list (app::runOptionFields()): CLI11 only splits the
  // command line; each value is then read through the field (strict number syntax, range,
  // choices, its own rule), as a config key is. A scalar flag given twice is refused by CLI11.
  const std::vector<config::FieldInfo>& fields = app::runOptionFields().list();
  const app::RunOptions defaults;
  std::map<std::string, std::string> scalar_text;
  std::map<std::string, std::vector<std::string>> list_text;
  std::vector<std::pair<const config::FieldInfo*, CLI::Option*>> valued;
  for (const config::FieldInfo& f : fields) {
    std::string help = f.doc;
    if (f.kind != config::Kind::kBool) {
      help += ". " + (f.unit.empty() ? std::string() : "[" + f.unit + "] ") + f.rule() + "; default: ";
      if (f.present && !f.present(&defaults)) {
        help += f.unset_text;
      } else {
        const config::Value v = f.get(&defaults);
        const std::string text = config::formatValue(v);
        help += text.empty() || text == "[]" ? "none" : text;
      }
    }
    if (f.kind == config::Kind::kBool) {
      // A switch takes no value: `--realtime=maybe` is refused by CLI11, naming the flag.
      cli.add_flag_function(
             f.key, [&opt, &f](std::int64_t) { f.set(&opt, true); }, help)
          ->disable_flag_override();
    } else if (f.kind == config::Kind::kStringList) {
      valued.emplace_back(&f, cli.add_option(f.key, list_text[f.key], help)->type_name("TEXT"));
    } else {
      const char* type = f.kind == config::Kind::kReal  ? "NUMBER"
                         : f.kind == config::Kind::kInt ? "INT"
                                                        : "TEXT";
      valued.emplace_back(&f, cli.add_option(f.key, scalar_text[f.key], help)->type_name(type));
    }
  }
  bool print_config = false, print_config_markdown = false;
  cli.add_flag("--print-config", print_config,
               "print the effective configuration (--config, --scenario) with units and ranges, "
               "then exit");
  cli.add_flag("--print-config-markdown", print_config_markdown,
               "print the reference of every config and scenario key and every flag "
               "(docs/config.md), then exit");

  try {
    cli.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return cli.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return cli.exit(e);
  } catch (const CLI::Error& e) {
    std::fprintf(stderr, "cinepilot: error: %s (see --help)\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    // CLI11's own value conversions may throw a standard exception.
    std::fprintf(stderr, "cinepilot: error: bad command line: %s (see --help)\n", e.what());
    return 2;
  }
  try {
    for (const auto& [f, option] : valued) {
      if (option->count() == 0) continue;
      if (f->kind == config::Kind::kStringList) {
        for (const std::string& text : list_text[f->key]) config::setFromText(*f, text, &opt);
      } else {
        config::setFromText(*f, scalar_text[f->key], &opt);
      }
    }
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "cinepilot: error: %s\n", e.what());
    return 2;
  }
  if (!log::setLevel(opt.log_level)) {
    std::fprintf(stderr, "cinepilot: error: --log-level: unknown level '%s'\n", opt.log_level.c_str());
    return 2;
  }
  opt.stop_requested = &g_stop_requested;

  try {
    runtime::AppConfig config;
    if (!opt.config_path.empty()) config = runtime::loadAppConfig(opt.config_path);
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
