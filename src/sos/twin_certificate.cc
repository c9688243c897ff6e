// The mirror-twin certificate of twin_certificate.h (planar scenes): see the header for the
// construction.
#include "sos/twin_certificate.h"

#include <cmath>

#include "sos/gram.h"

namespace sospnp::detail {

ProjectionCertificate<4> certify_twin_minimum(const Quartic4& p, const Eigen::Vector4d& q1,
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
