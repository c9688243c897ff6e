// C++ unit tests of Algorithm 2 (slices): restriction to a slice, exactness of each slice SDP,
// the face certificate (face_certificate.h) against brute force and the interior-point method,
// the Hessian form of Newton against the Gram form, the O(1/N^2) error bound of docs/slices.md
// section 6, determinism across thread counts, warm vs cold start. A tiny self-contained harness; prints "N
// passed, N failed". With --time (or always, at the end) prints the sweep timings.
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>

#include "geometry/cost.h"
#include "harness.h"
#include "sos/face_certificate.h"
#include "sos/gram.h"
#include "sos/relaxation.h"
#include "sos/slices.h"
#include "sos/sphere_newton.h"

namespace {
using namespace sospnp;
using namespace sospnp::detail;
using sospnp_test::brute_force_extremum;
using sospnp_test::Instance;
using sospnp_test::make_instance;

Cost instance_cost(std::mt19937& rng, int trial) {
  const Instance in = make_instance(rng, 6 + trial % 10, trial % 3, trial % 4 == 3);
  return build_cost(in.X, in.U, Eigen::VectorXd());
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void test_restriction() {
  std::mt19937 rng(21);
  std::normal_distribution<double> nd(0, 1);
  double worst = 0, worst_lift = 0;
  for (int trial = 0; trial < 10; ++trial) {
    // a PnP quartic and a random (indefinite) one
    const Cost c = instance_cost(rng, trial);
    Eigen::Matrix<double, 10, 10> Gr = Eigen::Matrix<double, 10, 10>::Random();
    Gr = (Gr + Gr.transpose()).eval();
    for (const Quartic4& p4 : {c.quartic, Quartic4(Gr)}) {
      for (SliceGrid grid : {SliceGrid::kAngle, SliceGrid::kBeta}) {
        const auto dirs = slice_directions(14, grid);
        for (const auto& d : dirs) {
          const Eigen::Matrix<double, 4, 3> T = slice_embedding(d);
          CHECK((T.transpose() * T - Eigen::Matrix3d::Identity()).norm() < 1e-15, "T isometric");
          const Eigen::Matrix<double, 10, 6> M = quadratic_lift(T);
          const Quartic3 p3 = restrict_quartic(p4, T);
          for (int k = 0; k < 5; ++k) {
            Eigen::Vector3d s(nd(rng), nd(rng), nd(rng));
            if (k % 2) s.normalize();
            const double a = p4.value(T * s), b = p3.value(s);
            const double scale = 1.0 + std::abs(a) + p4.G.norm() * std::pow(s.squaredNorm(), 2);
            worst = std::max(worst, std::abs(a - b) / scale);
            const auto v4 = Basis4::get().quadratics(T * s);
            const auto v3 = Basis3::get().quadratics(s);
            worst_lift = std::max(worst_lift, (v4 - M * v3).norm() / (1 + s.squaredNorm()));
          }
        }
      }
    }
  }
  CHECK(worst < 1e-14, "p4(T s) vs p3(s): %g", worst);
  CHECK(worst_lift < 1e-15, "v4(T s) vs M v3(s): %g", worst_lift);
  // slice counting and the family parametrisation of the beta grid
  const auto da = slice_directions(100, SliceGrid::kAngle);
  const auto db = slice_directions(100, SliceGrid::kBeta);
  CHECK(da.size() == 100 && db.size() == 100, "counts %zu %zu", da.size(), db.size());
  CHECK(std::abs(covering_radius(da) - M_PI / 200) < 1e-15, "angle radius %g", covering_radius(da));
  // family A, beta = -1 + 2k/49: q = (a, b, c/r, beta c/r) -> q3 = beta q2
  const double beta = -1.0 + 2.0 * 7 / 49;
  CHECK(std::abs(db[7][1] - beta * db[7][0]) < 1e-15 && std::abs(db[7].norm() - 1) < 1e-15, "family A");
  // family B (second half, decreasing beta): q2 = beta q3
  const double betab = 1.0 - 2.0 * 7 / 49;
  CHECK(std::abs(db[57][0] - betab * db[57][1]) < 1e-15, "family B");
  std::printf("restriction: worst rel error %.2g (lift %.2g); covering radius N=100: angle %.5f, beta %.5f\n",
              worst, worst_lift, covering_radius(da), covering_radius(db));
}

// Each slice's SDP value equals the brute-force minimum of the ternary quartic on S^2.
void test_slice_exactness() {
  std::mt19937 rng(5);
  double worst_gamma = 0, worst_value = 0;
  int n_checked = 0, n_warm = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const Cost c = instance_cost(rng, trial);
    SliceOptions o;
    o.n_slices = 40;
    o.num_threads = 1;
    o.grid = trial % 2 ? SliceGrid::kBeta : SliceGrid::kAngle;
    const SliceResult r = solve_slices(c.quartic, o);
    const auto dirs = slice_directions(o.n_slices, o.grid);
    CHECK(r.n_slices == static_cast<int>(dirs.size()), "n_slices");
    for (int k = 0; k < r.n_slices; ++k) {
      const Eigen::Matrix<double, 4, 3> T = slice_embedding(dirs[k]);
      const Quartic3 p3 = restrict_quartic(c.quartic, T);
      const double bf = brute_force_extremum<3>(p3, rng, 3000);
      const double eg = std::abs(r.slice_gamma[k] - bf), ev = std::abs(r.slice_minima[k].first - bf);
      worst_gamma = std::max(worst_gamma, eg);
      worst_value = std::max(worst_value, ev);
      CHECK(eg < 1e-9, "trial %d slice %d: gamma %.15g brute force %.15g", trial, k, r.slice_gamma[k], bf);
      CHECK(ev < 1e-9, "trial %d slice %d: value %.15g brute force %.15g", trial, k, r.slice_minima[k].first,
            bf);
      // the S^3 point lies on the slice and is a unit quaternion
      const Eigen::Vector4d& q = r.slice_minima[k].second;
      CHECK(std::abs(q.norm() - 1) < 1e-14 && std::abs(dirs[k][1] * q[2] - dirs[k][0] * q[3]) < 1e-14,
            "slice point off slice");
      ++n_checked;
      n_warm += r.slice_warm[k];
    }
  }
  std::printf("slice SDPs: %d checked (%d warm-started), worst |gamma - brute| %.2g, |value - brute| %.2g\n",
              n_checked, n_warm, worst_gamma, worst_value);
}

// The face certificate from the closed-form start (mu = 0, as at a chain start): at the slice
// minimum (brute force, then Newton) it closes on every slice tried and agrees with the
// interior-point solution of the slice SDP; at a local minimum that is not the global one it
// never proves a bound above the true minimum (it must fail there).
void test_face_certificate() {
  std::mt19937 rng(31);
  int tried = 0, closed = 0, local_tried = 0, local_refused = 0;
  double worst_ipm = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Cost c = instance_cost(rng, trial);
    const auto dirs = slice_directions(24, SliceGrid::kAngle);
    for (const auto& d : dirs) {
      const Quartic3 p3 = restrict_quartic(c.quartic, slice_embedding(d));
      const double scale = p3.G.diagonal().cwiseAbs().maxCoeff();
      Eigen::Vector3d s;
      const double fmin = brute_force_extremum<3>(p3, rng, 3000, 1.0, &s);
      Eigen::Vector3d mu = Eigen::Vector3d::Zero();
      const ProjectionCertificate<3> pc = certify_on_face(p3, s, fmin, mu);
      ++tried;
      CHECK(!pc.ok || pc.lower_bound <= fmin + 1e-12 * scale, "face bound %.17g above the minimum %.17g",
            pc.lower_bound, fmin);
      if (pc.ok && fmin - pc.lower_bound <= 1e-10 * scale) ++closed;
      const SliceSdp ipm = solve_slice(p3, SdpOptions());
      worst_ipm = std::max(worst_ipm, std::abs(ipm.gamma - fmin) / scale);
      // Every other local minimum found by Newton from random starts (up to sign).
      for (int k = 0; k < 20; ++k) {
        Eigen::Vector3d s0(rng() / 4e9 - 0.5, rng() / 4e9 - 0.5, rng() / 4e9 - 0.5);
        double f = 0;
        const Eigen::Vector3d sl = sphere_newton<3>(p3, s0, &f, 60, 1e-6);
        if (f - fmin < 1e-6 * scale) continue;
        Eigen::Vector3d m = Eigen::Vector3d::Zero();
        const ProjectionCertificate<3> pl = certify_on_face(p3, sl, f, m);
        ++local_tried;
        CHECK(!pl.ok || pl.lower_bound <= fmin + 1e-12 * scale,
              "local minimum %.17g certified (bound %.17g, min %.17g)", f, pl.lower_bound, fmin);
        local_refused += !(pl.ok && f - pl.lower_bound <= 1e-10 * scale);
      }
    }
  }
  CHECK(closed == tried, "face certificate closed on %d of %d slice minima", closed, tried);
  CHECK(worst_ipm < 1e-8, "interior-point gamma vs brute-force minimum: %.3g of the scale", worst_ipm);
  CHECK(local_tried > 50 && local_refused == local_tried, "local minima refused %d of %d", local_refused,
        local_tried);
  std::printf(
      "face certificate: closed at %d/%d slice minima (IPM agrees to %.2g), refused %d/%d local minima\n",
      closed, tried, worst_ipm, local_refused, local_tried);
}

// Newton's Hessian form (quartic.h) against the Gram form's derivatives and central differences
// of the value, on random (indefinite) forms in 3 and 4 variables.
template <int V>
void check_hessian_form(std::mt19937& rng) {
  using Vec = Eigen::Matrix<double, V, 1>;
  using Mat = Eigen::Matrix<double, V, V>;
  constexpr int kQ = FormBasis<V>::kQuad;
  std::normal_distribution<double> nd(0, 1);
  double worst = 0, worst_fd = 0;
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::Matrix<double, kQ, kQ> G;
    for (int i = 0; i < kQ; ++i)
      for (int j = 0; j < kQ; ++j) G(i, j) = nd(rng);
    const QuarticForm<V> p(0.5 * (G + G.transpose()));
    const HessianForm<V> h(p);
    Vec q;
    for (int a = 0; a < V; ++a) q[a] = nd(rng);
    q.normalize();  // differences at a fixed step: keep the third derivatives at the scale
    Vec g1, g2;
    Mat h1, h2;
    const double v1 = p.derivatives(q, g1, h1), v2 = h.derivatives(q, g2, h2);
    const double sc = p.G.norm() * q.squaredNorm() * q.squaredNorm();
    worst = std::max({worst, std::abs(v1 - v2) / sc, (g1 - g2).norm() / sc, (h1 - h2).norm() / sc});
    for (int a = 0; a < V; ++a) {
      const double e = 1e-5;
      Vec qp = q, qm = q;
      qp[a] += e;
      qm[a] -= e;
      worst_fd = std::max(worst_fd, std::abs((p.value(qp) - p.value(qm)) / (2 * e) - g2[a]) / sc);
    }
  }
  CHECK(worst < 1e-13, "V = %d: Hessian form vs Gram form %.3g", V, worst);
  CHECK(worst_fd < 1e-8, "V = %d: Hessian form gradient vs differences %.3g", V, worst_fd);
}

void test_hessian_form() {
  std::mt19937 rng(41);
  check_hessian_form<3>(rng);
  check_hessian_form<4>(rng);
}

// min over slices >= min p4, and within 4 (max - min) r^2 (docs/slices.md).
void test_bound() {
  std::mt19937 rng(9);
  double worst_ratio = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const Cost c = instance_cost(rng, trial);
    const Quartic4& p4 = c.quartic;
    // true minimum: Algorithm 1 (polished candidates) and brute force on S^3, whichever is lower
    CertifyTarget tgt{1e-12, 1e-9};
    const RelaxationOutput rel = solve_relaxation(p4, SdpOptions(), Formulation::kImage, &tgt);
    const double fmin =
        std::min(rel.minima.count ? rel.minima.best() : 1e300, brute_force_extremum<4>(p4, rng, 20000));
    const double fmax = brute_force_extremum<4>(p4, rng, 20000, -1.0);
    CHECK(rel.lower_bound <= fmin + 1e-12, "Algorithm 1 bound above min");
    for (SliceGrid grid : {SliceGrid::kAngle, SliceGrid::kBeta}) {
      for (int n : {20, 100}) {
        SliceOptions o;
        o.n_slices = n;
        o.grid = grid;
        const SliceResult r = solve_slices(p4, o);
        const double excess = r.upper_bound - fmin;
        const double bound = 4.0 * (fmax - fmin) * r.covering_radius * r.covering_radius;
        CHECK(excess >= -1e-13, "trial %d: slices %.17g below the minimum %.17g", trial, r.upper_bound, fmin);
        CHECK(excess <= bound + 1e-13, "trial %d n %d: excess %g > bound %g", trial, n, excess, bound);
        CHECK(std::abs(p4.value(r.q_best) - r.upper_bound) < 1e-15 && std::abs(r.q_best.norm() - 1) < 1e-14,
              "q_best");
        worst_ratio = std::max(worst_ratio, excess / bound);
      }
    }
  }
  std::printf("bound: worst (slices - min) / (4 (max - min) r^2) = %.3g\n", worst_ratio);

  // observed rate: error per doubling of N, averaged over instances (printed only)
  std::mt19937 rng2(3);
  std::vector<double> err(5, 0.0);
  const int ns[5] = {12, 24, 48, 96, 192};
  for (int trial = 0; trial < 6; ++trial) {
    const Instance in = make_instance(rng2, 10, 1.0);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    const double fmin = brute_force_extremum<4>(c.quartic, rng2, 20000);
    for (int i = 0; i < 5; ++i) {
      SliceOptions o;
      o.n_slices = ns[i];
      err[i] += (solve_slices(c.quartic, o).upper_bound - fmin) / 6;
    }
  }
  std::printf("mean excess over min, angle grid N = 12..192:");
  for (double e : err) std::printf(" %.3g", e);
  std::printf("\n");
}

void test_threads_and_warm() {
  std::mt19937 rng(17);
  double worst_wc = 0;
  long it_warm = 0, it_cold = 0;
  int warm_accepted = 0, warm_tried = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const Cost c = instance_cost(rng, trial);
    for (SliceGrid grid : {SliceGrid::kAngle, SliceGrid::kBeta}) {
      SliceOptions o;
      o.n_slices = 2 == trial ? 37 : 100;  // also a count that is not a multiple of the chunk
      o.grid = grid;
      o.num_threads = 1;
      // Certify-first: bit-identical for any thread count too, and the same slice minima as the
      // interior-point method alone.
      const SliceResult rf = solve_slices(c.quartic, o);
      o.num_threads = 2;
      const SliceResult rf2 = solve_slices(c.quartic, o);
      o.num_threads = 1;
      bool fsame = same_bits(rf.upper_bound, rf2.upper_bound);
      for (int k = 0; k < rf.n_slices; ++k)
        fsame = fsame && same_bits(rf.slice_minima[k].first, rf2.slice_minima[k].first);
      CHECK(fsame, "trial %d: certify-first not bit-identical on 2 threads", trial);
      o.fast_certificate = false;
      const SliceResult r1 = solve_slices(c.quartic, o);
      double dfast = std::abs(rf.upper_bound - r1.upper_bound);
      for (int k = 0; k < rf.n_slices; ++k) {
        // Each slice: the certified minimum (certify-first) vs the SDP's minimiser, polished.
        const double scale = 1e-9 * std::max(1.0, std::abs(r1.slice_minima[k].first));
        CHECK(rf.slice_minima[k].first <= r1.slice_minima[k].first + scale,
              "trial %d slice %d: %.17g > %.17g", trial, k, rf.slice_minima[k].first,
              r1.slice_minima[k].first);
        dfast = std::max(dfast, std::abs(rf.slice_gamma[k] - r1.slice_gamma[k]));
      }
      CHECK(dfast < 1e-9, "trial %d: certify-first vs interior point differ by %g", trial, dfast);
      CHECK(rf.total_iterations * 5 < r1.total_iterations, "trial %d: iterations %d vs %d", trial,
            rf.total_iterations, r1.total_iterations);
      for (int th : {2, 3, 0}) {
        o.num_threads = th;
        const SliceResult r = solve_slices(c.quartic, o);
        bool same = same_bits(r.upper_bound, r1.upper_bound) && r.total_iterations == r1.total_iterations &&
                    r.n_slices == r1.n_slices;
        for (int a = 0; a < 4; ++a) same = same && same_bits(r.q_best[a], r1.q_best[a]);
        for (int k = 0; same && k < r.n_slices; ++k) {
          same = same_bits(r.slice_minima[k].first, r1.slice_minima[k].first) &&
                 same_bits(r.slice_gamma[k], r1.slice_gamma[k]);
          for (int a = 0; a < 4; ++a)
            same = same && same_bits(r.slice_minima[k].second[a], r1.slice_minima[k].second[a]);
        }
        CHECK(same, "trial %d threads %d: not bit-identical to 1 thread", trial, th);
      }
      o.num_threads = 1;
      o.warm_start = false;
      const SliceResult rc = solve_slices(c.quartic, o);
      CHECK(rc.n_slices == r1.n_slices, "n");
      double d = std::abs(rc.upper_bound - r1.upper_bound);
      for (int k = 0; k < rc.n_slices; ++k) {
        d = std::max(d, std::abs(rc.slice_minima[k].first - r1.slice_minima[k].first));
        d = std::max(d, std::abs(rc.slice_gamma[k] - r1.slice_gamma[k]));
        warm_tried += (k % slice_chunk_length(r1.n_slices)) != 0;
        warm_accepted += r1.slice_warm[k];
        CHECK(!rc.slice_warm[k], "cold run used a warm start");
        CHECK(!r1.slice_warm[k] || k % slice_chunk_length(r1.n_slices) != 0, "chunk start warm-started");
      }
      worst_wc = std::max(worst_wc, d);
      CHECK(d < 1e-9, "trial %d: warm vs cold differ by %g", trial, d);
      it_warm += r1.total_iterations;
      it_cold += rc.total_iterations;
    }
  }
  std::printf(
      "threads 1/2/3/0 bit-identical; warm vs cold worst diff %.2g; iterations warm %ld cold %ld "
      "(%.1f%%), warm start accepted %d/%d\n",
      worst_wc, it_warm, it_cold, 100.0 * it_warm / it_cold, warm_accepted, warm_tried);
}

void time_it() {
  std::mt19937 rng(3);
  const Instance in = make_instance(rng, 10, 1.0);
  const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
  for (SliceGrid grid : {SliceGrid::kAngle, SliceGrid::kBeta}) {
    for (int threads : {1, 2}) {
      for (int mode : {0, 1, 2}) {  // cold, warm (the interior-point method only), certify-first
        const bool warm = mode > 0;
        SliceOptions o;
        o.n_slices = 100;
        o.num_threads = threads;
        o.warm_start = warm;
        o.fast_certificate = mode == 2;
        o.grid = grid;
        solve_slices(c.quartic, o);  // warm-up
        // The best of 5 batches of 20 sweeps: the machines are shared, and other jobs only ever
        // add time.
        const int reps = 20;
        long it = 0;
        double best = std::numeric_limits<double>::infinity();
        for (int batch = 0; batch < 5; ++batch) {
          it = 0;
          const auto t0 = std::chrono::steady_clock::now();
          for (int r = 0; r < reps; ++r) it += solve_slices(c.quartic, o).total_iterations;
          const auto t1 = std::chrono::steady_clock::now();
          best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count());
        }
        std::printf(
            "n=10, 100 slices (%s grid), %d thread%s, %s start: %.0f us per sweep, %.2f iterations per "
            "slice\n",
            grid == SliceGrid::kAngle ? "angle" : "beta", threads, threads > 1 ? "s" : "",
            mode == 2 ? "certify"
            : warm    ? "warm"
                      : "cold",
            best / reps, double(it) / reps / 100);
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  test_restriction();
  test_slice_exactness();
  test_face_certificate();
  test_hessian_form();
  test_bound();
  test_threads_and_warm();
  const bool no_time = argc > 1 && std::string(argv[1]) == "--no-time";
  if (!no_time) time_it();
  return sospnp_test::report();
}
