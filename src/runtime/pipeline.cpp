#include "cinepilot/runtime/pipeline.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>
#include <mutex>
#include <optional>
#include <thread>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cinepilot/control/dji_vehicle.hpp"
#include "cinepilot/control/trajectory_follower.hpp"
#include "cinepilot/core/frames.hpp"
#include "cinepilot/core/log.hpp"
#include "cinepilot/mapping/distance_map.hpp"
#include "cinepilot/mapping/occupancy_grid.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"
#include "cinepilot/runtime/clock.hpp"
#include "cinepilot/runtime/snapshot.hpp"
#include "cinepilot/runtime/spsc_ring.hpp"
#include "cinepilot/runtime/systemd_notify.hpp"
#include "cinepilot/sim/actor_simulator.hpp"
#include "cinepilot/sim/camera_simulator.hpp"
#include "cinepilot/sim/lidar_simulator.hpp"
#include "cinepilot/sim/sim_vehicle.hpp"
#include "cinepilot/sim/simulated_detector.hpp"
#include "cinepilot/sim/world.hpp"
#include "cinepilot/vision/actor_filter.hpp"
#include "cinepilot/vision/actor_localizer.hpp"
#include "cinepilot/vision/dnn_detector.hpp"

namespace cinepilot::runtime {
namespace {

using Ms = std::chrono::duration<double, std::milli>;
double msSince(std::chrono::steady_clock::time_point t0) {
  return Ms(std::chrono::steady_clock::now() - t0).count();
}

// ---- messages -------------------------------------------------------------------------------
struct ScanMsg {
  double t_s = 0;
  LidarScan scan;
  Eigen::Isometry3d T_W_L = Eigen::Isometry3d::Identity();
};
struct FrameMsg {
  double t_s = 0;
  std::shared_ptr<const sim::CameraFrame> frame;  // shared: the image is not copied
  GimbalAngles gimbal;                            // gimbal angles when the frame was taken
  Eigen::Vector3d actor_truth_W = Eigen::Vector3d::Zero();
  double actor_truth_yaw_rad = 0;
  Eigen::Vector3d camera_W = Eigen::Vector3d::Zero();
  double body_yaw_rad = 0;
};
struct PlannedTrajectory {
  Trajectory trajectory;
  Eigen::Vector3d q0_W = Eigen::Vector3d::Zero();
};
// A planner or control tick. The simulator captures the shared inputs (latest snapshots and
// the vehicle state) at the tick boundary, while every stage is idle in lock-step mode, so a
// stage's result never depends on how the threads were scheduled.
struct Tick {
  double t_s = 0;
  VehicleState state;
  std::shared_ptr<const ActorForecast> forecast;
  std::shared_ptr<const mapping::DistanceMap> map;
  std::shared_ptr<const PlannedTrajectory> trajectory;
};

// Wraps a FlightInterface so that commands sent during tick k reach the vehicle at the start of
// tick k+1 (`latch()`), and `state()` returns the state captured at the tick boundary. The
// simulator integrates the vehicle while the stages run, so this is what keeps lock-step runs
// deterministic; it adds one simulator step (10 ms by default) of command latency.
class LatchedFlight final : public control::FlightInterface {
 public:
  explicit LatchedFlight(control::FlightInterface& inner) : inner_(inner) {}
  bool start(std::string* error) override { return inner_.start(error); }
  VehicleState state() const override {
    const std::lock_guard<std::mutex> lock(mutex_);
    return state_;
  }
  bool sendSetpoint(const control::Setpoint& sp) override {
    const std::lock_guard<std::mutex> lock(mutex_);
    setpoint_ = sp;
    return true;
  }
  bool sendGimbal(const GimbalAngles& g) override {
    const std::lock_guard<std::mutex> lock(mutex_);
    gimbal_ = g;
    return true;
  }
  std::string name() const override { return inner_.name(); }
  // Simulator thread, at a tick boundary: forward pending commands, capture the state.
  VehicleState latch() {
    std::optional<control::Setpoint> sp;
    std::optional<GimbalAngles> g;
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      sp.swap(setpoint_);
      g.swap(gimbal_);
    }
    if (sp) inner_.sendSetpoint(*sp);
    if (g) inner_.sendGimbal(*g);
    const VehicleState s = inner_.state();
    const std::lock_guard<std::mutex> lock(mutex_);
    state_ = s;
    return s;
  }

 private:
  control::FlightInterface& inner_;
  mutable std::mutex mutex_;
  VehicleState state_;
  std::optional<control::Setpoint> setpoint_;
  std::optional<GimbalAngles> gimbal_;
};

// An inbox is a ring plus two counters: `posted` wakes the consumer (C++20 atomic wait, a
// futex on Linux) and `done` tells the lock-step driver the stage has finished.
template <class T, OverflowPolicy kPolicy>
struct Inbox {
  explicit Inbox(std::size_t capacity) : ring(capacity) {}
  SpscRing<T, kPolicy> ring;
  std::atomic<std::uint64_t> posted{0};
  std::atomic<std::uint64_t> done{0};
  std::atomic<std::uint64_t> dropped{0};

  void post(T&& msg) {
    bool ok = true;
    if constexpr (kPolicy == OverflowPolicy::kOverwriteOldest) {
      const std::uint64_t before = ring.droppedCount();
      ring.pushOverwrite(std::move(msg));
      const std::uint64_t lost = ring.droppedCount() - before;
      if (lost > 0) {
        dropped.fetch_add(lost);
        done.fetch_add(lost);  // dropped messages will never be processed
      }
    } else {
      ok = ring.tryPush(std::move(msg));
      if (!ok) dropped.fetch_add(1);
    }
    if (ok) {
      posted.fetch_add(1, std::memory_order_release);
      posted.notify_one();
    }
  }
  void markDone(std::uint64_t n) {
    done.fetch_add(n, std::memory_order_release);
    done.notify_all();
  }
  // Blocks until everything posted so far is done.
  void waitIdle() const {
    for (;;) {
      const std::uint64_t p = posted.load(std::memory_order_acquire);
      const std::uint64_t d = done.load(std::memory_order_acquire);
      if (d >= p) return;
      done.wait(d, std::memory_order_acquire);
    }
  }
};

// Consumer loop: pops the latest message (or every message when `latest_only` is false),
// processes it and marks it done; sleeps on `posted` when empty; returns when stop is set.
template <class T, OverflowPolicy kPolicy, class Fn>
void consume(Inbox<T, kPolicy>& inbox, const std::atomic<bool>& stop, bool latest_only,
             std::atomic<std::uint64_t>* skipped, Fn&& fn) {
  for (;;) {
    const std::uint64_t seen = inbox.posted.load(std::memory_order_acquire);
    bool worked = false;
    if (latest_only) {
      std::size_t skip = 0;
      if (auto msg = inbox.ring.popLatest(&skip)) {
        if (skipped && skip > 0) skipped->fetch_add(skip);
        fn(*msg);
        inbox.markDone(skip + 1);
        worked = true;
      }
    } else {
      T msg;
      if (inbox.ring.tryPop(&msg)) {
        fn(msg);
        inbox.markDone(1);
        worked = true;
      }
    }
    if (worked) continue;
    if (stop.load(std::memory_order_acquire)) return;
    inbox.posted.wait(seen, std::memory_order_acquire);
  }
}

template <class T, OverflowPolicy kPolicy>
void wake(Inbox<T, kPolicy>& inbox) {
  inbox.posted.fetch_add(1);
  inbox.posted.notify_all();
  // Balance the fake post so waitIdle() still terminates.
  inbox.done.fetch_add(1);
  inbox.done.notify_all();
}

// Re-times a forecast so poses[0] is at t_now, with n+1 poses at dt (linear interpolation in
// time, yaw interpolated on the circle; constant extrapolation past the end).
ActorForecast rebaseForecast(const ActorForecast& f, double t_now, int n, double dt) {
  ActorForecast out;
  out.t0 = t_now;
  out.dt = dt;
  out.poses.reserve(n + 1);
  const int m = static_cast<int>(f.poses.size());
  for (int i = 0; i <= n; ++i) {
    const double u = std::max(0.0, (t_now + i * dt - f.t0) / f.dt);
    const int k = std::min(static_cast<int>(std::floor(u)), m - 1);
    if (k >= m - 1) {
      // Extrapolate with the last segment's velocity (the filter's forecast is already
      // model-based; this only covers the few poses a late forecast is short of).
      Eigen::Vector4d p = f.poses.back();
      if (m >= 2) {
        const Eigen::Vector4d v = (f.poses[m - 1] - f.poses[m - 2]) / f.dt;
        p.head<3>() += v.head<3>() * (u - (m - 1)) * f.dt;
      }
      out.poses.push_back(p);
      continue;
    }
    const double a = u - k;
    Eigen::Vector4d p = (1 - a) * f.poses[k] + a * f.poses[k + 1];
    p(3) = wrapAngle(f.poses[k](3) + a * wrapAngle(f.poses[k + 1](3) - f.poses[k](3)));
    out.poses.push_back(p);
  }
  return out;
}

// Gimbal angles that point the optical axis from `camera_W` at `target_W` for a body yaw.
GimbalAngles pointAt(const Eigen::Vector3d& camera_W, const Eigen::Vector3d& target_W,
                     double body_yaw_rad) {
  const Eigen::Vector3d d = target_W - camera_W;
  GimbalAngles g;
  g.yaw_rad = wrapAngle(std::atan2(d.y(), d.x()) - body_yaw_rad);
  g.pitch_rad = std::atan2(-d.z(), d.head<2>().norm());
  return g;
}

// Writes the camera frame with the true box (green) and the tracked box (orange).
void saveAnnotatedFrame(const std::string& dir, std::size_t index, const sim::CameraFrame& frame,
                        const FrameRecord& rec, const std::optional<cv::Rect2d>& tracked) {
  cv::Mat img = frame.bgr.clone();
  if (frame.truth.box_px) cv::rectangle(img, *frame.truth.box_px, cv::Scalar(0, 200, 0), 1);
  if (tracked) cv::rectangle(img, *tracked, cv::Scalar(0, 140, 255), 2);
  char text[128];
  std::snprintf(text, sizeof text, "t=%.2f s  %s", rec.t_s, rec.tracked ? "tracking" : "lost");
  cv::putText(img, text, {10, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.7, cv::Scalar(255, 255, 255), 2);
  char name[64];
  std::snprintf(name, sizeof name, "/frame_%05zu.jpg", index);
  cv::imwrite(dir + name, img);
}

}  // namespace

TimingStats TimingStats::of(std::vector<double> s) {
  TimingStats t;
  t.count = s.size();
  if (s.empty()) return t;
  std::sort(s.begin(), s.end());
  double sum = 0;
  for (double v : s) sum += v;
  t.mean = sum / s.size();
  const auto at = [&](double q) {
    const double idx = q * (s.size() - 1);
    const std::size_t lo = static_cast<std::size_t>(std::floor(idx));
    const std::size_t hi = std::min(lo + 1, s.size() - 1);
    return s[lo] + (idx - lo) * (s[hi] - s[lo]);
  };
  t.median = at(0.5);
  t.p95 = at(0.95);
  t.max = s.back();
  return t;
}

double peakRssMb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return 0;
}

RunResult runSimulation(const sim::Scenario& scenario_in, const AppConfig& config,
                        const RunOptions& options, const ProgressFn& progress) {
  // ---- validate and build everything before any thread starts -----------------------------
  sim::Scenario scenario = scenario_in;
  if (options.duration_s) scenario.duration_s = *options.duration_s;
  if (!(scenario.duration_s > 0)) throw std::invalid_argument("duration must be > 0 s");
  if (options.shot_type) {
    scenario.shot.type = *options.shot_type;
    const ShotSpec p = ShotSpec::preset(*options.shot_type);  // throws, listing valid names
    scenario.shot.spec.phi = p.phi;
  }
  if (options.shot_distance_m) {
    if (!(*options.shot_distance_m > 0)) throw std::invalid_argument("--shot-distance must be > 0");
    scenario.shot.spec.rho = *options.shot_distance_m;
  }
  if (options.shot_tilt_rad) scenario.shot.spec.theta = *options.shot_tilt_rad;
  if (!(options.actor_noise_m >= 0)) throw std::invalid_argument("--actor-noise must be >= 0");
  if (options.detector != "sim" && options.detector != "dnn")
    throw std::invalid_argument("--detector must be sim or dnn, got '" + options.detector + "'");
  if (options.flight != "sim" && options.flight != "dji")
    throw std::invalid_argument("--flight must be sim or dji, got '" + options.flight + "'");
  if (options.flight == "dji") {
    std::string error;
    auto dji = control::makeDjiVehicle(control::DjiConfig{}, &error);
    if (!dji) throw std::runtime_error("--flight dji: " + error);
    throw std::runtime_error(
        "--flight dji: the DJI adapter drives a real vehicle; cinepilot's simulated run cannot "
        "use it (run the flight build on the drone, see docs/deploy.md)");
  }
  if (!options.frames_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(options.frames_dir, ec);
    if (ec) throw std::invalid_argument("--save-frames: cannot create '" + options.frames_dir + "'");
    if (options.frames_every < 1) throw std::invalid_argument("--save-frames-every must be >= 1");
  }
  const ShotSpec shot = scenario.shot.spec;
  const RuntimeConfig& rt = config.runtime;
  // Lock-step runs must not depend on OpenCV's thread pool: when the simulator and the camera
  // stage call into it at once, how it splits work (and breaks ties) can vary with load, and
  // one CI run saw a vision estimate differ between two identical runs. Run OpenCV on the
  // calling thread; the pipeline's own threads still run in parallel.
  if (!options.realtime) cv::setNumThreads(0);
  const planning::PlannerConfig& pcfg = config.planner;

  const sim::World world(scenario);
  PrimitiveField::Config gt_cfg;
  gt_cfg.truncation_m = config.mapping.truncation_m;
  PrimitiveField gt_field(gt_cfg);  // the ground-truth map, truncated like the online one
  for (const auto& p : world.field().primitives()) gt_field.add(p);
  gt_field.finalize();

  const CameraModel camera_model = CameraModel::fromHorizontalFov(
      scenario.sensors.camera.width_px, scenario.sensors.camera.height_px,
      scenario.sensors.camera.hfov_rad);
  sim::CameraSimulator camera_sim(camera_model, world);
  sim::LidarSimulator lidar_sim(scenario.sensors.lidar, world, scenario.world.seed + 11);
  sim::ActorSimulator actor_sim(scenario.actor);
  const int actor_class = sim::cocoClassId(scenario.actor.kind);

  sim::SimVehicle::Config vcfg;
  vcfg.max_speed_mps = scenario.drone.max_speed_mps;
  vcfg.max_accel_mps2 = scenario.drone.max_acceleration_mps2;
  const Eigen::Vector3d actor0 = actor_sim.state().position_W;
  const Eigen::Vector3d start = scenario.drone.start_m;
  const double yaw0 = std::atan2(actor0.y() - start.y(), actor0.x() - start.x());
  sim::SimVehicle vehicle(vcfg, start, yaw0);
  // The operator designates the actor before take-off: the gimbal is slewed onto it while the
  // vehicle holds its start (the vehicle's own clock runs ahead by this settling time; the
  // pipeline uses simulated time from zero).
  vehicle.setGimbalCommand(pointAt(start, actor0, yaw0));
  {
    control::Setpoint hold;
    hold.position_W = start;
    hold.yaw_rad = yaw0;
    vehicle.setSetpoint(hold);
    for (int i = 0; i < 200; ++i) vehicle.step(0.01);
  }
  sim::SimFlightInterface sim_flight(vehicle);
  LatchedFlight flight(sim_flight);
  {
    std::string error;
    if (!flight.start(&error)) throw std::runtime_error("flight interface: " + error);
  }
  flight.latch();

  std::shared_ptr<vision::Detector> detector;
  std::shared_ptr<sim::SimulatedDetector> sim_detector;
  if (options.detector == "sim") {
    sim_detector = std::make_shared<sim::SimulatedDetector>(scenario.sensors.detector,
                                                            scenario.world.seed + 23);
    detector = sim_detector;
  } else {
    std::string error;
    std::unique_ptr<vision::Detector> d = vision::makeDetector(config.vision.detector, &error);
    if (!d) throw std::runtime_error("--detector dnn: " + error);
    detector = std::move(d);
  }
  vision::ActorLocalizer localizer(config.vision.localizer, camera_model, detector);

  mapping::OccupancyGrid grid(config.mapping.grid, config.mapping.occupancy);
  mapping::DistanceMap distance_map(config.mapping.grid, config.mapping.truncation_m);
  const Eigen::Isometry3d T_B_L = config.mapping.T_B_L();

  planning::TrajectoryPlanner planner(pcfg);
  control::TrajectoryFollower follower(config.control);

  vision::ActorFilterConfig gt_filter_cfg = config.vision.localizer.filter;
  gt_filter_cfg.model = vision::motionModelForClass(actor_class);
  vision::ActorFilter gt_filter(gt_filter_cfg);

  // ---- shared state ---------------------------------------------------------------------
  Snapshot<mapping::DistanceMap> map_snapshot;
  Snapshot<ActorForecast> forecast_snapshot;
  Snapshot<PlannedTrajectory> trajectory_snapshot;
  const std::size_t cap = static_cast<std::size_t>(rt.ring_capacity);
  Inbox<ScanMsg, OverflowPolicy::kReject> scan_inbox(cap);
  Inbox<FrameMsg, OverflowPolicy::kOverwriteOldest> frame_inbox(std::min<std::size_t>(cap, 2));
  Inbox<Tick, OverflowPolicy::kOverwriteOldest> plan_inbox(2);
  Inbox<Tick, OverflowPolicy::kOverwriteOldest> control_inbox(2);
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> skipped_frames{0}, skipped_ticks{0};

  // Liveness for the systemd watchdog: each stage beats (wall time) after each message.
  enum Stage : std::size_t { kSimStage, kLidarStage, kCameraStage, kPlannerStage, kControlStage };
  StageHeartbeats heartbeats({"simulator", "lidar", "camera", "planner", "control"});
  WallClock supervisor_clock;
  auto beat = [&](Stage s) { heartbeats.beat(s, supervisor_clock.now()); };

  RunResult result;
  result.map_mode = options.ground_truth_map ? "ground-truth" : "online";
  result.actor_mode = options.ground_truth_actor ? "ground-truth" : "vision";
  result.detector_name = options.ground_truth_actor ? "none (ground-truth actor)" : detector->name();
  std::atomic<double> last_cost{0};
  std::atomic<std::size_t> plan_count{0};

  // ---- LiDAR stage --------------------------------------------------------------------------
  std::thread lidar_thread([&] {
    mapping::VoxelChanges changes;
    double last_publish = -1e9;
    // Two map buffers are recycled: a buffer is rewritten only when no reader holds it.
    std::vector<std::shared_ptr<mapping::DistanceMap>> pool;
    consume(scan_inbox, stop, false, nullptr, [&](ScanMsg& m) {
      ScanRecord rec;
      rec.t_s = m.t_s;
      changes.clear();
      auto t0 = std::chrono::steady_clock::now();
      grid.integrateScan(m.scan, m.T_W_L, changes);
      rec.grid_ms = msSince(t0);
      t0 = std::chrono::steady_clock::now();
      if (options.realtime) {
        // Real time: the paper's "just in time" update. Everything within 30 m of the vehicle
        // is exact after every scan; farther changes are drained within an 18 ms budget.
        distance_map.updateBudgeted(grid, changes, m.T_W_L.translation(), 18.0);
      } else {
        // Lock-step: the exact update (a wall-clock budget would make runs non-deterministic).
        distance_map.update(grid, changes);
      }
      rec.distance_ms = msSince(t0);
      rec.changed_voxels = changes.became_free.size() + changes.became_border.size() +
                           changes.stopped_border.size() + changes.left_free.size();
      if (!options.ground_truth_map && m.t_s - last_publish >= rt.map_publish_period_s - 1e-9) {
        t0 = std::chrono::steady_clock::now();
        std::shared_ptr<mapping::DistanceMap> buf;
        for (auto& b : pool)
          if (b.use_count() == 1) buf = b;
        if (buf) {
          *buf = distance_map;
        } else {
          buf = std::make_shared<mapping::DistanceMap>(distance_map);
          pool.push_back(buf);
        }
        map_snapshot.publish(std::shared_ptr<const mapping::DistanceMap>(buf));
        rec.publish_ms = msSince(t0);
        last_publish = m.t_s;
      }
      result.scans.push_back(rec);
      beat(kLidarStage);
    });
  });

  // ---- camera stage ----------------------------------------------------------------------
  const int forecast_n = pcfg.n + 10;
  std::mt19937_64 noise_rng(scenario.world.seed + 31);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  double last_frame_t = -1;
  std::optional<cv::Rect2d> last_box;
  std::thread camera_thread([&] {
    consume(frame_inbox, stop, true, &skipped_frames, [&](FrameMsg& m) {
      const sim::CameraFrame& frame = *m.frame;
      FrameRecord rec;
      rec.t_s = m.t_s;
      rec.truth_W = m.actor_truth_W.head<2>();
      rec.line_of_sight_clear = frame.truth.line_of_sight_clear;
      rec.actor_in_image = frame.truth.box_px.has_value();
      const double dt_cam = last_frame_t < 0 ? 1.0 / scenario.sensors.camera.rate_hz
                                             : m.t_s - last_frame_t;
      last_frame_t = m.t_s;
      std::optional<ActorForecast> forecast;
      if (options.ground_truth_actor) {
        const auto t0 = std::chrono::steady_clock::now();
        Eigen::Vector2d z = m.actor_truth_W.head<2>();
        if (options.actor_noise_m > 0)
          z += options.actor_noise_m * Eigen::Vector2d(uniform(noise_rng), uniform(noise_rng));
        // Uniform noise of amplitude a has variance a^2/3; keep a floor for a noiseless run.
        const double var = std::max(options.actor_noise_m * options.actor_noise_m / 3.0, 1e-4);
        gt_filter.updatePosition(m.t_s, z, var * Eigen::Matrix2d::Identity(), 0.0);
        gt_filter.updateHeading(m.t_s, m.actor_truth_yaw_rad, 0.05);
        rec.kf_ms = msSince(t0);
        rec.estimate_valid = gt_filter.initialised();
        rec.estimate_W = gt_filter.state().position_W;
        rec.tracked = true;
        if (gt_filter.initialised()) forecast = gt_filter.forecast(forecast_n, pcfg.dt);
        flight.sendGimbal(pointAt(m.camera_W, m.actor_truth_W, m.body_yaw_rad));
      } else {
        if (sim_detector) {
          sim_detector->setTruth(frame.truth.detectable ? frame.truth.box_px : std::nullopt,
                                 actor_class);
        }
        const vision::FrameResult r = localizer.process(frame.bgr, m.t_s, frame.T_W_C);
        rec.detection_ms = r.times_ms.detection;
        rec.tracking_ms = r.times_ms.tracking;
        rec.heading_ms = r.times_ms.heading;
        rec.kf_ms = r.times_ms.kf;
        rec.ground_ms = r.times_ms.ground_projection;
        rec.detector_ran = r.track.detector_ran;
        rec.tracked = r.track.valid;
        last_box = r.track.valid ? std::optional<cv::Rect2d>(r.track.box_px) : std::nullopt;
        rec.estimate_valid = r.filter_initialised;
        rec.estimate_W = r.state.position_W;
        log::debug("camera t={:.2f} truth_box={} track={} [{:.0f},{:.0f},{:.0f},{:.0f}] det={} "
                   "ground={} est=({:.1f},{:.1f}) truth=({:.1f},{:.1f})",
                   m.t_s, frame.truth.box_px.has_value(), r.track.valid, r.track.box_px.x,
                   r.track.box_px.y, r.track.box_px.width, r.track.box_px.height,
                   r.track.detector_ran, r.ground.has_value(), r.state.position_W.x(),
                   r.state.position_W.y(), m.actor_truth_W.x(), m.actor_truth_W.y());
        if (r.filter_initialised) forecast = localizer.forecast(forecast_n, pcfg.dt);
        if (rec.tracked) {
          flight.sendGimbal(localizer.gimbalStep(r, m.gimbal, dt_cam).angles);
        } else if (r.filter_initialised) {
          // Lost in the image: look where the filter says the actor is.
          const Eigen::Vector3d est(r.state.position_W.x(), r.state.position_W.y(),
                                    r.state.ground_z_m + 1.0);
          flight.sendGimbal(pointAt(m.camera_W, est, m.body_yaw_rad));
        }
      }
      if (forecast) forecast_snapshot.publish(std::move(*forecast));
      if (!options.frames_dir.empty() && result.frames.size() % options.frames_every == 0) {
        saveAnnotatedFrame(options.frames_dir, result.frames.size(), frame, rec, last_box);
      }
      result.frames.push_back(rec);
      beat(kCameraStage);
    });
  });

  // ---- planner stage ---------------------------------------------------------------------
  std::thread planner_thread([&] {
    std::optional<Trajectory> previous;
    int kept = 0;
    consume(plan_inbox, stop, true, &skipped_ticks, [&](Tick& tick) {
      beat(kPlannerStage);
      const auto& forecast = tick.forecast;
      if (!forecast || forecast->poses.size() < 2) return;
      const SignedDistanceField* field = nullptr;
      if (options.ground_truth_map) {
        field = &gt_field;
      } else {
        if (!tick.map) return;
        field = tick.map.get();
      }
      const VehicleState& state = tick.state;
      const ActorForecast f = rebaseForecast(*forecast, tick.t_s, pcfg.n, pcfg.dt);
      const planning::PlanResult r =
          planner.plan(state.position_W, f, shot, *field, previous ? &*previous : nullptr);
      PlanRecord rec;
      rec.t_s = tick.t_s;
      rec.solve_ms = r.solve_ms;
      rec.iterations = r.iterations;
      rec.status = static_cast<int>(r.status);
      rec.smooth = r.cost.smooth;
      rec.shot = r.cost.shot;
      rec.obstacle = r.cost.obstacle;
      rec.occlusion = r.cost.occlusion;
      rec.total = r.cost.total;
      rec.min_clearance_map_m = r.min_clearance_m;
      result.plans.push_back(rec);
      if (r.status == planning::PlanStatus::InvalidInput) {
        log::warn("planner: {}", r.message);
        previous.reset();
        return;
      }
      previous = r.trajectory;
      last_cost.store(r.cost.total);
      plan_count.fetch_add(1);
      if (!r.path_certified_clear) {
        // Never fly a plan that crosses a known obstacle or unknown space: the follower keeps
        // the previous plan (or holds once it is stale).
        ++result.uncertified_plans;
        log::debug("planner: plan at t = {:.2f} s not certified clear (min clearance {:.2f} m)",
                   tick.t_s, r.min_clearance_m);
        return;
      }
      if (kept++ % 25 == 0) result.trajectories.push_back(r.trajectory);
      trajectory_snapshot.publish(PlannedTrajectory{r.trajectory, state.position_W});
    });
  });

  // ---- flight-control stage ---------------------------------------------------------------
  std::thread control_thread([&] {
    consume(control_inbox, stop, true, &skipped_ticks, [&](Tick& tick) {
      const VehicleState& state = tick.state;
      const auto& planned = tick.trajectory;
      const SignedDistanceField* field =
          options.ground_truth_map ? static_cast<const SignedDistanceField*>(&gt_field)
                                   : tick.map.get();
      const auto out = follower.update(tick.t_s, state, planned ? &planned->trajectory : nullptr,
                                       field, planned ? &planned->q0_W : nullptr);
      flight.sendSetpoint(out.setpoint);
      beat(kControlStage);
    });
  });

  // ---- simulator thread: drives time ------------------------------------------------------
  std::exception_ptr sim_error;
  const auto wall0 = std::chrono::steady_clock::now();
  std::thread sim_thread([&] {
    try {
      WallClock wall;
      const double dt = rt.sim_step_s;
      const long steps = static_cast<long>(std::ceil(scenario.duration_s / dt - 1e-9));
      const double lidar_period = 1.0 / scenario.sensors.lidar.rate_hz;
      const double camera_period = 1.0 / scenario.sensors.camera.rate_hz;
      const double plan_period = 1.0 / rt.planner_rate_hz;
      const double control_period = config.control.period_s();
      double next_lidar = 0, next_camera = 0, next_plan = 0, next_control = 0;
      double next_progress = rt.progress_period_s, next_truth = 0;
      bool inside = false;
      result.min_clearance_m = std::numeric_limits<double>::infinity();

      // Sensor data for the coming tick is produced at the end of the previous one, while the
      // stages work, from the vehicle and actor state at that tick's time.
      std::optional<ScanMsg> pending_scan;
      std::optional<FrameMsg> pending_frame;
      auto prepareSensors = [&](double t, const VehicleState& vs, const sim::ActorState& actor) {
        const Eigen::Isometry3d T_W_B = bodyPose(vs.position_W, vs.yaw_rad);
        if (t + 1e-9 >= next_lidar) {
          next_lidar += lidar_period;
          ScanMsg m;
          m.t_s = t;
          m.T_W_L = T_W_B * T_B_L;
          // The actor is a solid the LiDAR sees too: the map must tolerate it moving.
          m.scan = lidar_sim.scan(m.T_W_L, t, sim::actorShapes(actor, scenario.actor.kind));
          pending_scan = std::move(m);
        }
        if (t + 1e-9 >= next_camera) {
          next_camera += camera_period;
          FrameMsg m;
          m.t_s = t;
          const Eigen::Isometry3d T_W_C = cameraPose(T_W_B, vs.gimbal);
          m.frame = std::make_shared<const sim::CameraFrame>(
              camera_sim.render(T_W_C, actor, scenario.actor.kind, t));
          m.gimbal = vs.gimbal;
          m.actor_truth_W = actor.position_W;
          m.actor_truth_yaw_rad = actor.yaw_rad;
          m.camera_W = T_W_C.translation();
          m.body_yaw_rad = vs.yaw_rad;
          pending_frame = std::move(m);
        }
      };
      auto waitAllIdle = [&] {
        scan_inbox.waitIdle();
        frame_inbox.waitIdle();
        plan_inbox.waitIdle();
        control_inbox.waitIdle();
      };
      prepareSensors(0.0, sim_flight.state(), actor_sim.state());

      for (long k = 0; k <= steps; ++k) {
        const double t = k * dt;
        // Commands of the previous tick take effect; the state at t is captured for the stages.
        const VehicleState vs = flight.latch();
        const sim::ActorState actor = actor_sim.state();
        if (pending_scan) {
          scan_inbox.post(std::move(*pending_scan));
          pending_scan.reset();
        }
        if (pending_frame) {
          frame_inbox.post(std::move(*pending_frame));
          pending_frame.reset();
        }
        const bool plan_due = t + 1e-9 >= next_plan;
        const bool control_due = t + 1e-9 >= next_control;
        if (plan_due || control_due) {
          Tick tick;
          tick.t_s = t;
          tick.state = vs;
          tick.forecast = forecast_snapshot.load();
          tick.map = map_snapshot.load();
          tick.trajectory = trajectory_snapshot.load();
          if (plan_due) {
            next_plan += plan_period;
            plan_inbox.post(Tick(tick));
          }
          if (control_due) {
            next_control += control_period;
            control_inbox.post(std::move(tick));
          }
        }
        // Truth metrics on every step.
        const double clearance = world.clearance(vs.position_W);
        result.min_clearance_m = std::min(result.min_clearance_m, clearance);
        const bool now_inside = clearance < rt.drone_radius_m;
        if (now_inside && !inside) {
          ++result.collisions;
          const auto map_now = map_snapshot.load();
          log::warn("collision at t = {:.2f} s: drone at ({:.2f}, {:.2f}, {:.2f}), true clearance "
                    "{:.2f} m; the planner's map reads {:.2f} m there",
                    t, vs.position_W.x(), vs.position_W.y(), vs.position_W.z(), clearance,
                    options.ground_truth_map ? gt_field.distance(vs.position_W)
                    : (map_now ? map_now->distance(vs.position_W) : -1.0));
        }
        inside = now_inside;
        if (t + 1e-9 >= next_truth) {
          next_truth += 0.1;
          TruthSample s;
          s.t_s = t;
          s.drone_W = vs.position_W;
          s.actor_W = actor.position_W;
          s.actor_yaw_rad = actor.yaw_rad;
          s.clearance_m = clearance;
          s.ideal_W = shot.idealViewpoint(actor.position_W, actor.yaw_rad);
          result.truth.push_back(s);
        }
        if (progress && t + 1e-9 >= next_progress) {
          next_progress += rt.progress_period_s;
          const double wall_s =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
          progress(t, scenario.duration_s, plan_count.load(), last_cost.load(),
                   wall_s > 0 ? t / wall_s : 0);
        }
        beat(kSimStage);
        if (k == steps) break;
        if (options.stop_requested && options.stop_requested->load()) {
          log::warn("stop requested at t = {:.2f} s: ending the run", t);
          result.duration_s = t;
          result.stopped_early = true;
          break;
        }
        // Integrate to t + dt and prepare that tick's sensor data while the stages work.
        sim_flight.step(dt);
        actor_sim.step(dt);
        prepareSensors(t + dt, sim_flight.state(), actor_sim.state());
        if (options.realtime) {
          wall.sleepUntil(t + dt);
        } else {
          waitAllIdle();
        }
      }
    } catch (...) {
      sim_error = std::current_exception();
    }
  });

  // Supervise: pet the systemd watchdog (if enabled) while every stage keeps beating.
  {
    WatchdogPinger pinger(heartbeats, watchdogInterval(), /*max_stage_age_s=*/10.0);
    std::atomic<bool> finished{false};
    std::thread waiter([&] {
      sim_thread.join();
      finished.store(true);
      finished.notify_all();
    });
    while (!finished.load() && pinger.period_s()) {
      if (pinger.poll(supervisor_clock.now()) == WatchdogPinger::Poll::kWithheld) {
        log::warn("watchdog withheld: stage '{}' has not made progress",
                  heartbeats.name(*pinger.lastStaleStage()));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    finished.wait(false);
    waiter.join();
  }
  // Let the stages drain, then stop them.
  scan_inbox.waitIdle();
  frame_inbox.waitIdle();
  plan_inbox.waitIdle();
  control_inbox.waitIdle();
  stop.store(true, std::memory_order_release);
  wake(scan_inbox);
  wake(frame_inbox);
  wake(plan_inbox);
  wake(control_inbox);
  lidar_thread.join();
  camera_thread.join();
  planner_thread.join();
  control_thread.join();
  if (sim_error) std::rethrow_exception(sim_error);

  if (!result.stopped_early) result.duration_s = scenario.duration_s;
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  if (auto f = forecast_snapshot.load()) result.last_forecast = *f;
  // Border cells of the final online map, for the top-down picture (every voxel is checked
  // once here, after the run; ~6 M voxels take a few tens of ms).
  if (!options.ground_truth_map) {
    const mapping::GridSpec& spec = grid.spec();
    const std::size_t nvox = spec.numVoxels();
    for (std::size_t i = 0; i < nvox; ++i) {
      if (grid.stateAtIndex(i) != mapping::VoxelState::Occupied) continue;
      const Eigen::Vector3d c = spec.centre(spec.voxelOfIndex(i));
      if (c.z() > 0.5) result.border_cells_W.push_back(c);
    }
  }
  const auto& st = follower.stats();
  result.follower_updates = st.updates;
  result.follower_holds = st.holds();
  result.follower_speed_limited = st.speed_limited;
  for (std::size_t s = 0; s < control::kFollowStatusCount; ++s) {
    const auto status = static_cast<control::FollowStatus>(s);
    result.follower_status_counts.emplace_back(std::string(control::toString(status)),
                                               st.count(status));
  }
  result.dropped_scans = scan_inbox.dropped.load();
  result.dropped_frames = frame_inbox.dropped.load() + skipped_frames.load();
  result.skipped_ticks = skipped_ticks.load() + plan_inbox.dropped.load() + control_inbox.dropped.load();
  result.peak_rss_mb = peakRssMb();
  return result;
}

}  // namespace cinepilot::runtime
