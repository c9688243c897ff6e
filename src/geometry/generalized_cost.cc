#include "geometry/generalized_cost.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>

namespace sospnp::detail {

namespace {
Eigen::Vector3d unit(const Eigen::Vector3d& b) {
  const double m = b.cwiseAbs().maxCoeff();
  return (b / m).normalized();
}
constexpr int kSquares[4] = {0, 4, 7, 9};  // q_a^2 in v(q) (gram.h): h^T v(q) = |q|^2
}  // namespace

GeneralizedCost build_generalized_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                       const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                       const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                       const Eigen::Ref<const Eigen::VectorXd>& weights) {
  GeneralizedCost gc;
  gc.cost = build_cost(points, bearings, weights);
  Cost& cost = gc.cost;
  const int n = static_cast<int>(points.cols());
  const bool weighted = weights.size() == n;
  const double wmax = weighted ? weights.maxCoeff() : 1.0;
  int first = 0;  // the same first point that counts as build_cost's
  while (weighted && first + 1 < n && !(weights[first] > 0)) ++first;
  gc.ray_origin = origins.col(first);
  for (int i = 0; i < n; ++i)
    if ((!weighted || weights[i] > 0) && origins.col(i) != gc.ray_origin) gc.central = false;
  if (gc.central) return gc;  // b = 0, k = 0: the central cost, bit for bit

  // Second pass, normalised units (p' = (p - o) / s, c' = (c - c_ref) / s, w' = w / wmax):
  // sum Q, sum Q c', sum (Q c') p'^T (= sum C^T Q c' as a 3x3), sum c'^T Q c'.
  const double s = cost.scale;
  Eigen::Matrix3d Qs = Eigen::Matrix3d::Zero(), CQc = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Qc = Eigen::Vector3d::Zero();
  double cQc = 0;
  for (int i = 0; i < n; ++i) {
    const double w = weighted ? weights[i] / wmax : 1.0;
    if (!(w > 0)) continue;
    const Eigen::Vector3d p = (points.col(i) - cost.origin) / s;
    const Eigen::Vector3d c = (origins.col(i) - gc.ray_origin) / s;
    const Eigen::Vector3d u = unit(bearings.col(i));
    const Eigen::Vector3d qc = c - u * u.dot(c);
    Qs.noalias() += w * (Eigen::Matrix3d::Identity() - u * u.transpose());
    Qc += w * qc;
    CQc.noalias() += w * qc * p.transpose();
    cQc += w * c.dot(qc);
  }
  gc.t0 = Qs.inverse() * Qc;
  // b = sum C^T Q (t0 - c') = A^T Qs t0 - sum C^T Q c' = A^T Qc - vec(CQc) (row-major vec).
  Eigen::Matrix<double, 9, 1> b = cost.A.transpose() * Qc;
  for (int a = 0; a < 3; ++a)
    for (int kk = 0; kk < 3; ++kk) b[3 * a + kk] -= CQc(a, kk);
  const double k = std::max(cQc - gc.t0.dot(Qc), 0.0);
  // build_cost divided P by tr(P_raw) = trace_norm / wmax; the 10x10 matrix is divided by
  // trace(P) + k in all.
  const double tr_raw = cost.trace_norm / wmax;
  gc.b = b / tr_raw;
  gc.k = k / tr_raw;
  const double f = 1.0 + gc.k;
  cost.P /= f;
  gc.b /= f;
  gc.k /= f;
  cost.trace_norm *= f;
  cost.planar = false;
  const auto& L = rotation_from_quadratics();
  const Eigen::Matrix<double, 10, 1> Lb = L.transpose() * gc.b;
  Eigen::Matrix<double, 10, 10> G = L.transpose() * cost.P * L;
  for (int a : kSquares) {
    G.col(a) += Lb;
    G.row(a) += Lb.transpose();
    for (int c : kSquares) G(a, c) += gc.k;
  }
  cost.quartic.G = 0.5 * (G + G.transpose());
  return gc;
}

Eigen::Vector4d generalized_rotation_estimate(const GeneralizedCost& gc) {
  const Eigen::Vector4d q_central = linear_rotation_estimate(gc.cost);
  if (gc.central) return q_central;
  // min z^T M z / z^T D z, D = diag(1 (x9), 3): at a rotation (r, 1) both parts weigh alike.
  Eigen::Matrix<double, 10, 10> M;
  M.topLeftCorner<9, 9>() = gc.cost.P;
  M.topRightCorner<9, 1>() = gc.b;
  M.bottomLeftCorner<1, 9>() = gc.b.transpose();
  M(9, 9) = gc.k;
  const double d = 1.0 / std::sqrt(3.0);
  M.row(9) *= d;
  M.col(9) *= d;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 10, 10>> es(M);
  if (es.info() != Eigen::Success) return q_central;
  const Eigen::Matrix<double, 10, 1> z = es.eigenvectors().col(0);
  const double sz = z[9] * d;
  if (!(std::abs(sz) > 1e-6 * z.head<9>().norm())) return q_central;
  Eigen::Matrix3d Mr;
  Mr << z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], z[8];
  Mr /= sz;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(Mr, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d R = svd.matrixU() * D * svd.matrixV().transpose();
  if (!R.allFinite()) return q_central;
  const Eigen::Vector4d q_affine = rotation_to_quaternion(R);
  return gc.cost.quartic.value(q_affine) < gc.cost.quartic.value(q_central) ? q_affine : q_central;
}

double generalized_eq1_cost(const GeneralizedCost& gc, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                            const Eigen::Ref<const Eigen::VectorXd>& weights, int* positive_depths) {
  const Eigen::Vector3d o = gc.cost.origin;
  const Eigen::Vector3d t_shift = t + R * o - gc.ray_origin;
  const bool weighted = weights.size() == points.cols();
  double e = 0;
  int count = 0;
  for (int i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d x = R * (points.col(i) - o) + (t_shift - (origins.col(i) - gc.ray_origin));
    const Eigen::Vector3d u = unit(bearings.col(i));
    const double dep = u.dot(x);
    count += dep > 0;
    if (weighted && !(weights[i] > 0)) continue;
    const Eigen::Vector3d res = x - u * dep;
    e += (weighted ? weights[i] : 1.0) * res.squaredNorm();
  }
  if (positive_depths) *positive_depths = count;
  return e;
}

Eigen::Matrix4d generalized_depth_form(const GeneralizedCost& gc, const Eigen::Vector3d& point,
                                       const Eigen::Vector3d& bearing, const Eigen::Vector3d& origin) {
  Eigen::Matrix4d M = depth_form(gc.cost, point, bearing);
  if (gc.central) return M;
  const Eigen::Vector3d c = (origin - gc.ray_origin) / gc.cost.scale;
  M.diagonal().array() += unit(bearing).dot(gc.t0 - c);
  return M;
}

}  // namespace sospnp::detail
