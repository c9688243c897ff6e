// P3L: the pose from three 3D lines and their images (Chen, "Pose determination from
// line-to-plane correspondences: existence condition and closed-form solutions", IEEE TPAMI 13(6),
// 1991; the ICCV 1990 paper of the same title; the frames as in Xu, Zhang, Cheng, Kneip, "Pose
// estimation from line correspondences: a complete analysis and a series of solutions", TPAMI
// 2017). Each image line j back-projects to its interpretation plane through the camera centre,
// with normal n_j (camera frame); the 3D line, two points P_j1, P_j2 with direction
// d_j = P_j2 - P_j1, lies in it:
//
//   n_j^T (R P_j1 + t) = 0,   n_j^T (R P_j2 + t) = 0,   j = 1, 2, 3,
//
// which is n_j^T R d_j = 0 (three equations on R alone) and n_j^T t = -n_j^T R P_j1 (t linear).
// In a camera frame with n_1 = e_3 and a world frame with d_1 = e_1 the rotations with
// n_1^T R d_1 = 0 are exactly R' = Rz(alpha) Rx(beta) (R' e_1 in the plane z = 0), and lines 2, 3
// give u(alpha)^T M_j v(beta) = 0, u = (cos alpha, sin alpha, 1), v = (cos beta, sin beta, 1),
// M_j 3 x 3. For a fixed beta both are linear in u, so u ~ w = M_2 v x M_3 v, and
// cos^2 + sin^2 = 1 is w_x^2 + w_y^2 = w_z^2: with tau = tan(beta / 2), v ~ (1 - tau^2, 2 tau,
// 1 + tau^2), w is quartic in tau and this is an octic (Chen's 8 poses). Its real roots by Sturm
// (geometry/plane_constraints.h), alpha from w, both polished by Newton on the two equations,
// t from the 3 x 3 system. docs/lines.md, "P3L".
//
// Assumes: the three normals span 3D (else t is undetermined: lines through one point, or images
// through one point; empty result), distinct points on each line. beta = pi is tau = infinity:
// when the octic's leading coefficient is at rounding level the world frame is turned about e_1
// by a quarter turn; when the octic's roots cannot be isolated, their count or the poses' is odd
// (a root lost to rounding), or two poses share beta (they differ by a turn about n_1: M_2 v ||
// M_3 v, w = 0, a double root that fixes no alpha) the generic six-plane core solves the sample
// instead. Whether a line lies in front of the camera is not checked.
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>

#include "geometry/plane_constraints.h"
#include "sospnp/minimal_pnpl.h"

namespace sospnp {

namespace {

using Quad = std::array<double, 3>;  // c0 + c1 tau + c2 tau^2
using Quartic = std::array<double, 5>;
using Octic = std::array<double, 9>;

// Rows (a, n x a, n) for unit n: a rotation taking n to e_3.
Eigen::Matrix3d frame_to_e3(const Eigen::Vector3d& n) {
  const Eigen::Vector3d h = std::abs(n[0]) < 0.6 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d a = (h - n.dot(h) * n).normalized();
  Eigen::Matrix3d F;
  F.row(0) = a.transpose();
  F.row(1) = n.cross(a).transpose();
  F.row(2) = n.transpose();
  return F;
}

// M with n^T Rz(alpha) Rx(beta) d = u^T M v (n, d in the two frames).
Eigen::Matrix3d line_form(const Eigen::Vector3d& n, const Eigen::Vector3d& d) {
  Eigen::Matrix3d M;
  M << n[1] * d[1], -n[1] * d[2], n[0] * d[0],  //
      -n[0] * d[1], n[0] * d[2], n[1] * d[0],   //
      n[2] * d[2], n[2] * d[1], 0;
  return M;
}

Quartic mul(const Quad& a, const Quad& b) {
  Quartic c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) c[i + j] += a[i] * b[j];
  return c;
}

// w_x^2 + w_y^2 - w_z^2 for w = (M_2 v(tau)) x (M_3 v(tau)), v = (1 - tau^2, 2 tau, 1 + tau^2).
Octic p3l_octic(const Eigen::Matrix3d& M2, const Eigen::Matrix3d& M3) {
  Quad g[3], h[3];
  for (int k = 0; k < 3; ++k) {
    g[k] = {M2(k, 0) + M2(k, 2), 2 * M2(k, 1), M2(k, 2) - M2(k, 0)};
    h[k] = {M3(k, 0) + M3(k, 2), 2 * M3(k, 1), M3(k, 2) - M3(k, 0)};
  }
  Quartic w[3];
  for (int k = 0; k < 3; ++k) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    const Quartic p = mul(g[a], h[b]), q = mul(g[b], h[a]);
    for (int i = 0; i < 5; ++i) w[k][i] = p[i] - q[i];
  }
  Octic o{};
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) o[i + j] += w[0][i] * w[0][j] + w[1][i] * w[1][j] - w[2][i] * w[2][j];
  return o;
}

// The angles as unit vectors: (cos alpha, sin alpha), (cos beta, sin beta).
struct Angles {
  double ca, sa, cb, sb;
};

// Turns (c, s) by -delta: the rotation by atan(delta) ~ delta - delta^3 / 3, exact enough for
// Newton's quadratic convergence, without trigonometric calls.
void turn(double& c, double& s, double delta) {
  const double cn = c + s * delta, sn = s - c * delta, r = 1 / std::sqrt(cn * cn + sn * sn);
  c = cn * r, s = sn * r;
}

// Newton on f_j = u(alpha)^T M_j v(beta) = 0 (j = 2, 3); the residual max |f_j| at the end.
double polish(const Eigen::Matrix3d& M2, const Eigen::Matrix3d& M3, Angles& a) {
  double res = 0;
  for (int it = 0; it < 8; ++it) {
    const Eigen::Vector3d u(a.ca, a.sa, 1), v(a.cb, a.sb, 1), du(-a.sa, a.ca, 0), dv(-a.sb, a.cb, 0);
    const Eigen::Vector3d M2v = M2 * v, M3v = M3 * v;
    const double f2 = u.dot(M2v), f3 = u.dot(M3v);
    res = std::max(std::abs(f2), std::abs(f3));
    if (res < 1e-15) break;
    const double j00 = du.dot(M2v), j01 = u.dot(M2 * dv), j10 = du.dot(M3v), j11 = u.dot(M3 * dv);
    const double det = j00 * j11 - j01 * j10;
    const double da = (j11 * f2 - j01 * f3) / det, db = (j00 * f3 - j10 * f2) / det;
    if (!std::isfinite(da) || !std::isfinite(db)) break;
    turn(a.ca, a.sa, da), turn(a.cb, a.sb, db);
  }
  return res;
}

// The rotations R' = Rz(alpha) Rx(beta) of the octic's real roots, appended to out; false when the
// roots could not be isolated, their count or the poses' is odd, or two poses share a beta (the
// caller falls back to the generic core).
bool solve_frame(const Eigen::Matrix3d& M2, const Eigen::Matrix3d& M3, const Octic& o,
                 std::array<Eigen::Matrix3d, 8>& out, int& n) {
  Octic p;
  for (int k = 0; k < 9; ++k) p[k] = o[k] / o[8];
  detail::OcticRoots taus;
  if (!detail::octic_real_roots(p, taus) || taus.n % 2 == 1) return false;
  Angles found[8];
  for (int r = 0; r < taus.n; ++r) {
    const double tau = taus.z[r], h = 1 / (1 + tau * tau);
    Angles a{0, 0, (1 - tau * tau) * h, 2 * tau * h};
    const Eigen::Vector3d m2 = M2 * Eigen::Vector3d(a.cb, a.sb, 1), m3 = M3 * Eigen::Vector3d(a.cb, a.sb, 1);
    const Eigen::Vector3d w = m2.cross(m3);
    const double wn = std::hypot(w[0], w[1]);  // = |w_z| at a root
    // M_2 v || M_3 v: two poses with this beta (they differ by a turn about n_1), the octic's
    // double root, which rounding may split or lose; alpha is not fixed by w: generic core
    if (!(wn * wn > 1e-16 * m2.squaredNorm() * m3.squaredNorm())) {
      detail::note_minimal_branch(detail::kP3lSharedBeta);
      return false;
    }
    const double sign = w[2] < 0 ? -1 : 1;  // u = w / w_z
    a.ca = sign * w[0] / wn, a.sa = sign * w[1] / wn;
    if (!(polish(M2, M3, a) < 1e-11)) continue;
    bool dup = false;
    for (int k = 0; k < n && !dup; ++k)
      dup = std::abs(a.ca - found[k].ca) + std::abs(a.sa - found[k].sa) + std::abs(a.cb - found[k].cb) +
                std::abs(a.sb - found[k].sb) <
            1e-9;
    if (dup) continue;
    found[n] = a;
    Eigen::Matrix3d& R = out[n++];         // Rz(alpha) Rx(beta)
    R << a.ca, -a.sa * a.cb, a.sa * a.sb,  //
        a.sa, a.ca * a.cb, -a.ca * a.sb,   //
        0, a.sb, a.cb;
  }
  return n % 2 == 0;  // real poses come in pairs (with complex ones): an odd count lost one
}

std::vector<Pose> generic(const Eigen::Matrix<double, 3, 6>& L, const Eigen::Matrix3d& N) {
  detail::PlaneNormals n;
  for (int j = 0; j < 3; ++j) n.col(2 * j) = n.col(2 * j + 1) = N.col(j);
  return detail::solve_plane_constraints(n, L);
}

}  // namespace

std::vector<Pose> p3l(const Eigen::Matrix<double, 3, 6>& L, const Eigen::Matrix3d& N) {
  std::vector<Pose> poses;
  Eigen::Matrix3d n, d;  // unit normals and directions (columns)
  for (int j = 0; j < 3; ++j) {
    const double nn = N.col(j).norm(), dn = (L.col(2 * j + 1) - L.col(2 * j)).norm();
    if (!(nn > 0) || !(dn > 0) || !std::isfinite(nn) || !std::isfinite(dn)) return poses;
    n.col(j) = N.col(j) / nn;
    d.col(j) = (L.col(2 * j + 1) - L.col(2 * j)) / dn;
  }
  const Eigen::Vector3d c23 = n.col(1).cross(n.col(2)), c31 = n.col(2).cross(n.col(0)),
                        c12 = n.col(0).cross(n.col(1));
  const double det = n.col(0).dot(c23);
  if (!(std::abs(det) > 1e-10)) return poses;  // t undetermined
  const Eigen::Matrix3d Rc = frame_to_e3(n.col(0));
  Eigen::Matrix3d Rw = frame_to_e3(d.col(0));  // rows (a, d x a, d): d to e_3; e_1 wanted
  Rw.row(0).swap(Rw.row(2));                   // rows (d, d x a, a): det -1,
  Rw.row(1) *= -1;                             // rows (d, a x d, a): det +1, d to e_1
  std::array<Eigen::Matrix3d, 8> Rp;
  int count = 0;
  bool solved = false;
  for (int frame = 0; frame < 2 && !solved; ++frame) {
    if (frame == 1) Rw = (Eigen::Matrix3d() << 1, 0, 0, 0, 0, 1, 0, -1, 0).finished() * Rw;  // e_1 fixed
    const Eigen::Matrix3d nc = Rc * n, dw = Rw * d;
    const Eigen::Matrix3d M2 = line_form(nc.col(1), dw.col(1)), M3 = line_form(nc.col(2), dw.col(2));
    const Octic o = p3l_octic(M2, M3);
    double omax = 0;
    for (double x : o) omax = std::max(omax, std::abs(x));
    if (!(std::abs(o[8]) > 1e-10 * omax)) {  // a root near tau = infinity: turn the frame
      if (frame == 0) detail::note_minimal_branch(detail::kP3lFrameTurn);
      continue;
    }
    count = 0;
    if (!solve_frame(M2, M3, o, Rp, count)) {
      detail::note_minimal_branch(detail::kP3lRoots);
      return generic(L, N);
    }
    solved = true;
  }
  if (!solved) {
    detail::note_minimal_branch(detail::kP3lNoFrame);
    return generic(L, N);
  }
  poses.reserve(count);
  for (int k = 0; k < count; ++k) {
    Pose p;
    p.R = Rc.transpose() * Rp[k] * Rw;
    Eigen::Vector3d b;  // n_j^T t = -n_j^T R m_j, m_j the midpoint of line j
    for (int j = 0; j < 3; ++j) b[j] = -n.col(j).dot(p.R * (0.5 * (L.col(2 * j) + L.col(2 * j + 1))));
    p.t = (b[0] * c23 + b[1] * c31 + b[2] * c12) / det;
    if (p.R.allFinite() && p.t.allFinite()) poses.push_back(p);
  }
  return poses;
}

}  // namespace sospnp
