// Eigen-decomposition of small fixed-size symmetric matrices: A = V diag(values) V^T, the values
// ascending (Eigen's SelfAdjointEigenSolver, which reads the lower triangle of A).
//
// Each size the library uses is compiled once, in linalg/symmetric_eigen.cc: every other file
// calls these instead of instantiating SelfAdjointEigenSolver itself (each instantiation costs
// 2-3 s of compile time, twice that in a file with many others). The results are the solver's,
// bit for bit. Sizes: 2, 3, 4, 6, 10, 15 (another size fails to link: add it to the .cc).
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

#define SOSPNP_SYMMETRIC_EIGEN_INSTANCE(EXTERN, N)                                          \
  EXTERN template SymmetricEigen<N> symmetric_eigen<N>(const Eigen::Matrix<double, N, N>&); \
  EXTERN template Eigen::Matrix<double, N, 1> symmetric_eigenvalues<N>(const Eigen::Matrix<double, N, N>&);
#define SOSPNP_SYMMETRIC_EIGEN_INSTANCES(EXTERN) \
  SOSPNP_SYMMETRIC_EIGEN_INSTANCE(EXTERN, 2)     \
  SOSPNP_SYMMETRIC_EIGEN_INSTANCE(EXTERN, 3)     \
  SOSPNP_SYMMETRIC_EIGEN_INSTANCE(EXTERN, 4)     \
  SOSPNP_SYMMETRIC_EIGEN_INSTANCE(EXTERN, 6)     \
  SOSPNP_SYMMETRIC_EIGEN_INSTANCE(EXTERN, 10)    \
  SOSPNP_SYMMETRIC_EIGEN_INSTANCE(EXTERN, 15)
SOSPNP_SYMMETRIC_EIGEN_INSTANCES(extern)

}  // namespace sospnp::detail
