#pragma once
// Private: a CHOLMOD Cholesky factor of a symmetric positive definite sparse matrix, solved
// for n x 3 right-hand sides with re-used workspace (no allocation after the first solve).

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cholmod.h>

namespace cinepilot::planning::detail {

class CholmodSolver {
 public:
  /// Factors `m` (symmetric; only its lower triangle is read).
  /// @throws std::runtime_error if CHOLMOD fails or `m` is not positive definite.
  explicit CholmodSolver(const Eigen::SparseMatrix<double>& m);
  ~CholmodSolver();
  CholmodSolver(const CholmodSolver&) = delete;
  CholmodSolver& operator=(const CholmodSolver&) = delete;

  int size() const { return n_; }

  /// x = M^-1 b for the three columns at once. @return false if CHOLMOD failed.
  bool solve(const Eigen::MatrixX3d& b, Eigen::MatrixX3d* x);

 private:
  int n_ = 0;
  cholmod_common common_{};
  cholmod_factor* factor_ = nullptr;
  cholmod_dense* x_ = nullptr;
  cholmod_dense* y_ = nullptr;
  cholmod_dense* e_ = nullptr;
  Eigen::MatrixX3d rhs_;  // contiguous column-major copy handed to CHOLMOD
};

}  // namespace cinepilot::planning::detail
