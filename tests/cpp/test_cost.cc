// build_cost and eq1_cost (src/geometry/cost.h) against direct references on random data:
//   P = sum w C^T Q C - (sum w Q C)^T (sum w Q)^-1 (sum w Q C),  Q = I - u u^T,  C = I_3 (x) p^T,
// the plain 9x9 and 3x9 sums point by point in long double (an independent oracle for the
// chunked, lane-summed pass), t(R) = -(sum w Q)^-1 sum w Q R X, and Eq. (1) with the number of
// points in front. n = 3 .. 1e5, with and without weights (zero weights on points with huge
// coordinates among them), bearings of random length (some 1e+-150: the unit() path), packed and
// strided inputs (the same bits), and the values' checks of the pass (Cost::values_checked); for
// each SIMD copy of the kernels (set_simd_limit).
#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "geometry/cost.h"
#include "harness.h"
#include "simd/dispatch.h"

using sospnp::detail::build_cost;
using sospnp::detail::Cost;
using sospnp::detail::eq1_cost;
using LD = long double;
using Mat9L = Eigen::Matrix<LD, 9, 9>;
using Mat39L = Eigen::Matrix<LD, 3, 9>;
using Mat3L = Eigen::Matrix<LD, 3, 3>;
using Vec3L = Eigen::Matrix<LD, 3, 1>;

namespace {

struct Data {
  Eigen::Matrix3Xd X, B;
  Eigen::VectorXd w;  // empty: unweighted
};

// Points in a box around a far offset, bearings towards them from a camera with noise, scaled by
// random lengths; every 97th bearing (from 5) 1e+-150 long; weighted: every 7th weight zero, its
// point moved to 1e300 (it must not count).
Data make_data(std::mt19937& rng, int n, bool weighted) {
  std::uniform_real_distribution<double> u(-1, 1), len(0.2, 5);
  std::normal_distribution<double> nd(0, 1);
  Data d;
  d.X.resize(3, n);
  d.B.resize(3, n);
  const Eigen::Matrix3d R =
      sospnp::detail::quaternion_to_rotation(Eigen::Vector4d(nd(rng), nd(rng), nd(rng), nd(rng)));
  const Eigen::Vector3d t(nd(rng), nd(rng), nd(rng)), offset(1e3, -2e3, 5e2);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d xc(2 * u(rng), 2 * u(rng), 6 + 2 * u(rng));
    d.X.col(i) = R.transpose() * (xc - t) + offset;
    Eigen::Vector3d b = xc + 2e-3 * Eigen::Vector3d(nd(rng), nd(rng), 0);
    b *= len(rng);
    if (i % 97 == 5) b *= (i % 2 ? 1e150 : 1e-150);
    d.B.col(i) = b;
  }
  if (weighted) {
    d.w.resize(n);
    for (int i = 0; i < n; ++i) d.w[i] = 0.1 + 2 * std::abs(u(rng));
    for (int i = 1; i < n; i += 7) {
      d.w[i] = 0;
      d.X.col(i).setConstant(1e300);
    }
  }
  return d;
}

Vec3L unit_l(const Eigen::Vector3d& b) {
  const double m = b.cwiseAbs().maxCoeff();
  const Vec3L v = (b / m).cast<LD>();
  return v / std::sqrt(v.squaredNorm());
}

struct Reference {
  Mat9L P;    // input units, raw weights
  Mat39L QC;  // sum w Q C (normalised points)
  Mat3L Qs;   // sum w Q
  int first = 0;
  LD scale = 1;
};

// The direct sums, on the points shifted by the first point that counts and scaled by their RMS
// spread about the weighted centroid (build_cost's normalisation, computed here independently).
Reference reference(const Data& d) {
  const int n = static_cast<int>(d.X.cols());
  auto w = [&](int i) -> LD { return d.w.size() ? d.w[i] : 1.0L; };
  Reference r;
  while (r.first + 1 < n && !(w(r.first) > 0)) ++r.first;
  const Vec3L o = d.X.col(r.first).cast<LD>();
  LD sw = 0;
  Vec3L mean = Vec3L::Zero();
  for (int i = 0; i < n; ++i)
    if (w(i) > 0) sw += w(i), mean += w(i) * (d.X.col(i).cast<LD>() - o);
  mean /= sw;
  LD s2 = 0;
  for (int i = 0; i < n; ++i)
    if (w(i) > 0) s2 += w(i) * (d.X.col(i).cast<LD>() - o - mean).squaredNorm();
  r.scale = std::sqrt(s2 / sw);
  Mat9L CQC = Mat9L::Zero();
  r.QC.setZero();
  r.Qs.setZero();
  for (int i = 0; i < n; ++i) {
    if (!(w(i) > 0)) continue;
    const Vec3L uu = unit_l(d.B.col(i));
    const Vec3L p = (d.X.col(i).cast<LD>() - o) / r.scale;
    const Mat3L Q = Mat3L::Identity() - uu * uu.transpose();
    Mat39L C = Mat39L::Zero();
    for (int k = 0; k < 3; ++k) C.block<1, 3>(k, 3 * k) = p.transpose();
    r.Qs += w(i) * Q;
    r.QC += w(i) * Q * C;
    CQC += w(i) * C.transpose() * Q * C;
  }
  r.P = CQC - r.QC.transpose() * r.Qs.inverse() * r.QC;
  return r;
}

LD max_abs(const Mat9L& M) { return M.cwiseAbs().maxCoeff(); }

void check_case(std::mt19937& rng, int n, bool weighted) {
  const Data d = make_data(rng, n, weighted);
  const Cost c = build_cost(d.X, d.B, d.w);
  const Reference ref = reference(d);
  CHECK(c.values_checked, "n=%d", n);
  CHECK(c.origin == d.X.col(ref.first), "n=%d w=%d origin", n, weighted);
  CHECK(std::abs(c.scale - ref.scale) <= 1e-13 * ref.scale, "n=%d w=%d scale %.17g vs %.17Lg", n, weighted,
        c.scale, ref.scale);
  // P in input units (raw weights): c.P * trace_norm. Entries to 1e-12 of the trace (P is PSD).
  const Mat9L P = c.P.cast<LD>() * static_cast<LD>(c.trace_norm);
  const LD tr = ref.P.trace();
  const LD err = max_abs(P - ref.P) / tr;
  CHECK(err <= 1e-12L, "n=%d w=%d P err %.3Le (of the trace)", n, weighted, err);
  CHECK(std::abs(c.P.trace() - 1.0) <= 1e-14, "n=%d unit trace %.17g", n, c.P.trace());

  // Translation and Eq. (1) at a few rotations near the true one and far from it.
  std::normal_distribution<double> nd(0, 1);
  auto wt = [&](int i) -> LD { return d.w.size() ? d.w[i] : 1.0L; };
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector4d q(nd(rng), nd(rng), nd(rng), nd(rng));
    const Eigen::Matrix3d R = sospnp::detail::quaternion_to_rotation(q);
    const Eigen::Vector3d t = c.translation(R);
    // t(R) = -(sum w Q)^-1 sum w Q R X in input units, directly.
    Mat3L Qs = Mat3L::Zero();
    Vec3L rhs = Vec3L::Zero();
    for (int i = 0; i < n; ++i) {
      if (!(wt(i) > 0)) continue;
      const Vec3L uu = unit_l(d.B.col(i));
      const Mat3L Q = Mat3L::Identity() - uu * uu.transpose();
      Qs += wt(i) * Q;
      rhs += wt(i) * Q * (R.cast<LD>() * d.X.col(i).cast<LD>());
    }
    const Vec3L t_ref = -Qs.inverse() * rhs;
    const LD t_err = (t.cast<LD>() - t_ref).norm() / (1 + t_ref.norm());
    CHECK(t_err <= 1e-10L, "n=%d w=%d translation err %.3Le", n, weighted, t_err);
    // Eq. (1) at (R, t) and the depths, in long double on the input points.
    LD e_ref = 0;
    int front_ref = 0;
    for (int i = 0; i < n; ++i) {
      const Vec3L x = R.cast<LD>() * d.X.col(i).cast<LD>() + t.cast<LD>();
      const Vec3L uu = unit_l(d.B.col(i));
      const LD dep = uu.dot(x);
      front_ref += dep > 0;
      if (wt(i) > 0) e_ref += wt(i) * (x - uu * dep).squaredNorm();
    }
    int front = -1;
    const double e = eq1_cost(c, R, t, d.X, d.B, d.w, &front);
    CHECK(std::abs(e - e_ref) <= 1e-9L * e_ref, "n=%d w=%d eq1 %.17g vs %.17Lg", n, weighted, e, e_ref);
    CHECK(front == front_ref, "n=%d w=%d in front %d vs %d", n, weighted, front, front_ref);
  }

  // Strided input (the top rows of 4 x n matrices) and a column block: the same bits as packed.
  Eigen::Matrix4Xd X4(4, n), B4(4, n);
  X4.topRows<3>() = d.X;
  B4.topRows<3>() = d.B;
  X4.row(3).setConstant(std::numeric_limits<double>::quiet_NaN());
  B4.row(3).setConstant(std::numeric_limits<double>::quiet_NaN());
  const Cost cs = build_cost(X4.topRows<3>(), B4.topRows<3>(), d.w);
  CHECK(cs.P == c.P && cs.A == c.A && cs.trace_norm == c.trace_norm, "n=%d w=%d strided P differs", n,
        weighted);
  const Eigen::Matrix3d R = sospnp::detail::quaternion_to_rotation(Eigen::Vector4d(1, 0.2, -0.1, 0.3));
  const Eigen::Vector3d t = c.translation(R);
  int f1 = 0, f2 = 0;
  const double e1 = eq1_cost(c, R, t, d.X, d.B, d.w, &f1);
  const double e2 = eq1_cost(c, R, t, X4.topRows<3>(), B4.topRows<3>(), d.w, &f2);
  // Strided columns go point by point (unit bearings): the same value to rounding.
  CHECK(std::abs(e1 - e2) <= 1e-12 * e1 && f1 == f2, "n=%d w=%d strided eq1 %.17g vs %.17g", n, weighted, e1,
        e2);
}

// The values' checks made in the pass: a NaN or infinite coordinate (of any point, zero weight
// included) or a zero bearing clears values_checked; huge finite values do not.
void check_values() {
  std::mt19937 rng(5);
  for (int n : {3, 64, 65, 200}) {
    for (int weighted = 0; weighted < 2; ++weighted) {
      const Data d0 = make_data(rng, n, weighted);
      CHECK(build_cost(d0.X, d0.B, d0.w).values_checked, "n=%d clean", n);
      for (int which = 0; which < 4; ++which)
        for (int i : {0, n / 2, n - 1}) {
          Data d = d0;
          const double bad[4] = {std::numeric_limits<double>::quiet_NaN(),
                                 std::numeric_limits<double>::infinity(),
                                 -std::numeric_limits<double>::infinity(), 0.0};
          if (which < 3)
            (i % 2 ? d.X : d.B)(i % 3, i) = bad[which];
          else
            d.B.col(i).setZero();
          CHECK(!build_cost(d.X, d.B, d.w).values_checked, "n=%d i=%d case %d not seen", n, i, which);
        }
      Data d = d0;
      d.B.col(n - 2) *= 1e200;  // (not a 1e150 one: i % 97 != 5)
      d.X.col(0).array() += 1e200;
      CHECK(build_cost(d.X, d.B, d.w).values_checked, "n=%d huge finite values flagged", n);
    }
  }
}

}  // namespace

int main() {
  // Every copy of the per-point kernels the CPU has (2 AVX-512 + FMA, 1 AVX2 + FMA, 0 the
  // baseline): each against the long-double sums (the copies may differ in the last bits).
  for (int limit = 2; limit >= 0; --limit) {
    sospnp::detail::set_simd_limit(limit);
    std::mt19937 rng(2026);
    for (int n : {3, 4, 7, 8, 9, 63, 64, 65, 127, 129, 1000, 4099, 100000})
      for (int weighted = 0; weighted < 2; ++weighted) check_case(rng, n, weighted != 0);
    check_values();
  }
  sospnp::detail::set_simd_limit(2);
  std::printf("%d passed, %d failed\n", sospnp_test::g_pass, sospnp_test::g_fail);
  return sospnp_test::g_fail == 0 ? 0 : 1;
}
