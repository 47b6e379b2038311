#pragma once
/// @file
/// Smoothness cost of a waypoint sequence (docs/design.md section 3).
///
/// The trajectory is `x_0 = q_0` (fixed start) followed by the n free waypoints `q_1..q_n`
/// (rows of `Q`, n x 3). For each derivative order d = 1..3 the d-th forward differences of
/// `x_0..x_n` are taken, `D_d x_k = sum_j (-1)^(d-j) C(d,j) x_(k+j)`, k = 0..n-d, and divided
/// by `dt^d`, so that every order is measured in SI units (m/s, m/s^2, m/s^3):
///
///     J_smooth = 1/(2(n-1)) * sum_d alpha_d / dt^(2d) * sum_k |D_d x_k|^2
///              = 1/(2(n-1)) * tr(Q^T A Q + 2 Q^T B + c)
///
/// with `A = sum_d w_d K_d^T K_d`, `B = sum_d w_d K_d^T e_d q_0^T`, `c = sum_d w_d |e_d|^2
/// |q_0|^2`, `w_d = alpha_d / dt^(2d)`, where `D_d = [e_d | K_d]` splits the difference
/// matrix into its q_0 column and the rest. Without `start_velocity` only differences inside
/// `x_0..x_n` are used: the start's velocity and acceleration are not constrained, so a plan
/// may begin at any speed whatever the vehicle is doing. With it, a fixed ghost point
/// `x_(-1) = q_0 - v_0 dt` (v_0 the vehicle's velocity) precedes q_0 and the differences run
/// over `x_(-1)..x_n`: the plan's first steps are charged for leaving the current velocity
/// (acceleration and jerk at the start). A and the fixed columns change accordingly; B and c
/// then depend on q_0 and v_0.
///
/// Thread-safety: immutable after construction; `evaluate` is const and re-entrant.

#include <array>

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace cinepilot::planning {

class SmoothnessCost {
 public:
  /// @param n number of free waypoints, >= 3
  /// @param dt_s waypoint spacing [s], > 0
  /// @param alpha weights alpha_1..alpha_3 of the velocity, acceleration and jerk terms, >= 0
  /// @param start_velocity use the ghost point x_(-1) = q_0 - v_0 dt (see above)
  /// @throws std::invalid_argument on n < 3, dt_s <= 0 or a negative / non-finite weight.
  SmoothnessCost(int n, double dt_s, const std::array<double, 3>& alpha,
                 bool start_velocity = false);

  int size() const { return n_; }
  double dt() const { return dt_s_; }
  const std::array<double, 3>& alpha() const { return alpha_; }
  bool startVelocity() const { return start_velocity_; }

  /// The n x n symmetric banded matrix `A` (bandwidth 3) of the quadratic form above, without
  /// the 1/(n-1) factor. The Hessian of J_smooth is `A / (n-1)`.
  const Eigen::SparseMatrix<double>& matrixA() const { return a_; }

  /// The n x 3 linear term `B` for a start `q0` and start velocity `v0` (v0 is used only with
  /// start_velocity; non-zero only in the first three rows).
  Eigen::MatrixX3d linearTerm(const Eigen::Vector3d& q0,
                              const Eigen::Vector3d& v0 = Eigen::Vector3d::Zero()) const;

  /// The constant `c` for a start `q0` and start velocity `v0`.
  double constantTerm(const Eigen::Vector3d& q0,
                      const Eigen::Vector3d& v0 = Eigen::Vector3d::Zero()) const;

  /// J_smooth(Q) by direct finite differences, O(n).
  /// @param gradient if not null, receives dJ/dQ (n x 3) = (A Q + B) / (n-1); resized if needed.
  /// @param v0 start velocity [m/s] (used only with start_velocity)
  /// @pre Q has n rows.
  double evaluate(const Eigen::MatrixX3d& Q, const Eigen::Vector3d& q0,
                  Eigen::MatrixX3d* gradient = nullptr,
                  const Eigen::Vector3d& v0 = Eigen::Vector3d::Zero()) const;

 private:
  // x_m for a fixed index m (0: q0, -1: the ghost point q0 - v0 dt).
  Eigen::Vector3d fixedPoint(int m, const Eigen::Vector3d& q0, const Eigen::Vector3d& v0) const;
  // The part of difference row (d, k) that involves fixed points only.
  Eigen::Vector3d fixedPart(int d, int k, const Eigen::Vector3d& q0,
                            const Eigen::Vector3d& v0) const;

  int n_;
  double dt_s_;
  std::array<double, 3> alpha_;
  bool start_velocity_ = false;
  int first_k_ = 0;          // first difference index: -1 with the ghost point x_(-1), else 0
  std::array<double, 3> w_;  // alpha_d / dt^(2d)
  Eigen::SparseMatrix<double> a_;
};

}  // namespace cinepilot::planning
