#pragma once
// Private: a CHOLMOD Cholesky factor of a symmetric positive definite sparse matrix, solved
// for n x 3 right-hand sides. CHOLMOD factors M = P^T L L^T P once; the per-iteration solves
// are two sparse triangular solves with that L over the three columns at once, in
// pre-allocated buffers (cholmod_solve2 allocates twice per call even with re-used
// workspace, and the solve sits in the planner's iteration loop).

#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>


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
  /// @pre b has size() rows. No heap allocation when x already has that size.
  bool solve(const Eigen::MatrixX3d& b, Eigen::MatrixX3d* x);

 private:
  int n_ = 0;
  Eigen::SparseMatrix<double> l_;   // CHOLMOD's L (lower, column-major)
  Eigen::SparseMatrix<double> lt_;  // L^T (upper, column-major)
  std::vector<int> perm_;           // CHOLMOD's fill-reducing permutation (identity here)
  Eigen::MatrixX3d work_;
};

}  // namespace cinepilot::planning::detail
