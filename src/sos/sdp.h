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
// The dense linear algebra (Cholesky, inverses, products, the step to the cone's edge) is
// linalg/small_dense.h's fixed-size loops: at these sizes (N <= 15, M <= 40) Eigen's generic
// kernels cost far more than the arithmetic. The stopping rules and Mehrotra's centring below
// (IpmStopRule, mehrotra_sigma, ipm_breakdown) are shared with localized.cc's block solver.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <type_traits>

#include "linalg/small_dense.h"
#include "sos/gram.h"
#include "sospnp/types.h"

namespace sospnp::detail {

enum class SdpStatus { kConverged, kMaxIterations, kNumericalError, kInfeasibleStart };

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

// The rules both interior-point solvers (SdpSolver, localized.cc's BlockSdp) stop by, given the
// gap xs = <X, S> and the primal infeasibility pinf of iteration it: converged at the gap
// tolerance, or stalled below stall_tolerance (rounding stops progress: <X, S> not halved in
// three iterations), as accurate as double precision allows, like a breakdown there.
struct IpmStopRule {
  double xs_history[3] = {0, 0, 0};
  bool done(int it, double xs, double pinf, const SdpOptions& opt) {
    if (xs <= opt.gap_tolerance && pinf <= 1e-9) return true;
    if (it >= 3 && xs <= opt.stall_tolerance && xs > 0.5 * xs_history[(it - 3) % 3] && pinf <= 1e-9)
      return true;
    xs_history[it % 3] = xs;
    return false;
  }
};

// The status of a solve that broke down (singular Schur matrix, X or S no longer PD, a
// non-finite direction) at gap xs: converged if that happens only at the last digits.
inline SdpStatus ipm_breakdown(double xs, const SdpOptions& opt) {
  return xs <= opt.stall_tolerance ? SdpStatus::kConverged : SdpStatus::kNumericalError;
}

// Mehrotra's centring parameter sigma = (mu_aff / mu)^3, clipped to [0, 1], from the
// complementarity mu_aff after the affine (predictor) step.
inline double mehrotra_sigma(double mu_aff, double mu) {
  const double sigma = mu_aff / mu;
  return std::min(1.0, std::max(0.0, sigma * sigma * sigma));
}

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
  // Factors the Schur matrix (shifting its diagonal a little if it lost rank): false if it fails.
  static bool factor_schur(MatM& schur, small::Chol<M>& Lm);
  // Mehrotra's predictor-corrector direction (dX, dy) at s and its step lengths.
  void mehrotra_step(const SdpSolution<N, M>& s, const Mat& Sinv, const Mat& Lxi, const Mat& Lsi,
                     const small::Chol<M>& Lm, const MatM& Ut, const SdpOptions& opt, Mat& dX, VecM& dy,
                     double& alpha_p, double& alpha_d) const;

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
  IpmStopRule rule;
  for (int it = 0; it < opt.max_iterations; ++it) {
    s.iterations = it;
    const VecM AX = apply(s.X);
    s.primal_infeasibility = (p_.b - AX).norm();
    s.primal_objective = (p_.C.cwiseProduct(s.X)).sum();
    s.dual_objective = p_.b.dot(s.y);
    const double xs = (s.X.cwiseProduct(s.S)).sum();
    if (!std::isfinite(xs)) {
      s.status = SdpStatus::kNumericalError;
      return s;
    }
    if (rule.done(it, xs, s.primal_infeasibility, opt)) {
      s.status = SdpStatus::kConverged;
      return s;
    }
    if (it > 0 && stop != nullptr && stop(stop_context, s)) {
      s.status = SdpStatus::kConverged;
      s.stopped_early = true;
      return s;
    }

    small::lower_inverse<N>(Ls, Lsi);
    small::inverse_from_linv<N>(Lsi, Sinv);
    MatM schur;
    assemble_schur(s.X, Sinv, schur);
    // The Schur matrix degenerates only near the optimum: report how far we got.
    if (!factor_schur(schur, Lm) || !small::cholesky<N>(s.X, Lx)) {
      s.status = ipm_breakdown(xs, opt);
      return s;
    }
    Ut = Lm.Ls.transpose();
    small::lower_inverse<N>(Lx, Lxi);

    Mat dX;
    VecM dy;
    double alpha_p, alpha_d;
    mehrotra_step(s, Sinv, Lxi, Lsi, Lm, Ut, opt, dX, dy, alpha_p, alpha_d);
    if (!std::isfinite(alpha_p) || !std::isfinite(alpha_d) || !dX.allFinite() || !dy.allFinite()) {
      // Rounding broke the direction (seen only at the last digits): keep the iterate.
      s.status = ipm_breakdown(xs, opt);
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
        s.status = ipm_breakdown(xs, opt);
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

// Near the optimum the Schur matrix loses rank (X -> rank one); a tiny diagonal shift keeps the
// direction usable. Dual feasibility is unaffected (S is recomputed from y).
template <int N, int M, int E>
bool SdpSolver<N, M, E>::factor_schur(MatM& schur, small::Chol<M>& Lm) {
  bool ok = small::cholesky<M>(schur, Lm);
  for (double shift = 1e-14; !ok && shift < 1e-6; shift *= 100) {
    schur.diagonal().array() += shift * schur.diagonal().maxCoeff();
    ok = small::cholesky<M>(schur, Lm);
  }
  return ok;
}

template <int N, int M, int E>
void SdpSolver<N, M, E>::mehrotra_step(const SdpSolution<N, M>& s, const Mat& Sinv, const Mat& Lxi,
                                       const Mat& Lsi, const small::Chol<M>& Lm, const MatM& Ut,
                                       const SdpOptions& opt, Mat& dX, VecM& dy, double& alpha_p,
                                       double& alpha_d) const {
  const double mu = (s.X.cwiseProduct(s.S)).sum() / N;
  // Predictor (affine scaling): target mu = 0.
  Mat dS, P;
  direction(s.X, Sinv, Lm, Ut, p_.b, nullptr, dX, dy, dS, P, 0.0);
  const double ap = small::max_step_linv<N>(Lxi, dX, 1.0);
  const double ad = small::max_step_linv<N>(Lsi, dS, 1.0);
  const double sigma = mehrotra_sigma(((s.X + ap * dX).cwiseProduct(s.S + ad * dS)).sum() / N, mu);

  // Corrector: centring towards sigma*mu with the second-order term dXa dSa S^-1
  // (P = dSa S^-1 from the predictor).
  Mat W;
  small::mul<N>(dX, P, W);
  const VecM rhs = p_.b - (sigma * mu) * apply(Sinv) + apply(W);
  direction(s.X, Sinv, Lm, Ut, rhs, &W, dX, dy, dS, P, sigma * mu);
  const double frac = opt.step_fraction;
  alpha_p = frac * small::max_step_linv<N>(Lxi, dX, 1.0 / frac);
  alpha_d = frac * small::max_step_linv<N>(Lsi, dS, 1.0 / frac);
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
