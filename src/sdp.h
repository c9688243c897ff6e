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
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <array>
#include <cmath>
#include <limits>

#include "gram.h"
#include "sospnp/types.h"

namespace sospnp::detail {

enum class SdpStatus { kConverged, kMaxIterations, kNumericalError, kInfeasibleStart };

// Largest alpha (capped at `cap`) with Z + alpha dZ PSD, Z = L L^T positive definite:
// alpha = -1 / lambda_min(L^-1 dZ L^-T). The eigenvalue comes from a Householder
// tridiagonalisation and Sturm-sequence bisection, much cheaper than a full eigensolver.
template <int N>
double max_step_psd(const Eigen::LLT<Eigen::Matrix<double, N, N>>& chol,
                  const Eigen::Matrix<double, N, N>& dZ, double cap) {
using Mat = Eigen::Matrix<double, N, N>;
  const auto L = chol.matrixL();
  Mat T = L.solve(dZ);
  T = L.solve(T.transpose()).eval();
  T = 0.5 * (T + T.transpose()).eval();
  Eigen::Tridiagonalization<Mat> tri(T);
  const Eigen::Matrix<double, N, 1> d = tri.diagonal();
  Eigen::Matrix<double, N, 1> e2 = Eigen::Matrix<double, N, 1>::Zero();
  e2.template head<N - 1>() = tri.subDiagonal().cwiseAbs2();
  // number of eigenvalues below x
  auto count_below = [&](double x) {
    int c = 0;
    double q = 1.0;
    for (int i = 0; i < N; ++i) {
      q = d[i] - x - (i > 0 ? e2[i - 1] / q : 0.0);
      if (q == 0.0) q = -1e-300;
      if (q < 0) ++c;
    }
    return c;
  };
  // alpha >= cap  <=>  lambda_min >= -1/cap
  if (count_below(-1.0 / cap) == 0) return cap;
  double lo = -1.0 / cap, lo_bound = 0;  // lambda_min < -1/cap; find a lower bound (Gershgorin)
  for (int i = 0; i < N; ++i) {
    const double r = (i > 0 ? std::sqrt(e2[i - 1]) : 0.0) + (i < N - 1 ? std::sqrt(e2[i]) : 0.0);
    lo_bound = std::min(lo_bound, d[i] - r);
  }
  double a = lo_bound, b = lo;  // lambda_min in [a, b)
  for (int k = 0; k < 60 && (b - a) > 1e-6 * std::abs(b); ++k) {
    const double m = 0.5 * (a + b);
    if (count_below(m) > 0) b = m; else a = m;
  }
  return -1.0 / a;  // a <= lambda_min: a safe (slightly short) step
}

template <int N, int M, int E>
struct SdpProblem {
  using Mat = Eigen::Matrix<double, N, N>;
  Mat C;
  std::array<SparseSym<E>, M> A;
  Eigen::Matrix<double, M, 1> b;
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

  explicit SdpSolver(const SdpProblem<N, M, E>& p) : p_(p) {}

  Mat dual_slack(const VecM& y) const {
    Mat S = p_.C;
    for (int i = 0; i < M; ++i) add_scaled(S, p_.A[i], -y[i]);
    return S;
  }

  template <class EarlyStop = NoEarlyStop<N, M>>
  SdpSolution<N, M> solve(const Mat& X0, const VecM& y0, const SdpOptions& opt,
                          EarlyStop&& early_stop = EarlyStop()) const {
    SdpSolution<N, M> s;
    s.X = X0;
    s.y = y0;
    s.S = dual_slack(y0);
    Eigen::LLT<Mat> chol_s(s.S);
    if (chol_s.info() != Eigen::Success) {
      s.status = SdpStatus::kInfeasibleStart;
      return s;
    }
    for (int it = 0; it < opt.max_iterations; ++it) {
      s.iterations = it;
      const VecM AX = apply(s.X);
      s.primal_infeasibility = (p_.b - AX).norm();
      s.primal_objective = (p_.C.cwiseProduct(s.X)).sum();
      s.dual_objective = p_.b.dot(s.y);
      const double xs = (s.X.cwiseProduct(s.S)).sum();
      const double mu = xs / N;
      if (!std::isfinite(xs)) { s.status = SdpStatus::kNumericalError; return s; }
      if (xs <= opt.gap_tolerance && s.primal_infeasibility <= 1e-9) {
        s.status = SdpStatus::kConverged;
        return s;
      }
      if (it > 0 && early_stop(s)) {
        s.status = SdpStatus::kConverged;
        s.stopped_early = true;
        return s;
      }

      const Mat Sinv = chol_s.solve(Mat::Identity());
      MatM schur;
      assemble_schur(s.X, Sinv, schur);
      Eigen::LLT<MatM> chol_m(schur);
      // Near the optimum the Schur matrix loses rank (X -> rank one); a tiny diagonal shift
      // keeps the direction usable. Dual feasibility is unaffected (S is recomputed from y).
      for (double shift = 1e-14; chol_m.info() != Eigen::Success && shift < 1e-6; shift *= 100) {
        schur.diagonal().array() += shift * schur.diagonal().maxCoeff();
        chol_m.compute(schur);
      }
      if (chol_m.info() != Eigen::Success) {
        // The Schur matrix degenerates only near the optimum: report how far we got.
        s.status = xs <= opt.stall_tolerance ? SdpStatus::kConverged : SdpStatus::kNumericalError;
        return s;
      }
      const VecM aSinv = apply(Sinv);

      // Predictor (affine scaling): target mu = 0.
      Mat dX, dS;
      VecM dy;
      direction(s.X, Sinv, chol_m, p_.b, Mat::Zero(), dX, dy, dS);
      const Eigen::LLT<Mat> chol_x(s.X);
      if (chol_x.info() != Eigen::Success) {
        s.status = xs <= opt.stall_tolerance ? SdpStatus::kConverged : SdpStatus::kNumericalError;
        return s;
      }
      const double ap = max_step_psd<N>(chol_x, dX, 1.0);
      const double ad = max_step_psd<N>(chol_s, dS, 1.0);
      const double mu_aff = ((s.X + ap * dX).cwiseProduct(s.S + ad * dS)).sum() / N;
      double sigma = mu_aff / mu;
      sigma = std::min(1.0, std::max(0.0, sigma * sigma * sigma));

      // Corrector: centring towards sigma*mu with the second-order term dXa dSa S^-1.
      const Mat W = (dX.lazyProduct(dS)).eval().lazyProduct(Sinv);
      const VecM rhs = p_.b - (sigma * mu) * aSinv + apply(W);
      direction(s.X, Sinv, chol_m, rhs, W, dX, dy, dS, sigma * mu);
      const double frac = opt.step_fraction;
      const double alpha_p = frac * max_step_psd<N>(chol_x, dX, 1.0 / frac);
      const double alpha_d = frac * max_step_psd<N>(chol_s, dS, 1.0 / frac);

      s.X += alpha_p * dX;
      s.X = 0.5 * (s.X + s.X.transpose()).eval();
      s.y += alpha_d * dy;
      s.S = dual_slack(s.y);
      chol_s.compute(s.S);
      if (chol_s.info() != Eigen::Success) {  // rounding pushed S out: back off the step
        s.y -= 0.5 * alpha_d * dy;
        s.S = dual_slack(s.y);
        chol_s.compute(s.S);
        if (chol_s.info() != Eigen::Success) {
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

 private:
  static void add_scaled(Mat& S, const SparseSym<E>& a, double s) {
    for (int k = 0; k < a.count; ++k) {
      S(a.row[k], a.col[k]) += s * a.val[k];
      if (a.row[k] != a.col[k]) S(a.col[k], a.row[k]) += s * a.val[k];
    }
  }
  // <A_i, Y> for each i (Y need not be symmetric).
  VecM apply(const Mat& Y) const {
    VecM r;
    for (int i = 0; i < M; ++i) {
      const auto& a = p_.A[i];
      double acc = 0;
      for (int k = 0; k < a.count; ++k) {
        const int rr = a.row[k], cc = a.col[k];
        acc += a.val[k] * (rr == cc ? Y(rr, rr) : Y(rr, cc) + Y(cc, rr));
      }
      r[i] = acc;
    }
    return r;
  }

  // schur_ij = tr(A_i X A_j S^-1): each A is a sum of E_rc + E_cr terms, so each entry is a
  // short sum of products X(.,.) * Sinv(.,.).
  void assemble_schur(const Mat& X, const Mat& Sinv, MatM& out) const {
    for (int i = 0; i < M; ++i) {
      const auto& ai = p_.A[i];
      for (int j = i; j < M; ++j) {
        const auto& aj = p_.A[j];
        double acc = 0;
        for (int k = 0; k < ai.count; ++k) {
          const int a = ai.row[k], b = ai.col[k];
          for (int l = 0; l < aj.count; ++l) {
            const int c = aj.row[l], d = aj.col[l];
            // tr((E_ab + E_ba) X (E_cd + E_dc) Sinv), halved where a == b or c == d.
            double t = X(b, c) * Sinv(d, a) + X(b, d) * Sinv(c, a) + X(a, c) * Sinv(d, b) +
                       X(a, d) * Sinv(c, b);
            if (a == b) t *= 0.5;
            if (c == d) t *= 0.5;
            acc += ai.val[k] * aj.val[l] * t;
          }
        }
        out(i, j) = out(j, i) = acc;
      }
    }
  }

  // HKM direction for the complementarity target X S = mu I with correction W:
  //   M dy = rhs,  dS = -A^T dy,  dX = mu S^-1 - X - W - X dS S^-1  (symmetrised).
  void direction(const Mat& X, const Mat& Sinv, const Eigen::LLT<MatM>& chol_m, const VecM& rhs,
                 const Mat& W, Mat& dX, VecM& dy, Mat& dS, double mu = 0.0) const {
    dy = chol_m.solve(rhs);
    dS.setZero();
    for (int i = 0; i < M; ++i) add_scaled(dS, p_.A[i], -dy[i]);
    const Mat T = mu * Sinv - X - W - (X.lazyProduct(dS)).eval().lazyProduct(Sinv);
    dX = 0.5 * (T + T.transpose());
  }

  const SdpProblem<N, M, E>& p_;
};

}  // namespace sospnp::detail
