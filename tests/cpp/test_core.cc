// C++ unit tests of the core rooms: bases, cost, SDP solver, Algorithm 1, front door.
// A tiny self-contained harness (no framework dependency); prints "N passed, N failed".
#include <Eigen/Dense>
#include <chrono>
#include <cstdio>
#include <random>

#include "geometry/cost.h"
#include "harness.h"
#include "sos/gram.h"
#include "sos/relaxation.h"
#include "sos/sphere_newton.h"
#include "sospnp/sospnp.h"

namespace {
using namespace sospnp;
using namespace sospnp::detail;
using sospnp_test::brute_force_min;
using sospnp_test::Instance;
using sospnp_test::make_instance;

void test_bases() {
  const Basis4& B = Basis4::get();
  // Kernel matrices have zero coefficients and are linearly independent.
  Eigen::Matrix<double, 55, 20> K;
  for (int k = 0; k < 20; ++k) {
    const auto m = B.kernel[k].dense<10>();
    CHECK(B.coefficients(m).norm() == 0.0, "kernel %d", k);
    int r = 0;
    for (int i = 0; i < 10; ++i)
      for (int j = i; j < 10; ++j) K(r++, k) = m(i, j);
  }
  Eigen::FullPivLU<Eigen::Matrix<double, 55, 20>> lu(K);
  CHECK(lu.rank() == 20, "rank %ld", (long)lu.rank());
  CHECK(std::abs(B.centre.cwiseProduct(B.H).sum() - 1.0) < 1e-15, "<C_m,H>");
  const Basis3& B3 = Basis3::get();
  CHECK(std::abs(B3.centre.cwiseProduct(B3.H).sum() - 1.0) < 1e-15, "S^2 <C_m,H>");
  for (int k = 0; k < 6; ++k) CHECK(B3.coefficients(B3.kernel[k].dense<6>()).norm() == 0.0, "kernel3 %d", k);
  // v^T H v = |q|^4 and R(q) = L v(q) for a unit q.
  std::mt19937 rng(1);
  std::normal_distribution<double> nd(0, 1);
  for (int k = 0; k < 20; ++k) {
    Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
    q.normalize();
    const auto v = B.quadratics(q);
    CHECK(std::abs(v.dot(B.H * v) - 1.0) < 1e-14, "|q|^4");
    const Eigen::Matrix3d R = quaternion_to_rotation(q);
    const Eigen::Matrix<double, 9, 1> r = rotation_from_quadratics() * v;
    double err = 0;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) err = std::max(err, std::abs(r[3 * a + b] - R(a, b)));
    CHECK(err < 1e-14, "L v = vec R, err %g", err);
    // coefficient map reproduces the value
    Eigen::Matrix<double, 10, 10> G = Eigen::Matrix<double, 10, 10>::Random();
    G = (G + G.transpose()).eval();
    const auto c = B.coefficients(G);
    double val = 0;
    for (int a = 0; a < 35; ++a) val += c[a] * B.monomial(q, a);
    CHECK(std::abs(val - v.dot(G * v)) < 1e-12, "coefficients");
  }
}

void test_tangent_basis() {
  std::mt19937 rng(9);
  std::normal_distribution<double> nd(0, 1);
  for (int k = 0; k < 20; ++k) {
    Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
    q.normalize();
    const Eigen::Matrix<double, 4, 3> U = tangent_basis<4>(q);
    CHECK((U.transpose() * U - Eigen::Matrix3d::Identity()).norm() < 1e-14, "U orthonormal");
    CHECK((U.transpose() * q).norm() < 1e-14, "U tangent");
  }
}

void test_cost_and_relaxation() {
  std::mt19937 rng(7);
  int certified = 0, total = 0;
  double worst = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int n = 4 + trial % 20;
    const Instance in = make_instance(rng, n, trial % 3, trial % 4 == 0);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    // r^T P r at R_gt equals Eq. (1) at (R_gt, t(R_gt))
    const Eigen::Vector3d t = c.translation(in.R);
    const double direct = eq1_cost(c, in.R, t, in.X, in.U, Eigen::VectorXd());
    const double quartic = c.quartic.value(rotation_to_quaternion(in.R)) * c.to_input_units();
    CHECK(std::abs(direct - quartic) < 1e-10 * (1 + direct), "cost %g vs %g", direct, quartic);
    const PnPResult r = solve_pnp(in.X, in.U);
    const double oracle = brute_force_min(c.quartic, rng) * c.to_input_units();
    // The quartic's rounding is ~1e-16 of its scale: compare with that floor.
    const double excess = (r.cost - oracle) / (std::abs(oracle) + 1e-4 * r.cost_scale);
    worst = std::max(worst, excess);
    CHECK(excess < 1e-9, "trial %d: cost %.17g oracle %.17g", trial, r.cost, oracle);
    CHECK(r.lower_bound <= oracle + 1e-12 * r.cost_scale, "trial %d: lower bound above min", trial);
    certified += r.certified;
    ++total;
    CHECK(r.certified, "trial %d not certified: gap %g scale %g it %d status %s", trial, r.gap, r.cost_scale,
          r.iterations, status_name(r.status));
    CHECK(r.solutions.front().n_positive_depth >= 0, "depth");
    if (trial % 3 == 0) {  // noise-free: ground truth
      CHECK((r.R - in.R).norm() < 1e-9 && (r.t - in.t).norm() < 1e-9 * (1 + in.t.norm()),
            "trial %d ground truth: dR %g dt %g", trial, (r.R - in.R).norm(), (r.t - in.t).norm());
    }
  }
  std::printf("relaxation: %d/%d certified, worst rel cost excess %.3g\n", certified, total, worst);
}

void test_formulations_agree() {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Instance in = make_instance(rng, 10, 2.0);
    const Cost c = build_cost(in.X, in.U, Eigen::VectorXd());
    SdpOptions o;
    const auto a = solve_relaxation(c.quartic, o, Formulation::kImage);
    const auto b = solve_relaxation(c.quartic, o, Formulation::kMoment);
    CHECK(std::abs(a.gamma - b.gamma) < 1e-8, "image %.12g moment %.12g (it %d %d)", a.gamma, b.gamma,
          a.iterations, b.iterations);
  }
}

void test_max_step() {
  using Mat = Eigen::Matrix<double, 10, 10>;
  std::mt19937 rng(5);
  std::normal_distribution<double> nd(0, 1);
  for (int t = 0; t < 50; ++t) {
    Mat A, D;
    for (int i = 0; i < 10; ++i)
      for (int j = 0; j < 10; ++j) {
        A(i, j) = nd(rng);
        D(i, j) = nd(rng) * (1 + t % 5);
      }
    A = (A * A.transpose() + 0.01 * Mat::Identity()).eval();
    D = (D + D.transpose()).eval();
    Eigen::LLT<Mat> ch(A);
    const Mat Li = ch.matrixL().solve(Mat::Identity());
    Eigen::SelfAdjointEigenSolver<Mat> es(Li * D * Li.transpose());
    const double exact = es.eigenvalues()[0] < 0 ? -1.0 / es.eigenvalues()[0] : 1e300;
    const double got = max_step_psd<10>(ch, D, 1e3);
    CHECK(got <= std::min(exact, 1e3) * (1 + 1e-12) && got >= std::min(exact, 1e3) * (1 - 1e-5),
          "max step %g exact %g", got, exact);
  }
}

void test_invalid() {
  Eigen::Matrix3Xd X = Eigen::Matrix3Xd::Random(3, 2), U = Eigen::Matrix3Xd::Random(3, 2);
  bool thrown = false;
  try {
    solve_pnp(X, U);
  } catch (const InvalidInput&) { thrown = true; }
  CHECK(thrown, "n < 3 must throw");
}

void time_it() {
  std::mt19937 rng(3);
  for (int n : {10, 100, 1000}) {
    const Instance in = make_instance(rng, n, 1.0);
    const int reps = 2000;
    int it = 0;
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < reps; ++k) it += solve_pnp(in.X, in.U).iterations;
    auto t1 = std::chrono::steady_clock::now();
    std::printf("n=%d: %.2f us per solve, %.1f iterations\n", n,
                std::chrono::duration<double, std::micro>(t1 - t0).count() / reps, double(it) / reps);
  }
}
}  // namespace

int main(int argc, char** argv) {
  test_bases();
  test_tangent_basis();
  test_cost_and_relaxation();
  test_formulations_agree();
  test_max_step();
  test_invalid();
  if (argc > 1 && std::string(argv[1]) == "--time") time_it();
  return sospnp_test::report();
}
