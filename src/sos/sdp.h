// A small dense primal-dual interior-point solver for the SDP pair
//
//   (D)  max  b^T y   s.t.  S = C - sum_i y_i A_i  is PSD         (N x N, M variables)
//   (P)  min  <C, X>  s.t.  <A_i, X> = b_i,  X PSD
//
// with sparse symmetric A_i (at most E upper-triangle entries each). Method: HKM search
// direction with Mehrotra's predictor-corrector (Helmberg-Rendl-Vanderbei-Wolkowicz 1996,
// Kojima-Shindoh-Hara 1997, Monteiro 1997; Mehrotra 1992), as in SDPT3 and CSDP.
// Assumes a strictly feasible dual start y0 (S(y0) positive definite) and a positive
// definite primal start X0; primal infeasibility is driven to zero, dual feasibility is kept
// exactly by recomputing S from y. All sizes are template parameters: no heap allocation.
//
// Performance notes: at these sizes (N <= 15, M <= 40) Eigen's generic kernels (blocked GEMM,
// triangular solves, Tridiagonalization) cost far more than the arithmetic, so the dense
// linear algebra below is written as short fixed-size loops over contiguous columns
// (column-major storage), which the compiler vectorises with plain SSE2.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <type_traits>

#include "sos/gram.h"
#include "sospnp/types.h"

namespace sospnp::detail {

enum class SdpStatus { kConverged, kMaxIterations, kNumericalError, kInfeasibleStart };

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

// T = Li D Li^T for lower triangular Li and symmetric D, symmetrised.
template <int N>
inline void congruence(const Mat<N>& Li, const Mat<N>& D, Mat<N>& T) {
  Mat<N> P;  // P = Li D: column c is sum_k D(k, c) Li(:, k)
  for (int c = 0; c < N; ++c) {
    double pc[N];
    for (int i = 0; i < N; ++i) pc[i] = 0.0;
    for (int k = 0; k < N; ++k) {
      const double dkc = D(k, c);
      const double* lk = &Li.coeff(0, k);
      for (int i = 0; i < N; ++i) pc[i] += dkc * lk[i];
    }
    double* out = &P.coeffRef(0, c);
    for (int i = 0; i < N; ++i) out[i] = pc[i];
  }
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

template <int N, int M, int E>
struct SdpProblem {
  using Mat = Eigen::Matrix<double, N, N>;
  Mat C;
  std::array<SparseSym<E>, M> A;
  Eigen::Matrix<double, M, 1> b;
  // Optional block-diagonal structure: C, every A_i and the starts block diagonal with the
  // blocks [block_start[k], block_start[k + 1]), k < n_blocks. The Schur complement is then
  // assembled block by block (the iterates keep the structure; off-block entries are zero).
  int n_blocks = 1;
  std::array<int, N + 1> block_start{};
};

template <int N, int M>
struct SdpSolution {
  Eigen::Matrix<double, N, N> X, S;
  Eigen::Matrix<double, M, 1> y;
  double primal_objective = 0, dual_objective = 0;
  double primal_infeasibility = 0;  // ||b - A(X)||
  int iterations = 0;
  SdpStatus status = SdpStatus::kMaxIterations;
  bool stopped_early = false;  // ended by the early-stop callback
};

// Optional early stop: called after each iteration with the current iterate; returning true
// ends the solve as converged (used to stop as soon as a rigorous certificate holds).
template <int N, int M>
struct NoEarlyStop {
  bool operator()(const SdpSolution<N, M>&) const { return false; }
};

template <int N, int M, int E>
class SdpSolver {
 public:
  using Mat = Eigen::Matrix<double, N, N>;
  using VecM = Eigen::Matrix<double, M, 1>;
  using MatM = Eigen::Matrix<double, M, M>;

  explicit SdpSolver(const SdpProblem<N, M, E>& p) : p_(p) {
    // Full (both triangles) entry lists: A_i = sum_k val * E_{row, col}.
    for (int i = 0; i < M; ++i) {
      const auto& a = p.A[i];
      int c = 0;
      for (int k = 0; k < a.count; ++k) {
        fr_[i][c] = static_cast<unsigned char>(a.row[k]);
        fc_[i][c] = static_cast<unsigned char>(a.col[k]);
        fv_[i][c] = a.val[k];
        ++c;
        if (a.row[k] != a.col[k]) {
          fr_[i][c] = static_cast<unsigned char>(a.col[k]);
          fc_[i][c] = static_cast<unsigned char>(a.row[k]);
          fv_[i][c] = a.val[k];
          ++c;
        }
      }
      nf_[i] = c;
    }
    // Block-diagonal data (every entry inside one diagonal block): entries sorted by block,
    // and where each block's run starts. Otherwise the dense assembly below.
    bool blocks_ok = p.n_blocks > 1;
    for (int i = 0; i < M && blocks_ok; ++i)
      for (int e = 0; e < nf_[i]; ++e) {
        int k = 0;
        while (k < p.n_blocks && fr_[i][e] >= p.block_start[k + 1]) ++k;
        if (k == p.n_blocks || fc_[i][e] < p.block_start[k] || fc_[i][e] >= p.block_start[k + 1])
          blocks_ok = false;
      }
    if (blocks_ok) {
      nb_ = p.n_blocks;
      bs_ = p.block_start;
      for (int i = 0; i < M; ++i) {
        std::array<unsigned char, kF> r = fr_[i], c = fc_[i];
        std::array<double, kF> v = fv_[i];
        int out = 0;
        for (int k = 0; k < nb_; ++k) {
          be_[i][k] = static_cast<unsigned char>(out);
          for (int e = 0; e < nf_[i]; ++e)
            if (r[e] >= bs_[k] && r[e] < bs_[k + 1]) {
              fr_[i][out] = r[e];
              fc_[i][out] = c[e];
              fv_[i][out] = v[e];
              ++out;
            }
        }
        be_[i][nb_] = static_cast<unsigned char>(out);
      }
    }
    // Schur rows i with many entries are assembled through the dense matrix X A_i S.
    int rest = 0;
    for (int i = M - 1; i >= 0; --i) {
      rest += nf_[i];
      dense_row_[i] = 5 * nf_[i] * rest > nf_[i] * N * N + 3 * rest;
    }
  }

  Mat dual_slack(const VecM& y) const {
    Mat S = p_.C;
    for (int i = 0; i < M; ++i) add_scaled(S, i, -y[i]);
    return S;
  }

  template <class EarlyStop = NoEarlyStop<N, M>>
  SdpSolution<N, M> solve(const Mat& X0, const VecM& y0, const SdpOptions& opt,
                          EarlyStop&& early_stop = EarlyStop()) const {
    using F = std::remove_reference_t<EarlyStop>;
    if constexpr (std::is_same_v<std::remove_cv_t<F>, NoEarlyStop<N, M>>) {
      return solve_impl(X0, y0, opt, nullptr, nullptr);
    } else {
      StopFn call = [](void* f, const SdpSolution<N, M>& s) -> bool { return (*static_cast<F*>(f))(s); };
      return solve_impl(X0, y0, opt, call, const_cast<std::remove_cv_t<F>*>(std::addressof(early_stop)));
    }
  }

  // The interior-point loop. Defined below the class (not inline) and compiled once per size:
  // the sizes the library uses are instantiated in src/sos/sdp_instance_*.cc (extern template at
  // the end of this file); the early stop comes through a function pointer, so solves with and
  // without one share the code.
  using StopFn = bool (*)(void*, const SdpSolution<N, M>&);
  SdpSolution<N, M> solve_impl(const Mat& X0, const VecM& y0, const SdpOptions& opt, StopFn stop,
                               void* stop_context) const;

 private:
  static constexpr int kF = 2 * E;  // full entries per A_i, at most

  void add_scaled(Mat& S, int i, double s) const {
    for (int k = 0; k < nf_[i]; ++k) S(fr_[i][k], fc_[i][k]) += s * fv_[i][k];
  }
  // <A_i, Y> for each i (Y need not be symmetric).
  VecM apply(const Mat& Y) const {
    VecM r;
    for (int i = 0; i < M; ++i) {
      double acc = 0;
      for (int k = 0; k < nf_[i]; ++k) acc += fv_[i][k] * Y(fr_[i][k], fc_[i][k]);
      r[i] = acc;
    }
    return r;
  }
  // defined below the class
  void assemble_schur(const Mat& X, const Mat& Sinv, MatM& out) const;
  void assemble_schur_blocks(const Mat& X, const Mat& Sinv, MatM& out) const;
  void direction(const Mat& X, const Mat& Sinv, const small::Chol<M>& Lm, const MatM& Ut, const VecM& rhs,
                 const Mat* W, Mat& dX, VecM& dy, Mat& dS, Mat& P, double mu) const;

  const SdpProblem<N, M, E>& p_;
  std::array<std::array<unsigned char, kF>, M> fr_{}, fc_{};
  std::array<std::array<double, kF>, M> fv_{};
  std::array<int, M> nf_{};
  std::array<bool, M> dense_row_{};
  int nb_ = 1;                   // blocks (SdpProblem::n_blocks)
  std::array<int, N + 1> bs_{};  // block starts
  std::array<std::array<unsigned char, N + 1>, M>
      be_{};  // A_i's entries of block k: [be_[i][k], be_[i][k + 1])
};

template <int N, int M, int E>
SdpSolution<N, M> SdpSolver<N, M, E>::solve_impl(const Mat& X0, const VecM& y0, const SdpOptions& opt,
                                                 StopFn stop, void* stop_context) const {
  SdpSolution<N, M> s;
  s.X = X0;
  s.y = y0;
  s.S = dual_slack(y0);
  small::Chol<N> Ls, Lx;
  small::Chol<M> Lm;
  Mat Lsi, Lxi, Sinv;
  MatM Ut;
  if (!small::cholesky<N>(s.S, Ls)) {
    s.status = SdpStatus::kInfeasibleStart;
    return s;
  }
  double xs_history[3] = {0, 0, 0};
  for (int it = 0; it < opt.max_iterations; ++it) {
    s.iterations = it;
    const VecM AX = apply(s.X);
    s.primal_infeasibility = (p_.b - AX).norm();
    s.primal_objective = (p_.C.cwiseProduct(s.X)).sum();
    s.dual_objective = p_.b.dot(s.y);
    const double xs = (s.X.cwiseProduct(s.S)).sum();
    const double mu = xs / N;
    if (!std::isfinite(xs)) {
      s.status = SdpStatus::kNumericalError;
      return s;
    }
    if (xs <= opt.gap_tolerance && s.primal_infeasibility <= 1e-9) {
      s.status = SdpStatus::kConverged;
      return s;
    }
    // Stalled below stall_tolerance (rounding stops progress: <X, S> not halved in three
    // iterations): as accurate as double precision allows, like a breakdown there.
    if (it >= 3 && xs <= opt.stall_tolerance && xs > 0.5 * xs_history[(it - 3) % 3] &&
        s.primal_infeasibility <= 1e-9) {
      s.status = SdpStatus::kConverged;
      return s;
    }
    xs_history[it % 3] = xs;
    if (it > 0 && stop != nullptr && stop(stop_context, s)) {
      s.status = SdpStatus::kConverged;
      s.stopped_early = true;
      return s;
    }

    small::lower_inverse<N>(Ls, Lsi);
    small::inverse_from_linv<N>(Lsi, Sinv);
    MatM schur;
    assemble_schur(s.X, Sinv, schur);
    bool ok = small::cholesky<M>(schur, Lm);
    // Near the optimum the Schur matrix loses rank (X -> rank one); a tiny diagonal shift
    // keeps the direction usable. Dual feasibility is unaffected (S is recomputed from y).
    for (double shift = 1e-14; !ok && shift < 1e-6; shift *= 100) {
      schur.diagonal().array() += shift * schur.diagonal().maxCoeff();
      ok = small::cholesky<M>(schur, Lm);
    }
    if (!ok) {
      // The Schur matrix degenerates only near the optimum: report how far we got.
      s.status = xs <= opt.stall_tolerance ? SdpStatus::kConverged : SdpStatus::kNumericalError;
      return s;
    }
    Ut = Lm.Ls.transpose();
    if (!small::cholesky<N>(s.X, Lx)) {
      s.status = xs <= opt.stall_tolerance ? SdpStatus::kConverged : SdpStatus::kNumericalError;
      return s;
    }
    small::lower_inverse<N>(Lx, Lxi);

    // Predictor (affine scaling): target mu = 0.
    Mat dX, dS, P;
    VecM dy;
    direction(s.X, Sinv, Lm, Ut, p_.b, nullptr, dX, dy, dS, P, 0.0);
    const double ap = small::max_step_linv<N>(Lxi, dX, 1.0);
    const double ad = small::max_step_linv<N>(Lsi, dS, 1.0);
    const double mu_aff = ((s.X + ap * dX).cwiseProduct(s.S + ad * dS)).sum() / N;
    double sigma = mu_aff / mu;
    sigma = std::min(1.0, std::max(0.0, sigma * sigma * sigma));

    // Corrector: centring towards sigma*mu with the second-order term dXa dSa S^-1
    // (P = dSa S^-1 from the predictor).
    Mat W;
    small::mul<N>(dX, P, W);
    const VecM rhs = p_.b - (sigma * mu) * apply(Sinv) + apply(W);
    direction(s.X, Sinv, Lm, Ut, rhs, &W, dX, dy, dS, P, sigma * mu);
    const double frac = opt.step_fraction;
    const double alpha_p = frac * small::max_step_linv<N>(Lxi, dX, 1.0 / frac);
    const double alpha_d = frac * small::max_step_linv<N>(Lsi, dS, 1.0 / frac);
    if (!std::isfinite(alpha_p) || !std::isfinite(alpha_d) || !dX.allFinite() || !dy.allFinite()) {
      // Rounding broke the direction (seen only at the last digits): keep the iterate.
      s.status = xs <= opt.stall_tolerance ? SdpStatus::kConverged : SdpStatus::kNumericalError;
      return s;
    }

    s.X += alpha_p * dX;
    s.X = 0.5 * (s.X + s.X.transpose()).eval();
    s.y += alpha_d * dy;
    s.S = dual_slack(s.y);
    if (!small::cholesky<N>(s.S, Ls)) {  // rounding pushed S out: back off the step
      s.y -= 0.5 * alpha_d * dy;
      s.S = dual_slack(s.y);
      if (!small::cholesky<N>(s.S, Ls)) {
        s.status = xs <= opt.stall_tolerance ? SdpStatus::kConverged : SdpStatus::kNumericalError;
        return s;
      }
    }
  }
  s.iterations = opt.max_iterations;
  s.primal_objective = (p_.C.cwiseProduct(s.X)).sum();
  s.dual_objective = p_.b.dot(s.y);
  s.status = SdpStatus::kMaxIterations;
  return s;
}

// schur_ij = tr(A_i X A_j S^-1) = sum over full entries (p, q, a) of A_i and (r, s, b) of
// A_j of a b X(s, p) Sinv(q, r). Rows with many entries go through K_i = X A_i Sinv
// (dense, vectorised): schur_ij = sum_{(r, s, b) in A_j} b K_i(s, r).
template <int N, int M, int E>
void SdpSolver<N, M, E>::assemble_schur(const Mat& X, const Mat& Sinv, MatM& out) const {
  if (nb_ > 1) return assemble_schur_blocks(X, Sinv, out);
  for (int i = 0; i < M; ++i) {
    const int ni = nf_[i];
    if (dense_row_[i]) {
      Mat K;
      for (int c = 0; c < N; ++c) {
        double kc[N];
        for (int u = 0; u < N; ++u) kc[u] = 0.0;
        for (int e = 0; e < ni; ++e) {
          const double w = fv_[i][e] * Sinv(fc_[i][e], c);
          const double* xp = &X.coeff(0, fr_[i][e]);
          for (int u = 0; u < N; ++u) kc[u] += w * xp[u];
        }
        double* kk = &K.coeffRef(0, c);
        for (int u = 0; u < N; ++u) kk[u] = kc[u];
      }
      for (int j = i; j < M; ++j) {
        double acc = 0;
        for (int f = 0; f < nf_[j]; ++f) acc += fv_[j][f] * K(fc_[j][f], fr_[j][f]);
        out(i, j) = out(j, i) = acc;
      }
    } else {
      for (int j = i; j < M; ++j) {
        const int nj = nf_[j];
        double acc = 0;
        for (int e = 0; e < ni; ++e) {
          const double* xp = &X.coeff(0, fr_[i][e]);
          const double* sq = &Sinv.coeff(0, fc_[i][e]);
          double t = 0;
          for (int f = 0; f < nj; ++f) t += fv_[j][f] * xp[fc_[j][f]] * sq[fr_[j][f]];
          acc += fv_[i][e] * t;
        }
        out(i, j) = out(j, i) = acc;
      }
    }
  }
}

// Block-diagonal data: H_ij = sum over blocks k of <A_j^k, (X A_i^k S^-1)^T>, each term from
// the k-th diagonal blocks only (X and S^-1 are block diagonal).
template <int N, int M, int E>
void SdpSolver<N, M, E>::assemble_schur_blocks(const Mat& X, const Mat& Sinv, MatM& out) const {
  out.setZero();
  for (int k = 0; k < nb_; ++k) {
    const int b0 = bs_[k], b1 = bs_[k + 1];
    for (int i = 0; i < M; ++i) {
      const int lo = be_[i][k], hi = be_[i][k + 1];
      if (lo == hi) continue;
      Mat K;  // only its block [b0, b1)^2 is used
      for (int c = b0; c < b1; ++c) {
        double kc[N];
        for (int u = b0; u < b1; ++u) kc[u] = 0.0;
        for (int e = lo; e < hi; ++e) {
          const double w = fv_[i][e] * Sinv(fc_[i][e], c);
          const double* xp = &X.coeff(0, fr_[i][e]);
          for (int u = b0; u < b1; ++u) kc[u] += w * xp[u];
        }
        for (int u = b0; u < b1; ++u) K(u, c) = kc[u];
      }
      for (int j = i; j < M; ++j) {
        double acc = 0;
        for (int f = be_[j][k]; f < be_[j][k + 1]; ++f) acc += fv_[j][f] * K(fc_[j][f], fr_[j][f]);
        out(i, j) += acc;
      }
    }
  }
  for (int i = 0; i < M; ++i)
    for (int j = i + 1; j < M; ++j) out(j, i) = out(i, j);
}

// HKM direction for the complementarity target X S = mu I with correction W:
//   M dy = rhs,  dS = -A^T dy,  dX = mu S^-1 - X - W - X dS S^-1  (symmetrised).
// Also returns P = dS S^-1.
template <int N, int M, int E>
void SdpSolver<N, M, E>::direction(const Mat& X, const Mat& Sinv, const small::Chol<M>& Lm, const MatM& Ut,
                                   const VecM& rhs, const Mat* W, Mat& dX, VecM& dy, Mat& dS, Mat& P,
                                   double mu) const {
  small::solve_llt<M>(Lm, Ut, rhs, dy);
  dS.setZero();
  for (int i = 0; i < M; ++i) add_scaled(dS, i, -dy[i]);
  small::mul<N>(dS, Sinv, P);
  Mat T;
  small::mul<N>(X, P, T);
  if (W) T += *W;
  for (int j = 0; j < N; ++j)
    for (int i = j; i < N; ++i) {
      const double v = mu * Sinv(i, j) - X(i, j) - 0.5 * (T(i, j) + T(j, i));
      dX(i, j) = v;
      dX(j, i) = v;
    }
}

// The sizes the library uses, compiled once each (src/sos/sdp_instance_*.cc); files that include
// this header link to those instead of compiling the interior-point loop again.
extern template class SdpSolver<10, 21, 10>;  // Algorithm 1, image form (relaxation.cc)
extern template class SdpSolver<10, 34, 4>;   // Algorithm 1, moment form (relaxation.cc)
extern template class SdpSolver<6, 7, 6>;     // Algorithm 2, one slice (slices.cc)
extern template class SdpSolver<15, 66, 5>;   // the Lasserre baseline (lasserre.cc)

}  // namespace sospnp::detail
