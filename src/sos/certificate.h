// Certificates for candidate minimisers of a quartic form on the unit sphere S^{V-1}:
//
//   given critical points q_1..q_P of p on the sphere with (common) value f, find a Gram matrix
//   B = G0 - f H + sum_k lambda_k N_k  of p - f |q|^4  (N_k: the kernel basis, v^T N_k v = 0)
//   with B v(q_j) = 0 for every j and B PSD.
//
// Such a B proves p - f |q|^4 is a sum of squares: f is the global minimum of p on the sphere
// and the SOS relaxation (Algorithm 1 of Keren, Osadchy, Shahar, Sensors 2023, or a slice's
// ternary version) is tight with optimum f; (v(q_1) v(q_1)^T, B) is then an optimal primal-dual
// pair of that SDP. Complementary slackness says every optimal B has the v(q_j) in its kernel,
// so it is found by projection: the least-squares correction of the multipliers of a starting
// Gram matrix B0 that enforces the kernel conditions (a linear system), followed by a proof that
// the result is PSD. Two starting points are used:
//   * certify_minimum: a closed-form start adapted to q_1 (below), no SDP iterations at all;
//   * certify_by_projection with an interior-point iterate (any iterate close enough to the
//     optimum, generically after one or two iterations).
// If strict complementarity holds (an optimal B positive on the complement of the v(q_j), the
// generic case) every start near enough to the optimal face succeeds; otherwise the caller goes
// on with the interior-point method.
//
// The lower bound is rigorous in the sense of rigorous_lower_bound (relaxation.h): a Cholesky
// factorisation of B + (tau - margin) I proves lambda_min(B) >= -tau (tau = 1e-12 ||B||_F,
// margin = 1e-13 ||B||_F covers the factorisation's rounding), and the coefficient residual e
// of p - f |q|^4 - v^T B v (rounding only) is subtracted: LB = f - tau - ||e||_1, since
// |v(q)|^2 <= |q|^4 = 1 and |q^a| <= 1 on the sphere.
// bound_from_gram takes the PSD proof from the caller instead (face_certificate.h proves it in its
// own coordinates, with a rounding bound for the way back).
// Input: the q_j unit and polished (gradient on the sphere at rounding level). No heap allocation.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>
#include <cmath>

#include "sos/gram.h"
#include "sos/quartic.h"

namespace sospnp::detail {

template <int V>
struct ProjectionCertificate {
  using Basis = FormBasis<V>;
  Eigen::Matrix<double, Basis::kQuad, Basis::kQuad> B;  // the certifying Gram matrix
  double lower_bound = 0;                               // rigorous: see above
  bool ok = false;                                      // B PSD was proven
};

// The projection: B = B0 + sum_k delta_k N_k with B v(q_j) = 0, delta least-norm. B0: any
// (approximate) Gram matrix of p - f |q|^4. False if the kernel system is singular.
template <int V, int P>
bool project_gram(const std::array<Eigen::Matrix<double, V, 1>, P>& qs,
                  Eigen::Matrix<double, FormBasis<V>::kQuad, FormBasis<V>::kQuad>& B) {
  using Basis = FormBasis<V>;
  constexpr int kQ = Basis::kQuad, kK = Basis::kKernel, kR = P * kQ;
  using VecQ = Eigen::Matrix<double, kQ, 1>;
  const Basis& basis = Basis::get();
  // Kernel conditions: A delta = -r, block j: column k = N_k v_j, r_j = B0 v_j.
  Eigen::Matrix<double, kR, kK> A = Eigen::Matrix<double, kR, kK>::Zero();
  Eigen::Matrix<double, kR, 1> r;
  // The null space of A A^T, which the regulariser R fills (r and range(A) are orthogonal to
  // it): J_j = dv/dq at q_j in block j (v^T N_k v vanishes identically, so its gradient
  // J^T N_k v does; so does r_j's at a critical point), and for two points (v_2, -v_1), since
  // v_2^T N v_1 = v_1^T N v_2.
  Eigen::Matrix<double, kR, kR> R = Eigen::Matrix<double, kR, kR>::Zero();
  std::array<VecQ, P> v;
  for (int j = 0; j < P; ++j) {
    v[j] = basis.quadratics(qs[j]);
    for (int k = 0; k < kK; ++k) {
      const auto& nk = basis.kernel[k];
      for (int e = 0; e < nk.count; ++e) {
        const int a = nk.row[e], c = nk.col[e];
        A(j * kQ + a, k) += nk.val[e] * v[j][c];
        if (a != c) A(j * kQ + c, k) += nk.val[e] * v[j][a];
      }
    }
    r.template segment<kQ>(j * kQ) = B * v[j];
    Eigen::Matrix<double, kQ, V> J = Eigen::Matrix<double, kQ, V>::Zero();
    for (int i = 0; i < kQ; ++i) {
      J(i, basis.quad[i][0]) += qs[j][basis.quad[i][1]];
      J(i, basis.quad[i][1]) += qs[j][basis.quad[i][0]];
    }
    R.template block<kQ, kQ>(j * kQ, j * kQ) = J * J.transpose();
  }
  if constexpr (P == 2) {
    Eigen::Matrix<double, kR, 1> w;
    w << v[1], -v[0];
    R += w * w.transpose();
  }
  Eigen::LLT<Eigen::Matrix<double, kR, kR>> mch(A * A.transpose() + R);
  if (mch.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, kK, 1> delta = -(A.transpose() * mch.solve(r));
  for (int k = 0; k < kK; ++k) {
    const auto& nk = basis.kernel[k];
    for (int e = 0; e < nk.count; ++e) {
      const int a = nk.row[e], c = nk.col[e];
      B(a, c) += delta[k] * nk.val[e];
      if (a != c) B(c, a) += delta[k] * nk.val[e];
    }
  }
  return true;
}

// The bound of the header comment for a B whose PSD-ness (lambda_min(B) >= -tau) is proven by the
// caller: LB = f - tau - ||e||_1, e the coefficient residual of p - f |q|^4 - v^T B v.
template <int V>
ProjectionCertificate<V> bound_from_gram(
    const QuarticForm<V>& p, double f,
    const Eigen::Matrix<double, FormBasis<V>::kQuad, FormBasis<V>::kQuad>& B, double tau) {
  const FormBasis<V>& basis = FormBasis<V>::get();
  ProjectionCertificate<V> out;
  out.B = B;
  const auto e = (p.coefficients() - f * basis.h - basis.coefficients(B)).eval();
  out.lower_bound = f - tau - e.cwiseAbs().sum();
  out.ok = std::isfinite(out.lower_bound);
  return out;
}

// The proof: B PSD (shifted Cholesky) and the rigorous bound of the header comment.
template <int V>
ProjectionCertificate<V> verify_gram(
    const QuarticForm<V>& p, double f,
    const Eigen::Matrix<double, FormBasis<V>::kQuad, FormBasis<V>::kQuad>& B) {
  using MatQ = Eigen::Matrix<double, FormBasis<V>::kQuad, FormBasis<V>::kQuad>;
  const double norm = B.norm();
  const double tau = 1e-12 * norm, margin = 1e-13 * norm;
  Eigen::LLT<MatQ> ch(B + (tau - margin) * MatQ::Identity());
  if (ch.info() != Eigen::Success) return {};
  return bound_from_gram<V>(p, f, B, tau);
}

template <int V, int P>
ProjectionCertificate<V> certify_by_projection(
    const QuarticForm<V>& p, const std::array<Eigen::Matrix<double, V, 1>, P>& qs, double f,
    Eigen::Matrix<double, FormBasis<V>::kQuad, FormBasis<V>::kQuad> B0) {
  if (!project_gram<V, P>(qs, B0)) return {};
  return verify_gram<V>(p, f, B0);
}

// The frame of the closed form: Q the Householder reflection with Q e_0 = q1 (the identity when
// q1 = e_0), and T with v(Q s) = T v(s). T^T H T = H (Q orthogonal, H the Frobenius metric of v),
// so T^-1 = H^-1 T^T H and a Gram matrix B' in s is W B' W^T in q, W = H T H^-1.
template <int V>
Eigen::Matrix<double, FormBasis<V>::kQuad, FormBasis<V>::kQuad> householder_frame(
    const Eigen::Matrix<double, V, 1>& q1) {
  constexpr int kQ = FormBasis<V>::kQuad;
  constexpr auto kP = quad_pairs<V>();
  Eigen::Matrix<double, V, 1> u = q1;
  u[0] -= 1.0;
  Eigen::Matrix<double, V, V> Q = Eigen::Matrix<double, V, V>::Identity();
  const double uu = u.squaredNorm();
  if (uu > 1e-30) Q -= (2.0 / uu) * u * u.transpose();
  Eigen::Matrix<double, kQ, kQ> T;
  for (int j = 0; j < kQ; ++j)
    for (int i = 0; i < kQ; ++i) {
      const int a = kP[i][0], b = kP[i][1], c = kP[j][0], d = kP[j][1];
      T(i, j) = c == d ? Q(a, c) * Q(b, c) : Q(a, c) * Q(b, d) + Q(a, d) * Q(b, c);
    }
  return T;
}

// In the frame (v(q1) = e_00), moves the row of e_00 off it: B(00, ab) goes to (0a, 0b), which
// produces the same monomial s_0^2 s_a s_b (the least-norm projection there: six multipliers,
// one entry each). The row's remaining entries (value and gradient, zero at a critical point)
// are left for the caller to drop: they are rounding, which the residual of the bound accounts
// for.
template <int V>
void move_first_row(Eigen::Matrix<double, FormBasis<V>::kQuad, FormBasis<V>::kQuad>& B) {
  const auto& qi = FormBasis<V>::get().quad_index;
  for (int a = 1; a < V; ++a)
    for (int b = a; b < V; ++b) {
      const double g = B(0, qi[a][b]);
      if (a == b) {
        B(qi[0][a], qi[0][a]) += 2.0 * g;
      } else {
        B(qi[0][a], qi[0][b]) += g;
        B(qi[0][b], qi[0][a]) += g;
      }
    }
}

// The closed-form start, at the minimiser q_1. In coordinates s with q = Q s (Q the Householder
// reflection swapping e_0 and q_1), v(q_1) becomes e_00, and |s|^4 gets the Gram matrix
//   K(00,00) = 1, K(0a,0a) = 2, K(aa,aa) = 1, K(aa,bb) = -1, K(ab,ab) = 4   (a != b > 0);
// the start is G0' - f K (G0' = p's Gram matrix in s), projected in s-coordinates (where the
// least-norm correction only clears the row of e_00: six multipliers, each one entry), then
// mapped back and verified in q. Why this K: G0 = L^T P L vanishes on m = (the v-vector of
// |q|^2) (rotation entries do not see |q|^2), so every start built on the Gram matrix H of
// |q|^4 has m^T B0 m < 0 whatever the kernel conditions; K's negative (aa,bb) entries make it
// positive. K is invariant under rotations fixing e_0, so the choice of Q does not matter.
template <int V>
ProjectionCertificate<V> certify_minimum(const QuarticForm<V>& p, const Eigen::Matrix<double, V, 1>& q1,
                                         double f) {
  using Basis = FormBasis<V>;
  constexpr int kQ = Basis::kQuad;
  using MatQ = Eigen::Matrix<double, kQ, kQ>;
  const Basis& basis = Basis::get();
  MatQ K = MatQ::Zero();
  for (int i = 0; i < kQ; ++i) {
    const int a = basis.quad[i][0], b = basis.quad[i][1];
    K(i, i) = a == 0 ? (b == 0 ? 1.0 : 2.0) : (a == b ? 1.0 : 4.0);
  }
  for (int a = 1; a < V; ++a)
    for (int b = 1; b < V; ++b)
      if (a != b) K(basis.quad_index[a][a], basis.quad_index[b][b]) = -1.0;
  const MatQ T = householder_frame<V>(q1);
  // (lazyProduct: coefficient-based at this fixed size; the default product takes Eigen's blocked
  // GEMM, whose packing dominated the n = 50 solve's fixed part.)
  const MatQ GT = p.G.lazyProduct(T);
  MatQ B = T.transpose().lazyProduct(GT) - f * K;
  move_first_row<V>(B);
  B.row(0).setZero();
  B.col(0).setZero();
  const auto hd = basis.H.diagonal();
  const MatQ W = hd.asDiagonal() * T * hd.cwiseInverse().asDiagonal();
  const MatQ BW = B.lazyProduct(W.transpose());
  return verify_gram<V>(p, f, W.lazyProduct(BW).eval());
}

// The sizes the library uses (V = 4: Algorithm 1; V = 3: the slices), compiled once each in
// sos/certificate.cc: every other file links to those instead of instantiating them again
// (each instantiation costs seconds of compile time, more in a file with many others).
#define SOSPNP_CERTIFICATE_INSTANCES(EXTERN)                                                                 \
  EXTERN template ProjectionCertificate<4> bound_from_gram<4>(const QuarticForm<4>&, double,                 \
                                                              const Eigen::Matrix<double, 10, 10>&, double); \
  EXTERN template ProjectionCertificate<3> bound_from_gram<3>(const QuarticForm<3>&, double,                 \
                                                              const Eigen::Matrix<double, 6, 6>&, double);   \
  EXTERN template ProjectionCertificate<4> verify_gram<4>(const QuarticForm<4>&, double,                     \
                                                          const Eigen::Matrix<double, 10, 10>&);             \
  EXTERN template ProjectionCertificate<3> verify_gram<3>(const QuarticForm<3>&, double,                     \
                                                          const Eigen::Matrix<double, 6, 6>&);               \
  EXTERN template ProjectionCertificate<4> certify_by_projection<4, 1>(                                      \
      const QuarticForm<4>&, const std::array<Eigen::Matrix<double, 4, 1>, 1>&, double,                      \
      Eigen::Matrix<double, 10, 10>);                                                                        \
  EXTERN template ProjectionCertificate<4> certify_by_projection<4, 2>(                                      \
      const QuarticForm<4>&, const std::array<Eigen::Matrix<double, 4, 1>, 2>&, double,                      \
      Eigen::Matrix<double, 10, 10>);                                                                        \
  EXTERN template ProjectionCertificate<3> certify_by_projection<3, 1>(                                      \
      const QuarticForm<3>&, const std::array<Eigen::Matrix<double, 3, 1>, 1>&, double,                      \
      Eigen::Matrix<double, 6, 6>);                                                                          \
  EXTERN template Eigen::Matrix<double, 10, 10> householder_frame<4>(const Eigen::Matrix<double, 4, 1>&);    \
  EXTERN template Eigen::Matrix<double, 6, 6> householder_frame<3>(const Eigen::Matrix<double, 3, 1>&);      \
  EXTERN template ProjectionCertificate<4> certify_minimum<4>(const QuarticForm<4>&,                         \
                                                              const Eigen::Matrix<double, 4, 1>&, double);   \
  EXTERN template ProjectionCertificate<3> certify_minimum<3>(const QuarticForm<3>&,                         \
                                                              const Eigen::Matrix<double, 3, 1>&, double);
SOSPNP_CERTIFICATE_INSTANCES(extern)

}  // namespace sospnp::detail
