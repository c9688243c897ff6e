// Monomial bases and Gram-matrix algebra for quartic forms in 4 and 3 variables.
//
// The one place that fixes the monomial orders:
//   quaternion q = (w, x, y, z) = (q0, q1, q2, q3);
//   v(q) = (q0q0, q0q1, q0q2, q0q3, q1q1, q1q2, q1q3, q2q2, q2q3, q3q3)   (10 quadratics);
//   the 35 quartic monomials q^a, a in N^4, |a| = 4, in the order of quartic_exponents().
// Ternary versions (3 variables, 6 quadratics, 15 quartics) follow the same rules.
#pragma once

#include <Eigen/Core>
#include <array>

namespace sospnp::detail {

// A symmetric matrix as a short list of upper-triangle entries: the matrix is
//   sum_k val[k] * (E_{r c} + E_{c r}) for r != c,  val[k] * E_{r r} for r == c.
template <int MaxEntries>
struct SparseSym {
  int count = 0;
  std::array<int, MaxEntries> row{}, col{};
  std::array<double, MaxEntries> val{};
  void add(int r, int c, double v) {
    if (r > c) std::swap(r, c);
    for (int k = 0; k < count; ++k)
      if (row[k] == r && col[k] == c) {
        val[k] += v;
        return;
      }
    row[count] = r;
    col[count] = c;
    val[count] = v;
    ++count;
  }
  template <int N>
  Eigen::Matrix<double, N, N> dense() const {
    Eigen::Matrix<double, N, N> m = Eigen::Matrix<double, N, N>::Zero();
    for (int k = 0; k < count; ++k) {
      m(row[k], col[k]) += val[k];
      if (row[k] != col[k]) m(col[k], row[k]) += val[k];
    }
    return m;
  }
};

// The pairs (a, b), a <= b, of v_i = q_a q_b in basis order, at compile time (the hot loops of
// quartic.h unroll over them).
template <int V>
constexpr std::array<std::array<int, 2>, V*(V + 1) / 2> quad_pairs() {
  std::array<std::array<int, 2>, V*(V + 1) / 2> p{};
  int k = 0;
  for (int a = 0; a < V; ++a)
    for (int b = a; b < V; ++b) p[k++] = {a, b};
  return p;
}

// Homogeneous forms of degree 4 in V variables with their degree-2 monomial basis.
template <int V>
struct FormBasis {
  static constexpr int kVars = V;
  static constexpr int kQuad = V * (V + 1) / 2;                          // 10 or 6
  static constexpr int kQuartic = V * (V + 1) * (V + 2) * (V + 3) / 24;  // 35 or 15
  static constexpr int kKernel = kQuad * (kQuad + 1) / 2 - kQuartic;     // 20 or 6

  std::array<std::array<int, 2>, kQuad> quad;         // v_i = q[quad[i][0]] q[quad[i][1]]
  std::array<std::array<int, V>, kQuartic> exps;      // exponents of quartic monomials
  std::array<std::array<int, kQuad>, kQuad> product;  // v_i v_j = monomial product[i][j]
  std::array<std::array<int, V>, V> quad_index;       // index of q_a q_b in v
  std::array<SparseSym<4>, kKernel> kernel;           // basis of {B : coeff(v^T B v) = 0}
  Eigen::Matrix<double, kQuad, kQuad> H;              // Gram matrix of |q|^4
  Eigen::Matrix<double, kQuartic, 1> h;               // coefficients of |q|^4
  Eigen::Matrix<double, kQuad, kQuad> centre;         // E[v v^T] on the unit sphere

  static const FormBasis& get();

  int quartic_index(const std::array<int, V>& e) const;

  // coefficients of v^T B v (B symmetric)
  Eigen::Matrix<double, kQuartic, 1> coefficients(const Eigen::Matrix<double, kQuad, kQuad>& B) const {
    Eigen::Matrix<double, kQuartic, 1> c = Eigen::Matrix<double, kQuartic, 1>::Zero();
    for (int i = 0; i < kQuad; ++i)
      for (int j = 0; j < kQuad; ++j) c[product[i][j]] += B(i, j);
    return c;
  }
  Eigen::Matrix<double, kQuad, 1> quadratics(const Eigen::Matrix<double, V, 1>& q) const {
    constexpr auto kP = quad_pairs<V>();  // == quad, at compile time
    Eigen::Matrix<double, kQuad, 1> v;
    for (int i = 0; i < kQuad; ++i) v[i] = q[kP[i][0]] * q[kP[i][1]];
    return v;
  }
  double monomial(const Eigen::Matrix<double, V, 1>& q, int k) const {
    double m = 1.0;
    for (int a = 0; a < V; ++a)
      for (int p = 0; p < exps[k][a]; ++p) m *= q[a];
    return m;
  }
  // The V x V second-moment matrix L(q_a q_b |q|^2) from a moment matrix X = L(v v^T).
  Eigen::Matrix<double, V, V> second_moments(const Eigen::Matrix<double, kQuad, kQuad>& X) const {
    Eigen::Matrix<double, V, V> m = Eigen::Matrix<double, V, V>::Zero();
    for (int a = 0; a < V; ++a)
      for (int b = 0; b < V; ++b)
        for (int c = 0; c < V; ++c) m(a, b) += X(quad_index[a][c], quad_index[b][c]);
    return m;
  }
};

using Basis4 = FormBasis<4>;
using Basis3 = FormBasis<3>;

// r = vec(R(q)) row-major = L * v(q), R(q) the Hamilton rotation of q = (w, x, y, z)
// (scaled by |q|^2).
const Eigen::Matrix<double, 9, 10>& rotation_from_quadratics();

Eigen::Matrix3d quaternion_to_rotation(const Eigen::Vector4d& q);  // q need not be unit
Eigen::Vector4d rotation_to_quaternion(const Eigen::Matrix3d& R);  // w >= 0

}  // namespace sospnp::detail
