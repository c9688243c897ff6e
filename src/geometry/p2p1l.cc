// P2P1L: the pose from two points and one line (Ramalingam, Bouaziz, Sturm, "Pose estimation
// using both points and lines for geo-localization", ICRA 2011), x_cam = R X + t. A point X_i
// seen along the bearing u_i lies on its ray, R X_i + t = lambda_i u_i (lambda_i of either
// sign: the two plane equations of the ray); the line, two points P_1, P_2 of it, lies in its
// interpretation plane (normal n): n^T (R P_k + t) = 0, k = 1, 2. Six equations, up to 4 poses.
//
// Closed form (docs/lines.md, "P2P1L in closed form"): the interpretation plane, seen in the
// world frame, is a plane through the 3D line, nu(psi) = cos psi e_1 + sin psi e_2 (e_1, e_2
// orthonormal, orthogonal to d = P_2 - P_1). The points' signed distances to it, s_i =
// nu^T (X_i - P_1), are the camera-frame distances n^T lambda_i u_i (unit n, u_i), so lambda_i =
// s_i / (n^T u_i) is linear in (cos psi, sin psi). The rest of the pose is a proper motion of
// the plane onto the image plane, which exists iff |lambda_2 u_2 - lambda_1 u_1| = |X_2 - X_1|:
// with k_i = n^T u_i,
//
//   |s_2 k_1 u_2 - s_1 k_2 u_1|^2 = k_1^2 k_2^2 |X_2 - X_1|^2 (cos^2 psi + sin^2 psi),
//
// a quadratic form in (cos psi, sin psi): two directions psi (mod pi), each with psi + pi (all
// lambda_i negated), 4 poses. R takes nu to n and X_2 - X_1 to lambda_2 u_2 - lambda_1 u_1; t =
// lambda_1 u_1 - R X_1. The rays are lines, not half-lines: a pose with a point behind the
// camera is returned too (the caller drops it).
//
// Assumes: bearings and normal of any non-zero length, distinct points, neither ray in the
// interpretation plane (k_i != 0), X_2 - X_1 not orthogonal to the plane (else the rotation
// about n is free). A small k_i (< 1e-3) has its lambda_i recomputed from the other lambda and
// the distance |X_2 - X_1|; where the assumptions fail (|k_i| < 1e-9), a root does not check or
// the quadratic's coefficients overflow (coordinates beyond about 1e77), the generic six-plane
// solver (geometry/plane_constraints.cc) takes the sample.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "geometry/plane_constraints.h"
#include "sospnp/minimal_pnpl.h"

namespace sospnp {

using detail::PlaneNormals;
using detail::PlanePoints;

namespace {

constexpr double kMinCos = 1e-9;      // |n^T u_i| below this: a ray in the line's plane
constexpr double kRefineCos = 1e-3;   // below this, lambda_i = s_i / (n^T u_i) is refined
constexpr double kMinInPlane = 1e-6;  // |X_2 - X_1| within the plane, relative to |X_2 - X_1|
constexpr double kRootCheck = 1e-9;   // in-plane lengths of a root agree to this, relative
constexpr double kTiny = 1e-12;       // relative size of a vanishing quadratic form

std::vector<Pose> generic(const Eigen::Matrix<double, 3, 2>& X, const Eigen::Matrix<double, 3, 2>& U,
                          const Eigen::Matrix<double, 3, 2>& L, const Eigen::Vector3d& n) {
  PlaneNormals nk;
  PlanePoints P;
  for (int i = 0; i < 2; ++i) {
    nk.middleCols<2>(2 * i) = detail::point_plane_normals(U.col(i));
    P.col(2 * i) = P.col(2 * i + 1) = X.col(i);
  }
  nk.col(4) = nk.col(5) = n;
  P.rightCols<2>() = L;
  return detail::solve_plane_constraints(nk, P);
}

// The sample in the frames of the closed form (unit n, u_i; e_1, e_2 orthogonal to the line).
struct Setup {
  Eigen::Vector3d n, u1, u2, e1, e2, X1, D, Y1, Y2;  // Y_i = X_i - P_1, D = X_2 - X_1
  double k1 = 0, k2 = 0, delta = 0;
};

bool set_up(const Eigen::Matrix<double, 3, 2>& X, const Eigen::Matrix<double, 3, 2>& U,
            const Eigen::Matrix<double, 3, 2>& L, const Eigen::Vector3d& n, Setup& s) {
  const double nn = n.norm(), n1 = U.col(0).norm(), n2 = U.col(1).norm();
  const Eigen::Vector3d d = L.col(1) - L.col(0);
  const double dn = d.norm();
  s.X1 = X.col(0), s.D = X.col(1) - X.col(0);
  s.delta = s.D.norm();
  if (!(nn > 0 && n1 > 0 && n2 > 0 && dn > 0 && s.delta > 0) || !std::isfinite(nn * n1 * n2 * dn))
    return false;
  s.n = n / nn, s.u1 = U.col(0) / n1, s.u2 = U.col(1) / n2;
  s.k1 = s.n.dot(s.u1), s.k2 = s.n.dot(s.u2);
  if (!(std::abs(s.k1) >= kMinCos && std::abs(s.k2) >= kMinCos)) return false;
  const Eigen::Vector3d dh = d / dn;
  Eigen::Index axis;
  dh.cwiseAbs().minCoeff(&axis);  // the axis least along the line
  s.e1 = dh.cross(Eigen::Vector3d::Unit(axis)).normalized();
  s.e2 = dh.cross(s.e1);
  s.Y1 = X.col(0) - L.col(0), s.Y2 = X.col(1) - L.col(0);
  return true;
}

// A small n^T u_i makes lambda_i = s_i / (n^T u_i) lose digits; the distance |lambda_2 u_2 -
// lambda_1 u_1| = delta (unit u_i, c = u_1^T u_2) fixes it from the other lambda, well
// conditioned: x^2 - 2 c other x + other^2 - delta^2 = 0, the root nearer the guess.
double nearer_root(double other, double guess, double c, double delta) {
  const double m = c * other, disc = delta * delta - other * other * (1 - c * c);
  if (!(disc > 0)) return guess;
  const double r1 = m + std::copysign(std::sqrt(disc), m);
  const double r2 = r1 != 0 ? (other * other - delta * delta) / r1 : -r1;
  return std::abs(r1 - guess) <= std::abs(r2 - guess) ? r1 : r2;
}

// The pose of the plane direction nu (unit, orthogonal to the line); false: not a clean root.
bool pose_of(const Setup& s, const Eigen::Vector3d& nu, Pose& out) {
  double l1 = nu.dot(s.Y1) / s.k1, l2 = nu.dot(s.Y2) / s.k2;
  if (std::abs(s.k1) < kRefineCos || std::abs(s.k2) < kRefineCos) {
    const double c = s.u1.dot(s.u2);
    if (std::abs(s.k1) <= std::abs(s.k2))
      l1 = nearer_root(l2, l1, c, s.delta);
    else
      l2 = nearer_root(l1, l2, c, s.delta);
  }
  const Eigen::Vector3d dc = l2 * s.u2 - l1 * s.u1;  // X_2 - X_1 in the camera frame
  const Eigen::Vector3d Dp = s.D - nu.dot(s.D) * nu, Cp = dc - s.n.dot(dc) * s.n;
  const double ld = Dp.norm(), lc = Cp.norm();
  if (!(ld >= kMinInPlane * s.delta) || !(std::abs(ld - lc) <= kRootCheck * s.delta)) return false;
  const Eigen::Vector3d f2 = Dp / ld, g2 = Cp / lc;
  out.R = s.n * nu.transpose() + g2 * f2.transpose() + s.n.cross(g2) * nu.cross(f2).transpose();
  out.t = l1 * s.u1 - out.R * s.X1;
  return true;
}

}  // namespace

std::vector<Pose> p2p1l(const Eigen::Matrix<double, 3, 2>& X, const Eigen::Matrix<double, 3, 2>& U,
                        const Eigen::Matrix<double, 3, 2>& L, const Eigen::Vector3d& n) {
  Setup s;
  if (!set_up(X, U, L, n, s)) {
    detail::note_minimal_branch(detail::kP2p1lSetup);
    return generic(X, U, L, n);
  }
  // s_2 k_1 u_2 - s_1 k_2 u_1 = cos psi A + sin psi B, with s_i = cos psi alpha_i + sin psi beta_i
  const Eigen::Vector3d A = s.e1.dot(s.Y2) * s.k1 * s.u2 - s.e1.dot(s.Y1) * s.k2 * s.u1;
  const Eigen::Vector3d B = s.e2.dot(s.Y2) * s.k1 * s.u2 - s.e2.dot(s.Y1) * s.k2 * s.u1;
  const double r2 = s.k1 * s.k1 * s.k2 * s.k2 * s.delta * s.delta;
  const double a = A.squaredNorm() - r2, b = A.dot(B), e = B.squaredNorm() - r2;
  const double scale = A.squaredNorm() + B.squaredNorm() + r2;
  // a c^2 + 2 b c s + e s^2 = 0 in (c, s) = (cos psi, sin psi)
  if (std::max({std::abs(a), std::abs(b), std::abs(e)}) <= kTiny * scale) {  // <=: see poses.empty() below
    detail::note_minimal_branch(detail::kP2p1lForm);
    return generic(X, U, L, n);
  }
  double disc = b * b - a * e;
  if (disc < -kTiny * scale * scale) return {};  // a complex pair: no real pose
  disc = std::max(disc, 0.0);
  const double q = -(b + std::copysign(std::sqrt(disc), b));
  Eigen::Vector2d dirs[2] = {{q, a}, {e, q}};  // the two roots, without cancellation
  int count = 2;
  if (disc == 0.0) {  // a double root: the longer of the two (equal) forms
    if (dirs[1].norm() > dirs[0].norm()) dirs[0] = dirs[1];
    count = 1;
  }
  std::vector<Pose> poses;
  for (int r = 0; r < count; ++r) {
    const double len = dirs[r].norm();
    if (!(len > kTiny * scale)) continue;  // (q, a) or (e, q) vanishes: the other is the root
    const Eigen::Vector3d nu = (dirs[r].x() * s.e1 + dirs[r].y() * s.e2) / len;
    for (double sign : {1.0, -1.0}) {
      Pose p;
      if (!pose_of(s, sign * nu, p)) {
        detail::note_minimal_branch(detail::kP2p1lRoot);
        return generic(X, U, L, n);
      }
      poses.push_back(p);
    }
  }
  // With a, b, e and disc finite some root direction is longer than kTiny * scale (the longer of
  // (q, a), (e, q) is at least max(|a|, |b|, |e|) > kTiny * scale, as |q| >= |b|), so poses is
  // empty only when disc is NaN: b^2 and a e both overflowed (coordinates beyond about 1e77).
  if (poses.empty()) {
    detail::note_minimal_branch(detail::kP2p1lEmpty);
    return generic(X, U, L, n);
  }
  return poses;
}

}  // namespace sospnp
