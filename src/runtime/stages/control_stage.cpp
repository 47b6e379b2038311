#include "cinepilot/runtime/stages/control_stage.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace cinepilot::runtime {

ControlStage::ControlStage(const control::TrajectoryFollower::Config& config,
                           double refusal_time_constant_s)
    : follower_(config), refusal_time_constant_s_(refusal_time_constant_s) {
  if (!(refusal_time_constant_s > 0) || !std::isfinite(refusal_time_constant_s)) {
    throw std::invalid_argument("ControlStage: refusal_time_constant_s must be > 0, got " +
                                std::to_string(refusal_time_constant_s));
  }
}

bool ControlStage::isRefusal(control::FollowStatus status) {
  using control::FollowStatus;
  return status == FollowStatus::kHoldUnsafeSetpoint || status == FollowStatus::kHoldUnsafePath ||
         status == FollowStatus::kGuardBrake || status == FollowStatus::kGuardSlide;
}

control::TrajectoryFollower::Result ControlStage::step(const Input& in) {
  const SignedDistanceField* field = in.map ? in.map->field.get() : nullptr;
  control::TrajectoryFollower::Result r =
      follower_.update(in.timestamp, in.state, in.trajectory ? &in.trajectory->trajectory : nullptr,
                       field, in.trajectory ? &in.trajectory->q0_W : nullptr);
  const double dt = in.timestamp - last_t_;  // NaN on the first step or a non-finite time
  if (std::isfinite(in.timestamp)) last_t_ = in.timestamp;
  const bool tracked = r.status == control::FollowStatus::kTracking ||
                       r.status == control::FollowStatus::kEndOfTrajectory;
  if ((tracked || isRefusal(r.status)) && dt > 0) {
    const double a = 1.0 - std::exp(-dt / refusal_time_constant_s_);
    refusal_ += a * ((tracked ? 0.0 : 1.0) - refusal_);
  }
  return r;
}

}  // namespace cinepilot::runtime
