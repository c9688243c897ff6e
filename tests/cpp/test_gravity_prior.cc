// The gravity prior (src/geometry/gravity_prior.h, docs/gravity.md) against direct formulas:
// the form r^T D_g r of gravity_form equals |R g_w - g_c|^2 on random rotations, and as quartics
// in unnormalised q it equals |q|^2 (2|q|^2 - 2 e3^T R(q)' e3) (the homogeneous identity, R(q)
// the homogeneous rotation |q|^2 R); with the prior added, units * p4(q) equals E(R, t(R)) +
// w_g |R g_w - g_c|^2 evaluated directly (eq1_cost) for any weight; weight 0 leaves the cost's
// bits; the front door recovers a noise-free pose from two points and the vertical. On a rig's
// cost (rays with origins: geometry/generalized_cost.h) the same: units * p4(q) equals the
// generalized E(R, t(R)) + w_g |R g_w - g_rig|^2 (generalized_eq1_cost), t(R) unchanged.
#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <random>

#include "geometry/generalized_cost.h"
#include "geometry/gravity_prior.h"
#include "harness.h"
#include "sospnp/solve_pnp.h"

using namespace sospnp::detail;

namespace {

// |q|^2 R(q) (Hamilton, (w, x, y, z)): each entry a quadratic form in q.
Eigen::Matrix3d homogeneous_rotation(const Eigen::Vector4d& q) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  Eigen::Matrix3d R;
  R << w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y), 2 * (x * y + w * z),
      w * w - x * x + y * y - z * z, 2 * (y * z - w * x), 2 * (x * z - w * y), 2 * (y * z + w * x),
      w * w - x * x - y * y + z * z;
  return R;
}

Eigen::Matrix<double, 9, 1> vec(const Eigen::Matrix3d& R) {
  Eigen::Matrix<double, 9, 1> r;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r[3 * a + b] = R(a, b);
  return r;
}

Eigen::Vector3d random_unit(std::mt19937& rng) {
  std::normal_distribution<double> nd(0, 1);
  return Eigen::Vector3d(nd(rng), nd(rng), nd(rng)).normalized();
}

void check_form(std::mt19937& rng) {
  std::normal_distribution<double> nd(0, 1);
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector3d gw = random_unit(rng), gc = random_unit(rng);
    const Eigen::Matrix<double, 9, 9> D = gravity_form(3.0 * gw, 0.5 * gc);  // any length
    const Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
    const double n2 = q.squaredNorm();
    // On rotations: the chord directly.
    const Eigen::Matrix3d R = homogeneous_rotation(q) / n2;
    const double chord = (R * gw - gc).squaredNorm();
    const Eigen::Matrix<double, 9, 1> r = vec(R);
    CHECK(std::abs(r.dot(D * r) - chord) <= 1e-12, "rotation %d: %.17g vs %.17g", k, r.dot(D * r), chord);
    // Homogeneous in q: r(q)^T D r(q) = |q|^2 (2 |q|^2 - 2 gc^T R(q) gw) with R(q) = |q|^2 R.
    const Eigen::Matrix3d Rh = homogeneous_rotation(q);
    const Eigen::Matrix<double, 9, 1> rh = vec(Rh);
    const double lhs = rh.dot(D * rh), rhs = 2 * n2 * n2 - 2 * n2 * gc.dot(Rh * gw);
    CHECK(std::abs(lhs - rhs) <= 1e-12 * n2 * n2, "homogeneous %d: %.17g vs %.17g", k, lhs, rhs);
    // PSD of rank 4.
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(D);
    CHECK(es.eigenvalues()[0] > -1e-12 && es.eigenvalues()[4] < 1e-12 && es.eigenvalues()[5] > 0.5,
          "spectrum %d", k);
  }
}

void check_cost(std::mt19937& rng, int n, double weight) {
  const sospnp_test::Instance in = sospnp_test::make_instance(rng, n, 1.0);
  const Eigen::VectorXd none;
  const Cost plain = build_cost(in.X, in.U, none);
  Cost c = plain;
  const sospnp::GravityPrior g{random_unit(rng), random_unit(rng), weight};
  add_gravity_prior(c, g);
  CHECK(std::abs(c.P.trace() - 1) < 1e-12, "n=%d w=%g: trace %.17g", n, weight, c.P.trace());
  std::normal_distribution<double> nd(0, 1);
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector4d q = Eigen::Vector4d(nd(rng), nd(rng), nd(rng), nd(rng)).normalized();
    const Eigen::Matrix3d R = quaternion_to_rotation(q);
    const Eigen::Vector3d t = plain.translation(R);
    const double e_points = eq1_cost(plain, R, t, in.X, in.U, none);
    const double e_ref = e_points + weight * (R * g.world - g.camera).squaredNorm();
    const double e_quartic = c.quartic.value(q) * c.to_input_units();
    const double e_direct = eq1_cost(c, R, c.translation(R), in.X, in.U, none);
    const double tol = 1e-9 * std::max(e_ref, 1e-6);
    CHECK(std::abs(e_quartic - e_ref) <= tol, "n=%d w=%g: p4 %.17g vs %.17g", n, weight, e_quartic, e_ref);
    CHECK(std::abs(e_direct - e_ref) <= tol, "n=%d w=%g: E %.17g vs %.17g", n, weight, e_direct, e_ref);
  }
  Cost z = plain;
  add_gravity_prior(z, sospnp::GravityPrior{g.world, g.camera, 0.0});
  CHECK(z.P == plain.P && z.quartic.G == plain.quartic.G && z.trace_norm == plain.trace_norm,
        "weight 0 bits");
}

void check_generalized_cost(std::mt19937& rng, int n, double weight) {
  const sospnp_test::Instance in = sospnp_test::make_instance(rng, n, 0.0);
  std::normal_distribution<double> nd(0, 1);
  Eigen::Matrix3Xd C(3, n), U(3, n);
  for (int i = 0; i < n; ++i) {  // rays from centres within ~0.5 of the origin, 1e-3 rad noise
    C.col(i) = 0.5 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    U.col(i) = (in.R * in.X.col(i) + in.t - C.col(i)).normalized() + 1e-3 * random_unit(rng);
  }
  const Eigen::VectorXd none;
  const GeneralizedCost plain = build_generalized_cost(in.X, U, C, none);
  CHECK(!plain.central, "n=%d: the rays are not central", n);
  GeneralizedCost gc = plain;
  const sospnp::GravityPrior g{random_unit(rng), random_unit(rng), weight};
  add_gravity_prior(gc.cost, g);
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector4d q = Eigen::Vector4d(nd(rng), nd(rng), nd(rng), nd(rng)).normalized();
    const Eigen::Matrix3d R = quaternion_to_rotation(q);
    const Eigen::Vector3d t = plain.translation(R);
    const double e_ref =
        generalized_eq1_cost(plain, R, t, in.X, U, C, none) + weight * (R * g.world - g.camera).squaredNorm();
    const double e_quartic = gc.cost.quartic.value(q) * gc.cost.to_input_units();
    CHECK(std::abs(e_quartic - e_ref) <= 1e-9 * std::max(e_ref, 1e-6), "rig n=%d w=%g: p4 %.17g vs %.17g", n,
          weight, e_quartic, e_ref);
    CHECK((gc.translation(R) - t).norm() <= 1e-12 * (1 + t.norm()), "rig n=%d w=%g: t(R)", n, weight);
    CHECK(std::abs(gravity_cost(gc.cost, R) - weight * (R * g.world - g.camera).squaredNorm()) <=
              1e-12 * (1 + weight),
          "rig n=%d w=%g: gravity_cost", n, weight);
  }
}

void check_two_points(std::mt19937& rng) {
  const sospnp_test::Instance in = sospnp_test::make_instance(rng, 2, 0.0);
  const Eigen::Vector3d gw = random_unit(rng);
  const sospnp::PnPResult r = sospnp::solve_pnp(in.X, in.U, Eigen::VectorXd(), {gw, in.R * gw, 1.0});
  CHECK(r.status != sospnp::Status::kDegenerate, "two points: degenerate");
  bool found = false;
  for (const sospnp::Solution& s : r.solutions) found = found || (s.R - in.R).norm() < 1e-7;
  CHECK(found, "two points: the true pose among %zu solutions", r.solutions.size());
}

}  // namespace

int main() {
  std::mt19937 rng(27);
  check_form(rng);
  for (int n : {3, 6, 20})
    for (double w : {1e-6, 1e-2, 1.0, 1e4}) check_cost(rng, n, w);
  for (int n : {3, 6, 20})
    for (double w : {1e-6, 1e-2, 1.0, 1e4}) check_generalized_cost(rng, n, w);
  check_two_points(rng);
  std::printf("%d passed, %d failed\n", sospnp_test::g_pass, sospnp_test::g_fail);
  return sospnp_test::g_fail ? 1 : 0;
}
