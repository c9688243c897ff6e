#include "linalg/symmetric_eigen.h"

#include <Eigen/Eigenvalues>

namespace sospnp::detail {

template <int N>
SymmetricEigen<N> symmetric_eigen(const Eigen::Matrix<double, N, N>& A) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> es(A);
  return {es.eigenvalues(), es.eigenvectors()};
}

template <int N>
Eigen::Matrix<double, N, 1> symmetric_eigenvalues(const Eigen::Matrix<double, N, N>& A) {
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>>(A, Eigen::EigenvaluesOnly).eigenvalues();
}

SOSPNP_SYMMETRIC_EIGEN_INSTANCES()

}  // namespace sospnp::detail
