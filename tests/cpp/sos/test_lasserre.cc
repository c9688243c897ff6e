// C++ tests of the NPnP baseline (src/sos/lasserre.h): the 15x15 degree-4 Lasserre relaxation.
// Checks: its bound EQUALS Algorithm 1's 10x10 bound (docs/gram.md), on random PnP instances
// and on a non-tight form (Choi-Lam); the rigorous bound is below the global minimum;
// extraction recovers the minimiser; solve_pnp(method = kLasserre) matches kRelaxation.
// A tiny self-contained harness; prints "N passed, N failed".
#include <Eigen/Dense>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>

#include "geometry/cost.h"
#include "harness.h"
#include "sos/gram.h"
#include "sos/lasserre.h"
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

// 1. The 15x15 bound equals the 10x10 bound on random PnP instances, and is rigorous.
void test_equals_alg1() {
  std::mt19937 rng(21);
  double worst = 0, worst_lb = 0;
  int it10 = 0, it15 = 0, n_trials = 60;
  for (int trial = 0; trial < n_trials; ++trial) {
    const int n = 4 + trial % 12;
    const Instance in = make_instance(rng, n, trial % 3, trial % 5 == 0);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    SdpOptions o;
    const RelaxationOutput a = solve_relaxation(c.quartic, o);
    // The 15x15 baseline takes 43-60 iterations on the planar trials (P with a 3-dim kernel),
    // past the default 50; its iteration count is not what this test checks.
    SdpOptions o15;
    o15.max_iterations = 100;
    const LasserreOutput b = solve_lasserre(c.quartic, o15);
    it10 += a.iterations;
    it15 += b.iterations;
    CHECK(b.status == SdpStatus::kConverged, "trial %d: status %d it %d", trial, (int)b.status, b.iterations);
    const double d = std::abs(a.gamma - b.gamma);
    worst = std::max(worst, d);
    CHECK(d < 1e-8, "trial %d: gamma10 %.15g gamma15 %.15g", trial, a.gamma, b.gamma);
    const double fmin = brute_force_min(c.quartic, rng);
    CHECK(b.lower_bound <= fmin + 1e-14, "trial %d: LB %.17g above min %.17g", trial, b.lower_bound, fmin);
    CHECK(b.lower_bound <= b.gamma + 1e-15, "trial %d: LB above gamma", trial);
    worst_lb = std::max(worst_lb, fmin - b.lower_bound);
    CHECK(fmin - b.lower_bound < 1e-8, "trial %d: bound gap %g", trial, fmin - b.lower_bound);
    // Primal: X(0,0) = 1 and the degree-2 block matches the degree-4 one (sphere constraint).
    CHECK(std::abs(b.moments(0, 0) - 1.0) < 1e-8, "L(1) = %g", b.moments(0, 0));
    const Eigen::Matrix4d m2 = b.moments.block<4, 4>(1, 1);
    const Eigen::Matrix4d m4 = Basis4::get().second_moments(b.moments10);
    // To the interior point's accuracy (the baseline stops at a relative gap, not at exact
    // feasibility): below 1e-7 with GCC, 1.6e-7 at worst with Clang.
    CHECK((m2 - m4).norm() < 1e-6, "trial %d: L(qq^T) vs L(qq^T|q|^2): %g", trial, (m2 - m4).norm());
    // Extraction: a polished candidate attains the minimum.
    Minima mins;
    const Candidates cand = candidate_minimisers(b.moments10);
    for (int k = 0; k < cand.count; ++k) mins.add_polished(c.quartic, cand.q[k]);
    CHECK(mins.count > 0 && mins.best() - fmin < 1e-12, "trial %d: extracted %.17g min %.17g", trial,
          mins.best(), fmin);
  }
  std::printf(
      "lasserre vs alg1: max |gamma15 - gamma10| = %.3g, max (min - LB15) = %.3g, "
      "mean iterations 10x10 %.1f, 15x15 %.1f\n",
      worst, worst_lb, double(it10) / n_trials, double(it15) / n_trials);
}

// 2. Non-tight: Choi-Lam w^4 + x^2y^2 + y^2z^2 + z^2x^2 - 4xyzw (min 0 on S^3, not SOS); the
// 10x10 bound is -0.034..., and the 15x15 bound must equal it (so is not tight either).
void test_non_tight() {
  const Basis4& B = Basis4::get();
  Eigen::Matrix<double, 35, 1> c = Eigen::Matrix<double, 35, 1>::Zero();
  c[B.quartic_index({4, 0, 0, 0})] = 1;   // w^4
  c[B.quartic_index({0, 2, 2, 0})] = 1;   // x^2 y^2
  c[B.quartic_index({0, 0, 2, 2})] = 1;   // y^2 z^2
  c[B.quartic_index({0, 2, 0, 2})] = 1;   // z^2 x^2
  c[B.quartic_index({1, 1, 1, 1})] = -4;  // xyzw
  // Shift by s |q|^4 so that the starts (PSD Gram matrices) are valid; bounds shift by s.
  for (double s : {1.0, 3.0}) {
    const Quartic4 f(gram_of(c) + s * B.H);
    SdpOptions o;
    o.max_iterations = 100;
    const RelaxationOutput a = solve_relaxation(f, o);
    const LasserreOutput b = solve_lasserre(f, o);
    std::mt19937 rng(3);
    const double fmin = brute_force_min(f, rng);
    std::printf("choi-lam + %g|q|^4: gamma10 %.10f gamma15 %.10f LB15 %.10f min %.10f (it %d, %d)\n", s,
                a.gamma - s, b.gamma - s, b.lower_bound - s, fmin - s, a.iterations, b.iterations);
    CHECK(std::abs(a.gamma - b.gamma) < 1e-7, "gamma10 %.12g gamma15 %.12g", a.gamma, b.gamma);
    CHECK(std::abs(fmin - s) < 1e-9, "min %.12g", fmin - s);
    CHECK(b.gamma - s < -0.03, "15x15 bound should not be tight: %g", b.gamma - s);
    CHECK(b.lower_bound <= fmin, "LB %.12g min %.12g", b.lower_bound, fmin);
  }
}

// 3. The front door: method kLasserre certifies and returns the same pose as kRelaxation.
void test_front_door() {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 30; ++trial) {
    const Instance in = make_instance(rng, 6 + trial % 10, trial % 3, trial % 6 == 0);
    SolveOptions a, b;
    a.method = Method::kRelaxation;
    b.method = Method::kLasserre;
    const PnPResult ra = solve_pnp(in.X, in.U, a);
    const PnPResult rb = solve_pnp(in.X, in.U, b);
    CHECK(rb.certified == ra.certified && rb.status == ra.status, "trial %d: status %s vs %s (gap %g)", trial,
          status_name(rb.status), status_name(ra.status), rb.gap);
    CHECK(std::abs(rb.cost - ra.cost) <= 1e-9 * ra.cost_scale, "trial %d: cost %.17g vs %.17g", trial,
          rb.cost, ra.cost);
    CHECK((rb.R - ra.R).norm() < 1e-6, "trial %d: dR %g", trial, (rb.R - ra.R).norm());
    CHECK(rb.lower_bound <= rb.cost + 1e-12 * rb.cost_scale, "trial %d", trial);
  }
}

void time_it() {
  std::mt19937 rng(3);
  const Instance in = make_instance(rng, 10, 1.0);
  const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
  SdpOptions o;
  for (int form = 0; form < 2; ++form) {
    const int reps = 2000;
    int it = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < reps; ++k)
      it += form == 0 ? solve_relaxation(c.quartic, o).iterations : solve_lasserre(c.quartic, o).iterations;
    const auto t1 = std::chrono::steady_clock::now();
    std::printf("%s: %.2f us per SDP, %.1f iterations\n",
                form == 0 ? "10x10 image (21 vars)" : "15x15 Lasserre (66 vars)",
                std::chrono::duration<double, std::micro>(t1 - t0).count() / reps, double(it) / reps);
  }
}
}  // namespace

int main(int argc, char** argv) {
  test_equals_alg1();
  test_non_tight();
  test_front_door();
  if (argc > 1 && std::string(argv[1]) == "--time") time_it();
  return sospnp_test::report();
}
