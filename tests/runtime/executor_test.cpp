// The executors on their own: fake sources, real stages (small map), no simulator.
#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "cinepilot/control/fixed_pose_flight.hpp"
#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/runtime/executor.hpp"

namespace cinepilot::runtime {
namespace {

// A finite, time-stamped stream of LiDAR scans: a wall 6 m ahead, one scan per period.
class WallScans final : public ScanSource {
 public:
  WallScans(int count, double period_s, bool live = false) : count_(count), period_s_(period_s), live_(live) {}
  std::optional<double> nextStamp() override {
    if (i_ >= count_) return std::nullopt;
    return i_ * period_s_;
  }
  std::optional<LidarScan> next(double) override {
    if (i_ >= count_) return std::nullopt;
    LidarScan s;
    s.timestamp = s.timestamp_sample = i_ * period_s_;
    for (int y = -20; y <= 20; ++y) {
      for (int z = -5; z <= 5; ++z) {
        s.points_L.emplace_back(6.0f, 0.25f * y, 0.25f * z);
        s.is_hit.push_back(1);
      }
    }
    s.sequence = static_cast<std::uint64_t>(i_++);
    ++counters_.messages;
    return s;
  }
  bool exhausted() const override { return i_ >= count_; }
  bool isLive() const override { return live_; }
  std::string name() const override { return "wall"; }
  SourceCounters counters() const override { return counters_; }

 private:
  int count_, i_ = 0;
  double period_s_;
  bool live_;
  SourceCounters counters_;
};

class GreyFrames final : public FrameSource {
 public:
  GreyFrames(int count, double period_s) : count_(count), period_s_(period_s) {}
  std::optional<double> nextStamp() override {
    if (i_ >= count_) return std::nullopt;
    return i_ * period_s_;
  }
  std::optional<CameraImage> next(double) override {
    if (i_ >= count_) return std::nullopt;
    CameraImage img;
    img.timestamp = i_ * period_s_;
    img.sequence = static_cast<std::uint64_t>(i_++);
    img.bgr = cv::Mat(48, 64, CV_8UC3, cv::Scalar(90, 90, 90));
    ++counters_.messages;
    return img;
  }
  bool exhausted() const override { return i_ >= count_; }
  bool isLive() const override { return false; }
  std::string name() const override { return "grey"; }
  SourceCounters counters() const override { return counters_; }

 private:
  int count_, i_ = 0;
  double period_s_;
  SourceCounters counters_;
};

// An actor standing 10 m away; optionally throws on its n-th frame, or sleeps on each.
class StandingActor final : public ActorStage {
 public:
  int throw_on = -1;
  int sleep_ms = 0;
  int frames = 0;
  ActorStageOutput step(const CameraImage& image, const std::optional<VehicleState>& state) override {
    if (frames++ == throw_on) throw std::runtime_error("synthetic failure in frame " + std::to_string(throw_on));
    if (sleep_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(sleep_ms));
    ActorStageOutput out;
    out.record.timestamp = image.timestamp;
    out.record.pose_available = state.has_value();
    auto e = std::make_shared<ActorEstimate>();
    e->timestamp = image.timestamp;
    e->forecast.t0 = image.timestamp;
    e->forecast.dt = 0.1;
    e->forecast.poses.assign(111, Eigen::Vector4d(-10, 0, 0.9, 0));
    out.estimate = e;
    return out;
  }
  std::string name() const override { return "standing"; }
};

struct Rig {
  mapping::MappingConfig mapping;
  WallScans scans;
  GreyFrames frames;
  control::FixedPoseFlight flight{Eigen::Vector3d(0, 0, 3), 0.0};
  std::unique_ptr<MappingStage> map_stage;
  StandingActor actor;
  std::unique_ptr<PlanningStage> planning;
  std::unique_ptr<ControlStage> control;
  PipelineParts parts;

  Rig(int n_scans, int n_frames, bool live_lidar = false)
      : scans(n_scans, 0.1, live_lidar), frames(n_frames, 1.0 / 15) {
    mapping.grid.origin = Eigen::Vector3d(-20, -20, -5);
    mapping.grid.size = Eigen::Vector3i(40, 40, 20);
    map_stage = std::make_unique<MappingStage>(mapping, MappingStage::Config{});
    planning::PlannerConfig pc;
    pc.n = 30;
    planning = std::make_unique<PlanningStage>(pc, PlanningStage::Config{});
    control = std::make_unique<ControlStage>(control::TrajectoryFollower::Config{});
    std::string err;
    flight.start(&err);
    parts.lidar = &scans;
    parts.camera = &frames;
    parts.flight = &flight;
    parts.mapping = map_stage.get();
    parts.actor = &actor;
    parts.planning = planning.get();
    parts.control = control.get();
  }
};

TEST(Executor, LockStepEndsWhenFiniteSourcesEnd) {
  Rig rig(20, 30);
  ExecutorConfig cfg;
  cfg.drain_after_sources_s = 0.3;
  std::atomic<int> ready{0};
  cfg.on_ready = [&] { ready.fetch_add(1); };
  LockStepExecutor ex(cfg);
  const RunResult r = ex.run(rig.parts);
  EXPECT_EQ(r.status, RunStatus::kSourcesEnded);
  EXPECT_EQ(r.scans.size(), 20u);
  EXPECT_EQ(r.frames.size(), 30u);
  for (const auto& s : r.scans) EXPECT_TRUE(s.registered) << "scan at " << s.timestamp;
  EXPECT_GT(rig.map_stage->countOccupied(), 25u);  // the 10 m x 2.5 m wall is in the map
  EXPECT_FALSE(r.plans.empty());
  EXPECT_GT(r.setpoints_sent, 0u);
  EXPECT_LE(r.duration_s, 2.0 + 0.3 + 0.02);
  EXPECT_EQ(r.lidar.counters.messages, 20u);
}

TEST(Executor, AStageThatThrowsEndsTheRunWithItsNameAndMessage) {
  Rig rig(1000, 1000);
  rig.actor.throw_on = 5;
  LockStepExecutor ex(ExecutorConfig{});
  const RunResult r = ex.run(rig.parts);
  EXPECT_EQ(r.status, RunStatus::kStageFailed);
  EXPECT_EQ(r.failed_stage, "vision");
  EXPECT_NE(r.message.find("synthetic failure in frame 5"), std::string::npos) << r.message;
  EXPECT_EQ(exitCode(r.status), 1);
  EXPECT_LT(r.duration_s, 1.0);  // ended at the next step, not at the end of the data
  EXPECT_EQ(r.frames.size(), 5u);  // what was recorded before the failure is kept
}

TEST(Executor, LockStepRefusesLiveSources) {
  Rig rig(5, 5, /*live_lidar=*/true);
  LockStepExecutor ex(ExecutorConfig{});
  EXPECT_THROW(ex.run(rig.parts), std::invalid_argument);
}

TEST(Executor, StopRequestEndsTheRun) {
  Rig rig(100000, 100000);
  std::atomic<bool> stop{true};
  ExecutorConfig cfg;
  cfg.stop_requested = &stop;
  LockStepExecutor ex(cfg);
  const RunResult r = ex.run(rig.parts);
  EXPECT_EQ(r.status, RunStatus::kStopped);
  EXPECT_EQ(exitCode(r.status), 0);
}

TEST(Executor, AStuckStageWithholdsTheWatchdog) {
  Rig rig(100000, 100000);
  rig.actor.sleep_ms = 1500;  // a stage that holds one frame for 1.5 s
  ExecutorConfig cfg;
  cfg.duration_s = 0.2;
  cfg.stage_stuck_after_s = 0.5;
  cfg.watchdog_interval_s = 0.2;
  std::atomic<int> pings{0};
  cfg.watchdog_ping = [&] {
    pings.fetch_add(1);
    return true;
  };
  LockStepExecutor ex(cfg);
  const RunResult r = ex.run(rig.parts);
  EXPECT_GT(r.watchdog_withheld, 0u);
  ASSERT_FALSE(r.stall_events.empty());
  EXPECT_NE(r.stall_events.front().find("vision"), std::string::npos) << r.stall_events.front();
}

// A healthy but slow run keeps petting the watchdog, however fast the machine is. The vision
// stage takes 100 ms a frame at 15 Hz input (when the driver keeps real time it falls behind
// and skips frames: continuously busy for about 1.6 s, longer than the stuck threshold), then
// its 16 frames are done and it stays idle. The run does not last a fixed time: the ping callback ends it (stop request)
// once READY was sent and two pings came after the vision stage had been idle for longer
// than the threshold. So the supervisor has judged both a stage that stays busy with many
// short messages and a stage that went idle; a liveness check that measured how long a stage
// has been busy overall, or that took an idle stage for a busy one, withholds the watchdog
// and the run reaches its duration instead of stopping. A healthy step here takes
// milliseconds against the 1 s threshold.
TEST(Executor, AHealthySlowRunKeepsPetting) {
  using Steady = std::chrono::steady_clock;
  constexpr int kFrames = 16;
  constexpr double kStuckAfterS = 1.0;

  // The standing actor, slow, remembering when it finished its last frame.
  class SlowActor final : public ActorStage {
   public:
    std::atomic<Steady::rep> last_done{0};  // steady_clock ticks; 0 = not yet
    ActorStageOutput step(const CameraImage& image,
                          const std::optional<VehicleState>& state) override {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      ActorStageOutput out = inner.step(image, state);
      if (image.sequence + 1 == static_cast<std::uint64_t>(kFrames)) {
        last_done.store(Steady::now().time_since_epoch().count(), std::memory_order_release);
      }
      return out;
    }
    std::string name() const override { return "slow"; }

   private:
    StandingActor inner;
  };

  Rig rig(100000, kFrames);
  SlowActor actor;
  rig.parts.actor = &actor;
  std::atomic<bool> ready{false}, stop{false};
  std::atomic<int> pings{0}, pings_while_idle{0};
  ExecutorConfig cfg;
  cfg.duration_s = 30.0;  // only reached when the watchdog was withheld
  cfg.stage_stuck_after_s = kStuckAfterS;
  cfg.watchdog_interval_s = 0.2;
  cfg.stop_requested = &stop;
  cfg.on_ready = [&] { ready.store(true); };
  cfg.watchdog_ping = [&] {
    pings.fetch_add(1);
    const Steady::rep done = actor.last_done.load(std::memory_order_acquire);
    // A margin for the moment between the actor's stamp and the executor marking it idle.
    const auto idle_for = Steady::now() - Steady::time_point(Steady::duration(done));
    if (done != 0 && idle_for > std::chrono::duration<double>(kStuckAfterS + 0.2)) {
      if (pings_while_idle.fetch_add(1) + 1 >= 2 && ready.load()) stop.store(true);
    }
    return true;
  };
  RealTimeExecutor ex(cfg);
  const RunResult r = ex.run(rig.parts);
  EXPECT_EQ(r.status, RunStatus::kStopped) << "the run did not get its pings";
  EXPECT_EQ(r.watchdog_withheld, 0u);
  EXPECT_TRUE(r.stall_events.empty()) << r.stall_events.front();
  EXPECT_GE(pings_while_idle.load(), 2);
  EXPECT_EQ(r.watchdog_pings, static_cast<std::uint64_t>(pings.load()));
  EXPECT_TRUE(r.ready_sent);
}

TEST(MappingStage, DropsScansOutsideThePoseHistory) {
  mapping::MappingConfig m;
  m.grid.origin = Eigen::Vector3d(-20, -20, -5);
  m.grid.size = Eigen::Vector3i(40, 40, 20);
  MappingStage stage(m, MappingStage::Config{});
  PoseBuffer poses;
  VehicleState s;
  for (int i = 0; i <= 10; ++i) {
    s.timestamp = s.timestamp_sample = 1.0 + 0.01 * i;
    poses.insert(s);
  }
  WallScans src(1, 0.1);
  LidarScan scan = *src.next(0);
  scan.timestamp = scan.timestamp_sample = 0.5;  // before the history
  EXPECT_FALSE(stage.step(scan, poses).record.registered);
  scan.timestamp = scan.timestamp_sample = 2.0;  // after it
  EXPECT_FALSE(stage.step(scan, poses).record.registered);
  scan.timestamp = scan.timestamp_sample = 1.05;
  EXPECT_TRUE(stage.step(scan, poses).record.registered);
  EXPECT_EQ(stage.counters().dropped_too_old, 1u);
  EXPECT_EQ(stage.counters().dropped_too_new, 1u);
}

TEST(PlanningStage, RefusesStaleInputs) {
  planning::PlannerConfig pc;
  pc.n = 20;
  PlanningStage stage(pc, PlanningStage::Config{});
  PlanningStage::Input in;
  in.timestamp = 10;
  EXPECT_FALSE(stage.step(in).record);
  EXPECT_EQ(stage.counters().no_estimate, 1u);
  auto e = std::make_shared<ActorEstimate>();
  e->timestamp = 1;  // 9 s old
  e->forecast.poses.assign(30, Eigen::Vector4d(5, 0, 1, 0));
  in.estimate = e;
  EXPECT_FALSE(stage.step(in).record);
  EXPECT_EQ(stage.counters().stale_estimate, 1u);
}

// A trunk (0.4 m radius) next to the straight line from a drone at the origin to a standing
// actor's left viewpoint, on an exact field. Placed 2-3 m ahead, the plan bends round it but
// keeps only 0.5-1.5 m in its first second (below the follower's 1.55 m).
struct TrunkInTheWay {
  explicit TrunkInTheWay(const Eigen::Vector2d& trunk_xy = Eigen::Vector2d(4.0, 1.2)) {
    field->add(Cylinder{trunk_xy, 0.4, 0.0, 12.0});
    field->finalize();
  }
  std::shared_ptr<PrimitiveField> field = std::make_shared<PrimitiveField>();
  std::shared_ptr<MapSnapshot> map = [this] {
    auto m = std::make_shared<MapSnapshot>();
    m->field = field;
    m->resolution_m = 0;
    return m;
  }();
  std::shared_ptr<ActorEstimate> actor = [] {
    auto e = std::make_shared<ActorEstimate>();
    e->forecast.dt = 0.1;
    e->forecast.poses.assign(111, Eigen::Vector4d(25, 0, 0.9, 0));  // heading +x: left is +y
    return e;
  }();
  PlanningStage::Input input(double refusal) const {
    PlanningStage::Input in;
    in.state.position_W = Eigen::Vector3d(0, 0, 3.5);
    in.state.velocity_W.setZero();
    in.estimate = actor;
    in.map = map;
    in.follower_refusal = refusal;
    return in;
  }
  /// Smallest field distance over the first `horizon_s` of a published plan (0.05 m steps).
  double clearance(const PlannedTrajectory& p, double horizon_s) const {
    double d = field->distance(p.q0_W);
    Eigen::Vector3d prev = p.q0_W;
    const int k_max = std::min<int>(p.trajectory.size(), std::ceil(horizon_s / p.trajectory.dt));
    for (int k = 0; k < k_max; ++k) {
      const Eigen::Vector3d q = p.trajectory.waypoints.row(k).transpose();
      for (int j = 1; j <= 20; ++j) d = std::min(d, field->distance(prev + j / 20.0 * (q - prev)));
      prev = q;
    }
    return d;
  }
};

// The unsticking rule: while the follower refuses the plans (refusal >= unstick_refusal) and
// the vehicle is held (slower than unstick_below_speed_mps), the planning stage escalates until
// the plan's first second keeps the follower's clearance; otherwise the plan is the usual one.
TEST(PlanningStage, WhileTheFollowerRefusesPlansKeepItsClearance) {
  planning::PlannerConfig pc;
  pc.obstacle_inflation_m = 1.2;
  PlanningStage::Config c;
  c.shot = ShotSpec::preset("left");
  c.unstick_clearance_m = 1.55;
  for (const Eigen::Vector2d& trunk :
       {Eigen::Vector2d(2.0, 0.6), Eigen::Vector2d(2.5, 0.6), Eigen::Vector2d(3.0, 0.9)}) {
    SCOPED_TRACE(::testing::Message() << "trunk at " << trunk.transpose());
    const TrunkInTheWay w(trunk);
    PlanningStage calm(pc, c), stuck(pc, c);
    const PlanningStage::Output usual = calm.step(w.input(0.2));
    const PlanningStage::Output unstuck = stuck.step(w.input(0.9));
    ASSERT_TRUE(usual.publish && unstuck.publish);
    const double d_usual = w.clearance(*usual.publish, 1.0);
    const double d_unstuck = w.clearance(*unstuck.publish, 1.0);
    std::printf("trunk (%.1f, %.1f): first-second clearance usual %.3f m, unsticking %.3f m\n",
                trunk.x(), trunk.y(), d_usual, d_unstuck);
    EXPECT_LT(d_usual, c.unstick_clearance_m) << "the set-up no longer grazes the trunk";
    EXPECT_GE(d_unstuck, c.unstick_clearance_m);
    EXPECT_EQ(calm.counters().unstick, 0u);
    EXPECT_EQ(stuck.counters().unstick, 1u);
    EXPECT_GE(unstuck.record->obstacle_escalations, 1);
    // Back to the usual plans once the follower flies them again.
    ASSERT_TRUE(stuck.step(w.input(0.1)).record);
    EXPECT_EQ(stuck.counters().unstick, 1u);
  }
  const TrunkInTheWay w(Eigen::Vector2d(2.5, 0.6));
  // Refused while flying at speed (the guard braking, not a deadlock): the usual plan.
  PlanningStage fast(pc, c);
  PlanningStage::Input moving = w.input(1.0);
  moving.state.velocity_W = Eigen::Vector3d(2.0, 0, 0);
  ASSERT_TRUE(fast.step(moving).record);
  EXPECT_EQ(fast.counters().unstick, 0u);
  // Off: never.
  PlanningStage::Config off = c;
  off.unstick_clearance_m = 0;
  PlanningStage never(pc, off);
  ASSERT_TRUE(never.step(w.input(1.0)).publish);
  EXPECT_EQ(never.counters().unstick, 0u);
  // Bad settings are refused.
  PlanningStage::Config bad = c;
  bad.unstick_refusal = 0;
  EXPECT_THROW(PlanningStage(pc, bad), std::invalid_argument);
  bad = c;
  bad.unstick_clearance_m = std::nan("");
  EXPECT_THROW(PlanningStage(pc, bad), std::invalid_argument);
  bad = c;
  bad.unstick_below_speed_mps = 0;
  EXPECT_THROW(PlanningStage(pc, bad), std::invalid_argument);
}

// ControlStage::refusal(): rises towards 1 while the follower refuses the plan (here: a
// setpoint inside a trunk), falls back while it tracks one, and ignores holds for want of a
// plan.
TEST(ControlStage, RefusalMeasuresHowMuchOfTheRecentPastThePlanWasRefused) {
  const TrunkInTheWay w;
  ControlStage stage(control::TrajectoryFollower::Config{}, 1.0);
  // A plan that holds at `goal` (every waypoint there).
  auto plan_to = [](const Eigen::Vector3d& goal) {
    auto p = std::make_shared<PlannedTrajectory>();
    p->q0_W = Eigen::Vector3d(0, 0, 3.5);
    p->trajectory.dt = 0.1;
    p->trajectory.waypoints = goal.transpose().replicate(30, 1);
    p->trajectory.yaw.assign(30, 0.0);
    return p;
  };
  ControlStage::Input in;
  in.state.position_W = Eigen::Vector3d(0, 0, 3.5);
  in.state.velocity_W.setZero();
  in.map = w.map;
  double t = 0;
  auto run = [&](std::shared_ptr<PlannedTrajectory> plan, double seconds) {
    for (const double end = t + seconds; t < end - 1e-9; t += 0.02) {
      if (plan) plan->trajectory.t0 = t - 0.5;  // fresh, sampled half a second in
      in.timestamp = t;
      in.trajectory = plan;
      stage.step(in);
    }
  };
  EXPECT_EQ(stage.refusal(), 0.0);
  run(nullptr, 1.0);  // no plan: a hold, not a refusal
  EXPECT_EQ(stage.refusal(), 0.0);
  run(plan_to(Eigen::Vector3d(3.4, 1.2, 3.5)), 2.0);  // 0.2 m from the trunk
  EXPECT_GT(stage.refusal(), 0.8);
  run(plan_to(Eigen::Vector3d(0.0, -0.5, 3.5)), 2.0);  // half a metre into the open
  EXPECT_LT(stage.refusal(), 0.2);
  EXPECT_THROW(ControlStage(control::TrajectoryFollower::Config{}, 0.0), std::invalid_argument);
}

TEST(RebaseForecast, ResamplesInTimeAndExtrapolates) {
  ActorForecast f;
  f.t0 = 1.0;
  f.dt = 0.5;
  for (int i = 0; i < 3; ++i) f.poses.emplace_back(i * 1.0, 0, 0, 0);  // 2 m/s along x
  const ActorForecast g = rebaseForecast(f, 1.25, 4, 0.25);
  ASSERT_EQ(g.poses.size(), 5u);
  for (int i = 0; i <= 4; ++i) EXPECT_NEAR(g.poses[i].x(), 0.5 + 0.5 * i, 1e-12) << i;
  EXPECT_TRUE(rebaseForecast(ActorForecast{}, 0, 5, 0.1).poses.empty());
}

// The records of a run with a planned duration are allocated before the run (flat resident
// memory, docs/testing.md Soak): capacity for the whole duration from the start, so none of
// the vectors reallocates in flight; a cap of 0 MiB leaves them to grow as before.
TEST(Executor, RecordsOfAPlannedRunAreAllocatedUpFront) {
  for (const double cap_mib : {64.0, 0.0}) {
    Rig rig(20, 30);
    ExecutorConfig cfg;
    cfg.duration_s = 3.0;
    cfg.reserve_records_max_mib = cap_mib;
    LockStepExecutor ex(cfg);
    const RunResult r = ex.run(rig.parts);
    ASSERT_EQ(r.scans.size(), 20u);
    ASSERT_EQ(r.frames.size(), 30u);
    const double scans = 1.1 * cfg.duration_s / cfg.lidar_period_s;
    const double frames = 1.1 * cfg.duration_s / cfg.camera_period_s;
    const double plans = 1.1 * cfg.duration_s * cfg.planner_rate_hz;
    if (cap_mib > 0) {
      EXPECT_GE(double(r.scans.capacity()), scans);
      EXPECT_GE(double(r.frames.capacity()), frames);
      EXPECT_GE(double(r.plans.capacity()), plans);
    } else {
      EXPECT_LT(double(r.frames.capacity()), frames);  // grown by push_back: 32 for 30
    }
  }
}

}  // namespace
}  // namespace cinepilot::runtime
