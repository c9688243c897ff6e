// The localized SOS bound: for quadratic forms c_j(q) = q^T C_j q (j < K) describing a region
// W = {q in S^3 : c_j(q) >= 0 for all j},
//
//   max gamma  s.t.  p4(q) - gamma |q|^4 = v(q)^T B v(q) + sum_j (q^T S_j q) c_j(q),
//                    B (10 x 10) PSD,  S_j (4 x 4) PSD,
//
// a lower bound on min_W p4 (Putinar/Schmuedgen-style certificate with quadratic multipliers;
// NOTES.md s.10 for wedges of slices, s.12 for depths d_i(q) >= 0). Rigorous form (NOTES s.5):
// with e the coefficient residual of the identity, on W (|q| = 1, 0 <= c_j <= cmax_j),
//
//   LB = gamma + min(0, lambda_min(B)) + sum_j min(0, lambda_min(S_j)) cmax_j - ||e||_1,
//
// cmax_j = lambda_max(C_j) >= max c_j on S^3. Solved by our interior-point method (sdp.h) in
// the dual (image) form Z(y) = C - sum_i y_i A_i PSD with Z = blockdiag(B, S_1..S_K) (block
// diagonal: one 10x10 block and K 4x4 blocks; the iterates keep that structure exactly, since
// C, every A_i and the starts are block diagonal), y = (gamma, the 20 kernel multipliers of
// Algorithm 1, the 10 entries of each S_j): 21 + 10K variables. Any dual iterate is strictly
// feasible, so its bound is rigorous at every iteration: the solve stops as soon as LB >=
// stop_at (a branch is pruned, or a candidate is certified, without full convergence).
// Assumes: p4's Gram matrix G0 PSD and O(1) (the cost's: unit-trace P); C_j symmetric, O(1).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <array>
#include <cmath>
#include <limits>

#include "sos/gram.h"
#include "sos/quartic.h"
#include "sos/relaxation.h"
#include "sos/sdp.h"

namespace sospnp::detail {

// The 10-vector m with c(q) = m^T v(q) for c(q) = q^T C q.
inline Eigen::Matrix<double, 10, 1> form_on_quadratics(const Eigen::Matrix4d& C) {
  const Basis4& basis = Basis4::get();
  Eigen::Matrix<double, 10, 1> m;
  for (int i = 0; i < 10; ++i) {
    const int a = basis.quad[i][0], b = basis.quad[i][1];
    m[i] = a == b ? C(a, a) : C(a, b) + C(b, a);
  }
  return m;
}

// The Gram matrix sym(s m^T) of (q^T S q) (q^T C q).
inline Eigen::Matrix<double, 10, 10> product_gram(const Eigen::Matrix4d& S, const Eigen::Matrix4d& C) {
  const Eigen::Matrix<double, 10, 1> s = form_on_quadratics(S), m = form_on_quadratics(C);
  return 0.5 * (s * m.transpose() + m * s.transpose());
}

// lambda_min(A) >= 0 proven by a Cholesky factor of A - 1e-13 ||A|| I: 0; otherwise the
// (negative part of the) computed lambda_min less that margin.
template <int N>
double negative_part_lmin(const Eigen::Matrix<double, N, N>& A) {
  const double margin = 1e-13 * A.norm();
  Eigen::LLT<Eigen::Matrix<double, N, N>> ch(A - margin * Eigen::Matrix<double, N, N>::Identity());
  if (ch.info() == Eigen::Success) return 0.0;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> es(A, Eigen::EigenvaluesOnly);
  return std::min(0.0, es.eigenvalues()[0] - margin);
}

// The rigorous bound of the header for a given (gamma, B, S_j).
template <int K>
double localized_lower_bound(const Quartic4& p4, const std::array<Eigen::Matrix4d, K>& C,
                             const std::array<double, K>& cmax, double gamma,
                             const Eigen::Matrix<double, 10, 10>& B,
                             const std::array<Eigen::Matrix4d, K>& S) {
  const Basis4& basis = Basis4::get();
  Eigen::Matrix<double, 10, 10> total = B;
  double lb = gamma + negative_part_lmin<10>(B);
  for (int j = 0; j < K; ++j) {
    total += product_gram(S[j], C[j]);
    lb += negative_part_lmin<4>(S[j]) * std::max(cmax[j], 0.0);
  }
  const auto e = (p4.coefficients() - gamma * basis.h - basis.coefficients(total)).eval();
  const double out = lb - e.cwiseAbs().sum();
  return std::isfinite(out) ? out : -std::numeric_limits<double>::infinity();
}

struct LocalizedOutput {
  double gamma = 0;
  double lower_bound = -std::numeric_limits<double>::infinity();                  // rigorous, on W
  Eigen::Matrix<double, 10, 10> moments = Eigen::Matrix<double, 10, 10>::Zero();  // L(v v^T)
  int iterations = 0;
  SdpStatus status = SdpStatus::kMaxIterations;
  bool stopped_early = false;  // LB reached stop_at
};

template <int K>
class LocalizedSdp {
 public:
  static constexpr int kN = 10 + 4 * K, kM = 21 + 10 * K, kE = 11;
  using Problem = SdpProblem<kN, kM, kE>;
  using MatN = Eigen::Matrix<double, kN, kN>;
  using VecM = Eigen::Matrix<double, kM, 1>;

  LocalizedSdp(const Quartic4& p4, const std::array<Eigen::Matrix4d, K>& C) : p4_(p4), C_(C) {
    const Basis4& basis = Basis4::get();
    prob_.C.setZero();
    prob_.C.template topLeftCorner<10, 10>() = p4.G;
    for (int i = 0; i < 10; ++i) prob_.A[0].add(i, i, basis.H(i, i));
    for (int k = 0; k < basis.kKernel; ++k) {
      const auto& nk = basis.kernel[k];
      for (int e = 0; e < nk.count; ++e) prob_.A[k + 1].add(nk.row[e], nk.col[e], -nk.val[e]);
    }
    for (int j = 0; j < K; ++j) {
      const Eigen::Matrix<double, 10, 1> m = form_on_quadratics(C[j]);
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(C[j], Eigen::EigenvaluesOnly);
      cmax_[j] = es.eigenvalues()[3];
      for (int t = 0; t < 10; ++t) {
        const int a = basis.quad[t][0], b = basis.quad[t][1];
        auto& A = prob_.A[21 + 10 * j + t];
        // q^T S q with S_ab = S_ba = y: (a == b ? 1 : 2) y v_t; its product with m^T v has
        // the Gram matrix (coef / 2)(e_t m^T + m e_t^T).
        const double coef = a == b ? 1.0 : 2.0;
        for (int c = 0; c < 10; ++c)
          if (m[c] != 0) A.add(t, c, c == t ? coef * m[c] : 0.5 * coef * m[c]);
        A.add(10 + 4 * j + a, 10 + 4 * j + b, -1.0);
      }
    }
    prob_.b.setZero();
    prob_.b[0] = 1.0;
    prob_.n_blocks = 1 + K;
    for (int j = 0; j <= K + 1; ++j) prob_.block_start[j] = j == 0 ? 0 : 10 + 4 * (j - 1);
  }

  const std::array<double, K>& cmax() const { return cmax_; }

  // The blocks of Z(y).
  void split(const MatN& Z, double gamma, Eigen::Matrix<double, 10, 10>& B,
             std::array<Eigen::Matrix4d, K>& S) const {
    (void)gamma;
    B = Z.template topLeftCorner<10, 10>();
    for (int j = 0; j < K; ++j) S[j] = Z.template block<4, 4>(10 + 4 * j, 10 + 4 * j);
  }

  double bound_of(const MatN& Z, double gamma) const {
    Eigen::Matrix<double, 10, 10> B;
    std::array<Eigen::Matrix4d, K> S;
    split(Z, gamma, B, S);
    return localized_lower_bound<K>(p4_, C_, cmax_, gamma, B, S);
  }

  LocalizedOutput solve(const SdpOptions& opt, double stop_at) const {
    const Basis4& basis = Basis4::get();
    SdpSolver<kN, kM, kE> solver(prob_);
    // Dual start: S_j = eps I, gamma low enough for B(y0) to be positive definite.
    VecM y0 = VecM::Zero();
    const double eps = 0.05;
    for (int j = 0; j < K; ++j)
      for (int a = 0; a < 4; ++a) y0[21 + 10 * j + basis.quad_index[a][a]] = eps;
    double g0 = 0.5;
    MatN Z0;
    for (int tries = 0; tries < 40; ++tries) {
      y0[0] = -g0;
      Z0 = solver.dual_slack(y0);
      Eigen::LLT<MatN> ch(Z0);
      if (ch.info() == Eigen::Success) break;
      g0 *= 2;
    }
    MatN X0 = MatN::Zero();
    X0.template topLeftCorner<10, 10>() = basis.centre;
    for (int j = 0; j < K; ++j)
      X0.template block<4, 4>(10 + 4 * j, 10 + 4 * j) = 0.25 * Eigen::Matrix4d::Identity();
    struct Stop {
      const LocalizedSdp& self;
      double stop_at;
      double best = -std::numeric_limits<double>::infinity();
      bool operator()(const SdpSolution<kN, kM>& s) {
        if (!(s.y[0] >= stop_at)) return false;  // LB <= gamma: cheap test first
        best = std::max(best, self.bound_of(s.S, s.y[0]));
        return best >= stop_at;
      }
    } stop{*this, stop_at};
    const SdpSolution<kN, kM> sol = solver.solve(X0, y0, opt, stop);
    LocalizedOutput out;
    out.gamma = sol.y[0];
    out.iterations = sol.iterations;
    out.status = sol.status;
    out.stopped_early = sol.stopped_early;
    out.moments = sol.X.template topLeftCorner<10, 10>();
    out.lower_bound = std::max(stop.best, bound_of(sol.S, sol.y[0]));
    return out;
  }

 private:
  const Quartic4& p4_;
  std::array<Eigen::Matrix4d, K> C_;
  std::array<double, K> cmax_{};
  Problem prob_;
};

// One localized bound with K constraints (K = 1..3): see the header.
template <int K>
LocalizedOutput localized_bound(const Quartic4& p4, const std::array<Eigen::Matrix4d, K>& C,
                                const SdpOptions& opt,
                                double stop_at = std::numeric_limits<double>::infinity()) {
  return LocalizedSdp<K>(p4, C).solve(opt, stop_at);
}

}  // namespace sospnp::detail
