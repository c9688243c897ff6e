// C++ tests of the localized SOS bounds (src/sos/localized.h), the wedge branch and bound
// (src/sos/wedges.h), the depth forms (geometry/cost.h) and the in-front bound
// (src/sos/depth_bound.h, the translation free: docs/in_front.md). Oracles: dense sampling +
// Newton (harness.h) for minima over S^3; the exact QP over t at sampled q for the in-front one;
// dense sampling restricted to a wedge (an upper estimate of the wedge minimum: a bound above
// it is wrong); Algorithm 1 itself (a zero constraint must reproduce it); a positive form that is
// not a sum of squares (Choi-Lam); Eq. (1)'s depths computed directly. Prints "N passed, N failed".
#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "geometry/cost.h"
#include "harness.h"
#include "sos/depth_bound.h"
#include "sos/localized.h"
#include "sos/relaxation.h"
#include "sos/wedges.h"

namespace {
using namespace sospnp;
using namespace sospnp::detail;
using sospnp_test::brute_force_min;
using sospnp_test::gram_of;
using sospnp_test::Instance;
using sospnp_test::make_instance;

constexpr double kPi = 3.14159265358979323846;

// min of p4 over the wedge by sampling (an upper estimate of the true wedge minimum).
double sampled_wedge_min(const Quartic4& p4, const Eigen::Matrix4d& g, std::mt19937& rng, int samples,
                         Eigen::Vector4d* arg = nullptr) {
  std::normal_distribution<double> nd(0, 1);
  double best = 1e300;
  for (int k = 0; k < samples; ++k) {
    Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
    q.normalize();
    if (q.dot(g * q) < 0) continue;
    const double v = p4.value(q);
    if (v < best) {
      best = v;
      if (arg) *arg = q;
    }
  }
  return best;
}

// 1. A zero constraint (c = 0) leaves Algorithm 1: the block SDP (10x10 + 4x4) must reproduce
// its value, and its rigorous bound must stay below it.
void test_zero_constraint_is_algorithm1() {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Instance in = make_instance(rng, 6 + trial % 7, trial % 4, trial % 3 == 0);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    SdpOptions opt;
    const RelaxationOutput rel = solve_relaxation(c.quartic, opt);
    const LocalizedOutput loc = localized_bound<1>(c.quartic, {Eigen::Matrix4d::Zero()}, opt);
    CHECK(std::abs(loc.gamma - rel.gamma) <= 1e-8, "trial %d: %.12g vs %.12g", trial, loc.gamma, rel.gamma);
    CHECK(loc.lower_bound <= rel.gamma + 1e-9, "trial %d", trial);
    CHECK(loc.status == SdpStatus::kConverged, "trial %d status %d", trial, static_cast<int>(loc.status));
  }
}

// 2. Every wedge bound is below the sampled minimum over its wedge (a sound bound), and the
// control with -g (the complement's multiplier: not a bound on the wedge) exceeds it on the
// wedge that holds the global minimiser, on most instances: the sign can fail this test.
void test_wedge_bounds_sound_and_sign_control() {
  std::mt19937 rng(11);
  int tested = 0, control_above = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Instance in = make_instance(rng, 5 + trial % 8, 1 + trial % 5, trial % 4 == 0);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    Eigen::Vector4d qg;
    const double fmin = brute_force_min(c.quartic, rng, &qg, 4000);
    SdpOptions opt;
    for (int k = 0; k < 4; ++k) {
      const double th1 = k * kPi / 4, th2 = (k + 1) * kPi / 4;
      const Eigen::Matrix4d g = wedge_form(th1, th2);
      const double smin = sampled_wedge_min(c.quartic, g, rng, 20000);
      const LocalizedOutput r = localized_bound<1>(c.quartic, {g}, opt);
      CHECK(r.lower_bound <= smin + 1e-12, "trial %d wedge %d: LB %.12g > sampled min %.12g", trial, k,
            r.lower_bound, smin);
      CHECK(r.lower_bound >= fmin - 1e-3, "trial %d wedge %d: LB %.3g far below min %.3g", trial, k,
            r.lower_bound, fmin);
      // the wedge holding the global minimiser well inside (g > 0.02 at the sampled q)
      if (qg.dot(g * qg) > 0.02) {
        const LocalizedOutput neg = localized_bound<1>(c.quartic, {(-g).eval()}, opt);
        ++tested;
        control_above += neg.lower_bound > fmin + 1e-9 * (1 + fmin);
      }
    }
  }
  CHECK(tested >= 20, "only %d control wedges", tested);
  CHECK(control_above >= 0.6 * tested, "-g control above the minimum on only %d of %d", control_above,
        tested);
  std::printf("  wedge sign control: -g bound above the minimum on %d of %d wedges\n", control_above, tested);
}

// 3. Wedges close where Algorithm 1 is not tight: Choi-Lam + 0.9 |q|^4 (positive, not SOS; the
// 10x10 bound is below its minimum by ~0.03). The branch and bound must prove the minimum to
// 1e-7 relative, with a bound below the sampled minimum.
void test_wedges_close_on_choi_lam() {
  const Basis4& basis = Basis4::get();
  Eigen::Matrix<double, 35, 1> cf = 0.9 * basis.h;
  auto set = [&](std::array<int, 4> e, double v) { cf[basis.quartic_index(e)] += v; };
  // q = (w, x, y, z): w^4 + x^2 y^2 + y^2 z^2 + z^2 x^2 - 4 x y z w
  set({4, 0, 0, 0}, 1);
  set({0, 2, 2, 0}, 1);
  set({0, 0, 2, 2}, 1);
  set({0, 2, 0, 2}, 1);
  set({1, 1, 1, 1}, -4);
  // a rotation of coordinates (|q|^4 is invariant), so the zeros are not on the wedge edges
  std::mt19937 rng(5);
  Quartic4 p(gram_of(cf));
  Eigen::Matrix4d O = Eigen::HouseholderQR<Eigen::Matrix4d>(Eigen::Matrix4d::Random()).householderQ();
  {
    // p(O q): Gram T^T G T with v(O q) = T v(q), T from the Householder frame of a unit vector is
    // one option; here by least squares on samples (exact: 35 coefficients, 200 samples).
    std::normal_distribution<double> nd(0, 1);
    Eigen::Matrix<double, 200, 35> Aq;
    Eigen::Matrix<double, 200, 1> bq;
    for (int s = 0; s < 200; ++s) {
      Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
      for (int a = 0; a < 35; ++a) Aq(s, a) = basis.monomial(q, a);
      bq[s] = p.value(O * q);
    }
    const Eigen::Matrix<double, 35, 1> c2 = Aq.colPivHouseholderQr().solve(bq);
    p = Quartic4(gram_of(c2));
  }
  const double fmin = brute_force_min(p, rng, nullptr, 40000);
  SdpOptions opt;
  const RelaxationOutput rel = solve_relaxation(p, opt);
  CHECK(rel.gamma < fmin - 1e-3, "Algorithm 1 tight here? %.6g vs %.6g", rel.gamma, fmin);
  Minima minima;
  const Candidates cand = candidate_minimisers(rel.moments);
  for (int k = 0; k < cand.count; ++k) minima.add_polished(p, cand.q[k]);
  WedgeOptions wo;
  wo.rel_tolerance = 1e-7;
  wo.max_wedges = 128;
  const WedgeBound wb = wedge_branch_and_bound(p, minima, wo);
  std::printf("  Choi-Lam: min %.10g, Alg.1 %.6g, wedges LB %.10g U %.10g, %d SDPs, %d iterations\n", fmin,
              rel.gamma, wb.lower_bound, wb.upper_bound, wb.n_sdps, wb.iterations);
  CHECK(wb.closed, "wedges did not close in %d SDPs", wb.n_sdps);
  CHECK(wb.lower_bound <= fmin + 1e-12, "LB %.12g above the minimum %.12g", wb.lower_bound, fmin);
  CHECK(std::abs(wb.upper_bound - fmin) <= 1e-9, "U %.12g vs min %.12g", wb.upper_bound, fmin);
  {
    WedgeOptions angle = wo;
    angle.boxes = false;
    Minima m1 = minima;
    const WedgeBound wa = wedge_branch_and_bound(p, m1, angle);
    std::printf("  Choi-Lam, angle only: LB %.10g, %d SDPs, closed %d\n", wa.lower_bound, wa.n_sdps,
                wa.closed);
    CHECK(wa.lower_bound <= fmin + 1e-12, "angle only: LB %.12g above the minimum %.12g", wa.lower_bound,
          fmin);
  }
  // the control: -g on every wedge gives a bound above the minimum
  wo.negate = true;
  Minima m2 = minima;
  const WedgeBound bad = wedge_branch_and_bound(p, m2, wo);
  CHECK(bad.lower_bound > fmin + 1e-6 || !bad.closed, "-g control: LB %.10g vs min %.10g", bad.lower_bound,
        fmin);
}

// A point of the box drawn uniformly in its coordinates (a, b, s^2): the box oracle's samples.
Eigen::Vector4d sample_in_box(const WedgeBox& b, std::mt19937& rng) {
  std::uniform_real_distribution<double> u01(0, 1);
  const double a = b.a1 + (b.a2 - b.a1) * u01(rng), t = b.b1 + (b.b2 - b.b1) * u01(rng);
  const double s = std::sqrt(b.l + (b.u - b.l) * u01(rng)), r = std::sqrt(1 - s * s);
  return Eigen::Vector4d(r * std::cos(t), r * std::sin(t), s * std::cos(a), s * std::sin(a));
}

// A random box: 1..6 random halvings of a random side from one of the initial wedges.
WedgeBox random_box(std::mt19937& rng) {
  std::uniform_int_distribution<int> side(0, 2), coin(0, 1), depth(1, 6), first(0, 3);
  WedgeBox b;
  const int k = first(rng);
  b.a1 = k * kPi / 4;
  b.a2 = (k + 1) * kPi / 4;
  for (int d = depth(rng); d > 0; --d) {
    const bool hi = coin(rng) == 1;
    switch (side(rng)) {
      case 0: (hi ? b.a1 : b.a2) = 0.5 * (b.a1 + b.a2); break;
      case 1: (hi ? b.b1 : b.b2) = 0.5 * (b.b1 + b.b2); break;
      default: {
        const double m = 0.5 * (b.l + b.u);
        (hi ? b.l : b.u) = m;
      }
    }
  }
  return b;
}

// 3b. The boxes' forms describe the boxes (c_j >= 0 exactly on the box, on random points of
// S^3), and each box's localized bound is below the box minimum, estimated two ways: Newton-free
// sampling of points drawn inside the box (its coordinates) and rejection sampling of S^3 by
// WedgeBox::contains. Half of the boxes hold both angles' forms and an s^2 form.
void test_box_bounds_sound() {
  std::mt19937 rng(17);
  std::normal_distribution<double> nd(0, 1);
  int mismatched = 0, points = 0, boxes = 0, with_three = 0, outside = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const Instance in = make_instance(rng, 5 + trial % 8, 1 + trial % 5, trial % 4 == 0);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    SdpOptions opt;
    for (int k = 0; k < 4; ++k) {
      const WedgeBox b = random_box(rng);
      std::array<Eigen::Matrix4d, 4> C;
      const int K = b.forms(C.data());
      with_three += K >= 3;
      for (int s = 0; s < 2000; ++s) {
        Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
        q.normalize();
        bool in_forms = true, near_edge = false;
        for (int j = 0; j < K; ++j) {
          const double v = q.dot(C[j] * q);
          in_forms = in_forms && v >= 0;
          near_edge = near_edge || std::abs(v) < 1e-12;
        }
        ++points;
        mismatched += !near_edge && in_forms != b.contains(q);
      }
      double smin = 1e300;
      for (int s = 0; s < 20000; ++s) {
        const Eigen::Vector4d q = sample_in_box(b, rng);
        const double s2 = q[2] * q[2] + q[3] * q[3];
        outside += !b.contains(q) && std::abs(s2 - b.l) > 1e-12 && std::abs(s2 - b.u) > 1e-12;
        smin = std::min(smin, c.quartic.value(q));
      }
      const LocalizedOutput r = localized_bound_n(c.quartic, C.data(), K, opt);
      ++boxes;
      CHECK(r.lower_bound <= smin + 1e-12, "trial %d box %d (K = %d): LB %.12g > sampled min %.12g", trial, k,
            K, r.lower_bound, smin);
      CHECK(std::isfinite(r.lower_bound), "trial %d box %d: no bound", trial, k);
    }
  }
  CHECK(mismatched == 0, "forms and contains() disagree on %d of %d points", mismatched, points);
  CHECK(outside == 0, "%d samples drawn in a box's coordinates fall outside it", outside);
  CHECK(with_three >= 20, "only %d boxes with 3+ forms", with_three);
  std::printf("  boxes: %d bounds below their sampled minima (%d with 3-4 forms)\n", boxes, with_three);
}

// 3c. Choi-Lam + 0.9 |q|^4 in its own coordinates: minimisers (0, 1, 0, 0) in the (q0, q1) plane,
// where every wedge of the (q2, q3) angle meets, and (0, 0, 1, 0), (0, 0, 0, 1) in the (q2, q3)
// plane, and (+-1, +-1, +-1, +-1) / 2. The boxes must close within the default budget with a
// bound below the sampled minimum, on the same minimum; the angle-only scheme is run for the record.
void test_boxes_close_at_the_apex() {
  const Basis4& basis = Basis4::get();
  Eigen::Matrix<double, 35, 1> cf = 0.9 * basis.h;
  auto set = [&](std::array<int, 4> e, double v) { cf[basis.quartic_index(e)] += v; };
  set({4, 0, 0, 0}, 1);
  set({0, 2, 2, 0}, 1);
  set({0, 0, 2, 2}, 1);
  set({0, 2, 0, 2}, 1);
  set({1, 1, 1, 1}, -4);
  const Quartic4 p(gram_of(cf));
  std::mt19937 rng(8);
  const double fmin = brute_force_min(p, rng, nullptr, 40000);
  CHECK(std::abs(fmin - 0.9) < 1e-9, "Choi-Lam + 0.9: sampled minimum %.12g", fmin);
  const RelaxationOutput rel = solve_relaxation(p, SdpOptions());
  for (const bool boxes : {false, true}) {
    Minima minima;
    const Candidates cand = candidate_minimisers(rel.moments);
    for (int k = 0; k < cand.count; ++k) minima.add_polished(p, cand.q[k]);
    minima.add_polished(p, Eigen::Vector4d(0.1, 0.9, 0.1, 0.1).normalized());
    WedgeOptions wo;
    wo.rel_tolerance = 1e-6;
    wo.abs_tolerance = 1e-9;
    wo.boxes = boxes;
    const WedgeBound wb = wedge_branch_and_bound(p, minima, wo);
    std::printf("  Choi-Lam at the apex, %s: LB %.10g U %.10g, %d SDPs, %d leaves (%d open), closed %d\n",
                boxes ? "boxes" : "angle only", wb.lower_bound, wb.upper_bound, wb.n_sdps, wb.leaves,
                wb.open_leaves, wb.closed);
    CHECK(wb.lower_bound <= fmin + 1e-12, "LB %.12g above the minimum %.12g", wb.lower_bound, fmin);
    CHECK(wb.n_sdps <= wo.max_wedges, "budget: %d SDPs", wb.n_sdps);
    if (boxes) {
      CHECK(wb.closed, "boxes did not close in %d SDPs", wb.n_sdps);
      CHECK(std::abs(wb.upper_bound - fmin) <= 1e-9, "U %.12g vs min %.12g", wb.upper_bound, fmin);
    }
  }
}

// 3d. Ties: Choi-Lam + 0.9 |q|^4 + d (q1^2) |q|^2 has minima 0.9 at (0, 0, 1, 0) and (0, 0, 0, 1)
// and 0.9 + d at (0, 1, 0, 0), d = 0.97 of the tolerance: a tie that may be the pose returned. The
// bound must certify it too (LB >= 0.9 + d - tol), and stay below the sampled minimum. The control
// (tie_margin = 1: the plain target U - tol) is printed.
void test_tie_target() {
  const Basis4& basis = Basis4::get();
  const double rel = 1e-6, d = 0.97 * rel * 0.9;
  Eigen::Matrix<double, 35, 1> cf = 0.9 * basis.h;
  auto set = [&](std::array<int, 4> e, double v) { cf[basis.quartic_index(e)] += v; };
  set({4, 0, 0, 0}, 1);
  set({0, 2, 2, 0}, 1);
  set({0, 0, 2, 2}, 1);
  set({0, 2, 0, 2}, 1);
  set({1, 1, 1, 1}, -4);
  // d q1^2 (q0^2 + q1^2 + q2^2 + q3^2)
  set({2, 2, 0, 0}, d);
  set({0, 4, 0, 0}, d);
  set({0, 2, 2, 0}, d);
  set({0, 2, 0, 2}, d);
  const Quartic4 p(gram_of(cf));
  const Eigen::Vector4d tie(0, 1, 0, 0);
  CHECK(std::abs(p.value(tie) - (0.9 + d)) < 1e-14, "tie value %.15g", p.value(tie));
  std::mt19937 rng(9);
  const double fmin = brute_force_min(p, rng, nullptr, 40000);
  const RelaxationOutput rel1 = solve_relaxation(p, SdpOptions());
  Minima minima;
  const Candidates cand = candidate_minimisers(rel1.moments);
  for (int k = 0; k < cand.count; ++k) minima.add_polished(p, cand.q[k]);
  minima.add_polished(p, tie);
  minima.add_polished(p, Eigen::Vector4d(0, 0, 1, 0));
  WedgeOptions wo;
  wo.rel_tolerance = rel;
  const WedgeBound wb = wedge_branch_and_bound(p, minima, wo);
  const double need = (0.9 + d) * (1 - rel);
  WedgeOptions plain = wo;
  plain.tie_margin = 1;
  Minima m2 = minima;
  const WedgeBound wp = wedge_branch_and_bound(p, m2, plain);
  std::printf("  tie control (plain target): LB %.12g, %d SDPs\n", wp.lower_bound, wp.n_sdps);
  std::printf("  tie at 0.97 tol: LB %.12g, needed %.12g, min %.12g, %d SDPs, closed %d\n", wb.lower_bound,
              need, fmin, wb.n_sdps, wb.closed);
  CHECK(wb.closed, "not closed in %d SDPs", wb.n_sdps);
  CHECK(wb.lower_bound >= need, "LB %.12g below the tie's certificate %.12g", wb.lower_bound, need);
  CHECK(wb.lower_bound <= fmin + 1e-12, "LB %.12g above the minimum %.12g", wb.lower_bound, fmin);
}

// 4. The depth forms are the depths of Eq. (1)'s optimal translation: u_i^T (R X_i + t(R)) =
// scale * q^T M_i q for random (non-unit) q.
void test_depth_forms() {
  std::mt19937 rng(2);
  std::normal_distribution<double> nd(0, 1);
  double worst = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const Instance in = make_instance(rng, 4 + trial % 10, 1.0, trial % 3 == 0);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    for (int s = 0; s < 5; ++s) {
      Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
      q.normalize();
      const Eigen::Matrix3d R = quaternion_to_rotation(q);
      const Eigen::Vector3d t = c.translation(R);
      for (int i = 0; i < in.X.cols(); ++i) {
        const double d = in.U.col(i).normalized().dot(R * in.X.col(i) + t);
        const double dq = c.scale * q.dot(depth_form(c, in.X.col(i), in.U.col(i)) * q);
        worst = std::max(worst, std::abs(d - dq) / (1 + std::abs(d)));
      }
    }
  }
  CHECK(worst <= 1e-10, "depth form error %.3g", worst);
}

// The translation block and the depths' translation coefficients of build_cost's normalised
// units (as stages.cc's in_front_bound): E = p4(q) + s^T M s, d_i = q^T M_i q + b_i^T s.
struct Translation {
  Eigen::Matrix3d M;
  std::vector<Eigen::Vector3d> b;
};
Translation translation_of(const Cost& c, const Eigen::Matrix3Xd& U) {
  Translation t;
  t.M.setZero();
  for (int i = 0; i < U.cols(); ++i) {
    const Eigen::Vector3d u = U.col(i).normalized();
    t.b.push_back(u);
    t.M += Eigen::Matrix3d::Identity() - u * u.transpose();
  }
  t.M *= c.scale * c.scale / c.to_input_units();
  return t;
}

// min over s of s^T M s subject to b_i^T s >= -d_i (all i): a convex QP in 3 variables, solved
// exactly by enumerating the active sets of at most 3 constraints (its minimiser is the least of
// the feasible candidates). +inf when no candidate is feasible.
double min_over_translation(const Translation& tr, const Eigen::VectorXd& d) {
  const int n = static_cast<int>(d.size());
  const Eigen::Matrix3d Mi = tr.M.inverse();
  double best = std::numeric_limits<double>::infinity();
  const auto feasible = [&](const Eigen::Vector3d& s) {
    for (int i = 0; i < n; ++i)
      if (tr.b[i].dot(s) < -d[i] - 1e-12) return false;
    return true;
  };
  const auto consider = [&](const Eigen::Vector3d& s) {
    if (s.allFinite() && feasible(s)) best = std::min(best, s.dot(tr.M * s));
  };
  consider(Eigen::Vector3d::Zero());
  for (int i = 0; i < n; ++i) {
    for (int j = i; j < n; ++j)
      for (int k = j; k < n; ++k) {
        int idx[3] = {i, j, k};
        const int m = (j == i) ? 1 : (k == j ? 2 : 3);
        if ((j == i && k != i) || (m == 2 && k != j)) continue;
        Eigen::MatrixXd B(3, m);
        Eigen::VectorXd r(m);
        for (int a = 0; a < m; ++a) {
          B.col(a) = tr.b[idx[a]];
          r[a] = -d[idx[a]];
        }
        const Eigen::MatrixXd S = B.transpose() * Mi * B;
        Eigen::FullPivLU<Eigen::MatrixXd> lu(S);
        if (lu.rank() < m) continue;
        consider(Mi * B * lu.solve(r));
      }
  }
  return best;
}

// 5. In front, the translation free: scenes with a point reflected behind the camera (its bearing
// negated) or the mirror of a noisy scene. Oracle: the minimum of Eq. (1) over (q, t) with every
// depth >= 0, by sampling q and, for each, the exact QP over t above. The rigorous in-front bound
// must stay below it, and a closed bound must have its U within tolerance of it. It also counts
// the scenes where the old claim (t = T(q) only) was beaten by a pose in front with t free.
void test_depth_bound_sound() {
  std::mt19937 rng(9);
  int closed = 0, tried = 0, t_free_lower = 0;
  std::normal_distribution<double> nd(0, 1);
  for (int trial = 0; trial < 200 && tried < 16; ++trial) {
    Instance in = make_instance(rng, 4 + trial % 3, 8.0, trial % 2 == 0);
    if (trial % 3 != 0) in.U.col(trial % in.U.cols()) *= -1;  // one point behind the camera
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    const Translation tr = translation_of(c, in.U);
    const int n = static_cast<int>(in.X.cols());
    std::vector<Eigen::Matrix4d> M;
    for (int i = 0; i < n; ++i) M.push_back(depth_form(c, in.X.col(i), in.U.col(i)));
    Eigen::Vector4d qg;
    brute_force_min(c.quartic, rng, &qg, 4000);
    if (all_in_front(M, qg)) continue;  // want a global minimiser with a point behind
    ++tried;
    double fmin_ls = 1e300, fmin_free = 1e300;
    Eigen::VectorXd d(n);
    for (int k = 0; k < 60000; ++k) {
      Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
      q.normalize();
      const double p = c.quartic.value(q);
      if (p >= fmin_free) continue;  // E >= p4: no lower pose here
      for (int i = 0; i < n; ++i) d[i] = q.dot(M[i] * q);
      if (d.minCoeff() >= 0) fmin_ls = std::min(fmin_ls, p);
      fmin_free = std::min(fmin_free, p + min_over_translation(tr, d));
    }
    t_free_lower += fmin_free < fmin_ls - 1e-6 * std::abs(fmin_ls);
    DepthBoundOptions o;
    o.rel_tolerance = 1e-6;
    const DepthBound db = depth_bound(c.quartic, M, tr.b, tr.M, qg, {}, o);
    CHECK(db.lower_bound <= fmin_free + 1e-12, "trial %d: LB %.12g above the (q, t) in-front min %.12g",
          trial, db.lower_bound, fmin_free);
    if (db.found) {
      CHECK(all_in_front(M, db.q), "trial %d: returned point behind", trial);
      CHECK(db.value <= fmin_ls + 1e-12, "trial %d: U %.12g above sampled %.12g", trial, db.value, fmin_ls);
    }
    if (db.closed)
      CHECK(db.value <= fmin_free + 1e-6 * db.value + 1e-12, "trial %d: closed at U %.12g above %.12g", trial,
            db.value, fmin_free);
    closed += db.closed;
  }
  CHECK(tried >= 8, "only %d behind cases", tried);
  CHECK(t_free_lower >= 1, "no scene where t free lowers the in-front minimum: the oracle has no teeth");
  std::printf(
      "  in-front bound closed on %d of %d scenes with the global minimiser behind (%d with t free below "
      "t = T(q))\n",
      closed, tried, t_free_lower);
}

// 6. The rigorous bound with the translation free (localized.h) is below the (q, t) constrained
// minimum on the same constraints, on random subsets of the depths.
void test_free_translation_bound_sound() {
  std::mt19937 rng(21);
  std::normal_distribution<double> nd(0, 1);
  int checked = 0;
  for (int trial = 0; trial < 12; ++trial) {
    Instance in = make_instance(rng, 5, 5.0, trial % 2 == 1);
    in.U.col(trial % 5) *= -1;
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    const Translation tr0 = translation_of(c, in.U);
    std::vector<Eigen::Matrix4d> C;
    Translation tr = tr0;
    tr.b.clear();
    for (int i = 0; i < 2 + trial % 3; ++i) {
      C.push_back(depth_form(c, in.X.col(i), in.U.col(i)));
      tr.b.push_back(tr0.b[i]);
    }
    FreeTranslation ft;
    CHECK(make_free_translation(tr.M, ft), "trial %d: M not PD", trial);
    // W >= M^-1: the check of make_free_translation, redone in long double-free form
    const Eigen::Matrix3d D = ft.W - tr.M.inverse();
    CHECK(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(D).eigenvalues()[0] >= -1e-14 * ft.W.norm(),
          "trial %d: W below M^-1", trial);
    ft.upper = 1.0;  // above p4's values here: the bound over E <= 1
    const LocalizedOutput r = localized_bound_n(c.quartic, C.data(), static_cast<int>(C.size()), SdpOptions(),
                                                std::numeric_limits<double>::infinity(), &ft, tr.b.data());
    double fmin = 1e300;
    Eigen::VectorXd d(C.size());
    for (int k = 0; k < 40000; ++k) {
      Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
      q.normalize();
      const double p = c.quartic.value(q);
      if (p >= fmin) continue;
      for (size_t i = 0; i < C.size(); ++i) d[i] = q.dot(C[i] * q);
      fmin = std::min(fmin, p + min_over_translation(tr, d));
    }
    CHECK(r.lower_bound <= std::min(fmin, 1.0) + 1e-12, "trial %d: LB %.12g above the (q, t) minimum %.12g",
          trial, r.lower_bound, fmin);
    CHECK(r.lower_bound > -1e300, "trial %d: no bound", trial);
    ++checked;
  }
  CHECK(checked == 12, "checked %d", checked);
}

}  // namespace

int main() {
  test_zero_constraint_is_algorithm1();
  test_wedge_bounds_sound_and_sign_control();
  test_wedges_close_on_choi_lam();
  test_box_bounds_sound();
  test_boxes_close_at_the_apex();
  test_tie_target();
  test_depth_forms();
  test_depth_bound_sound();
  test_free_translation_bound_sound();
  return sospnp_test::report();
}
