// The closed-form certificate for a quartic with a mirror-twin symmetry (planar PnP scenes):
//
//   p(T q) = p(q),  T q = q (x) (0, n)  (Hamilton product, n a unit 3-vector, T^2 = -I),
//   find B = a Gram matrix of p - f |q|^4, PSD, with B v(q1) = B v(T q1) = 0,
//
// for a minimiser q1 with value f of p on S^3 (Algorithm 1 of Keren, Osadchy, Shahar, Sensors
// 2023, certified at its optimum; NOTES.md sections 5 and 9). Planar scenes have this symmetry
// exactly (R X depends on the two columns of R that span the plane, and (R, t) ->
// (R Rot(n, pi), -t) maps X_cam to -X_cam), so both twins are minimisers and the rank-one
// closed form of certificate.h cannot apply.
//
// Construction. In the orthonormal frame s of Q = [q1, T q1, u, T u] (u any unit vector
// orthogonal to q1 and T q1) T becomes J s = (-s1, s0, -s3, s2), i.e. multiplication by i of
// alpha = s0 + i s1 and beta = s2 + i s3. The quadratics split into J's +1 eigenspace
// (|alpha|^2, |beta|^2, alpha conj(beta)) and its -1 eigenspace
//   y(s) = (Re alpha^2, Im alpha^2, Re alpha beta, Im alpha beta, Re beta^2, Im beta^2),
// the entries of the two in-plane columns of R(q), up to a fixed orthogonal change. So p is a
// quadratic form in y alone, p = y^T G_ y; so is |q|^4 = |alpha^2|^2 + 2 |alpha beta|^2 +
// |beta^2|^2 (Gram diag(1, 1, 2, 2, 1, 1)); and the only quadratic forms in y that vanish
// identically are Re and Im of alpha^2 beta^2 - (alpha beta)^2. A Gram matrix of p - f |q|^4
// that lives on y alone is therefore
//   B_ = G_ - f diag(1, 1, 2, 2, 1, 1) + l1 N_re + l2 N_im,
// and B_ y(q1) = 0 (y(q1) = e_0) fixes it uniquely: entries (0, 0..3) of B_ are p - f|q|^4's
// value and gradient at q1 (zero at a critical point with value f, rounding otherwise: dropped,
// the residual of the bound accounts for them), entries (0, 4) and (0, 5) are cleared by l1, l2.
// B = E^T B_ E (E: y as a function of v(q)) vanishes on the whole +1 eigenspace, so v(q1) and
// v(T q1) (whose +1 parts coincide and whose y parts are +-e_0) are in its kernel. No free
// parameter remains: if B_ is not PSD (seen on few-point scenes with large noise, where the
// optimum needs the +1 block) the caller goes on with the interior-point method.
//
// The proof is certificate.h's verify_gram on the 10 x 10 B in q's coordinates: shifted
// Cholesky and LB = f - tau - ||e||_1 with e the coefficient residual of p - f |q|^4 - v^T B v
// against p's own coefficients, so any asymmetry of p (rounding, a nearly planar scene) only
// lowers the bound; nothing here is assumed for the rigour.
// Input: p with the symmetry (up to rounding), q1 unit and polished, n unit, f = p(q1).
// No heap allocation.
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "sos/certificate.h"
#include "sos/gram.h"
#include "sos/quartic.h"

namespace sospnp::detail {

// T q = q (x) (0, n): the mirror twin of a planar scene's rotation, R(T q) = R(q) Rot(n, pi).
inline Eigen::Vector4d twin_map(const Eigen::Vector4d& q, const Eigen::Vector3d& n) {
  const Eigen::Vector3d u = q.tail<3>();
  Eigen::Vector4d t;
  t[0] = -u.dot(n);
  t.tail<3>() = q[0] * n + u.cross(n);
  return t;
}

inline ProjectionCertificate<4> certify_twin_minimum(const Quartic4& p, const Eigen::Vector4d& q1,
                                                     const Eigen::Vector3d& n, double f) {
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  const Basis4& basis = Basis4::get();
  const auto& qi = basis.quad_index;
  // The frame: u from the coordinate axis least covered by q1, q2 (|u|^2 >= 1/2 before scaling).
  const Eigen::Vector4d q2 = twin_map(q1, n);
  int k = 0;
  for (int a = 1; a < 4; ++a)
    if (q1[a] * q1[a] + q2[a] * q2[a] < q1[k] * q1[k] + q2[k] * q2[k]) k = a;
  Eigen::Vector4d u = -q1[k] * q1 - q2[k] * q2;
  u[k] += 1.0;
  u.normalize();
  Eigen::Matrix4d Q;
  Q << q1, q2, u, twin_map(u, n);
  // y_j(q) = q^T Y_j q with Y_j symmetric, in s = Q^T q; E(j, .) its coefficients on v(q) and
  // F(., j) the v-coordinates (entries (a, b), a <= b) of the dual matrix Z_j, with v(q) =
  // sum_j y_j(q) F(., j) + (+1 part) for every q, so that p = y^T (F^T G F) y (G's +1 block and
  // its coupling to y vanish under the symmetry).
  // Terms (c, d, coef): y_j = sum coef * s_c s_d; s_c s_d = q^T sym(Q_c Q_d^T) q. The dual
  // matrix of y_j in s has entries +-1/2 at (c, d) and (d, c); mapped to q it is Z_j.
  static constexpr int kTerms[6][2][3] = {{{0, 0, 1}, {1, 1, -1}}, {{0, 1, 2}, {0, 1, 0}},
                                          {{0, 2, 1}, {1, 3, -1}}, {{0, 3, 1}, {1, 2, 1}},
                                          {{2, 2, 1}, {3, 3, -1}}, {{2, 3, 2}, {2, 3, 0}}};
  Eigen::Matrix<double, 6, 10> E;
  Eigen::Matrix<double, 10, 6> F;
  for (int j = 0; j < 6; ++j) {
    Eigen::Matrix4d Y = Eigen::Matrix4d::Zero(), Z = Eigen::Matrix4d::Zero();
    for (int t = 0; t < 2; ++t) {
      const int c = kTerms[j][t][0], d = kTerms[j][t][1], coef = kTerms[j][t][2];
      if (coef == 0) continue;
      const Eigen::Matrix4d S = 0.5 * (Q.col(c) * Q.col(d).transpose() + Q.col(d) * Q.col(c).transpose());
      Y += coef * S;
      Z += ((c == d ? 0.5 : 1.0) * (coef > 0 ? 1.0 : -1.0)) * S;
    }
    for (int a = 0; a < 4; ++a)
      for (int b = a; b < 4; ++b) {
        E(j, qi[a][b]) = a == b ? Y(a, a) : 2.0 * Y(a, b);
        F(qi[a][b], j) = Z(a, b);
      }
  }
  const Mat6 G = F.transpose() * p.G * F;
  Mat6 N1 = Mat6::Zero(), N2 = Mat6::Zero();  // Re, Im of alpha^2 beta^2 - (alpha beta)^2
  N1(0, 4) = N1(4, 0) = 0.5;
  N1(1, 5) = N1(5, 1) = -0.5;
  N1(2, 2) = -1.0;
  N1(3, 3) = 1.0;
  N2(0, 5) = N2(5, 0) = 0.5;
  N2(1, 4) = N2(4, 1) = 0.5;
  N2(2, 3) = N2(3, 2) = -1.0;
  Mat6 B = G;
  const double hm[6] = {1, 1, 2, 2, 1, 1};
  for (int j = 0; j < 6; ++j) B(j, j) -= f * hm[j];
  B += (-2.0 * B(0, 4)) * N1 + (-2.0 * B(0, 5)) * N2;
  B.row(0).setZero();
  B.col(0).setZero();
  return verify_gram<4>(p, f, (E.transpose() * B * E).eval());
}

}  // namespace sospnp::detail
