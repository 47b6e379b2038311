#include "cinepilot/sim/simulated_world.hpp"

#include <cmath>
#include <utility>

#include "cinepilot/sim/simulated_detector.hpp"

namespace cinepilot::sim {
namespace {

constexpr std::size_t kRecentTruth = 256;

// The simulated detector reads the truth of the frame it is handed by the frame's stamp.
class TruthLinkedDetector final : public vision::Detector {
 public:
  TruthLinkedDetector(const SimulatedWorld& world, const DetectorSpec& spec, std::uint64_t seed)
      : world_(world), inner_(spec, seed), class_id_(world.actorClassId()) {}
  std::vector<vision::Detection> detect(const cv::Mat& bgr) override {
    inner_.setTruth(std::nullopt, class_id_);  // no stamp, no truth: false positives only
    return inner_.detect(bgr);
  }
  std::vector<vision::Detection> detect(const cv::Mat& bgr, double stamp_s) override {
    const std::optional<FrameTruth> truth = world_.frameTruth(stamp_s);
    inner_.setTruth(truth && truth->detectable ? truth->box_px : std::nullopt, class_id_);
    return inner_.detect(bgr);
  }
  std::string name() const override { return "sim"; }

 private:
  const SimulatedWorld& world_;
  SimulatedDetector inner_;
  int class_id_;
};

}  // namespace

// ---- sources ---------------------------------------------------------------------------------
// Both render on the simulator's step grid: a message is due at nextStamp() and is stamped
// with the world's time when the executor reads it (the first step at or after the due time).
class SimulatedWorld::LidarSource final : public ScanSource {
 public:
  explicit LidarSource(SimulatedWorld& w) : w_(w), period_s_(1.0 / w.scenario_.sensors.lidar.rate_hz) {}
  std::optional<double> nextStamp() override { return next_due_; }
  std::optional<LidarScan> next(double /*timeout_s*/) override {
    if (w_.t_s_ + 1e-9 < next_due_) return std::nullopt;
    next_due_ += period_s_;
    const VehicleState vs = w_.flight_->state();
    const Eigen::Isometry3d T_W_L = bodyPose(vs.position_W, vs.yaw_rad) * w_.options_.T_B_L;
    // The actor is a solid the LiDAR sees too: the map must tolerate it moving.
    LidarScan scan = w_.lidar_sim_.scan(T_W_L, w_.t_s_,
                                        actorShapes(w_.actor_.state(), w_.scenario_.actor.kind));
    scan.timestamp = scan.timestamp_sample = w_.t_s_;
    scan.sequence = counters_.messages++;
    return scan;
  }
  bool exhausted() const override { return false; }
  bool isLive() const override { return false; }
  std::string name() const override { return "sim"; }
  SourceCounters counters() const override { return counters_; }

 private:
  SimulatedWorld& w_;
  double period_s_;
  double next_due_ = 0;
  SourceCounters counters_;
};

class SimulatedWorld::CameraSource final : public FrameSource {
 public:
  explicit CameraSource(SimulatedWorld& w) : w_(w), period_s_(1.0 / w.scenario_.sensors.camera.rate_hz) {}
  std::optional<double> nextStamp() override { return next_due_; }
  std::optional<CameraImage> next(double /*timeout_s*/) override {
    if (w_.t_s_ + 1e-9 < next_due_) return std::nullopt;
    next_due_ += period_s_;
    const VehicleState vs = w_.flight_->state();
    const Eigen::Isometry3d T_W_C =
        cameraPose(bodyPose(vs.position_W, vs.yaw_rad), vs.gimbal, w_.options_.t_B_G);
    const ActorState& actor = w_.actor_.state();
    ActorState rendered = actor;
    if (w_.actor_hidden_) rendered.position_W.z() -= 1.0e4;  // far below the ground: unseen
    CameraFrame frame = w_.camera_sim_.render(T_W_C, rendered, w_.scenario_.actor.kind, w_.t_s_);
    FrameTruth truth;
    truth.timestamp = w_.t_s_;
    truth.box_px = frame.truth.box_px;
    truth.detectable = frame.truth.detectable;
    truth.line_of_sight_clear = frame.truth.line_of_sight_clear;
    truth.actor_W = actor.position_W;
    truth.actor_yaw_rad = actor.yaw_rad;
    {
      const std::lock_guard<std::mutex> lock(w_.truth_mutex_);
      w_.recent_truth_.push_back(truth);
      if (w_.recent_truth_.size() > kRecentTruth) w_.recent_truth_.pop_front();
      w_.truth_log_.push_back(truth);
    }
    CameraImage image;
    image.timestamp = w_.t_s_;
    image.sequence = counters_.messages++;
    image.bgr = std::move(frame.bgr);
    return image;
  }
  bool exhausted() const override { return false; }
  bool isLive() const override { return false; }
  std::string name() const override { return "sim"; }
  SourceCounters counters() const override { return counters_; }

 private:
  SimulatedWorld& w_;
  double period_s_;
  double next_due_ = 0;
  SourceCounters counters_;
};

// ---- the world -------------------------------------------------------------------------------
namespace {
PrimitiveField makeGroundTruth(const World& world, double truncation_m) {
  PrimitiveField::Config cfg;
  cfg.truncation_m = truncation_m;
  PrimitiveField field(cfg);
  for (const auto& p : world.field().primitives()) field.add(p);
  field.finalize();
  return field;
}
SimVehicle::Config vehicleConfig(const Scenario& s) {
  SimVehicle::Config c;
  c.max_speed_mps = s.drone.max_speed_mps;
  c.max_accel_mps2 = s.drone.max_acceleration_mps2;
  return c;
}
}  // namespace

SimulatedWorld::SimulatedWorld(const Scenario& scenario, const Options& options)
    : scenario_(scenario),
      options_(options),
      world_(scenario),
      gt_field_(makeGroundTruth(world_, options.ground_truth_truncation_m)),
      camera_model_(CameraModel::fromHorizontalFov(scenario.sensors.camera.width_px,
                                                   scenario.sensors.camera.height_px,
                                                   scenario.sensors.camera.hfov_rad)),
      camera_sim_(camera_model_, world_),
      lidar_sim_(scenario.sensors.lidar, world_, scenario.world.seed + 11),
      actor_(scenario.actor) {
  const Eigen::Vector3d actor0 = actor_.state().position_W;
  const Eigen::Vector3d start = scenario.drone.start_m;
  const double yaw0 = std::atan2(actor0.y() - start.y(), actor0.x() - start.x());
  vehicle_ = SimVehicle(vehicleConfig(scenario), start, yaw0);
  // The operator designates the actor before take-off: the gimbal is slewed onto it while the
  // vehicle holds its start (the vehicle's own clock runs ahead by this settling time; the
  // pipeline's time starts at zero).
  vehicle_.setGimbalCommand(gimbalPointingAt(start, actor0, yaw0));
  control::Setpoint hold;
  hold.position_W = start;
  hold.yaw_rad = yaw0;
  vehicle_.setSetpoint(hold);
  const int settle_steps = static_cast<int>(std::lround(options.settle_s / 0.01));
  for (int i = 0; i < settle_steps; ++i) vehicle_.step(0.01);
  // The per-frame truth of the whole flight is allocated and committed now (resize writes it,
  // clear keeps the capacity), so the log does not grow the run's resident memory in flight
  // (docs/testing.md, Soak). Flights whose log would pass 64 MiB (about 13 h) grow it instead.
  const double frames = 1.1 * scenario.duration_s * scenario.sensors.camera.rate_hz + 16;
  if (std::isfinite(frames) && frames * sizeof(FrameTruth) <= 64.0 * 1024 * 1024) {
    truth_log_.resize(static_cast<std::size_t>(frames));
    truth_log_.clear();
  }
  flight_ = std::make_unique<SimFlightInterface>(vehicle_);
  lidar_source_ = std::make_unique<LidarSource>(*this);
  camera_source_ = std::make_unique<CameraSource>(*this);
}

SimulatedWorld::~SimulatedWorld() = default;

ScanSource& SimulatedWorld::lidar() { return *lidar_source_; }
FrameSource& SimulatedWorld::camera() { return *camera_source_; }
control::FlightInterface& SimulatedWorld::flight() { return *flight_; }

void SimulatedWorld::advance(double dt_s) {
  if (!(dt_s > 0) || !std::isfinite(dt_s)) return;
  flight_->step(dt_s);
  actor_.step(dt_s);
  t_s_ += dt_s;
}

VehicleState SimulatedWorld::vehicleTruth() const { return flight_->vehicle().state(); }

std::optional<FrameTruth> SimulatedWorld::frameTruth(double timestamp) const {
  const std::lock_guard<std::mutex> lock(truth_mutex_);
  for (auto it = recent_truth_.rbegin(); it != recent_truth_.rend(); ++it) {
    if (std::abs(it->timestamp - timestamp) < 1e-6) return *it;
  }
  return std::nullopt;
}

std::vector<FrameTruth> SimulatedWorld::frameTruthLog() const {
  const std::lock_guard<std::mutex> lock(truth_mutex_);
  return truth_log_;
}

std::shared_ptr<vision::Detector> SimulatedWorld::makeDetector() const {
  return std::make_shared<TruthLinkedDetector>(*this, scenario_.sensors.detector,
                                               scenario_.world.seed + 23);
}

int SimulatedWorld::actorClassId() const { return cocoClassId(scenario_.actor.kind); }

}  // namespace cinepilot::sim
