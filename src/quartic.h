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

  double value(const Vec& q) const {
    const auto v = Basis::get().quadratics(q);
    return v.dot(G * v);
  }

  // value, gradient and Hessian at q
  double derivatives(const Vec& q, Vec& grad, Mat& hess) const {
    const Basis& B = Basis::get();
    const auto v = B.quadratics(q);
    // J = dv/dq (kQuad x V): d(q_a q_b)/dq_c = q_b [c == a] + q_a [c == b]
    Eigen::Matrix<double, Basis::kQuad, V> J = Eigen::Matrix<double, Basis::kQuad, V>::Zero();
    for (int i = 0; i < Basis::kQuad; ++i) {
      const int a = B.quad[i][0], b = B.quad[i][1];
      J(i, a) += q[b];
      J(i, b) += q[a];
    }
    const auto Gv = (G * v).eval();
    grad = 2.0 * J.transpose() * Gv;
    hess = 2.0 * J.transpose() * G * J;
    // + 2 sum_i (Gv)_i d^2 v_i / dq^2, with d^2(q_a q_b) = E_ab + E_ba
    for (int i = 0; i < Basis::kQuad; ++i) {
      const int a = B.quad[i][0], b = B.quad[i][1];
      hess(a, b) += 2.0 * Gv[i];
      hess(b, a) += 2.0 * Gv[i];
    }
    return v.dot(Gv);
  }
};

using Quartic4 = QuarticForm<4>;
using Quartic3 = QuarticForm<3>;

}  // namespace sospnp::detail
