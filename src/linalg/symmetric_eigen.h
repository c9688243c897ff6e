// Eigen-decomposition of small fixed-size symmetric matrices: A = V diag(values) V^T, the values
// ascending (Eigen's SelfAdjointEigenSolver, which reads the lower triangle of A).
//
// Each size the library uses is compiled once, in linalg/symmetric_eigen.cc: every other file
// calls these instead of instantiating SelfAdjointEigenSolver itself (each instantiation costs
// 2-3 s of compile time, twice that in a file with many others). The results are the solver's,
// bit for bit. The sizes: below (another size fails to link: add it to the list).
#pragma once

#include <Eigen/Core>

namespace sospnp::detail {

template <int N>
struct SymmetricEigen {
  Eigen::Matrix<double, N, 1> values;   // ascending
  Eigen::Matrix<double, N, N> vectors;  // column k: the unit eigenvector of values[k]
};

template <int N>
SymmetricEigen<N> symmetric_eigen(const Eigen::Matrix<double, N, N>& A);

// The eigenvalues only (cheaper: no eigenvectors are accumulated).
template <int N>
Eigen::Matrix<double, N, 1> symmetric_eigenvalues(const Eigen::Matrix<double, N, N>& A);

// The sizes compiled, each only in the form the library calls (an unused instantiation is compile
// time spent for nothing): eigenvectors 2, 3, 4, 6; eigenvalues only 2, 3, 4, 10, 15.
#define SOSPNP_SYMMETRIC_EIGEN(EXTERN, N) \
  EXTERN template SymmetricEigen<N> symmetric_eigen<N>(const Eigen::Matrix<double, N, N>&);
#define SOSPNP_SYMMETRIC_EIGENVALUES(EXTERN, N) \
  EXTERN template Eigen::Matrix<double, N, 1> symmetric_eigenvalues<N>(const Eigen::Matrix<double, N, N>&);
#define SOSPNP_SYMMETRIC_EIGEN_INSTANCES(EXTERN) \
  SOSPNP_SYMMETRIC_EIGEN(EXTERN, 2)              \
  SOSPNP_SYMMETRIC_EIGEN(EXTERN, 3)              \
  SOSPNP_SYMMETRIC_EIGEN(EXTERN, 4)              \
  SOSPNP_SYMMETRIC_EIGEN(EXTERN, 6)              \
  SOSPNP_SYMMETRIC_EIGENVALUES(EXTERN, 2)        \
  SOSPNP_SYMMETRIC_EIGENVALUES(EXTERN, 3)        \
  SOSPNP_SYMMETRIC_EIGENVALUES(EXTERN, 4)        \
  SOSPNP_SYMMETRIC_EIGENVALUES(EXTERN, 10)       \
  SOSPNP_SYMMETRIC_EIGENVALUES(EXTERN, 15)
SOSPNP_SYMMETRIC_EIGEN_INSTANCES(extern)

}  // namespace sospnp::detail
