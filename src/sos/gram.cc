#include "sos/gram.h"

#include <Eigen/Geometry>
#include <cmath>

namespace sospnp::detail {

namespace {

template <int V>
FormBasis<V> build_basis() {
  FormBasis<V> B;
  int k = 0;
  for (int a = 0; a < V; ++a)
    for (int b = a; b < V; ++b) {
      B.quad[k] = {a, b};
      B.quad_index[a][b] = B.quad_index[b][a] = k;
      ++k;
    }
  // Quartic exponents in lexicographically decreasing order of (e0, e1, ...).
  k = 0;
  std::array<int, V> e{};
  auto rec = [&](auto&& self, int var, int left) -> void {
    if (var == V - 1) {
      e[var] = left;
      B.exps[k++] = e;
      return;
    }
    for (int p = left; p >= 0; --p) {
      e[var] = p;
      self(self, var + 1, left - p);
    }
  };
  rec(rec, 0, 4);
  for (int i = 0; i < B.kQuad; ++i)
    for (int j = 0; j < B.kQuad; ++j) {
      std::array<int, V> ex{};
      ex[B.quad[i][0]]++;
      ex[B.quad[i][1]]++;
      ex[B.quad[j][0]]++;
      ex[B.quad[j][1]]++;
      B.product[i][j] = B.quartic_index(ex);
    }
  const auto& qi = B.quad_index;
  k = 0;
  for (int a = 0; a < V; ++a)
    for (int b = a + 1; b < V; ++b) {
      auto& s = B.kernel[k++];
      s.add(qi[a][a], qi[b][b], 1.0);
      s.add(qi[a][b], qi[a][b], -2.0);
    }
  for (int i = 0; i < V; ++i)
    for (int j = 0; j < V; ++j)
      for (int l = j + 1; l < V; ++l) {
        if (j == i || l == i) continue;
        auto& s = B.kernel[k++];
        s.add(qi[i][i], qi[j][l], 1.0);
        s.add(qi[i][j], qi[i][l], -1.0);
      }
  if constexpr (V == 4) {
    auto& s1 = B.kernel[k++];
    s1.add(qi[0][1], qi[2][3], 1.0);
    s1.add(qi[0][2], qi[1][3], -1.0);
    auto& s2 = B.kernel[k++];
    s2.add(qi[0][1], qi[2][3], 1.0);
    s2.add(qi[0][3], qi[1][2], -1.0);
  }
  B.H.setZero();
  for (int i = 0; i < B.kQuad; ++i) B.H(i, i) = (B.quad[i][0] == B.quad[i][1]) ? 1.0 : 2.0;
  B.h = B.coefficients(B.H);
  // Sphere moments: E[x^4] = 3/(V(V+2)), E[x^2 y^2] = 1/(V(V+2)), odd moments vanish.
  const double unit = 1.0 / (V * (V + 2));
  for (int i = 0; i < B.kQuad; ++i)
    for (int j = 0; j < B.kQuad; ++j) {
      const auto& ex = B.exps[B.product[i][j]];
      double m = unit;
      for (int a = 0; a < V; ++a) {
        if (ex[a] % 2) {
          m = 0.0;
          break;
        }
        if (ex[a] == 4) m = 3.0 * unit;
      }
      B.centre(i, j) = m;
    }
  return B;
}

}  // namespace

template <int V>
const FormBasis<V>& FormBasis<V>::get() {
  static const FormBasis<V> basis = build_basis<V>();
  return basis;
}

template <int V>
int FormBasis<V>::quartic_index(const std::array<int, V>& e) const {
  // Count the monomials that precede e in lexicographically decreasing order.
  int idx = 0, left = 4;
  auto count = [](int vars, int deg) {  // monomials of degree deg in vars variables
    int c = 1;
    for (int i = 1; i < vars; ++i) c = c * (deg + i) / i;
    return c;
  };
  for (int var = 0; var < V - 1; ++var) {
    for (int p = left; p > e[var]; --p) idx += count(V - 1 - var, left - p);
    left -= e[var];
  }
  return idx;
}

template struct FormBasis<4>;
template struct FormBasis<3>;

const Eigen::Matrix<double, 9, 10>& rotation_from_quadratics() {
  // v = (ww, wx, wy, wz, xx, xy, xz, yy, yz, zz)
  static const Eigen::Matrix<double, 9, 10> L = [] {
    // Row-major vec R(q) for unit q = (w, x, y, z): each entry a quadratic form in q, on the
    // columns of v above.
    // clang-format off
    static constexpr double kRows[9][10] = {
    //   ww  wx  wy  wz  xx  xy  xz  yy  yz  zz
        { 1,  0,  0,  0,  1,  0,  0, -1,  0, -1},  // R00
        { 0,  0,  0, -2,  0,  2,  0,  0,  0,  0},  // R01
        { 0,  0,  2,  0,  0,  0,  2,  0,  0,  0},  // R02
        { 0,  0,  0,  2,  0,  2,  0,  0,  0,  0},  // R10
        { 1,  0,  0,  0, -1,  0,  0,  1,  0, -1},  // R11
        { 0, -2,  0,  0,  0,  0,  0,  0,  2,  0},  // R12
        { 0,  0, -2,  0,  0,  0,  2,  0,  0,  0},  // R20
        { 0,  2,  0,  0,  0,  0,  0,  0,  2,  0},  // R21
        { 1,  0,  0,  0, -1,  0,  0, -1,  0,  1}}; // R22
    // clang-format on
    Eigen::Matrix<double, 9, 10> m;
    for (int r = 0; r < 9; ++r)
      for (int c = 0; c < 10; ++c) m(r, c) = kRows[r][c];
    return m;
  }();
  return L;
}

Eigen::Matrix3d quaternion_to_rotation(const Eigen::Vector4d& q) {
  const Eigen::Vector4d u = q / q.norm();
  return Eigen::Quaterniond(u[0], u[1], u[2], u[3]).toRotationMatrix();
}

Eigen::Vector4d rotation_to_quaternion(const Eigen::Matrix3d& R) {
  Eigen::Quaterniond qq(R);
  Eigen::Vector4d q(qq.w(), qq.x(), qq.y(), qq.z());
  if (q[0] < 0) q = -q;
  return q / q.norm();
}

}  // namespace sospnp::detail
