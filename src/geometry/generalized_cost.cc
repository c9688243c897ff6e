#include "geometry/generalized_cost.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstring>

#include "geometry/lanes.h"
#include "simd/dispatch.h"

// Passes over the rays of a rig solve beyond build_cost's: a scan of the origins that stops at the
// first one off the reference (central or not) and Eq. (1) with origins once per candidate
// minimum. The sums of the generalized cost (and the origins' values check) are made in
// build_cost's own pass over the points (RayOrigins, geometry/cost.cc: per chunk of 64 points on
// its structure-of-arrays alpha = w u u^T, w and p, so the points and bearings are read once).
// The Eq. (1) kernel takes kLanes points at a time straight from the packed (3, n) columns (a
// permute deinterleaves x, y, z; strided columns and the last partial block go through a padded
// copy) into kLanes partial sums per accumulator, combined by one fixed tree. On x86-64 Linux
// with GCC it is compiled three times (AVX-512 + FMA with explicit mask registers, AVX2 + FMA
// and the baseline on GCC's generic vectors) and the CPU picks one, as geometry/cost.cc's
// kernels: bit-identical on one machine, the last bits may differ between CPU families (FMA or
// not); tests/cpp/test_generalized.cc checks each copy against long double.
#ifdef SOSPNP_SIMD_X86
#define SOSPNP_GEN_DISPATCH 1
#define SOSPNP_GEN_T512 __attribute__((target("avx512f,avx512dq,avx512vl,avx512bw,fma")))
#define SOSPNP_GEN_T256 __attribute__((target("avx2,fma")))
#endif
#define SOSPNP_GEN_INLINE SOSPNP_ALWAYS_INLINE
#ifdef SOSPNP_GNU_EXT
#define SOSPNP_GEN_INLINE_LAMBDA __attribute__((always_inline))
#else
#define SOSPNP_GEN_INLINE_LAMBDA
#endif

namespace sospnp::detail {

namespace {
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

// Three coordinate rows of a 3 x n matrix (stride: its outer stride, 3 when packed).
struct Cols {
  const double* data;
  Eigen::Index stride;
};
Cols cols(const Eigen::Ref<const Eigen::Matrix3Xd>& m) { return Cols{m.data(), m.outerStride()}; }

// The sums of the generalized cost in normalised units (p' = (p - o) s^-1, c' = (c - c_ref) s^-1,
// w' = w / wmax, e = Q c' = c' - u (u^T c')): sum w' u u^T (sym 00 01 02 11 12 22), sum w',
// sum w' e, sum w' e p'^T (row-major), sum w' c'^T e (RayOrigins::sums' order).
constexpr int kSums = 20;
// build_cost's pass sums on p - o and c - c_ref (the scale after the sums): sum w' e scales by
// s^-1, sum w' e p'^T and sum w' c'^T e by s^-2.
SOSPNP_GEN_INLINE double sums_scale(int j, double inv_s) {
  return j < 7 ? 1.0 : j < 10 ? inv_s : inv_s * inv_s;
}

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC push_options
// no-trapping-math: lets the compiler evaluate both arms of the selects (it changes no value).
#pragma GCC optimize("no-trapping-math")
// Vectors in always-inline helpers only (no call ABI); to the end of the file, where GCC
// instantiates the templates and warns.
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

// The kernels work on W = 8, 4 or 2 lanes at a time (GCC's generic vectors: one AVX-512
// register, one AVX2 register, one SSE2 register in the copy that runs them). Lane l of the
// kLanes partial sums always takes the points i = l mod kLanes: a copy with W < kLanes sweeps the
// points kLanes / W times, lanes [s W, s W + W) in sweep s, so every lane sees the same operations
// on the same points in the same order in every copy (only FMA contraction differs between them).
using lanes::deinterleave;
using lanes::loadv;
using D8 = lanes::V8;
using D4 = lanes::V4;
using D2 = lanes::V2;
using I8 = lanes::I8;
using I4 = lanes::I4;
using I2 = lanes::I2;
template <class V>
using VecTraits = lanes::Traits<V>;

template <class V>
SOSPNP_GEN_INLINE V splat(double a) {
  return V{} + a;
}
// Lanes 0 .. W-1 as doubles (for the tail: lane < m).
template <class V>
SOSPNP_GEN_INLINE V lane_ids() {
  V v;
  for (int l = 0; l < VecTraits<V>::W; ++l) v[l] = l;
  return v;
}

// normal_bearing lane by lane (as a mask).
template <class V>
SOSPNP_GEN_INLINE typename VecTraits<V>::I normal_lanes(V b0, V b1, V b2) {
  const V a0 = lanes::select(b0 < 0.0, -b0, b0), a1 = lanes::select(b1 < 0.0, -b1, b1),
          a2 = lanes::select(b2 < 0.0, -b2, b2);
  const V m01 = lanes::select(a0 > a1, a0, a1);
  const V m = lanes::select(m01 > a2, m01, a2);
  return (m >= kAbsLo) & (m <= kAbsHi);
}

// Calls body(x, u, c, w, m) for lanes [s W, s W + W) of every block of kLanes points: x, u, c
// point at W packed points (3 W doubles each), w at their W weights (or null), m the number of
// them inside [0, n) (<= 0: none, the lanes are padding). The last partial block and every block
// of strided columns are copied into a zero-padded packed block first.
#define SOSPNP_GEN_FOR_LANES_BODY                                                               \
  const bool packed = X.stride == 3 && U.stride == 3 && O.stride == 3;                          \
  alignas(64) double bx[3 * kLanes], bu[3 * kLanes], bc[3 * kLanes], bw[kLanes];                \
  for (int i0 = 0; i0 < n; i0 += kLanes) {                                                      \
    const int m = n - i0 < kLanes ? n - i0 : kLanes;                                            \
    const int k = i0 + s * W;                                                                   \
    if (packed && m == kLanes) {                                                                \
      body(X.data + 3 * k, U.data + 3 * k, O.data + 3 * k, Wt ? Wt + k : nullptr, W);           \
      continue;                                                                                 \
    }                                                                                           \
    for (int l = 0; l < kLanes; ++l) {                                                          \
      const bool in = l < m;                                                                    \
      for (int a = 0; a < 3; ++a) {                                                             \
        bx[3 * l + a] = in ? X.data[X.stride * (i0 + l) + a] : 0.0;                             \
        bu[3 * l + a] = in ? U.data[U.stride * (i0 + l) + a] : 0.0;                             \
        bc[3 * l + a] = in ? O.data[O.stride * (i0 + l) + a] : 0.0;                             \
      }                                                                                         \
      bw[l] = in && Wt ? Wt[i0 + l] : 0.0;                                                      \
    }                                                                                           \
    body(bx + 3 * s * W, bu + 3 * s * W, bc + 3 * s * W, Wt ? bw + s * W : nullptr, m - s * W); \
  }
template <int W, class Body>
SOSPNP_GEN_INLINE void for_lanes(Cols X, Cols U, Cols O, const double* Wt, int n, int s, Body&& body) {
  SOSPNP_GEN_FOR_LANES_BODY
}

// Eq. (1) with origins over the points of normal bearings (x = R (X - o) + t_shift - (c - c_ref)):
// out[0] the weighted sum of squared residuals, *count the positive depths among them (zero
// weights included). Returns how many points it left out (extreme bearings: the caller adds them).
template <class V>
SOSPNP_GEN_INLINE int eq1_body(Cols X, Cols U, Cols O, const double* Wt, int n, const double* R,
                               const double* o, const double* ts, const double* r, double* out, int* count) {
  using I = typename VecTraits<V>::I;
  constexpr int W = VecTraits<V>::W;
  alignas(64) double acc[3][kLanes];
  const V ids = lane_ids<V>(), one = splat<V>(1.0), zero = splat<V>(0.0);
  const V o0 = splat<V>(o[0]), o1 = splat<V>(o[1]), o2 = splat<V>(o[2]);
  const V d0 = splat<V>(ts[0]), d1 = splat<V>(ts[1]), d2 = splat<V>(ts[2]);
  const V r0 = splat<V>(r[0]), r1 = splat<V>(r[1]), r2 = splat<V>(r[2]);
  const V R0 = splat<V>(R[0]), R1 = splat<V>(R[1]), R2 = splat<V>(R[2]), R3 = splat<V>(R[3]),
          R4 = splat<V>(R[4]), R5 = splat<V>(R[5]), R6 = splat<V>(R[6]), R7 = splat<V>(R[7]),
          R8 = splat<V>(R[8]);
  for (int s = 0; s < kLanes / W; ++s) {
    V e = zero, pos = zero, odd = zero;
    auto body = [&](const double* px, const double* pu, const double* pc, const double* pw, int m)
                    SOSPNP_GEN_INLINE_LAMBDA {
                      V p0, p1, p2, v0, v1, v2, c0, c1, c2;
                      deinterleave(px, p0, p1, p2);
                      deinterleave(pu, v0, v1, v2);
                      deinterleave(pc, c0, c1, c2);
                      const I inside = ids < static_cast<double>(m);
                      const I normal = normal_lanes(v0, v1, v2);
                      const I use = inside & normal;
                      odd += lanes::select(inside & ~normal, one, zero);
                      p0 = lanes::select(use, p0 - o0, zero);
                      p1 = lanes::select(use, p1 - o1, zero);
                      p2 = lanes::select(use, p2 - o2, zero);
                      c0 = lanes::select(use, d0 - (c0 - r0), zero);
                      c1 = lanes::select(use, d1 - (c1 - r1), zero);
                      c2 = lanes::select(use, d2 - (c2 - r2), zero);
                      v0 = lanes::select(use, v0, one);
                      v1 = lanes::select(use, v1, zero);
                      v2 = lanes::select(use, v2, zero);
                      // a zero-weight point counts in depth only
                      const V w = pw ? lanes::select(use & (loadv<V>(pw) > 0.0), loadv<V>(pw), zero)
                                     : lanes::select(use, one, zero);
                      const V in_use = lanes::select(use, one, zero);
                      // R column-major (Eigen's storage).
                      const V x0 = ((R0 * p0 + R3 * p1) + R6 * p2) + c0;
                      const V x1 = ((R1 * p0 + R4 * p1) + R7 * p2) + c1;
                      const V x2 = ((R2 * p0 + R5 * p1) + R8 * p2) + c2;
                      const V dep = (v0 * x0 + v1 * x1) + v2 * x2;
                      const V f = dep / ((v0 * v0 + v1 * v1) + v2 * v2);
                      const V q0 = x0 - v0 * f, q1 = x1 - v1 * f, q2 = x2 - v2 * f;
                      e += w * ((q0 * q0 + q1 * q1) + q2 * q2);
                      pos += lanes::select(dep > 0.0, in_use, zero);
                    };
    for_lanes<W>(X, U, O, Wt, n, s, body);
    std::memcpy(acc[0] + s * W, &e, sizeof(V));
    std::memcpy(acc[1] + s * W, &pos, sizeof(V));
    std::memcpy(acc[2] + s * W, &odd, sizeof(V));
  }
  out[0] = lane_sum(acc[0]);
  *count = static_cast<int>(lane_sum(acc[1]));
  return static_cast<int>(lane_sum(acc[2]));
}

int eq1_base(Cols X, Cols U, Cols O, const double* W, int n, const double* R, const double* o,
             const double* ts, const double* r, double* out, int* count) {
  return eq1_body<D2>(X, U, O, W, n, R, o, ts, r, out, count);
}
#ifdef SOSPNP_GEN_DISPATCH
SOSPNP_GEN_T256 int eq1_256(Cols X, Cols U, Cols O, const double* W, int n, const double* R, const double* o,
                            const double* ts, const double* r, double* out, int* count) {
  return eq1_body<D4>(X, U, O, W, n, R, o, ts, r, out, count);
}
// The AVX-512 copy: the bodies above with explicit mask registers (the generic vectors' selects
// are not lowered to masks by GCC), lane for lane the same operations.
#define SOSPNP_GEN_INLINE512 SOSPNP_GEN_T512 inline __attribute__((always_inline))
// for_lanes in the AVX-512 copy (its body inlines the AVX-512 lambdas).
template <int W, class Body>
SOSPNP_GEN_INLINE512 void for_lanes512(Cols X, Cols U, Cols O, const double* Wt, int n, int s, Body&& body){
    SOSPNP_GEN_FOR_LANES_BODY} SOSPNP_GEN_INLINE512 __mmask8 lanes_below(int m) {
  return m >= 8 ? 0xFF : m <= 0 ? 0 : (1u << m) - 1;
}
// normal_bearing lane by lane (the same selects a > b ? a : b).
SOSPNP_GEN_INLINE512 __m512d max512(__m512d a, __m512d b) {
  return _mm512_mask_blend_pd(_mm512_cmp_pd_mask(a, b, _CMP_GT_OQ), b, a);
}
SOSPNP_GEN_INLINE512 __mmask8 normal512(__m512d b0, __m512d b1, __m512d b2) {
  const __m512d m = max512(max512(_mm512_abs_pd(b0), _mm512_abs_pd(b1)), _mm512_abs_pd(b2));
  return _mm512_cmp_pd_mask(m, _mm512_set1_pd(kAbsLo), _CMP_GE_OQ) &
         _mm512_cmp_pd_mask(m, _mm512_set1_pd(kAbsHi), _CMP_LE_OQ);
}

SOSPNP_GEN_T512 int eq1_512(Cols X, Cols U, Cols O, const double* Wt, int n, const double* R, const double* o,
                            const double* ts, const double* r, double* out, int* count) {
  const __m512d one = _mm512_set1_pd(1.0), zero = _mm512_setzero_pd();
  const __m512d o0 = _mm512_set1_pd(o[0]), o1 = _mm512_set1_pd(o[1]), o2 = _mm512_set1_pd(o[2]);
  const __m512d d0 = _mm512_set1_pd(ts[0]), d1 = _mm512_set1_pd(ts[1]), d2 = _mm512_set1_pd(ts[2]);
  const __m512d r0 = _mm512_set1_pd(r[0]), r1 = _mm512_set1_pd(r[1]), r2 = _mm512_set1_pd(r[2]);
  const __m512d R0 = _mm512_set1_pd(R[0]), R1 = _mm512_set1_pd(R[1]), R2 = _mm512_set1_pd(R[2]),
                R3 = _mm512_set1_pd(R[3]), R4 = _mm512_set1_pd(R[4]), R5 = _mm512_set1_pd(R[5]),
                R6 = _mm512_set1_pd(R[6]), R7 = _mm512_set1_pd(R[7]), R8 = _mm512_set1_pd(R[8]);
  __m512d e = zero, pos = zero;
  int odd = 0;
  auto body = [&](const double* px, const double* pu, const double* pc, const double* pw,
                  int m) SOSPNP_GEN_T512 SOSPNP_GEN_INLINE_LAMBDA {
    __m512d p0, p1, p2, v0, v1, v2, c0, c1, c2;
    lanes::deinterleave512(px, p0, p1, p2);
    lanes::deinterleave512(pu, v0, v1, v2);
    lanes::deinterleave512(pc, c0, c1, c2);
    const __mmask8 inside = lanes_below(m);
    const __mmask8 normal = normal512(v0, v1, v2);
    const __mmask8 use = inside & normal;
    odd += __builtin_popcount(inside & ~normal & 0xFF);
    p0 = _mm512_maskz_sub_pd(use, p0, o0);
    p1 = _mm512_maskz_sub_pd(use, p1, o1);
    p2 = _mm512_maskz_sub_pd(use, p2, o2);
    c0 = _mm512_maskz_sub_pd(use, d0, c0 - r0);
    c1 = _mm512_maskz_sub_pd(use, d1, c1 - r1);
    c2 = _mm512_maskz_sub_pd(use, d2, c2 - r2);
    v0 = _mm512_mask_blend_pd(use, one, v0);
    v1 = _mm512_maskz_mov_pd(use, v1);
    v2 = _mm512_maskz_mov_pd(use, v2);
    // a zero-weight point counts in depth only
    const __m512d w =
        pw ? _mm512_maskz_mov_pd(use & _mm512_cmp_pd_mask(_mm512_loadu_pd(pw), zero, _CMP_GT_OQ),
                                 _mm512_loadu_pd(pw))
           : _mm512_maskz_mov_pd(use, one);
    // R column-major (Eigen's storage).
    const __m512d x0 = ((R0 * p0 + R3 * p1) + R6 * p2) + c0;
    const __m512d x1 = ((R1 * p0 + R4 * p1) + R7 * p2) + c1;
    const __m512d x2 = ((R2 * p0 + R5 * p1) + R8 * p2) + c2;
    const __m512d dep = (v0 * x0 + v1 * x1) + v2 * x2;
    const __m512d f = dep / ((v0 * v0 + v1 * v1) + v2 * v2);
    const __m512d q0 = x0 - v0 * f, q1 = x1 - v1 * f, q2 = x2 - v2 * f;
    e += w * ((q0 * q0 + q1 * q1) + q2 * q2);
    pos = _mm512_mask_add_pd(pos, use & _mm512_cmp_pd_mask(dep, zero, _CMP_GT_OQ), pos, one);
  };
  for_lanes512<8>(X, U, O, Wt, n, 0, body);
  alignas(64) double acc[kLanes];
  _mm512_store_pd(acc, e);
  out[0] = lane_sum(acc);
  _mm512_store_pd(acc, pos);
  *count = static_cast<int>(lane_sum(acc));
  return odd;
}
#undef SOSPNP_GEN_INLINE512
#undef SOSPNP_GEN_FOR_LANES_BODY
#endif

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC pop_options
#endif

// Eq. (1) with origins over the points of normal bearings; returns how many it left out.
int generalized_eq1_kernel(Cols X, Cols U, Cols O, const double* W, int n, const double* R, const double* o,
                           const double* ts, const double* r, double* out, int* count) {
#ifdef SOSPNP_GEN_DISPATCH
  const int level = simd_level();
  if (level >= 2) return eq1_512(X, U, O, W, n, R, o, ts, r, out, count);
  if (level >= 1) return eq1_256(X, U, O, W, n, R, o, ts, r, out, count);
#endif
  return eq1_base(X, U, O, W, n, R, o, ts, r, out, count);
}
// True if each of the first n origins that counts (weight > 0, or no weights) equals ref: the
// first that differs ends the scan (for a rig, one of the first few).
bool one_centre(const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                const Eigen::Ref<const Eigen::VectorXd>& weights, int n, const Eigen::Vector3d& ref) {
  const bool weighted = weights.size() == n;
  const double* O = origins.data();
  const Eigen::Index so = origins.outerStride();
  const double r0 = ref[0], r1 = ref[1], r2 = ref[2];
  for (int i = 0; i < n; ++i) {
    const double* Oi = O + so * i;
    const bool counts = !weighted || weights[i] > 0;
    if (counts && !((Oi[0] == r0) & (Oi[1] == r1) & (Oi[2] == r2))) return false;
  }
  return true;
}

}  // namespace

GeneralizedCost build_generalized_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                       const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                       const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                       const Eigen::Ref<const Eigen::VectorXd>& weights) {
  GeneralizedCost gc;
  const int n = static_cast<int>(points.cols());
  const bool weighted = weights.size() == n;
  const double wmax = weighted ? weights.maxCoeff() : 1.0;
  int first = 0;  // the same first point that counts as build_cost's
  while (weighted && first + 1 < n && !(weights[first] > 0)) ++first;
  gc.ray_origin = origins.col(first);
  // Central or not: when no counted origin differs from the reference (one centre), the values'
  // check of the origins (v - v is 0 exactly iff v is finite) and the central cost, bit for
  // bit. Else build_cost's pass makes the rig's sums and checks the values of the origins.
  const double* O = origins.data();
  const Eigen::Index so = origins.outerStride();
  gc.central = one_centre(origins, weights, n, gc.ray_origin);
  if (gc.central) {
    gc.cost = build_cost(points, bearings, weights);
    double fin = 0;
    for (int i = 0; i < n; ++i, O += so) fin += ((O[0] - O[0]) + (O[1] - O[1])) + (O[2] - O[2]);
    gc.origins_checked = fin == 0;
    return gc;  // b = 0, k = 0: the central cost, bit for bit
  }

  // The rig's sums in build_cost's pass (RayOrigins: raw units, bearings of extreme length by
  // unit() there), scaled to normalised units here.
  RayOrigins rays;
  rays.data = origins.data();
  rays.stride = so;
  rays.ref = gc.ray_origin.data();
  gc.cost = build_cost(points, bearings, weights, &rays);
  gc.origins_checked = rays.finite;
  finish_generalized_cost(rays.sums, wmax, gc);
  return gc;
}

void finish_generalized_cost(const double* raw_sums, double wmax, GeneralizedCost& gc) {
  Cost& cost = gc.cost;
  gc.central = false;
  const double inv_s = 1.0 / cost.scale;
  double sums[kSums];
  for (int j = 0; j < kSums; ++j) sums[j] = raw_sums[j] * sums_scale(j, inv_s);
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
  Eigen::Matrix<double, 9, 1> b = cost.A.transpose().lazyProduct(Qc);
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
  const Eigen::Matrix<double, 10, 1> Lb = L.transpose().lazyProduct(gc.b);  // coefficient-based (no GEMV)
  Eigen::Matrix<double, 10, 10> G = cost.quartic.G / f;  // build_cost's L^T P L, P divided by f as above
  for (int a : kSquares) {
    G.col(a) += Lb;
    G.row(a) += Lb.transpose();
    for (int c : kSquares) G(a, c) += gc.k;
  }
  cost.quartic.G = 0.5 * (G + G.transpose());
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
  // Cholesky M = L L^T and the solves by plain loops (Eigen's LLT and its triangular solves at
  // this fixed size cost more than the arithmetic: a third of the fixed part of a rig solve).
  double L[10][10] = {}, inv_diag[10];
  for (int j = 0; j < 10; ++j) {
    double s = M(j, j);
    for (int k = 0; k < j; ++k) s -= L[j][k] * L[j][k];
    if (!(s > 0)) return q_central;  // not positive definite (or NaN)
    L[j][j] = std::sqrt(s);
    inv_diag[j] = 1.0 / L[j][j];
    for (int i = j + 1; i < 10; ++i) {
      double a = M(i, j);
      for (int k = 0; k < j; ++k) a -= L[i][k] * L[j][k];
      L[i][j] = a * inv_diag[j];
    }
  }
  const Eigen::Matrix3d Rc = quaternion_to_rotation(q_central);
  Eigen::Matrix<double, 10, 1> z;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) z[3 * a + b] = Rc(a, b);
  z[9] = 1.0 / d;
  z.normalize();
  for (int it = 0; it < 3; ++it) {
    double y[10];
    for (int i = 0; i < 10; ++i) {  // L y = z
      double a = z[i];
      for (int k = 0; k < i; ++k) a -= L[i][k] * y[k];
      y[i] = a * inv_diag[i];
    }
    for (int i = 9; i >= 0; --i) {  // L^T x = y
      double a = y[i];
      for (int k = i + 1; k < 10; ++k) a -= L[k][i] * z[k];
      z[i] = a * inv_diag[i];
    }
    z.normalize();
  }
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
    const double g = 1.0 / std::cbrt(std::abs(det));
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
