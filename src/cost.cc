#include "cost.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>

namespace sospnp::detail {

namespace {
// Unit vector along b without overflow or underflow in |b|^2 (b != 0).
Eigen::Vector3d unit(const Eigen::Vector3d& b) {
  const double m = b.cwiseAbs().maxCoeff();
  return (b / m).normalized();
}
}  // namespace

Cost build_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights) {
  Cost cost;
  const int n = static_cast<int>(points.cols());
  cost.n = n;
  const bool weighted = weights.size() == n;
  // Weights enter relative to the largest one (no overflow for any scale); the factor goes
  // into trace_norm below, so costs stay in input units.
  const double wmax = weighted ? weights.maxCoeff() : 1.0;
  // Shift by the first point: exact, and it removes any large offset before the sums.
  const Eigen::Vector3d origin = points.col(0);

  Eigen::Matrix3d Qs = Eigen::Matrix3d::Zero();                           // sum w Q
  Eigen::Matrix<double, 3, 9> QC = Eigen::Matrix<double, 3, 9>::Zero();   // sum w Q C
  Eigen::Matrix<double, 9, 9> CQC = Eigen::Matrix<double, 9, 9>::Zero();  // sum w Q (x) p p^T
  Eigen::Vector3d sum_p = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum_pp = Eigen::Matrix3d::Zero();
  double sum_w = 0;
  for (int i = 0; i < n; ++i) {
    const double w = weighted ? weights[i] / wmax : 1.0;
    const Eigen::Vector3d p = points.col(i) - origin;
    const Eigen::Vector3d u = unit(bearings.col(i));
    const Eigen::Matrix3d Q = w * (Eigen::Matrix3d::Identity() - u * u.transpose());
    const Eigen::Matrix3d pp = p * p.transpose();
    Qs += Q;
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) {
        QC.block<1, 3>(a, 3 * c) += Q(a, c) * p.transpose();
        CQC.block<3, 3>(3 * a, 3 * c) += Q(a, c) * pp;
      }
    sum_w += w;
    sum_p += w * p;
    sum_pp += w * pp;
  }
  const Eigen::Vector3d mean = sum_p / sum_w;
  const Eigen::Matrix3d scatter = sum_pp / sum_w - mean * mean.transpose();
  const double s2 = scatter.trace();
  cost.scale = s2 > 0 ? std::sqrt(s2) : 1.0;
  cost.centroid = origin + mean;

  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es_scatter(scatter);
  const double smax = std::max(es_scatter.eigenvalues()[2], 0.0);
  cost.planar = es_scatter.eigenvalues()[0] <= 1e-6 * smax;
  cost.collinear = es_scatter.eigenvalues()[1] <= 1e-12 * smax;
  cost.plane_normal = es_scatter.eigenvectors().col(0);

  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es_q(Qs);
  // Nearly parallel bearings make t (and P's rounding) blow up: treat cond(sum Q) > 1e10 as
  // degenerate.
  cost.translation_determined = es_q.eigenvalues()[0] > 1e-10 * std::max(Qs.trace(), 1e-300);

  // Normalise: p' = p / s  =>  QC' = QC / s, CQC' = CQC / s^2.
  const double s = cost.scale;
  QC /= s;
  CQC /= s * s;
  const Eigen::Matrix3d Qs_inv = Qs.inverse();
  cost.A = Qs_inv * QC;
  cost.P = CQC - QC.transpose() * cost.A;
  cost.P = 0.5 * (cost.P + cost.P.transpose()).eval();
  const double tr = cost.P.trace();
  cost.trace_norm = tr > 0 ? tr : 1.0;
  cost.P /= cost.trace_norm;
  cost.trace_norm *= wmax;
  cost.origin = origin;
  const auto& L = rotation_from_quadratics();
  cost.quartic.G = L.transpose() * cost.P * L;
  return cost;
}

Eigen::Vector3d Cost::translation(const Eigen::Matrix3d& R) const {
  Eigen::Matrix<double, 9, 1> r;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r[3 * a + b] = R(a, b);
  const Eigen::Vector3d t_norm = -A * r;
  return scale * t_norm - R * origin;
}

int Cost::positive_depths(const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                          const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                          const Eigen::Ref<const Eigen::Matrix3Xd>& bearings) const {
  // Evaluate around the shift so that large offsets cancel exactly in R (p - o) + (t + R o).
  const Eigen::Vector3d t_shift = t + R * origin;
  int count = 0;
  for (int i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d x = R * (points.col(i) - origin) + t_shift;
    if (unit(bearings.col(i)).dot(x) > 0) ++count;
  }
  return count;
}

double eq1_cost(const Cost& cost, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights) {
  const Eigen::Vector3d t_shift = t + R * cost.origin;
  const bool weighted = weights.size() == points.cols();
  double e = 0;
  for (int i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d x = R * (points.col(i) - cost.origin) + t_shift;
    const Eigen::Vector3d u = unit(bearings.col(i));
    const Eigen::Vector3d res = x - u * u.dot(x);
    e += (weighted ? weights[i] : 1.0) * res.squaredNorm();
  }
  return e;
}

}  // namespace sospnp::detail
