#include "cholmod_solver.hpp"

#include <stdexcept>

#include <cholmod.h>

namespace cinepilot::planning::detail {

CholmodSolver::CholmodSolver(const Eigen::SparseMatrix<double>& m)
    : n_(static_cast<int>(m.rows())) {
  cholmod_common common{};
  cholmod_start(&common);
  common.print = 0;
  common.error_handler = nullptr;
  // M is banded (bandwidth 3): the natural ordering has no fill beyond the band.
  common.nmethods = 1;
  common.method[0].ordering = CHOLMOD_NATURAL;
  common.postorder = 0;
  common.supernodal = CHOLMOD_SIMPLICIAL;
  common.final_ll = 1;  // L L^T rather than L D L^T
  // Lower triangle in compressed-column form, as CHOLMOD's "stype = -1" expects.
  Eigen::SparseMatrix<double> lower = m.triangularView<Eigen::Lower>();
  lower.makeCompressed();
  cholmod_sparse* a = cholmod_allocate_sparse(n_, n_, lower.nonZeros(), 1, 1, -1, CHOLMOD_REAL,
                                              &common);
  if (a == nullptr) {
    cholmod_finish(&common);
    throw std::runtime_error("CHOLMOD: allocation failed");
  }
  std::copy(lower.outerIndexPtr(), lower.outerIndexPtr() + n_ + 1, static_cast<int*>(a->p));
  std::copy(lower.innerIndexPtr(), lower.innerIndexPtr() + lower.nonZeros(),
            static_cast<int*>(a->i));
  std::copy(lower.valuePtr(), lower.valuePtr() + lower.nonZeros(), static_cast<double*>(a->x));
  cholmod_factor* factor = cholmod_analyze(a, &common);
  bool ok = factor != nullptr && cholmod_factorize(a, factor, &common) &&
            common.status == CHOLMOD_OK && factor->minor == static_cast<size_t>(n_);
  cholmod_free_sparse(&a, &common);
  if (ok) {
    const int* perm = static_cast<const int*>(factor->Perm);
    perm_.assign(perm, perm + n_);
    // L as a sparse matrix (the factor is consumed by the conversion).
    cholmod_sparse* l = cholmod_factor_to_sparse(factor, &common);
    ok = l != nullptr;
    if (ok) {
      const int* lp = static_cast<const int*>(l->p);
      const int* li = static_cast<const int*>(l->i);
      const double* lx = static_cast<const double*>(l->x);
      std::vector<Eigen::Triplet<double>> triplets;
      triplets.reserve(static_cast<size_t>(lp[n_]));
      for (int col = 0; col < n_; ++col)
        for (int k = lp[col]; k < lp[col + 1]; ++k) triplets.emplace_back(li[k], col, lx[k]);
      l_.resize(n_, n_);
      l_.setFromTriplets(triplets.begin(), triplets.end());
      l_.makeCompressed();
      lt_ = l_.transpose();
      lt_.makeCompressed();
      cholmod_free_sparse(&l, &common);
    }
  }
  if (factor != nullptr) cholmod_free_factor(&factor, &common);
  cholmod_finish(&common);
  if (!ok) throw std::runtime_error("CHOLMOD: factorization failed (matrix not positive definite?)");
  work_.resize(n_, 3);
}

CholmodSolver::~CholmodSolver() = default;

bool CholmodSolver::solve(const Eigen::MatrixX3d& b, Eigen::MatrixX3d* x) {
  if (b.rows() != n_) return false;
  // M = P^T L L^T P with (P v)_k = v_perm[k]:  x = P^T L^-T L^-1 P b.
  for (int k = 0; k < n_; ++k) work_.row(k) = b.row(perm_[k]);
  l_.triangularView<Eigen::Lower>().solveInPlace(work_);
  lt_.triangularView<Eigen::Upper>().solveInPlace(work_);
  x->resize(n_, 3);
  for (int k = 0; k < n_; ++k) x->row(perm_[k]) = work_.row(k);
  return work_.allFinite();
}

}  // namespace cinepilot::planning::detail
