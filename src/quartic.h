// Quartic forms p(q) = v(q)^T G v(q) in V = 4 (quaternions) or V = 3 (slices) variables:
// value, gradient and Hessian in R^V, from a Gram matrix G (any symmetric G with the right
// coefficients works; the cost's own Gram matrix G0 = L^T P L is used).
#pragma once

#include <Eigen/Core>

#include "gram.h"

namespace sospnp::detail {

template <int V>
struct QuarticForm {
  using Basis = FormBasis<V>;
  using Vec = Eigen::Matrix<double, V, 1>;
  using Mat = Eigen::Matrix<double, V, V>;
  using Gram = Eigen::Matrix<double, Basis::kQuad, Basis::kQuad>;
  using Coeffs = Eigen::Matrix<double, Basis::kQuartic, 1>;

  Gram G;

  explicit QuarticForm(const Gram& g = Gram::Zero()) : G(g) {}

  Coeffs coefficients() const { return Basis::get().coefficients(G); }

  static Eigen::Matrix<double, Basis::kQuad, 1> quadratics(const Vec& q) {
    constexpr auto kP = quad_pairs<V>();
    Eigen::Matrix<double, Basis::kQuad, 1> v;
    for (int i = 0; i < Basis::kQuad; ++i) v[i] = q[kP[i][0]] * q[kP[i][1]];
    return v;
  }

  double value(const Vec& q) const {
    const auto v = quadratics(q);
    return v.dot(G * v);
  }

  // value, gradient and Hessian at q. With J = dv/dq (d(q_a q_b)/dq_c = q_b [c == a] +
  // q_a [c == b], two entries per row): grad = 2 J^T G v, hess = 2 J^T G J + 2 sum_i (G v)_i
  // d^2 v_i/dq^2. J is applied through the compile-time pairs (the hot path of Newton).
  double derivatives(const Vec& q, Vec& grad, Mat& hess) const {
    constexpr auto kP = quad_pairs<V>();
    constexpr int kQ = Basis::kQuad;
    const auto v = quadratics(q);
    const Eigen::Matrix<double, kQ, 1> Gv = G * v;
    Eigen::Matrix<double, kQ, V> GJ = Eigen::Matrix<double, kQ, V>::Zero();
    grad.setZero();
    for (int i = 0; i < kQ; ++i) {
      const int a = kP[i][0], b = kP[i][1];
      GJ.col(a) += q[b] * G.col(i);
      GJ.col(b) += q[a] * G.col(i);
      grad[a] += q[b] * Gv[i];
      grad[b] += q[a] * Gv[i];
    }
    grad *= 2.0;
    hess.setZero();
    for (int i = 0; i < kQ; ++i) {
      const int a = kP[i][0], b = kP[i][1];
      hess.row(a) += q[b] * GJ.row(i);
      hess.row(b) += q[a] * GJ.row(i);
      hess(a, b) += Gv[i];
      hess(b, a) += Gv[i];
    }
    hess *= 2.0;
    return v.dot(Gv);
  }
};

using Quartic4 = QuarticForm<4>;
using Quartic3 = QuarticForm<3>;

}  // namespace sospnp::detail
