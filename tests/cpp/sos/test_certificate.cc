// C++ tests of the projection certificates (src/sos/certificate.h) and of certify-first in solve_pnp.
// Oracles: the sampling + Newton search of harness.h for the global minimum; local minima from
// many Newton starts; the interior-point method run the paper's way (fast_certificate = false);
// a positive form that is not a sum of squares (Choi-Lam). Prints "N passed, N failed".
#include <Eigen/Dense>
#include <cstdio>
#include <random>

#include "geometry/cost.h"
#include "harness.h"
#include "sos/certificate.h"
#include "sos/gram.h"
#include "sos/relaxation.h"
#include "sos/sphere_newton.h"
#include "sospnp/sospnp.h"

namespace {
using namespace sospnp;
using namespace sospnp::detail;
using sospnp_test::brute_force_min;
using sospnp_test::gram_of;
using sospnp_test::Instance;
using sospnp_test::make_instance;

// 1. On random instances a closed-form certificate of the oracle's global minimum, when it
// closes, gives a bound below the oracle's minimum and within 1e-9 of it; it closes on nearly
// all well-posed scenes (n >= 8, non-planar).
void test_closed_form_sound_and_effective() {
  std::mt19937 rng(7);
  int tried = 0, closed = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 8 + trial % 60;
    const Instance in = make_instance(rng, n, trial % 6);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    Eigen::Vector4d qg;
    const double fmin = brute_force_min(c.quartic, rng, &qg, 4000);
    const ProjectionCertificate<4> pc = certify_minimum<4>(c.quartic, qg, c.quartic.value(qg));
    ++tried;
    if (!pc.ok) continue;
    ++closed;
    CHECK(pc.lower_bound <= fmin + 1e-14, "trial %d: bound %.17g above the minimum %.17g", trial,
          pc.lower_bound, fmin);
    CHECK(fmin - pc.lower_bound < 1e-9, "trial %d: bound %.17g far below %.17g", trial, pc.lower_bound, fmin);
  }
  std::printf("closed form certifies %d / %d global minima\n", closed, tried);
  CHECK(closed >= 0.95 * tried, "closed %d of %d", closed, tried);
}

// 2. Soundness: a local minimum that is not global is never certified, neither in closed form
// nor by projecting the interior-point method's dual solution (which is close to optimal).
void test_never_certifies_a_local_minimum() {
  std::mt19937 rng(11);
  std::normal_distribution<double> nd(0, 1);
  int locals = 0;
  for (int trial = 0; trial < 200 && locals < 100; ++trial) {
    const int n = 4 + trial % 8;  // few points: more local minima
    const Instance in = make_instance(rng, n, 2.0 * (trial % 3));
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    const double fmin = brute_force_min(c.quartic, rng, nullptr, 4000);
    SdpOptions o;
    const RelaxationOutput rel = solve_relaxation(c.quartic, o);
    for (int s = 0; s < 40; ++s) {
      Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
      double f = 0;
      q = sphere_newton(c.quartic, q, &f);
      if (f <= fmin + 1e-6 * (1e-6 + fmin)) continue;  // global (or numerically so)
      ++locals;
      const auto a = certify_minimum<4>(c.quartic, q, f);
      CHECK(!a.ok || a.lower_bound <= fmin + 1e-14, "trial %d: local min %.17g certified (global %.17g)",
            trial, f, fmin);
      const auto b = certify_by_projection<4, 1>(c.quartic, {q}, f,
                                                 (rel.gram + (rel.gamma - f) * Basis4::get().H).eval());
      CHECK(!b.ok || b.lower_bound <= fmin + 1e-14, "trial %d: local min %.17g certified by projection",
            trial, f);
      break;
    }
  }
  std::printf("%d non-global local minima checked\n", locals);
  CHECK(locals >= 20, "only %d local minima found", locals);
}

// 3. A positive form that is not a sum of squares (Choi-Lam w^4 + x^2y^2 + y^2z^2 + z^2x^2 -
// 4xyzw, zero at (1,1,1,1)/2): no certificate may close at its minimiser.
void test_non_sos_form() {
  const Basis4& B = Basis4::get();
  Eigen::Matrix<double, 35, 1> c = Eigen::Matrix<double, 35, 1>::Zero();
  c[B.quartic_index({4, 0, 0, 0})] = 1;
  c[B.quartic_index({0, 2, 2, 0})] = 1;
  c[B.quartic_index({0, 0, 2, 2})] = 1;
  c[B.quartic_index({0, 2, 0, 2})] = 1;
  c[B.quartic_index({1, 1, 1, 1})] = -4;
  const Quartic4 f(gram_of(c) + B.H);  // + |q|^4: minimum 1 at (1,1,1,1)/2
  const Eigen::Vector4d q = Eigen::Vector4d(1, 1, 1, 1) / 2;
  CHECK(std::abs(f.value(q) - 1.0) < 1e-15, "value %.17g", f.value(q));
  const auto a = certify_minimum<4>(f, q, 1.0);
  CHECK(!a.ok || a.lower_bound < 1.0 - 1e-3, "closed form certified a non-SOS form: bound %.17g",
        a.lower_bound);
  SdpOptions o;
  o.max_iterations = 100;
  const RelaxationOutput rel = solve_relaxation(f, o);
  const auto b = certify_by_projection<4, 1>(f, {q}, 1.0, (rel.gram + (rel.gamma - 1.0) * B.H).eval());
  CHECK(!b.ok || b.lower_bound < 1.0 - 1e-3, "projection certified a non-SOS form: bound %.17g",
        b.lower_bound);
  CHECK(rel.gamma < 1.0 - 1e-2, "relaxation gamma %.17g", rel.gamma);
}

// 4. solve_pnp: certify-first returns the same pose, cost and certificate as the
// interior-point method run the paper's way, on ordinary, planar and quasi-singular scenes.
void test_fast_equals_ipm() {
  std::mt19937 rng(3);
  int zero_it = 0, total = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 4 + trial % 50;
    const bool planar = trial % 4 == 1;
    Instance in = make_instance(rng, n, trial % 5, planar);
    if (trial % 4 == 2) {  // quasi-singular: camera-frame box [1,2]x[1,2]x[4,8]
      std::uniform_real_distribution<double> u12(1, 2), uz(4, 8);
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector3d xc(u12(rng), u12(rng), uz(rng));
        in.X.col(i) = in.R.transpose() * (xc - in.t);
        in.U.col(i) = xc.normalized();
      }
    }
    SolveOptions fast, slow;
    fast.method = slow.method = Method::kRelaxation;
    slow.fast_certificate = false;
    const PnPResult a = solve_pnp(in.X, in.U, fast), b = solve_pnp(in.X, in.U, slow);
    ++total;
    zero_it += a.iterations == 0;
    CHECK(a.certified == b.certified, "trial %d: certified %d vs %d (%s, %s)", trial, a.certified,
          b.certified, status_name(a.status), status_name(b.status));
    const double tol = 1e-9 * a.cost_scale + 1e-6 * b.cost;
    CHECK(a.cost <= b.cost + tol, "trial %d: cost %.17g vs %.17g", trial, a.cost, b.cost);
    if (a.certified && b.certified) {
      CHECK(std::abs(a.cost - b.cost) <= tol, "trial %d: cost %.17g vs %.17g", trial, a.cost, b.cost);
      CHECK(a.lower_bound <= b.cost + 1e-12 * a.cost_scale, "trial %d: bound above the minimum", trial);
      if (a.solutions.size() == 1 && b.solutions.size() == 1)
        CHECK((a.R - b.R).norm() < 1e-6, "trial %d: rotations differ by %.3g", trial, (a.R - b.R).norm());
    }
  }
  std::printf("certify-first: %d / %d solves with no SDP iteration\n", zero_it, total);
  CHECK(zero_it >= total / 2, "%d / %d", zero_it, total);
}

// 5. Planar scenes: the certificate includes the mirror twin, and closes after at most a few
// interior-point iterations.
void test_planar_twin() {
  std::mt19937 rng(5);
  int certified = 0, max_it = 0;
  for (int trial = 0; trial < 100; ++trial) {
    const Instance in = make_instance(rng, 6 + trial % 40, trial % 4, true);
    SolveOptions o;
    o.method = Method::kRelaxation;
    const PnPResult r = solve_pnp(in.X, in.U, o);
    certified += r.certified;
    max_it = std::max(max_it, r.iterations);
    CHECK(r.solutions.size() >= 2, "trial %d: %zu minima (the twin is missing)", trial, r.solutions.size());
  }
  std::printf("planar: %d / 100 certified, at most %d iterations\n", certified, max_it);
  CHECK(certified >= 95, "certified %d", certified);
}

}  // namespace

int main() {
  test_closed_form_sound_and_effective();
  test_never_certifies_a_local_minimum();
  test_non_sos_form();
  test_fast_equals_ipm();
  test_planar_twin();
  return sospnp_test::report();
}
