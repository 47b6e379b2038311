#include "cholmod_solver.hpp"

#include <cstring>
#include <stdexcept>
#include <vector>

namespace cinepilot::planning::detail {

CholmodSolver::CholmodSolver(const Eigen::SparseMatrix<double>& m) : n_(static_cast<int>(m.rows())) {
  cholmod_start(&common_);
  common_.print = 0;
  common_.error_handler = nullptr;
  // Lower triangle in compressed-column form, as CHOLMOD's "stype = -1" expects.
  Eigen::SparseMatrix<double> lower = m.triangularView<Eigen::Lower>();
  lower.makeCompressed();
  cholmod_sparse* a = cholmod_allocate_sparse(n_, n_, lower.nonZeros(), 1, 1, -1, CHOLMOD_REAL,
                                              &common_);
  if (a == nullptr) {
    cholmod_finish(&common_);
    throw std::runtime_error("CHOLMOD: allocation failed");
  }
  std::memcpy(a->p, lower.outerIndexPtr(), sizeof(int) * (n_ + 1));
  std::memcpy(a->i, lower.innerIndexPtr(), sizeof(int) * lower.nonZeros());
  std::memcpy(a->x, lower.valuePtr(), sizeof(double) * lower.nonZeros());
  factor_ = cholmod_analyze(a, &common_);
  const bool ok = factor_ != nullptr && cholmod_factorize(a, factor_, &common_) &&
                  common_.status == CHOLMOD_OK && factor_->minor == static_cast<size_t>(n_);
  cholmod_free_sparse(&a, &common_);
  if (!ok) {
    if (factor_ != nullptr) cholmod_free_factor(&factor_, &common_);
    cholmod_finish(&common_);
    throw std::runtime_error("CHOLMOD: factorization failed (matrix not positive definite?)");
  }
  rhs_.resize(n_, 3);
}

CholmodSolver::~CholmodSolver() {
  cholmod_free_dense(&x_, &common_);
  cholmod_free_dense(&y_, &common_);
  cholmod_free_dense(&e_, &common_);
  cholmod_free_factor(&factor_, &common_);
  cholmod_finish(&common_);
}

bool CholmodSolver::solve(const Eigen::MatrixX3d& b, Eigen::MatrixX3d* x) {
  rhs_ = b;
  cholmod_dense rhs{};
  rhs.nrow = n_;
  rhs.ncol = 3;
  rhs.nzmax = static_cast<size_t>(n_) * 3;
  rhs.d = n_;
  rhs.x = rhs_.data();
  rhs.z = nullptr;
  rhs.xtype = CHOLMOD_REAL;
  rhs.dtype = CHOLMOD_DOUBLE;
  if (!cholmod_solve2(CHOLMOD_A, factor_, &rhs, nullptr, &x_, nullptr, &y_, &e_, &common_))
    return false;
  x->resize(n_, 3);
  const auto* src = static_cast<const double*>(x_->x);
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < n_; ++r) (*x)(r, c) = src[c * x_->d + r];
  return true;
}

}  // namespace cinepilot::planning::detail
