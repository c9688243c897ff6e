#include "geometry/generalized_cost.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

// The two per-point passes (the sums of the generalized cost, Eq. (1) with origins) run kLanes
// points at a time into kLanes partial sums per accumulator, combined by one fixed tree. On
// x86-64 Linux with GCC each is compiled three times (AVX-512 + FMA, AVX2 + FMA, the baseline)
// and the CPU picks one, as geometry/cost.cc's kernels: bit-identical on one machine, the last
// bits may differ between CPU families (FMA or not).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define SOSPNP_GEN_DISPATCH 1
#define SOSPNP_GEN_T512 __attribute__((target("avx512f,avx512dq,avx512vl,avx512bw,fma")))
#define SOSPNP_GEN_T256 __attribute__((target("avx2,fma")))
#endif
#define SOSPNP_GEN_INLINE inline __attribute__((always_inline))

namespace sospnp::detail {

namespace {
Eigen::Vector3d unit(const Eigen::Vector3d& b) {
  const double m = b.cwiseAbs().maxCoeff();
  return (b / m).normalized();
}
constexpr int kSquares[4] = {0, 4, 7, 9};  // q_a^2 in v(q) (gram.h): h^T v(q) = |q|^2
constexpr int kLanes = 8;
// max |v_a| in this range (|v|^2 within [1e-280, 3e280]): Q x = x - v (v^T x) / |v|^2 for the
// bearing v as given; outside it (|v|^2 would overflow or lose bits to underflow), by unit() one
// point at a time (rare). Exact comparisons: the kernels and their callers (which redo the points
// left out) classify every bearing alike, FMA or not.
constexpr double kAbsLo = 1e-140, kAbsHi = 1e140;
SOSPNP_GEN_INLINE bool normal_bearing(const double* b) {
  const double a0 = b[0] < 0 ? -b[0] : b[0], a1 = b[1] < 0 ? -b[1] : b[1], a2 = b[2] < 0 ? -b[2] : b[2];
  const double m01 = a0 > a1 ? a0 : a1;
  const double m = m01 > a2 ? m01 : a2;
  return (m >= kAbsLo) & (m <= kAbsHi);
}

SOSPNP_GEN_INLINE double lane_sum(const double* v) {
  return ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]));
}

// Strided columns of three coordinates (Packed: stride 3, known to the compiler).
struct Cols {
  const double* data;
  Eigen::Index stride;
  SOSPNP_GEN_INLINE const double* operator()(Eigen::Index i) const { return data + stride * i; }
};
struct Packed {
  const double* data;
  SOSPNP_GEN_INLINE const double* operator()(Eigen::Index i) const { return data + 3 * i; }
};
Cols cols(const Eigen::Ref<const Eigen::Matrix3Xd>& m) { return Cols{m.data(), m.outerStride()}; }

// The sums of the second pass in normalised units (p' = (p - o) s^-1, c' = (c - c_ref) s^-1,
// w' = w / wmax, e = Q c' = c' - v (v^T c') / |v|^2):
//   sum w' v v^T / |v|^2 (sym 00 01 02 11 12 22), sum w', sum w' e, sum w' e p'^T (row-major),
//   sum w' c'^T e.
constexpr int kSums = 20;

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC push_options
// no-trapping-math: lets the compiler evaluate both arms of the selects (it changes no value).
#pragma GCC optimize("no-trapping-math")
#endif

// Adds the sums of the points with w > 0 and |v|^2 of normal length; returns how many points
// with w > 0 it left out (extreme |v|^2: the caller adds them).
template <class C>
SOSPNP_GEN_INLINE int sums_body(C X, C V, C O, const double* W, double wmax, int n, const double* o,
                                const double* r, double inv_s, double* out) {
  alignas(64) double acc[kSums][kLanes] = {};
  alignas(64) double odd[kLanes] = {};
  for (int i0 = 0; i0 < n; i0 += kLanes) {
    alignas(64) double p[3][kLanes], c[3][kLanes], v[3][kLanes], w[kLanes];
    // Copy first (the tail's lanes read the last point, unused), then the selects lane by lane.
    for (int l = 0; l < kLanes; ++l) {
      const int ii = i0 + l < n ? i0 + l : n - 1;
      const double* x = X(ii);
      const double* b = V(ii);
      const double* oc = O(ii);
      for (int a = 0; a < 3; ++a) {
        p[a][l] = x[a];
        c[a][l] = oc[a];
        v[a][l] = b[a];
      }
      w[l] = W ? W[ii] : 1.0;
    }
    for (int l = 0; l < kLanes; ++l) {
      const double vl[3] = {v[0][l], v[1][l], v[2][l]};
      const double wi = i0 + l < n ? w[l] / wmax : 0.0;
      const bool normal = normal_bearing(vl);
      const bool use = (wi > 0) & normal;
      odd[l] += (wi > 0) & !normal ? 1.0 : 0.0;
      for (int a = 0; a < 3; ++a) {
        p[a][l] = use ? (p[a][l] - o[a]) * inv_s : 0.0;
        c[a][l] = use ? (c[a][l] - r[a]) * inv_s : 0.0;
        v[a][l] = use ? v[a][l] : (a == 0 ? 1.0 : 0.0);
      }
      w[l] = use ? wi : 0.0;
    }
    for (int l = 0; l < kLanes; ++l) {
      const double v0 = v[0][l], v1 = v[1][l], v2 = v[2][l];
      const double p0 = p[0][l], p1 = p[1][l], p2 = p[2][l];
      const double c0 = c[0][l], c1 = c[1][l], c2 = c[2][l];
      const double ib = 1.0 / (v0 * v0 + v1 * v1 + v2 * v2);
      const double wb = w[l] * ib;
      const double f = (v0 * c0 + v1 * c1 + v2 * c2) * ib;
      const double we0 = w[l] * (c0 - v0 * f), we1 = w[l] * (c1 - v1 * f), we2 = w[l] * (c2 - v2 * f);
      acc[0][l] += wb * (v0 * v0);
      acc[1][l] += wb * (v0 * v1);
      acc[2][l] += wb * (v0 * v2);
      acc[3][l] += wb * (v1 * v1);
      acc[4][l] += wb * (v1 * v2);
      acc[5][l] += wb * (v2 * v2);
      acc[6][l] += w[l];
      acc[7][l] += we0;
      acc[8][l] += we1;
      acc[9][l] += we2;
      acc[10][l] += we0 * p0;
      acc[11][l] += we0 * p1;
      acc[12][l] += we0 * p2;
      acc[13][l] += we1 * p0;
      acc[14][l] += we1 * p1;
      acc[15][l] += we1 * p2;
      acc[16][l] += we2 * p0;
      acc[17][l] += we2 * p1;
      acc[18][l] += we2 * p2;
      acc[19][l] += (c0 * we0 + c1 * we1) + c2 * we2;
    }
  }
  for (int j = 0; j < kSums; ++j) out[j] = lane_sum(acc[j]);
  return static_cast<int>(lane_sum(odd));
}

// Eq. (1) with origins over the points of normal |v|^2 (x = R (X - o) + t_shift - (c - c_ref)):
// out[0] the weighted sum of squared residuals, *count the positive depths among them. Returns
// how many points it left out (extreme |v|^2: the caller adds them).
template <class C>
SOSPNP_GEN_INLINE int eq1_body(C X, C V, C O, const double* W, int n, const double* R, const double* o,
                               const double* ts, const double* r, double* out, int* count) {
  alignas(64) double e[kLanes] = {};
  alignas(64) double pos[kLanes] = {};
  alignas(64) double odd[kLanes] = {};
  for (int i0 = 0; i0 < n; i0 += kLanes) {
    alignas(64) double p[3][kLanes], d[3][kLanes], v[3][kLanes], w[kLanes], in_use[kLanes];
    for (int l = 0; l < kLanes; ++l) {
      const int ii = i0 + l < n ? i0 + l : n - 1;
      const double* x = X(ii);
      const double* b = V(ii);
      const double* oc = O(ii);
      for (int a = 0; a < 3; ++a) {
        p[a][l] = x[a];
        d[a][l] = oc[a];
        v[a][l] = b[a];
      }
      w[l] = W ? W[ii] : 1.0;
    }
    for (int l = 0; l < kLanes; ++l) {
      const double vl[3] = {v[0][l], v[1][l], v[2][l]};
      const bool in = i0 + l < n;
      const bool normal = normal_bearing(vl);
      const bool use = in & normal;
      odd[l] += in & !normal ? 1.0 : 0.0;
      for (int a = 0; a < 3; ++a) {
        p[a][l] = use ? p[a][l] - o[a] : 0.0;
        d[a][l] = use ? ts[a] - (d[a][l] - r[a]) : 0.0;
        v[a][l] = use ? v[a][l] : (a == 0 ? 1.0 : 0.0);
      }
      w[l] = use & (w[l] > 0) ? w[l] : 0.0;  // a zero-weight point counts in depth only
      in_use[l] = use ? 1.0 : 0.0;
    }
    for (int l = 0; l < kLanes; ++l) {
      const double p0 = p[0][l], p1 = p[1][l], p2 = p[2][l];
      const double v0 = v[0][l], v1 = v[1][l], v2 = v[2][l];
      // R column-major (Eigen's storage).
      const double x0 = ((R[0] * p0 + R[3] * p1) + R[6] * p2) + d[0][l];
      const double x1 = ((R[1] * p0 + R[4] * p1) + R[7] * p2) + d[1][l];
      const double x2 = ((R[2] * p0 + R[5] * p1) + R[8] * p2) + d[2][l];
      const double dep = (v0 * x0 + v1 * x1) + v2 * x2;
      const double f = dep / ((v0 * v0 + v1 * v1) + v2 * v2);
      const double q0 = x0 - v0 * f, q1 = x1 - v1 * f, q2 = x2 - v2 * f;
      e[l] += w[l] * ((q0 * q0 + q1 * q1) + q2 * q2);
      pos[l] += dep > 0 ? in_use[l] : 0.0;
    }
  }
  out[0] = lane_sum(e);
  *count = static_cast<int>(lane_sum(pos));
  return static_cast<int>(lane_sum(odd));
}

int sums_base(Cols X, Cols V, Cols O, const double* W, double wmax, int n, const double* o, const double* r,
              double inv_s, double* out) {
  if (X.stride == 3 && V.stride == 3 && O.stride == 3)
    return sums_body(Packed{X.data}, Packed{V.data}, Packed{O.data}, W, wmax, n, o, r, inv_s, out);
  return sums_body(X, V, O, W, wmax, n, o, r, inv_s, out);
}
int eq1_base(Cols X, Cols V, Cols O, const double* W, int n, const double* R, const double* o,
             const double* ts, const double* r, double* out, int* count) {
  if (X.stride == 3 && V.stride == 3 && O.stride == 3)
    return eq1_body(Packed{X.data}, Packed{V.data}, Packed{O.data}, W, n, R, o, ts, r, out, count);
  return eq1_body(X, V, O, W, n, R, o, ts, r, out, count);
}
#ifdef SOSPNP_GEN_DISPATCH
SOSPNP_GEN_T256 int sums_256(Cols X, Cols V, Cols O, const double* W, double wmax, int n, const double* o,
                             const double* r, double inv_s, double* out) {
  if (X.stride == 3 && V.stride == 3 && O.stride == 3)
    return sums_body(Packed{X.data}, Packed{V.data}, Packed{O.data}, W, wmax, n, o, r, inv_s, out);
  return sums_body(X, V, O, W, wmax, n, o, r, inv_s, out);
}
SOSPNP_GEN_T512 int sums_512(Cols X, Cols V, Cols O, const double* W, double wmax, int n, const double* o,
                             const double* r, double inv_s, double* out) {
  if (X.stride == 3 && V.stride == 3 && O.stride == 3)
    return sums_body(Packed{X.data}, Packed{V.data}, Packed{O.data}, W, wmax, n, o, r, inv_s, out);
  return sums_body(X, V, O, W, wmax, n, o, r, inv_s, out);
}
SOSPNP_GEN_T256 int eq1_256(Cols X, Cols V, Cols O, const double* W, int n, const double* R, const double* o,
                            const double* ts, const double* r, double* out, int* count) {
  if (X.stride == 3 && V.stride == 3 && O.stride == 3)
    return eq1_body(Packed{X.data}, Packed{V.data}, Packed{O.data}, W, n, R, o, ts, r, out, count);
  return eq1_body(X, V, O, W, n, R, o, ts, r, out, count);
}
SOSPNP_GEN_T512 int eq1_512(Cols X, Cols V, Cols O, const double* W, int n, const double* R, const double* o,
                            const double* ts, const double* r, double* out, int* count) {
  if (X.stride == 3 && V.stride == 3 && O.stride == 3)
    return eq1_body(Packed{X.data}, Packed{V.data}, Packed{O.data}, W, n, R, o, ts, r, out, count);
  return eq1_body(X, V, O, W, n, R, o, ts, r, out, count);
}
#endif

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC pop_options
#endif

// The copy this CPU runs: 2 AVX-512 + FMA, 1 AVX2 + FMA, 0 the baseline.
int simd_level() {
#ifdef SOSPNP_GEN_DISPATCH
  static const int cpu = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("fma") ? 2
                         : __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")  ? 1
                                                                                            : 0;
  return cpu;
#else
  return 0;
#endif
}

// Adds the sums of the points with w > 0 and |v|^2 of normal length; returns how many points
// with w > 0 it left out (extreme |v|^2: the caller adds them).
int generalized_sums_kernel(Cols X, Cols V, Cols O, const double* W, double wmax, int n, const double* o,
                            const double* r, double inv_s, double* out) {
#ifdef SOSPNP_GEN_DISPATCH
  const int level = simd_level();
  if (level >= 2) return sums_512(X, V, O, W, wmax, n, o, r, inv_s, out);
  if (level >= 1) return sums_256(X, V, O, W, wmax, n, o, r, inv_s, out);
#endif
  return sums_base(X, V, O, W, wmax, n, o, r, inv_s, out);
}

// Eq. (1) with origins over the points of normal |v|^2; returns how many it left out.
int generalized_eq1_kernel(Cols X, Cols V, Cols O, const double* W, int n, const double* R, const double* o,
                           const double* ts, const double* r, double* out, int* count) {
#ifdef SOSPNP_GEN_DISPATCH
  const int level = simd_level();
  if (level >= 2) return eq1_512(X, V, O, W, n, R, o, ts, r, out, count);
  if (level >= 1) return eq1_256(X, V, O, W, n, R, o, ts, r, out, count);
#endif
  return eq1_base(X, V, O, W, n, R, o, ts, r, out, count);
}
}  // namespace

GeneralizedCost build_generalized_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                       const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                       const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                       const Eigen::Ref<const Eigen::VectorXd>& weights) {
  GeneralizedCost gc;
  gc.cost = build_cost(points, bearings, weights);
  Cost& cost = gc.cost;
  const int n = static_cast<int>(points.cols());
  const bool weighted = weights.size() == n;
  const double wmax = weighted ? weights.maxCoeff() : 1.0;
  int first = 0;  // the same first point that counts as build_cost's
  while (weighted && first + 1 < n && !(weights[first] > 0)) ++first;
  gc.ray_origin = origins.col(first);
  // In the same pass, the values' check of the origins (v - v is 0 exactly iff v is finite).
  const double* O = origins.data();
  const Eigen::Index so = origins.outerStride();
  const double r0 = gc.ray_origin[0], r1 = gc.ray_origin[1], r2 = gc.ray_origin[2];
  bool same = true;
  double fin = 0;
  for (int i = 0; i < n; ++i, O += so) {
    fin += ((O[0] - O[0]) + (O[1] - O[1])) + (O[2] - O[2]);
    const bool counts = !weighted || weights[i] > 0;
    same = same & (!counts | ((O[0] == r0) & (O[1] == r1) & (O[2] == r2)));
  }
  gc.central = same;
  gc.origins_checked = fin == 0;
  if (gc.central) return gc;  // b = 0, k = 0: the central cost, bit for bit

  // Second pass, normalised units: the sums of generalized_sums_kernel, points of extreme
  // |v|^2 by unit() here.
  const double inv_s = 1.0 / cost.scale;
  double sums[kSums];
  const int odd = generalized_sums_kernel(cols(points), cols(bearings), cols(origins),
                                          weighted ? weights.data() : nullptr, wmax, n, cost.origin.data(),
                                          gc.ray_origin.data(), inv_s, sums);
  if (odd > 0)
    for (int i = 0; i < n; ++i) {
      const double w = weighted ? weights[i] / wmax : 1.0;
      if (!(w > 0) || normal_bearing(bearings.col(i).data())) continue;
      const Eigen::Vector3d p = (points.col(i) - cost.origin) * inv_s;
      const Eigen::Vector3d c = (origins.col(i) - gc.ray_origin) * inv_s;
      const Eigen::Vector3d u = unit(bearings.col(i));
      const Eigen::Vector3d e = c - u * u.dot(c);
      const double uu[6] = {u[0] * u[0], u[0] * u[1], u[0] * u[2], u[1] * u[1], u[1] * u[2], u[2] * u[2]};
      for (int j = 0; j < 6; ++j) sums[j] += w * uu[j];
      sums[6] += w;
      for (int a2 = 0; a2 < 3; ++a2) {
        sums[7 + a2] += w * e[a2];
        for (int b2 = 0; b2 < 3; ++b2) sums[10 + 3 * a2 + b2] += w * e[a2] * p[b2];
      }
      sums[19] += w * c.dot(e);
    }
  const double* q = sums;
  const double sw = sums[6], cQc = sums[19];
  const double* qc = sums + 7;
  const double* cqc = sums + 10;
  Eigen::Matrix3d Qs;
  Qs << sw - q[0], -q[1], -q[2], -q[1], sw - q[3], -q[4], -q[2], -q[4], sw - q[5];
  const Eigen::Vector3d Qc(qc[0], qc[1], qc[2]);
  Eigen::Matrix3d CQc;
  CQc << cqc[0], cqc[1], cqc[2], cqc[3], cqc[4], cqc[5], cqc[6], cqc[7], cqc[8];
  gc.t0 = Qs.inverse() * Qc;
  // b = sum C^T Q (t0 - c') = A^T Qs t0 - sum C^T Q c' = A^T Qc - vec(CQc) (row-major vec).
  Eigen::Matrix<double, 9, 1> b = cost.A.transpose() * Qc;
  for (int a = 0; a < 3; ++a)
    for (int kk = 0; kk < 3; ++kk) b[3 * a + kk] -= CQc(a, kk);
  const double k = std::max(cQc - gc.t0.dot(Qc), 0.0);
  // build_cost divided P by tr(P_raw) = trace_norm / wmax; the 10x10 matrix is divided by
  // trace(P) + k in all.
  const double tr_raw = cost.trace_norm / wmax;
  gc.b = b / tr_raw;
  gc.k = k / tr_raw;
  const double f = 1.0 + gc.k;
  cost.P /= f;
  gc.b /= f;
  gc.k /= f;
  cost.trace_norm *= f;
  cost.planar = false;
  const auto& L = rotation_from_quadratics();
  const Eigen::Matrix<double, 10, 1> Lb = L.transpose() * gc.b;
  Eigen::Matrix<double, 10, 10> G = cost.quartic.G / f;  // build_cost's L^T P L, P divided by f as above
  for (int a : kSquares) {
    G.col(a) += Lb;
    G.row(a) += Lb.transpose();
    for (int c : kSquares) G(a, c) += gc.k;
  }
  cost.quartic.G = 0.5 * (G + G.transpose());
  return gc;
}

Eigen::Vector4d generalized_rotation_estimate(const GeneralizedCost& gc) {
  const Eigen::Vector4d q_central = linear_rotation_estimate(gc.cost);
  if (gc.central) return q_central;
  // min z^T M z / z^T D z, D = diag(1 (x9), 3): at a rotation (r, 1) both parts weigh alike.
  // Scaled, M' = D^-1/2 M D^-1/2; its least eigenvector by inverse iteration on M' + 1e-12 tr I
  // from the central estimate (r, 1), 3 steps (a start for Newton; a full 10x10 eigensolve would cost
  // more than the rest of the solve).
  using Mat10 = Eigen::Matrix<double, 10, 10>;
  Mat10 M;
  M.topLeftCorner<9, 9>() = gc.cost.P;
  M.topRightCorner<9, 1>() = gc.b;
  M.bottomLeftCorner<1, 9>() = gc.b.transpose();
  M(9, 9) = gc.k;
  const double d = 1.0 / std::sqrt(3.0);
  M.row(9) *= d;
  M.col(9) *= d;
  M.diagonal().array() += 1e-12 * M.trace();
  const Eigen::LLT<Mat10> llt(M);
  if (llt.info() != Eigen::Success) return q_central;
  const Eigen::Matrix3d Rc = quaternion_to_rotation(q_central);
  Eigen::Matrix<double, 10, 1> z;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) z[3 * a + b] = Rc(a, b);
  z[9] = 1.0 / d;
  z.normalize();
  for (int it = 0; it < 3; ++it) z = llt.solve(z).normalized();
  const double sz = z[9] * d;
  if (!(std::abs(sz) > 1e-6 * z.head<9>().norm())) return q_central;
  Eigen::Matrix3d Mr;
  Mr << z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], z[8];
  Mr /= sz;
  if (Mr.determinant() < 0) return q_central;  // the affine estimate wants det > 0 (s fixes the sign)
  // Nearest rotation: the polar factor, by the scaled Newton iteration M <- (g M + M^-T / g) / 2.
  Eigen::Matrix3d R = Mr;
  for (int it = 0; it < 8; ++it) {
    const double det = R.determinant();
    if (!(std::abs(det) > 1e-300) || !std::isfinite(det)) return q_central;
    const double g = std::pow(std::abs(det), -1.0 / 3.0);
    const Eigen::Matrix3d Rn = 0.5 * (g * R + R.inverse().transpose() / g);
    const double change = (Rn - R).cwiseAbs().maxCoeff();
    R = Rn;
    if (change < 1e-6) break;
  }
  if (!R.allFinite()) return q_central;
  const Eigen::Vector4d q_affine = rotation_to_quaternion(R);
  return gc.cost.quartic.value(q_affine) < gc.cost.quartic.value(q_central) ? q_affine : q_central;
}

double generalized_eq1_cost(const GeneralizedCost& gc, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                            const Eigen::Ref<const Eigen::VectorXd>& weights, int* positive_depths) {
  const Eigen::Vector3d o = gc.cost.origin;
  // x_i = R (X_i - o) + (t + R o - c_ref) - (c_i - c_ref), c_ref the first ray's origin.
  const Eigen::Vector3d t_shift = t + R * o - gc.ray_origin;
  const int n = static_cast<int>(points.cols());
  const bool weighted = weights.size() == n;
  double e = 0;
  int count = 0;
  const int odd =
      generalized_eq1_kernel(cols(points), cols(bearings), cols(origins), weighted ? weights.data() : nullptr,
                             n, R.data(), o.data(), t_shift.data(), gc.ray_origin.data(), &e, &count);
  if (odd > 0)
    for (int i = 0; i < n; ++i) {
      if (normal_bearing(bearings.col(i).data())) continue;
      const Eigen::Vector3d x = R * (points.col(i) - o) + (t_shift - (origins.col(i) - gc.ray_origin));
      const Eigen::Vector3d u = unit(bearings.col(i));
      const double dep = u.dot(x);
      count += dep > 0;
      if (weighted && !(weights[i] > 0)) continue;
      e += (weighted ? weights[i] : 1.0) * (x - u * dep).squaredNorm();
    }
  if (positive_depths) *positive_depths = count;
  return e;
}

Eigen::Matrix4d generalized_depth_form(const GeneralizedCost& gc, const Eigen::Vector3d& point,
                                       const Eigen::Vector3d& bearing, const Eigen::Vector3d& origin) {
  Eigen::Matrix4d M = depth_form(gc.cost, point, bearing);
  if (gc.central) return M;
  const Eigen::Vector3d c = (origin - gc.ray_origin) / gc.cost.scale;
  M.diagonal().array() += unit(bearing).dot(gc.t0 - c);
  return M;
}

}  // namespace sospnp::detail
