// The localized SOS bound: for quadratic forms c_j(q) = q^T C_j q (j < K) describing a region
// W = {q in S^3 : c_j(q) >= 0 for all j},
//
//   max gamma  s.t.  p4(q) - gamma |q|^4 = v(q)^T B v(q) + sum_j (q^T S_j q) c_j(q),
//                    B (10 x 10) PSD,  S_j (4 x 4) PSD,
//
// a lower bound on min_W p4 (Putinar/Schmuedgen-style certificate with quadratic multipliers;
// docs/wedges.md for wedges, docs/in_front.md for depths). Rigorous (docs/certificates.md): with e
// the coefficient residual of the identity, on W (|q| = 1, 0 <= c_j <= cmax_j),
//
//   LB = gamma + min(0, lambda_min(B)) + sum_j min(0, lambda_min(S_j)) cmax_j - ||e||_1,
//
// cmax_j = lambda_max(C_j) >= max c_j on S^3.
//
// Translation left free (FreeTranslation, the in-front bound of depth_bound.h): Eq. (1) is
// p4(q) + s^T M s with s = t - T(q) (normalised units, M the translation block of the cost, PD)
// and constraint j is the depth c_j(q) + b_j^T s >= 0 (b_j = 0: a constraint on q only, a wedge).
// Then the 10 x 10 block becomes the 13 x 13 block [[H, G^T / 2], [G / 2, M]] PSD, G = sum_j b_j
// s_j^T (s_j: S_j's form on v), so that H - G^T M^-1 G / 4 PSD and, minimising over s,
//   E(q, s) - sum_j sigma_j (c_j + b_j^T s) >= gamma |q|^4   (sigma_j = q^T S_j q):
// a lower bound on min E over ALL poses (q, t) with every constraint >= 0 (docs/in_front.md).
// Its rigorous form replaces B by B_s = H - G^T W G / 4 (W >= M^-1, proven) and cmax_j by
// cmax_j + |b_j| sqrt(U / lambda_min(M)): it holds over the poses with E <= U (there
// |s|^2 <= U / lambda_min(M)), so min E over the region >= min(LB, U).
//
// Solved by our interior-point method (sdp.h's, block by block: localized.cc) in the dual (image)
// form Z(y) = C - sum_i y_i A_i PSD with Z = blockdiag(B, S_1..S_K) (block diagonal: one 10x10 or
// 13x13 block and K 4x4 blocks; the iterates keep that structure exactly, since C, every A_i and
// the starts are block diagonal), y = (gamma, the 20 kernel multipliers of Algorithm 1, the 10
// entries of each S_j): 21 + 10K variables. Any dual iterate is strictly feasible, so its bound is
// rigorous at every iteration: the solve stops as soon as LB >= stop_at (a branch is pruned, or a
// candidate is certified, without full convergence). Assumes: p4's Gram matrix G0 PSD and O(1)
// (the cost's: unit-trace P); C_j symmetric, O(1); M O(1).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <limits>

#include "linalg/symmetric_eigen.h"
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
  return std::min(0.0, symmetric_eigenvalues<N>(A)[0] - margin);
}

// The rigorous bound of the header for a given (gamma, B, S_j), K constraints C_j with
// cmax_j >= max c_j on S^3.
inline double localized_lower_bound(const Quartic4& p4, const Eigen::Matrix4d* C, const double* cmax, int K,
                                    double gamma, const Eigen::Matrix<double, 10, 10>& B,
                                    const Eigen::Matrix4d* S) {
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

// The translation block of the header: Eq. (1) = p4(q) + s^T M s, s = t - T(q). W and lmin are
// proven (make_free_translation): W >= M^-1 (so min_s s^T M s - g^T s >= -g^T W g / 4 for every
// g) and 0 < lmin <= lambda_min(M). upper: U, the bound is claimed over the poses with E <= U.
struct FreeTranslation {
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d W = Eigen::Matrix3d::Identity();
  double lmin = 1;
  double upper = std::numeric_limits<double>::infinity();
};

// Fills W (a computed M^-1 inflated by 1 + delta, checked by a Cholesky factor of W M W - W) and
// lmin (checked by one of M - lmin I). false: M is not numerically positive definite.
bool make_free_translation(const Eigen::Matrix3d& M, FreeTranslation& out);

// The rigorous bound of the header with the translation free: H the 10 x 10 block, b[j] the
// constraints' translation coefficients, cmax_j >= max c_j on S^3.
inline double localized_lower_bound_free(const Quartic4& p4, const Eigen::Matrix4d* C, const double* cmax,
                                         const Eigen::Vector3d* b, int K, double gamma,
                                         const Eigen::Matrix<double, 10, 10>& H, const Eigen::Matrix4d* S,
                                         const FreeTranslation& ft) {
  const Basis4& basis = Basis4::get();
  Eigen::Matrix<double, 3, 10> G = Eigen::Matrix<double, 3, 10>::Zero();
  for (int j = 0; j < K; ++j) G += b[j] * form_on_quadratics(S[j]).transpose();
  const Eigen::Matrix<double, 10, 10> GWG = 0.25 * (G.transpose() * ft.W * G);
  const Eigen::Matrix<double, 10, 10> Bs = H - GWG;
  Eigen::Matrix<double, 10, 10> total = Bs + GWG;
  double lb = gamma + negative_part_lmin<10>(Bs);
  // |s| <= radius on the poses with E <= U (p4 >= 0 there up to rounding: the margin).
  const double radius = std::sqrt(std::max(ft.upper, 0.0) / ft.lmin) * (1 + 1e-12);
  for (int j = 0; j < K; ++j) {
    total += product_gram(S[j], C[j]);
    const double neg = negative_part_lmin<4>(S[j]);
    if (neg < 0) lb += neg * (std::max(cmax[j], 0.0) + b[j].norm() * radius);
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

// Constraints per localized bound at most (8 blocks of 4 x 4: 21 + 10 * 8 = 101 variables).
constexpr int kLocalizedMaxConstraints = 8;

// One localized bound with the K constraints C[0..K) (1 <= K <= kLocalizedMaxConstraints):
// see the header. Solved block by block (localized.cc); stops as soon as LB >= stop_at. With ft
// (and b: K translation coefficients, b[j] = 0 for a constraint on q only) the translation is
// free: the 13 x 13 block of the header, the bound over the poses with E <= ft->upper.
LocalizedOutput localized_bound_n(const Quartic4& p4, const Eigen::Matrix4d* C, int K, const SdpOptions& opt,
                                  double stop_at = std::numeric_limits<double>::infinity(),
                                  const FreeTranslation* ft = nullptr, const Eigen::Vector3d* b = nullptr);

template <int K>
LocalizedOutput localized_bound(const Quartic4& p4, const std::array<Eigen::Matrix4d, K>& C,
                                const SdpOptions& opt,
                                double stop_at = std::numeric_limits<double>::infinity()) {
  static_assert(K >= 1 && K <= kLocalizedMaxConstraints, "localized_bound: 1..8 constraints");
  return localized_bound_n(p4, C.data(), K, opt, stop_at);
}

}  // namespace sospnp::detail
