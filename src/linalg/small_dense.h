// Small fixed-size dense linear algebra (N <= 15 or so) for the interior-point solvers of
// src/sos/ (sdp.h's SdpSolver, localized.cc's BlockSdp, face_certificate.cc): Cholesky
// factors, triangular inverses and solves, products, congruences, and the longest step that
// keeps a positive definite matrix PSD (Householder tridiagonalisation, then a Laguerre /
// Sturm-sequence lower bound on the smallest eigenvalue).
//
// Why not Eigen's kernels: at these sizes Eigen's generic code (blocked GEMM, triangular solves,
// Tridiagonalization) costs far more than the arithmetic, so each operation is a short fixed-size
// loop over contiguous columns (column-major storage), which the compiler vectorises with plain
// SSE2. All sizes are template parameters: no heap allocation.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace sospnp::detail {

namespace small {

template <int N>
using Mat = Eigen::Matrix<double, N, N>;
template <int N>
using Vec = Eigen::Matrix<double, N, 1>;

// Notes on the loops: inner loops run over whole columns with fixed trip counts (zeros stand
// in for the triangular structure), so they vectorise and never read a vector that was just
// written element by element (which would stall store-to-load forwarding).

// masks()[j][i] = 1 if i > j else 0; ident()[j] = e_j.
template <int N>
struct Masks {
  alignas(16) double below[N][N];
  alignas(16) double ident[N][N];
  Masks() {
    for (int j = 0; j < N; ++j)
      for (int i = 0; i < N; ++i) {
        below[j][i] = i > j ? 1.0 : 0.0;
        ident[j][i] = i == j ? 1.0 : 0.0;
      }
  }
};
template <int N>
inline const Masks<N>& masks() {
  static const Masks<N> m;
  return m;
}

// A Cholesky factor A = L L^T kept as its strictly lower part (zeros elsewhere) and diagonal.
template <int N>
struct Chol {
  Mat<N> Ls;       // strictly lower triangle of L
  double dg[N];    // diag(L)
  double dinv[N];  // 1 / diag(L)
};

// Left-looking Cholesky from the lower triangle of A. False if A is not (numerically) PD.
template <int N>
inline bool cholesky(const Mat<N>& A, Chol<N>& f) {
  for (int j = 0; j < N; ++j) {
    double c[N];
    const double* aj = &A.coeff(0, j);
    // Rows from j on (the same start for every k, so stores and loads of c match).
    for (int i = j; i < N; ++i) c[i] = aj[i];
    for (int k = 0; k < j; ++k) {
      const double ljk = f.Ls(j, k);
      const double* lk = &f.Ls.coeff(0, k);
      for (int i = j; i < N; ++i) c[i] -= ljk * lk[i];
    }
    const double djj = c[j];
    if (!(djj > 0) || !std::isfinite(djj)) return false;
    const double ljj = std::sqrt(djj);
    const double inv = 1.0 / ljj;
    f.dg[j] = ljj;
    f.dinv[j] = inv;
    double* lj = &f.Ls.coeffRef(0, j);
    for (int i = 0; i <= j; ++i) lj[i] = 0.0;
    for (int i = j + 1; i < N; ++i) lj[i] = c[i] * inv;
  }
  return true;
}

// Li = L^-1 (lower triangular, zeros above the diagonal), by right-looking substitution.
template <int N>
inline void lower_inverse(const Chol<N>& f, Mat<N>& Li) {
  const Masks<N>& mk = masks<N>();
  for (int j = 0; j < N; ++j) {
    double r[N];
    for (int i = 0; i < N; ++i) r[i] = mk.ident[j][i];
    for (int k = j; k < N; ++k) {
      const double t = r[k] * f.dinv[k];
      const double* lk = &f.Ls.coeff(0, k);
      for (int i = 0; i < N; ++i) r[i] -= t * lk[i];
    }
    double* x = &Li.coeffRef(0, j);
    for (int i = 0; i < N; ++i) x[i] = r[i] * f.dinv[i];
  }
}

// Z^-1 = Li^T Li for Z = L L^T, Li = L^-1 (exactly symmetric result).
template <int N>
inline void inverse_from_linv(const Mat<N>& Li, Mat<N>& Zi) {
  for (int j = 0; j < N; ++j) {
    const double* cj = &Li.coeff(0, j);
    for (int i = 0; i <= j; ++i) {
      const double* ci = &Li.coeff(0, i);
      double s = 0;
      for (int k = 0; k < N; ++k) s += ci[k] * cj[k];
      Zi(i, j) = s;
      Zi(j, i) = s;
    }
  }
}

// C = A B (all N x N, column-major): column j of C is sum_k B(k, j) A(:, k).
template <int N>
inline void mul(const Mat<N>& A, const Mat<N>& B, Mat<N>& C) {
  for (int j = 0; j < N; ++j) {
    double c[N];
    for (int i = 0; i < N; ++i) c[i] = 0.0;
    for (int k = 0; k < N; ++k) {
      const double bkj = B(k, j);
      const double* ak = &A.coeff(0, k);
      for (int i = 0; i < N; ++i) c[i] += bkj * ak[i];
    }
    double* cj = &C.coeffRef(0, j);
    for (int i = 0; i < N; ++i) cj[i] = c[i];
  }
}

// T = Li D Li^T for lower triangular Li and symmetric D, symmetrised.
template <int N>
inline void congruence(const Mat<N>& Li, const Mat<N>& D, Mat<N>& T) {
  Mat<N> P;
  mul<N>(Li, D, P);
  Mat<N> U;  // U = P Li^T: column j is sum_{k <= j} Li(j, k) P(:, k)
  for (int j = 0; j < N; ++j) {
    double tj[N];
    for (int i = 0; i < N; ++i) tj[i] = 0.0;
    for (int k = 0; k <= j; ++k) {
      const double ljk = Li(j, k);
      const double* pk = &P.coeff(0, k);
      for (int i = 0; i < N; ++i) tj[i] += ljk * pk[i];
    }
    double* out = &U.coeffRef(0, j);
    for (int i = 0; i < N; ++i) out[i] = tj[i];
  }
  for (int j = 0; j < N; ++j)
    for (int i = 0; i < N; ++i) T(i, j) = 0.5 * (U(i, j) + U(j, i));
}

// Householder reduction of a symmetric matrix (full storage, destroyed) to tridiagonal form:
// diagonal d, squared sub-diagonal e2 (e2[N-1] = 0).
template <int N>
inline void tridiagonalize(Mat<N>& A, double* d, double* e2) {
  const Masks<N>& mk = masks<N>();
  for (int k = 0; k + 2 < N; ++k) {
    const double* ak = &A.coeff(0, k);
    d[k] = ak[k];
    const double x0 = ak[k + 1];
    double tail = 0;
    for (int i = k + 2; i < N; ++i) tail += ak[i] * ak[i];
    if (tail == 0.0) {
      e2[k] = x0 * x0;
      continue;
    }
    const double norm2 = tail + x0 * x0;
    const double norm = std::sqrt(norm2);
    const double alpha = x0 >= 0 ? -norm : norm;
    e2[k] = norm2;
    // v = x - alpha e_{k+1} on rows > k, zero elsewhere
    double v[N], p[N];
    const double* m = mk.below[k];
    const double* id = mk.ident[k + 1];
    for (int i = 0; i < N; ++i) v[i] = ak[i] * m[i] - alpha * id[i];
    const double v0 = x0 - alpha;
    const double beta = 2.0 / (tail + v0 * v0);
    for (int i = 0; i < N; ++i) p[i] = 0.0;
    for (int j = k + 1; j < N; ++j) {
      const double vj = v[j];
      const double* aj = &A.coeff(0, j);
      for (int i = 0; i < N; ++i) p[i] += aj[i] * vj;
    }
    double pv = 0;
    for (int i = 0; i < N; ++i) {
      p[i] *= beta * m[i];
      pv += p[i] * v[i];
    }
    const double kk = 0.5 * beta * pv;
    for (int i = 0; i < N; ++i) p[i] -= kk * v[i];  // p is now w
    for (int j = k + 1; j < N; ++j) {
      const double vj = v[j], wj = p[j];
      double* aj = &A.coeffRef(0, j);
      for (int i = 0; i < N; ++i) aj[i] -= v[i] * wj + p[i] * vj;
    }
  }
  if (N >= 2) {
    d[N - 2] = A(N - 2, N - 2);
    e2[N - 2] = A(N - 1, N - 2) * A(N - 1, N - 2);
  }
  d[N - 1] = A(N - 1, N - 1);
  e2[N - 1] = 0.0;
}

// Number of eigenvalues of the tridiagonal (d, e2) below x (Sturm sequence).
template <int N>
inline int count_below(const double* d, const double* e2, double x) {
  int c = 0;
  double q = 1.0;
  for (int i = 0; i < N; ++i) {
    q = d[i] - x - (i > 0 ? e2[i - 1] / q : 0.0);
    if (q == 0.0) q = -1e-300;
    if (q < 0) ++c;
  }
  return c;
}

// A lower bound a <= lambda_min of the tridiagonal (d, e2), within a relative 1e-9 or so;
// or hi itself once hi <= lambda_min is proven. Laguerre's iteration on det(T - x I) started left of the
// spectrum (Gershgorin) increases monotonically towards lambda_min (all roots are real); the
// result is checked with a Sturm count and, should rounding have defeated it, bisection on
// Sturm counts (the classical method) takes over.
template <int N>
inline double lambda_min_lower_bound(const double* d, const double* e2, double hi) {
  double lo = 0, scale = 0;
  for (int i = 0; i < N; ++i) {
    const double r = (i > 0 ? std::sqrt(e2[i - 1]) : 0.0) + (i < N - 1 ? std::sqrt(e2[i]) : 0.0);
    lo = std::min(lo, d[i] - r);
    scale = std::max(scale, std::abs(d[i]) + r);
  }
  if (!(scale > 0) || !std::isfinite(scale)) return std::min(lo, hi);
  // Scaled copy: eigenvalues in [-1, 1], so the three-term recurrences cannot overflow.
  const double is = 1.0 / scale;
  double ds[N], es[N];
  for (int i = 0; i < N; ++i) {
    ds[i] = d[i] * is;
    es[i] = e2[i] * is * is;
  }
  double x = lo * is - 1e-12;  // strictly left of the spectrum
  for (int it = 0; it < 60; ++it) {
    // p_i = det of the leading i x i block of (T - x I), with first and second derivatives.
    double p0 = 1, p1 = ds[0] - x, dp0 = 0, dp1 = -1, ddp0 = 0, ddp1 = 0;
    for (int i = 1; i < N; ++i) {
      const double c = ds[i] - x, e = es[i - 1];
      const double p2 = c * p1 - e * p0;
      const double dp2 = c * dp1 - e * dp0 - p1;
      const double ddp2 = c * ddp1 - e * ddp0 - 2.0 * dp1;
      p0 = p1;
      p1 = p2;
      dp0 = dp1;
      dp1 = dp2;
      ddp0 = ddp1;
      ddp1 = ddp2;
    }
    if (!(p1 > 0)) break;       // on (or, by rounding, past) the smallest root
    const double g = dp1 / p1;  // < 0 left of the spectrum
    const double h = g * g - ddp1 / p1;
    const double disc = std::max(0.0, (N - 1) * (N * h - g * g));
    const double step = N / (std::sqrt(disc) - g);
    if (!(step > 0) || !std::isfinite(step)) break;
    const double xn = x + step;
    if (xn * scale >= hi) {  // lambda_min > hi (exact arithmetic): check with Sturm
      if (count_below<N>(d, e2, hi) == 0) return hi;
      break;
    }
    x = xn;
    if (step <= 1e-12 * std::abs(x)) break;
  }
  double a = (x - 1e-10 * std::abs(x)) * scale;
  if (a >= lo && a < hi && count_below<N>(d, e2, a) == 0) return a;
  // Fallback: bisection on Sturm counts in [lo, hi).
  if (count_below<N>(d, e2, hi) == 0) return hi;
  a = lo;
  double b = hi;
  for (int k = 0; k < 200 && (b - a) > 1e-9 * std::abs(b); ++k) {
    const double m = 0.5 * (a + b);
    if (count_below<N>(d, e2, m) > 0)
      b = m;
    else
      a = m;
  }
  return a;
}

// Largest alpha (capped at `cap`) with Z + alpha dZ PSD, where Li = L^-1 for Z = L L^T:
// alpha = -1 / lambda_min(Li dZ Li^T). Returns a safe (slightly short) step.
template <int N>
inline double max_step_linv(const Mat<N>& Li, const Mat<N>& dZ, double cap) {
  Mat<N> T;
  congruence<N>(Li, dZ, T);
  double d[N], e2[N];
  tridiagonalize<N>(T, d, e2);
  const double hi = -1.0 / cap;  // alpha >= cap  <=>  lambda_min >= -1/cap
  const double a = lambda_min_lower_bound<N>(d, e2, hi);
  return a >= hi ? cap : -1.0 / a;
}

// x = (L L^T)^-1 b; Lt = L^T with its strictly upper part (zeros elsewhere) precomputed.
template <int N>
inline void solve_llt(const Chol<N>& f, const Mat<N>& Ut, const Vec<N>& b, Vec<N>& x) {
  double r[N];
  for (int i = 0; i < N; ++i) r[i] = b[i];
  for (int k = 0; k < N; ++k) {  // L z = b
    const double t = r[k] * f.dinv[k];
    const double* lk = &f.Ls.coeff(0, k);
    for (int i = 0; i < N; ++i) r[i] -= t * lk[i];
  }
  for (int i = 0; i < N; ++i) r[i] *= f.dinv[i];
  for (int k = N - 1; k >= 0; --k) {  // L^T x = z
    const double t = r[k] * f.dinv[k];
    const double* uk = &Ut.coeff(0, k);
    for (int i = 0; i < N; ++i) r[i] -= t * uk[i];
  }
  for (int i = 0; i < N; ++i) x[i] = r[i] * f.dinv[i];
}

}  // namespace small

// Largest alpha (capped at `cap`) with Z + alpha dZ PSD, Z = L L^T positive definite:
// alpha = -1 / lambda_min(L^-1 dZ L^-T), from a Householder tridiagonalisation and a
// Laguerre / Sturm-sequence bound on its smallest eigenvalue. Returns a safe (slightly
// short) step.
template <int N>
double max_step_psd(const Eigen::LLT<Eigen::Matrix<double, N, N>>& chol,
                    const Eigen::Matrix<double, N, N>& dZ, double cap) {
  using Mat = Eigen::Matrix<double, N, N>;
  const Mat L = chol.matrixL();
  small::Chol<N> f;
  for (int j = 0; j < N; ++j) {
    for (int i = 0; i < N; ++i) f.Ls(i, j) = i > j ? L(i, j) : 0.0;
    f.dg[j] = L(j, j);
    f.dinv[j] = 1.0 / L(j, j);
  }
  Mat Li;
  small::lower_inverse<N>(f, Li);
  return small::max_step_linv<N>(Li, dZ, cap);
}

}  // namespace sospnp::detail
