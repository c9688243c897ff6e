#include "geometry/cost.h"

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

Eigen::Vector4d linear_rotation_estimate(const Cost& cost) {
  using Mat9 = Eigen::Matrix<double, 9, 9>;
  const Mat9 Ps = cost.P + (1e-12 * cost.P.trace()) * Mat9::Identity();
  const Eigen::LLT<Mat9> llt(Ps);
  if (llt.info() != Eigen::Success) return Eigen::Vector4d(1, 0, 0, 0);
  const Mat9 Pinv = llt.solve(Mat9::Identity());
  int j = 0;
  Pinv.diagonal().maxCoeff(&j);
  Eigen::Matrix<double, 9, 1> r = Pinv.col(j);
  for (int it = 0; it < 3; ++it) r = (Pinv * r).normalized();
  Eigen::Matrix3d M;
  M << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
  if (M.determinant() < 0) M = -M;
  // Nearest rotation to M: its polar factor, by the scaled Newton iteration M <- (g M + M^-T / g) / 2.
  Eigen::Matrix3d R = M;
  for (int it = 0; it < 8; ++it) {
    const double d = R.determinant();
    if (!(std::abs(d) > 1e-300) || !std::isfinite(d)) return Eigen::Vector4d(1, 0, 0, 0);
    const double g = std::pow(std::abs(d), -1.0 / 3.0);
    const Eigen::Matrix3d Rn = 0.5 * (g * R + R.inverse().transpose() / g);
    const double change = (Rn - R).cwiseAbs().maxCoeff();
    R = Rn;
    if (change < 1e-6) break;
  }
  return rotation_to_quaternion(R);
}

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
  // (The first point that counts: a zero-weight point contributes nothing, whatever its
  // coordinates, even huge ones whose squares would overflow.)
  int first = 0;
  while (weighted && first + 1 < n && !(weights[first] > 0)) ++first;
  const Eigen::Vector3d origin = points.col(first);

  // With Q = I - u u^T and z = u (x) p:  sum w Q = (sum w) I - sum w u u^T,
  // (sum w Q C)_{a, 3c+k} = [a == c] (sum w p)_k - sum w u_a u_c p_k,
  // sum w Q (x) p p^T = I (x) (sum w p p^T) - sum w (u u^T) (x) (p p^T).
  // All of these are entries of M = sum alpha beta^T with alpha = w (sym(u u^T), 1) and
  // beta = (sym(p p^T), p, 1) (sym: the 6 distinct entries): one 7 x 10 rank-one update per
  // point, a third of the flops of forming the 9 x 9 and 3 x 9 sums directly.
  static constexpr int kSym[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
  static constexpr int kIdx[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}};
  Eigen::Matrix<double, 7, 10> M = Eigen::Matrix<double, 7, 10>::Zero();
  for (int i = 0; i < n; ++i) {
    const double w = weighted ? weights[i] / wmax : 1.0;
    if (!(w > 0)) continue;
    const Eigen::Vector3d p = points.col(i) - origin;
    const Eigen::Vector3d u = unit(bearings.col(i));
    Eigen::Matrix<double, 7, 1> alpha;
    Eigen::Matrix<double, 10, 1> beta;
    for (int k = 0; k < 6; ++k) {
      alpha[k] = w * u[kSym[k][0]] * u[kSym[k][1]];
      beta[k] = p[kSym[k][0]] * p[kSym[k][1]];
    }
    alpha[6] = w;
    beta.segment<3>(6) = p;
    beta[9] = 1.0;
    M.noalias() += alpha * beta.transpose();
  }
  const double sum_w = M(6, 9);
  const Eigen::Vector3d sum_p = M.block<1, 3>(6, 6).transpose();
  Eigen::Matrix3d sum_pp, Qs;
  Eigen::Matrix<double, 3, 9> QC;
  Eigen::Matrix<double, 9, 9> CQC;
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) {
      const int ac = kIdx[a][c];
      sum_pp(a, c) = M(6, ac);
      Qs(a, c) = (a == c ? sum_w : 0.0) - M(ac, 9);
      for (int k = 0; k < 3; ++k) {
        QC(a, 3 * c + k) = (a == c ? sum_p[k] : 0.0) - M(ac, 6 + k);
        for (int l = 0; l < 3; ++l)
          CQC(3 * a + k, 3 * c + l) = (a == c ? M(6, kIdx[k][l]) : 0.0) - M(ac, kIdx[k][l]);
      }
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

double eq1_cost(const Cost& cost, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights, int* positive_depths) {
  const Eigen::Vector3d t_shift = t + R * cost.origin;
  const bool weighted = weights.size() == points.cols();
  double e = 0;
  int count = 0;
  for (int i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d x = R * (points.col(i) - cost.origin) + t_shift;
    const Eigen::Vector3d u = unit(bearings.col(i));
    const double d = u.dot(x);
    count += d > 0;
    if (weighted && !(weights[i] > 0)) continue;
    const Eigen::Vector3d res = x - u * d;
    e += (weighted ? weights[i] : 1.0) * res.squaredNorm();
  }
  if (positive_depths) *positive_depths = count;
  return e;
}

Eigen::Matrix4d depth_form(const Cost& cost, const Eigen::Vector3d& point, const Eigen::Vector3d& bearing) {
  // d = u^T (C_i - A) r with C_i r = R p', p' = (X - origin) / scale; r = L v.
  const Eigen::Vector3d u = bearing / bearing.cwiseAbs().maxCoeff();
  const Eigen::Vector3d un = u.normalized();
  const Eigen::Vector3d p = (point - cost.origin) / cost.scale;
  Eigen::Matrix<double, 9, 1> m9 = -cost.A.transpose() * un;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) m9[3 * a + b] += un[a] * p[b];
  const Eigen::Matrix<double, 10, 1> m10 = rotation_from_quadratics().transpose() * m9;
  const Basis4& basis = Basis4::get();
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  for (int i = 0; i < 10; ++i) {
    const int a = basis.quad[i][0], b = basis.quad[i][1];
    if (a == b) {
      M(a, a) += m10[i];
    } else {
      M(a, b) += 0.5 * m10[i];
      M(b, a) += 0.5 * m10[i];
    }
  }
  return M;
}

}  // namespace sospnp::detail
