// P3P minimal solver (our own derivation in the manner of Lambda Twist, Persson & Nordberg,
// ECCV 2018).
//
// Unknown depths L = (l1, l2, l3) with l_i u_i = R X_i + t. Rigidity gives, with
// b_ij = u_i . u_j and a_ij = |X_i - X_j|^2,   L^T M_ij L = a_ij,
//   M_12 = [[1, -b12, 0], [-b12, 1, 0], [0, 0, 0]] (and likewise M_13, M_23).
// Eliminating the scale: L^T D1 L = 0 and L^T D2 L = 0 with D1 = a23 M12 - a12 M23 and
// D2 = a23 M13 - a13 M23: two conics in the projective plane of L. A degenerate member
// D0 = D1 + g D2 of their pencil (det D0 = 0: a cubic in g) that is a real line pair contains
// all real intersections; D0 = s_a e_a e_a^T + s_b e_b e_b^T with s_a s_b < 0 gives the lines
// (e_a -/+ sqrt(-s_b / s_a) e_b) . L = 0. On each line the restricted conic is a binary
// quadratic (two directions), and a_ij fixes the scale. The depths are polished by Gauss-Newton
// on the three rigidity equations and the pose follows by rigid alignment (the triangles'
// orthonormal frames: align()).
#include "sospnp/p3p.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "linalg/symmetric_eigen.h"

namespace sospnp {

namespace {

// Real roots of c3 g^3 + c2 g^2 + c1 g + c0, Newton-polished.
int real_cubic_roots(double c3, double c2, double c1, double c0, double roots[3]) {
  const double scale = std::max({std::abs(c3), std::abs(c2), std::abs(c1), std::abs(c0)});
  if (!(scale > 0)) return 0;
  int n = 0;
  if (std::abs(c3) < 1e-12 * scale) {
    if (std::abs(c2) < 1e-12 * scale) {
      if (std::abs(c1) > 0) roots[n++] = -c0 / c1;
    } else {
      const double disc = c1 * c1 - 4 * c2 * c0;
      if (disc >= 0) {
        const double s = std::sqrt(disc);
        const double qq = -0.5 * (c1 + (c1 >= 0 ? s : -s));
        roots[n++] = qq / c2;
        if (qq != 0) roots[n++] = c0 / qq;
      }
    }
  } else {
    const double a = c2 / c3, b = c1 / c3, c = c0 / c3;
    const double p = b - a * a / 3.0;
    const double q = 2.0 * a * a * a / 27.0 - a * b / 3.0 + c;
    const double disc = 0.25 * q * q + p * p * p / 27.0;
    if (disc > 0) {
      const double s = std::sqrt(disc);
      roots[n++] = std::cbrt(-0.5 * q + s) + std::cbrt(-0.5 * q - s) - a / 3.0;
    } else if (p < 0) {
      const double r = 2.0 * std::sqrt(-p / 3.0);
      const double arg = std::clamp(3.0 * q / (p * r), -1.0, 1.0);
      const double phi = std::acos(arg) / 3.0;
      for (int k = 0; k < 3; ++k) roots[n++] = r * std::cos(phi - 2.0 * M_PI * k / 3.0) - a / 3.0;
    } else {
      roots[n++] = -a / 3.0;  // triple root
    }
  }
  for (int k = 0; k < n; ++k) {
    double g = roots[k];
    for (int it = 0; it < 3; ++it) {
      const double f = ((c3 * g + c2) * g + c1) * g + c0;
      const double d = (3 * c3 * g + 2 * c2) * g + c1;
      if (!(std::abs(d) > 0)) break;
      const double gn = g - f / d;
      if (!std::isfinite(gn)) break;
      g = gn;
    }
    roots[k] = g;
  }
  return n;
}

// Coefficients of det(A + g B) = det A + g tr(adj(A) B) + g^2 tr(A adj(B)) + g^3 det B.
Eigen::Matrix3d adjugate(const Eigen::Matrix3d& M) {
  Eigen::Matrix3d adj;
  adj(0, 0) = M(1, 1) * M(2, 2) - M(1, 2) * M(2, 1);
  adj(0, 1) = M(0, 2) * M(2, 1) - M(0, 1) * M(2, 2);
  adj(0, 2) = M(0, 1) * M(1, 2) - M(0, 2) * M(1, 1);
  adj(1, 0) = M(1, 2) * M(2, 0) - M(1, 0) * M(2, 2);
  adj(1, 1) = M(0, 0) * M(2, 2) - M(0, 2) * M(2, 0);
  adj(1, 2) = M(0, 2) * M(1, 0) - M(0, 0) * M(1, 2);
  adj(2, 0) = M(1, 0) * M(2, 1) - M(1, 1) * M(2, 0);
  adj(2, 1) = M(0, 1) * M(2, 0) - M(0, 0) * M(2, 1);
  adj(2, 2) = M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0);
  return adj;
}

Eigen::Matrix3d pair_matrix(int i, int j, double b) {
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  M(i, i) = 1.0;
  M(j, j) = 1.0;
  M(i, j) = -b;
  M(j, i) = -b;
  return M;
}

// An orthonormal frame of the triangle a, b, c (columns: the unit edge a->b, the in-plane
// normal to it, the triangle's unit normal).
Eigen::Matrix3d triangle_frame(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  Eigen::Matrix3d F;
  F.col(0) = (b - a).normalized();
  F.col(2) = F.col(0).cross(c - a).normalized();
  F.col(1) = F.col(2).cross(F.col(0));
  return F;
}

// The rotation taking the triangle X to the triangle P (the camera-frame points l_i u_i) and the
// translation of the centroids. The depths solve the rigidity equations (polished to rounding),
// so P is a rigid copy of X and its frame is X's rotated: R = F_P F_X^T, a rotation by
// construction (no SVD: the Kabsch alignment of three points cost half of the solver's time).
bool align(const Eigen::Matrix3d& X, const Eigen::Matrix3d& P, Pose& pose) {
  const Eigen::Vector3d xm = X.rowwise().mean(), pm = P.rowwise().mean();
  pose.R =
      triangle_frame(P.col(0), P.col(1), P.col(2)) * triangle_frame(X.col(0), X.col(1), X.col(2)).transpose();
  pose.t = pm - pose.R * xm;
  return pose.R.allFinite() && pose.t.allFinite();
}

// The data of Eq. (rigidity): b_ij = u_i . u_j, a_ij = |X_i - X_j|^2, the conics D1, D2.
struct Rigidity {
  double b12, b13, b23, a12, a13, a23, amax;
  Eigen::Matrix3d M12, M13, M23, D1, D2;
  // The three rigidity equations L^T M_ij L - a_ij at l.
  Eigen::Vector3d residual(const Eigen::Vector3d& l) const {
    return Eigen::Vector3d(l[0] * l[0] - 2 * b12 * l[0] * l[1] + l[1] * l[1] - a12,
                           l[0] * l[0] - 2 * b13 * l[0] * l[2] + l[2] * l[2] - a13,
                           l[1] * l[1] - 2 * b23 * l[1] * l[2] + l[2] * l[2] - a23);
  }
};

// The degenerate member D0 = s_a e_a e_a^T + s_b e_b e_b^T of the pencil: the real root of
// det(D1 + g D2) whose D0 is the best-conditioned real line pair. False if none is.
struct LinePair {
  Eigen::Vector3d ea = Eigen::Vector3d::Zero(), eb = Eigen::Vector3d::Zero();
  double sa = 0, sb = 0;
};

bool line_pair(const Eigen::Matrix3d& D1, const Eigen::Matrix3d& D2, LinePair& lp) {
  double roots[3];
  const int nr = real_cubic_roots(D2.determinant(), (D1 * adjugate(D2)).trace(), (adjugate(D1) * D2).trace(),
                                  D1.determinant(), roots);
  double best_score = 0.0;
  for (int k = 0; k < nr; ++k) {
    const Eigen::Matrix3d D0 = D1 + roots[k] * D2;
    const detail::SymmetricEigen<3> es = detail::symmetric_eigen<3>(D0);
    const Eigen::Vector3d ev = es.values;
    int i0 = 0;
    for (int j = 1; j < 3; ++j)
      if (std::abs(ev[j]) < std::abs(ev[i0])) i0 = j;
    const int ia = (i0 + 1) % 3, ib = (i0 + 2) % 3;
    if (!(ev[ia] * ev[ib] < 0)) continue;
    const double score =
        std::min(std::abs(ev[ia]), std::abs(ev[ib])) / std::max(std::abs(ev[ia]), std::abs(ev[ib]));
    const double sep = std::min(std::abs(ev[ia]), std::abs(ev[ib])) / (std::abs(ev[i0]) + 1e-300);
    if (sep < 1.0) continue;
    if (score > best_score) {
      best_score = score;
      lp.ea = es.vectors.col(ia);
      lp.eb = es.vectors.col(ib);
      lp.sa = ev[ia];
      lp.sb = ev[ib];
    }
  }
  return best_score > 0;
}

// The positive depths on the lines of the pair: on each line (a plane nrm^T L = 0) the
// restricted conic is a binary quadratic (two directions), and the pair with the largest
// distance fixes the scale.
std::vector<Eigen::Vector3d> depths_on_lines(const Rigidity& g, const LinePair& lp) {
  const Eigen::Matrix3d* Ms = &g.M12;
  double as = g.a12;
  if (g.a13 >= as) {
    Ms = &g.M13;
    as = g.a13;
  }
  if (g.a23 >= as) {
    Ms = &g.M23;
    as = g.a23;
  }
  const double s = std::sqrt(-lp.sb / lp.sa);
  std::vector<Eigen::Vector3d> depths;
  for (int sign = -1; sign <= 1; sign += 2) {
    const Eigen::Vector3d nrm = (lp.ea + sign * s * lp.eb).normalized();
    // orthonormal basis of the plane nrm^T L = 0
    Eigen::Vector3d v1 = std::abs(nrm[0]) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    v1 = (v1 - nrm.dot(v1) * nrm).normalized();
    const Eigen::Vector3d v2 = nrm.cross(v1);
    Eigen::Matrix<double, 3, 2> V;
    V << v1, v2;
    Eigen::Matrix2d C1 = V.transpose() * g.D1 * V, C2 = V.transpose() * g.D2 * V;
    const Eigen::Matrix2d C = C1.norm() >= C2.norm() ? C1 : C2;
    const double c00 = C(0, 0), c01 = 0.5 * (C(0, 1) + C(1, 0)), c11 = C(1, 1);
    double disc = c01 * c01 - c00 * c11;
    const double cs = c00 * c00 + c01 * c01 + c11 * c11;
    if (disc < 0) {
      if (disc > -1e-12 * cs)
        disc = 0;
      else
        continue;
    }
    const double sq = std::sqrt(disc);
    for (int r = -1; r <= 1; r += 2) {
      double alpha, beta;
      if (std::abs(c00) >= std::abs(c11)) {
        alpha = -c01 + r * sq;
        beta = c00;
      } else {
        alpha = c11;
        beta = -c01 + r * sq;
      }
      Eigen::Vector3d d = alpha * v1 + beta * v2;
      if (!(d.norm() > 0)) continue;
      d.normalize();
      const double den = d.dot(*Ms * d);
      if (!(den > 0)) continue;
      Eigen::Vector3d L = std::sqrt(as / den) * d;
      if (L.sum() < 0) L = -L;
      if (!(L.minCoeff() > 0)) continue;
      depths.push_back(L);
      if (disc == 0) break;
    }
  }
  return depths;
}

// Gauss-Newton on the three rigidity equations from L; false unless it ends at positive
// depths that solve them.
bool polish_depths(const Rigidity& g, Eigen::Vector3d& L) {
  Eigen::Vector3d F = g.residual(L);
  for (int it = 0; it < 12 && F.norm() > 1e-16 * g.amax; ++it) {
    Eigen::Matrix3d J;
    J << 2 * L[0] - 2 * g.b12 * L[1], 2 * L[1] - 2 * g.b12 * L[0], 0, 2 * L[0] - 2 * g.b13 * L[2], 0,
        2 * L[2] - 2 * g.b13 * L[0], 0, 2 * L[1] - 2 * g.b23 * L[2], 2 * L[2] - 2 * g.b23 * L[1];
    const Eigen::Vector3d Ln = L - adjugate(J) * F / J.determinant();  // 3 x 3: Cramer's rule
    if (!Ln.allFinite()) break;
    const Eigen::Vector3d Fn = g.residual(Ln);
    if (!(Fn.norm() < F.norm())) break;
    L = Ln;
    F = Fn;
  }
  return L.minCoeff() > 0 && !(F.norm() > 1e-6 * g.amax);
}

}  // namespace

std::vector<Pose> p3p(const Eigen::Matrix3d& X, const Eigen::Matrix3d& Uin) {
  std::vector<Pose> out;
  Eigen::Matrix3d U = Uin;
  for (int i = 0; i < 3; ++i) {
    const double nn = U.col(i).norm();
    if (!(nn > 0) || !std::isfinite(nn)) return out;
    U.col(i) /= nn;
  }
  Rigidity g;
  g.b12 = U.col(0).dot(U.col(1));
  g.b13 = U.col(0).dot(U.col(2));
  g.b23 = U.col(1).dot(U.col(2));
  g.a12 = (X.col(0) - X.col(1)).squaredNorm();
  g.a13 = (X.col(0) - X.col(2)).squaredNorm();
  g.a23 = (X.col(1) - X.col(2)).squaredNorm();
  g.amax = std::max({g.a12, g.a13, g.a23});
  if (!(g.amax > 0) || std::min({g.a12, g.a13, g.a23}) < 1e-20 * g.amax) return out;
  // collinear world points: no unique pose
  if ((X.col(1) - X.col(0)).cross(X.col(2) - X.col(0)).squaredNorm() < 1e-20 * g.amax * g.amax) return out;
  g.M12 = pair_matrix(0, 1, g.b12);
  g.M13 = pair_matrix(0, 2, g.b13);
  g.M23 = pair_matrix(1, 2, g.b23);
  g.D1 = g.a23 * g.M12 - g.a12 * g.M23;
  g.D2 = g.a23 * g.M13 - g.a13 * g.M23;

  LinePair lp;
  if (!line_pair(g.D1, g.D2, lp)) return out;
  for (Eigen::Vector3d L : depths_on_lines(g, lp)) {
    if (!polish_depths(g, L)) continue;
    bool dup = false;
    Pose pose;
    Eigen::Matrix3d P;
    for (int i = 0; i < 3; ++i) P.col(i) = L[i] * U.col(i);
    if (!align(X, P, pose)) continue;
    for (const Pose& o : out)
      if ((o.R - pose.R).norm() < 1e-9 && (o.t - pose.t).norm() < 1e-9 * (1 + pose.t.norm())) dup = true;
    if (!dup) out.push_back(pose);
  }
  return out;
}

}  // namespace sospnp
