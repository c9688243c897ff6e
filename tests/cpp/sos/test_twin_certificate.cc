// C++ tests of the mirror-twin closed-form certificate (src/sos/twin_certificate.h) on planar
// scenes. Oracles: the sampling + Newton search of harness.h for the global minimum; local minima
// from many Newton starts; the interior-point method run the paper's way (fast_certificate =
// false); non-planar scenes (no symmetry) given a false twin axis. Prints "N passed, N failed".
#include <Eigen/Dense>
#include <algorithm>
#include <cstdio>
#include <random>

#include "geometry/cost.h"
#include "harness.h"
#include "sos/certificate.h"
#include "sos/gram.h"
#include "sos/relaxation.h"
#include "sos/sphere_newton.h"
#include "sos/twin_certificate.h"
#include "sospnp/sospnp.h"

namespace {
using namespace sospnp;
using namespace sospnp::detail;
using sospnp_test::brute_force_min;
using sospnp_test::Instance;
using sospnp_test::make_instance;

// 1. The symmetry itself: p(T q) = p(q) on planar scenes (so the twin of the oracle's minimiser
// is a minimiser too) and T^2 = -I.
void test_twin_symmetry() {
  std::mt19937 rng(3);
  std::normal_distribution<double> nd(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const Instance in = make_instance(rng, 6 + 5 * trial, trial % 4, true);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    CHECK(c.planar, "trial %d not detected planar", trial);
    for (int s = 0; s < 5; ++s) {
      const Eigen::Vector4d q = Eigen::Vector4d(nd(rng), nd(rng), nd(rng), nd(rng)).normalized();
      const Eigen::Vector4d tq = twin_map(q, c.plane_normal);
      CHECK((twin_map(tq, c.plane_normal) + q).norm() < 1e-14, "T^2 != -I");
      CHECK(std::abs(tq.dot(q)) < 1e-14, "T q not orthogonal to q");
      CHECK(std::abs(c.quartic.value(tq) - c.quartic.value(q)) < 1e-13, "trial %d: p(Tq) %.17g != p(q) %.17g",
            trial, c.quartic.value(tq), c.quartic.value(q));
    }
  }
}

// 2. Planar scenes at noise 0, 0.5, 2, 5 px: when the closed form closes its bound is below the
// oracle's minimum and within 1e-9 of it, and both twins are in the kernel of B; it closes on
// nearly all scenes with n >= 10.
void test_sound_and_effective() {
  std::mt19937 rng(7);
  const double noises[4] = {0.0, 0.5, 2.0, 5.0};
  for (double noise : noises) {
    int tried = 0, closed = 0, tried10 = 0, closed10 = 0;
    for (int trial = 0; trial < 200; ++trial) {
      const int n = 4 + trial % 60;
      const Instance in = make_instance(rng, n, noise, true);
      const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
      Eigen::Vector4d qg;
      const double fmin = brute_force_min(c.quartic, rng, &qg, 4000);
      const ProjectionCertificate<4> pc = certify_twin_minimum(c.quartic, qg, c.plane_normal, fmin);
      ++tried;
      tried10 += n >= 10;
      if (!pc.ok) continue;
      CHECK(pc.lower_bound <= fmin + 1e-14, "noise %g trial %d: bound %.17g above the minimum %.17g", noise,
            trial, pc.lower_bound, fmin);
      if (fmin - pc.lower_bound > 1e-9) continue;  // proven PSD, but not tight enough to certify
      ++closed;
      closed10 += n >= 10;
      const auto v1 = Basis4::get().quadratics(qg);
      const auto v2 = Basis4::get().quadratics(twin_map(qg, c.plane_normal));
      CHECK((pc.B * v1).norm() < 1e-9 * (1 + pc.B.norm()) && (pc.B * v2).norm() < 1e-9 * (1 + pc.B.norm()),
            "noise %g trial %d: twins not in the kernel (%.3g, %.3g)", noise, trial, (pc.B * v1).norm(),
            (pc.B * v2).norm());
    }
    std::printf("noise %g px: closed form certifies %d / %d planar global minima (n >= 10: %d / %d)\n", noise,
                closed, tried, closed10, tried10);
    CHECK(closed10 >= 0.95 * tried10, "noise %g: closed %d of %d", noise, closed10, tried10);
  }
}

// 3. Soundness: a non-global local minimum is never certified, and a non-planar scene given a
// false twin axis (p has no such symmetry) never gets a bound above its minimum.
void test_never_certifies_wrongly() {
  std::mt19937 rng(11);
  std::normal_distribution<double> nd(0, 1);
  int locals = 0, false_axis_ok = 0;
  for (int trial = 0; trial < 300 && locals < 100; ++trial) {
    const int n = 4 + trial % 8;
    const Instance in = make_instance(rng, n, 2.0 * (trial % 3), true);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    const double fmin = brute_force_min(c.quartic, rng, nullptr, 4000);
    for (int s = 0; s < 40; ++s) {
      Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
      double f = 0;
      q = sphere_newton(c.quartic, q, &f);
      if (f <= fmin + 1e-6 * (1e-6 + fmin)) continue;
      ++locals;
      const auto a = certify_twin_minimum(c.quartic, q, c.plane_normal, f);
      CHECK(!a.ok || a.lower_bound <= fmin + 1e-14, "trial %d: local min %.17g certified (global %.17g)",
            trial, f, fmin);
      break;
    }
  }
  for (int trial = 0; trial < 100; ++trial) {
    const Instance in = make_instance(rng, 6 + trial % 30, trial % 4, false);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    Eigen::Vector4d qg;
    const double fmin = brute_force_min(c.quartic, rng, &qg, 4000);
    const Eigen::Vector3d axis = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)).normalized();
    const auto a = certify_twin_minimum(c.quartic, qg, axis, fmin);
    false_axis_ok += a.ok && fmin - a.lower_bound <= 1e-9;
    CHECK(!a.ok || a.lower_bound <= fmin + 1e-14, "trial %d: false axis, bound %.17g above %.17g", trial,
          a.lower_bound, fmin);
  }
  std::printf("%d non-global local minima checked; false axis within 1e-9 on %d / 100 non-planar scenes\n",
              locals, false_axis_ok);
  CHECK(locals >= 20, "only %d local minima found", locals);
}

// 4. The front door on planar scenes: certified with no interior-point iteration, the pose in
// front of the camera, and the same cost as the interior-point method the paper's way.
void test_front_door() {
  std::mt19937 rng(5);
  int zero_it = 0, total = 0;
  for (int trial = 0; trial < 100; ++trial) {
    const Instance in = make_instance(rng, 8 + trial % 50, 0.5 * (trial % 5), true);
    SolveOptions o;
    const PnPResult r = solve_pnp(in.X, in.U, o);
    SolveOptions slow = o;
    slow.fast_certificate = false;
    const PnPResult s = solve_pnp(in.X, in.U, slow);
    ++total;
    zero_it += r.certified && r.iterations == 0;
    CHECK(r.certified, "trial %d not certified", trial);
    CHECK(r.n_positive_depth == in.X.cols(), "trial %d: %d of %d points in front", trial, r.n_positive_depth,
          static_cast<int>(in.X.cols()));
    CHECK(std::abs(r.cost - s.cost) <= 1e-9 * (1e-12 + s.cost), "trial %d: cost %.17g vs %.17g", trial,
          r.cost, s.cost);
  }
  std::printf("front door: %d / %d planar solves certified with no SDP iteration\n", zero_it, total);
  CHECK(zero_it >= 0.95 * total, "%d / %d", zero_it, total);
}

}  // namespace

int main() {
  test_twin_symmetry();
  test_sound_and_effective();
  test_never_certifies_wrongly();
  test_front_door();
  return sospnp_test::report();
}
