#include "geometry/line_cost.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

// The lines' blocks are few (an image has tens of lines, not thousands of points): plain loops,
// one line at a time; the points go through build_cost's SIMD pass.

namespace sospnp::detail {

namespace {
double line_weight(const Eigen::Ref<const Eigen::VectorXd>& v, Eigen::Index j) {
  return v.size() == 0 ? 1.0 : v[j];
}

}  // namespace

// The rank-one moments of the lines' points (cost.h): weights v / wmax, points shifted by o.
// One pass over the lines, fixed-size and on the stack: per point, S += v beta and one 6 x 10
// outer product n n^T (v beta)^T added column by column (N is column-major: contiguous 6-vector
// updates). Each entry gets the same products in the same order as a point-by-point sum, so the
// bits do not depend on this layout (summing a line's two beta first would halve the products
// but move the last bits, enough to flip the tie between the exact poses of a minimal sample).
RankOneMoments line_moments(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                            const Eigen::Ref<const Eigen::VectorXd>& line_weights, double wmax,
                            const Eigen::Vector3d& o) {
  Eigen::Matrix<double, 6, 10> N = Eigen::Matrix<double, 6, 10>::Zero();
  Eigen::Matrix<double, 10, 1> S = Eigen::Matrix<double, 10, 1>::Zero();
  for (Eigen::Index j = 0; j < normals.cols(); ++j) {
    const double v = line_weight(line_weights, j) / wmax;
    if (!(v > 0)) continue;
    const Eigen::Vector3d n = unit(normals.col(j));
    Eigen::Matrix<double, 6, 1> nn;
    nn << n[0] * n[0], n[0] * n[1], n[0] * n[2], n[1] * n[1], n[1] * n[2], n[2] * n[2];
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3d p = lines3d.col(2 * j + k) - o;
      Eigen::Matrix<double, 10, 1> beta;
      beta << p[0] * p[0], p[0] * p[1], p[0] * p[2], p[1] * p[1], p[1] * p[2], p[2] * p[2], p[0], p[1], p[2],
          1.0;
      beta *= v;
      S += beta;
      N.noalias() += nn * beta.transpose();
    }
  }
  RankOneMoments out;
  out.N = N;
  out.S = S.transpose();
  return out;
}

Eigen::Matrix3Xd unit_columns(const Eigen::Ref<const Eigen::Matrix3Xd>& normals) {
  Eigen::Matrix3Xd out(3, normals.cols());
  for (Eigen::Index j = 0; j < normals.cols(); ++j) out.col(j) = unit(normals.col(j));
  return out;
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
                     const Eigen::Ref<const Eigen::Matrix3Xd>& unit_normals,
                     const Eigen::Ref<const Eigen::VectorXd>& line_weights, int* positive_depths) {
  // x = R (P - o) + (t + R o): the shifted points, as eq1_cost (accurate for tiny residuals).
  const Eigen::Vector3d t_shift = t + R * cost.origin;
  double e = 0;
  int count = 0;
  for (Eigen::Index j = 0; j < unit_normals.cols(); ++j) {
    const Eigen::Vector3d n = unit_normals.col(j);
    const double v = line_weight(line_weights, j);
    const Eigen::Vector3d x0 = R * (lines3d.col(2 * j) - cost.origin) + t_shift;
    const Eigen::Vector3d x1 = R * (lines3d.col(2 * j + 1) - cost.origin) + t_shift;
    count += (x0[2] > 0) + (x1[2] > 0);
    if (v > 0) {
      const double d0 = n.dot(x0), d1 = n.dot(x1);
      e += v * d0 * d0;
      e += v * d1 * d1;
    }
  }
  if (positive_depths) *positive_depths = count;
  return e;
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

}  // namespace

bool lines_leave_pose_free(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                           const Eigen::Ref<const Eigen::VectorXd>& line_weights) {
  // D = sum v (I - d d^T) (d the unit direction): singular iff all lines are parallel. Else the
  // point y nearest to all lines (least squares) and its mean squared distance to them.
  const Eigen::Index m = lines3d.cols() / 2;
  Eigen::Matrix3d D = Eigen::Matrix3d::Zero(), dd = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero(), mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3Xd dirs(3, m);  // the unit directions, for the second pass
  double sv = 0, spread = 0;
  const Eigen::Vector3d o = m > 0 ? Eigen::Vector3d(lines3d.col(0)) : Eigen::Vector3d::Zero();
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
