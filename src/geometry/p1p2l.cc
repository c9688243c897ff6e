// P1P2L: the pose from one point and two lines (Ramalingam, Bouaziz, Sturm, "Pose estimation
// using both points and lines for geo-localization", ICRA 2011). The point X seen along the
// bearing u lies on its ray, R X + t = lambda u; 3D line j (points P_j1, P_j2, direction
// d_j = P_j2 - P_j1) lies in its interpretation plane (normal n_j), so with Q_j = P_j1 - X
//
//   n_j^T R d_j = 0,   n_j^T R Q_j + lambda n_j^T u = 0   (j = 1, 2),   t = lambda u - R X.
//
// Closed form (docs/lines.md, "P1P2L in closed form"): in the camera frame C with rows
// (n_1, a x n_1, a), a = n_1 x n_2 / |n_1 x n_2|, both normals lie in the first two axes, so the
// three equations left on R once lambda is eliminated are linear in the first two rows r1, r2 of
// C R (world vectors). r1 = x e + y f (e, f spanning d_1^perp) and the two other equations give
// r2 = x p + y s + z m linearly; r1 . r2 = 0 is linear in z, and |r1| = |r2| then a binary
// quartic in (x : y). Each real root gives two poses, (r1, r2) and (-r1, -r2) (the half-turn
// about a, which maps each plane onto itself, with lambda of the other sign): up to 8, every real
// pose of the six plane equations, the point behind the camera included (the caller drops it).
// Assumes: the planes are distinct, the point off one line and its ray off one plane; other
// configurations, roots that fail the check and roots with r1 . m = 0 (two poses sharing one
// root of the quartic, a double one) go to the generic six-plane solver
// (geometry/plane_constraints.cc).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "geometry/plane_constraints.h"
#include "sospnp/minimal_pnpl.h"

namespace sospnp {

namespace {

using detail::PlaneNormals;
using detail::PlanePoints;

double quartic_at(const double* c, double s) {
  return (((c[4] * s + c[3]) * s + c[2]) * s + c[1]) * s + c[0];
}
double quartic_slope(const double* c, double s) {
  return ((4 * c[4] * s + 3 * c[3]) * s + 2 * c[2]) * s + c[1];
}

// The real roots of s^3 + a s^2 + b s + c (one or three, ascending).
int cubic_real_roots(double a, double b, double c, double* r) {
  const double p = b - a * a / 3, q = 2 * a * a * a / 27 - a * b / 3 + c, shift = -a / 3;
  const double disc = q * q / 4 + p * p * p / 27;
  if (disc > 0) {  // one real root (Cardano)
    const double sq = std::sqrt(disc);
    r[0] = std::cbrt(-q / 2 + sq) + std::cbrt(-q / 2 - sq) + shift;
    return 1;
  }
  const double m = 2 * std::sqrt(std::max(-p / 3, 0.0));  // three real roots (trigonometric)
  const double arg = m > 0 ? std::clamp(3 * q / (p * m), -1.0, 1.0) : 0;
  const double phi = std::acos(arg) / 3;
  for (int k = 0; k < 3; ++k) r[k] = m * std::cos(phi - 2 * M_PI * k / 3) + shift;
  std::sort(r, r + 3);
  return 3;
}

// The root of the quartic c in [lo, hi] (c(lo), c(hi) of opposite signs): Newton steps kept in
// the bracket, bisection otherwise.
double bracketed_root(const double* c, double lo, double hi) {
  double flo = quartic_at(c, lo), x = 0.5 * (lo + hi);
  for (int it = 0; it < 80; ++it) {
    const double f = quartic_at(c, x);
    if (f == 0) return x;
    if ((f > 0) == (flo > 0))
      lo = x, flo = f;
    else
      hi = x;
    const double d = quartic_slope(c, x);
    double xn = d != 0 ? x - f / d : 0.5 * (lo + hi);
    if (!(xn > lo && xn < hi)) xn = 0.5 * (lo + hi);
    if (std::abs(xn - x) <= 1e-16 * (1 + std::abs(x))) return xn;
    x = xn;
  }
  return x;
}

// The real roots of c[4] s^4 + ... + c[0] (c[4] != 0): the critical points (a cubic) split the
// line into monotone pieces, each sign change is bracketed. An extremum within rounding of zero
// is a (near-)double root that rounding may have turned complex: it is returned once, to be
// checked by the caller.
int quartic_real_roots(const double* c, double* roots) {
  double crit[3];
  const int nc = cubic_real_roots(0.75 * c[3] / c[4], 0.5 * c[2] / c[4], 0.25 * c[1] / c[4], crit);
  double bound = 0;  // Cauchy: every root has |s| <= 1 + max_k |c_k / c_4|
  for (int k = 0; k < 4; ++k) bound = std::max(bound, std::abs(c[k] / c[4]));
  bound = 1 + bound;
  double pts[5];
  int np = 0;
  pts[np++] = -bound;
  for (int k = 0; k < nc; ++k)
    if (crit[k] > -bound && crit[k] < bound) pts[np++] = crit[k];
  pts[np++] = bound;
  int n = 0;
  for (int k = 0; k + 1 < np; ++k) {
    const double f0 = quartic_at(c, pts[k]), f1 = quartic_at(c, pts[k + 1]);
    if (f0 == 0)  // a critical point on zero (a double root hit exactly), whatever f1's sign
      roots[n++] = pts[k];
    else if (f1 != 0 && (f0 > 0) != (f1 > 0))  // (a zero f1 is the next piece's f0)
      roots[n++] = bracketed_root(c, pts[k], pts[k + 1]);
  }
  for (int k = 1; k + 1 < np && n < 4; ++k) {  // extrema that miss zero by rounding only
    const double s = pts[k], a = std::abs(s);
    const double size =
        (((std::abs(c[4]) * a + std::abs(c[3])) * a + std::abs(c[2])) * a + std::abs(c[1])) * a +
        std::abs(c[0]);
    const double f = quartic_at(c, s), curv = (12 * c[4] * s + 6 * c[3]) * s + 2 * c[2];
    if (f * curv > 0 && std::abs(f) <= 1e-11 * size) roots[n++] = s;
  }
  return n;
}

// The six plane equations by the generic core (the fallback).
std::vector<Pose> p1p2l_generic(const Eigen::Vector3d& X, const Eigen::Vector3d& u,
                                const Eigen::Matrix<double, 3, 4>& L, const Eigen::Matrix<double, 3, 2>& N) {
  PlaneNormals nk;
  PlanePoints P;
  nk.leftCols<2>() = detail::point_plane_normals(u);
  P.col(0) = P.col(1) = X;
  for (int j = 0; j < 2; ++j) nk.col(2 + 2 * j) = nk.col(3 + 2 * j) = N.col(j);
  P.rightCols<4>() = L;
  return detail::solve_plane_constraints(nk, P);
}

// The data of the closed form, the lines ordered (i, j) so that the ray is well off plane i and
// X well off line j: the camera frame C, the world vectors of r1 = x e + y f and
// r2 = x p + y s + z m, and for lambda the line whose plane the ray is farthest from.
struct Setup {
  Eigen::Matrix3d C;              // rows n_i, a x n_i, a (unit)
  Eigen::Vector3d e, f, p, s, m;  // world vectors
  Eigen::Vector3d n1, Q1;         // that line's unit normal and P_1 - X
  double nu1 = 0;                 // n1 . u
};

// false where the closed form does not apply (the generic solver takes over).
bool setup(const Eigen::Vector3d& X, const Eigen::Vector3d& u, const Eigen::Matrix<double, 3, 4>& L,
           const Eigen::Matrix<double, 3, 2>& N, Setup& S) {
  Eigen::Vector3d n[2], d[2], Q[2];
  double nu[2], off[2];
  const double un = u.norm();
  for (int j = 0; j < 2; ++j) {
    n[j] = N.col(j).normalized();
    d[j] = (L.col(2 * j + 1) - L.col(2 * j)).normalized();
    Q[j] = L.col(2 * j) - X;
    nu[j] = n[j].dot(u) / un;
    off[j] = d[j].cross(Q[j]).norm() / Q[j].norm();  // sine of the angle of X seen along line j
  }
  const int i = std::abs(nu[0]) * off[1] >= std::abs(nu[1]) * off[0] ? 0 : 1, j = 1 - i;
  if (!(std::abs(nu[i]) * off[j] > 1e-7)) {
    detail::note_minimal_branch(detail::kP1p2lPointRay);
    return false;
  }
  Eigen::Vector3d a = n[i].cross(n[j]);
  const double sg = a.norm();  // sine of the angle between the planes
  if (!(sg > 1e-7)) {
    detail::note_minimal_branch(detail::kP1p2lSamePlane);
    return false;
  }
  a /= sg;
  S.C.row(0) = n[i].transpose();
  S.C.row(1) = a.cross(n[i]).transpose();
  S.C.row(2) = a.transpose();
  const double cg = n[i].dot(n[j]);
  // r1 . d_i = 0;  cg r1 . d_j + sg r2 . d_j = 0;  r1 . w = nu_i sg r2 . Q_j
  S.e = d[i].unitOrthogonal();
  S.f = d[i].cross(S.e);
  const Eigen::Vector3d w = nu[j] * Q[i] - nu[i] * cg * Q[j];
  S.m = d[j].cross(Q[j]);
  const double mm = S.m.squaredNorm();
  const Eigen::Vector3d g2 = Q[j].cross(S.m) / mm, g3 = S.m.cross(d[j]) / mm;  // dual to (d_j, Q_j)
  auto r2_of = [&](const Eigen::Vector3d& r1) {  // the part of r2 orthogonal to m
    return (-cg / sg * r1.dot(d[j])) * g2 + (r1.dot(w) / (nu[i] * sg)) * g3;
  };
  S.p = r2_of(S.e);
  S.s = r2_of(S.f);
  const int k = std::abs(nu[0]) >= std::abs(nu[1]) ? 0 : 1;
  S.n1 = n[k];
  S.Q1 = Q[k];
  S.nu1 = n[k].dot(u);
  // Finite data past the checks above have |m|^2 > 0 and |nu_i| sg > 1e-14: finite vectors. NaN
  // data reach here (a NaN end point of line i: the checks read off_j, and off_i's NaN orders it i).
  if (S.p.allFinite() && S.s.allFinite() && S.m.allFinite()) return true;
  detail::note_minimal_branch(detail::kP1p2lNotFinite);
  return false;
}

// The binary quartic (x^2 + y^2 - |x p + y s|^2) l^2 - |m|^2 q^2 at y = 1, coefficient k of
// x^k, with q = r1 . (x p + y s) and l = r1 . m (r1 . r2 = q + z l = 0).
void binary_quartic(const Setup& S, double* c) {
  const double q2 = S.e.dot(S.p), q1 = S.e.dot(S.s) + S.f.dot(S.p), q0 = S.f.dot(S.s);
  const double l1 = S.e.dot(S.m), l0 = S.f.dot(S.m), mm = S.m.squaredNorm();
  const double h2 = 1 - S.p.squaredNorm(), h1 = -2 * S.p.dot(S.s), h0 = 1 - S.s.squaredNorm();
  const double L2 = l1 * l1, L1 = 2 * l1 * l0, L0 = l0 * l0;
  c[4] = h2 * L2 - mm * q2 * q2;
  c[3] = h2 * L1 + h1 * L2 - mm * 2 * q2 * q1;
  c[2] = h2 * L0 + h1 * L1 + h0 * L2 - mm * (q1 * q1 + 2 * q2 * q0);
  c[1] = h1 * L0 + h0 * L1 - mm * 2 * q1 * q0;
  c[0] = h0 * L0 - mm * q0 * q0;
}

// The two poses of the root (x : y), appended; false when the root fails the check.
bool add_poses(const Setup& S, double x, double y, const Eigen::Vector3d& X, const Eigen::Vector3d& u,
               std::vector<Pose>& out) {
  const Eigen::Vector3d r1 = x * S.e + y * S.f, r20 = x * S.p + y * S.s;
  const double l = r1.dot(S.m), r1n = r1.norm();
  // l = 0 (with q = 0, a double root of the quartic): z is not fixed by r1 . r2 = 0, two poses
  // share this root (|r2| = |r1| has two z); rounding makes z = -q / l garbage: generic core
  if (!(std::abs(l) > 1e-6 * r1n * std::sqrt(S.m.squaredNorm()))) return false;
  const double z = -r1.dot(r20) / l;
  const double k = 1 / r1n;
  Eigen::Matrix3d Rc;  // C R: rows r1, r2, r1 x r2
  Rc.row(0) = k * r1.transpose();
  Rc.row(1) = k * (r20 + z * S.m).transpose();
  if (!Rc.allFinite() || !(std::abs(Rc.row(1).squaredNorm() - 1) < 1e-9)) return false;
  Rc.row(1).normalize();
  Rc.row(1) -= Rc.row(1).dot(Rc.row(0)) * Rc.row(0);  // orthogonal to rounding already
  Rc.row(1).normalize();
  Rc.row(2) = Rc.row(0).cross(Rc.row(1));
  for (int half_turn = 0; half_turn < 2; ++half_turn) {
    Pose P;
    P.R = S.C.transpose() * Rc;
    const double lambda = -S.n1.dot(P.R * S.Q1) / S.nu1;
    P.t = lambda * u - P.R * X;
    out.push_back(P);
    Rc.topRows<2>() *= -1;  // the half-turn about a
  }
  return true;
}

// The closed form; false where it does not apply or a root fails its check.
bool p1p2l_closed_form(const Eigen::Vector3d& X, const Eigen::Vector3d& u,
                       const Eigen::Matrix<double, 3, 4>& L, const Eigen::Matrix<double, 3, 2>& N,
                       std::vector<Pose>& out) {
  Setup S;
  if (!setup(X, u, L, N, S)) return false;
  double c[5];
  binary_quartic(S, c);
  const bool flip = std::abs(c[0]) > std::abs(c[4]);  // solve in y / x, the larger leading term
  if (flip) std::reverse(c, c + 5);
  double cmax = 0;
  for (double v : c) cmax = std::max(cmax, std::abs(v));
  if (!(std::abs(c[4]) > 1e-10 * cmax)) {  // roots at both 0 and infinity
    detail::note_minimal_branch(detail::kP1p2lInfinity);
    return false;
  }
  double roots[4];
  const int n = quartic_real_roots(c, roots);
  out.reserve(2 * n);
  for (int k = 0; k < n; ++k)
    if (!add_poses(S, flip ? 1 : roots[k], flip ? roots[k] : 1, X, u, out)) {
      detail::note_minimal_branch(detail::kP1p2lRoot);
      return false;
    }
  return true;
}

}  // namespace

std::vector<Pose> p1p2l(const Eigen::Vector3d& X, const Eigen::Vector3d& u,
                        const Eigen::Matrix<double, 3, 4>& L, const Eigen::Matrix<double, 3, 2>& N) {
  std::vector<Pose> out;
  if (p1p2l_closed_form(X, u, L, N, out)) return out;
  return p1p2l_generic(X, u, L, N);
}

}  // namespace sospnp
