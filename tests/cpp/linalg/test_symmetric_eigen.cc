// C++ tests of linalg/symmetric_eigen.h: for every compiled size, the out-of-line
// decomposition against Eigen's SelfAdjointEigenSolver run here, inline (bit for bit: the
// library's results must not move when a file switches to it), and against the definition
// (A V = V diag(values), V orthonormal, values ascending) on random, rank-deficient and
// repeated-eigenvalue matrices. Prints "N passed, N failed".
#include <Eigen/Eigenvalues>
#include <cstdio>
#include <random>

#include "harness.h"
#include "linalg/symmetric_eigen.h"

namespace {
using sospnp::detail::symmetric_eigen;
using sospnp::detail::symmetric_eigenvalues;

template <int N>
Eigen::Matrix<double, N, N> random_symmetric(std::mt19937& rng, int kind) {
  std::normal_distribution<double> g;
  Eigen::Matrix<double, N, N> A;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) A(i, j) = g(rng);
  if (kind == 0) return (A + A.transpose()).eval();  // generic, indefinite
  Eigen::Matrix<double, N, N> Q = Eigen::HouseholderQR<Eigen::Matrix<double, N, N>>(A).householderQ();
  Eigen::Matrix<double, N, 1> d;
  for (int i = 0; i < N; ++i) d[i] = kind == 1 ? (i < N / 2 ? 0.0 : g(rng)) : (i < 2 ? 3.0 : -1.0);
  return (Q * d.asDiagonal() * Q.transpose()).eval();  // 1: rank-deficient PSD-ish; 2: repeated
}

template <int N>
void test_size(std::mt19937& rng) {
  int identical = 0, cases = 0;
  double worst_residual = 0, worst_orth = 0;
  bool ascending = true;
  for (int rep = 0; rep < 30; ++rep) {
    const Eigen::Matrix<double, N, N> A = random_symmetric<N>(rng, rep % 3);
    const auto es = symmetric_eigen<N>(A);
    const auto ev = symmetric_eigenvalues<N>(A);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> ref(A);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> ref_values(A, Eigen::EigenvaluesOnly);
    ++cases;
    identical +=
        es.values == ref.eigenvalues() && es.vectors == ref.eigenvectors() && ev == ref_values.eigenvalues();
    const double scale = std::max(A.norm(), 1.0);
    worst_residual =
        std::max(worst_residual, (A * es.vectors - es.vectors * es.values.asDiagonal()).norm() / scale);
    worst_orth = std::max(
        worst_orth, (es.vectors.transpose() * es.vectors - Eigen::Matrix<double, N, N>::Identity()).norm());
    for (int k = 1; k < N; ++k) ascending = ascending && es.values[k - 1] <= es.values[k];
  }
#ifndef __FMA__  // with FMA contraction (-march=native) the two copies may round differently
  CHECK(identical == cases, "N=%d: %d of %d bit-identical to the inline solver", N, identical, cases);
#endif
  CHECK(worst_residual < 1e-13, "N=%d: |A V - V D| / |A| = %.2e", N, worst_residual);
  CHECK(worst_orth < 1e-13, "N=%d: |V^T V - I| = %.2e", N, worst_orth);
  CHECK(ascending, "N=%d: eigenvalues ascending", N);
  std::printf("N=%2d: %d/%d identical, residual %.1e, orthogonality %.1e\n", N, identical, cases,
              worst_residual, worst_orth);
}
}  // namespace

int main() {
  std::mt19937 rng(11);
  test_size<2>(rng);
  test_size<3>(rng);
  test_size<4>(rng);
  test_size<6>(rng);
  test_size<10>(rng);
  test_size<15>(rng);
  std::printf("%d passed, %d failed\n", sospnp_test::g_pass, sospnp_test::g_fail);
  return sospnp_test::g_fail ? 1 : 0;
}
