// The face search of face_certificate.h (the slices' certificate): see the header for the method.
#include "sos/face_certificate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "linalg/small_dense.h"
#include "sos/gram.h"
#include "sos/sdp.h"

namespace sospnp::detail {

namespace face_detail {

// The free directions on the 5x5 block, indices of v without e_00 (01, 02, 11, 12, 22 -> 0..4):
// each F_j = v_a S_a + v_b S_b with S = E_rc + E_cr (r != c) or E_rr.
struct Term {
  int r, c;
  double v;
};
constexpr std::array<std::array<Term, 2>, 3> kFree = {{
    {{{2, 4, 1.0}, {3, 3, -2.0}}},  // s1^2 s2^2:   2 B(11,22) + B(12,12)
    {{{2, 1, 1.0}, {0, 3, -1.0}}},  // s0 s1^2 s2:  2 B(11,02) + 2 B(01,12)
    {{{4, 0, 1.0}, {1, 3, -1.0}}},  // s0 s1 s2^2:  2 B(22,01) + 2 B(02,12)
}};

inline void add_free(small::Mat<5>& Z, const Eigen::Vector3d& mu) {
  for (int j = 0; j < 3; ++j)
    for (const Term& e : kFree[j]) {
      Z(e.r, e.c) += mu[j] * e.v;
      if (e.r != e.c) Z(e.c, e.r) += mu[j] * e.v;
    }
}

// tr(Y S_e), tr(Y S_e Y S_f) for Y symmetric.
inline double tr1(const small::Mat<5>& Y, const Term& e) { return (e.r == e.c ? 1.0 : 2.0) * Y(e.r, e.c); }
inline double tr2(const small::Mat<5>& Y, const Term& e, const Term& f) {
  const int a = e.r, b = e.c, c = f.r, d = f.c;
  if (a == b && c == d) return Y(a, c) * Y(a, c);
  if (a == b) return 2.0 * Y(a, c) * Y(a, d);
  if (c == d) return 2.0 * Y(a, c) * Y(b, c);
  return 2.0 * (Y(a, d) * Y(b, c) + Y(a, c) * Y(b, d));
}

// Closed-form start in s' (certify_minimum's G' - f K, in the frame T), the e_00 row moved to
// (0a, 0b): its lower 5 x 5 block.
inline small::Mat<5> start_block(const QuarticForm<3>& p, const Eigen::Matrix<double, 6, 6>& T, double f) {
  const FormBasis<3>& basis = FormBasis<3>::get();
  const auto& qi = basis.quad_index;
  Eigen::Matrix<double, 6, 6> B, P;
  small::mul<6>(p.G, T, P);  // P = G T, then B = T^T P (symmetric)
  for (int j = 0; j < 6; ++j)
    for (int i = 0; i <= j; ++i) B(i, j) = B(j, i) = T.col(i).dot(P.col(j));
  for (int i = 0; i < 6; ++i) {
    const int a = basis.quad[i][0], b = basis.quad[i][1];
    B(i, i) -= f * (a == 0 ? (b == 0 ? 1.0 : 2.0) : (a == b ? 1.0 : 4.0));
  }
  B(qi[1][1], qi[2][2]) += f;
  B(qi[2][2], qi[1][1]) += f;
  move_first_row<3>(B);
  return B.bottomRightCorner<5, 5>();
}

// Gershgorin's lower bound of lambda_min(Z): min_i Z_ii - sum_{j != i} |Z_ij|.
inline double gershgorin_lower(const small::Mat<5>& Z) {
  double t = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 5; ++i) {
    double r = 0;
    for (int j = 0; j < 5; ++j)
      if (j != i) r += std::abs(Z(i, j));
    t = std::min(t, Z(i, i) - r);
  }
  return t;
}

// Gradient g and Hessian H of phi = -kappa t - log det Z in (mu, t), Y = Z^-1.
inline void barrier_derivatives(const small::Mat<5>& Y, double kappa, Eigen::Vector4d& g,
                                Eigen::Matrix4d& H) {
  for (int j = 0; j < 3; ++j) {
    double gj = 0, hjt = 0;
    for (const auto& e : kFree[j]) {
      gj += e.v * tr1(Y, e);
      // tr(Y^2 S_e)
      const double y2 = Y.col(e.r).dot(Y.col(e.c));
      hjt += e.v * (e.r == e.c ? 1.0 : 2.0) * y2;
    }
    g[j] = -gj;
    H(j, 3) = H(3, j) = -hjt;
    for (int k = j; k < 3; ++k) {
      double h = 0;
      for (const auto& e : kFree[j])
        for (const auto& d : kFree[k]) h += e.v * d.v * tr2(Y, e, d);
      H(j, k) = H(k, j) = h;
    }
  }
  g[3] = Y.trace() - kappa;
  H(3, 3) = Y.squaredNorm();
}

// The certificate in q from the face point Z (positive definite, proven by a Cholesky factor of
// Z - target I).
inline ProjectionCertificate<3> certificate_in_q(const QuarticForm<3>& p, double f,
                                                 const Eigen::Matrix<double, 6, 6>& T,
                                                 const small::Mat<5>& Z) {
  const FormBasis<3>& basis = FormBasis<3>::get();
  Eigen::Matrix<double, 6, 6> B;
  // Back to q: B = W [0 0; 0 Z] W^T with W = H T H^-1; only W's last five columns meet Z.
  // The proof that B is PSD is the Cholesky factorisation above: it succeeded for Z - target I,
  // so Z >= (target - its rounding, about 1e-15 scale) I > 0, and W Z W^T is PSD by congruence.
  // The computed product differs from it by at most gamma |Wc| |Z| |Wc|^T entrywise (Higham,
  // "Accuracy and Stability of Numerical Algorithms", s. 3.5; gamma <= 2 gamma_5 ~ 1.1e-15 for
  // two products of inner size 5), whose spectral norm is at most ||Wc||_F^2 ||Z||_F: with
  // gamma taken as 1e-14, tau = 1e-14 ||Wc||_F^2 ||Z||_F bounds lambda_min(B) from below, and
  // bound_from_gram does the rest (no second factorisation in q).
  const auto hd = basis.H.diagonal();
  Eigen::Matrix<double, 6, 5> Wc, R;
  for (int j = 0; j < 5; ++j)
    for (int i = 0; i < 6; ++i) Wc(i, j) = hd[i] * T(i, j + 1) / hd[j + 1];
  R.noalias() = Wc.lazyProduct(Z);
  for (int j = 0; j < 6; ++j)
    for (int i = 0; i <= j; ++i) B(i, j) = B(j, i) = R.row(i).dot(Wc.row(j));
  const double tau = 1e-14 * Wc.squaredNorm() * Z.norm();
  return bound_from_gram<3>(p, f, B, tau);
}

}  // namespace face_detail

ProjectionCertificate<3> certify_on_face(const QuarticForm<3>& p, const Eigen::Vector3d& s1, double f,
                                         Eigen::Vector3d& mu, int max_steps) {
  using MatQ = Eigen::Matrix<double, 6, 6>;
  using Mat5 = small::Mat<5>;

  // The frame of certify_minimum (certificate.h): a Gram matrix B' in s is W B' W^T in q.
  const MatQ T = householder_frame<3>(s1);
  const Mat5 B5 = face_detail::start_block(p, T, f);

  double scale = 0;
  for (int i = 0; i < 5; ++i) scale = std::max(scale, std::abs(B5(i, i)));
  scale = std::max(scale, 1e-300);
  const double target = 1e-6 * scale;
  const auto build = [&](const Eigen::Vector3d& m, double t, Mat5& Z) {
    Z = B5;
    face_detail::add_free(Z, m);
    for (int i = 0; i < 5; ++i) Z(i, i) -= t;
  };
  Mat5 Z, Li, Y;
  small::Chol<5> L;
  build(mu, target, Z);
  bool found = small::cholesky<5>(Z, L);  // the start closes
  int steps = 0;
  double t = target;
  if (!found) {
    // Start below a Gershgorin bound of lambda_min(B5(mu)), so B5(mu) - t I is positive definite.
    build(mu, 0.0, Z);
    t = face_detail::gershgorin_lower(Z) - 1e-3 * scale;
    build(mu, t, Z);
    double kappa = -1;
    if (small::cholesky<5>(Z, L)) {
      for (; steps < max_steps && !found; ++steps) {
        small::lower_inverse<5>(L, Li);
        small::inverse_from_linv<5>(Li, Y);
        if (kappa < 0) kappa = Y.trace();  // central in t at the start
        Eigen::Vector4d g;
        Eigen::Matrix4d H;
        face_detail::barrier_derivatives(Y, kappa, g, H);
        small::Chol<4> Lh;
        if (!small::cholesky<4>(H, Lh)) break;
        small::Vec<4> dx;
        const small::Mat<4> Ut = Lh.Ls.transpose();
        small::solve_llt<4>(Lh, Ut, -g, dx);
        const double lam = std::sqrt(std::max(0.0, -g.dot(dx)));
        // Damped Newton (self-concordance keeps the damped step inside the domain; the
        // Cholesky check guards against rounding).
        double alpha = lam > 0.25 ? 1.0 / (1.0 + lam) : 1.0;
        const double t_prev = t;
        bool ok = false;
        for (int ls = 0; ls < 20 && !ok; ++ls, alpha *= 0.5) {
          const Eigen::Vector3d mn = mu + alpha * dx.head<3>();
          const double tn = t + alpha * dx[3];
          build(mn, tn, Z);
          if (small::cholesky<5>(Z, L)) {
            mu = mn;
            t = tn;
            ok = true;
          }
        }
        if (!ok) break;
        found = t >= target;
        if (found) continue;
        // Stalled (t converges to max t < target), or the path bound: near the central point,
        // max t <= t + (5 + lam (lam + sqrt 5) / (1 - lam)) / kappa.
        if (steps >= 1 && t - t_prev < 0.1 * (target - t)) break;
        if (lam < 0.95 && t + (5.0 + lam * (lam + 2.3) / (1.0 - lam)) / kappa < target) break;
        kappa *= 4.0;
      }
    }
  }
  if (!found) return {};
  build(mu, 0.0, Z);
  return face_detail::certificate_in_q(p, f, T, Z);
}

}  // namespace sospnp::detail
