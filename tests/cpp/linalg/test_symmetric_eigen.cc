// C++ tests of linalg/symmetric_eigen.h: for every compiled size, the decomposition against its
// definition (A V = V diag(values), V orthonormal, values ascending, eigenvalues-only equal to
// the full decomposition's; for N = 10, 15, compiled eigenvalues-only, the trace and the
// Frobenius norm) on random, rank-deficient and repeated-eigenvalue matrices; for
// N = 4 also against Eigen's SelfAdjointEigenSolver run here, inline (bit for bit: the library's
// results must not move when a file switches to it). The inline solver is instantiated for one
// size only: each instantiation costs seconds of compile time, a minute under the sanitizers.
// Prints "N passed, N failed".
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
  A = (A + A.transpose()).eval();
  if (kind == 0) return A;  // generic, indefinite
  // A random orthogonal Q (Gram-Schmidt on A's columns), and chosen eigenvalues.
  Eigen::Matrix<double, N, N> Q = A;
  for (int j = 0; j < N; ++j) {
    for (int k = 0; k < j; ++k) Q.col(j) -= Q.col(k).dot(Q.col(j)) * Q.col(k);
    Q.col(j).normalize();
  }
  Eigen::Matrix<double, N, 1> d;
  for (int i = 0; i < N; ++i) d[i] = kind == 1 ? (i < N / 2 ? 0.0 : g(rng)) : (i < 2 ? 3.0 : -1.0);
  return (Q * d.asDiagonal() * Q.transpose()).eval();  // 1: rank-deficient; 2: repeated values
}

// kValues: symmetric_eigenvalues<N> is compiled too (not for N = 6).
template <int N, bool kValues>
void test_size(std::mt19937& rng) {
  double worst_residual = 0, worst_orth = 0, worst_values = 0;
  bool ascending = true;
  for (int rep = 0; rep < 30; ++rep) {
    const Eigen::Matrix<double, N, N> A = random_symmetric<N>(rng, rep % 3);
    const auto es = symmetric_eigen<N>(A);
    const double scale = std::max(A.norm(), 1.0);
    if constexpr (kValues)
      worst_values =
          std::max(worst_values, (symmetric_eigenvalues<N>(A) - es.values).cwiseAbs().maxCoeff() / scale);
    worst_residual =
        std::max(worst_residual, (A * es.vectors - es.vectors * es.values.asDiagonal()).norm() / scale);
    worst_orth = std::max(
        worst_orth, (es.vectors.transpose() * es.vectors - Eigen::Matrix<double, N, N>::Identity()).norm());
    for (int k = 1; k < N; ++k) ascending = ascending && es.values[k - 1] <= es.values[k];
  }
  CHECK(worst_residual < 1e-13, "N=%d: |A V - V D| / |A| = %.2e", N, worst_residual);
  CHECK(worst_orth < 1e-13, "N=%d: |V^T V - I| = %.2e", N, worst_orth);
  CHECK(worst_values < 1e-13, "N=%d: eigenvalues only vs full: %.2e", N, worst_values);
  CHECK(ascending, "N=%d: eigenvalues ascending", N);
  std::printf("N=%2d: residual %.1e, orthogonality %.1e\n", N, worst_residual, worst_orth);
}

// Eigenvalues only: sum = trace, sum of squares = |A|_F^2, ascending, and the chosen spectrum
// of random_symmetric's kinds 1 and 2 recovered.
template <int N>
void test_values_only(std::mt19937& rng) {
  double worst_trace = 0, worst_frob = 0;
  bool ascending = true, repeated = true;
  for (int rep = 0; rep < 30; ++rep) {
    const Eigen::Matrix<double, N, N> A = random_symmetric<N>(rng, rep % 3);
    const auto ev = symmetric_eigenvalues<N>(A);
    const double scale = std::max(A.norm(), 1.0);
    worst_trace = std::max(worst_trace, std::abs(ev.sum() - A.trace()) / scale);
    worst_frob = std::max(worst_frob, std::abs(ev.squaredNorm() - A.squaredNorm()) / (scale * scale));
    for (int k = 1; k < N; ++k) ascending = ascending && ev[k - 1] <= ev[k];
    if (rep % 3 == 2)  // eigenvalues 3, 3, -1, ..., -1
      repeated = repeated && std::abs(ev[N - 1] - 3) < 1e-12 && std::abs(ev[N - 2] - 3) < 1e-12 &&
                 std::abs(ev[0] + 1) < 1e-12 && std::abs(ev[N - 3] + 1) < 1e-12;
  }
  CHECK(worst_trace < 1e-13, "N=%d: |sum - trace| / |A| = %.2e", N, worst_trace);
  CHECK(worst_frob < 1e-13, "N=%d: |sum of squares - |A|^2| = %.2e", N, worst_frob);
  CHECK(ascending, "N=%d: eigenvalues ascending", N);
  CHECK(repeated, "N=%d: the chosen spectrum recovered", N);
  std::printf("N=%2d (values only): trace %.1e, Frobenius %.1e\n", N, worst_trace, worst_frob);
}

// The out-of-line copy gives the inline solver's bits (N = 4: Algorithm 1's moment matrices).
void test_bits_of_the_inline_solver(std::mt19937& rng) {
  int identical = 0, cases = 0;
  for (int rep = 0; rep < 30; ++rep) {
    const Eigen::Matrix4d A = random_symmetric<4>(rng, rep % 3);
    const auto es = symmetric_eigen<4>(A);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> ref(A);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> ref_values(A, Eigen::EigenvaluesOnly);
    ++cases;
    identical += es.values == ref.eigenvalues() && es.vectors == ref.eigenvectors() &&
                 symmetric_eigenvalues<4>(A) == ref_values.eigenvalues();
  }
#ifndef __FMA__  // with FMA contraction (-march=native) the two copies may round differently
  CHECK(identical == cases, "%d of %d bit-identical to the inline solver", identical, cases);
#endif
  std::printf("N= 4: %d/%d bit-identical to the inline solver\n", identical, cases);
}
}  // namespace

int main() {
  std::mt19937 rng(11);
  test_size<2, true>(rng);
  test_size<3, true>(rng);
  test_size<4, true>(rng);
  test_size<6, false>(rng);
  test_values_only<10>(rng);
  test_values_only<15>(rng);
  test_bits_of_the_inline_solver(rng);
  std::printf("%d passed, %d failed\n", sospnp_test::g_pass, sospnp_test::g_fail);
  return sospnp_test::g_fail ? 1 : 0;
}
