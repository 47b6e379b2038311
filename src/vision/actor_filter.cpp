#include "cinepilot/vision/actor_filter.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "cinepilot/core/frames.hpp"

namespace cinepilot::vision {

MotionModel motionModelForClass(int class_id) {
  switch (class_id) {
    case 1:  // bicycle
    case 2:  // car
    case 3:  // motorcycle
    case 5:  // bus
    case 7:  // truck
      return MotionModel::kCtrv;
    default:
      return MotionModel::kConstantVelocity;
  }
}

namespace {
constexpr double kMinYawRate = 1e-4;

// CTRV transition of x = [px, py, v, yaw, yaw_rate].
Eigen::Matrix<double, 5, 1> ctrv(const Eigen::Matrix<double, 5, 1>& x, double dt) {
  Eigen::Matrix<double, 5, 1> y = x;
  const double v = x(2), psi = x(3), w = x(4);
  if (std::abs(w) > kMinYawRate) {
    y(0) += v / w * (std::sin(psi + w * dt) - std::sin(psi));
    y(1) += v / w * (std::cos(psi) - std::cos(psi + w * dt));
  } else {
    y(0) += v * std::cos(psi) * dt;
    y(1) += v * std::sin(psi) * dt;
  }
  y(3) = psi + w * dt;
  return y;
}
}  // namespace

ActorFilter::ActorFilter(const ActorFilterConfig& config) : config_(config) {}

void ActorFilter::reset() {
  initialised_ = false;
  x_.setZero();
  P_.setIdentity();
  cv_yaw_ = 0;
  cv_yaw_var_ = M_PI * M_PI;
  has_held_yaw_ = false;
  held_yaw_ = 0;
  held_yaw_sigma_ = M_PI;
  rejections_ = 0;
}

double ActorFilter::reportedYaw(const Vec& x) const {
  if (config_.model == MotionModel::kConstantVelocity) return cv_yaw_;
  // Slow: hold the heading the actor had while it moved (the planner's shot is defined by it;
  // a wandering yaw makes the drone circle a stopped actor).
  if (has_held_yaw_ && std::abs(x(2)) < config_.heading_hold_below_mps) return held_yaw_;
  return wrapAngle(x(3));
}

void ActorFilter::setModel(MotionModel model) {
  if (model != config_.model) {
    config_.model = model;
    reset();
  }
}

Eigen::Matrix2d ActorFilter::measurementCovariance(double range_m, double depression_rad,
                                                   const Eigen::Vector2d& view_dir_W,
                                                   double focal_px) const {
  const double f = focal_px > 0 ? focal_px : 500.0;
  const double range = std::isfinite(range_m) ? std::max(range_m, 0.0) : config_.meas_max_sigma_m;
  const double lateral =
      std::min(config_.meas_base_sigma_m + config_.meas_pixel_sigma_px * range / f,
               config_.meas_max_sigma_m);
  const double s = std::sin(std::clamp(depression_rad, 1e-3, M_PI / 2));
  const double along = std::min(lateral / s, config_.meas_max_sigma_m);
  Eigen::Vector2d u = view_dir_W;
  if (!(u.norm() > 1e-9) || !u.allFinite()) u = Eigen::Vector2d::UnitX();
  u.normalize();
  const Eigen::Vector2d n(-u.y(), u.x());
  return along * along * u * u.transpose() + lateral * lateral * n * n.transpose();
}

void ActorFilter::predictState(double dt, Vec& x, Mat& P) const {
  if (!(dt > 0)) return;
  if (config_.model == MotionModel::kConstantVelocity) {
    Eigen::Matrix4d F = Eigen::Matrix4d::Identity();
    F(0, 2) = F(1, 3) = dt;
    const double q = config_.cv_accel_sigma_mps2 * config_.cv_accel_sigma_mps2;
    Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
    const double a = dt * dt * dt / 3, b = dt * dt / 2;
    Q(0, 0) = Q(1, 1) = a * q;
    Q(0, 2) = Q(2, 0) = Q(1, 3) = Q(3, 1) = b * q;
    Q(2, 2) = Q(3, 3) = dt * q;
    x.head<4>() = F * x.head<4>();
    P.topLeftCorner<4, 4>() = F * P.topLeftCorner<4, 4>() * F.transpose() + Q;
    return;
  }
  // CTRV: numeric Jacobian (central differences) of the transition.
  const Vec x0 = x;
  Mat F;
  for (int i = 0; i < 5; ++i) {
    Vec d = Vec::Zero();
    d(i) = 1e-6;
    F.col(i) = (ctrv(x0 + d, dt) - ctrv(x0 - d, dt)) / 2e-6;
  }
  const double psi = x0(3);
  Eigen::Matrix<double, 5, 2> G = Eigen::Matrix<double, 5, 2>::Zero();
  G(0, 0) = 0.5 * dt * dt * std::cos(psi);
  G(1, 0) = 0.5 * dt * dt * std::sin(psi);
  G(2, 0) = dt;
  G(3, 1) = 0.5 * dt * dt;
  G(4, 1) = dt;
  Eigen::Matrix2d Qc = Eigen::Matrix2d::Zero();
  Qc(0, 0) = config_.ctrv_accel_sigma_mps2 * config_.ctrv_accel_sigma_mps2;
  Qc(1, 1) = config_.ctrv_yaw_accel_sigma_radps2 * config_.ctrv_yaw_accel_sigma_radps2;
  x = ctrv(x0, dt);
  x(3) = wrapAngle(x(3));
  P = F * P * F.transpose() + G * Qc * G.transpose();
}

void ActorFilter::predictCoasting(double dt, Vec& x, Mat& P) const {
  // Sub-steps of at most 0.1 s: each a plain prediction followed by the decay of the velocity
  // states (an Ornstein-Uhlenbeck velocity, discretised), applied to the covariance as well.
  const double tau = config_.coast_velocity_tau_s;
  const int steps = std::max(1, static_cast<int>(std::ceil(dt / 0.1)));
  const double h = dt / steps;
  const double e = std::exp(-h / tau);
  Mat T = Mat::Identity();
  if (config_.model == MotionModel::kConstantVelocity) {
    T(2, 2) = T(3, 3) = e;
  } else {
    T(2, 2) = T(4, 4) = e;
  }
  for (int i = 0; i < steps; ++i) {
    predictState(h, x, P);
    x = T * x;
    P = T * P * T.transpose();
  }
}

void ActorFilter::predictTo(double stamp_s) {
  if (!initialised_ || !std::isfinite(stamp_s) || stamp_s <= stamp_s_) return;
  const double dt = stamp_s - stamp_s_;
  const double coast_from = last_meas_s_ + config_.coast_hold_s;
  if (config_.coast_velocity_tau_s > 0 && stamp_s > coast_from) {
    predictState(std::max(0.0, coast_from - stamp_s_), x_, P_);
    predictCoasting(stamp_s - std::max(stamp_s_, coast_from), x_, P_);
  } else {
    predictState(dt, x_, P_);
  }
  if (config_.model == MotionModel::kConstantVelocity) {
    cv_yaw_var_ = std::min(
        cv_yaw_var_ + config_.heading_random_walk_radps * config_.heading_random_walk_radps * dt,
        M_PI * M_PI);
  }
  stamp_s_ = stamp_s;
}

bool ActorFilter::updatePosition(double stamp_s, const Eigen::Vector2d& p_W,
                                 const Eigen::Matrix2d& R_W, double ground_z_m, bool may_reanchor) {
  if (!std::isfinite(stamp_s) || !p_W.allFinite() || !R_W.allFinite()) return false;
  Eigen::LLT<Eigen::Matrix2d> llt(R_W);
  if (llt.info() != Eigen::Success) return false;
  if (initialised_ && stamp_s < stamp_s_) return false;
  if (initialised_ && stamp_s - last_meas_s_ > config_.reset_after_s) reset();
  if (std::isfinite(ground_z_m)) ground_z_m_ = ground_z_m;

  if (!initialised_) {
    x_.setZero();
    P_.setZero();
    x_.head<2>() = p_W;
    P_.topLeftCorner<2, 2>() = R_W;
    const double sv = config_.init_speed_sigma_mps;
    if (config_.model == MotionModel::kConstantVelocity) {
      P_(2, 2) = P_(3, 3) = sv * sv;
    } else {
      P_(2, 2) = sv * sv;
      P_(3, 3) = config_.init_yaw_sigma_rad * config_.init_yaw_sigma_rad;
      P_(4, 4) = config_.init_yaw_rate_sigma_radps * config_.init_yaw_rate_sigma_radps;
    }
    cv_yaw_ = 0;
    cv_yaw_var_ = M_PI * M_PI;
    stamp_s_ = last_meas_s_ = stamp_s;
    initialised_ = true;
    return true;
  }

  predictTo(stamp_s);
  const int n = dim();
  Eigen::MatrixXd P = P_.topLeftCorner(n, n);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2, n);
  H(0, 0) = H(1, 1) = 1;
  const Eigen::Vector2d y = p_W - x_.head<2>();
  const Eigen::Matrix2d S = H * P * H.transpose() + R_W;
  const Eigen::Matrix2d S_inv = S.inverse();
  if (config_.gate_chi2 > 0 && (y.transpose() * S_inv * y)(0) > config_.gate_chi2) {
    rejections_ = std::min(rejections_ + 1, config_.gate_max_rejections);
    if (rejections_ < config_.gate_max_rejections || !may_reanchor) return false;
    // Persistent disagreement: the state is what is wrong, not the measurements.
    rejections_ = 0;
    x_.head<2>() = p_W;
    P_.row(0).setZero();
    P_.row(1).setZero();
    P_.col(0).setZero();
    P_.col(1).setZero();
    P_.topLeftCorner<2, 2>() = R_W;
    const double sv = config_.init_speed_sigma_mps;
    if (config_.model == MotionModel::kConstantVelocity) {
      x_.segment<2>(2).setZero();
      P_.block<2, 5>(2, 0).setZero();
      P_.block<5, 2>(0, 2).setZero();
      P_(2, 2) = P_(3, 3) = sv * sv;
    } else {
      x_(2) = 0;
      x_(4) = 0;
      for (int i : {2, 4}) {
        P_.row(i).setZero();
        P_.col(i).setZero();
      }
      P_(2, 2) = sv * sv;
      P_(4, 4) = config_.init_yaw_rate_sigma_radps * config_.init_yaw_rate_sigma_radps;
    }
    last_meas_s_ = stamp_s;
    return true;
  }
  rejections_ = 0;
  const Eigen::MatrixXd K = P * H.transpose() * S_inv;
  x_.head(n) += K * y;
  // Joseph form keeps P symmetric positive definite.
  const Eigen::MatrixXd I_KH = Eigen::MatrixXd::Identity(n, n) - K * H;
  P = I_KH * P * I_KH.transpose() + K * R_W * K.transpose();
  P_.topLeftCorner(n, n) = 0.5 * (P + P.transpose());
  if (config_.model == MotionModel::kCtrv) {
    // A clearly negative speed is the same motion with the yaw flipped; a slightly negative
    // one is noise around a stop, and flipping on it would swing the heading by pi.
    if (x_(2) < -config_.heading_hold_below_mps ||
        (config_.heading_hold_below_mps <= 0 && x_(2) < 0)) {
      x_(2) = -x_(2);
      x_(3) += M_PI;
      Mat J = Mat::Identity();
      J(2, 2) = -1;
      P_ = J * P_ * J.transpose();
    }
    x_(3) = wrapAngle(x_(3));
    if (config_.heading_hold_below_mps > 0 && x_(2) >= config_.heading_hold_below_mps) {
      has_held_yaw_ = true;
      held_yaw_ = x_(3);
      held_yaw_sigma_ = std::sqrt(std::max(P_(3, 3), 0.0));
    }
  }
  last_meas_s_ = stamp_s;
  return true;
}

bool ActorFilter::updateHeading(double stamp_s, double yaw_W_rad, double sigma_rad) {
  if (!initialised_ || !std::isfinite(yaw_W_rad) || !(sigma_rad > 0) || !std::isfinite(sigma_rad)) {
    return false;
  }
  predictTo(stamp_s);
  const double r = sigma_rad * sigma_rad;
  if (config_.model == MotionModel::kConstantVelocity) {
    const double innov = wrapAngle(yaw_W_rad - cv_yaw_);
    const double k = cv_yaw_var_ / (cv_yaw_var_ + r);
    cv_yaw_ = wrapAngle(cv_yaw_ + k * innov);
    cv_yaw_var_ = (1 - k) * cv_yaw_var_;
    return true;
  }
  const double innov = wrapAngle(yaw_W_rad - x_(3));
  const double S = P_(3, 3) + r;
  const Vec K = P_.col(3) / S;
  x_ += K * innov;
  x_(3) = wrapAngle(x_(3));
  Mat I_KH = Mat::Identity();
  I_KH.col(3) -= K;
  P_ = I_KH * P_ * I_KH.transpose() + r * K * K.transpose();
  return true;
}

ActorState ActorFilter::state() const {
  ActorState s;
  s.stamp_s = stamp_s_;
  s.ground_z_m = ground_z_m_;
  s.position_W = x_.head<2>();
  s.position_cov = P_.topLeftCorner<2, 2>();
  if (config_.model == MotionModel::kConstantVelocity) {
    s.velocity_W = x_.segment<2>(2);
    s.velocity_cov = P_.block<2, 2>(2, 2);
    s.yaw_rad = cv_yaw_;
    s.yaw_sigma_rad = std::sqrt(cv_yaw_var_);
    s.yaw_rate_radps = 0;
  } else {
    const double v = x_(2), psi = x_(3);
    s.velocity_W = Eigen::Vector2d(v * std::cos(psi), v * std::sin(psi));
    Eigen::Matrix2d J;  // d(velocity)/d(v, psi)
    J << std::cos(psi), -v * std::sin(psi), std::sin(psi), v * std::cos(psi);
    s.velocity_cov = J * P_.block<2, 2>(2, 2) * J.transpose();
    const bool held = has_held_yaw_ && std::abs(v) < config_.heading_hold_below_mps;
    s.yaw_rad = reportedYaw(x_);
    s.yaw_sigma_rad = held ? held_yaw_sigma_ : std::sqrt(std::max(P_(3, 3), 0.0));
    s.yaw_rate_radps = x_(4);
  }
  return s;
}

ActorForecast ActorFilter::forecast(int n, double dt) const {
  ActorForecast f;
  f.t0 = stamp_s_;
  f.dt = dt;
  if (!initialised_ || n < 0 || !(dt > 0) || !std::isfinite(dt)) return f;
  f.poses.reserve(static_cast<size_t>(n) + 1);
  f.position_covariance.reserve(static_cast<size_t>(n) + 1);
  Vec x = x_;
  Mat P = P_;
  const double z = ground_z_m_ + config_.actor_centre_height_m;
  for (int i = 0; i <= n; ++i) {
    if (i > 0) predictState(dt, x, P);
    const double yaw = reportedYaw(x);
    f.poses.emplace_back(x(0), x(1), z, yaw);
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    C.topLeftCorner<2, 2>() = P.topLeftCorner<2, 2>();
    f.position_covariance.push_back(C);
  }
  return f;
}

}  // namespace cinepilot::vision
