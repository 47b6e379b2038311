#include "cinepilot/planning/smoothness.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace cinepilot::planning {
namespace {

// Forward-difference coefficients of order d = 1..3: D_d x_k = sum_j kCoef[d-1][j] x_(k+j).
constexpr double kCoef[3][4] = {{-1, 1, 0, 0}, {1, -2, 1, 0}, {-1, 3, -3, 1}};

}  // namespace

SmoothnessCost::SmoothnessCost(int n, double dt_s, const std::array<double, 3>& alpha,
                               bool start_velocity)
    : n_(n),
      dt_s_(dt_s),
      alpha_(alpha),
      start_velocity_(start_velocity),
      first_k_(start_velocity ? -1 : 0) {
  if (n < 3) throw std::invalid_argument("SmoothnessCost: n must be >= 3, got " + std::to_string(n));
  if (!(dt_s > 0) || !std::isfinite(dt_s))
    throw std::invalid_argument("SmoothnessCost: dt must be > 0, got " + std::to_string(dt_s));
  for (int d = 0; d < 3; ++d) {
    if (!(alpha[d] >= 0) || !std::isfinite(alpha[d]))
      throw std::invalid_argument("SmoothnessCost: alpha[" + std::to_string(d) +
                                  "] must be finite and >= 0");
    w_[d] = alpha[d] / std::pow(dt_s, 2 * (d + 1));
  }
  // A = sum_d w_d K_d^T K_d, assembled row by row of every D_d (the fixed columns, q_0 and the
  // ghost point, are dropped).
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(n) * 3 * 16);
  for (int d = 1; d <= 3; ++d) {
    const double w = w_[d - 1];
    if (w == 0) continue;
    for (int k = first_k_; k + d <= n; ++k) {
      for (int a = 0; a <= d; ++a) {
        const int ia = k + a - 1;  // waypoint row of x_(k+a)
        if (ia < 0) continue;
        for (int b = 0; b <= d; ++b) {
          const int ib = k + b - 1;
          if (ib < 0) continue;
          triplets.emplace_back(ia, ib, w * kCoef[d - 1][a] * kCoef[d - 1][b]);
        }
      }
    }
  }
  a_.resize(n, n);
  a_.setFromTriplets(triplets.begin(), triplets.end());
  a_.makeCompressed();
}

Eigen::Vector3d SmoothnessCost::fixedPoint(int m, const Eigen::Vector3d& q0,
                                           const Eigen::Vector3d& v0) const {
  return m == 0 ? q0 : Eigen::Vector3d(q0 - v0 * dt_s_);  // m == -1: the ghost point
}

Eigen::Vector3d SmoothnessCost::fixedPart(int d, int k, const Eigen::Vector3d& q0,
                                          const Eigen::Vector3d& v0) const {
  Eigen::Vector3d f = Eigen::Vector3d::Zero();
  for (int a = 0; a <= d && k + a <= 0; ++a) f += kCoef[d - 1][a] * fixedPoint(k + a, q0, v0);
  return f;
}

Eigen::MatrixX3d SmoothnessCost::linearTerm(const Eigen::Vector3d& q0,
                                            const Eigen::Vector3d& v0) const {
  // B = sum over difference rows (d, k) touching a fixed point of w_d * (coefficient of each
  // free x_m in the row) * (the row's fixed part).
  Eigen::MatrixX3d b = Eigen::MatrixX3d::Zero(n_, 3);
  for (int d = 1; d <= 3; ++d) {
    const double w = w_[d - 1];
    for (int k = first_k_; k <= 0 && k + d <= n_; ++k) {
      const Eigen::Vector3d f = fixedPart(d, k, q0, v0);
      for (int a = 0; a <= d; ++a) {
        if (k + a >= 1) b.row(k + a - 1) += w * kCoef[d - 1][a] * f.transpose();
      }
    }
  }
  return b;
}

double SmoothnessCost::constantTerm(const Eigen::Vector3d& q0, const Eigen::Vector3d& v0) const {
  double c = 0;
  for (int d = 1; d <= 3; ++d) {
    for (int k = first_k_; k <= 0 && k + d <= n_; ++k) {
      c += w_[d - 1] * fixedPart(d, k, q0, v0).squaredNorm();
    }
  }
  return c;
}

double SmoothnessCost::evaluate(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0,
                                Eigen::MatrixX3d* gradient, const Eigen::Vector3d& v0) const {
  const double scale = 1.0 / (2.0 * (n_ - 1));
  if (gradient != nullptr) {
    gradient->resize(n_, 3);
    gradient->setZero();
  }
  auto x = [&](int m) -> Eigen::Vector3d {
    return m <= 0 ? fixedPoint(m, q0, v0) : Eigen::Vector3d(Q.row(m - 1).transpose());
  };
  double value = 0;
  for (int d = 1; d <= 3; ++d) {
    const double w = w_[d - 1];
    if (w == 0) continue;
    for (int k = first_k_; k + d <= n_; ++k) {
      Eigen::Vector3d diff = Eigen::Vector3d::Zero();
      for (int a = 0; a <= d; ++a) diff += kCoef[d - 1][a] * x(k + a);
      value += w * diff.squaredNorm();
      if (gradient != nullptr) {
        for (int a = 0; a <= d; ++a) {
          if (k + a <= 0) continue;
          gradient->row(k + a - 1) += (2.0 * scale * w * kCoef[d - 1][a]) * diff.transpose();
        }
      }
    }
  }
  return scale * value;
}

}  // namespace cinepilot::planning
