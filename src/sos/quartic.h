// Quartic forms p(q) = v(q)^T G v(q) in V = 4 (quaternions) or V = 3 (slices) variables:
// value, gradient and Hessian in R^V, from a Gram matrix G (any symmetric G with the right
// coefficients works; the cost's own Gram matrix G0 = L^T P L is used).
#pragma once

#include <Eigen/Core>
#include <array>

#include "sos/gram.h"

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
    return v.dot(G.lazyProduct(v));  // coefficient-based: no GEMV kernel call at these sizes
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

// The Hessian of a quartic form as a linear map of v(q): hess_ab(q) = W.row(pair ab) v(q), with
// one row per pair a <= b (in the order of v). W comes from p's coefficients (each monomial
// q^e contributes e_a (e_b - [a == b]) c_e to the entry of q^(e - e_a - e_b)); by Euler's
// identity for a form of degree 4, grad = hess q / 3 and p = q^T grad / 4. One kQuad x kQuad
// product per evaluation instead of the Gram form's three: the form Newton (refine.h) uses.
template <int V>
struct HessianForm {
  using Basis = FormBasis<V>;
  using Vec = Eigen::Matrix<double, V, 1>;
  using Mat = Eigen::Matrix<double, V, V>;
  static constexpr int kQ = Basis::kQuad;

  Eigen::Matrix<double, kQ, kQ> W;

  // W's entries as (row, col, monomial, factor), built once per V.
  struct Table {
    std::array<int, Basis::kQuartic * kQ> row{}, col{}, monomial{};
    std::array<double, Basis::kQuartic * kQ> factor{};
    int count = 0;
  };
  static const Table& table() {
    static const Table t = [] {
      const Basis& basis = Basis::get();
      Table t;
      for (int k = 0; k < Basis::kQuartic; ++k)
        for (int r = 0; r < kQ; ++r) {
          const int a = basis.quad[r][0], b = basis.quad[r][1];
          std::array<int, V> e = basis.exps[k];
          const double factor = a == b ? e[a] * (e[a] - 1.0) : double(e[a]) * e[b];
          if (factor == 0.0) continue;
          --e[a];
          --e[b];
          int i0 = -1, i1 = -1;
          for (int x = 0; x < V; ++x)
            for (int m = 0; m < e[x]; ++m) (i0 < 0 ? i0 : i1) = x;
          t.row[t.count] = r;
          t.col[t.count] = basis.quad_index[i0][i1];
          t.monomial[t.count] = k;
          t.factor[t.count] = factor;
          ++t.count;
        }
      return t;
    }();
    return t;
  }

  explicit HessianForm(const QuarticForm<V>& p) {
    const Basis& basis = Basis::get();
    const auto c = basis.coefficients(p.G);
    const Table& t = table();
    W.setZero();
    for (int n = 0; n < t.count; ++n) W(t.row[n], t.col[n]) += t.factor[n] * c[t.monomial[n]];
  }

  double derivatives(const Vec& q, Vec& grad, Mat& hess) const {
    constexpr auto kP = quad_pairs<V>();
    const Eigen::Matrix<double, kQ, 1> h = W * QuarticForm<V>::quadratics(q);
    for (int r = 0; r < kQ; ++r) {
      hess(kP[r][0], kP[r][1]) = h[r];
      hess(kP[r][1], kP[r][0]) = h[r];
    }
    grad = hess * q * (1.0 / 3.0);
    return 0.25 * q.dot(grad);
  }
};

using Quartic4 = QuarticForm<4>;
using Quartic3 = QuarticForm<3>;

}  // namespace sospnp::detail
