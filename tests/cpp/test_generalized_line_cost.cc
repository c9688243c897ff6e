// build_generalized_point_line_cost (src/geometry/generalized_line_cost.h) against a direct
// reference: for random rotations R, min over t of the rig's
//   E(R, t) = sum_i w_i |(I - u_i u_i^T)(R X_i + t - c_i)|^2 + sum_j v_j sum_k (n_j^T (R P_jk + t - d_j))^2
// by a plain long-double 3x3 solve, against the quartic (units * p4(q)), the cost's t(R) and E
// evaluated directly (generalized_eq1_cost + generalized_line_eq1_cost); lines only, points and
// lines, weights (points unweighted with line weights too), origins far from the points. The
// depth forms: generalized_depth_form along a line's camera axis is its depth at t(R).
#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "geometry/generalized_line_cost.h"
#include "harness.h"
#include "sos/gram.h"

using namespace sospnp::detail;
using LD = long double;

namespace {

struct Scene {
  Eigen::Matrix3Xd X, U, C, L, N, D, A;
  Eigen::VectorXd w, v;
};

Scene make_scene(std::mt19937& rng, int n, int m, int weighting) {
  std::uniform_real_distribution<double> u(-1, 1), pos(0.1, 2);
  std::normal_distribution<double> nd(0, 1);
  Scene s;
  s.X.resize(3, n), s.U.resize(3, n), s.C.resize(3, n);
  s.L.resize(3, 2 * m), s.N.resize(3, m), s.D.resize(3, m), s.A.resize(3, m);
  const Eigen::Vector3d off(300, -100, 50), rig(-40, 20, 10);  // far offsets: the shifts remove them
  for (int i = 0; i < n; ++i) {
    s.X.col(i) = Eigen::Vector3d(u(rng), u(rng), u(rng)) + off;
    s.U.col(i) = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)) * pos(rng);
    s.C.col(i) = Eigen::Vector3d(u(rng), u(rng), u(rng)) + rig;
  }
  for (int j = 0; j < 2 * m; ++j) s.L.col(j) = Eigen::Vector3d(u(rng), u(rng), u(rng)) + off;
  for (int j = 0; j < m; ++j) {
    s.N.col(j) = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)) * pos(rng);
    s.D.col(j) = Eigen::Vector3d(u(rng), u(rng), u(rng)) + rig;
    s.A.col(j) = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)) * pos(rng);
  }
  if (weighting == 1) s.w = Eigen::VectorXd::NullaryExpr(n, [&] { return pos(rng); });
  if (weighting >= 1) s.v = Eigen::VectorXd::NullaryExpr(m, [&] { return 3 * pos(rng); });
  if (weighting >= 1 && m > 3) s.v[1] = 0;  // a line that does not count
  return s;
}

// min_t E(R, t) and t* in long double, by the blocks (w Q, R p - c).
LD direct_min(const Scene& s, const Eigen::Matrix3d& R, Eigen::Vector3d& t_out) {
  using M3 = Eigen::Matrix<LD, 3, 3>;
  using V3 = Eigen::Matrix<LD, 3, 1>;
  std::vector<std::pair<M3, V3>> blocks;
  for (Eigen::Index i = 0; i < s.X.cols(); ++i) {
    const V3 u = s.U.col(i).cast<LD>().normalized();
    const LD w = s.w.size() ? s.w[i] : 1;
    blocks.push_back({w * (M3::Identity() - u * u.transpose()), (R * s.X.col(i) - s.C.col(i)).cast<LD>()});
  }
  for (Eigen::Index j = 0; j < s.N.cols(); ++j) {
    const V3 nn = s.N.col(j).cast<LD>().normalized();
    const LD v = s.v.size() ? s.v[j] : 1;
    for (int k = 0; k < 2; ++k)
      blocks.push_back({v * nn * nn.transpose(), (R * s.L.col(2 * j + k) - s.D.col(j)).cast<LD>()});
  }
  M3 S = M3::Zero();
  V3 b = V3::Zero();
  for (const auto& [Q, x] : blocks) {
    S += Q;
    b -= Q * x;
  }
  const V3 t = S.inverse() * b;
  LD e = 0;
  for (const auto& [Q, x] : blocks) e += (x + t).dot(Q * (x + t));
  t_out = t.cast<double>();
  return e;
}

void check_scene(std::mt19937& rng, int n, int m, int weighting) {
  const Scene s = make_scene(rng, n, m, weighting);
  const GeneralizedCost gc = build_generalized_point_line_cost(s.X, s.U, s.C, s.w, s.L, s.N, s.D, s.v);
  CHECK(gc.cost.translation_determined && gc.origins_checked && !gc.central, "n=%d m=%d", n, m);
  std::normal_distribution<double> nd(0, 1);
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector4d q = Eigen::Vector4d(nd(rng), nd(rng), nd(rng), nd(rng)).normalized();
    const Eigen::Matrix3d R = quaternion_to_rotation(q);
    Eigen::Vector3d t_ref;
    const double e_ref = static_cast<double>(direct_min(s, R, t_ref));
    const double e_quartic = gc.cost.quartic.value(q) * gc.cost.to_input_units();
    const Eigen::Vector3d t = gc.translation(R);
    const double e_direct = generalized_eq1_cost(gc, R, t, s.X, s.U, s.C, s.w) +
                            generalized_line_eq1_cost(gc, R, t, s.L, s.N, s.D, s.A, s.v);
    const double tol = 1e-9 * std::max(e_ref, 1e-3);
    CHECK(std::abs(e_quartic - e_ref) <= tol, "n=%d m=%d w=%d: p4 %.17g vs %.17g", n, m, weighting, e_quartic,
          e_ref);
    CHECK(std::abs(e_direct - e_ref) <= tol, "n=%d m=%d w=%d: E %.17g vs %.17g", n, m, weighting, e_direct,
          e_ref);
    CHECK((t - t_ref).norm() <= 1e-8 * (1 + t_ref.norm()), "n=%d m=%d: t", n, m);
    // a line point's depth along its camera's axis from its centre, as a form in q at t(R)
    for (Eigen::Index j = 0; j < std::min<Eigen::Index>(m, 3); ++j) {
      const Eigen::Vector3d a = s.A.col(j).normalized(), P = s.L.col(2 * j);
      const double depth = a.dot(R * P + t - s.D.col(j));
      const Eigen::Matrix4d M = generalized_depth_form(gc, P, a, s.D.col(j));
      const double form = gc.cost.scale * q.dot(M * q);
      CHECK(std::abs(form - depth) <= 1e-9 * (1 + std::abs(depth)), "n=%d m=%d: depth %.17g vs %.17g", n, m,
            form, depth);
    }
  }
}

}  // namespace

int main() {
  std::mt19937 rng(11);
  for (int weighting : {0, 1, 2})
    for (auto [n, m] : {std::pair{0, 4}, {0, 20}, {1, 3}, {2, 2}, {3, 3}, {10, 10}, {100, 5}, {50, 50}})
      check_scene(rng, n, m, weighting);
  return sospnp_test::report();
}
