#pragma once
/// @file
/// Executors: they own the pipeline's threads and time. Stages (runtime/stages/) are plain
/// single-threaded classes; sources (msg/source.hpp) and the flight interface are plugged in by
/// the composition in src/app. An executor runs
///
///   driver thread   captures the vehicle state each step (pose history), reads file and
///                   simulated sources, posts planner / control ticks, advances the simulated
///                   world (RunHooks), and paces time;
///   source threads  one per *live* source (socket, camera device), real-time mode only;
///   LiDAR thread    MappingStage     (SpscRing of scans, every scan in order)
///   camera thread   ActorStage       (SpscRing of frames, latest wins)
///   planner thread  PlanningStage    (latest tick wins)
///   control thread  ControlStage     (latest tick wins)
///
/// and, on the calling thread, the supervisor: systemd READY once every source has delivered
/// and every stage has run, watchdog pings while every stage keeps up with its own input, and
/// the stop conditions. Products travel as immutable snapshots (`Snapshot<T>`).
///
/// `LockStepExecutor`: simulated time; after each step the driver waits until every stage has
/// finished what it was given, so runs are deterministic (bit-identical for the same inputs).
/// Live sources are refused. `RealTimeExecutor`: wall-clock time; stages that fall behind skip
/// to the newest message; file sources are replayed at their recorded rate.
///
/// A stage that throws ends the run: the result carries `RunStatus::kStageFailed`, the stage's
/// name and the exception's message; everything recorded so far is kept for the report.

#include <atomic>
#include <chrono>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cinepilot/control/flight_interface.hpp"
#include "cinepilot/control/trajectory_follower.hpp"
#include "cinepilot/msg/camera_image.hpp"
#include "cinepilot/msg/lidar_scan.hpp"
#include "cinepilot/msg/source.hpp"
#include "cinepilot/msg/stage_messages.hpp"
#include "cinepilot/runtime/faults.hpp"
#include "cinepilot/runtime/observer.hpp"
#include "cinepilot/runtime/records.hpp"
#include "cinepilot/runtime/stages/control_stage.hpp"
#include "cinepilot/runtime/stages/mapping_stage.hpp"
#include "cinepilot/runtime/stages/planning_stage.hpp"
#include "cinepilot/runtime/stages/vision_stage.hpp"

namespace cinepilot::runtime {

/// How a run ended.
enum class RunStatus {
  kCompleted,      ///< the requested duration was flown
  kSourcesEnded,   ///< every (finite) source delivered everything
  kStopped,        ///< a stop request (SIGTERM, SIGINT, SIGHUP)
  kStageFailed,    ///< a stage threw; `failed_stage` and `message` say which and why
  kSourceFailed,   ///< a source could not go on (device gone); `message` says why
};
std::string_view toString(RunStatus status);
/// Process exit code for a status: 0 for completed / ended / stopped, 1 for failures.
int exitCode(RunStatus status);

/// What the composition (src/app) plugs into the driver loop. Both calls happen on the driver
/// thread, while no stage is working in lock-step mode.
class RunHooks {
 public:
  virtual ~RunHooks() = default;
  /// Once per step, after the state at `t_s` was captured and the step's messages posted.
  /// The evaluator records truth here; `map` is what the planner reads now (may be null).
  virtual void onStep(double t_s, const VehicleState& state,
                      const std::shared_ptr<const MapSnapshot>& map) {
    (void)t_s, (void)state, (void)map;
  }
  /// Advances the simulated world by `dt_s` (the simulator's vehicle, actor). Real sensors
  /// and vehicles have nothing to advance.
  virtual void advance(double dt_s) { (void)dt_s; }
  /// Fault `actor_hidden`: make the actor invisible to the camera (simulation only).
  virtual void setActorHidden(bool hidden) { (void)hidden; }
};

/// Everything an executor runs. Every pointer except `hooks` is required; the objects must
/// outlive `run()`.
struct PipelineParts {
  ScanSource* lidar = nullptr;
  FrameSource* camera = nullptr;
  control::FlightInterface* flight = nullptr;
  MappingStage* mapping = nullptr;
  ActorStage* actor = nullptr;
  PlanningStage* planning = nullptr;
  ControlStage* control = nullptr;
  /// When set the planner and the safety gate read this map instead of the online one
  /// (evaluation with the ground-truth map); the mapping stage still runs.
  std::shared_ptr<const MapSnapshot> fixed_map;
  RunHooks* hooks = nullptr;
  /// Sees every input and output (the flight recorder); may be null.
  PipelineObserver* observer = nullptr;
};

/// Progress callback: pipeline time, the run's duration (inf when open-ended), plans so far,
/// last plan cost, real-time factor so far.
using ProgressFn = std::function<void(double t_s, double duration_s, std::size_t plans,
                                      double last_cost, double realtime_factor)>;

struct ExecutorConfig {
  double step_s = 0.01;             ///< [s] driver step (telemetry sampling, tick resolution)
  double duration_s = std::numeric_limits<double>::infinity();  ///< [s] pipeline time to run
  double planner_rate_hz = 5.0;     ///< [Hz]
  double control_rate_hz = 20.0;    ///< [Hz]
  std::size_t scan_ring_capacity = 8;
  double progress_period_s = 5.0;   ///< [s] pipeline time between progress calls
  /// [s] after every finite source is exhausted, keep running this long (the last plans)
  /// before ending with kSourcesEnded.
  double drain_after_sources_s = 0.5;
  /// Expected periods of the sources [s] (liveness judgement for real-time runs: a source that
  /// delivers nothing for max(3 periods, 1 s) is stalled: the watchdog is withheld).
  double lidar_period_s = 0.1;
  double camera_period_s = 1.0 / 15;
  /// [s wall] a stage holding unprocessed input for longer than this is stuck (watchdog
  /// withheld). Must stay below the unit's WatchdogSec.
  double stage_stuck_after_s = 3.0;
  /// Watchdog interval (WatchdogSec); empty = no watchdog. Pings every half.
  std::optional<double> watchdog_interval_s;
  std::function<bool()> watchdog_ping;       ///< default: systemd notifyWatchdog
  std::function<void()> on_ready;            ///< called once, on the supervisor thread
  const std::atomic<bool>* stop_requested = nullptr;
  ProgressFn progress;
  std::size_t keep_trajectories_every = 25;  ///< keep every k-th published plan (pictures)
  /// [MiB] With a finite `duration_s`, the scan, frame and plan records of the whole run
  /// (`RunResult`, for the report) are allocated and committed before the run when they
  /// total at most this (a 30-minute flight: about 6 MiB), so that resident memory does not
  /// grow with them in flight (docs/testing.md, Soak). 0, or a longer run: they grow as
  /// messages arrive (about 3 kB per second of flight at the default rates).
  double reserve_records_max_mib = 64;
  std::vector<Fault> faults;                 ///< injected faults (runtime/faults.hpp)
  /// Real time: the pipeline clock's zero on the steady clock. Give the `SourceOptions::origin`
  /// the live sources were opened with, so that their stamps and the vehicle states share one
  /// time line even when start-up (model loading, a DJI GPS gate) took seconds; the run then
  /// starts at the current pipeline time. Empty: zero is when run() starts.
  std::optional<std::chrono::steady_clock::time_point> clock_origin;
};

/// Counters of one source, under its name.
struct SourceReport {
  std::string name;
  SourceCounters counters;
  bool live = false;
  double last_message_s = -1;  ///< [s] pipeline time of the last message (-1: none)
};

struct RunResult {
  RunStatus status = RunStatus::kCompleted;
  std::string failed_stage;  ///< kStageFailed: "mapping", "vision", "planning", "control"
  std::string message;       ///< failure reason (empty otherwise)
  double duration_s = 0;     ///< [s] pipeline time covered
  double wall_s = 0;         ///< [s] wall time of the run
  bool realtime = false;
  std::vector<PlanRecord> plans;
  std::vector<FrameRecord> frames;
  std::vector<ScanRecord> scans;
  std::vector<Trajectory> trajectories;  ///< every k-th published plan
  std::shared_ptr<const ActorEstimate> last_estimate;
  SourceReport lidar, camera;
  std::uint64_t dropped_scans = 0, dropped_frames = 0, skipped_ticks = 0;
  std::uint64_t setpoints_sent = 0, setpoints_rejected = 0, gimbal_commands = 0;
  std::uint64_t watchdog_pings = 0, watchdog_withheld = 0;
  std::vector<std::string> stall_events;  ///< one line per detected stall (source or stage)
  bool ready_sent = false;
  PoseBuffer::Counters poses;
  std::vector<FaultReport> faults;  ///< one per injected fault, in the order given
};

/// Base of both executors. Not copyable; one `run()` per object.
class Executor {
 public:
  virtual ~Executor() = default;
  /// Runs the pipeline until the duration is flown, the sources end, a stop is requested or a
  /// stage fails. Never throws for a stage failure (see RunResult::status); throws
  /// std::invalid_argument for missing parts or a live source in lock-step mode.
  RunResult run(PipelineParts& parts);

 protected:
  Executor(const ExecutorConfig& config, bool realtime);

 private:
  ExecutorConfig config_;
  bool realtime_;
};

class LockStepExecutor final : public Executor {
 public:
  explicit LockStepExecutor(const ExecutorConfig& config) : Executor(config, false) {}
};

class RealTimeExecutor final : public Executor {
 public:
  explicit RealTimeExecutor(const ExecutorConfig& config) : Executor(config, true) {}
};

/// Current peak resident set size of this process [MB], 0 if unknown.
double peakRssMb();

}  // namespace cinepilot::runtime
