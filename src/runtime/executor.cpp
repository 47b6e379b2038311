#include "cinepilot/runtime/executor.hpp"

#include <pthread.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <random>
#include <stdexcept>
#include <thread>
#include <type_traits>

#include "cinepilot/core/log.hpp"
#include "cinepilot/core/pose_buffer.hpp"
#include "cinepilot/runtime/clock.hpp"
#include "cinepilot/runtime/inbox.hpp"
#include "cinepilot/runtime/latched_flight.hpp"
#include "cinepilot/runtime/snapshot.hpp"
#include "cinepilot/runtime/systemd_notify.hpp"

namespace cinepilot::runtime {

std::string_view toString(RunStatus status) {
  switch (status) {
    case RunStatus::kCompleted:
      return "completed";
    case RunStatus::kSourcesEnded:
      return "sources_ended";
    case RunStatus::kStopped:
      return "stopped";
    case RunStatus::kStageFailed:
      return "stage_failed";
    case RunStatus::kSourceFailed:
      return "source_failed";
  }
  return "?";
}

int exitCode(RunStatus status) {
  return status == RunStatus::kStageFailed || status == RunStatus::kSourceFailed ? 1 : 0;
}

double peakRssMb() {
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

namespace {

// Allocates and commits the run's per-message records for the planned duration (10 % margin)
// before any thread starts: a vector that grows in flight commits new pages (and copies
// itself) in the stage threads, and the run's resident memory climbs with the flight. resize
// writes every element (committing the pages), clear keeps the capacity.
template <class T>
std::size_t reserveCommitted(std::vector<T>& v, double count) {
  const std::size_t n = static_cast<std::size_t>(std::ceil(count));
  if (n <= v.capacity()) return 0;
  v.resize(n);
  v.clear();
  return n * sizeof(T);
}

void reserveRecords(const ExecutorConfig& cfg, RunResult& result) {
  if (!std::isfinite(cfg.duration_s) || cfg.duration_s <= 0) return;
  const double margin = 1.1;
  const double scans = margin * cfg.duration_s / cfg.lidar_period_s + 16;
  const double frames = margin * cfg.duration_s / cfg.camera_period_s + 16;
  const double plans = margin * cfg.duration_s * cfg.planner_rate_hz + 16;
  const double bytes = scans * sizeof(ScanRecord) + frames * sizeof(FrameRecord) +
                       plans * sizeof(PlanRecord);
  if (!(bytes <= cfg.reserve_records_max_mib * 1024.0 * 1024.0)) {
    log::info("executor: the records of a {:.0f} s run ({:.1f} MiB) grow as they arrive "
              "(above reserve_records_max_mib = {})",
              cfg.duration_s, bytes / (1024.0 * 1024.0), cfg.reserve_records_max_mib);
    return;
  }
  reserveCommitted(result.scans, scans);
  reserveCommitted(result.frames, frames);
  reserveCommitted(result.plans, plans);
}

// Thread names show in top -H, /proc/<pid>/task/*/comm and debuggers (15 characters at most).
void nameThisThread(const char* name) { pthread_setname_np(pthread_self(), name); }

// A planner or control tick. The driver captures the shared inputs (latest snapshots and the
// vehicle state) at the step boundary, while every stage is idle in lock-step mode, so a
// stage's result never depends on how the threads were scheduled.
struct Tick {
  double t_s = 0;
  VehicleState state;
  std::shared_ptr<const ActorEstimate> estimate;
  std::shared_ptr<const MapSnapshot> map;
  std::shared_ptr<const PlannedTrajectory> trajectory;
  double follower_refusal = 0;  ///< ControlStage::refusal() after the previous control tick
};

// A scan for the mapping stage. In lock-step the driver also hands over the pose history as it
// was when the scan was posted: the mapping stage may then work across several steps (its map
// becomes visible at the next scan, see the driver) without its input depending on how far the
// driver has got in the meantime.
struct ScanJob {
  std::shared_ptr<const LidarScan> scan;
  std::shared_ptr<const PoseBuffer> history;  ///< lock-step only; null: read the live history
};

// The pose history, written by the driver, read by the LiDAR and camera stages.
class SharedPoses {
 public:
  bool insert(const VehicleState& s) {
    const std::lock_guard<std::mutex> lock(mutex_);
    return buffer_.insert(s);
  }
  PoseBuffer copy() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return buffer_;
  }
  std::optional<PoseBuffer::Pose> interpolate(double t, PoseBuffer::Miss* miss) const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return buffer_.interpolate(t, miss);
  }
  std::optional<double> newest() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return buffer_.newestStamp();
  }
  PoseBuffer::Counters counters() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return buffer_.counters();
  }

 private:
  mutable std::mutex mutex_;
  PoseBuffer buffer_;
};

// The first failure wins; later ones are logged only.
class FailureLatch {
 public:
  void set(RunStatus status, std::string stage, std::string message) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (failed_.load()) {
      log::error("{} also failed: {}", stage, message);
      return;
    }
    status_ = status;
    stage_ = std::move(stage);
    message_ = std::move(message);
    failed_.store(true, std::memory_order_release);
  }
  bool failed() const { return failed_.load(std::memory_order_acquire); }
  void copyTo(RunResult* r) const {
    const std::lock_guard<std::mutex> lock(mutex_);
    r->status = status_;
    r->failed_stage = stage_;
    r->message = message_;
  }

 private:
  mutable std::mutex mutex_;
  std::atomic<bool> failed_{false};
  RunStatus status_ = RunStatus::kCompleted;
  std::string stage_, message_;
};

// Liveness of one stage: when it started its current message (NaN when idle), and how many
// messages it finished. Written by the stage thread, read by the supervisor.
struct StageLiveness {
  std::atomic<double> busy_since_s{std::nan("")};
  std::atomic<std::uint64_t> processed{0};
};

// Runs `fn` inside the stage's exception boundary and keeps its liveness.
template <class Fn>
void guarded(const char* stage, StageLiveness& live, FailureLatch& failure, const WallClock& wall,
             const std::atomic<bool>& inject_throw, Fn&& fn) {
  if (failure.failed()) return;  // the run is ending: do not touch a half-failed stage
  live.busy_since_s.store(wall.now(), std::memory_order_relaxed);
  try {
    if (inject_throw.load(std::memory_order_acquire)) {
      throw std::runtime_error(std::string("injected fault stage_throw:") + stage);
    }
    fn();
  } catch (const std::exception& e) {
    failure.set(RunStatus::kStageFailed, stage, e.what());
  } catch (...) {
    failure.set(RunStatus::kStageFailed, stage, "unknown exception");
  }
  live.busy_since_s.store(std::nan(""), std::memory_order_relaxed);
  live.processed.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace

Executor::Executor(const ExecutorConfig& config, bool realtime)
    : config_(config), realtime_(realtime) {}

RunResult Executor::run(PipelineParts& parts) {
  if (!parts.lidar || !parts.camera || !parts.flight || !parts.mapping || !parts.actor ||
      !parts.planning || !parts.control) {
    throw std::invalid_argument(
        "executor: every source, stage and the flight interface is required");
  }
  if (!(config_.step_s > 0) || !std::isfinite(config_.step_s)) {
    throw std::invalid_argument("executor: step_s must be finite and > 0");
  }
  if (!realtime_ && (parts.lidar->isLive() || parts.camera->isLive())) {
    throw std::invalid_argument(
        "a live source (" + (parts.lidar->isLive() ? parts.lidar->name() : parts.camera->name()) +
        ") runs on the wall clock: add --realtime (lock-step runs need simulated or recorded "
        "sources)");
  }
  const ExecutorConfig& cfg = config_;
  RunResult result;
  result.realtime = realtime_;
  reserveRecords(cfg, result);
  // The supervisor's and the liveness time base, and real-time pipeline time.
  WallClock wall = realtime_ && cfg.clock_origin ? WallClock(*cfg.clock_origin) : WallClock();
  // First driver step: 0, or in real time with a given origin the step now due.
  const long k_first =
      realtime_ && cfg.clock_origin ? static_cast<long>(std::ceil(wall.now() / cfg.step_s)) : 0;
  const double t_first = static_cast<double>(k_first) * cfg.step_s;
  const double wall_start = wall.now();

  LatchedFlight flight(*parts.flight);
  SharedPoses poses;
  Snapshot<MapSnapshot> map_snapshot;
  Snapshot<ActorEstimate> estimate_snapshot;
  Snapshot<PlannedTrajectory> trajectory_snapshot;
  if (parts.fixed_map) map_snapshot.publish(parts.fixed_map);

  // Scans travel by pointer too: the recorder (observer) keeps a reference to the very scan
  // the mapping stage reads instead of copying ~0.5 MB on the driver thread.
  Inbox<ScanJob, OverflowPolicy::kReject> scan_inbox(
      std::max<std::size_t>(cfg.scan_ring_capacity, 2));
  // Frames travel by pointer: cv::Mat's move is not noexcept, which the ring requires.
  Inbox<std::shared_ptr<CameraImage>, OverflowPolicy::kOverwriteOldest> frame_inbox(2);
  Inbox<Tick, OverflowPolicy::kOverwriteOldest> plan_inbox(2);
  Inbox<Tick, OverflowPolicy::kOverwriteOldest> control_inbox(2);
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> skipped_frames{0}, skipped_ticks{0};
  FailureLatch failure;
  StageLiveness live_mapping, live_vision, live_planning, live_control;
  // Fault injection (set by the driver, read by the stage and reader threads).
  std::atomic<bool> throw_mapping{false}, throw_vision{false}, throw_planning{false},
      throw_control{false}, lidar_stalled{false}, camera_stalled{false};
  std::vector<FaultReport> fault_reports;
  for (const Fault& f : cfg.faults) fault_reports.push_back(FaultReport{f});
  PipelineObserver* observer = parts.observer;
  std::atomic<std::uint64_t> scans_in{0}, frames_in{0};
  std::atomic<double> last_scan_t{-1}, last_frame_t{-1};
  // Whether each source has delivered everything, stored by the one thread that reads the
  // source (the driver for files and the simulator, its reader for a live source): the
  // supervisor must not call into a source while that thread is inside next().
  std::atomic<bool> lidar_exhausted{false}, camera_exhausted{false};
  std::atomic<double> last_cost{0};
  // ControlStage::refusal(), written by the control thread, read by the driver into each tick
  // (the planning stage re-plans for the follower's clearance when it is high).
  std::atomic<double> follower_refusal{0};
  std::atomic<std::size_t> plan_count{0};
  std::atomic<double> pipeline_now{t_first};
  std::size_t kept = 0;

  // ---- stage threads ----------------------------------------------------------------------
  double last_occupied_s = -1e300;
  std::thread mapping_thread([&] {
    nameThisThread("cp-mapping");
    consume(scan_inbox, stop, false, nullptr, [&](ScanJob& job) {
      guarded("mapping", live_mapping, failure, wall, throw_mapping, [&] {
        const LidarScan& scan = *job.scan;
        PoseBuffer history = job.history ? *job.history : poses.copy();
        if (realtime_) {
          // The revolution may end a few ms after the newest telemetry sample: wait for it
          // (bounded), rather than dropping the scan as "too new".
          double t_last = scan.timestamp_sample;
          for (float dt : scan.time_offset_s) t_last = std::max(t_last, scan.timestamp_sample + dt);
          for (int i = 0; i < 20 && !stop.load(); ++i) {
            const auto newest = history.newestStamp();
            if (newest && *newest + history.config().max_extrapolation_new_s >= t_last) break;
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
            history = poses.copy();
          }
        }
        MappingStage::Output out = parts.mapping->step(scan, history);
        if (observer && out.record.registered && scan.timestamp - last_occupied_s >= 1.0 &&
            observer->wantsOccupancy(scan.timestamp)) {
          // The recorder's occupied-voxel cloud, at 1 Hz: a copy of the grid here, the pass
          // over every voxel on the recorder's thread (it took ~40 ms of this thread).
          last_occupied_s = scan.timestamp;
          observer->onOccupancy(scan.timestamp, std::make_shared<const mapping::OccupancyGrid>(
                                                    parts.mapping->grid()));
        }
        if (out.snapshot && observer) observer->onMap(out.snapshot);
        if (out.snapshot && !parts.fixed_map) map_snapshot.publish(std::move(out.snapshot));
        result.scans.push_back(out.record);
      });
    });
  });

  std::thread vision_thread([&] {
    nameThisThread("cp-vision");
    consume(frame_inbox, stop, true, &skipped_frames, [&](std::shared_ptr<CameraImage>& frame) {
      guarded("vision", live_vision, failure, wall, throw_vision, [&] {
        const CameraImage& image = *frame;
        PoseBuffer::Miss miss{};
        std::optional<VehicleState> state;
        if (const auto pose = poses.interpolate(image.timestamp, &miss)) {
          VehicleState s;
          s.timestamp = s.timestamp_sample = pose->timestamp;
          s.position_W = pose->position_W;
          s.velocity_W = pose->velocity_W;
          s.yaw_rad = std::atan2(
              2 * (pose->q_W_B.w() * pose->q_W_B.z() + pose->q_W_B.x() * pose->q_W_B.y()),
              1 - 2 * (pose->q_W_B.y() * pose->q_W_B.y() + pose->q_W_B.z() * pose->q_W_B.z()));
          s.attitude_W_B = pose->q_W_B;
          s.gimbal = pose->gimbal;
          state = s;
        }
        ActorStageOutput out = parts.actor->step(image, state);
        if (observer) observer->onVision(out.record, out.estimate, out.gimbal_command);
        if (out.gimbal_command) flight.sendGimbal(*out.gimbal_command);
        if (out.estimate) estimate_snapshot.publish(std::move(out.estimate));
        result.frames.push_back(out.record);
      });
    });
  });

  std::thread planning_thread([&] {
    nameThisThread("cp-planning");
    consume(plan_inbox, stop, true, &skipped_ticks, [&](Tick& tick) {
      guarded("planning", live_planning, failure, wall, throw_planning, [&] {
        PlanningStage::Input in;
        in.timestamp = tick.t_s;
        in.state = tick.state;
        in.estimate = tick.estimate;
        in.map = tick.map;
        in.follower_refusal = tick.follower_refusal;
        PlanningStage::Output out = parts.planning->step(in);
        if (out.record) {
          result.plans.push_back(*out.record);
          plan_count.fetch_add(1);
          last_cost.store(out.record->total);
        }
        if (out.publish) {
          if (cfg.keep_trajectories_every > 0 && kept++ % cfg.keep_trajectories_every == 0) {
            result.trajectories.push_back(out.publish->trajectory);
          }
          if (observer) observer->onPlan(out.publish);
          trajectory_snapshot.publish(std::move(out.publish));
        }
      });
    });
  });

  std::thread control_thread([&] {
    nameThisThread("cp-control");
    consume(control_inbox, stop, true, &skipped_ticks, [&](Tick& tick) {
      guarded("control", live_control, failure, wall, throw_control, [&] {
        ControlStage::Input in;
        in.timestamp = tick.t_s;
        in.state = tick.state;
        in.trajectory = tick.trajectory;
        in.map = tick.map;
        const auto out = parts.control->step(in);
        follower_refusal.store(parts.control->refusal(), std::memory_order_relaxed);
        if (observer) observer->onSetpoint(tick.t_s, out.setpoint);
        flight.sendSetpoint(out.setpoint);
      });
    });
  });

  // ---- live source threads (real time only) ------------------------------------------------
  std::vector<std::thread> readers;
  auto startReader = [&](auto* source, auto& inbox, std::atomic<std::uint64_t>& count,
                         std::atomic<double>& last_t, const std::atomic<bool>& stalled,
                         std::atomic<bool>& exhausted) {
    readers.emplace_back([&, source] {
      nameThisThread("cp-source");
      try {
        while (!stop.load(std::memory_order_acquire)) {
          auto msg = source->next(0.1);
          exhausted.store(source->exhausted(), std::memory_order_relaxed);
          if (!msg || stalled.load(std::memory_order_acquire)) continue;
          last_t.store(msg->timestamp);
          count.fetch_add(1);
          if constexpr (std::is_same_v<std::decay_t<decltype(*msg)>, CameraImage>) {
            auto image = std::make_shared<CameraImage>(std::move(*msg));
            if (observer) observer->onFrame(image);
            inbox.post(std::move(image));
          } else {
            auto scan = std::make_shared<const LidarScan>(std::move(*msg));
            if (observer) observer->onScan(scan);
            inbox.post(ScanJob{std::move(scan), nullptr});
          }
        }
      } catch (const std::exception& e) {
        failure.set(RunStatus::kSourceFailed, source->name(), e.what());
      }
    });
  };
  if (parts.lidar->isLive()) {
    startReader(parts.lidar, scan_inbox, scans_in, last_scan_t, lidar_stalled, lidar_exhausted);
  }
  if (parts.camera->isLive()) {
    startReader(parts.camera, frame_inbox, frames_in, last_frame_t, camera_stalled,
                camera_exhausted);
  }

  // ---- driver thread -------------------------------------------------------------------------
  std::atomic<bool> driver_done{false};
  std::thread driver([&] {
    nameThisThread("cp-driver");
    try {
      const double dt = cfg.step_s;
      const double plan_period = 1.0 / cfg.planner_rate_hz;
      const double control_period = 1.0 / cfg.control_rate_hz;
      const bool finite_duration = std::isfinite(cfg.duration_s);
      const long steps = finite_duration ? static_cast<long>(std::ceil(cfg.duration_s / dt - 1e-9))
                                         : std::numeric_limits<long>::max();
      double next_plan = t_first, next_control = t_first;
      double next_progress = t_first + cfg.progress_period_s;
      std::optional<double> sources_ended_at;
      std::vector<LidarScan> pending_scans;
      std::vector<CameraImage> pending_frames;

      // Messages of file and simulated sources due by `t` (the simulator renders them from its
      // world as it is now, i.e. at `t`).
      auto pullDue = [&](double t) {
        if (!parts.lidar->isLive()) {
          for (auto s = parts.lidar->nextStamp(); s && *s <= t + 1e-9;
               s = parts.lidar->nextStamp()) {
            auto m = parts.lidar->next(0);
            if (!m) break;
            pending_scans.push_back(std::move(*m));
          }
        }
        if (!parts.camera->isLive()) {
          for (auto s = parts.camera->nextStamp(); s && *s <= t + 1e-9;
               s = parts.camera->nextStamp()) {
            auto m = parts.camera->next(0);
            if (!m) break;
            pending_frames.push_back(std::move(*m));
          }
        }
        if (!parts.lidar->isLive())
          lidar_exhausted.store(parts.lidar->exhausted(), std::memory_order_relaxed);
        if (!parts.camera->isLive())
          camera_exhausted.store(parts.camera->exhausted(), std::memory_order_relaxed);
      };
      // Lock-step: every stage but mapping finishes its message within the step. The mapping
      // stage may work on until the next scan is due: the driver waits for it only then, and
      // only then takes its newest map (`visible_map`), so the planner, the control stage and
      // the evaluator see each scan's map from the next scan's step on (one LiDAR period of
      // modelled mapping latency) whatever the threads' timing. Its 20-40 ms per scan (more at
      // 0.5 m) then overlaps the other stages' steps instead of stalling every stage.
      auto waitIdleExceptMapping = [&] {
        frame_inbox.waitIdle();
        plan_inbox.waitIdle();
        control_inbox.waitIdle();
      };
      std::shared_ptr<const MapSnapshot> visible_map = map_snapshot.load();
      bool mapping_throw_due = false;
      pullDue(static_cast<double>(k_first) * dt);

      std::optional<VehicleState> last_state;
      std::mt19937_64 loss_rng(0x5eed);
      std::uniform_real_distribution<double> unit(0.0, 1.0);
      // The fault of `type` active at t, if any (marks it fired).
      auto activeFault = [&](FaultType type, double t) -> FaultReport* {
        for (FaultReport& r : fault_reports) {
          if (r.fault.type == type && r.fault.activeAt(t)) {
            if (!r.fired) {
              r.fired = true;
              r.first_active_s = t;
              log::warn("fault {} active at t = {:.2f} s: {}", r.fault.spec(), t,
                        r.fault.reaction());
            }
            return &r;
          }
        }
        return nullptr;
      };
      // packet_loss: drops contiguous runs of 384 points (one VLP-16 data packet).
      auto losePackets = [&](LidarScan& scan, FaultReport& r) {
        constexpr std::size_t kPacket = 384;
        const std::size_t n = scan.size();
        std::vector<std::uint8_t> keep(n, 1);
        for (std::size_t b = 0; b < n; b += kPacket) {
          if (unit(loss_rng) < r.fault.fraction) {
            for (std::size_t i = b; i < std::min(n, b + kPacket); ++i) keep[i] = 0;
          }
        }
        auto filter = [&](auto& v) {
          if (v.size() != n) return;
          std::size_t w = 0;
          for (std::size_t i = 0; i < n; ++i) {
            if (keep[i]) v[w++] = v[i];
          }
          v.resize(w);
        };
        filter(scan.points_L);
        filter(scan.is_hit);
        filter(scan.time_offset_s);
        filter(scan.ring);
        filter(scan.intensity);
        r.points_dropped += n - scan.size();
      };

      for (long k = k_first;; ++k) {
        const double t = static_cast<double>(k) * dt;
        pipeline_now.store(t);
        // Commands of the previous step take effect; the state at t is captured, stamped with
        // the pipeline clock (telemetry latency is not modelled: docs/architecture.md).
        VehicleState vs = flight.latch();
        vs.timestamp = vs.timestamp_sample = t;
        if (FaultReport* f = activeFault(FaultType::kTelemetryStall, t); f && last_state) {
          ++f->messages_withheld;
          vs = *last_state;  // the stages see the last state that arrived
        } else {
          poses.insert(vs);
          last_state = vs;
          if (observer) observer->onVehicleState(vs);
        }
        lidar_stalled.store(activeFault(FaultType::kLidarStall, t) != nullptr);
        camera_stalled.store(activeFault(FaultType::kCameraStall, t) != nullptr);
        if (FaultReport* f = activeFault(FaultType::kStageThrow, t)) {
          if (f->fault.stage == "mapping" && !realtime_) {
            mapping_throw_due = true;  // handed over with the next scan (lock-step timing)
          } else {
            std::atomic<bool>* flag = f->fault.stage == "mapping"    ? &throw_mapping
                                      : f->fault.stage == "vision"   ? &throw_vision
                                      : f->fault.stage == "planning" ? &throw_planning
                                                                     : &throw_control;
            flag->store(true, std::memory_order_release);
          }
        }
        if (FaultReport* f = activeFault(FaultType::kLidarStall, t)) {
          f->messages_withheld += pending_scans.size();
          pending_scans.clear();
        }
        if (FaultReport* f = activeFault(FaultType::kPacketLoss, t)) {
          for (auto& scan : pending_scans) losePackets(scan, *f);
        }
        if (FaultReport* f = activeFault(FaultType::kCameraStall, t)) {
          f->messages_withheld += pending_frames.size();
          pending_frames.clear();
        }
        if (!realtime_ && !pending_scans.empty()) {
          scan_inbox.waitIdle();  // the previous scan's map is complete: make it visible
          visible_map = map_snapshot.load();
          if (mapping_throw_due) throw_mapping.store(true, std::memory_order_release);
        }
        const std::shared_ptr<const PoseBuffer> history_now =
            realtime_ || pending_scans.empty() ? nullptr
                                               : std::make_shared<const PoseBuffer>(poses.copy());
        for (auto& scan : pending_scans) {
          last_scan_t.store(scan.timestamp);
          scans_in.fetch_add(1);
          auto shared = std::make_shared<const LidarScan>(std::move(scan));
          if (observer) observer->onScan(shared);
          scan_inbox.post(ScanJob{std::move(shared), history_now});
        }
        pending_scans.clear();
        for (auto& frame : pending_frames) {
          last_frame_t.store(frame.timestamp);
          frames_in.fetch_add(1);
          auto image = std::make_shared<CameraImage>(std::move(frame));
          if (observer) observer->onFrame(image);
          frame_inbox.post(std::move(image));
        }
        pending_frames.clear();
        if (realtime_) visible_map = map_snapshot.load();
        const std::shared_ptr<const MapSnapshot> map_now = visible_map;
        const bool plan_due = t + 1e-9 >= next_plan;
        const bool control_due = t + 1e-9 >= next_control;
        if (plan_due || control_due) {
          Tick tick;
          tick.t_s = t;
          tick.state = vs;
          tick.estimate = estimate_snapshot.load();
          tick.map = map_now;
          tick.trajectory = trajectory_snapshot.load();
          tick.follower_refusal = follower_refusal.load(std::memory_order_relaxed);
          if (plan_due) {
            next_plan += plan_period;
            if (FaultReport* f = activeFault(FaultType::kPlannerStall, t)) {
              ++f->messages_withheld;
            } else {
              plan_inbox.post(Tick(tick));
            }
          }
          if (control_due) {
            next_control += control_period;
            control_inbox.post(std::move(tick));
          }
        }
        if (parts.hooks) parts.hooks->onStep(t, vs, map_now);
        if (cfg.progress && t + 1e-9 >= next_progress) {
          next_progress += cfg.progress_period_s;
          const double w = wall.now() - wall_start;
          cfg.progress(t - t_first, cfg.duration_s, plan_count.load(), last_cost.load(),
                       w > 0 ? (t - t_first) / w : 0);
        }

        // Stop conditions, checked once this step's work has been handed out.
        result.duration_s = t - t_first;
        if (failure.failed()) break;
        if (k - k_first >= steps) {
          result.status = RunStatus::kCompleted;
          break;
        }
        if (cfg.stop_requested && cfg.stop_requested->load()) {
          log::warn("stop requested at t = {:.2f} s: ending the run", t);
          result.status = RunStatus::kStopped;
          break;
        }
        // Every source is finite (files, bags) and has delivered everything.
        const bool files_done = !parts.lidar->isLive() && !parts.camera->isLive() &&
                                parts.lidar->exhausted() && parts.camera->exhausted();
        if (files_done && !sources_ended_at) sources_ended_at = t;
        if (sources_ended_at && t - *sources_ended_at >= cfg.drain_after_sources_s) {
          log::info("every source has delivered all its data at t = {:.2f} s: ending the run",
                    *sources_ended_at);
          result.status = RunStatus::kSourcesEnded;
          break;
        }
        // Advance the world to t + dt and read what is due then while the stages work.
        if (parts.hooks) {
          parts.hooks->advance(dt);
          parts.hooks->setActorHidden(activeFault(FaultType::kActorHidden, t + dt) != nullptr);
        }
        pullDue(t + dt);
        if (realtime_) {
          wall.sleepUntil(t + dt);
        } else {
          waitIdleExceptMapping();
        }
      }
      if (!realtime_) scan_inbox.waitIdle();  // a lock-step run ends with its last scan mapped
    } catch (const std::exception& e) {
      failure.set(RunStatus::kSourceFailed, "driver", e.what());
    }
    driver_done.store(true, std::memory_order_release);
    driver_done.notify_all();
  });

  // ---- supervisor (this thread): READY, watchdog, stalls ------------------------------------
  {
    struct Watched {
      const char* name;
      const StageLiveness* live;
    };
    const Watched stages[] = {{"mapping", &live_mapping},
                              {"vision", &live_vision},
                              {"planning", &live_planning},
                              {"control", &live_control}};
    std::optional<double> last_ping;
    std::string last_stall;
    const double ping_period = cfg.watchdog_interval_s ? *cfg.watchdog_interval_s / 2 : 0;
    auto ping = cfg.watchdog_ping ? cfg.watchdog_ping : std::function<bool()>(notifyWatchdog);
    while (!driver_done.load(std::memory_order_acquire)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      const double now = wall.now();
      if (!result.ready_sent && scans_in.load() > 0 && frames_in.load() > 0 &&
          live_mapping.processed.load() > 0 && live_vision.processed.load() > 0 &&
          live_planning.processed.load() > 0 && live_control.processed.load() > 0) {
        result.ready_sent = true;
        if (cfg.on_ready) cfg.on_ready();
      }
      // Liveness: a stage is stuck when it has held one message too long; a live source is
      // stalled when it has been silent for max(3 periods, 1 s) of pipeline time.
      std::string stall;
      for (const Watched& s : stages) {
        const double since = s.live->busy_since_s.load(std::memory_order_relaxed);
        if (!std::isnan(since) && now - since > cfg.stage_stuck_after_s) {
          stall = std::string("stage '") + s.name + "' has been busy for " +
                  std::to_string(now - since) + " s";
          break;
        }
      }
      if (stall.empty() && realtime_) {
        const double t_now = pipeline_now.load();
        auto silent = [&](const Source<LidarScan>* lidar_src, const Source<CameraImage>* cam_src,
                          double last, double period) -> std::string {
          const bool exhausted =
              (lidar_src ? lidar_exhausted : camera_exhausted).load(std::memory_order_relaxed);
          const std::string name = lidar_src ? lidar_src->name() : cam_src->name();
          const double limit = std::max(3 * period, 1.0);
          const double ref = last < 0 ? t_first : last;
          if (!exhausted && t_now - ref > limit) {
            return "source '" + name + "' silent for " + std::to_string(t_now - ref) + " s";
          }
          return {};
        };
        stall = silent(parts.lidar, nullptr, last_scan_t.load(), cfg.lidar_period_s);
        if (stall.empty())
          stall = silent(nullptr, parts.camera, last_frame_t.load(), cfg.camera_period_s);
      }
      if (!stall.empty() && stall.substr(0, 20) != last_stall.substr(0, 20)) {
        log::warn(
            "liveness: {}; the watchdog is withheld and the vehicle holds once its plan is stale",
            stall);
        result.stall_events.push_back(stall);
      }
      last_stall = stall;
      if (cfg.watchdog_interval_s && (!last_ping || now - *last_ping >= ping_period)) {
        if (stall.empty()) {
          ping();
          ++result.watchdog_pings;
          last_ping = now;
        } else {
          ++result.watchdog_withheld;
          last_ping = now;  // judge again one period later
        }
      }
    }
  }
  driver.join();

  // ---- drain and stop ------------------------------------------------------------------------
  stop.store(true, std::memory_order_release);
  for (auto& r : readers) r.join();
  scan_inbox.wakeForStop();
  frame_inbox.wakeForStop();
  plan_inbox.wakeForStop();
  control_inbox.wakeForStop();
  mapping_thread.join();
  vision_thread.join();
  planning_thread.join();
  control_thread.join();

  if (failure.failed()) failure.copyTo(&result);
  result.wall_s = wall.now() - wall_start;
  result.last_estimate = estimate_snapshot.load();
  auto sourceReport = [](const auto* src, double last) {
    SourceReport r;
    r.name = src->name();
    r.counters = src->counters();
    r.live = src->isLive();
    r.last_message_s = last;
    return r;
  };
  result.lidar = sourceReport(parts.lidar, last_scan_t.load());
  result.camera = sourceReport(parts.camera, last_frame_t.load());
  result.dropped_scans = scan_inbox.dropped();
  result.dropped_frames = frame_inbox.dropped() + skipped_frames.load();
  result.skipped_ticks = skipped_ticks.load() + plan_inbox.dropped() + control_inbox.dropped();
  result.setpoints_sent = flight.setpoints();
  result.setpoints_rejected = flight.rejectedSetpoints();
  result.gimbal_commands = flight.gimbalCommands();
  result.poses = poses.counters();
  result.faults = fault_reports;
  return result;
}

}  // namespace cinepilot::runtime
