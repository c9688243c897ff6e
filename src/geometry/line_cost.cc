#include "geometry/line_cost.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

// The lines' blocks: their moments and their share of E by the points' kernels (cost.cc: each
// line's two points as points, its normal as their bearing), the degeneracy test in plain loops.

namespace sospnp::detail {

namespace {
double line_weight(const Eigen::Ref<const Eigen::VectorXd>& v, Eigen::Index j) {
  return v.size() == 0 ? 1.0 : v[j];
}
}  // namespace

// The lines' points through the points' kernels (cost.h line_point_moments): n n^T / |n|^2 in
// place of u u^T, so the normals may have any non-zero length.
RankOneMoments line_moments(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                            const Eigen::Ref<const Eigen::VectorXd>& line_weights, double wmax,
                            const Eigen::Vector3d& o) {
  return line_point_moments(lines3d, normals, line_weights, wmax, o);
}

PointLineShift point_line_shift(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                const Eigen::Ref<const Eigen::VectorXd>& weights,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                const Eigen::Ref<const Eigen::VectorXd>& line_weights) {
  PointLineShift out;
  const Eigen::Index n = points.cols(), m = lines3d.cols() / 2;
  const bool weighted = weights.size() == n && n > 0;
  // The weights relative to the largest of both kinds (cost.h: the factor goes into trace_norm).
  double wmax = 0;
  if (n > 0) wmax = weighted ? weights.maxCoeff() : 1.0;
  if (m > 0) wmax = std::max(wmax, line_weights.size() == m ? line_weights.maxCoeff() : 1.0);
  if (!(wmax > 0)) wmax = 1.0;
  out.wmax = wmax;
  // The shift: the first point that counts, else the first point of the first line that counts.
  for (Eigen::Index i = 0; i < n && out.first_point < 0; ++i)
    if (!weighted || weights[i] > 0) out.first_point = i;
  if (out.first_point >= 0) {
    out.origin = points.col(out.first_point);
  } else {
    for (Eigen::Index j = 0; j < m && out.first_line < 0; ++j)
      if (line_weight(line_weights, j) > 0) out.first_line = j;
    if (out.first_line >= 0) out.origin = lines3d.col(2 * out.first_line);
  }
  return out;
}

Cost build_point_line_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                           const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                           const Eigen::Ref<const Eigen::VectorXd>& weights,
                           const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                           const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                           const Eigen::Ref<const Eigen::VectorXd>& line_weights) {
  const bool weighted = weights.size() == points.cols() && points.cols() > 0;
  const PointLineShift sh = point_line_shift(points, weights, lines3d, line_weights);
  const double wmax = sh.wmax;
  const Eigen::Vector3d origin = sh.origin;
  const RankOneMoments lines = line_moments(lines3d, normals, line_weights, wmax, origin);
  if (weighted) return build_cost(points, bearings, weights, wmax, origin, &lines);
  // Unweighted points enter build_cost's pass with weight 1, not 1 / wmax: when the lines'
  // weights set wmax, the points' unit weights go in explicitly.
  if (wmax != 1.0)
    return build_cost(points, bearings, Eigen::VectorXd::Ones(points.cols()), wmax, origin, &lines);
  return build_cost(points, bearings, Eigen::VectorXd(), wmax, origin, &lines);
}

double line_eq1_cost(const Cost& cost, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                     const Eigen::Ref<const Eigen::VectorXd>& line_weights, int* positive_depths) {
  return line_point_cost(cost, R, t, lines3d, normals, line_weights, positive_depths);
}

namespace {

// dd = sum v d d^T is singular to 1e-12 (its middle eigenvalue against the largest): the lines
// all parallel. dd is positive semidefinite, e0 <= e1 <= e2, and the sum c2 of its principal
// 2x2 minors is e0 e1 + e0 e2 + e1 e2, between e1 e2 and 3 e1 e2, with e2 <= tr: so c2 > 3e-6 tr^2
// proves e1 > 1e-6 e2, a million times the threshold and far beyond the eigenvalues' rounding
// (~1e-16 tr): the eigenvalues, which decide only the cases near singular, give the same answer.
bool directions_all_parallel(const Eigen::Matrix3d& dd) {
  const double tr = dd.trace();
  const double c2 = dd(0, 0) * dd(1, 1) - dd(0, 1) * dd(1, 0) + dd(0, 0) * dd(2, 2) - dd(0, 2) * dd(2, 0) +
                    dd(1, 1) * dd(2, 2) - dd(1, 2) * dd(2, 1);
  if (c2 > 3e-6 * tr * tr) return false;
  const Eigen::Vector3d ev =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(dd, Eigen::EigenvaluesOnly).eigenvalues();
  return ev[1] <= 1e-12 * ev[2];
}

// A pair of lines (the first two that count) that settles lines_leave_pose_free's answer as
// false without its passes, when far from both of its tolerances. At sin^2 s of each other,
// v1 v2 s / (v1 + v2) is a lower bound on dd's middle eigenvalue (Weyl: the other lines add a
// PSD term) and sv an upper bound on its largest, so a ratio > 1e-6 is not all parallel (1e-12).
// Skew at distance delta, every point y has distances to the two lines summing to >= delta, so
// dist2 >= min(v1, v2) delta^2 / 2 whatever y: min(v1, v2) delta^2 > 1e-8 sv s2 (s2 the lines'
// points' spread, the test's) is not all through one point (1e-12). s2: the caller's (scatter
// > 0), else bounded above by the uncentred spread / sv about o (a pass over the lines). Both
// margins are far beyond the rounding of either s2; NaN or overflow fail them (the full test
// decides).
bool pair_fixes_pose(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                     const Eigen::Ref<const Eigen::VectorXd>& line_weights, const Eigen::Vector3d& o,
                     double scatter) {
  const Eigen::Index m = lines3d.cols() / 2;
  Eigen::Index first[2] = {-1, -1};
  for (Eigen::Index j = 0, k = 0; j < m && k < 2; ++j)
    if (line_weight(line_weights, j) > 0) first[k++] = j;
  if (first[1] < 0) return false;
  double sv = line_weights.size() ? line_weights.sum() : static_cast<double>(m), spread = 0;
  if (scatter > 0) {
    spread = sv * scatter;
  } else {
    // the uncentred spread in four partial sums (no branch, no chain of dependent adds)
    double spread4[4] = {};
    for (Eigen::Index j = 0; j < m; ++j) {
      const double v = line_weight(line_weights, j), u = v > 0 ? v : 0.0;
      const Eigen::Vector3d a = lines3d.col(2 * j) - o, c = lines3d.col(2 * j + 1) - o;
      spread4[j & 3] += 0.5 * u * (a.squaredNorm() + c.squaredNorm());
    }
    spread = (spread4[0] + spread4[1]) + (spread4[2] + spread4[3]);
  }
  const double v1 = line_weight(line_weights, first[0]), v2 = line_weight(line_weights, first[1]);
  const Eigen::Vector3d a1 = lines3d.col(2 * first[0]) - o, a2 = lines3d.col(2 * first[1]) - o;
  const Eigen::Vector3d e1 = (lines3d.col(2 * first[0] + 1) - o) - a1,
                        e2 = (lines3d.col(2 * first[1] + 1) - o) - a2;
  const Eigen::Vector3d w = e1.cross(e2);
  const double ww = w.squaredNorm(), g = w.dot(a2 - a1);
  const double sin2 = ww / (e1.squaredNorm() * e2.squaredNorm()), delta2 = g * g / ww;
  return v1 * v2 * sin2 > 1e-6 * (v1 + v2) * sv && std::min(v1, v2) * delta2 > 1e-8 * spread;
}

}  // namespace

bool lines_leave_pose_free(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                           const Eigen::Ref<const Eigen::VectorXd>& line_weights, bool shortcut,
                           double scatter) {
  // D = sum v (I - d d^T) (d the unit direction): singular iff all lines are parallel. Else the
  // point y nearest to all lines (least squares) and its mean squared distance to them.
  const Eigen::Index m = lines3d.cols() / 2;
  Eigen::Matrix3d D = Eigen::Matrix3d::Zero(), dd = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero(), mean = Eigen::Vector3d::Zero();
  double sv = 0, spread = 0;
  const Eigen::Vector3d o = m > 0 ? Eigen::Vector3d(lines3d.col(0)) : Eigen::Vector3d::Zero();
  if (shortcut && pair_fixes_pose(lines3d, line_weights, o, scatter)) return false;  // most calls
  Eigen::Matrix3Xd dirs(3, m);  // the unit directions, for the second pass
  for (Eigen::Index j = 0; j < m; ++j) {
    const double v = line_weight(line_weights, j);
    if (!(v > 0)) continue;
    const Eigen::Vector3d a = lines3d.col(2 * j) - o, c = lines3d.col(2 * j + 1) - o;
    const Eigen::Vector3d d = unit(c - a);
    dirs.col(j) = d;
    const Eigen::Matrix3d Pj = Eigen::Matrix3d::Identity() - d * d.transpose();
    D += v * Pj;
    dd += v * d * d.transpose();
    b += v * Pj * a;
    mean += 0.5 * v * (a + c);
    spread += 0.5 * v * (a.squaredNorm() + c.squaredNorm());
    sv += v;
  }
  if (!(sv > 0)) return true;
  if (directions_all_parallel(dd)) return true;
  const Eigen::Vector3d y = D.inverse() * b;
  double dist2 = 0;
  for (Eigen::Index j = 0; j < m; ++j) {
    const double v = line_weight(line_weights, j);
    if (!(v > 0)) continue;
    const Eigen::Vector3d a = lines3d.col(2 * j) - o;
    const Eigen::Vector3d d = dirs.col(j);
    dist2 += v * (y - a - d * d.dot(y - a)).squaredNorm();
  }
  mean /= sv;
  const double s2 = spread / sv - mean.squaredNorm();  // the lines' points' spread
  return dist2 / sv <= 1e-12 * std::max(s2, 0.0);      // all through y
}

}  // namespace sospnp::detail
