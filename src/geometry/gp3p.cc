// gP3P: the generalized three-point pose (see include/sospnp/gp3p.h for the derivation's outline).
//
// With x, y, z the depths along rays 1, 2, 3 and, for i < j, a_ij = u_i . u_j, c_ij = c_i - c_j,
// beta_ij = u_i . c_ij, gamma_ij = u_j . c_ij, delta_ij = |c_ij|^2 - |X_i - X_j|^2:
//   E_ij = l_i^2 + l_j^2 - 2 a_ij l_i l_j + 2 beta_ij l_i - 2 gamma_ij l_j + delta_ij = 0.
// E12 (in y) and E13 (in z) are monic quadratics with coefficients in x; E23 is monic in z with
// coefficients in y. Res_z(E13, E23) = R1(x, y) (monic quadratics: (q1 - q2)^2 - (p1 - p2)
// (p2 q1 - p1 q2)), reduced modulo E12 to A(x) y + B(x); Res_y(E12, A y + B) = B^2 - A B p12 +
// A^2 q12 = F(x), an octic (y of weight 1: A, B have degrees <= 3, 4). Scale: the ray origins are
// centred and all lengths divided by the largest point distance before the elimination.
#include "sospnp/gp3p.h"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>

namespace sospnp {

namespace {

constexpr int kDeg = 8;
using Poly = std::array<double, kDeg + 1>;  // coefficients of x^0 .. x^8
using Poly2 = std::array<Poly, 5>;          // coefficients of y^0 .. y^4, each a polynomial in x

Poly mul(const Poly& a, const Poly& b) {
  Poly c{};
  for (int i = 0; i <= kDeg; ++i) {
    if (a[i] == 0) continue;
    for (int j = 0; i + j <= kDeg; ++j) c[i + j] += a[i] * b[j];
  }
  return c;
}
Poly add(const Poly& a, const Poly& b, double s = 1.0) {
  Poly c;
  for (int i = 0; i <= kDeg; ++i) c[i] = a[i] + s * b[i];
  return c;
}
Poly2 mul2(const Poly2& a, const Poly2& b) {
  Poly2 c{};
  for (int i = 0; i < 5; ++i)
    for (int j = 0; i + j < 5; ++j) c[i + j] = add(c[i + j], mul(a[i], b[j]));
  return c;
}
Poly2 sub2(const Poly2& a, const Poly2& b) {
  Poly2 c;
  for (int i = 0; i < 5; ++i) c[i] = add(a[i], b[i], -1.0);
  return c;
}
double eval(const Poly& p, double x) {
  double v = 0;
  for (int i = kDeg; i >= 0; --i) v = v * x + p[i];
  return v;
}

struct System {
  double a[3], beta[3], gamma[3], delta[3];  // pairs (0,1), (0,2), (1,2)
  static constexpr int kI[3] = {0, 0, 1}, kJ[3] = {1, 2, 2};
  Eigen::Vector3d residual(const Eigen::Vector3d& l, Eigen::Matrix3d* J = nullptr) const {
    Eigen::Vector3d r;
    if (J) J->setZero();
    for (int e = 0; e < 3; ++e) {
      const double li = l[kI[e]], lj = l[kJ[e]];
      r[e] = li * li + lj * lj - 2 * a[e] * li * lj + 2 * beta[e] * li - 2 * gamma[e] * lj + delta[e];
      if (J) {
        (*J)(e, kI[e]) = 2 * li - 2 * a[e] * lj + 2 * beta[e];
        (*J)(e, kJ[e]) = 2 * lj - 2 * a[e] * li - 2 * gamma[e];
      }
    }
    return r;
  }
};

// Real roots (and real parts of nearly real pairs) of the polynomial, by the eigenvalues of its
// companion matrix; the caller polishes them.
int real_roots(const Poly& f, std::array<double, kDeg>& roots) {
  double fmax = 0;
  for (double c : f) fmax = std::max(fmax, std::abs(c));
  if (!(fmax > 0) || !std::isfinite(fmax)) return 0;
  int d = kDeg;
  while (d > 0 && std::abs(f[d]) <= 1e-13 * fmax) --d;
  if (d == 0) return 0;
  using Comp = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kDeg, kDeg>;
  Comp C = Comp::Zero(d, d);
  for (int i = 1; i < d; ++i) C(i, i - 1) = 1.0;
  for (int i = 0; i < d; ++i) C(i, d - 1) = -f[i] / f[d];
  Eigen::EigenSolver<Comp> es(C, false);
  if (es.info() != Eigen::Success) return 0;
  int n = 0;
  for (int i = 0; i < d; ++i) {
    const std::complex<double> z = es.eigenvalues()[i];
    if (std::abs(z.imag()) <= 1e-4 * (1.0 + std::abs(z.real()))) roots[n++] = z.real();
  }
  return n;
}

// Both roots of y^2 + p y + q (the real part twice when the discriminant is slightly negative).
int quadratic(double p, double q, double out[2]) {
  double disc = p * p - 4 * q;
  if (disc < -1e-6 * (p * p + std::abs(q) + 1.0)) return 0;
  disc = std::sqrt(std::max(disc, 0.0));
  out[0] = 0.5 * (-p + disc);
  out[1] = 0.5 * (-p - disc);
  return 2;
}

bool rigid_alignment(const Eigen::Matrix3d& X, const Eigen::Matrix3d& P, Pose& pose) {
  const Eigen::Vector3d mx = X.rowwise().mean(), mp = P.rowwise().mean();
  const Eigen::Matrix3d H = (X.colwise() - mx) * (P.colwise() - mp).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  pose.R = svd.matrixV() * D * svd.matrixU().transpose();
  pose.t = mp - pose.R * mx;
  return pose.R.allFinite() && pose.t.allFinite();
}

// The octic F(x) of the header from the system, and the quadratics E12 = y^2 + p12(x) y +
// q12(x), E13 = z^2 + p13(x) z + q13(x) it came from.
struct Elimination {
  Poly p12, q12, p13, q13, F;
};

Elimination eliminate(const System& sys) {
  Elimination el;
  // E12, E13 as above; E23 = z^2 + P(y) z + Q(y).
  el.p12 = Poly{-2 * sys.gamma[0], -2 * sys.a[0]};
  el.q12 = Poly{sys.delta[0], 2 * sys.beta[0], 1.0};
  el.p13 = Poly{-2 * sys.gamma[1], -2 * sys.a[1]};
  el.q13 = Poly{sys.delta[1], 2 * sys.beta[1], 1.0};
  Poly2 P13{}, Q13{}, P23{}, Q23{};
  P13[0] = el.p13;
  Q13[0] = el.q13;
  P23[0] = Poly{-2 * sys.gamma[2]};
  P23[1] = Poly{-2 * sys.a[2]};
  Q23[0] = Poly{sys.delta[2]};
  Q23[1] = Poly{2 * sys.beta[2]};
  Q23[2] = Poly{1.0};
  const Poly2 dq = sub2(Q13, Q23), dp = sub2(P13, P23);
  const Poly2 R1 = sub2(mul2(dq, dq), mul2(dp, sub2(mul2(P23, Q13), mul2(P13, Q23))));
  // Reduce modulo E12 in y: y^m -> y^(m-2) (-p12 y - q12).
  Poly2 Rr = R1;
  for (int m = 4; m >= 2; --m) {
    const Poly c = Rr[m];
    Rr[m] = Poly{};
    Rr[m - 1] = add(Rr[m - 1], mul(c, el.p12), -1.0);
    Rr[m - 2] = add(Rr[m - 2], mul(c, el.q12), -1.0);
  }
  const Poly& A = Rr[1];
  const Poly& B = Rr[0];
  el.F = add(add(mul(B, B), mul(mul(A, B), el.p12), -1.0), mul(mul(A, A), el.q12));
  return el;
}

// Newton on the three equations from l, then l joins `found` if it solves them with positive
// depths (a duplicate keeps the copy with the smaller residual). A start on the wrong branch of
// y or z can take a dozen steps to reach a solution; stopping early left one 1e-8 off, which
// then shadowed the exact copy of the same solution as a duplicate.
void polish_and_add(const System& sys, Eigen::Vector3d l, std::vector<Eigen::Vector3d>& found) {
  for (int it = 0; it < 30; ++it) {
    Eigen::Matrix3d J;
    const Eigen::Vector3d res = sys.residual(l, &J);
    if (res.cwiseAbs().maxCoeff() < 1e-15) break;
    const Eigen::Vector3d step = J.fullPivLu().solve(res);
    if (!step.allFinite()) break;
    l -= step;
  }
  const double res = sys.residual(l).cwiseAbs().maxCoeff();
  if (!(res < 1e-9) || !(l.minCoeff() > 0)) return;
  bool dup = false;
  for (auto& f : found)
    if ((f - l).cwiseAbs().maxCoeff() < 1e-7 * (1 + l.norm())) {
      dup = true;
      if (res < sys.residual(f).cwiseAbs().maxCoeff()) f = l;
    }
  if (!dup) found.push_back(l);
}

// The depths (x, y, z) solving the system: x a real root of F, y from E12, z from E23 - E13
// (linear in z) or else both roots of E13.
std::vector<Eigen::Vector3d> solve_depths(const System& sys, const Elimination& el) {
  std::array<double, kDeg> xs;
  const int nx = real_roots(el.F, xs);
  std::vector<Eigen::Vector3d> found;
  found.reserve(8);
  for (int r = 0; r < nx; ++r) {
    const double x = xs[r];
    double ys[2];
    const int ny = quadratic(eval(el.p12, x), eval(el.q12, x), ys);
    for (int a = 0; a < ny; ++a) {
      const double y = ys[a];
      const double cz = (-2 * sys.a[2] * y - 2 * sys.gamma[2]) - eval(el.p13, x);
      const double c0 = (y * y + 2 * sys.beta[2] * y + sys.delta[2]) - eval(el.q13, x);
      double zs[2];
      int nz = 0;
      if (std::abs(cz) > 1e-8) {
        zs[nz++] = -c0 / cz;
      } else {
        nz = quadratic(eval(el.p13, x), eval(el.q13, x), zs);
      }
      for (int b = 0; b < nz; ++b) polish_and_add(sys, Eigen::Vector3d(x, y, zs[b]), found);
    }
  }
  return found;
}

}  // namespace

std::vector<Pose> gp3p(const Eigen::Matrix3d& X, const Eigen::Matrix3d& U_in, const Eigen::Matrix3d& C_in) {
  std::vector<Pose> out;
  if (!X.allFinite() || !U_in.allFinite() || !C_in.allFinite()) return out;
  Eigen::Matrix3d U;
  for (int i = 0; i < 3; ++i) {
    const double nu = U_in.col(i).norm();
    if (!(nu > 0)) return out;
    U.col(i) = U_in.col(i) / nu;
  }
  const double d01 = (X.col(0) - X.col(1)).norm(), d02 = (X.col(0) - X.col(2)).norm(),
               d12 = (X.col(1) - X.col(2)).norm();
  const double scale = std::max({d01, d02, d12});
  if (!(scale > 0)) return out;
  // Collinear (or coincident) points: the pose is not determined.
  if ((X.col(1) - X.col(0)).cross(X.col(2) - X.col(0)).norm() <= 1e-10 * scale * scale) return out;
  const Eigen::Vector3d mc = C_in.rowwise().mean();
  const Eigen::Matrix3d C = (C_in.colwise() - mc) / scale;
  const double d2[3] = {d01 * d01 / (scale * scale), d02 * d02 / (scale * scale),
                        d12 * d12 / (scale * scale)};

  System sys;
  for (int e = 0; e < 3; ++e) {
    const int i = System::kI[e], j = System::kJ[e];
    const Eigen::Vector3d cij = C.col(i) - C.col(j);
    sys.a[e] = U.col(i).dot(U.col(j));
    sys.beta[e] = U.col(i).dot(cij);
    sys.gamma[e] = U.col(j).dot(cij);
    sys.delta[e] = cij.squaredNorm() - d2[e];
  }
  for (const Eigen::Vector3d& l : solve_depths(sys, eliminate(sys))) {
    Eigen::Matrix3d P;
    for (int i = 0; i < 3; ++i) P.col(i) = C_in.col(i) + (l[i] * scale) * U.col(i);
    Pose pose;
    if (rigid_alignment(X, P, pose)) out.push_back(pose);
  }
  return out;
}

}  // namespace sospnp
