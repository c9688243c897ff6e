// build_point_line_cost (src/geometry/line_cost.h) against a direct reference: for random
// rotations R, min over t of
//   E(R, t) = sum_i w_i |(I - u_i u_i^T)(R X_i + t)|^2 + sum_j v_j sum_k (n_j^T (R P_jk + t))^2
// by a plain long-double 3x3 solve, against the quartic (units * p4(q)) and the cost's t(R);
// line_eq1_cost + eq1_cost against the same sum; lines only, points and lines, weights; and with
// no lines the cost equals build_cost's bit for bit. The front door (sospnp/pnpl.h): a noise-free
// scene's pose, degenerate line sets, line_normals.
#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <random>

#include "geometry/line_cost.h"
#include "harness.h"
#include "simd/dispatch.h"
#include "sospnp/pnpl.h"

using namespace sospnp::detail;
using LD = long double;

namespace {

struct Scene {
  Eigen::Matrix3Xd X, U, L, N;
  Eigen::VectorXd w, v;
};

Scene make_scene(std::mt19937& rng, int n, int m, bool weighted) {
  std::uniform_real_distribution<double> u(-1, 1), pos(0.1, 2);
  std::normal_distribution<double> nd(0, 1);
  Scene s;
  s.X.resize(3, n);
  s.U.resize(3, n);
  s.L.resize(3, 2 * m);
  s.N.resize(3, m);
  const Eigen::Vector3d off(300, -100, 50);  // a far offset: the shift must remove it
  for (int i = 0; i < n; ++i) {
    s.X.col(i) = Eigen::Vector3d(u(rng), u(rng), u(rng)) + off;
    s.U.col(i) = Eigen::Vector3d(0.3 * u(rng), 0.3 * u(rng), 1) * pos(rng);
  }
  for (int j = 0; j < 2 * m; ++j) s.L.col(j) = Eigen::Vector3d(u(rng), u(rng), u(rng)) + off;
  for (int j = 0; j < m; ++j) s.N.col(j) = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)) * pos(rng);
  if (weighted) {
    s.w = Eigen::VectorXd::NullaryExpr(n, [&] { return pos(rng); });
    s.v = Eigen::VectorXd::NullaryExpr(m, [&] { return pos(rng); });
    if (m > 3) s.v[1] = 0;  // a line that does not count
  }
  return s;
}

// Blocks (Q, p, w) and min_t E(R, t), t* in long double.
LD direct_min(const Scene& s, const Eigen::Matrix3d& R, Eigen::Vector3d& t_out) {
  using M3 = Eigen::Matrix<LD, 3, 3>;
  using V3 = Eigen::Matrix<LD, 3, 1>;
  std::vector<std::pair<M3, V3>> blocks;  // (w Q, R p)
  for (Eigen::Index i = 0; i < s.X.cols(); ++i) {
    const V3 u = s.U.col(i).cast<LD>().normalized();
    const LD w = s.w.size() ? s.w[i] : 1;
    blocks.push_back({w * (M3::Identity() - u * u.transpose()), (R * s.X.col(i)).cast<LD>()});
  }
  for (Eigen::Index j = 0; j < s.N.cols(); ++j) {
    const V3 nn = s.N.col(j).cast<LD>().normalized();
    const LD v = s.v.size() ? s.v[j] : 1;
    for (int k = 0; k < 2; ++k)
      blocks.push_back({v * nn * nn.transpose(), (R * s.L.col(2 * j + k)).cast<LD>()});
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

void check_scene(std::mt19937& rng, int n, int m, bool weighted) {
  const Scene s = make_scene(rng, n, m, weighted);
  const Cost c = build_point_line_cost(s.X, s.U, s.w, s.L, s.N, s.v);
  CHECK(c.translation_determined, "n=%d m=%d", n, m);
  std::normal_distribution<double> nd(0, 1);
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector4d q = Eigen::Vector4d(nd(rng), nd(rng), nd(rng), nd(rng)).normalized();
    const Eigen::Matrix3d R = quaternion_to_rotation(q);
    Eigen::Vector3d t_ref;
    const double e_ref = static_cast<double>(direct_min(s, R, t_ref));
    const double e_quartic = c.quartic.value(q) * c.to_input_units();
    const Eigen::Vector3d t = c.translation(R);
    const double e_direct = eq1_cost(c, R, t, s.X, s.U, s.w) + line_eq1_cost(c, R, t, s.L, s.N, s.v);
    const double tol = 1e-9 * std::max(e_ref, 1e-3);
    CHECK(std::abs(e_quartic - e_ref) <= tol, "n=%d m=%d w=%d: p4 %.17g vs %.17g", n, m, weighted, e_quartic,
          e_ref);
    CHECK(std::abs(e_direct - e_ref) <= tol, "n=%d m=%d w=%d: E %.17g vs %.17g", n, m, weighted, e_direct,
          e_ref);
    CHECK((t - t_ref).norm() <= 1e-8 * (1 + t_ref.norm()), "n=%d m=%d: t", n, m);
  }
}

// Points and segments in front of a camera at a random pose, exact bearings and normals.
void check_front_door(std::mt19937& rng, int n, int m) {
  std::uniform_real_distribution<double> ux(-2, 2), uz(4, 8);
  std::normal_distribution<double> nd(0, 1);
  const Eigen::Matrix3d R = quaternion_to_rotation(Eigen::Vector4d(nd(rng), nd(rng), nd(rng), nd(rng)));
  const Eigen::Vector3d t(nd(rng), nd(rng), nd(rng));
  auto cam_point = [&] { return Eigen::Vector3d(ux(rng), ux(rng), uz(rng)); };
  Eigen::Matrix3Xd X(3, n), U(3, n), L(3, 2 * m), B(3, 2 * m);
  for (int i = 0; i < n; ++i) {
    U.col(i) = cam_point();
    X.col(i) = R.transpose() * (U.col(i) - t);
  }
  for (int j = 0; j < 2 * m; ++j) {
    B.col(j) = cam_point();
    L.col(j) = R.transpose() * (B.col(j) - t);
  }
  const sospnp::PnPResult r =
      sospnp::solve_pnpl(X, U, L, sospnp::line_normals(B), Eigen::VectorXd(), Eigen::VectorXd());
  CHECK(r.status == sospnp::Status::kCertified, "n=%d m=%d: status %d", n, m, static_cast<int>(r.status));
  CHECK((r.R - R).norm() < 1e-7 && (r.t - t).norm() < 1e-7 * (1 + t.norm()), "n=%d m=%d: pose", n, m);
  CHECK(r.n_points == n + 2 * m && r.n_positive_depth == n + 2 * m, "n=%d m=%d: depths", n, m);
  // the same lines all made parallel (direction of the first), no points: degenerate
  Eigen::Matrix3Xd Lp = L, Bp(3, 2 * m);
  for (int j = 0; j < m; ++j) Lp.col(2 * j + 1) = Lp.col(2 * j) + (L.col(1) - L.col(0));
  for (int j = 0; j < 2 * m; ++j) Bp.col(j) = R * Lp.col(j) + t;
  const sospnp::PnPResult d =
      sospnp::solve_pnpl(Eigen::Matrix3Xd(3, 0), Eigen::Matrix3Xd(3, 0), Lp, sospnp::line_normals(Bp),
                         Eigen::VectorXd(), Eigen::VectorXd());
  CHECK(d.status == sospnp::Status::kDegenerate, "m=%d parallel: status %d", m, static_cast<int>(d.status));
}

// lines_leave_pose_free's shortcut (a skew pair far from both tolerances) against its full test:
// the same answer on random lines, and on lines made all parallel or all through one point and
// then perturbed by eps from 1e-2 down to 0 (across both tolerances), weighted or not.
void check_pose_free_shortcut(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1), pos(0.1, 2);
  int agree = 0, total = 0, free_count = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int m = 2 + trial % 7, kind = trial % 3;
    const double eps = trial % 10 == 9 ? 0.0 : std::pow(10.0, -2.0 - (trial / 3) % 12);
    const Eigen::Vector3d y(u(rng), u(rng), u(rng)), dir(u(rng), u(rng), u(rng));
    Eigen::Matrix3Xd L(3, 2 * m);
    for (int j = 0; j < m; ++j) {
      const Eigen::Vector3d a = 10 * Eigen::Vector3d(u(rng), u(rng), u(rng)) + Eigen::Vector3d(300, -100, 50);
      const Eigen::Vector3d jitter = eps * Eigen::Vector3d(u(rng), u(rng), u(rng));
      L.col(2 * j) = a;
      if (kind == 0) L.col(2 * j + 1) = a + Eigen::Vector3d(u(rng), u(rng), u(rng));  // random
      if (kind == 1) L.col(2 * j + 1) = a + dir + jitter;                             // parallel
      if (kind == 2) {  // through y + offset, the first point moved onto the line a -> y
        const Eigen::Vector3d p = y + Eigen::Vector3d(300, -100, 50);
        L.col(2 * j + 1) = p + jitter;
      }
    }
    Eigen::VectorXd v;
    if (trial % 2) {
      v.resize(m);
      for (int j = 0; j < m; ++j) v[j] = j == 1 && trial % 4 == 1 ? 0.0 : pos(rng);
    }
    const bool fast = lines_leave_pose_free(L, v), full = lines_leave_pose_free(L, v, false);
    // with the scatter given (as solve_pnpl gives a lines-only cost's scale^2): the same answer
    double sv = 0, spp = 0;
    Eigen::Vector3d sp = Eigen::Vector3d::Zero();
    for (int j = 0; j < m; ++j) {
      const double vj = v.size() ? v[j] : 1.0;
      for (int k = 0; k < 2; ++k) {
        sv += vj, sp += vj * L.col(2 * j + k), spp += vj * L.col(2 * j + k).squaredNorm();
      }
    }
    const double scatter = spp / sv - (sp / sv).squaredNorm();
    const bool given = lines_leave_pose_free(L, v, true, scatter);
    agree += (fast == full) & (given == full);
    free_count += full;
    ++total;
  }
  CHECK(agree == total, "pose-free shortcut: %d of %d agree", agree, total);
  CHECK(free_count > 20 && free_count < total - 20, "pose-free cases both ways: %d of %d", free_count, total);
}

}  // namespace

int main() {
  std::mt19937 rng(7);
  for (bool weighted : {false, true})
    for (auto [n, m] :
         {std::pair{0, 3}, {0, 4}, {0, 20}, {1, 2}, {2, 2}, {3, 3}, {10, 10}, {100, 5}, {70, 0}})
      check_scene(rng, n, m, weighted);
  // No lines: build_cost's bits (the rank-one blocks are added only when given, and are zero).
  for (int n : {3, 10, 64, 200}) {
    const Scene s = make_scene(rng, n, 0, n % 2 == 0);
    const Cost a = build_cost(s.X, s.U, s.w), b = build_point_line_cost(s.X, s.U, s.w, s.L, s.N, s.v);
    CHECK(a.P == b.P && a.A == b.A && a.quartic.G == b.quartic.G && a.scale == b.scale, "n=%d bits", n);
  }
  // The lines' sums and E by every SIMD copy against the portable one: the lines go through the
  // points' kernels, whose AVX copies contract products into FMAs, so the copies agree to the
  // last bits, not bit for bit (each is checked against the long-double sums above); 37 lines
  // and 70: full blocks and chunks and a rest.
  for (int m : {3, 16, 37, 70}) {
    const Scene s = make_scene(rng, 0, m, m % 2 == 1);
    const int cap = sospnp::detail::set_simd_limit(0);
    const Cost b = build_point_line_cost(s.X, s.U, s.w, s.L, s.N, s.v);
    const Eigen::Matrix3d R = quaternion_to_rotation(Eigen::Vector4d(0.9, 0.1, -0.3, 0.2).normalized());
    const Eigen::Vector3d t = b.translation(R);
    int front_b = 0, front_a = 0;
    const double eb = line_eq1_cost(b, R, t, s.L, s.N, s.v, &front_b);
    for (int level = 1; level <= sospnp::detail::simd_cpu_level(); ++level) {
      sospnp::detail::set_simd_limit(level);
      const Cost a = build_point_line_cost(s.X, s.U, s.w, s.L, s.N, s.v);
      const double ea = line_eq1_cost(a, R, t, s.L, s.N, s.v, &front_a);
      CHECK((a.P - b.P).cwiseAbs().maxCoeff() <= 1e-13 && (a.A - b.A).cwiseAbs().maxCoeff() <= 1e-12 &&
                std::abs(a.scale - b.scale) <= 1e-14 * b.scale,
            "m=%d level %d: the SIMD copies' sums", m, level);
      CHECK(std::abs(ea - eb) <= 1e-12 * eb && front_a == front_b, "m=%d level %d: E %.17g vs %.17g", m,
            level, ea, eb);
    }
    sospnp::detail::set_simd_limit(cap);
  }
  for (auto [n, m] : {std::pair{0, 5}, {3, 3}, {10, 10}}) check_front_door(rng, n, m);
  check_pose_free_shortcut(rng);
  bool threw = false;
  try {
    sospnp::line_normals(Eigen::Matrix3Xd::Ones(3, 2));  // two equal bearings
  } catch (const sospnp::InvalidInput&) { threw = true; }
  CHECK(threw, "line_normals: a segment of two equal bearings");
  std::printf("%d passed, %d failed\n", sospnp_test::g_pass, sospnp_test::g_fail);
  return sospnp_test::g_fail == 0 ? 0 : 1;
}
